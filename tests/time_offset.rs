//! The DVL–IMU clock-offset state (`filter.states` block `time_offset`, crate::aiding::dvl,
//! "Clock offset"; docs/calibration.md, "The DVL–IMU clock offset"):
//! (a) its H column against finite differences of the truth velocity shifted in time;
//! (b) a Monte Carlo of scenarios/time-offset.toml (a DVL stamping 0.3 s late): the estimate
//!     against the truth within its σ (binomial intervals of the 1σ/2σ fractions), the
//!     position NEES in its χ² interval, and the same runs without the block;
//! (c) the refusals (exit 2 naming the key), and the estimate in `process` and `simulate`'s
//!     summary.json.

mod common;

use common::binomial_interval;
use auvnav::aiding::dvl::{body_velocity_rate, time_offset_h};
use auvnav::earth::Wgs84;
use auvnav::filters::{chi2_quantile, FilterKind};
use auvnav::ins::{earth_rate_n, specific_force_n, transport_rate_n, NavState};
use auvnav::nav::layout::StateLayout;
use auvnav::sim::closed_loop::{run_once, truth, RunOptions, RunResult};
use auvnav::sim::scenario::Scenario;
use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;
use std::path::PathBuf;
use std::process::Command;

const TRUE_OFFSET: f64 = 0.3;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scenario() -> Scenario {
    Scenario::from_file(&root().join("scenarios/time-offset.toml")).expect("scenario")
}

/// (a) a_b = d/dt (C_n^b v^n) from the navigation equations (body_velocity_rate, at the
/// specific force and body rate the trajectory's IMU senses) against the central difference
/// of the trajectory's own body-frame velocity C_n^b(t) v^n(t) at t ± ε, and H_δτ against the
/// difference of the measurement z(τ) = V(t) − C_b^n(t) v_b(t − τ) of a ping τ late (a
/// residual offset δτ = τ): ∂z/∂τ at τ = 0. Along the scenario's speed changes and
/// coordinated turns (roll), and through a depth change (pitch) of a second profile.
#[test]
fn h_column_is_the_derivative_of_the_time_shifted_velocity() {
    let earth = Wgs84;
    let sc = scenario();
    let climbing = Scenario::from_str(
        &std::fs::read_to_string(root().join("scenarios/time-offset.toml"))
            .unwrap()
            .replacen("type = \"turn\"\nangle = \"90 deg\"\nrate = \"3 deg/s\"", "type = \"turn\"\nangle = \"90 deg\"\nrate = \"3 deg/s\"\n[[trajectory.segment]]\ntype = \"depth\"\nto = \"60 m\"\nduration = \"60 s\"\n[[trajectory.segment]]\ntype = \"turn\"\nangle = \"45 deg\"\nrate = \"3 deg/s\"", 1),
        "climbing",
    )
    .expect("climbing scenario");
    let (lat, lon, h) = (30f64.to_radians(), 120f64.to_radians(), -50.0);
    let mut checked = 0;
    for s in [&sc, &climbing] {
        let p = &s.profile;
        let mut t = 1.0;
        while t < p.duration - 1.0 {
            let k = p.kinematics(t);
            let nav = NavState { lat, lon, h, vel: k.vel, c_bn: k.c_bn };
            let c_nb = k.c_bn.transpose();
            let f_b = c_nb * specific_force_n(&earth, &nav, &k.vel_dot);
            let w_ib = k.w_nb_b + c_nb * (earth_rate_n(&earth, lat) + transport_rate_n(&earth, lat, h, &k.vel));
            let a_b = body_velocity_rate(&earth, &nav, &f_b, &w_ib, &Vector2::zeros());
            let eps = 1e-3;
            let vb = |t: f64| {
                let k = p.kinematics(t);
                k.c_bn.transpose() * k.vel
            };
            let fd = (vb(t + eps) - vb(t - eps)) / (2.0 * eps);
            // The trajectory's C_b^n and v^n are smooth: the central difference is good to
            // O(ε²) (≈1e-7 m/s² here); the scale is the acceleration's.
            assert!((a_b - fd).norm() <= 1e-6 + 1e-4 * fd.norm(), "{} t = {t}: a_b {a_b:?} vs {fd:?}", s.name);
            let col = time_offset_h(&k.c_bn, &a_b);
            let z = |tau: f64| {
                let v = k.c_bn * vb(t - tau);
                Vector2::new(k.vel.x - v.x, k.vel.y - v.y)
            };
            let dz = (z(eps) - z(-eps)) / (2.0 * eps);
            assert!((col - dz).norm() <= 1e-6 + 1e-4 * dz.norm(), "{} t = {t}: H {col:?} vs {dz:?}", s.name);
            if fd.norm() > 0.02 {
                checked += 1;
            }
            t += 0.7;
        }
    }
    // The comparison is not vacuous: many of the points accelerate (speed changes, turn entries).
    assert!(checked > 50, "{checked} points with an acceleration");
    // With a current c the relative velocity's rate differs by ω_nb × C_n^b c (d/dt of the
    // constant c seen from the turning body).
    let k = sc.profile.kinematics(200.0);
    let nav = NavState { lat, lon, h, vel: k.vel, c_bn: k.c_bn };
    let c_nb = k.c_bn.transpose();
    let f_b = c_nb * specific_force_n(&earth, &nav, &k.vel_dot);
    let w_in = earth_rate_n(&earth, lat) + transport_rate_n(&earth, lat, h, &k.vel);
    let w_ib = k.w_nb_b + c_nb * w_in;
    let c = Vector2::new(0.3, -0.2);
    let d = body_velocity_rate(&earth, &nav, &f_b, &w_ib, &c) - body_velocity_rate(&earth, &nav, &f_b, &w_ib, &Vector2::zeros());
    let w_nb = w_ib - c_nb * w_in;
    let want = w_nb.cross(&(c_nb * Vector3::new(c.x, c.y, 0.0)));
    assert!((d - want).norm() < 1e-12, "{d:?} vs {want:?}");
}

/// (a') The rate the engine uses (named layouts, crate::aiding::dvl, "Clock offset"): the
/// mean rate of the head velocity over the last ping interval T, ā = (v_h(t) − v_h(t − T))/T,
/// v_h = C_n^b v^n + ω_eb^b × l. Oracle: the trajectory's own head velocity shifted in time.
/// With noise-free data the model's residual r(t) = C_b^n [v_h(t − δt) + δt ā] − C_b^n v_h(t)
/// (δt = 0.3 s, T = 1 s, the scenario's lever arm) regressed on H = C_b^n ā over the
/// scenario's pings is the bias the model itself puts into δτ̂ (−0.0011 s, from ā's lag of T/2):
/// it must be below the standard error of the 32-run mean (σ/√32 ≈ 0.0023 s) of the check below.
/// For contrast, a rate lagged by a whole interval more ((v_h(t − T) − v_h(t − 2T))/T, a sign
/// or indexing slip) gives −0.033 s.
#[test]
fn interval_mean_rate_makes_no_bias_of_its_own() {
    let earth = Wgs84;
    let sc = scenario();
    let p = &sc.profile;
    let (lat, h) = (30f64.to_radians(), -50.0);
    let l = Vector3::new(0.0, 1.2, -0.4);
    let head = |t: f64| common::head_velocity(p, &earth, lat, h, &l, t);
    let (dt, tt) = (0.3, 1.0);
    let bias = |lag: f64| {
        let (mut num, mut den) = (0.0, 0.0);
        let mut t = 3.0;
        while t < p.duration {
            let c_bn = p.kinematics(t).c_bn;
            let a = (head(t - lag) - head(t - lag - tt)) / tt;
            let hcol = time_offset_h(&c_bn, &a);
            let rv = c_bn * (head(t - dt) + dt * a - head(t));
            num += hcol.x * rv.x + hcol.y * rv.y;
            den += hcol.norm_squared();
            t += tt;
        }
        // z = V − C v_used, so a residual r in v_used is −r in z; δτ̂'s bias is Σ Hᵀ(−r)/Σ|H|².
        -num / den
    };
    let (b, wrong) = (bias(0.0), bias(tt));
    eprintln!("model bias of δτ̂ with the interval-mean rate {b:+.5} s; lagged one interval more {wrong:+.5} s");
    assert!(b.abs() < 0.0023, "{b}");
    assert!(wrong.abs() > 3.0 * b.abs().max(1e-4), "{wrong} vs {b}");
}


fn runs(sc: &Scenario, count: u64) -> Vec<RunResult> {
    let tr = truth(sc);
    (0..count).into_par_iter().map(|i| run_once(sc, &tr, FilterKind::Joseph, 2027, i, &RunOptions::default()).expect("run")).collect()
}

/// Mean position NEES over runs at epoch `k`, and its 99 % interval for a consistent filter
/// (R · mean ~ χ²(2R)).
fn nees_at(runs: &[RunResult], k: usize) -> (f64, f64, f64) {
    let r = runs.len();
    let m = runs.iter().map(|x| x.epochs[k].nees).sum::<f64>() / r as f64;
    (m, chi2_quantile(0.005, 2 * r) / r as f64, chi2_quantile(0.995, 2 * r) / r as f64)
}

/// The `time_offset` estimates of `runs`: (δt̂ − δt)/σ for each, and the mean σ and error.
fn offset_errors(runs: &[RunResult]) -> (Vec<f64>, f64, f64, f64) {
    let mut z = Vec::new();
    let (mut s, mut e, mut e2) = (0.0, 0.0, 0.0);
    for r in runs {
        let cal = r.calibration.as_ref().expect("a named layout reports its calibration");
        let i = cal.iter().position(|c| c.name == "time_offset").expect("time_offset estimate");
        let c = cal[i];
        assert_eq!(c.unit, "s");
        assert_eq!(r.calibration_truth[i], TRUE_OFFSET);
        z.push((c.value - TRUE_OFFSET) / c.sigma);
        s += c.sigma;
        e += c.value - TRUE_OFFSET;
        e2 += (c.value - TRUE_OFFSET).powi(2);
    }
    let n = runs.len() as f64;
    (z, s / n, e / n, (e2 / n).sqrt())
}

fn without_block(sc: &Scenario) -> Scenario {
    let mut s = sc.clone();
    s.filter.layout = StateLayout::from_names(&["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "dvl_scale"]).unwrap();
    s.filter.states = s.filter.layout.size;
    s.filter.time_offset_sigma = 0.0;
    s
}

/// (b) 32 runs of scenarios/time-offset.toml (the DVL stamps 0.3 s late). Oracle: the
/// simulated truth, and the same scenario without the offset and without the block (the
/// baseline, same random numbers). With the block: the prior 0.5 s shrinks below 0.1 s, the
/// mean estimate is within 10 % of 0.3 s and the RMS error within 2σ; the position NEES at
/// the middle and the end is at most 1.3× the baseline's (the block removes what the offset
/// adds). Without the block (offset unmodelled) the NEES is printed (the optimism) and the DVL
/// NIS must exceed the modelled run's. The strict Gaussian check of the estimate is the
/// next test.
#[test]
fn monte_carlo_estimate_converges_and_the_state_restores_the_baseline_consistency() {
    const R: u64 = 32;
    let sc = scenario();
    assert_eq!(sc.dvl_clock_offset, TRUE_OFFSET);
    let with = runs(&sc, R);
    let (z, sigma_mean, bias, rms) = offset_errors(&with);
    let z2 = z.iter().map(|v| v * v).sum::<f64>() / R as f64;
    eprintln!("time offset: σ mean {sigma_mean:.4} s (prior 0.5 s), mean error {bias:+.4} s, RMS error {rms:.4} s, mean z² {z2:.2}");
    assert!(sigma_mean < 0.1, "σ {sigma_mean}");
    assert!(bias.abs() < 0.1 * TRUE_OFFSET, "mean error {bias}");
    assert!(rms < 2.0 * sigma_mean, "RMS error {rms} vs σ {sigma_mean}");
    let mut base = without_block(&sc);
    base.dvl_clock_offset = 0.0;
    let base_runs = runs(&base, R);
    let wo = runs(&without_block(&sc), R);
    let n = with[0].epochs.len();
    for k in [n / 2, n - 1] {
        let (m, lo, hi) = nees_at(&with, k);
        let (b, _, _) = nees_at(&base_runs, k);
        let (w, _, _) = nees_at(&wo, k);
        eprintln!("position NEES at t = {} s (99 % interval of a consistent filter {lo:.2} … {hi:.2}): with the block {m:.2}, baseline (no offset, no block) {b:.2}, offset without the block {w:.2}", with[0].epochs[k].t);
        assert!(m <= 1.3 * b, "NEES with the block {m} vs baseline {b}");
    }
    let nis = |rs: &[RunResult]| {
        let (s, c) = rs.iter().flat_map(|r| r.update_nis.iter()).fold((0.0, 0usize), |(s, c), (_, v)| (s + v, c + 1));
        s / c as f64
    };
    let (nis_with, nis_without) = (nis(&with), nis(&wo));
    eprintln!("DVL NIS mean (2 dof): with the block {nis_with:.3}, without {nis_without:.3}");
    assert!(nis_without > nis_with, "NIS without {nis_without} vs with {nis_with}");
}

/// (b, strict) The Gaussian consistency of the estimate over 32 runs: for a consistent filter
/// z = (δt̂ − δt)/σ is N(0, 1), so the count of |z| ≤ 1 is Binomial(32, 0.683), of |z| ≤ 2
/// Binomial(32, 0.954), Σz² is χ²(32), and the position NEES (mean over runs) lies in its χ²
/// interval at the middle and the end, and at ≥ 97 % of the epochs after the first minute.
/// Oracle: the simulated truth. It failed before session 10 (mean z² 2.27, the estimate
/// 0.016 s low; position NEES ≈ 4.8): the last IMU pair's noise in H, and the held velocity of
/// H's DVL columns, which did not follow the speed changes (docs/calibration.md, "The DVL–IMU
/// clock offset").
#[test]
fn monte_carlo_estimate_is_gaussian_consistent() {
    const R: u64 = 32;
    let with = runs(&scenario(), R);
    let (z, ..) = offset_errors(&with);
    let within = |m: f64| z.iter().filter(|v| v.abs() <= m).count() as u64;
    let z2: f64 = z.iter().map(|v| v * v).sum();
    let (lo1, hi1) = binomial_interval(R, 0.6827);
    let (lo2, hi2) = binomial_interval(R, 0.9545);
    let (c_lo, c_hi) = (chi2_quantile(0.005, R as usize), chi2_quantile(0.995, R as usize));
    eprintln!("Σz² = {z2:.1} (99 %: {c_lo:.1} … {c_hi:.1}), within 1σ {} ({lo1} … {hi1}), 2σ {} ({lo2} … {hi2}) of {R}", within(1.0), within(2.0));
    assert!((lo1..=hi1).contains(&within(1.0)));
    assert!((lo2..=hi2).contains(&within(2.0)));
    assert!(z2 >= c_lo && z2 <= c_hi);
    let n = with[0].epochs.len();
    for k in [n / 2, n - 1] {
        let (m, lo, hi) = nees_at(&with, k);
        assert!(m >= lo && m <= hi, "NEES {m} at epoch {k} not in {lo} … {hi}");
    }
    let late: Vec<usize> = (0..n).filter(|&k| with[0].epochs[k].t >= 60.0).collect();
    let inside = late.iter().filter(|&&k| {
        let (m, lo, hi) = nees_at(&with, k);
        m >= lo && m <= hi
    });
    let frac = inside.count() as f64 / late.len() as f64;
    eprintln!("position NEES inside its 99 % interval at {:.1} % of the epochs after 60 s", 100.0 * frac);
    assert!(frac >= 0.97, "{frac}");
}

fn auvnav(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_auvnav")).args(args).output().unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("time-offset");
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// (c) Refusals, through the binary: each exits 2 with the key named on stderr.
#[test]
fn bad_time_offset_keys_exit_2_naming_the_key() {
    let base = std::fs::read_to_string(root().join("scenarios/time-offset.toml")).unwrap();
    for (i, (text, key)) in [
        // A σ in a unit that is not a time.
        // (The deserialiser names the line and the unit problem, as for every quantity.)
        (base.replace("sigma = \"0.5 s\"", "sigma = \"0.5 m\""), "a length but a time is expected"),
        // Out of range.
        (base.replace("sigma = \"0.5 s\"", "sigma = \"50 s\""), "filter.time_offset.sigma"),
        (base.replace("sigma = \"0.5 s\"", "sigma = \"0 s\""), "filter.time_offset.sigma"),
        // The block without its table, the table without the block.
        (base.replace("[filter.time_offset]\nsigma = \"0.5 s\"", ""), "filter.time_offset"),
        (base.replace(", \"time_offset\"]", "]"), "filter.time_offset"),
        // An unknown key in the table.
        (base.replace("sigma = \"0.5 s\"", "sigma = \"0.5 s\"\nrandom_walk = \"1 s\""), "random_walk"),
        // The simulated clock offset out of range.
        (base.replace("clock_offset = \"0.3 s\"", "clock_offset = \"9 s\""), "dvl.clock_offset"),
    ]
    .into_iter()
    .enumerate()
    {
        let p = tmp(&format!("bad{i}.toml"));
        std::fs::write(&p, &text).unwrap();
        let o = auvnav(&["simulate", p.to_str().unwrap(), "--runs", "1", "--out", tmp(&format!("out-bad{i}")).to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "case {i} ({key}): {err}");
        assert!(err.contains(key), "case {i}: {key} not in {err}");
    }
}

fn logs_config(name: &str, extra_dvl: &str, filter: &str) -> PathBuf {
    let ex = root().join("examples/logs");
    let text = std::fs::read_to_string(ex.join("config.toml"))
        .unwrap()
        .replace("\"imu.csv\"", &format!("{:?}", ex.join("imu.csv")))
        .replace("\"dvl.csv\"", &format!("{:?}", ex.join("dvl.csv")))
        .replace("\"depth.csv\"", &format!("{:?}", ex.join("depth.csv")))
        .replace("[dvl]", &format!("[dvl]\n{extra_dvl}"))
        .replace("[filter]", &format!("[filter]\n{filter}"));
    let p = tmp(&format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// `process logs`: the block's estimate in summary.json's `calibration` (value and σ in s,
/// the σ not above its prior); a process configuration refuses the simulation's
/// `dvl.clock_offset`.
#[test]
fn process_reports_the_offset_and_refuses_the_simulation_key() {
    let cfg = logs_config("named", "", "states = [\"nav\", \"gyro_bias\", \"dvl_offset\", \"dvl_drift_angle\", \"dvl_scale\", \"time_offset\"]\ntime_offset = { sigma = \"0.5 s\" }");
    let out = tmp("out-named");
    let _ = std::fs::remove_dir_all(&out);
    let o = auvnav(&["process", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success() || o.status.code() == Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let cal = s["calibration"].as_array().expect("calibration");
    let c = cal.iter().find(|c| c["name"] == "time_offset").unwrap_or_else(|| panic!("time_offset in {cal:?}"));
    assert_eq!(c["unit"], "s");
    let (v, sg) = (c["value"].as_f64().unwrap(), c["sigma"].as_f64().unwrap());
    assert!(v.is_finite() && sg > 0.0 && sg <= 0.5 + 1e-12, "{c}");
    let cfg = logs_config("clock", "clock_offset = \"0.3 s\"", "");
    let o = auvnav(&["process", cfg.to_str().unwrap(), "--out", tmp("out-clock").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("dvl.clock_offset"), "{err}");
}

/// `simulate`'s summary.json `calibration`: one row per estimated state with the truth; the
/// time offset's truth is the scenario's 0.3 s and its estimates (4 runs) lie within a few
/// σ of it. (A count layout writes no block: tests/golden_simulate.rs.)
#[test]
fn simulate_summary_reports_each_calibration_against_its_truth() {
    let out = tmp("out-sim");
    let _ = std::fs::remove_dir_all(&out);
    let sc = root().join("scenarios/time-offset.toml");
    let o = auvnav(&["simulate", sc.to_str().unwrap(), "--runs", "4", "--seed", "3", "--out", out.to_str().unwrap()]);
    assert!(o.status.success() || o.status.code() == Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let cal = &s["calibration"];
    assert_eq!(cal["dvl_clock_offset_s"], TRUE_OFFSET);
    let rows = cal["states"].as_array().expect("states");
    let names: Vec<&str> = rows.iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["gyro_bias_x", "gyro_bias_y", "gyro_bias_z", "dvl_offset", "dvl_drift_angle", "dvl_scale", "time_offset"]);
    let t = &rows[6];
    assert_eq!(t["runs"], 4);
    assert_eq!(t["truth_mean"], TRUE_OFFSET);
    let (mean, sigma, rms) = (t["estimate_mean"].as_f64().unwrap(), t["sigma_rms"].as_f64().unwrap(), t["error_rms"].as_f64().unwrap());
    // The mean of 4 estimates: its error has σ/2 for a consistent filter; 4σ/2 is a loose bound.
    assert!((mean - TRUE_OFFSET).abs() < 2.0 * sigma, "{t}");
    assert!(rms > 0.0 && rms < 4.0 * sigma, "{t}");
    for r in rows {
        assert!(r["truth_mean"].as_f64().is_some() && r["sigma_rms"].as_f64().unwrap() > 0.0, "{r}");
    }
}

/// Diagnostic (ignored): one Monte Carlo of scenarios/time-offset.toml with knobs from the
/// environment, printing the time-offset estimate against the truth and the position NEES.
/// `DIAG_STATES` (comma list of blocks; default the scenario's), `DIAG_OFFSET` (the simulated
/// clock offset, s; default 0.3), `DIAG_RUNS` (32), `DIAG_TRUTH_IMU` (comma list of the
/// simulated IMU's errors to zero: `gyro_white`, `accel_white`, `gyro_bias`, `accel_bias`,
/// `scale`, or `markov` for the bias simulated as the one-state filter models it; the filter
/// keeps the scenario's model), `DIAG_START_TRUTH=1`, `DIAG_ORACLE=1`.
#[test]
#[ignore = "diagnostic: prints, asserts nothing"]
fn diagnostic_time_offset_monte_carlo() {
    let env = |k: &str| std::env::var(k).ok().filter(|s| !s.is_empty());
    let mut sc = scenario();
    if let Some(s) = env("DIAG_STATES") {
        let names: Vec<&str> = s.split(',').map(str::trim).collect();
        sc.filter.layout = StateLayout::from_names(&names).unwrap();
        sc.filter.states = sc.filter.layout.size;
        if sc.filter.layout.time_offset.is_none() {
            sc.filter.time_offset_sigma = 0.0;
        }
    }
    if let Some(c) = env("DIAG_COUNT") {
        sc.filter.layout = if c == "13" { StateLayout::SEED } else { StateLayout::EXTENDED };
        sc.filter.states = sc.filter.layout.size;
        sc.filter.time_offset_sigma = 0.0;
    }
    if let Some(j) = env("DIAG_JAC") {
        sc.filter.jacobians = auvnav::ins::error_model::Jacobians::parse(&j).unwrap();
    }
    sc.dvl_clock_offset = env("DIAG_OFFSET").map(|s| s.parse().unwrap()).unwrap_or(TRUE_OFFSET);
    let r: u64 = env("DIAG_RUNS").map(|s| s.parse().unwrap()).unwrap_or(32);
    let mut opt = RunOptions { start_at_truth: env("DIAG_START_TRUTH").is_some(), oracle_linearization: env("DIAG_ORACLE").is_some(), ..RunOptions::default() };
    if let Some(z) = env("DIAG_TRUTH_IMU") {
        let mut m = sc.imu;
        for w in z.split(',') {
            match w.trim() {
                "gyro_white" => m.gyro.white = 0.0,
                "accel_white" => m.accel.white = 0.0,
                "gyro_bias" => (m.gyro.bias, m.gyro.markov_sigma) = (0.0, 0.0),
                "accel_bias" => (m.accel.bias, m.accel.markov_sigma) = (0.0, 0.0),
                "scale" => (m.gyro.scale_factor, m.accel.scale_factor) = (0.0, 0.0),
                "all" => m = auvnav::ins::imu_model::ImuModel::PERFECT,
                "markov" => {
                    for t in [&mut m.gyro, &mut m.accel] {
                        t.markov_sigma = t.bias.hypot(t.markov_sigma);
                        t.bias = 0.0;
                    }
                }
                o => panic!("DIAG_TRUTH_IMU: {o}"),
            }
        }
        opt.truth_imu = Some(m);
    }
    if let Some(z) = env("DIAG_TRUTH_DVL") {
        let mut d = sc.dvl.clone();
        for w in z.split(',') {
            match w.trim() {
                "noise" => d.noise_sigma = 1e-9,
                "offset" => d.offset_sigma = 0.0,
                "drift" => d.drift_sigma = 0.0,
                "scale" => d.scale_sigma = 0.0,
                o => panic!("DIAG_TRUTH_DVL: {o}"),
            }
        }
        opt.truth_dvl = Some(d);
    }
    opt.keep_rows = true;
    let tr = truth(&sc);
    let rs: Vec<RunResult> = (0..r).into_par_iter().map(|i| run_once(&sc, &tr, FilterKind::Joseph, 2027, i, &opt).expect("run")).collect();
    if sc.filter.layout.time_offset.is_some() {
        let mut z = Vec::new();
        let (mut s, mut e, mut e2) = (0.0, 0.0, 0.0);
        for x in &rs {
            let cal = x.calibration.as_ref().unwrap();
            let i = cal.iter().position(|c| c.name == "time_offset").unwrap();
            let err = cal[i].value - x.calibration_truth[i];
            z.push(err / cal[i].sigma);
            s += cal[i].sigma;
            e += err;
            e2 += err * err;
        }
        let n = r as f64;
        let (m, sd) = (e / n, (e2 / n - (e / n).powi(2)).max(0.0).sqrt());
        let z2 = z.iter().map(|v| v * v).sum::<f64>();
        let w1 = z.iter().filter(|v| v.abs() <= 1.0).count();
        let w2 = z.iter().filter(|v| v.abs() <= 2.0).count();
        eprintln!("DIAG time offset {:+.3} s: mean error {m:+.5} s (± {:.5}), sd {sd:.5} s, σ mean {:.5} s, Σz² {z2:.1} (mean {:.2}), within 1σ {w1}, 2σ {w2} of {r}", sc.dvl_clock_offset, sd / n.sqrt(), s / n, z2 / n);
    }
    let ne = rs[0].epochs.len();
    let (lo, hi) = (chi2_quantile(0.005, 2 * r as usize) / r as f64, chi2_quantile(0.995, 2 * r as usize) / r as f64);
    let mut inside = 0;
    let mut counted = 0;
    let mut sum = 0.0;
    let mut prof = String::new();
    for k in 0..ne {
        let (m, ..) = nees_at(&rs, k);
        if rs[0].epochs[k].t >= 60.0 {
            counted += 1;
            sum += m;
            if m >= lo && m <= hi {
                inside += 1;
            }
        }
        if k % 60 == 59 || k == ne / 2 || k == ne - 1 {
            prof += &format!(" {:.0}:{m:.2}", rs[0].epochs[k].t);
        }
    }
    let mut hp = String::new();
    for k in (59..ne).step_by(60) {
        let (mut hn, mut e2, mut v) = (0.0, 0.0, 0.0);
        for x in &rs {
            let row = &x.rows[k];
            let e = (row.est_euler.0 - row.true_euler.0 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            hn += e * e / row.var_heading;
            e2 += e * e;
            v += row.var_heading;
        }
        let n = rs.len() as f64;
        hp += &format!(" {:.0}:{:.2}({:.3}°/{:.3}°)", rs[0].epochs[k].t, hn / n, (e2 / n).sqrt().to_degrees(), (v / n).sqrt().to_degrees());
    }
    eprintln!("DIAG heading NEES (RMS error / RMS σ):{hp}");
    let (nis_s, nis_c) = rs.iter().flat_map(|x| x.update_nis.iter()).fold((0.0, 0usize), |(s, c), (_, v)| (s + v, c + 1));
    eprintln!("DIAG position NEES (interval {lo:.2} … {hi:.2}): mean after 60 s {:.2}, {:.1} % of epochs inside; profile{prof}; DVL NIS mean {:.3}", sum / counted as f64, 100.0 * inside as f64 / counted as f64, nis_s / nis_c as f64);
}
