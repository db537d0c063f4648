//! The calibration blocks `dvl_misalignment` and `time_offset` with per-beam DVL updates
//! (crate::aiding::beams, "Calibration states"):
//! (a) the per-beam H columns of both blocks, and the seed columns with a non-zero m̂ and δt̂,
//!     against central differences of a nonlinear beam model written out here (the truth's
//!     head velocity along a curved path in time, turned by exp(−[m×]), the DVL errors
//!     applied forwards, projected on each beam), for several attitudes, velocities and rates;
//! (b) Monte Carlo runs in which every ping is a per-beam update (beam 4 lost for the whole
//!     run, `min_beams_for_3d = 4`: three beams, two components with the vertical
//!     eliminated): scenarios/calibration.toml's 0.5° yaw misalignment and
//!     scenarios/time-offset.toml's 0.3 s clock offset estimated within their σ (Σ(e/σ)² in
//!     the 99 % χ² interval, binomial 1σ/2σ counts), the position NEES in its χ² interval;
//!     and both blocks at once (the clock-offset scenario with a yaw misalignment added).

mod common;

use common::binomial_interval;
use auvnav::aiding::beams::{apply_dvl_errors, beam_innovation, BeamClock, BeamsSpec, Vertical};
use auvnav::earth::Wgs84;
use auvnav::filters::{chi2_quantile, FilterKind};
use auvnav::ins::corrections::Corrections;
use auvnav::ins::error_model::idx;
use auvnav::ins::{dcm_from_euler, earth_rate_n, rot_exp, NavState};
use auvnav::sim::closed_loop::{run_once, truth, RunOptions, RunResult};
use auvnav::sim::scenario::Scenario;
use nalgebra::Vector3;
use rayon::prelude::*;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn directions() -> Vec<Vector3<f64>> {
    let s: BeamsSpec = toml::from_str("angle = \"30 deg\"\nazimuth = \"10 deg\"").unwrap();
    s.model(0.01).unwrap().directions_d()
}

/// The computed state for a true state and an error x (the filter's convention, as the unit
/// test of crate::aiding::beams: v̂ = v + δv, Ĉ_b^n = (I − [φ×]) C_b^n).
fn perturbed(truth: &NavState, x: &[f64; 13]) -> NavState {
    let phi = Vector3::new(x[idx::PHI_E], x[idx::PHI_N], x[idx::PHI_U]);
    let vel = truth.vel + Vector3::new(x[idx::VE], x[idx::VN], 0.0);
    NavState { vel, c_bn: rot_exp(&(-phi)) * truth.c_bn, ..*truth }
}

/// (a) H of the misalignment δm = m − m̂ and of the clock offset δτ = δt − δt̂ against central
/// differences of the truth's beam velocities in m and δt. The oracle's beam model: the head
/// velocity the truth has at time t − s, v_h(t − s) = v_h + a (−s) + ½ b s² (v_h from the state
/// at t: C_n^b v^n + ω_eb^b × l; a curved path, b ≠ 0, where δt̂ = 0, a straight one where
/// δt̂ ≠ 0: the first-order model the engine predicts with, v̂_h − δt̂ ā, is then exact), in DVL
/// axes exp(−[m×]) v_h(t − δt), the seed's errors applied forwards (apply_dvl_errors, the
/// corrections' values: the DVL-error residuals are zero), m_i = u_i · v′. At m = m̂, δt = δt̂
/// the innovation is zero; H = −∂m_i/∂(m, δt) (z = m̂_i − m_i). Both treatments of the
/// vertical (the elimination's Qᵀ depends on the prediction only, so it applies to the
/// columns as to z), three attitudes/velocities/rates, m̂ = 0 and m̂ of about 0.5°. The seed
/// columns (velocity, attitude) are checked too at m̂ ≠ 0, δt̂ ≠ 0: the prediction's
/// pull-back through exp(−[m̂×]). Tolerance: 1e-6 relative (floor 1e-8 absolute).
#[test]
fn calibration_columns_match_finite_differences_of_the_beam_model() {
    let dirs = directions();
    let lever = Vector3::new(0.3, 1.2, -0.4);
    let mut checked = 0;
    let cases = [
        // (ψ, θ, γ, v^n, ω_ib^b, a, b, m̂, δt̂, corrections)
        (0.4, 0.05, -0.1, Vector3::new(0.8, 1.3, 0.05), Vector3::new(0.01, -0.02, 0.05), Vector3::new(0.05, 0.12, -0.02), Vector3::new(0.01, -0.03, 0.004), Vector3::zeros(), 0.0, Corrections { dvl_offset: 0.01, drift_angle: 0.02, scale: 0.003, ..Default::default() }),
        (-2.0, -0.2, 0.3, Vector3::new(-1.5, 0.2, -0.1), Vector3::new(-0.03, 0.01, -0.04), Vector3::new(-0.1, 0.02, 0.03), Vector3::new(-0.02, 0.01, 0.0), Vector3::new(0.004, -0.006, 0.0087), 0.0, Corrections::default()),
        (1.2, 0.1, 0.05, Vector3::new(1.7, -0.9, 0.2), Vector3::new(0.002, 0.003, 0.052), Vector3::new(0.08, -0.15, 0.01), Vector3::zeros(), Vector3::new(-0.003, 0.002, -0.0087), 0.25, Corrections { dvl_offset: -0.005, drift_angle: -0.01, scale: -0.002, ..Default::default() }),
    ];
    for (psi, pitch, roll, vel, w, a, b, m_hat, dt_hat, corr0) in cases {
        let corr = Corrections { dvl_misalignment: m_hat, ..corr0 };
        let nav = NavState { lat: 0.7, lon: 0.1, h: -50.0, vel, c_bn: dcm_from_euler(psi, pitch, roll) };
        let c_nb = nav.c_bn.transpose();
        let v_h = c_nb * nav.vel + (w - c_nb * earth_rate_n(&Wgs84, nav.lat)).cross(&lever);
        // The truth's beams for misalignment m and clock offset δt.
        let meas = |m: Vector3<f64>, dt: f64| -> Vec<f64> {
            let v = v_h - dt * a + 0.5 * dt * dt * b;
            let vp = apply_dvl_errors(&(rot_exp(&(-m)) * v), corr.dvl_offset, corr.drift_angle, corr.scale);
            dirs.iter().map(|u| u.dot(&vp)).collect()
        };
        let clock = Some(BeamClock { offset: dt_hat, rate: a });
        let locked = |m: Vec<f64>| -> Vec<(Vector3<f64>, f64)> { dirs.iter().take(3).cloned().zip(m.into_iter()).collect() };
        for vertical in [Vertical::Inflate(0.0), Vertical::Eliminate] {
            // The DVL-error columns at the prediction's own velocity v_h − δt̂ ā (the linearisation
            // point the differences are taken at; the navigator passes its held velocity).
            let held = Some(v_h - dt_hat * a);
            let z = |nav: &NavState, m: Vector3<f64>, dt: f64| beam_innovation(&Wgs84, nav, &locked(meas(m, dt)), &corr, &w, &lever, 0.01, vertical, clock, held).unwrap();
            let at = z(&nav, m_hat, dt_hat);
            assert!(at.z.norm() < 1e-12, "the prediction is the truth's at m = m̂, δt = δt̂: {}", at.z);
            let close = |fd: f64, h: f64, what: &str| {
                assert!((fd - h).abs() <= 1e-6 * h.abs().max(1e-2), "{what}: FD {fd} vs H {h} (ψ {psi}, {vertical:?})");
            };
            let step = 1e-6;
            for j in 0..3 {
                let mut e = Vector3::zeros();
                e[j] = step;
                let fd = (z(&nav, m_hat + e, dt_hat).z - z(&nav, m_hat - e, dt_hat).z) / (2.0 * step);
                for i in 0..at.z.len() {
                    close(fd[i], at.h_mis[(i, j)], &format!("δm_{j} row {i}"));
                    checked += 1;
                }
            }
            let fd = (z(&nav, m_hat, dt_hat + step).z - z(&nav, m_hat, dt_hat - step).z) / (2.0 * step);
            for i in 0..at.z.len() {
                close(fd[i], at.h_tau[i], &format!("δτ row {i}"));
                checked += 1;
            }
            // The seed columns at this m̂ and δt̂: the measurement fixed, the state perturbed.
            let fixed = locked(meas(m_hat, dt_hat));
            for jx in [idx::VE, idx::VN, idx::PHI_E, idx::PHI_N, idx::PHI_U] {
                let mut x = [0.0; 13];
                x[jx] = step;
                let zp = beam_innovation(&Wgs84, &perturbed(&nav, &x), &fixed, &corr, &w, &lever, 0.01, vertical, clock, None).unwrap().z;
                x[jx] = -step;
                let zm = beam_innovation(&Wgs84, &perturbed(&nav, &x), &fixed, &corr, &w, &lever, 0.01, vertical, clock, None).unwrap().z;
                let fd = (zp - zm) / (2.0 * step);
                for i in 0..at.z.len() {
                    // The attitude's FD has the φ-convention's own second-order terms (≈1e-8).
                    assert!((fd[i] - at.h[(i, jx)]).abs() <= 1e-7, "state {jx} row {i}: FD {} vs H {}", fd[i], at.h[(i, jx)]);
                }
            }
        }
        // Without a clock the δτ column is zero and the prediction is not moved.
        let none = beam_innovation(&Wgs84, &nav, &locked(meas(m_hat, 0.0)), &corr, &w, &lever, 0.01, Vertical::Eliminate, None, None).unwrap();
        assert!(none.h_tau.iter().all(|&x| x == 0.0) && none.z.norm() < 1e-12);
    }
    assert!(checked >= 3 * 2 * 4 * 2, "{checked}");
}

/// `[dvl.beams]` with beam 4 lost for the whole run and `min_beams_for_3d = 4`: every ping
/// with lock is a per-beam update of three beams.
fn per_beam_only(path: &str, name: &str) -> Scenario {
    let beams = "[dvl.beams]\nangle = \"30 deg\"\nsigma = \"0.01 m/s\"\nmin_beams_for_3d = 4\n[[dvl.beams.outage]]\nbeams = [4]\nstart = \"0 s\"\nend = \"100000 s\"\n\n[depth_sensor]";
    let text = std::fs::read_to_string(root().join(path)).unwrap().replace("[depth_sensor]", beams);
    Scenario::from_str(&text, name).unwrap()
}

fn runs(sc: &Scenario, count: u64) -> Vec<RunResult> {
    let tr = truth(sc);
    (0..count).into_par_iter().map(|i| run_once(sc, &tr, FilterKind::Joseph, 2026, i, &RunOptions::default()).expect("run")).collect()
}

/// (δ̂ − δ)/σ of calibration `name` in each run (truth: the run's `calibration_truth`).
fn normalised(runs: &[RunResult], name: &str) -> Vec<(f64, f64)> {
    runs.iter()
        .map(|r| {
            let cal = r.calibration.as_ref().expect("a named layout");
            let i = cal.iter().position(|c| c.name == name).expect("estimated");
            ((cal[i].value - r.calibration_truth[i]) / cal[i].sigma, cal[i].sigma)
        })
        .collect()
}


/// Σz², the counts within 1σ and 2σ, their intervals and the χ² interval, printed; asserted
/// when `strict` (else only Σz² below the χ² interval's top and the 2σ count: a state whose
/// truth is 0 and which the run barely observes).
fn check(name: &str, z: &[(f64, f64)], prior: f64, strict: bool) {
    let n = z.len() as u64;
    let s2: f64 = z.iter().map(|(v, _)| v * v).sum();
    let within = |k: f64| z.iter().filter(|(v, _)| v.abs() <= k).count() as u64;
    let (lo1, hi1) = binomial_interval(n, 0.6827);
    let (lo2, hi2) = binomial_interval(n, 0.9545);
    let (c_lo, c_hi) = (chi2_quantile(0.005, n as usize), chi2_quantile(0.995, n as usize));
    let sigma = z.iter().map(|x| x.1).sum::<f64>() / n as f64;
    let mean = z.iter().map(|x| x.0).sum::<f64>() / n as f64;
    println!(
        "{name}: Σ(e/σ)² {s2:.1} over {n} runs (99 %: {c_lo:.1} … {c_hi:.1}), mean e/σ {mean:+.2}, within 1σ {} ({lo1} … {hi1}), within 2σ {} ({lo2} … {hi2}), mean σ {sigma:.4} ({:.3} of the prior)",
        within(1.0),
        within(2.0),
        sigma / prior
    );
    if strict {
        assert!(s2 >= c_lo && s2 <= c_hi, "{name}: Σ(e/σ)² {s2:.1}");
        assert!((lo1..=hi1).contains(&within(1.0)), "{name}: {} within 1σ", within(1.0));
        assert!((lo2..=hi2).contains(&within(2.0)), "{name}: {} within 2σ", within(2.0));
    } else {
        assert!(s2 <= c_hi && within(2.0) >= lo2, "{name}: Σ(e/σ)² {s2:.1}, {} within 2σ", within(2.0));
    }
}

/// The position NEES (mean over the runs, 2 dof) averaged over the epochs after `skip`, and
/// the fraction of those epochs inside the 99 % interval of one epoch's mean (R · mean ~ χ²(2R)).
fn nees(runs: &[RunResult], skip: usize) -> (f64, f64, f64, f64) {
    let r = runs.len();
    let n = runs[0].epochs.len();
    let (lo, hi) = (chi2_quantile(0.005, 2 * r) / r as f64, chi2_quantile(0.995, 2 * r) / r as f64);
    let mean: Vec<f64> = (skip..n).map(|k| runs.iter().map(|x| x.epochs[k].nees).sum::<f64>() / r as f64).collect();
    let avg = mean.iter().sum::<f64>() / mean.len() as f64;
    let inside = mean.iter().filter(|&&m| m >= lo && m <= hi).count() as f64 / mean.len() as f64;
    (avg, inside, lo, hi)
}

/// Every run's pings were per-beam updates (the test is about them).
fn assert_per_beam(runs: &[RunResult]) {
    for r in runs {
        assert!(r.counts.beam_updates as f64 > 0.9 * r.counts.beam_pings as f64 && r.counts.beam_pings as f64 > 0.8 * r.epochs.len() as f64, "{:?}", r.counts);
    }
}

/// (b) 32 runs of the first 40 minutes of scenarios/calibration.toml (tactical MEMS, two turns,
/// a speed change and the dive; a 0.5° DVL yaw misalignment unknown to the navigation, a
/// 0.3 % (1σ) DVL scale error), every ping a per-beam update. Oracle: each run's truth.
/// The yaw misalignment is estimated within its σ (Σ(e/σ)² inside the 99 % χ²(32) interval,
/// the 1σ and 2σ counts inside their binomial 99 % intervals); pitch and roll (truth 0, seen
/// only in the dive) stay within theirs; the position NEES averaged over the epochs after the
/// first minute is inside the 99 % interval of one epoch's mean. The DVL scale's Σ(e/σ)² is
/// inside the 99 % χ²(32) interval (43.6, mean e/σ −0.03): it was not (61.5, −0.73; the
/// whole-velocity update of the same runs 45.2, +0.00) while the per-beam DVL-error columns were
/// at the INS velocity instead of the held velocity of the whole-velocity update
/// (crate::aiding::beams, "The held velocity"; docs/calibration.md, "The DVL scale bias").
/// (The yaw's mean e/σ, −0.52, is the seeds': the whole-velocity update of the same runs has
/// −0.69, the per-beam runs with the scale pinned and exact −0.52; the diagnostic prints both.)
#[test]
fn per_beam_misalignment_is_estimated_within_its_sigma() {
    let mut sc = per_beam_only("scenarios/calibration.toml", "calibration-beams").with_imu_rate(20.0).unwrap();
    sc.epochs = (2400.0 / sc.dvl.interval) as usize;
    let with = runs(&sc, 32);
    assert_per_beam(&with);
    let prior = sc.filter.misalignment_sigma.to_degrees();
    check("dvl_misalignment_z", &normalised(&with, "dvl_misalignment_z"), prior, true);
    let scale = normalised(&with, "dvl_scale");
    let s2: f64 = scale.iter().map(|(v, _)| v * v).sum();
    let mean = scale.iter().map(|x| x.0).sum::<f64>() / scale.len() as f64;
    let (c_lo, c_hi) = (chi2_quantile(0.005, scale.len()), chi2_quantile(0.995, scale.len()));
    println!("dvl_scale: Σ(e/σ)² {s2:.1} (99 %: {c_lo:.1} … {c_hi:.1}), mean e/σ {mean:+.2}");
    assert!(s2 >= c_lo && s2 <= c_hi, "dvl_scale: Σ(e/σ)² {s2:.1}");
    for axis in ["dvl_misalignment_x", "dvl_misalignment_y"] {
        check(axis, &normalised(&with, axis), prior, false);
    }
    let (avg, inside, lo, hi) = nees(&with, 60);
    println!("position NEES {avg:.3} (2 expected; one epoch's 99 % interval {lo:.3} … {hi:.3}), {:.1} % of the epochs inside", 100.0 * inside);
    assert!(avg >= lo && avg <= hi, "NEES {avg}");
}

/// (b) 32 runs of scenarios/time-offset.toml (the DVL stamps 0.3 s late; ±1 m/s speed changes
/// in 10 s), every ping a per-beam update. Oracle: the truth. The estimate is within its σ
/// (Σz² in the 99 % χ²(32) interval, binomial 1σ/2σ counts), the prior 0.5 s shrinks below
/// 0.1 s, and the position NEES averaged over the epochs after the first minute is inside the
/// 99 % interval of one epoch's mean.
#[test]
fn per_beam_time_offset_is_estimated_within_its_sigma() {
    let sc = per_beam_only("scenarios/time-offset.toml", "time-offset-beams");
    assert_eq!(sc.dvl_clock_offset, 0.3);
    let with = runs(&sc, 32);
    assert_per_beam(&with);
    let z = normalised(&with, "time_offset");
    check("time_offset", &z, 0.5, true);
    let sigma = z.iter().map(|x| x.1).sum::<f64>() / z.len() as f64;
    assert!(sigma < 0.1, "σ {sigma}");
    let (avg, inside, lo, hi) = nees(&with, 60);
    println!("position NEES {avg:.3} (2 expected; one epoch's 99 % interval {lo:.3} … {hi:.3}), {:.1} % of the epochs inside", 100.0 * inside);
    assert!(avg >= lo && avg <= hi, "NEES {avg}");
}

/// (b) Both blocks at once: scenarios/time-offset.toml (0.3 s late, speed changes, three
/// turns) with a 0.5° yaw misalignment in the truth and the block `dvl_misalignment`
/// (prior 0.5°) added to the layout, every ping a per-beam update, 32 runs. The clock offset and
/// the yaw misalignment are each within their σ (Σz² in the 99 % χ²(32) interval, binomial
/// 1σ/2σ counts); the position NEES averaged after the first minute inside its interval.
#[test]
fn per_beam_misalignment_and_time_offset_together() {
    let text = std::fs::read_to_string(root().join("scenarios/time-offset.toml"))
        .unwrap()
        .replace("clock_offset = \"0.3 s\"", "clock_offset = \"0.3 s\"\nmisalignment = [\"0 deg\", \"0 deg\", \"0.5 deg\"]")
        .replace("\"dvl_scale\", \"time_offset\"]", "\"dvl_scale\", \"time_offset\", \"dvl_misalignment\"]\n\n[filter.calibration]\ndvl_misalignment = \"0.5 deg\"")
        .replace("[depth_sensor]", "[dvl.beams]\nangle = \"30 deg\"\nsigma = \"0.01 m/s\"\nmin_beams_for_3d = 4\n[[dvl.beams.outage]]\nbeams = [4]\nstart = \"0 s\"\nend = \"100000 s\"\n\n[depth_sensor]");
    let sc = Scenario::from_str(&text, "time-offset-misalignment-beams").unwrap();
    assert!(sc.filter.layout.dvl_misalignment.is_some() && sc.filter.layout.time_offset.is_some());
    let with = runs(&sc, 32);
    assert_per_beam(&with);
    check("time_offset", &normalised(&with, "time_offset"), 0.5, true);
    check("dvl_misalignment_z", &normalised(&with, "dvl_misalignment_z"), 0.5, true);
    let (avg, inside, lo, hi) = nees(&with, 60);
    println!("position NEES {avg:.3} (2 expected; one epoch's 99 % interval {lo:.3} … {hi:.3}), {:.1} % of the epochs inside", 100.0 * inside);
    assert!(avg >= lo && avg <= hi, "NEES {avg}");
}

/// scenarios/calibration.toml's first 40 minutes at a 20 Hz IMU, every ping per-beam and as
/// the file has it (whole-velocity).
fn calibration_40_min() -> (Scenario, Scenario) {
    let cut = |mut sc: Scenario| {
        sc = sc.with_imu_rate(20.0).unwrap();
        sc.epochs = (2400.0 / sc.dvl.interval) as usize;
        sc
    };
    let beams = cut(per_beam_only("scenarios/calibration.toml", "calibration-beams"));
    let whole = cut(Scenario::from_file(&root().join("scenarios/calibration.toml")).unwrap());
    (beams, whole)
}

/// Diagnostic (`--ignored`): the DVL scale (and yaw misalignment) of
/// [`per_beam_misalignment_is_estimated_within_its_sigma`]'s runs with the misalignment block
/// left out (the truth without a misalignment), and with the whole-velocity updates (no
/// `[dvl.beams]`): whether the per-beam scale estimate is inconsistent on its own,
/// independently of the misalignment columns; and the yaw with the scale pinned and exact.
#[test]
#[ignore]
fn diagnostic_per_beam_scale() {
    use auvnav::nav::layout::StateLayout;
    let (beams, whole) = calibration_40_min();
    for (label, base) in [("per-beam", &beams), ("whole-velocity", &whole)] {
        for with_mis in [true, false] {
            let mut sc = base.clone();
            if !with_mis {
                sc.filter.layout = StateLayout::from_names(&["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "dvl_scale", "accel_bias", "gyro_bias_constant", "accel_bias_constant"]).unwrap();
                sc.filter.states = sc.filter.layout.size;
                sc.filter.misalignment_sigma = 0.0;
                sc.dvl.misalignment = [0.0; 3];
            }
            let rs = runs(&sc, 32);
            println!("{label}, misalignment block {with_mis}:");
            let names: &[&str] = if with_mis { &["dvl_scale", "dvl_misalignment_z"] } else { &["dvl_scale"] };
            for name in names {
                let z = normalised(&rs, name);
                let s2: f64 = z.iter().map(|(v, _)| v * v).sum();
                let mean = z.iter().map(|x| x.0).sum::<f64>() / z.len() as f64;
                println!("  {name} Σ(e/σ)² {s2:.1}, mean e/σ {mean:+.2}");
            }
        }
    }
    // The yaw misalignment with the DVL scale pinned (and no scale error in the truth).
    let mut sc = beams.clone();
    sc.filter.layout = StateLayout::from_names(&["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "accel_bias", "dvl_misalignment", "gyro_bias_constant", "accel_bias_constant"]).unwrap();
    sc.filter.states = sc.filter.layout.size;
    sc.dvl.scale_sigma = 0.0;
    let z = normalised(&runs(&sc, 32), "dvl_misalignment_z");
    let s2: f64 = z.iter().map(|(v, _)| v * v).sum();
    let mean = z.iter().map(|x| x.0).sum::<f64>() / z.len() as f64;
    println!("per-beam, scale pinned and exact: dvl_misalignment_z Σ(e/σ)² {s2:.1}, mean e/σ {mean:+.2}");
}

/// Every ping counted once (used, rejected, no lock, dropout, unused or the alignment's), the
/// per-beam ones among them; `lo..=hi`: the bounds of the per-beam updates' share of the
/// updates (a mixed run has both kinds).
fn assert_counted_once(runs: &[RunResult], lo: f64, hi: f64) {
    for r in runs {
        let c = &r.counts;
        assert_eq!(c.pings, c.updates + c.rejected + c.no_bottom_lock + c.dropouts + c.unused + c.alignment, "{c:?}");
        assert!(c.beam_updates + c.beam_dropped <= c.beam_pings && c.beam_updates <= c.updates, "{c:?}");
        let share = c.beam_updates as f64 / c.updates as f64;
        assert!(share >= lo && share <= hi, "per-beam share {share:.3}: {c:?}");
        assert!(c.updates as f64 > 0.9 * c.pings as f64, "{c:?}");
    }
}

fn summary(name: &str, z: &[(f64, f64)]) -> (f64, f64) {
    let s2: f64 = z.iter().map(|(v, _)| v * v).sum();
    let mean = z.iter().map(|x| x.0).sum::<f64>() / z.len() as f64;
    println!("  {name}: Σ(e/σ)² {s2:.1}, mean e/σ {mean:+.2} (standard error {:.2})", 1.0 / (z.len() as f64).sqrt());
    (s2, mean)
}

/// The linearisation point of the per-beam misalignment columns: the yaw misalignment of
/// [`per_beam_misalignment_is_estimated_within_its_sigma`]'s 32 runs (every ping per-beam)
/// against the whole-velocity update of the same runs (no `[dvl.beams]`), whose H_δm is at the
/// measured velocity, and the paired difference of e/σ run by run (the seeds' common part taken
/// out). The per-beam H_δm is at the prediction (crate::aiding::beams, "Calibration states"):
/// whether its fluctuation with the INS velocity biases the estimate as the scale column's did
/// (38.5, −0.52 per-beam; 48.7, −0.69 whole; paired +0.17 ± 0.10: it does not; at the held
/// velocity instead, 38.9 and [`per_beam_misalignment_and_time_offset_together`] 21.8 → 82.1).
/// Asserted: the per-beam Σ(e/σ)² inside the 99 % χ²(32) interval, its mean e/σ with the
/// prior's pull of the fixed truth taken out within 3 standard errors of 0, and the paired mean
/// difference within 3 of its standard errors of 0 (the per-beam estimate not biased relative
/// to the whole-velocity one on the same runs).
#[test]
fn per_beam_misalignment_against_whole_velocity_on_the_same_runs() {
    let (beams, whole) = calibration_40_min();
    let rb = runs(&beams, 32);
    assert_per_beam(&rb);
    let rw = runs(&whole, 32);
    let (zb, zw) = (normalised(&rb, "dvl_misalignment_z"), normalised(&rw, "dvl_misalignment_z"));
    println!("per-beam:");
    let (s2, _) = summary("dvl_misalignment_z", &zb);
    summary("dvl_scale", &normalised(&rb, "dvl_scale"));
    println!("whole-velocity:");
    summary("dvl_misalignment_z", &zw);
    summary("dvl_scale", &normalised(&rw, "dvl_scale"));
    // The truth is a fixed 0.5° (1σ of the prior), not drawn from the prior: the posterior
    // mean is pulled towards the prior's 0 by σ²/σ_p² of the truth, an expected e/σ of
    // −σ m/σ_p² in each run (−0.6 at σ ≈ 0.3°), which both updates share. Taken out:
    let prior = beams.filter.misalignment_sigma.to_degrees();
    let unshrunk = |rs: &[RunResult]| -> Vec<f64> {
        rs.iter()
            .map(|r| {
                let cal = r.calibration.as_ref().unwrap();
                let i = cal.iter().position(|c| c.name == "dvl_misalignment_z").unwrap();
                (cal[i].value - r.calibration_truth[i]) / cal[i].sigma + cal[i].sigma * r.calibration_truth[i] / (prior * prior)
            })
            .collect()
    };
    let mut means = vec![];
    for (label, rs) in [("per-beam", &rb), ("whole-velocity", &rw)] {
        let u = unshrunk(rs);
        let m = u.iter().sum::<f64>() / u.len() as f64;
        println!("{label}: dvl_misalignment_z mean e/σ + σ m/σ_p² {m:+.2} (standard error {:.2})", 1.0 / (u.len() as f64).sqrt());
        means.push(m);
    }
    assert!(means[0].abs() <= 3.0 / (zb.len() as f64).sqrt(), "per-beam mean e/σ + σ m/σ_p² {:+.2}", means[0]);
    let d: Vec<f64> = zb.iter().zip(&zw).map(|(b, w)| b.0 - w.0).collect();
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let se = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() / n.sqrt();
    println!("paired difference per-beam − whole: mean {mean:+.3} ± {se:.3} (standard error)");
    let (c_lo, c_hi) = (chi2_quantile(0.005, zb.len()), chi2_quantile(0.995, zb.len()));
    assert!(s2 >= c_lo && s2 <= c_hi, "per-beam dvl_misalignment_z: Σ(e/σ)² {s2:.1}");
    assert!(mean.abs() <= 3.0 * se, "paired difference {mean:+.3} ± {se:.3}");
}

/// Mixed pings (a real DVL: per-beam on some pings, whole-velocity on others), 32 runs each:
/// (i) the first 40 minutes of scenarios/calibration.toml with `[dvl.beams]`
///     `min_beams_for_3d = 4` and `loss_probability = 10 %`: a ping with all four beams is a
///     whole-velocity update (0.9⁴ ≈ 66 %), one with two or three a per-beam one (≈ 34 %),
///     randomly interleaved; the yaw misalignment and the DVL scale within their σ;
/// (ii) scenarios/time-offset.toml with a 0.5° yaw misalignment and the block (as
///     [`per_beam_misalignment_and_time_offset_together`]), beam 4 lost for the first half of
///     the run: per-beam updates, then whole-velocity ones; the clock offset and the yaw
///     within their σ.
/// Both: Σ(e/σ)² inside the 99 % χ²(32) interval with the binomial 1σ/2σ counts, the position
/// NEES averaged after the first minute inside its interval, every ping counted once and both
/// kinds of update present. (The held velocity is one state fed once a ping, by whichever
/// update the ping makes: crate::aiding::beams, "The held velocity".)
#[test]
fn mixed_whole_and_per_beam_pings() {
    let mut sc = {
        let text = std::fs::read_to_string(root().join("scenarios/calibration.toml")).unwrap().replace(
            "[depth_sensor]",
            "[dvl.beams]\nangle = \"30 deg\"\nsigma = \"0.01 m/s\"\nmin_beams_for_3d = 4\nloss_probability = \"10 %\"\n\n[depth_sensor]",
        );
        Scenario::from_str(&text, "calibration-mixed").unwrap().with_imu_rate(20.0).unwrap()
    };
    sc.epochs = (2400.0 / sc.dvl.interval) as usize;
    let rs = runs(&sc, 32);
    assert_counted_once(&rs, 0.25, 0.45);
    let prior = sc.filter.misalignment_sigma.to_degrees();
    println!("(i) alternating at random:");
    check("dvl_misalignment_z", &normalised(&rs, "dvl_misalignment_z"), prior, true);
    check("dvl_scale", &normalised(&rs, "dvl_scale"), 100.0 * sc.dvl.scale_sigma, true);
    let (avg, inside, lo, hi) = nees(&rs, 60);
    println!("position NEES {avg:.3} (one epoch's 99 % interval {lo:.3} … {hi:.3}), {:.1} % of the epochs inside", 100.0 * inside);
    assert!(avg >= lo && avg <= hi, "NEES {avg}");

    let text = std::fs::read_to_string(root().join("scenarios/time-offset.toml"))
        .unwrap()
        .replace("clock_offset = \"0.3 s\"", "clock_offset = \"0.3 s\"\nmisalignment = [\"0 deg\", \"0 deg\", \"0.5 deg\"]")
        .replace("\"dvl_scale\", \"time_offset\"]", "\"dvl_scale\", \"time_offset\", \"dvl_misalignment\"]\n\n[filter.calibration]\ndvl_misalignment = \"0.5 deg\"")
        .replace("[depth_sensor]", "[dvl.beams]\nangle = \"30 deg\"\nsigma = \"0.01 m/s\"\nmin_beams_for_3d = 4\n[[dvl.beams.outage]]\nbeams = [4]\nstart = \"0 s\"\nend = \"HALF s\"\n\n[depth_sensor]");
    let probe = Scenario::from_str(&text.replace("HALF", "1"), "probe").unwrap();
    let half = (probe.epochs as f64 * probe.dvl.interval / 2.0).round();
    let sc = Scenario::from_str(&text.replace("HALF", &format!("{half}")), "time-offset-switch").unwrap();
    let rs = runs(&sc, 32);
    assert_counted_once(&rs, 0.4, 0.6);
    println!("(ii) per-beam, then whole-velocity from {half} s:");
    check("time_offset", &normalised(&rs, "time_offset"), 0.5, true);
    check("dvl_misalignment_z", &normalised(&rs, "dvl_misalignment_z"), 0.5, true);
    let (avg, inside, lo, hi) = nees(&rs, 60);
    println!("position NEES {avg:.3} (one epoch's 99 % interval {lo:.3} … {hi:.3}), {:.1} % of the epochs inside", 100.0 * inside);
    assert!(avg >= lo && avg <= hi, "NEES {avg}");
}
