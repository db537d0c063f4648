//! Calibration states composed from named blocks (crate::nav::layout, docs/calibration.md,
//! "Calibration states"): padding never couples, and the issue's Monte Carlo check on
//! scenarios/calibration.toml.

use auvnav::filters::{chi2_quantile, FilterKind};
use auvnav::nav::layout::StateLayout;
use auvnav::sim::closed_loop::{run_once, truth, RunOptions, RunResult};
use auvnav::sim::scenario::Scenario;
use rayon::prelude::*;
use std::path::Path;

fn scenario() -> Scenario {
    Scenario::from_file(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/calibration.toml"))).expect("scenario")
}

/// The scenario cut to `seconds` (for the fast checks).
fn short(seconds: f64) -> Scenario {
    let mut sc = scenario();
    sc.epochs = (seconds / sc.dvl.interval) as usize;
    sc
}

fn layout(names: &[&str]) -> StateLayout {
    StateLayout::from_names(names).expect("layout")
}

/// scenarios/calibration.toml's layout before the two-state bias blocks: the IMU biases one
/// Markov state per axis (σ² = b² + σ_m²).
const ONE_STATE_BIAS: [&str; 7] = ["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "dvl_scale", "accel_bias", "dvl_misalignment"];

/// "Without the calibration states": `l` without the DVL scale and misalignment (the scale
/// pinned), its IMU bias blocks kept — so the comparison isolates the DVL calibration.
fn without_dvl_calibration(l: &StateLayout) -> StateLayout {
    let mut names = vec!["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "accel_bias"];
    if l.gyro_bias_constant.is_some() {
        names.push("gyro_bias_constant");
    }
    if l.accel_bias_constant.is_some() {
        names.push("accel_bias_constant");
    }
    layout(&names)
}

/// A layout run in a larger engine (padding states decoupled: P = 1, Φ = I, Q = 0, H = 0)
/// gives the same run as in the engine of its own size: the 16-state layout at 16 (the S16/W16
/// path), 20 and 28, and the 19-state calibration layout at 20 and 28. Oracle: the unpadded
/// run (equal to rounding: the matrix products sum padding zeros).
#[test]
fn padded_engines_equal_the_unpadded_one() {
    for names in [&["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "dvl_scale", "accel_bias"][..], &["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "dvl_scale", "accel_bias", "dvl_misalignment"][..]] {
        let mut sc = short(900.0);
        sc.filter.layout = layout(names);
        sc.filter.states = sc.filter.layout.size;
        let tr = truth(&sc);
        let run = |n: Option<usize>| {
            let mut s = sc.clone();
            s.filter.engine_size = n;
            run_once(&s, &tr, FilterKind::Joseph, 7, 0, &RunOptions::default()).expect("run")
        };
        let base = run(None);
        for n in [20, 28] {
            if n < sc.filter.layout.engine_size() {
                continue;
            }
            let padded = run(Some(n));
            assert_eq!(base.epochs.len(), padded.epochs.len());
            for (a, b) in base.epochs.iter().zip(&padded.epochs) {
                for (x, y) in [(a.err_n, b.err_n), (a.err_e, b.err_e), (a.var_n, b.var_n), (a.var_e, b.var_e)] {
                    assert!((x - y).abs() <= 1e-9 * x.abs().max(1e-3), "{names:?} at {n} states, t = {}: {x} vs {y}", a.t);
                }
            }
            let (ca, cb) = (base.calibration.clone().unwrap(), padded.calibration.clone().unwrap());
            for (a, b) in ca.iter().zip(&cb) {
                assert!((a.value - b.value).abs() <= 1e-8 * a.sigma && (a.sigma - b.sigma).abs() <= 1e-8 * a.sigma, "{a:?} vs {b:?}");
            }
        }
        // The count 16 and the list of its blocks are the same states (layout's unit test), but
        // no longer one run bit for bit: a list evaluates H's DVL columns at a held velocity,
        // the count at the INS velocity as the seed (docs/calibration.md, "The DVL scale bias").
    }
}

/// The two-state IMU bias (crate::nav::layout, "Two-state IMU bias") on a truth that is
/// exactly its model: the grade's IMU (a random-constant bias b plus a Markov part σ_m, τ
/// 10 min, white noise) without the scale factors, which no state of the layout estimates; 32
/// runs of the first 40 minutes of scenarios/calibration.toml with its layout. Oracle: each
/// run's simulated bias parts (the constant drawn, the Markov part at the end); for every
/// gyro and accelerometer axis and both parts, Σ over the runs of ((estimate − truth)/σ)² is
/// inside the 99.9 % χ²(32) interval (12 statistics: ≈ 1 % family-wise), and the total bias
/// error (constant + Markov) is smaller than the prior σ on the axes the run observes (gyro
/// x, y through the tilt).
#[test]
fn two_state_bias_estimates_are_consistent_with_their_sigma() {
    let mut sc = short(2400.0);
    assert!(sc.filter.layout.gyro_bias_constant.is_some() && sc.filter.layout.accel_bias_constant.is_some(), "the scenario's layout has the two-state bias");
    (sc.imu.gyro.scale_factor, sc.imu.accel.scale_factor) = (0.0, 0.0);
    let rs = runs(&sc, 32);
    let (lo, hi) = (chi2_quantile(0.0005, 32), chi2_quantile(0.9995, 32));
    let get = |r: &RunResult, name: &str| -> (f64, f64, f64) {
        let cal = r.calibration.as_ref().expect("named layout");
        let i = cal.iter().position(|c| c.name == name).expect("estimated");
        (cal[i].value, r.calibration_truth[i], cal[i].sigma)
    };
    let mut failures = Vec::new();
    for sensor in ["gyro_bias", "accel_bias"] {
        for axis in ["x", "y", "z"] {
            for part in ["_constant_", "_"] {
                let name = format!("{sensor}{part}{axis}");
                let s2: f64 = rs.iter().map(|r| get(r, &name)).map(|(v, t, s)| ((v - t) / s).powi(2)).sum();
                let sig = rs.iter().map(|r| get(r, &name).2).sum::<f64>() / 32.0;
                println!("{name}: Σ(e/σ)² {s2:.1} over 32 runs (99.9 % interval [{lo:.1}, {hi:.1}]), mean σ {sig:.4}");
                if !(s2 >= lo && s2 <= hi) {
                    failures.push(format!("{name}: Σ(e/σ)² {s2:.1}"));
                }
            }
        }
    }
    let prior = sc.imu.gyro.bias.hypot(sc.imu.gyro.markov_sigma).to_degrees() * 3600.0;
    for axis in ["x", "y"] {
        let rms = (rs.iter().map(|r| {
            let ((c, ct, _), (m, mt, _)) = (get(r, &format!("gyro_bias_constant_{axis}")), get(r, &format!("gyro_bias_{axis}")));
            (c + m - ct - mt).powi(2)
        }).sum::<f64>() / 32.0).sqrt();
        println!("gyro {axis}: RMS error of the total drift {rms:.3} deg/h (prior σ {prior:.3})");
        if rms >= 0.5 * prior {
            failures.push(format!("gyro {axis}: total drift RMS error {rms:.3} deg/h, not learned"));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// Mean over runs of the horizontal-position NEES at every epoch, and the two-sided 99 %
/// interval of that mean for a consistent filter (R · mean ~ χ²(2R)).
fn nees_profile(runs: &[RunResult]) -> (Vec<f64>, f64, f64) {
    let r = runs.len();
    let n = runs[0].epochs.len();
    let mean: Vec<f64> = (0..n).map(|k| runs.iter().map(|x| x.epochs[k].nees).sum::<f64>() / r as f64).collect();
    (mean, chi2_quantile(0.005, 2 * r) / r as f64, chi2_quantile(0.995, 2 * r) / r as f64)
}

fn runs(sc: &Scenario, count: u64) -> Vec<RunResult> {
    let tr = truth(sc);
    (0..count).into_par_iter().map(|i| run_once(sc, &tr, FilterKind::Joseph, 2026, i, &RunOptions::default()).expect("run")).collect()
}

/// Figures of one Monte Carlo comparison (with and without the calibration states).
struct Figures {
    /// Time-averaged mean NEES with the calibration states, and the fraction of epochs whose
    /// mean NEES is inside the 99 % interval [lo, hi].
    avg: f64,
    inside: f64,
    lo: f64,
    hi: f64,
    /// The same average without them.
    avg_without: f64,
    /// Per calibration: Σ(e/σ)², fraction within 1σ, within 2σ, mean σ, mean σ / prior σ.
    cal: Vec<(&'static str, f64, f64, f64, f64)>,
    /// The 99 % interval of Σ(e/σ)² over the runs (χ² with one dof per run).
    chi2: (f64, f64),
}

fn monte_carlo(sc: Scenario, count: u64) -> Figures {
    let with = runs(&sc, count);
    let (mean, lo, hi) = nees_profile(&with);
    let skip = 60;
    let inside = mean[skip..].iter().filter(|&&m| m >= lo && m <= hi).count() as f64 / (mean.len() - skip) as f64;
    let avg = mean[skip..].iter().sum::<f64>() / (mean.len() - skip) as f64;
    let worst = mean[skip..].iter().cloned().fold(0.0, f64::max);
    println!("with calibration states: mean NEES {avg:.3} (2 expected), 99 % interval of one epoch [{lo:.3}, {hi:.3}], {:.1} % of epochs inside, largest {worst:.3}", inside * 100.0);
    // Normalised estimation errors of the calibrations (truth: the run's drawn DVL scale, the
    // scenario's fixed misalignment).
    let truth_of = |r: &RunResult, name: &str| -> f64 {
        match name {
            "dvl_scale" => r.true_dvl.2 * 100.0,
            "dvl_misalignment_x" => sc.dvl.misalignment[0].to_degrees(),
            "dvl_misalignment_y" => sc.dvl.misalignment[1].to_degrees(),
            _ => sc.dvl.misalignment[2].to_degrees(),
        }
    };
    let mut cal = Vec::new();
    for (name, prior) in [("dvl_scale", sc.dvl.scale_sigma * 100.0), ("dvl_misalignment_x", sc.filter.misalignment_sigma.to_degrees()), ("dvl_misalignment_y", sc.filter.misalignment_sigma.to_degrees()), ("dvl_misalignment_z", sc.filter.misalignment_sigma.to_degrees())] {
        let est: Vec<(f64, f64)> = with
            .iter()
            .map(|r| {
                let c = r.calibration.as_ref().expect("named layout").iter().find(|c| c.name == name).copied().expect("estimated");
                (c.value - truth_of(r, name), c.sigma)
            })
            .collect();
        let s2: f64 = est.iter().map(|(e, s)| (e / s).powi(2)).sum();
        if name == "dvl_scale" {
            // The worst runs: (truth, error, σ), %.
            let mut w: Vec<(f64, f64, f64)> = with.iter().zip(&est).map(|(r, (e, s))| (truth_of(r, name), *e, *s)).collect();
            w.sort_by(|a, b| (b.1 / b.2).abs().total_cmp(&(a.1 / a.2).abs()));
            for (t, d, sg) in w.iter().take(6) {
                println!("  DVL scale: truth {t:+.3} %, error {d:+.3} %, σ {sg:.3} %, e/σ {:+.2}", d / sg);
            }
        }
        let frac = |k: f64| est.iter().filter(|(e, s)| e.abs() <= k * s).count() as f64 / est.len() as f64;
        let sig = est.iter().map(|x| x.1).sum::<f64>() / est.len() as f64;
        println!(
            "{name}: Σ(e/σ)² {s2:.1} over {} runs, {:.0} % within 1σ, {:.0} % within 2σ, mean σ {sig:.4} {} ({:.2} of the prior)",
            est.len(),
            frac(1.0) * 100.0,
            frac(2.0) * 100.0,
            if name == "dvl_scale" { "%" } else { "deg" },
            sig / prior
        );
        cal.push((name, s2, frac(1.0), frac(2.0), sig / prior));
    }
    let mut without_sc = sc.clone();
    without_sc.filter.layout = without_dvl_calibration(&sc.filter.layout);
    without_sc.filter.states = without_sc.filter.layout.size;
    without_sc.filter.misalignment_sigma = 0.0;
    let without = runs(&without_sc, count);
    let (mean0, _, _) = nees_profile(&without);
    let avg_without = mean0[skip..].iter().sum::<f64>() / (mean0.len() - skip) as f64;
    let worst0 = mean0[skip..].iter().cloned().fold(0.0, f64::max);
    println!("without them (scale pinned, no misalignment states): mean NEES {avg_without:.2}, {:.2}× the 2 expected (largest epoch {worst0:.2})", avg_without / 2.0);
    Figures { avg, inside, lo, hi, avg_without, cal, chi2: (chi2_quantile(0.005, count as usize), chi2_quantile(0.995, count as usize)) }
}

impl Figures {
    fn get(&self, name: &str) -> (f64, f64, f64, f64) {
        let c = self.cal.iter().find(|c| c.0 == name).expect("estimated");
        (c.1, c.2, c.3, c.4)
    }
}

/// 32 runs of the first 40 minutes of scenarios/calibration.toml (tactical MEMS, the turns,
/// the first speed change and the dive; a 0.5° DVL yaw misalignment unknown to the navigation,
/// a 0.3 % (1σ) DVL scale error). Oracles: the truth of each run and χ² statistics.
/// - The yaw misalignment is estimated within its σ: Σ(e/σ)² inside the 99 % χ²(32) interval,
///   at least 45 % of the runs within 1σ and 85 % within 2σ (68 % and 95 % for N(0, 1)).
/// - The pitch and roll misalignments (observable only through the dive) stay within their σ
///   (Σ(e/σ)² below the interval's top: their truth is 0 and σ stays near the prior).
/// - The time-averaged NEES is inside the 99 % interval of one epoch's mean NEES; without the
///   calibration states it is above it (the optimism is printed).
/// - The DVL scale factor is estimated within its σ (the same χ² and fraction bounds): it
///   drifted before H's DVL columns were evaluated at a held velocity (docs/calibration.md,
///   "The DVL scale bias").
#[test]
fn misalignment_is_estimated_within_its_sigma_and_the_states_remove_the_optimism() {
    let f = monte_carlo(short(2400.0), 32);
    let (lo, hi) = f.chi2;
    let (s2, in1, in2, _) = f.get("dvl_misalignment_z");
    assert!(s2 >= lo && s2 <= hi && in1 >= 0.45 && in2 >= 0.85, "yaw misalignment: Σ(e/σ)² {s2:.1} (interval [{lo:.1}, {hi:.1}]), {in1:.2} within 1σ, {in2:.2} within 2σ");
    let (s2, in1, in2, _) = f.get("dvl_scale");
    assert!(s2 >= lo && s2 <= hi && in1 >= 0.45 && in2 >= 0.85, "DVL scale: Σ(e/σ)² {s2:.1} (interval [{lo:.1}, {hi:.1}]), {in1:.2} within 1σ, {in2:.2} within 2σ");
    for axis in ["dvl_misalignment_x", "dvl_misalignment_y"] {
        let (s2, _, in2, _) = f.get(axis);
        assert!(s2 <= hi && in2 >= 0.85, "{axis}: Σ(e/σ)² {s2:.1}, {in2:.2} within 2σ");
    }
    assert!(f.avg >= f.lo && f.avg <= f.hi, "with the calibration states the mean NEES {:.3} leaves [{:.3}, {:.3}]", f.avg, f.lo, f.hi);
    assert!(f.avg_without > f.hi, "without the calibration states the filter should be optimistic: mean NEES {:.3}", f.avg_without);
}

/// The scenario with its IMU's bias simulated as the one-state filter models it
/// (docs/calibration.md, "The 2 h check's NEES"): one first-order Gauss–Markov process per
/// axis with σ² = b² + σ_m² and the Markov time (b = 0, gyros and accelerometers); the white
/// noise and the scale factors (not estimated) are the grade's. With [`ONE_STATE_BIAS`] as the
/// layout this was the check that passed before the two-state bias (`diagnostic_nees_profile`,
/// `DIAG_TRUTH_IMU=markov DIAG_LAYOUT=onebias`).
fn bias_as_the_filter_models_it(mut sc: Scenario) -> Scenario {
    for t in [&mut sc.imu.gyro, &mut sc.imu.accel] {
        t.markov_sigma = (t.bias * t.bias + t.markov_sigma * t.markov_sigma).sqrt();
        t.bias = 0.0;
    }
    sc
}

/// The issue's check as stated (issue 12, item 4): 32 runs of the whole mission of
/// scenarios/calibration.toml (6210 s, tactical MEMS with the grade's random-constant +
/// Markov biases, a 0.5° DVL yaw misalignment and a 0.3 % (1σ) DVL scale draw unknown to the
/// filter, the 10-minute outage), the filter with the scenario's layout (the DVL calibration
/// states and the two-state IMU bias, crate::nav::layout). With the calibration states:
/// - the mean NEES inside the 99 % χ²(64)/32 interval at ≥ 97 % of the epochs after the first
///   minute;
/// - the yaw misalignment and the DVL scale within their σ: Σ(e/σ)² inside the 99 % χ²(32)
///   interval, ≥ 45 % of the runs within 1σ, ≥ 85 % within 2σ (68 % and 95 % for N(0, 1));
///
/// without them (the IMU bias blocks kept) the optimism is printed and the mean NEES must be
/// above the interval. With the one-state bias (σ² = b² + σ_m², [`ONE_STATE_BIAS`]) the NEES
/// was inside at 48 % of the epochs (docs/calibration.md, "The 2 h check's NEES"). Oracles:
/// the truth of each run, χ² intervals. About 1–2 min (64 runs of 6210 s) on a loaded 2-core
/// machine.
#[test]
fn issue_check_two_hours_with_the_outage() {
    let f = monte_carlo(scenario(), 32);
    let (lo, hi) = f.chi2;
    assert!(f.inside >= 0.97, "with the calibration states the NEES leaves its interval: {:.1} % of epochs inside", f.inside * 100.0);
    for name in ["dvl_misalignment_z", "dvl_scale"] {
        let (s2, in1, in2, _) = f.get(name);
        assert!(s2 >= lo && s2 <= hi && in1 >= 0.45 && in2 >= 0.85, "{name}: Σ(e/σ)² {s2:.1} (interval [{lo:.1}, {hi:.1}]), {in1:.2} within 1σ, {in2:.2} within 2σ");
    }
    assert!(f.avg_without > f.hi, "without the calibration states the filter should be optimistic: mean NEES {:.3}", f.avg_without);
}

/// Diagnostic (prints, asserts nothing): the DVL scale estimate against the truth on the first
/// 850 s (one straight leg) with the 16-state model (no new block), and with every DVL and
/// IMU calibration block; `DIAG_IMU=navigation-grade` changes the IMU, `DIAG_JACOBIANS=estimate` the Jacobians,
/// `DIAG_ZERO=gyro_bias,accel_bias,white,scale` removes IMU errors, `DIAG_T` the duration.
#[test]
#[ignore = "diagnostic printout"]
fn diagnostic_scale_estimate_by_layout() {
    let cases: [(&str, &[&str]); 2] = [
        ("16-state model", &["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "dvl_scale", "accel_bias"]),
        ("every calibration block", &["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "dvl_scale", "accel_bias", "dvl_misalignment", "gyro_scale", "accel_scale"]),
    ];
    for (what, names) in cases {
        let mut sc = short(std::env::var("DIAG_T").ok().and_then(|s| s.parse().ok()).unwrap_or(850.0));
        let zero = std::env::var("DIAG_ZERO").unwrap_or_default();
        let names: Vec<&str> = names.iter().copied().filter(|n| !(zero.contains("accel_bias") && *n == "accel_bias")).collect();
        sc.filter.layout = layout(&names);
        sc.filter.states = sc.filter.layout.size;
        sc.dvl.misalignment = [0.0; 3];
        if let Ok(j) = std::env::var("DIAG_JACOBIANS") {
            sc.filter.jacobians = auvnav::ins::error_model::Jacobians::parse(&j).expect("jacobians");
        }
        if let Ok(g) = std::env::var("DIAG_IMU") {
            sc.imu = auvnav::ins::imu_model::model_from(Some(&g), None, None).expect("grade");
        }
        for z in std::env::var("DIAG_ZERO").unwrap_or_default().split(',') {
            match z {
                "gyro_bias" => (sc.imu.gyro.bias, sc.imu.gyro.markov_sigma) = (0.0, 0.0),
                "accel_bias" => (sc.imu.accel.bias, sc.imu.accel.markov_sigma) = (0.0, 0.0),
                "white" => (sc.imu.gyro.white, sc.imu.accel.white) = (0.0, 0.0),
                "scale" => (sc.imu.gyro.scale_factor, sc.imu.accel.scale_factor) = (0.0, 0.0),
                _ => {}
            }
        }
        if names.contains(&"gyro_scale") && sc.imu.gyro.scale_factor == 0.0 {
            continue;
        }
        let with = runs(&sc, 32);
        let (est, tru): (Vec<f64>, Vec<f64>) = with.iter().map(|r| (r.calibration.as_ref().unwrap().iter().find(|c| c.name == "dvl_scale").unwrap().value, r.true_dvl.2 * 100.0)).unzip();
        let mean_err = est.iter().zip(&tru).map(|(e, t)| e - t).sum::<f64>() / est.len() as f64;
        println!("{what}: DVL scale estimate − truth, mean over 32 runs {mean_err:.3} %; first runs: estimates {:.3?}, truths {:.3?}", &est[..6], &tru[..6]);
    }
}

/// Diagnostic (prints, asserts nothing): the DVL scale estimate error on the first straight
/// leg with the filter's model kept at tactical MEMS and one error source removed from the
/// simulated IMU at a time (`RunOptions::truth_imu`), 16-state model. `DIAG_T` the duration.
#[test]
#[ignore = "diagnostic printout"]
fn diagnostic_scale_estimate_by_truth_error() {
    use auvnav::ins::imu_model::ImuModel;
    let mut sc = short(std::env::var("DIAG_T").ok().and_then(|s| s.parse().ok()).unwrap_or(850.0));
    sc.filter.layout = layout(&["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "dvl_scale", "accel_bias"]);
    sc.filter.states = sc.filter.layout.size;
    sc.dvl.misalignment = [0.0; 3];
    if let Some(v) = std::env::var("DIAG_INIT_V").ok().and_then(|s| s.parse().ok()) {
        sc.initial.velocity = v;
    }
    if let Some(v) = std::env::var("DIAG_INIT_HEADING").ok().and_then(|s: String| s.parse::<f64>().ok()) {
        sc.initial.heading = v.to_radians();
    }
    let full = sc.imu;
    let mut cases: Vec<(&str, ImuModel)> = vec![("full tactical", full)];
    if std::env::var("DIAG_ONLY_FULL").is_ok() {
        let tr = truth(&sc);
        let with = runs(&sc, 32);
        let _ = tr;
        let e: Vec<f64> = with.iter().map(|r| r.calibration.as_ref().unwrap().iter().find(|c| c.name == "dvl_scale").unwrap().value).collect();
        println!("initial velocity σ {} m/s: mean scale estimate {:.4} %, first {:.3?}", sc.initial.velocity, e.iter().sum::<f64>() / 32.0, &e[..6]);
        return;
    }
    let mut m = full;
    (m.gyro.bias, m.gyro.markov_sigma) = (0.0, 0.0);
    cases.push(("no gyro bias/markov", m));
    let mut m = full;
    (m.accel.bias, m.accel.markov_sigma) = (0.0, 0.0);
    cases.push(("no accel bias/markov", m));
    let mut m = full;
    m.accel.scale_factor = 0.0;
    cases.push(("no accel scale", m));
    let mut m = full;
    m.gyro.scale_factor = 0.0;
    cases.push(("no gyro scale", m));
    let mut m = full;
    (m.gyro.white, m.accel.white) = (0.0, 0.0);
    cases.push(("no white noise", m));
    let mut m = full;
    m.gyro = ImuModel::PERFECT.gyro;
    m.accel = ImuModel::PERFECT.accel;
    cases.push(("perfect IMU", m));
    let tr = truth(&sc);
    for (what, imu) in cases {
        let opt = RunOptions { truth_imu: Some(imu), ..RunOptions::default() };
        let with: Vec<RunResult> = (0..32u64).into_par_iter().map(|i| run_once(&sc, &tr, FilterKind::Joseph, 2026, i, &opt).expect("run")).collect();
        let e: Vec<(f64, f64)> = with.iter().map(|r| {
            let c = r.calibration.as_ref().unwrap().iter().find(|c| c.name == "dvl_scale").copied().unwrap();
            (c.value - r.true_dvl.2 * 100.0, c.sigma)
        }).collect();
        let mean = e.iter().map(|x| x.0).sum::<f64>() / 32.0;
        let sd = (e.iter().map(|x| (x.0 - mean).powi(2)).sum::<f64>() / 31.0).sqrt();
        let sig = e.iter().map(|x| x.1).sum::<f64>() / 32.0;
        println!("{what}: scale error mean {mean:.4} %, sd {sd:.4} %, mean σ {sig:.4} %");
    }
}

/// Diagnostic (prints): error-free sensors in the truth, the run started at the truth: the
/// free-inertial position error (mechanization against the truth generator) and the DVL
/// scale estimate (the filter's model unchanged).
#[test]
#[ignore = "diagnostic printout"]
fn diagnostic_error_free_truth() {
    use auvnav::ins::imu_model::ImuModel;
    let mut sc = short(std::env::var("DIAG_T").ok().and_then(|s| s.parse().ok()).unwrap_or(850.0));
    sc.filter.layout = layout(&["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "dvl_scale", "accel_bias"]);
    sc.filter.states = sc.filter.layout.size;
    sc.dvl.misalignment = [0.0; 3];
    let mut dvl = sc.dvl.clone();
    (dvl.offset_sigma, dvl.drift_sigma, dvl.scale_sigma, dvl.noise_sigma) = (0.0, 0.0, 0.0, 0.0);
    let imu = ImuModel { gyro: ImuModel::PERFECT.gyro, accel: ImuModel::PERFECT.accel };
    let tr = truth(&sc);
    for free in [true, false] {
        let opt = RunOptions { truth_imu: Some(imu), truth_dvl: Some(dvl.clone()), start_at_truth: true, free_inertial: free, ..RunOptions::default() };
        let r = run_once(&sc, &tr, FilterKind::Joseph, 2026, 0, &opt).expect("run");
        let c = r.calibration.as_ref().unwrap().iter().find(|c| c.name == "dvl_scale").copied().unwrap();
        for k in [10, 100, 300, 600, r.epochs.len() - 1] {
            let e = &r.epochs[k];
            println!("free {free}: t {:.0} s: error N {:.4} m, E {:.4} m", e.t, e.err_n, e.err_e);
        }
        println!("free {free}: scale {:.4} ± {:.4} %, corrections {:?}", c.value, c.sigma, r.corrections);
    }
}

/// Diagnostic (prints): the mean DVL scale estimate over 32 runs (850 s, 16 states) with each
/// combination of: the run started at the truth, an error-free simulated DVL, an error-free
/// simulated IMU (the filter's model unchanged).
#[test]
#[ignore = "diagnostic printout"]
fn diagnostic_scale_estimate_by_error_group() {
    use auvnav::ins::imu_model::ImuModel;
    let mut sc = short(std::env::var("DIAG_T").ok().and_then(|s| s.parse().ok()).unwrap_or(850.0));
    sc.filter.layout = layout(&["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "dvl_scale", "accel_bias"]);
    sc.filter.states = sc.filter.layout.size;
    sc.dvl.misalignment = [0.0; 3];
    if let Some(v) = std::env::var("DIAG_NOISE").ok().and_then(|s| s.parse().ok()) {
        sc.dvl.noise_sigma = v;
    }
    let mut dvl0 = sc.dvl.clone();
    match std::env::var("DIAG_DVL_ZERO").as_deref() {
        Ok("offset") => dvl0.offset_sigma = 0.0,
        Ok("drift") => dvl0.drift_sigma = 0.0,
        Ok("noise") => dvl0.noise_sigma = 0.0,
        _ => (dvl0.offset_sigma, dvl0.drift_sigma, dvl0.noise_sigma) = (0.0, 0.0, 0.0),
    }
    let imu0 = ImuModel { gyro: ImuModel::PERFECT.gyro, accel: ImuModel::PERFECT.accel };
    let tr = truth(&sc);
    let only = std::env::var("DIAG_DVL_ZERO").is_ok();
    for start in [false, true] {
        for clean_dvl in [false, true] {
            for clean_imu in [false, true] {
                if only && (start || !clean_dvl || clean_imu) {
                    continue;
                }
                let opt = RunOptions { truth_imu: clean_imu.then_some(imu0), truth_dvl: clean_dvl.then(|| dvl0.clone()), start_at_truth: start, oracle_linearization: std::env::var("DIAG_ORACLE").is_ok(), ..RunOptions::default() };
                let rs: Vec<RunResult> = (0..32u64).into_par_iter().map(|i| run_once(&sc, &tr, FilterKind::Joseph, 2026, i, &opt).expect("run")).collect();
                let e: Vec<(f64, f64)> = rs.iter().map(|r| (r.calibration.as_ref().unwrap().iter().find(|c| c.name == "dvl_scale").unwrap().value, r.true_dvl.2 * 100.0)).collect();
                let mean = e.iter().map(|x| x.0).sum::<f64>() / 32.0;
                let err = e.iter().map(|x| x.0 - x.1).sum::<f64>() / 32.0;
                println!("start at truth {start}, clean DVL {clean_dvl}, clean IMU {clean_imu}: mean estimate {mean:.4} %, mean error {err:.4} %, first {:.3?}", e.iter().take(4).map(|x| x.0).collect::<Vec<_>>());
            }
        }
    }
}

/// The heading σ after the 10-minute outage of scenarios/calibration.toml (32 runs, the
/// scenario's own filter: OC Jacobians, the calibration layout). The first pings after the
/// outage correct the velocity by metres a second; with FEJ's or OC's φ_U-column terms
/// applied at such a jump the filter took heading information the pings do not hold: σ_ψ fell
/// from 1.9° to 0.13° while the heading error stayed at 1.8° RMS (heading NEES 345 over the
/// first 5 minutes, 127 over the next). Past `nav::MAX_CONSTRAINED_JUMP` the step now takes
/// the plain Φ. Oracle: the truth of each run; the heading NEES (1 dof, (δψ)²/σ²_ψ) averaged
/// over the 10 minutes after the outage and the runs must stay below 4 (measured 2.0–2.1; a
/// plain EKF gives 1.7–1.8 there), and σ_ψ must not fall below half the RMS heading error.
#[test]
fn heading_sigma_after_the_outage_is_not_collapsed_by_the_constrained_jacobians() {
    let sc = scenario();
    let tr = truth(&sc);
    let opt = RunOptions { keep_rows: true, ..RunOptions::default() };
    let rs: Vec<RunResult> = (0..32u64).into_par_iter().map(|i| run_once(&sc, &tr, FilterKind::Joseph, 2026, i, &opt).expect("run")).collect();
    let wrap = |a: f64| (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    let (mut nees, mut e2, mut var, mut n) = (0.0, 0.0, 0.0, 0usize);
    for x in &rs {
        for (k, row) in x.rows.iter().enumerate() {
            let t = x.epochs[k].t;
            if !(3600.0..4200.0).contains(&t) {
                continue;
            }
            let dpsi = wrap(row.est_euler.0 - row.true_euler.0);
            nees += dpsi * dpsi / row.var_heading;
            e2 += dpsi * dpsi;
            var += row.var_heading;
            n += 1;
        }
    }
    assert!(n > 32 * 500, "{n} epochs after the outage");
    let (nees, rms, sigma) = (nees / n as f64, (e2 / n as f64).sqrt().to_degrees(), (var / n as f64).sqrt().to_degrees());
    println!("10 min after the outage: heading NEES {nees:.2} (1 expected), RMS δψ {rms:.3}°, RMS σ_ψ {sigma:.3}°");
    assert!(nees < 4.0, "heading NEES {nees:.1} after the outage: the heading σ collapsed (RMS error {rms:.2}°, σ {sigma:.3}°)");
    assert!(sigma > 0.5 * rms, "σ_ψ {sigma:.3}° against an RMS heading error of {rms:.3}°");
}

/// Diagnostic (prints, asserts nothing): the 2 h check's NEES against time, in 300 s bins —
/// the mean over runs and epochs, the smallest and largest epoch mean, the share of epochs
/// below / above the 99 % interval; the heading NEES (1 dof, (δψ)²/σ²_ψ), the RMS heading
/// error and the mean σ_ψ, and the horizontal RMS error against the mean σ. `DIAG_TRUTH_IMU` changes the simulated IMU only (the filter
/// keeps the scenario's): `matched` = what the filter assumes (one Markov process of σ² = b² +
/// σ_m² and the Markov time per axis, no scale factors), `markov` = the same with the scale
/// factors kept, `noscale` = the scenario's without its scale factors. `DIAG_FILTER_IMU=matched`
/// makes the scenario itself (truth and filter) the matched IMU. `DIAG_RUNS` (32),
/// `DIAG_LAYOUT=without` (no DVL calibration states), `DIAG_LAYOUT=onebias` (the IMU bias as
/// one Markov state per axis, [`ONE_STATE_BIAS`]), `DIAG_T` the duration.
#[test]
#[ignore = "diagnostic printout"]
fn diagnostic_nees_profile() {
    use auvnav::ins::imu_model::Triad;
    let mut sc = match std::env::var("DIAG_T").ok().and_then(|s| s.parse().ok()) {
        Some(t) => short(t),
        None => scenario(),
    };
    match std::env::var("DIAG_LAYOUT").as_deref() {
        Ok("without") => {
            sc.filter.layout = without_dvl_calibration(&sc.filter.layout);
            sc.filter.misalignment_sigma = 0.0;
        }
        Ok("onebias") => sc.filter.layout = layout(&ONE_STATE_BIAS),
        _ => {}
    }
    sc.filter.states = sc.filter.layout.size;
    let markov = |t: Triad| Triad { bias: 0.0, markov_sigma: (t.bias * t.bias + t.markov_sigma * t.markov_sigma).sqrt(), ..t };
    let noscale = |t: Triad| Triad { scale_factor: 0.0, ..t };
    if std::env::var("DIAG_FILTER_IMU").as_deref() == Ok("matched") {
        sc.imu.gyro = noscale(markov(sc.imu.gyro));
        sc.imu.accel = noscale(markov(sc.imu.accel));
    }
    let mut imu = sc.imu;
    match std::env::var("DIAG_TRUTH_IMU").as_deref() {
        Ok("matched") => (imu.gyro, imu.accel) = (noscale(markov(imu.gyro)), noscale(markov(imu.accel))),
        Ok("markov") => imu = bias_as_the_filter_models_it(sc.clone()).imu,
        Ok("noscale") => (imu.gyro, imu.accel) = (noscale(imu.gyro), noscale(imu.accel)),
        _ => {}
    }
    let count: u64 = std::env::var("DIAG_RUNS").ok().and_then(|s| s.parse().ok()).unwrap_or(32);
    let tr = truth(&sc);
    let opt = RunOptions { keep_rows: true, truth_imu: Some(imu), ..RunOptions::default() };
    let rs: Vec<RunResult> = (0..count).into_par_iter().map(|i| run_once(&sc, &tr, FilterKind::Joseph, 2026, i, &opt).expect("run")).collect();
    let (mean, lo, hi) = nees_profile(&rs);
    let r = rs.len() as f64;
    let n = mean.len();
    let wrap = |a: f64| (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    println!("{count} runs, 99 % interval of one epoch's mean NEES [{lo:.3}, {hi:.3}]; heading NEES interval [{:.3}, {:.3}]", chi2_quantile(0.005, count as usize) / r, chi2_quantile(0.995, count as usize) / r);
    println!("   bin (s) | mean NEES | min..max epoch mean | below | above | heading NEES | RMS δψ, mean σ_ψ (deg) | RMS horiz. err | mean σ_h (m) | DVL pings used");
    let bin = 300;
    for b0 in (0..n).step_by(bin) {
        let ks = b0..(b0 + bin).min(n);
        let m: Vec<f64> = ks.clone().map(|k| mean[k]).collect();
        let avg = m.iter().sum::<f64>() / m.len() as f64;
        let below = m.iter().filter(|&&x| x < lo).count() as f64 / m.len() as f64;
        let above = m.iter().filter(|&&x| x > hi).count() as f64 / m.len() as f64;
        let (mut hn, mut e2, mut s2, mut used, mut p2, mut sp) = (0.0, 0.0, 0.0, 0usize, 0.0, 0.0);
        for k in ks.clone() {
            for x in &rs {
                let row = &x.rows[k];
                let dpsi = wrap(row.est_euler.0 - row.true_euler.0);
                hn += dpsi * dpsi / row.var_heading;
                p2 += dpsi * dpsi;
                sp += row.var_heading.sqrt();
                e2 += row.out.err_n.powi(2) + row.out.err_e.powi(2);
                s2 += row.out.var_n + row.out.var_e;
                used += (row.out.status == auvnav::sim::closed_loop::Status::Updated) as usize;
            }
        }
        let c = (m.len() as f64) * r;
        println!(
            "{:>5}–{:<5} | {avg:9.3} | {:6.3}..{:<6.3} | {:4.0} % | {:4.0} % | {:12.3} | {:8.3}, {:<8.3} | {:14.2} | {:12.2} | {:.0} %",
            rs[0].epochs[ks.start].t,
            rs[0].epochs[ks.end - 1].t,
            m.iter().cloned().fold(f64::INFINITY, f64::min),
            m.iter().cloned().fold(0.0, f64::max),
            below * 100.0,
            above * 100.0,
            hn / c,
            (p2 / c).sqrt().to_degrees(),
            (sp / c).to_degrees(),
            (e2 / c).sqrt(),
            (s2 / c).sqrt(),
            used as f64 / c * 100.0
        );
    }
    let skip = 60;
    let inside = mean[skip..].iter().filter(|&&m| m >= lo && m <= hi).count() as f64 / (n - skip) as f64;
    println!("after the first minute: mean NEES {:.3}, {:.1} % of epochs inside", mean[skip..].iter().sum::<f64>() / (n - skip) as f64, inside * 100.0);
}
