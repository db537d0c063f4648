//! Water track and the ocean-current states (crate::aiding::dvl, "Water track";
//! crate::nav::layout, "Ocean current"; issue 11, item 2).
//!
//! Oracles: finite differences of the engine's water-track measurement (the H columns), the
//! closed forms of the Gauss–Markov block's Φ and Q (and Van Loan's block exponential, a
//! second method), the simulated ping against its closed form, the truth of each Monte Carlo
//! run and χ² intervals of the NEES.

use auvnav::aiding::dvl::{dvl_innovation, water_innovation, CURRENT_H};
use auvnav::earth::SphericalEarth;
use auvnav::filters::{chi2_quantile, FilterKind};
use auvnav::ins::corrections::Corrections;
use auvnav::ins::{dcm_from_euler, NavState};
use auvnav::nav::layout::{BlockModel, CurrentModel, StateLayout};
use auvnav::sim::closed_loop::{run_once, truth, RunOptions, RunResult};
use auvnav::sim::scenario::Scenario;
use nalgebra::{SMatrix, SVector, Vector2, Vector3};
use rayon::prelude::*;

/// A 1 h 40 min mission 150 m above a 3000 m seabed (bottom-lock altitude 200 m): 20 min of
/// bottom track, a 15 min climb to 2500 m, 50 min of water track with two turns, the dive back and
/// 20 min of bottom track. The current: 0.2 m/s east, −0.1 m/s north, a 0.02 m/s part turning
/// with the M2 tide, and a Gauss–Markov part drawn per run (σ 0.2 m/s, τ 48 h: the filter's own
/// model, so that the NEES can be judged). Navigation-grade IMU at 50 Hz.
const SCENARIO: &str = r#"
description = "water-track test mission"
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
duration = "1200 s"
[[trajectory.segment]]
type = "depth"
to = "2500 m"
duration = "900 s"
[[trajectory.segment]]
type = "straight"
duration = "1200 s"
[[trajectory.segment]]
type = "turn"
angle = "90 deg"
rate = "2 deg/s"
[[trajectory.segment]]
type = "straight"
duration = "900 s"
[[trajectory.segment]]
type = "turn"
angle = "-90 deg"
rate = "2 deg/s"
[[trajectory.segment]]
type = "straight"
duration = "900 s"
[[trajectory.segment]]
type = "depth"
to = "2850 m"
duration = "900 s"
[[trajectory.segment]]
type = "straight"
duration = "1200 s"

[imu]
grade = "navigation-grade"
rate = "50 Hz"

[dvl]
interval = "1 s"
offset_sigma = "0.003 m/s"
offset_correlation_time = "5 min"
drift_angle_sigma = "0.05 deg"
drift_angle_correlation_time = "5 min"
scale_factor_sigma = "0.002"
noise_sigma = "0.01 m/s"
lever_arm = ["0 m", "0.8 m", "-0.3 m"]
seabed_depth = "3000 m"
max_altitude = "200 m"

[dvl.water_track]
noise_sigma = "0.03 m/s"

[current]
east = "0.2 m/s"
north = "-0.1 m/s"
amplitude = "0.02 m/s"
period = "12.42 h"
markov_sigma = "0.2 m/s"
markov_time = "48 h"

[depth_sensor]
bias = "0.05 m"
noise = "0.02 m"
interval = "1 s"

[initial]
position = "2 m"
velocity = "0.05 m/s"
attitude = "0.005 deg"
heading = "0.05 deg"

[filter]
kind = "joseph"
discretisation = "van-loan"
states = ["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "dvl_scale", "current"]

[filter.current]
sigma = "0.2 m/s"
correlation_time = "48 h"
"#;

fn scenario() -> Scenario {
    Scenario::from_str(SCENARIO, "water-track-test").expect("scenario")
}

/// H's current columns are the Jacobian of the engine's water-track measurement: central
/// differences of z(ĉ) (crate::aiding::dvl::water_innovation, with the seed errors and a
/// lever arm) give ∂z/∂ĉ, and since the state is δc = ĉ − c, H_δc = ∂z/∂ĉ = CURRENT_H. With
/// ĉ = 0 the water-track measurement is the bottom-track one (same z, same 13 columns).
#[test]
fn current_columns_are_the_jacobian_of_the_water_track_measurement() {
    let earth = SphericalEarth::SEED;
    let c_bn = dcm_from_euler(0.9, 0.05, -0.03);
    let nav = NavState { lat: 0.4, lon: -0.7, h: -2500.0, vel: c_bn * Vector3::new(0.1, 2.0, -0.05), c_bn };
    let corr = Corrections { dvl_offset: 0.002, drift_angle: 1e-3, scale: 2e-3, ..Default::default() };
    let (w, lever) = (Vector3::new(0.01, -0.02, 0.03), Vector3::new(0.0, 0.8, -0.3));
    let v_d = Vector3::new(0.3, 1.7, -0.05);
    let c0 = Vector2::new(0.25, -0.1);
    let d = 1e-6;
    for j in 0..2 {
        let mut e = Vector2::zeros();
        e[j] = d;
        let zp = water_innovation(&earth, &nav, &v_d, &corr, &(c0 + e), &w, &lever).0;
        let zm = water_innovation(&earth, &nav, &v_d, &corr, &(c0 - e), &w, &lever).0;
        let col = (zp - zm) / (2.0 * d);
        for i in 0..2 {
            assert!((col[i] - CURRENT_H[(i, j)]).abs() < 1e-8, "H[{i}, c{j}] {} vs {}", CURRENT_H[(i, j)], col[i]);
        }
    }
    let (zw, hw) = water_innovation(&earth, &nav, &v_d, &corr, &Vector2::zeros(), &w, &lever);
    let (zb, hb) = dvl_innovation(&earth, &nav, &v_d, &corr, &w, &lever);
    assert_eq!((zw, hw), (zb, hb));
}

/// The Gauss–Markov block's Φ and Q_k as the engine's Van Loan discretisation makes them
/// (crate::nav::model::exact_discretisation of A with the block embedded) against the closed
/// forms Φ = e^{−Δt/τ}, Q = σ²(1 − e^{−2Δt/τ}) (and BlockModel's own `qk`), against Van Loan's
/// block exponential (a second method), and Φ against central differences in Δt
/// (dΦ/dΔt = A Φ). The block is coupled to nothing: its rows and columns of Φ are zero off
/// its diagonal.
#[test]
fn markov_block_phi_and_q_match_the_closed_forms() {
    let layout = StateLayout::from_names(&["nav", "gyro_bias", "current"]).unwrap();
    assert_eq!((layout.size, layout.current, layout.engine_size()), (15, Some(13), 16));
    let m = CurrentModel { sigma: 0.3, tau: 6.0 * 3600.0 };
    let b = BlockModel::new(layout, &auvnav::ins::imu_model::ImuModel::PERFECT, 0.0).with_current(Some(m));
    // A: some inertial coupling in the 13-state block (so that uncoupling is tested), the
    // current block from embed_current_a.
    let mut a = SMatrix::<f64, 16, 16>::zeros();
    a[(2, 5)] = -9.8;
    a[(5, 3)] = 1.0 / 6.4e6;
    a[(0, 3)] = 1.0 / 6.4e6;
    b.embed_current_a(&mut a);
    let mut qc = SVector::<f64, 16>::zeros();
    qc[2] = 1e-9;
    qc[5] = 1e-12;
    b.current_q(&mut qc, None);
    assert!((qc[13] - 2.0 * 0.09 / m.tau).abs() < 1e-18);
    for dt in [1.0, 10.0, 600.0] {
        let (phi, q) = auvnav::nav::model::exact_discretisation(&a, &qc, dt);
        let (phi_v, q_v) = auvnav::math::discretize::van_loan(&a, &SMatrix::from_diagonal(&qc), dt);
        let closed_q = 0.09 * (1.0 - (-2.0 * dt / m.tau).exp());
        for k in 13..15 {
            assert!((phi[(k, k)] - (-dt / m.tau).exp()).abs() < 1e-14, "Φ[{k},{k}] at {dt} s");
            assert!((q[(k, k)] - closed_q).abs() < 1e-12 * closed_q, "Q[{k},{k}] {} vs {closed_q} at {dt} s", q[(k, k)]);
            assert!((q_v[(k, k)] - closed_q).abs() < 1e-9 * closed_q, "Van Loan Q[{k},{k}] at {dt} s");
            assert!((phi_v[(k, k)] - phi[(k, k)]).abs() < 1e-12);
            assert!((m.qk(dt) - closed_q).abs() < 1e-15 && (m.phi(dt) - (-dt / m.tau).exp()).abs() < 1e-16);
            for j in 0..16 {
                if j != k {
                    assert_eq!((phi[(k, j)], phi[(j, k)], q[(k, j)], q[(j, k)]), (0.0, 0.0, 0.0, 0.0), "coupling at ({k}, {j})");
                }
            }
        }
        let h = 1e-3;
        let (pp, _) = auvnav::nav::model::exact_discretisation(&a, &qc, dt + h);
        let (pm, _) = auvnav::nav::model::exact_discretisation(&a, &qc, dt - h);
        let deriv = (pp - pm) / (2.0 * h);
        let aphi = a * phi;
        for k in 13..15 {
            // Central differences with h = 1 ms: truncation ~h²/τ³, rounding ~1e-16/h ≈ 1e-13.
            assert!((deriv[(k, k)] - aphi[(k, k)]).abs() < 1e-6 * aphi[(k, k)].abs(), "dΦ/dt at {dt} s: {} vs {}", deriv[(k, k)], aphi[(k, k)]);
        }
    }
    // P₀ = σ², and the seed-style Q_k over a step is the closed form.
    let mut p0 = SVector::<f64, 16>::zeros();
    b.p0(&mut p0);
    assert_eq!((p0[13], p0[14], p0[15]), (0.09, 0.09, 1.0));
    let mut qk = SVector::<f64, 16>::zeros();
    b.current_q(&mut qk, Some(10.0));
    assert!((qk[13] - 0.09 * (1.0 - (-20.0 / m.tau).exp())).abs() < 1e-18);
}

/// The simulated water-track ping: an error-free DVL above its bottom-lock altitude reports
/// the velocity through the water, C_n^b (v − c), exactly; below it, the velocity over ground.
#[test]
fn simulated_water_ping_is_the_velocity_through_the_water() {
    use auvnav::sim::sensors::{CurrentField, DvlSim, Ping};
    use rand::SeedableRng;
    let sc = scenario();
    let mut m = sc.dvl.clone();
    (m.offset_sigma, m.drift_sigma, m.scale_sigma, m.noise_sigma, m.lever_arm) = (0.0, 0.0, 0.0, 0.0, [0.0; 3]);
    let water = auvnav::aiding::dvl::WaterTrackModel { noise_sigma: 1e-300 };
    let field = CurrentField { mean: [0.25, -0.1], amplitude: 0.05, period: 21600.0, phase: 0.3, markov_sigma: 0.0, markov_time: f64::INFINITY };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut sim = DvlSim::new(&m, &mut rng).with_water_track(Some((water, field)), &mut rng);
    let earth = SphericalEarth::SEED;
    let c_bn = dcm_from_euler(0.5, 0.02, 0.01);
    for (depth, is_water) in [(2500.0, true), (2850.0, false)] {
        let t = 1234.0;
        let nav = NavState { lat: 0.35, lon: -0.7, h: -depth, vel: c_bn * Vector3::new(0.0, 2.0, 0.0), c_bn };
        let w_ie_b = c_bn.transpose() * auvnav::ins::earth_rate_n(&earth, nav.lat);
        let r = auvnav::sim::trajectory::TruthRecord { t, nav, heading: 0.5, pitch: 0.02, roll: 0.01, w_ib_b: w_ie_b, distance: 0.0 };
        let c = field.at(t);
        let expect = c_bn.transpose() * (nav.vel - if is_water { Vector3::new(c.x, c.y, 0.0) } else { Vector3::zeros() });
        match sim.ping(&m, &earth, &r, &mut rng) {
            Ping::Water { v, .. } if is_water => assert!((v - expect).norm() < 1e-12, "{v:?} vs {expect:?}"),
            Ping::Velocity { v, .. } if !is_water => assert!((v - expect).norm() < 1e-12, "{v:?} vs {expect:?}"),
            other => panic!("at {depth} m: {other:?}"),
        }
    }
    // c(t) = c₀ + A (sin(2πt/T + φ), cos(2πt/T + φ)).
    let c = field.at(5400.0);
    assert!((c.x - (0.25 + 0.05 * (std::f64::consts::FRAC_PI_2 + 0.3).sin())).abs() < 1e-15 && (c.y - (-0.1 + 0.05 * (std::f64::consts::FRAC_PI_2 + 0.3).cos())).abs() < 1e-15);
}

/// Without the block `current`, a water-tracking scenario is refused, naming what to add; a
/// `[current]` without water track, and the block without `[filter.current]`, are refused too;
/// the engine refuses a water-track ping when its configuration has no current states.
#[test]
fn water_track_without_the_current_block_is_refused() {
    let no_block = SCENARIO.replace(r#", "current"]"#, "]").replace("[filter.current]\nsigma = \"0.2 m/s\"\ncorrelation_time = \"48 h\"\n", "");
    let e = format!("{:#}", Scenario::from_str(&no_block, "x").unwrap_err());
    assert!(e.contains("add the block \"current\"") && e.contains("filter.states"), "{e}");
    let no_model = SCENARIO.replace("[filter.current]\nsigma = \"0.2 m/s\"\ncorrelation_time = \"48 h\"\n", "");
    let e = format!("{:#}", Scenario::from_str(&no_model, "x").unwrap_err());
    assert!(e.contains("[filter.current]"), "{e}");
    let no_water = no_block.replace("[dvl.water_track]\nnoise_sigma = \"0.03 m/s\"\n", "");
    let e = format!("{:#}", Scenario::from_str(&no_water, "x").unwrap_err());
    assert!(e.contains("`[current]`") && e.contains("dvl.water_track"), "{e}");
    let tau_inf = SCENARIO.replace("correlation_time = \"48 h\"", "correlation_time = \"1e20 s\"");
    assert!(Scenario::from_str(&tau_inf, "x").is_err());
    // The engine: a 13-state configuration refuses a water-track ping, by name.
    let bottom_only = no_water.replace("[current]\neast = \"0.2 m/s\"\nnorth = \"-0.1 m/s\"\namplitude = \"0.02 m/s\"\nperiod = \"12.42 h\"\nmarkov_sigma = \"0.2 m/s\"\nmarkov_time = \"48 h\"\n", "");
    let sc = Scenario::from_str(&bottom_only, "x").expect("bottom-track scenario");
    let cfg = auvnav::sim::closed_loop::nav_config(&sc, FilterKind::Joseph, false);
    let mut nav = auvnav::nav::Navigator::new(&cfg, auvnav::nav::navigator::Start::Given { t: 0.0, nav: NavState { lat: 0.35, lon: -0.7, h: -2500.0, vel: Vector3::zeros(), c_bn: nalgebra::Matrix3::identity() } }).unwrap();
    let e = nav.dvl_water(&auvnav::nav::navigator::DvlEvent { t: 1.0, velocity: Some(Vector3::zeros()), covariance: None }).unwrap_err().to_string();
    assert!(e.contains("\"current\""), "{e}");
}

fn runs(sc: &Scenario, count: u64) -> Vec<RunResult> {
    let tr = truth(sc);
    (0..count).into_par_iter().map(|i| run_once(sc, &tr, FilterKind::Joseph, 11, i, &RunOptions::default()).expect("run")).collect()
}

/// Horizontal RMS error (m) over the runs at epoch `k`.
fn rms_at(runs: &[RunResult], k: usize) -> f64 {
    (runs.iter().map(|r| r.epochs[k].err_n.powi(2) + r.epochs[k].err_e.powi(2)).sum::<f64>() / runs.len() as f64).sqrt()
}

/// 32 runs of the mission. Oracles: the simulated current and χ² intervals.
/// - The current estimate converges to the simulated one within its σ: at every water-track
///   epoch after the first 60 s of water track, the mean over runs of the current's NEES (2
///   states) is inside the 99.9 % interval of χ²(2R)/R at ≥ 95 % of the epochs, and its
///   time average inside the 99 % interval; its σ falls below half the prior's.
/// - The horizontal position NEES likewise (2 dof), over the whole mission after 60 s.
/// - Position error growth (printed, in docs/postprocessing.md): the same mission with bottom
///   lock throughout (`max_altitude` raised) grows less over the water-track leg.
#[test]
fn current_converges_within_its_sigma_and_position_nees_is_consistent() {
    let sc = scenario();
    let count = 32u64;
    let with = runs(&sc, count);
    let r = count as usize;
    let n = with[0].epochs.len();
    assert!(with[0].counts.water_updates > 2500, "water-track updates: {}", with[0].counts.water_updates);
    let (lo, hi) = (chi2_quantile(0.0005, 2 * r) / r as f64, chi2_quantile(0.9995, 2 * r) / r as f64);
    let (lo99, hi99) = (chi2_quantile(0.005, 2 * r) / r as f64, chi2_quantile(0.995, 2 * r) / r as f64);
    // Water-track epochs (the same in every run: the trajectory decides), after 60 s of it.
    let water: Vec<usize> = (0..n).filter(|&k| with[0].current[k].water).collect();
    let first = water[0];
    let wk: Vec<usize> = water.iter().copied().filter(|&k| k >= first + 60).collect();
    let cur_mean: Vec<f64> = wk.iter().map(|&k| with.iter().map(|x| x.current[k].nees()).sum::<f64>() / r as f64).collect();
    let cur_inside = cur_mean.iter().filter(|&&m| m >= lo && m <= hi).count() as f64 / cur_mean.len() as f64;
    let cur_avg = cur_mean.iter().sum::<f64>() / cur_mean.len() as f64;
    let last = *wk.last().unwrap();
    let sig_end = (with[0].current[last].covariance[0]).sqrt();
    let err_rms = (with.iter().map(|x| x.current[last].error().iter().map(|e| e * e).sum::<f64>()).sum::<f64>() / (2 * r) as f64).sqrt();
    println!(
        "current (2 states): mean NEES over {} water-track epochs {cur_avg:.3} (2 expected; 99 % interval [{lo99:.3}, {hi99:.3}]), {:.1} % of epochs inside [{lo:.3}, {hi:.3}]; at the end of the water leg σ {sig_end:.4} m/s, RMS error per axis {err_rms:.4} m/s",
        wk.len(),
        cur_inside * 100.0
    );
    let pos_mean: Vec<f64> = (60..n).map(|k| with.iter().map(|x| x.epochs[k].nees).sum::<f64>() / r as f64).collect();
    let pos_inside = pos_mean.iter().filter(|&&m| m >= lo && m <= hi).count() as f64 / pos_mean.len() as f64;
    let pos_avg = pos_mean.iter().sum::<f64>() / pos_mean.len() as f64;
    println!("position (2 dof): mean NEES {pos_avg:.3}, {:.1} % of epochs inside [{lo:.3}, {hi:.3}]", pos_inside * 100.0);

    // Error growth over the water-track leg, against the same mission in bottom track.
    let mut bottom = sc.clone();
    bottom.dvl.max_altitude = Some(1000.0);
    let bt = runs(&bottom, count);
    assert_eq!(bt[0].counts.water_updates, 0);
    let (k0, k1) = (first, *water.last().unwrap());
    let hours = (with[0].epochs[k1].t - with[0].epochs[k0].t) / 3600.0;
    let grow = |rs: &[RunResult]| (rms_at(rs, k0), rms_at(rs, k1));
    let ((w0, w1), (b0, b1)) = (grow(&with), grow(&bt));
    let sig = |rs: &[RunResult], k: usize| (rs[0].epochs[k].var_n + rs[0].epochs[k].var_e).sqrt();
    println!(
        "position error over the {hours:.2} h water-track leg: water track RMS {w0:.2} → {w1:.2} m (filter σ {:.2} → {:.2} m); bottom track RMS {b0:.2} → {b1:.2} m (σ {:.2} → {:.2} m); at the end of the mission {:.2} m vs {:.2} m",
        sig(&with, k0),
        sig(&with, k1),
        sig(&bt, k0),
        sig(&bt, k1),
        rms_at(&with, n - 1),
        rms_at(&bt, n - 1)
    );
    assert!(cur_inside >= 0.95 && cur_avg >= lo99 && cur_avg <= hi99, "current NEES: {:.1} % inside, average {cur_avg:.3}", cur_inside * 100.0);
    assert!(sig_end < 0.5 * 0.2, "current σ at the end of the water leg {sig_end} (prior 0.2 m/s)");
    assert!(pos_inside >= 0.95 && pos_avg >= lo99 && pos_avg <= hi99, "position NEES: {:.1} % inside, average {pos_avg:.3}", pos_inside * 100.0);
    assert!(w1 - w0 > b1 - b0, "water track should grow the error faster than bottom track");
}

/// The issue's check on the shipped scenario (issue 11, "On the shipped scenarios"): 32 runs of
/// scenarios/long-transit.toml (20 h, 302 km) with the smoother. Oracles: χ² intervals and the
/// Monte Carlo noise of an RMS. Forward and smoothed horizontal NEES: the time-averaged mean over
/// runs inside the 99 % interval of χ²(2R)/R; smoothed RMS ≤ forward RMS at every output epoch
/// within Monte Carlo noise (the RMS of R runs has a relative σ of about 1/√(2R): a margin of
/// 3/√(2R) = 37.5 %). Too slow for CI (each run is 3.6 M IMU samples and 72 000 filter epochs):
/// `cargo test --release --test water_track -- --ignored --nocapture` (docs/postprocessing.md).
#[test]
#[ignore = "32 runs of a 20 h mission: about 8 min on two shared cores"]
fn long_transit_forward_and_smoothed_nees_are_consistent() {
    let sc = Scenario::from_file(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/long-transit.toml"))).expect("scenario");
    let tr = auvnav::sim::closed_loop::truth_stream(&sc);
    let count = 32u64;
    let opt = RunOptions { smooth: Some(auvnav::nav::SmoothingConfig::default()), ..Default::default() };
    let runs: Vec<RunResult> = (0..count).into_par_iter().map(|i| run_once(&sc, &tr, FilterKind::Joseph, 1, i, &opt).expect("run")).collect();
    let r = count as usize;
    let n = runs[0].epochs.len();
    let (lo, hi) = (chi2_quantile(0.005, 2 * r) / r as f64, chi2_quantile(0.995, 2 * r) / r as f64);
    let mean_nees = |sel: &dyn Fn(&RunResult) -> &Vec<auvnav::sim::closed_loop::EpochOut>| -> (f64, f64) {
        let m: Vec<f64> = (6..n).map(|k| runs.iter().map(|x| sel(x)[k].nees).sum::<f64>() / r as f64).collect();
        (m.iter().sum::<f64>() / m.len() as f64, m.iter().filter(|&&v| v >= lo && v <= hi).count() as f64 / m.len() as f64)
    };
    let (fwd, fwd_in) = mean_nees(&|x| &x.epochs);
    let (smo, smo_in) = mean_nees(&|x| &x.smoothed);
    let rms = |sel: &dyn Fn(&RunResult) -> &Vec<auvnav::sim::closed_loop::EpochOut>, k: usize| (runs.iter().map(|x| sel(x)[k].err_n.powi(2) + sel(x)[k].err_e.powi(2)).sum::<f64>() / r as f64).sqrt();
    let margin = 1.0 + 3.0 / ((2 * r) as f64).sqrt();
    let worse: Vec<usize> = (0..n).filter(|&k| rms(&|x| &x.smoothed, k) > margin * rms(&|x| &x.epochs, k) + 0.01).collect();
    let peak = (0..n).map(|k| rms(&|x| &x.epochs, k)).fold(0.0, f64::max);
    let peak_s = (0..n).map(|k| rms(&|x| &x.smoothed, k)).fold(0.0, f64::max);
    println!(
        "long-transit, {count} runs: forward NEES mean {fwd:.3} ({:.1} % of epochs inside [{lo:.3}, {hi:.3}]), smoothed {smo:.3} ({:.1} %); peak RMS forward {peak:.1} m, smoothed {peak_s:.1} m; final RMS forward {:.2} m, smoothed {:.2} m; {} epochs where the smoothed RMS exceeds the forward one beyond the noise",
        fwd_in * 100.0,
        smo_in * 100.0,
        rms(&|x| &x.epochs, n - 1),
        rms(&|x| &x.smoothed, n - 1),
        worse.len()
    );
    assert!(fwd >= lo && fwd <= hi, "forward NEES mean {fwd:.3} outside [{lo:.3}, {hi:.3}]");
    assert!(smo >= lo && smo <= hi, "smoothed NEES mean {smo:.3} outside [{lo:.3}, {hi:.3}]");
    assert!(worse.is_empty(), "smoothed RMS above forward at {} epochs (first at t = {} s)", worse.len(), runs[0].epochs[worse[0]].t);
}

/// Water-track pings inside an in-motion alignment's window are not used (the alignment
/// integrates the velocity over ground) and are counted with that reason,
/// `dvl_water_alignment_unused` among `dvl_unused`; a bottom-track ping without lock in the
/// same window is counted as such, not as water track. Oracle: the counts of the pings pushed.
#[test]
fn water_pings_during_the_in_motion_alignment_are_counted_unused() {
    let sc = scenario();
    let cfg = auvnav::sim::closed_loop::nav_config(&sc, FilterKind::Joseph, false);
    let start = auvnav::nav::navigator::Start::InMotion { lat: 0.35, lon: -0.7, depth: 2500.0, window: 60.0 };
    let mut nav = auvnav::nav::Navigator::new(&cfg, start).unwrap();
    for k in 1..=3 {
        nav.dvl_water(&auvnav::nav::navigator::DvlEvent { t: k as f64, velocity: Some(Vector3::new(0.0, 2.0, 0.0)), covariance: None }).unwrap();
    }
    nav.dvl(&auvnav::nav::navigator::DvlEvent { t: 4.0, velocity: None, covariance: None }).unwrap();
    let c = nav.counts();
    assert_eq!((c.dvl_water_alignment_unused, c.dvl_unused, c.dvl_no_lock, c.dvl_alignment), (3, 3, 1, 0), "{c:?}");
}

/// `Navigator::push` takes water-track pings as events (`Event::DvlWater`, `Event::WaterBeams`)
/// and gives what the direct calls give. Oracle: the counts of the pings pushed, the same
/// navigator fed by `dvl_water`/`dvl_water_beams` (its counts and refusals).
#[test]
fn water_track_events_are_the_direct_calls() {
    use auvnav::nav::navigator::{BeamsEvent, DvlEvent, Event};
    let sc = scenario();
    let cfg = auvnav::sim::closed_loop::nav_config(&sc, FilterKind::Joseph, false);
    let start = auvnav::nav::navigator::Start::InMotion { lat: 0.35, lon: -0.7, depth: 2500.0, window: 60.0 };
    let mut pushed = auvnav::nav::Navigator::new(&cfg, start).unwrap();
    let mut direct = auvnav::nav::Navigator::new(&cfg, start).unwrap();
    for k in 1..=3 {
        let e = DvlEvent { t: k as f64, velocity: Some(Vector3::new(0.0, 2.0, 0.0)), covariance: None };
        pushed.push(&Event::DvlWater(e)).unwrap();
        direct.dvl_water(&e).unwrap();
    }
    assert_eq!(format!("{:?}", pushed.counts()), format!("{:?}", direct.counts()));
    assert_eq!(pushed.counts().dvl_water_alignment_unused, 3);
    // Without `[dvl.beams]` a beam ping is refused the same way by both entries.
    let mut beams = [None; auvnav::aiding::beams::MAX_BEAMS];
    beams[0] = Some(1.0);
    let b = BeamsEvent { t: 4.0, beams };
    let (p, d) = (pushed.push(&Event::WaterBeams(b)).unwrap_err().to_string(), direct.dvl_water_beams(&b).unwrap_err().to_string());
    assert_eq!(p, d);
    assert!(p.contains("dvl.beams"), "{p}");
}
