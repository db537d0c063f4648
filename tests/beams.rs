//! Per-beam DVL updates (crate::aiding::beams): the Janus geometry against Teledyne RDI's
//! beam → instrument matrix, a Monte Carlo of beam-by-beam lock loss (per-beam updates against
//! dropping the pings, NEES and NIS against their χ² intervals), and the CSV log path with
//! beams blanked, against the truth the example logs were made from.

use auvnav::aiding::beams::{BeamsModel, BeamsSpec};
use auvnav::filters::FilterKind;
use auvnav::formats::log_source::{run_logs, LogsConfig};
use auvnav::formats::pd0::transform::beam_to_instrument;
use auvnav::nav::{BeamsEvent, NavConfig, NavError, Navigator, Start};
use auvnav::sim::closed_loop::{self, RunOptions};
use auvnav::sim::scenario::Scenario;
use nalgebra::{DMatrix, DVector, Vector3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn beams(text: &str) -> BeamsModel {
    let s: BeamsSpec = toml::from_str(text).unwrap();
    s.model(0.01).unwrap()
}

/// Oracle: RDI's published beam → instrument matrix (implemented independently in
/// crate::formats::pd0::transform from P/N 951-6079-00 § 4). For the `rdi` layout, convex and
/// concave, the least-squares velocity of four beams m_i = u_i · v through our geometry must be
/// RDI's result with the sign of its frame (the bottom relative to the instrument, −v); and the
/// least-squares solution of the geometry must reproduce v itself.
#[test]
fn rdi_matrix_is_least_squares_of_the_geometry() {
    for (angle, convex) in [(20.0, true), (30.0, true), (25.0, false)] {
        let m = beams(&format!("angle = \"{angle} deg\"\nconvex = {convex}"));
        let u = DMatrix::from_fn(4, 3, |i, j| m.directions[i][j]);
        for v in [Vector3::new(0.31, -1.7, 0.05), Vector3::new(-2.0, 0.4, -0.3)] {
            let meas: DVector<f64> = &u * DVector::from_column_slice(v.as_slice());
            let ls = (u.transpose() * &u).try_inverse().unwrap() * u.transpose() * &meas;
            assert!((Vector3::new(ls[0], ls[1], ls[2]) - v).norm() < 1e-12);
            let (rdi, e) = beam_to_instrument([Some(meas[0]), Some(meas[1]), Some(meas[2]), Some(meas[3])], angle, convex).unwrap();
            assert!((rdi + v).norm() < 1e-12, "angle {angle} convex {convex}: RDI {rdi} vs −v {}", -v);
            assert!(e.unwrap().abs() < 1e-12);
        }
        // Beam 3 forward (+y) for a convex head, beam 1 to the left (−x); concave flips both.
        let k = if convex { 1.0 } else { -1.0 };
        assert!(k * m.directions[2][1] > 0.0 && k * m.directions[0][0] < 0.0);
    }
}

/// A BeamsEvent needs `[dvl.beams]`, a finite velocity, a beam within `count`, and one beam.
#[test]
fn beam_events_are_checked() {
    let sc = Scenario::from_file(&root().join("scenarios/beam-dropouts.toml")).unwrap();
    let mut cfg: NavConfig = closed_loop::nav_config(&sc, FilterKind::Conventional, false);
    let truth = closed_loop::truth(&sc.with_imu_rate(20.0).unwrap());
    let start = Start::Given { t: 0.0, nav: truth.records[0].nav };
    let mut nav = Navigator::new(&cfg, start).unwrap();
    for (b, field) in [([Some(f64::NAN), None, None, None], "non-finite"), ([None; 4], "at least one beam")] {
        let e = nav.dvl_beams(&BeamsEvent { t: 0.5, beams: b }).unwrap_err();
        assert!(e.to_string().contains(field) || matches!(e, NavError::NonFinite { .. }), "{e}");
    }
    cfg.beams = None;
    let mut nav = Navigator::new(&cfg, start).unwrap();
    let e = nav.dvl_beams(&BeamsEvent { t: 0.5, beams: [Some(0.1), None, None, None] }).unwrap_err();
    assert!(e.to_string().contains("[dvl.beams]"), "{e}");
}

/// The beam-dropouts scenario, shortened: two 500 m lines (≈ 720 s) with the two two-beam
/// outages moved into it, at 20 Hz (the errors of interest do not depend on the IMU rate).
fn short_scenario(per_beam: bool) -> Scenario {
    let text = std::fs::read_to_string(root().join("scenarios/beam-dropouts.toml")).unwrap();
    let text = text
        .replace("lines = 3, line_length = \"1 km\"", "lines = 2, line_length = \"500 m\"")
        .replace("start = \"200 s\"\nend = \"500 s\"", "start = \"100 s\"\nend = \"300 s\"")
        .replace("start = \"1000 s\"\nend = \"1300 s\"", "start = \"420 s\"\nend = \"620 s\"")
        .replace("per_beam = true", &format!("per_beam = {per_beam}"));
    Scenario::from_str(&text, "beam-dropouts-short").unwrap().with_imu_rate(20.0).unwrap()
}

/// Monte Carlo, 32 runs of the same seeds with per-beam updates and with the pings of fewer
/// than three beams dropped (the DVL's random numbers do not depend on the choice: paired runs).
///
/// - RMS horizontal error over the runs and epochs: per-beam below dropping (the oracle is the
///   simulated truth).
/// - Consistency: with N = 32 runs the mean NEES (2 d.o.f.) of an epoch is χ²₆₄/32: its 95 %
///   interval is [44.0, 87.0]/32 = [1.375, 2.72]. Epochs are correlated, so the test asks for
///   the mean over epochs within 2 ± 0.4 and at least 85 % of the epochs inside the interval.
/// - The per-beam NIS (χ²_{k−1}, k the beams used, the vertical eliminated) summed over all
///   per-beam updates, divided by the summed degrees of freedom: 1 if consistent; with
///   thousands of updates its standard error is < 3 %, the tolerance 10 %. This checks the
///   treatment of the vertical: with R inflated by a white σ_U instead, a first version gave
///   1.8 and a NEES of 14 (the vertical error is a per-run constant, crate::aiding::beams).
#[test]
fn per_beam_updates_beat_dropping_and_are_consistent() {
    let runs = 32;
    let mut rms = [0.0f64; 2];
    let mut nees_ok = 0usize;
    let mut nees_mean = 0.0;
    let mut n_ep = 0usize;
    let (mut nis_sum, mut k_sum, mut n_beam) = (0.0, 0.0, 0u64);
    let mut beam_pings = [0u64; 2];
    for (m, per_beam) in [true, false].into_iter().enumerate() {
        let sc = short_scenario(per_beam);
        let truth = closed_loop::truth(&sc);
        let mut ms = 0.0;
        let mut count = 0usize;
        let mut nees = vec![0.0; sc.epochs];
        for run in 0..runs {
            let r = closed_loop::run_once(&sc, &truth, FilterKind::Conventional, 5, run, &RunOptions::default()).unwrap();
            beam_pings[m] += r.counts.beam_pings;
            if per_beam {
                assert!(r.counts.beam_updates > 0);
            } else {
                assert_eq!(r.counts.beam_updates, 0);
            }
            for (k, e) in r.epochs.iter().enumerate() {
                ms += e.err_n * e.err_n + e.err_e * e.err_e;
                count += 1;
                nees[k] += e.nees / runs as f64;
                // The vertical eliminated (the default): k beams give k − 1 components.
                if e.beams_used > 1 && e.beam_nis.is_finite() {
                    nis_sum += e.beam_nis;
                    k_sum += (e.beams_used - 1) as f64;
                    n_beam += 1;
                }
            }
        }
        rms[m] = (ms / count as f64).sqrt();
        if per_beam {
            for &x in &nees[10..] {
                nees_mean += x;
                n_ep += 1;
                if (1.375..=2.72).contains(&x) {
                    nees_ok += 1;
                }
            }
        }
    }
    nees_mean /= n_ep as f64;
    let frac = nees_ok as f64 / n_ep as f64;
    let nis = nis_sum / k_sum;
    println!(
        "RMS per-beam {:.3} m, dropping {:.3} m; NEES mean {nees_mean:.3}, {:.1} % of epochs in the 95 % interval; per-beam NIS / k {nis:.3} over {n_beam} updates; pings with < 3 beams {:?}",
        rms[0],
        rms[1],
        100.0 * frac,
        beam_pings
    );
    assert_eq!(beam_pings[0], beam_pings[1], "the same pings lack beams in both modes");
    assert!(rms[0] < rms[1], "per-beam RMS {} m not below dropping {} m", rms[0], rms[1]);
    assert!((nees_mean - 2.0).abs() < 0.4, "NEES {nees_mean}");
    assert!(frac > 0.85, "{frac}");
    assert!(n_beam > 1000 && (nis - 1.0).abs() < 0.1, "NIS per degree of freedom {nis} over {n_beam}");
}

fn table(p: &Path) -> Vec<HashMap<String, String>> {
    let mut r = csv::Reader::from_path(p).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records().map(|x| h.iter().cloned().zip(x.unwrap().iter().map(String::from)).collect()).collect()
}

/// The example logs with the DVL's velocity blanked (valid = 0) and beams 3 and 4 empty from
/// 250 s to 400 s: with `[dvl.beams]` (the geometry of examples/make_logs.rs: 30°, beams at
/// 45°, 135°, 225°, 315°) those rows are used beam by beam and counted so; with
/// `per_beam = false` they are pings without bottom lock. Oracle: examples/logs/truth.csv. The
/// largest horizontal error over the blanked stretch must be smaller with the per-beam update;
/// every row is accounted for.
#[test]
fn csv_log_with_blanked_beams_uses_them() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("beams-logs");
    std::fs::create_dir_all(&dir).unwrap();
    let src = root().join("examples/logs");
    for f in ["imu.csv", "depth.csv"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    let dvl = std::fs::read_to_string(src.join("dvl.csv")).unwrap();
    let mut blanked = 0;
    let out: Vec<String> = dvl
        .lines()
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            match c[0].parse::<f64>() {
                Ok(t) if (250.0..400.0).contains(&t) && c.len() == 9 && c[4] == "1" => {
                    blanked += 1;
                    format!("{},,,,0,{},{},,", c[0], c[5], c[6])
                }
                _ => l.to_string(),
            }
        })
        .collect();
    std::fs::write(dir.join("dvl.csv"), out.join("\n") + "\n").unwrap();
    assert!(blanked >= 140, "{blanked}");
    let base = std::fs::read_to_string(src.join("config.toml")).unwrap();
    let truth: HashMap<i64, (f64, f64)> = table(&src.join("truth.csv"))
        .into_iter()
        .map(|r| ((r["time_s"].parse::<f64>().unwrap() * 100.0).round() as i64, (r["lat_deg"].parse().unwrap(), r["lon_deg"].parse().unwrap())))
        .collect();
    let mut worst = [0.0f64; 2];
    let mut no_lock = [0usize; 2];
    for (m, per_beam) in [true, false].into_iter().enumerate() {
        let text = format!("{base}\n[dvl.beams]\nangle = \"30 deg\"\nlayout = \"sequential\"\nazimuth = \"45 deg\"\nper_beam = {per_beam}\n");
        // `[dvl.beams]` must follow `[dvl]`: put it right after the `[dvl]` table.
        let text = move_beams_after_dvl(&text);
        let cfg = LogsConfig::from_str(&text, "beams.toml").unwrap();
        let setup = cfg.resolve(&dir).unwrap();
        let mut err_max: f64 = 0.0;
        let run = run_logs(&setup, |rec, nav, _| {
            let (Some(rec), Some(s)) = (rec, nav.nav_state()) else { return };
            if !(250.0..400.0).contains(&rec.t) {
                return;
            }
            if let Some(&(lat, lon)) = truth.get(&((rec.t * 100.0).round() as i64)) {
                let dn = (s.lat.to_degrees() - lat).to_radians() * 6_351_000.0 * 1.0023;
                let de = (s.lon.to_degrees() - lon).to_radians() * 6_383_000.0 * lat.to_radians().cos();
                err_max = err_max.max(dn.hypot(de));
            }
        })
        .unwrap();
        worst[m] = err_max;
        no_lock[m] = run.dvl.rejected.get("invalid (no bottom lock)").copied().unwrap_or(0);
        assert!(run.dvl.balanced(), "{:?}", run.dvl);
        let c = run.navigator.counts();
        if per_beam {
            assert_eq!(run.dvl_per_beam, c.dvl_beam_updated + c.dvl_beam_forced);
            assert_eq!(c.dvl_beam_updated + c.dvl_beam_forced + c.dvl_beam_rejected + c.dvl_beam_failed, blanked as u64);
            assert!(run.dvl_per_beam as f64 >= 0.95 * blanked as f64, "{} of {blanked}", run.dvl_per_beam);
        } else {
            assert_eq!(run.dvl_per_beam, 0);
        }
    }
    // The log's own invalid rows (no beams) stay pings without lock; the blanked ones are
    // exactly the difference.
    assert_eq!(no_lock[1], no_lock[0] + blanked, "{no_lock:?}");
    println!("largest error over the blanked stretch: per-beam {:.3} m, dropped {:.3} m", worst[0], worst[1]);
    assert!(worst[0] < worst[1], "{worst:?}");
}

fn move_beams_after_dvl(text: &str) -> String {
    let (head, beams) = text.split_at(text.find("\n[dvl.beams]").unwrap());
    let at = head.find("\n[depth_sensor]").unwrap();
    format!("{}{}\n{}", &head[..at], beams, &head[at..])
}

/// Keys of the simulation are refused in a process configuration, by name; a log with more
/// beam columns than `dvl.beams.count` is refused naming the file.
#[test]
fn process_configuration_refuses_simulation_beam_keys() {
    let base = std::fs::read_to_string(root().join("examples/logs/config.toml")).unwrap();
    for (extra, key) in [("loss_probability = \"10 %\"", "dvl.beams.loss_probability"), ("[[dvl.beams.outage]]\nbeams = [1]\nstart = \"1 s\"\nend = \"2 s\"", "dvl.beams.outage")] {
        let text = move_beams_after_dvl(&format!("{base}\n[dvl.beams]\nangle = \"30 deg\"\n{extra}\n"));
        let e = LogsConfig::from_str(&text, "c.toml").unwrap_err().to_string();
        assert!(e.contains(key), "{e}");
    }
    let text = move_beams_after_dvl(&format!("{base}\n[dvl.beams]\nangle = \"30 deg\"\ncount = 3\nlayout = \"sequential\"\n"));
    let setup = LogsConfig::from_str(&text, "c.toml").unwrap().resolve(&root().join("examples/logs")).unwrap();
    let e = run_logs(&setup, |_, _, _| {}).unwrap_err().to_string();
    assert!(e.contains("dvl.csv") && e.contains("dvl.beams.count"), "{e}");
}

/// The computed state for a true state and an error x (the filter's convention, as the unit
/// test of crate::aiding::beams: v̂ = v + δv, Ĉ_b^n = (I − [φ×]) C_b^n).
fn perturbed(truth: &auvnav::ins::NavState, x: &[f64; 13]) -> auvnav::ins::NavState {
    use auvnav::ins::error_model::idx;
    let phi = Vector3::new(x[idx::PHI_E], x[idx::PHI_N], x[idx::PHI_U]);
    let vel = truth.vel + Vector3::new(x[idx::VE], x[idx::VN], 0.0);
    auvnav::ins::NavState { vel, c_bn: auvnav::ins::rot_exp(&(-phi)) * truth.c_bn, ..*truth }
}

/// The per-beam water-track H (crate::aiding::beams, "Water track") against central
/// differences of the nonlinear prediction: the measurement is made from the truth with a
/// current c (each beam u_i · v′ of the head's velocity through the water), the prediction at
/// a state perturbed along each error direction — velocity, attitude, the DVL errors through
/// the corrections, and the current through ĉ = c + δc (the state is ĉ − c). Both treatments
/// of the vertical, two attitudes and currents; with ĉ = c the innovation is zero.
#[test]
fn water_beam_jacobian_matches_finite_differences() {
    use auvnav::aiding::beams::{apply_dvl_errors, current_columns, water_beam_innovation, Vertical};
    use auvnav::earth::Wgs84;
    use auvnav::ins::corrections::Corrections;
    use auvnav::ins::error_model::idx;
    use nalgebra::Vector2;
    let lever = Vector3::new(0.3, 1.2, -0.4);
    let w = Vector3::new(0.01, -0.02, 0.05);
    let dirs: Vec<Vector3<f64>> = beams("angle = \"30 deg\"\nazimuth = \"10 deg\"").directions_d();
    for (psi, pitch, roll, vel, cur, corr) in [
        (0.4, 0.05, -0.1, Vector3::new(0.8, 1.3, 0.05), Vector2::new(0.25, -0.15), Corrections { dvl_offset: 0.01, drift_angle: 0.02, scale: 0.003, ..Default::default() }),
        (-2.0, -0.2, 0.3, Vector3::new(-1.5, 0.2, -0.1), Vector2::new(-0.4, 0.3), Corrections::default()),
    ] {
        let truth = auvnav::ins::NavState { lat: 0.7, lon: 0.1, h: -2500.0, vel, c_bn: auvnav::ins::dcm_from_euler(psi, pitch, roll) };
        // The measurement, independently of the code under test: the head's velocity through the
        // water, the DVL errors applied forwards, projected on each beam.
        let c_nb = truth.c_bn.transpose();
        let w_eb = w - c_nb * auvnav::ins::earth_rate_n(&Wgs84, truth.lat);
        let v_head = c_nb * (vel - Vector3::new(cur.x, cur.y, 0.0)) + w_eb.cross(&lever);
        let vp = apply_dvl_errors(&v_head, corr.dvl_offset, corr.drift_angle, corr.scale);
        // Three beams of four: the case the per-beam water track is for.
        let locked: Vec<(Vector3<f64>, f64)> = dirs.iter().take(3).map(|u| (*u, u.dot(&vp))).collect();
        for vertical in [Vertical::Inflate(0.0), Vertical::Eliminate] {
            let m = water_beam_innovation(&Wgs84, &truth, &locked, &corr, &cur, &w, &lever, 0.01, vertical, None, None).unwrap();
            assert!(m.z.norm() < 1e-12, "{}", m.z);
            let hc = current_columns(&m);
            let z = |x: &[f64; 13], dc: Vector2<f64>| {
                let c = Corrections { dvl_offset: corr.dvl_offset - x[idx::DVL_OFFSET], drift_angle: corr.drift_angle - x[idx::DRIFT_ANGLE], scale: corr.scale - x[idx::SCALE], ..corr };
                water_beam_innovation(&Wgs84, &perturbed(&truth, x), &locked, &c, &(cur + dc), &w, &lever, 0.01, vertical, None, None).unwrap().z
            };
            let step = 1e-6;
            for jx in [idx::VE, idx::VN, idx::PHI_E, idx::PHI_N, idx::PHI_U, idx::DVL_OFFSET, idx::DRIFT_ANGLE, idx::SCALE] {
                let mut x = [0.0; 13];
                x[jx] = step;
                let mut xm = [0.0; 13];
                xm[jx] = -step;
                let fd = (z(&x, Vector2::zeros()) - z(&xm, Vector2::zeros())) / (2.0 * step);
                for i in 0..m.z.len() {
                    assert!((fd[i] - m.h[(i, jx)]).abs() < 1e-7, "state {jx} beam {i}: FD {} vs H {}", fd[i], m.h[(i, jx)]);
                }
            }
            for j in 0..2 {
                let mut dc = Vector2::zeros();
                dc[j] = step;
                let fd = (z(&[0.0; 13], dc) - z(&[0.0; 13], -dc)) / (2.0 * step);
                for i in 0..m.z.len() {
                    assert!((fd[i] - hc[(i, j)]).abs() < 1e-7, "current {j} beam {i}: FD {} vs H {}", fd[i], hc[(i, j)]);
                    assert!(hc[(i, j)].abs() > 1e-3, "the current enters every beam");
                }
            }
        }
    }
}

/// A water-track test mission for the per-beam water track, short: 5 min of bottom track
/// 150 m above a 3000 m seabed, a 5 min climb to 2700 m (water track from 2800 m up), 15 min
/// of water track with a 90° turn. Every beam loses lock on 20 % of the pings, and beams 2 and
/// 4 are lost together over [700 s, 1300 s] (water track): about a third of the water-track pings
/// have fewer than three beams. Current 0.2 m/s east, −0.1 m/s north with a Gauss–Markov part
/// (σ 0.1 m/s, τ 48 h: the filter's model). Navigation-grade IMU at 20 Hz.
const WATER_BEAMS: &str = r#"
description = "per-beam water track test"
earth = "wgs84"

[trajectory]
latitude = "20 deg"
longitude = "-40 deg"
depth = "2850 m"
heading = "30 deg"
speed = "2 m/s"
coordinated_turns = true
ramp = "10 s"

[[trajectory.segment]]
type = "straight"
duration = "300 s"
[[trajectory.segment]]
type = "depth"
to = "2700 m"
duration = "300 s"
[[trajectory.segment]]
type = "straight"
duration = "400 s"
[[trajectory.segment]]
type = "turn"
angle = "90 deg"
rate = "2 deg/s"
[[trajectory.segment]]
type = "straight"
duration = "455 s"

[imu]
grade = "navigation-grade"
rate = "20 Hz"

[dvl]
interval = "1 s"
offset_sigma = "0.003 m/s"
offset_correlation_time = "5 min"
drift_angle_sigma = "0.05 deg"
drift_angle_correlation_time = "5 min"
scale_factor_sigma = "0.002"
noise_sigma = "0.01 m/s"
seabed_depth = "3000 m"
max_altitude = "200 m"

[dvl.beams]
angle = "30 deg"
sigma = "0.01 m/s"
per_beam = true
loss_probability = "20 %"

[[dvl.beams.outage]]
beams = [2, 4]
start = "700 s"
end = "1300 s"

[dvl.water_track]
noise_sigma = "0.03 m/s"

[current]
east = "0.2 m/s"
north = "-0.1 m/s"
markov_sigma = "0.1 m/s"
markov_time = "48 h"

[depth_sensor]
bias = "0.05 m"
noise = "0.02 m"
interval = "1 s"

[initial]
position = "1 m"
velocity = "0.05 m/s"
attitude = "0.005 deg"
heading = "0.05 deg"

[filter]
kind = "joseph"
discretisation = "van-loan"
states = ["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "dvl_scale", "accel_bias", "accel_scale", "current"]

[filter.current]
sigma = "0.1 m/s"
correlation_time = "48 h"
"#;

/// Monte Carlo, 64 paired runs of [`WATER_BEAMS`] with per-beam water track and with the
/// water-track pings of fewer than three beams dropped (the DVL's random numbers do not depend
/// on the choice). Oracles: the simulated truth (RMS horizontal error over the water-track
/// epochs: per-beam below dropping), the position NEES's expectation, 2 (2 dof), and χ² of the
/// per-beam NIS: the mean over runs of each run's mean NEES over the water-track epochs within
/// 3 standard errors of 2, the standard error taken from the spread of the per-run means (a
/// run's errors are correlated over the whole stretch, so the epochs are not independent
/// draws) and required below 0.3 so that the check has power; the per-beam NIS per degree of
/// freedom (k − 1 for k beams, the vertical eliminated) within 1 ± 0.1 over the water-track
/// per-beam updates (thousands: standard error < 3 %).
///
/// The filter carries the accelerometer's bias and scale factor (`accel_bias`, `accel_scale`):
/// the truth's navigation-grade IMU has both (10 µg, 50 ppm), and without them the climb and
/// the turn expose errors that the bottom track had absorbed into the tilt, which in water
/// track the filter can only book to the current — the mean NEES was 3.27 ± 0.25 over 128
/// runs (docs/postprocessing.md, "Per-beam water track").
#[test]
fn per_beam_water_track_beats_dropping_and_is_consistent() {
    let runs = 64u64;
    let mut run_means = Vec::new();
    let mut rms = [0.0f64; 2];
    let mut counts = [(0u64, 0u64, 0u64, 0u64); 2];
    let (mut nees_mean, mut nis_sum, mut k_sum, mut n_beam) = (0.0, 0.0, 0.0, 0u64);
    for (m, per_beam) in [true, false].into_iter().enumerate() {
        let text = WATER_BEAMS.replace("per_beam = true", &format!("per_beam = {per_beam}"));
        let sc = Scenario::from_str(&text, "water-beams").unwrap();
        let truth = closed_loop::truth(&sc);
        let (mut ms, mut count) = (0.0, 0usize);
        let mut nees = vec![0.0; sc.epochs];
        let mut water_epochs = vec![false; sc.epochs];
        for run in 0..runs {
            let r = closed_loop::run_once(&sc, &truth, FilterKind::Joseph, 9, run, &RunOptions::default()).unwrap();
            let c = &r.counts;
            counts[m].0 += c.beam_pings;
            counts[m].1 += c.beam_updates;
            counts[m].2 += c.beam_dropped;
            counts[m].3 += c.water_updates;
            for (k, cur) in r.current.iter().enumerate() {
                // Water track: the trajectory decides (above 2800 m), the same in every run.
                if cur.t > 600.0 {
                    water_epochs[k] = true;
                }
            }
            let (mut run_nees, mut run_epochs) = (0.0, 0.0);
            for (k, e) in r.epochs.iter().enumerate() {
                if water_epochs[k] {
                    run_nees += e.nees;
                    run_epochs += 1.0;
                }
                nees[k] += e.nees / runs as f64;
                if !water_epochs[k] {
                    continue;
                }
                ms += e.err_n * e.err_n + e.err_e * e.err_e;
                count += 1;
                if per_beam && e.beams_used > 1 && e.beam_nis.is_finite() {
                    nis_sum += e.beam_nis;
                    k_sum += (e.beams_used - 1) as f64;
                    n_beam += 1;
                }
            }
            if per_beam {
                run_means.push(run_nees / run_epochs);
            }
        }
        rms[m] = (ms / count as f64).sqrt();
        if per_beam {
            let w: Vec<f64> = (0..sc.epochs).filter(|&k| water_epochs[k]).map(|k| nees[k]).collect();
            nees_mean = w.iter().sum::<f64>() / w.len() as f64;
        }
    }
    let nis = nis_sum / k_sum;
    let (mean_of_runs, se) = mean_and_standard_error(&run_means);
    println!(
        "water track, {runs} runs: RMS over the water-track epochs per-beam {:.3} m, dropping {:.3} m; NEES mean (per-beam) {nees_mean:.3} (mean of the runs' means {mean_of_runs:.3} ± {se:.3}); per-beam NIS / dof {nis:.3} over {n_beam} updates; (pings with < 3 beams, per-beam updates, dropped, water-track updates) per-beam {:?}, dropping {:?}",
        rms[0], rms[1], counts[0], counts[1]
    );
    assert_eq!(counts[0].0, counts[1].0, "the same pings lack beams in both modes");
    assert!(counts[0].1 > 0 && counts[1].1 == 0 && counts[1].2 == counts[1].0, "{counts:?}");
    assert!(counts[0].3 > counts[1].3, "per-beam water-track pings count among the water-track updates: {counts:?}");
    assert!(rms[0] < rms[1], "per-beam RMS {} m not below dropping {} m", rms[0], rms[1]);
    assert!((nees_mean - mean_of_runs).abs() < 1e-9 * nees_mean, "two orders of the same average: {nees_mean} vs {mean_of_runs}");
    assert!(se < 0.3 && (mean_of_runs - 2.0).abs() < 3.0 * se, "NEES {mean_of_runs} ± {se} (standard error of the per-run means)");
    assert!(n_beam > 1000 && (nis - 1.0).abs() < 0.1, "NIS per degree of freedom {nis} over {n_beam}");
}

/// The mean of `xs` and its standard error from their spread, √(s² / n).
fn mean_and_standard_error(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    (mean, (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt())
}

/// Diagnostic of the water-track NEES (docs/postprocessing.md, "Per-beam water track"): the
/// per-beam runs of [`WATER_BEAMS`] (`RUNS`, default 128), each run's mean position NEES over
/// the water-track epochs, their mean ± standard error, the whole-velocity water-track updates'
/// mean NIS (2 dof), and every 75 epochs the current's NEES (2 states), RMS error and σ. `DIAG_WATER` changes the scenario: `without_accel_states` (the filter
/// without `accel_bias`, `accel_scale`: the test's filter before), `truth_accel_zero` (that
/// filter, the truth's accelerometer bias and scale 0), `current_mean_zero` (that filter, the
/// current's constant part 0), `current_sigma_small` (that, and the current's σ 1 mm/s in truth
/// and filter); unset: the test's scenario.
#[test]
#[ignore = "diagnostic printout"]
fn diagnostic_water_track_nees() {
    let runs: u64 = std::env::var("RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(128);
    let variant = std::env::var("DIAG_WATER").unwrap_or_default();
    let without = |t: String| t.replace(r#""dvl_scale", "accel_bias", "accel_scale", "current""#, r#""dvl_scale", "current""#);
    let mean_zero = |t: String| t.replace("east = \"0.2 m/s\"\nnorth = \"-0.1 m/s\"", "east = \"0 m/s\"\nnorth = \"0 m/s\"");
    let text = match variant.as_str() {
        "" => WATER_BEAMS.to_string(),
        "without_accel_states" => without(WATER_BEAMS.to_string()),
        "truth_accel_zero" => without(WATER_BEAMS.to_string()).replace("rate = \"20 Hz\"\n", "rate = \"20 Hz\"\n[imu.accel]\nbias = \"0 ug\"\nwhite = \"10 ug/sqrt(Hz)\"\nscale_factor = \"0 ppm\"\n"),
        "current_mean_zero" => mean_zero(without(WATER_BEAMS.to_string())),
        "current_sigma_small" => mean_zero(without(WATER_BEAMS.to_string())).replace("markov_sigma = \"0.1 m/s\"", "markov_sigma = \"0.001 m/s\"").replace("sigma = \"0.1 m/s\"\ncorrelation_time", "sigma = \"0.001 m/s\"\ncorrelation_time"),
        other => panic!("DIAG_WATER: unknown variant `{other}`"),
    };
    assert!(variant.is_empty() || text != WATER_BEAMS, "DIAG_WATER={variant} changed nothing");
    let sc = Scenario::from_str(&text, "water-beams").unwrap();
    let truth = closed_loop::truth(&sc);
    let mut run_means = Vec::new();
    let (mut current_nees, mut times) = (vec![0.0; sc.epochs], vec![0.0; sc.epochs]);
    let mut current_ms = vec![[0.0f64; 3]; sc.epochs];
    let (mut nis, mut n_nis) = (0.0, 0u64);
    for run in 0..runs {
        let r = closed_loop::run_once(&sc, &truth, FilterKind::Joseph, 9, run, &RunOptions::default()).unwrap();
        let water: Vec<bool> = r.current.iter().map(|c| c.t > 600.0).collect();
        let w: Vec<f64> = r.epochs.iter().zip(&water).filter(|(_, &w)| w).map(|(e, _)| e.nees).collect();
        run_means.push(w.iter().sum::<f64>() / w.len() as f64);
        for (e, _) in r.epochs.iter().zip(&water).filter(|(e, &w)| w && e.beams_used == 0 && e.nis.is_finite()) {
            nis += e.nis;
            n_nis += 1;
        }
        for (k, c) in r.current.iter().enumerate() {
            times[k] = c.t;
            let (e, [a, b, d]) = (c.error(), c.covariance);
            current_nees[k] += (d * e[0] * e[0] - 2.0 * b * e[0] * e[1] + a * e[1] * e[1]) / (a * d - b * b) / runs as f64;
            let ms = &mut current_ms[k];
            (ms[0], ms[1], ms[2]) = (ms[0] + e[0] * e[0] / runs as f64, ms[1] + e[1] * e[1] / runs as f64, ms[2] + (a + d) / 2.0 / runs as f64);
        }
    }
    let (mean, se) = mean_and_standard_error(&run_means);
    println!("DIAG_WATER={variant:?}, {runs} runs: water-track position NEES {mean:.3} ± {se:.3} (mean of the runs' means ± standard error); whole-velocity water-track NIS {:.3} over {n_nis} updates", nis / n_nis as f64);
    for k in (0..sc.epochs).step_by(75) {
        let ms = current_ms[k];
        println!("  t {:6.0} s: current NEES {:.3}, RMS error east {:.4} north {:.4} m/s, σ {:.4} m/s", times[k], current_nees[k], ms[0].sqrt(), ms[1].sqrt(), ms[2].sqrt());
    }
}

/// The CSV log path of the per-beam water track: the example logs with a water-track leg
/// (150 s … 360 s, `track = water`, a constant current c = (0.3, −0.2) m/s: each velocity is
/// v − C_n^b c, the truth's attitude), and over 250 s … 330 s the DVL's velocity blanked
/// (valid = 0) with beams 1 and 2 only, u_i · (v − C_n^b c) plus white noise (the geometry of
/// examples/make_logs.rs). With `[dvl.beams]` those rows are water-track per-beam updates,
/// counted so (navigator and log accounting, every row used or not used with a reason); with
/// `per_beam = false` they are pings without bottom lock.
///
/// Oracles: examples/logs/truth.csv and two other treatments of the same rows. Over 80 s the
/// example's INS coasts well, and both the per-beam water track and coasting are limited by
/// the current's error (ĉ from the 100 s of water track before): the largest error over the
/// stretch with the per-beam update is within 1 m of the coasting one. The same beams marked
/// `bottom` (used as bottom-track beams: the current left out of the prediction) pull the
/// velocity by the 0.36 m/s current: there the error must be at least three times larger —
/// which shows the water-track prediction v̂ − ĉ and its current columns at work.
#[test]
fn csv_water_rows_with_blanked_beams_are_used_beam_by_beam() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let src = root().join("examples/logs");
    let (c_e, c_n) = (0.3, -0.2);
    let geometry = "angle = \"30 deg\"\nlayout = \"sequential\"\nazimuth = \"45 deg\"";
    let dirs = beams(geometry).directions_d();
    let truth_rows = table(&src.join("truth.csv"));
    let key = |t: f64| (t * 100.0).round() as i64;
    let att: HashMap<i64, (f64, f64, f64)> = truth_rows
        .iter()
        .map(|r| (key(r["time_s"].parse().unwrap()), (r["heading_deg"].parse::<f64>().unwrap().to_radians(), r["pitch_deg"].parse::<f64>().unwrap().to_radians(), r["roll_deg"].parse::<f64>().unwrap().to_radians())))
        .collect();
    // The logs, the blanked rows marked `label`; the same random numbers for every label.
    let write = |name: &str, label: &str| -> (PathBuf, u64, u64) {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
        std::fs::create_dir_all(&dir).unwrap();
        for f in ["imu.csv", "depth.csv"] {
            std::fs::copy(src.join(f), dir.join(f)).unwrap();
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let noise = Normal::new(0.0, 0.02).unwrap();
        let mut text = String::from("# frame = rfu\n# velocity_unit = m/s\ntime_s,vx,vy,vz,valid,track,beam1,beam2,beam3,beam4\n");
        let (mut blanked, mut water_rows) = (0u64, 0u64);
        for l in std::fs::read_to_string(src.join("dvl.csv")).unwrap().lines().filter(|l| !l.starts_with('#')).skip(1) {
            let x: Vec<&str> = l.split(',').collect();
            let t: f64 = x[0].parse().unwrap();
            if !(150.0..360.0).contains(&t) {
                text += &format!("{},{},{},{},{},bottom,,,,\n", x[0], x[1], x[2], x[3], x[4]);
                continue;
            }
            let blank = (250.0..330.0).contains(&t) && x[4] == "1";
            if !blank || label == "water" {
                water_rows += 1;
            }
            if x[4] != "1" {
                text += &format!("{},,,,0,water,,,,\n", x[0]);
                continue;
            }
            let (h, p, r) = att[&key(t)];
            let c_bn = auvnav::ins::dcm_from_euler(h, p, r);
            let v = Vector3::new(x[1].parse().unwrap(), x[2].parse().unwrap(), x[3].parse::<f64>().unwrap());
            let w = v - c_bn.transpose() * Vector3::new(c_e, c_n, 0.0);
            if blank {
                blanked += 1;
                let b: Vec<f64> = dirs.iter().take(2).map(|u| u.dot(&w) + noise.sample(&mut rng)).collect();
                text += &format!("{},,,,0,{label},{:.5},{:.5},,\n", x[0], b[0], b[1]);
            } else {
                let w = w + Vector3::from_fn(|_, _| noise.sample(&mut rng));
                text += &format!("{},{:.5},{:.5},{:.5},1,water,,,,\n", x[0], w.x, w.y, w.z);
            }
        }
        std::fs::write(dir.join("dvl.csv"), text).unwrap();
        (dir, blanked, water_rows)
    };
    let base = std::fs::read_to_string(src.join("config.toml")).unwrap();
    let base = base.replace("[depth_sensor]", "[dvl.water_track]\nnoise_sigma = \"0.025 m/s\"\n\n[depth_sensor]")
        + "states = [\"nav\", \"gyro_bias\", \"dvl_offset\", \"dvl_drift_angle\", \"dvl_scale\", \"current\"]\n\n[filter.current]\nsigma = \"0.5 m/s\"\ncorrelation_time = \"6 h\"\n";
    let truth: HashMap<i64, (f64, f64)> = truth_rows.iter().map(|r| (key(r["time_s"].parse().unwrap()), (r["lat_deg"].parse().unwrap(), r["lon_deg"].parse().unwrap()))).collect();
    let mut worst = [0.0f64; 3];
    let mut no_lock = [0usize; 3];
    let mut blanked = 0;
    let mut used_as_bottom = 0;
    for (m, (per_beam, label)) in [(true, "water"), (false, "water"), (true, "bottom")].into_iter().enumerate() {
        let (dir, b, water_rows) = write(&format!("beams-water-logs-{m}"), label);
        blanked = b;
        assert!(blanked >= 70, "{blanked}");
        let text = base.replace("[dvl.water_track]", &format!("[dvl.beams]\n{geometry}\nper_beam = {per_beam}\n\n[dvl.water_track]"));
        let cfg = LogsConfig::from_str(&text, "water-beams.toml").unwrap();
        let setup = cfg.resolve(&dir).unwrap();
        let mut err_max: f64 = 0.0;
        let run = run_logs(&setup, |rec, nav, _| {
            let (Some(rec), Some(s)) = (rec, nav.nav_state()) else { return };
            if !(250.0..330.0).contains(&rec.t) {
                return;
            }
            if let Some(&(lat, lon)) = truth.get(&key(rec.t)) {
                let dn = (s.lat.to_degrees() - lat).to_radians() * 6_351_000.0 * 1.0023;
                let de = (s.lon.to_degrees() - lon).to_radians() * 6_383_000.0 * lat.to_radians().cos();
                err_max = err_max.max(dn.hypot(de));
            }
        })
        .unwrap();
        worst[m] = err_max;
        assert!(run.dvl.balanced(), "{:?}", run.dvl);
        let c = run.navigator.counts();
        let wt_rejected: u64 = run.dvl_water.rejected.values().sum::<u64>();
        assert_eq!(run.dvl_water.used + wt_rejected, run.dvl_water.rows, "{:?}", run.dvl_water);
        assert_eq!(run.dvl_water.rows, water_rows, "{:?}", run.dvl_water);
        no_lock[m] = run.dvl.rejected.get("invalid (no bottom lock)").copied().unwrap_or(0);
        if per_beam {
            assert_eq!(c.dvl_beam_updated + c.dvl_beam_forced + c.dvl_beam_rejected + c.dvl_beam_failed, blanked, "{c:?}");
            if label == "water" {
                assert!(run.dvl_per_beam as f64 >= 0.95 * blanked as f64, "{} of {blanked}", run.dvl_per_beam);
            }
            let water_beams = if label == "water" { run.dvl_per_beam } else { 0 };
            if label == "bottom" {
                used_as_bottom = run.dvl_per_beam;
            }
            assert_eq!(c.dvl_water_beam_updated, water_beams, "{c:?}");
        } else {
            assert_eq!((run.dvl_per_beam, c.dvl_water_beam_updated), (0, 0));
        }
    }
    assert_eq!(no_lock[1], no_lock[0] + blanked as usize, "{no_lock:?}");
    println!(
        "water track, largest error over the blanked stretch: per-beam water track {:.3} m, rows dropped (coasting) {:.3} m, the beams taken as bottom track {:.3} m ({} of {blanked} used, the rest rejected by the gate)",
        worst[0], worst[1], worst[2], used_as_bottom
    );
    assert!(worst[0] < worst[1] + 1.0, "{worst:?}");
    assert!(worst[2] > 3.0 * worst[0], "{worst:?}");
}

/// `auvnav simulate` reports the pings with too few beams (summary.json `dvl_beam_pings`,
/// `dvl_beam_updates`, `dvl_beam_dropped`, and a stdout line), each counted once: oracles are
/// the accounting identities — with `per_beam = true` pings = per-beam updates + dropped +
/// per-beam rejected (the rejected among `dvl_rejected`, the dropped among
/// `dvl_no_bottom_lock`); with `per_beam = false` every such ping is dropped — and the same
/// pings lack beams in both (the DVL's random numbers do not depend on the choice).
#[test]
fn simulate_reports_the_beam_counts() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("beams-simulate-counts");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root().join("scenarios/beam-dropouts.toml")).unwrap().replace("rate = \"100 Hz\"", "rate = \"20 Hz\"");
    let mut pings = Vec::new();
    for per_beam in [true, false] {
        let sc = dir.join(format!("beam-dropouts-{per_beam}.toml"));
        std::fs::write(&sc, text.replace("per_beam = true", &format!("per_beam = {per_beam}"))).unwrap();
        let out = dir.join(format!("out-{per_beam}"));
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_auvnav"))
            .args(["simulate", sc.to_str().unwrap(), "--runs", "2", "--out", out.to_str().unwrap(), "--force"])
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        let g = |k: &str| s[k].as_u64().unwrap_or_else(|| panic!("{k} missing"));
        let (n, used, dropped) = (g("dvl_beam_pings"), g("dvl_beam_updates"), g("dvl_beam_dropped"));
        assert!(n > 1000, "{n}");
        assert!(dropped <= g("dvl_no_bottom_lock") && n - used - dropped <= g("dvl_rejected"), "{s}");
        if per_beam {
            assert!(used > 0 && dropped > 0, "{used} {dropped}");
        } else {
            assert_eq!((used, dropped), (0, n));
        }
        let line = format!("DVL pings with too few beams for a velocity {n} = {used} per-beam updates + {dropped} dropped for too few beams");
        assert!(stdout.contains(&line), "{stdout}");
        pings.push(n);
    }
    assert_eq!(pings[0], pings[1]);
}
