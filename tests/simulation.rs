//! End-to-end checks of the nonlinear simulation (trajectory → sensors → strapdown → closed
//! loop) against independent oracles: the truth itself, closed-form INS error solutions, the
//! linear covariance analysis of `auvnav paper`, χ² statistics, and invariances.

use auvnav::sim::closed_loop::{self, RunOptions, Status};
use auvnav::filters::FilterKind;
use auvnav::ins::NavState;
use auvnav::sim::scenario::{Initial, Scenario};
use auvnav::math::discretize::Discretisation;
use auvnav::paper::seed::{NoiseScale, SeedModel};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

fn scenario(path: &str) -> Scenario {
    Scenario::from_file(std::path::Path::new(path)).unwrap()
}

/// Remove every sensor error and initial error from a scenario (filter model included).
fn perfect(mut sc: Scenario) -> Scenario {
    sc.imu = auvnav::ins::imu_model::ImuModel::PERFECT;
    sc.initial = Initial { position: 0.0, velocity: 0.0, tilt: 0.0, heading: 0.0 };
    sc.depth.noise_sigma = 0.0;
    sc.depth.bias_sigma = 0.0;
    sc
}

fn free_inertial() -> RunOptions {
    RunOptions { free_inertial: true, keep_rows: true, ..Default::default() }
}

/// φ of C_n^p = C_b^p C_b^nᵀ = I − [φ×] (first order; exact vee of the antisymmetric part).
fn misalignment(est: &NavState, truth: &NavState) -> Vector3<f64> {
    let c: Matrix3<f64> = est.c_bn * truth.c_bn.transpose();
    let a = 0.5 * (c - c.transpose());
    Vector3::new(-a[(2, 1)], -a[(0, 2)], -a[(1, 0)])
}

/// Error-free sensors and a perfect start: the free-running mechanization must reproduce the
/// truth. Tolerance: the two trajectories agree analytically (the truth's increments are the
/// exact integrals, to the 3-point Gauss rule's O(Δt⁶) remainder, and the two-sample
/// coning/sculling terms are exact for this smooth motion to O(T³)), so what remains is the
/// f64 rounding of the attitude update: ≈ ε = 1.1e-16 rad per update, systematic at worst,
/// i.e. a tilt rate of ε/T that moves the position by R·ε·N_updates ≈ 6.4e6 · 1.1e-16 · 7.5e5
/// ≈ 0.5 mm over 15 000 s. The bound asserted is 5 mm, ten times that (measured: 0.25 mm on
/// the straight run, 0.21 mm on the lawnmower).
#[test]
fn error_free_sensors_reproduce_the_straight_run_and_the_lawnmower() {
    for (path, tol_h, tol_depth) in [("scenarios/seed-straight.toml", 5e-3, 1e-3), ("scenarios/lawnmower.toml", 5e-3, 1e-3)] {
        let sc = perfect(scenario(path));
        let truth = closed_loop::truth(&sc);
        let r = closed_loop::run_once(&sc, &truth, FilterKind::Conventional, 1, 0, &free_inertial()).unwrap();
        let mut max_h: f64 = 0.0;
        let mut max_v: f64 = 0.0;
        let mut max_att: f64 = 0.0;
        let mut max_d: f64 = 0.0;
        for row in &r.rows {
            max_h = max_h.max(row.out.err_n.hypot(row.out.err_e));
            max_v = max_v.max((row.est.vel - row.truth.vel).norm());
            max_att = max_att.max(misalignment(&row.est, &row.truth).norm());
            max_d = max_d.max((row.est.h - row.truth.h).abs());
        }
        println!("{path}: max horizontal {max_h:.3e} m, velocity {max_v:.3e} m/s, attitude {max_att:.3e} rad, depth {max_d:.3e} m");
        assert!(max_h < tol_h, "{path}: horizontal error {max_h} m");
        assert!(max_v < 1e-6, "{path}: velocity error {max_v} m/s");
        assert!(max_att < 1e-10, "{path}: attitude error {max_att} rad");
        assert!(max_d < tol_depth, "{path}: depth error {max_d} m");
        // The lawnmower really turns: heading covers both directions.
        if path.contains("lawnmower") {
            let h: Vec<f64> = r.rows.iter().map(|x| x.true_euler.0.to_degrees()).collect();
            assert!(h.iter().any(|&x| (x - 180.0).abs() < 1.0) && h.iter().any(|&x| x < 1.0 || x > 359.0));
        }
    }
}

/// A stationary INS at the equator with an initial tilt φ_E0 and heading error ψ₀, error-free
/// sensors. The linear error equations (crate::ins::error_model, L = 0, v = 0) split into
/// δL̇ = δV_N/R, δV̇_N = g φ_E, φ̇_E = −Ω φ_U − δV_N/R, φ̇_U = Ω (φ_E + δL), whose exact solution
/// is (Ω = ω_ie, ω_s = √(g/R), k = ω_s²/(ω_s² − Ω²)):
///   φ_E + δL = φ_E0 cos Ωt − ψ₀ sin Ωt,  φ_U = φ_E0 sin Ωt + ψ₀ cos Ωt   (azimuth coupling),
///   δL = k φ_E0 (cos Ωt − cos ω_s t) − k ψ₀ (sin Ωt − (Ω/ω_s) sin ω_s t),
///   δV_N = R δL̇.
/// The Schuler period 2π/ω_s = 84.4 min is then measured from the zero crossings.
/// Tolerance: the nonlinear truth differs from the linear solution by O(φ²) ≈ 1e-3 relative
/// for φ ≈ 1e-3 rad; 1 % of each amplitude is asserted.
#[test]
fn stationary_tilt_error_oscillates_at_the_schuler_period_with_the_closed_form_coupling() {
    let text = r#"
        earth = "seed"
        [trajectory]
        latitude = "0 deg"
        longitude = "10 deg"
        heading = "30 deg"
        speed = "0 m/s"
        [[trajectory.segment]]
        type = "hold"
        duration = "16000 s"
        [imu]
        grade = "seed-printed"
        rate = "20 Hz"
        [dvl]
        interval = "10 s"
        offset_sigma = "0 m/s"
        offset_correlation_time = "5 min"
        drift_angle_sigma = "0 deg"
        drift_angle_correlation_time = "5 min"
        scale_factor_sigma = "0"
        noise_sigma = "0.01 m/s"
        [depth_sensor]
        noise = "0 m"
        [initial]
        position = "0 m"
        velocity = "0 m/s"
        attitude = "0 deg"
    "#;
    let sc = perfect(Scenario::from_str(text, "stationary").unwrap());
    let truth = closed_loop::truth(&sc);
    let earth = auvnav::earth::SphericalEarth::SEED;
    let (r_e, g, om) = (earth.radius, earth.gravity, earth.rate);
    let ws = (g / r_e).sqrt();
    let k = ws * ws / (ws * ws - om * om);
    for (phi_e0, psi0) in [(1e-4, 0.0), (0.0, 1e-3), (2e-4, -5e-4)] {
        let mut opt = free_inertial();
        opt.inject.phi = Some(Vector3::new(phi_e0, 0.0, psi0));
        let r = closed_loop::run_once(&sc, &truth, FilterKind::Conventional, 1, 0, &opt).unwrap();
        let amp_v = r_e * ws * (phi_e0.abs() + psi0.abs() * om / ws) + 1e-12;
        let amp_l = 2.0 * (phi_e0.abs() + psi0.abs());
        let amp_u = phi_e0.abs() + psi0.abs();
        let mut worst = [0.0f64; 3];
        for row in &r.rows {
            let t = row.out.t;
            let (so, co) = (om * t).sin_cos();
            let (ss, cs) = (ws * t).sin_cos();
            let d_lat = k * phi_e0 * (co - cs) - k * psi0 * (so - om / ws * ss);
            let dv_n = r_e * (k * phi_e0 * (-om * so + ws * ss) - k * psi0 * (om * co - om * cs));
            let phi_u = phi_e0 * so + psi0 * co;
            let phi = misalignment(&row.est, &row.truth);
            let got_lat = row.est.lat - row.truth.lat;
            let got_vn = row.est.vel.y - row.truth.vel.y;
            worst[0] = worst[0].max((got_vn - dv_n).abs() / amp_v);
            worst[1] = worst[1].max((got_lat - d_lat).abs() / amp_l);
            worst[2] = worst[2].max((phi.z - phi_u).abs() / amp_u);
        }
        println!("φ_E0 {phi_e0:e}, ψ0 {psi0:e}: worst relative error δV_N {:.2e}, δL {:.2e}, φ_U {:.2e}", worst[0], worst[1], worst[2]);
        assert!(worst.iter().all(|&w| w < 0.01), "{worst:?}");
        if psi0 == 0.0 {
            // Upward zero crossings of δV_N − (forced Earth-rate part) give the Schuler period.
            let ups: Vec<f64> = r
                .rows
                .windows(2)
                .filter_map(|w| {
                    let f = |row: &closed_loop::NavRow| {
                        (row.est.vel.y - row.truth.vel.y) + r_e * k * phi_e0 * om * (om * row.out.t).sin()
                    };
                    let (a, b) = (f(&w[0]), f(&w[1]));
                    (a < 0.0 && b >= 0.0).then(|| w[0].out.t + (w[1].out.t - w[0].out.t) * (-a) / (b - a))
                })
                .collect();
            assert!(ups.len() >= 2, "{ups:?}");
            let period = ups[1] - ups[0];
            let expect = auvnav::earth::schuler_period(&earth, 0.0);
            println!("Schuler period {:.2} min (2π√(R/g) = {:.2} min)", period / 60.0, expect / 60.0);
            assert!((period / expect - 1.0).abs() < 1e-3);
            assert!((expect / 60.0 - 84.4).abs() < 0.05);
        }
    }
}

/// The linear covariance analysis of `auvnav paper` (crate::paper::seed::SeedModel, seed
/// discretisation, conventional filter): its σ_H per epoch.
fn linear_sigma(params: &str) -> Vec<f64> {
    use auvnav::filters::make_filter;
    let m = SeedModel::new(auvnav::paper::params::builtin(params).unwrap());
    let one = NoiseScale::ONE;
    let mut f = make_filter::<f64, 13, 2>(FilterKind::Conventional, SVector::zeros(), SMatrix::from_diagonal(&m.p0_diag(&one)));
    (1..=m.epochs)
        .map(|k| {
            let (phi, q) = m.discretise(k, &one, Discretisation::Seed);
            f.predict(&phi, &q);
            f.update(&SVector::zeros(), &m.measurement_matrix(k as f64 * m.step), &m.r(&one)).unwrap();
            let p = f.covariance();
            let lat = m.lat_at_epoch(k);
            (p[(0, 0)] * m.earth.radius.powi(2) + p[(1, 1)] * (m.earth.radius * lat.cos()).powi(2)).sqrt()
        })
        .collect()
}

/// Monte Carlo of the full nonlinear simulation against the linear covariance analysis for the
/// same parameters. `oracle` linearises A and H at the truth, as the linear analysis does.
///
/// Tolerance: with N runs the squared horizontal error summed over runs is ≈ χ² with 2N degrees
/// of freedom (two near-independent axes), so RMS/σ has a relative standard deviation of
/// 1/√(4N) = 6.25 % for N = 64; ±20 % is 3.2 σ. The NEES averaged over runs and epochs must lie
/// within 2 ± 0.4 (per-epoch σ 0.25 for 64 runs, reduced by averaging over correlated epochs).
/// The IMU rate is lowered to 20 Hz for speed: the seed's errors (Markov gyro drift, white
/// accelerometer noise with the same density) do not depend on it.
fn compare_with_linear(path: &str, params: &str, oracle: bool) {
    let sc = scenario(path).with_imu_rate(20.0).unwrap();
    let truth = closed_loop::truth(&sc);
    let runs = 64;
    let sig_lin = linear_sigma(params);
    let mut ms = vec![0.0; sc.epochs];
    let mut var = vec![0.0; sc.epochs];
    let mut nees = 0.0;
    let mut n_nees = 0;
    for run in 0..runs {
        let opt = RunOptions { oracle_linearization: oracle, ..Default::default() };
        let r = closed_loop::run_once(&sc, &truth, FilterKind::Conventional, 11, run, &opt).unwrap();
        for (k, e) in r.epochs.iter().enumerate() {
            ms[k] += (e.err_n * e.err_n + e.err_e * e.err_e) / runs as f64;
            var[k] += (e.var_n + e.var_e) / runs as f64;
            if e.nees.is_finite() && k >= 10 {
                nees += e.nees;
                n_nees += 1;
            }
        }
    }
    let nees = nees / n_nees as f64;
    for &t in &[3000.0, 6000.0, 9000.0, 12000.0, 15000.0] {
        let k = (t / sc.dvl.interval) as usize - 1;
        let (rms, sig, lin) = (ms[k].sqrt(), var[k].sqrt(), sig_lin[k]);
        println!("{path} oracle={oracle} t={t}: MC RMS {rms:.1} m, filter σ {sig:.1} m, linear σ {lin:.1} m");
        assert!((rms / lin - 1.0).abs() < 0.2, "t={t}: RMS {rms} vs linear σ {lin}");
        assert!((sig / lin - 1.0).abs() < 0.03 || !oracle, "t={t}: filter σ {sig} vs linear σ {lin}");
    }
    println!("{path}: NEES_H mean {nees:.3}");
    assert!((nees - 2.0).abs() < 0.4, "NEES {nees}");
}

/// The seed's run with its printed sensor errors. Linearised at the truth (as the linear
/// analysis is), the closed loop's own σ must equal the linear σ (same Φ, Q, H, R up to the
/// mechanization's second-order errors: 3 %) and its Monte Carlo RMS must match it.
#[test]
fn seed_run_monte_carlo_matches_the_linear_covariance_analysis() {
    compare_with_linear("scenarios/seed-straight.toml", "printed", true);
}

/// The nominal reading (gyro 0.1°/h, drift angle 1°), with the real EKF linearised at its own
/// estimate: its RMS agrees with the linear analysis and it is consistent (NEES ≈ 2). (With
/// the printed 1°/h gyro it is not: see docs/simulation.md, "EKF inconsistency".)
#[test]
fn seed_nominal_ekf_matches_the_linear_analysis_and_is_consistent() {
    compare_with_linear("scenarios/seed-straight-nominal.toml", "nominal", false);
}

/// A known gyro bias (body x, East on a northbound run) and a known heading error (on the
/// lawnmower) are estimated with their own sign: the feedback conventions (ε = output − true, C_n^p = I − [φ×])
/// agree between the mechanization, the error model and the correction.
#[test]
fn injected_errors_are_estimated_with_the_right_sign() {
    let sc = scenario("scenarios/seed-straight.toml").with_imu_rate(20.0).unwrap();
    let truth = closed_loop::truth(&sc);
    let mut quiet_dvl = sc.dvl.clone();
    quiet_dvl.offset_sigma = 0.0;
    quiet_dvl.drift_sigma = 0.0;
    quiet_dvl.scale_sigma = 0.0;
    for sign in [1.0, -1.0] {
        let bias = Vector3::new(sign * 1e-5, 0.0, 0.0);
        let opt = RunOptions {
            truth_imu: Some(auvnav::ins::imu_model::ImuModel::PERFECT),
            truth_dvl: Some(quiet_dvl.clone()),
            inject: closed_loop::Injection { phi: None, gyro_bias: Some(bias), accel_bias: None },
            keep_rows: true,
            ..Default::default()
        };
        let r = closed_loop::run_once(&sc, &truth, FilterKind::Conventional, 3, 0, &opt).unwrap();
        // By the end the gyro correction has the bias's sign and size (within 60 %: the filter
        // models the drift as a 1 h Markov process, whose correction decays, not as a constant,
        // and on a straight line ε_x shares its signature with tilt; measured +14 % / −52 %).
        let c = r.corrections.gyro.x;
        println!("injected ε_x {:e}: estimated {c:e}", bias.x);
        assert!(c * bias.x > 0.0 && (c / bias.x - 1.0).abs() < 0.6, "{c} vs {}", bias.x);
    }
    // On a straight line the heading error and the DVL drift angle enter the measurement as
    // one sum (H columns φ_U and δΔ are equal), so the heading is corrected only where the
    // vehicle turns: on the lawnmower a 3σ heading error is removed with its own sign.
    let sc = scenario("scenarios/lawnmower.toml").with_imu_rate(20.0).unwrap();
    let truth = closed_loop::truth(&sc);
    let mut quiet_dvl = sc.dvl.clone();
    quiet_dvl.offset_sigma = 0.0;
    quiet_dvl.drift_sigma = 0.0;
    quiet_dvl.scale_sigma = 0.0;
    for sign in [1.0, -1.0] {
        let phi = Vector3::new(0.0, 0.0, sign * 3.0 * sc.initial.heading);
        let opt = RunOptions {
            truth_imu: Some(auvnav::ins::imu_model::ImuModel::PERFECT),
            truth_dvl: Some(quiet_dvl.clone()),
            inject: closed_loop::Injection { phi: Some(phi), gyro_bias: Some(Vector3::zeros()), accel_bias: None },
            keep_rows: true,
            ..Default::default()
        };
        let r = closed_loop::run_once(&sc, &truth, FilterKind::Conventional, 3, 0, &opt).unwrap();
        let last = r.rows.last().unwrap();
        let dh = misalignment(&last.est, &last.truth).z;
        println!("lawnmower: injected heading error {:e} rad, left at the end {dh:e} rad", phi.z);
        assert!(dh.abs() < 0.2 * phi.z.abs(), "heading error {dh} left of {}", phi.z);
    }
}

/// A 10-minute bottom-lock loss with 5 % dropouts: σ grows through the outage, the filter does
/// not diverge (NEES stays χ²-consistent), and there is no jump when lock returns: the first
/// update after the outage moves the position by what the filter expects — for a consistent
/// filter E|Δx̂|² = tr(P⁻ − P⁺) (the correction's variance is the variance it removes) — and
/// leaves the RMS error no larger than before it.
#[test]
fn dvl_outage_grows_sigma_without_divergence_or_jump() {
    let sc = scenario("scenarios/dvl-outage.toml").with_imu_rate(20.0).unwrap();
    let truth = closed_loop::truth(&sc);
    let runs = 24;
    let (t0, t1) = sc.dvl.outages[0];
    let (k0, k1) = ((t0 / sc.dvl.interval) as usize, (t1 / sc.dvl.interval) as usize);
    let mut jump2 = 0.0;
    let mut removed = 0.0;
    let mut before2 = 0.0;
    let mut after2 = 0.0;
    let mut nees = 0.0;
    let mut n_nees = 0;
    let mut dropouts = 0;
    let mut updates = 0;
    for run in 0..runs {
        let r = closed_loop::run_once(&sc, &truth, FilterKind::Conventional, 5, run, &RunOptions::default()).unwrap();
        let e = &r.epochs;
        // Epoch index i has t = (i + 1)·T; the outage covers t in [t0, t1).
        assert!(e[k0 - 1..k1 - 1].iter().all(|x| x.status == Status::NoBottomLock));
        assert!(e[k1 - 1].status != Status::NoBottomLock);
        let s = |x: &closed_loop::EpochOut| (x.var_n + x.var_e).sqrt();
        // σ grows monotonically through the outage, and by a lot.
        for w in e[k0 - 1..k1 - 1].windows(2) {
            assert!(s(&w[1]) >= s(&w[0]));
        }
        assert!(s(&e[k1 - 2]) > 1.5 * s(&e[k0 - 2]), "{} vs {}", s(&e[k1 - 2]), s(&e[k0 - 2]));
        // The first good ping after the outage (dropouts may delay it).
        let j = (k1 - 1..e.len()).find(|&i| e[i].status == Status::Updated).unwrap();
        let before = &e[j - 1];
        let after = &e[j];
        jump2 += (after.err_n - before.err_n).powi(2) + (after.err_e - before.err_e).powi(2);
        // P⁻ at the update is P⁺ of the epoch before plus one step of growth; that step adds
        // ≪ 1 % over 1 s, so P⁺(before) stands for P⁻.
        removed += (before.var_n + before.var_e) - (after.var_n + after.var_e);
        before2 += before.err_n.powi(2) + before.err_e.powi(2);
        after2 += after.err_n.powi(2) + after.err_e.powi(2);
        for x in e.iter().skip(10) {
            if x.nees.is_finite() {
                nees += x.nees;
                n_nees += 1;
            }
        }
        dropouts += r.counts.dropouts;
        updates += r.counts.updates;
        assert_eq!(r.counts.pings, r.counts.updates + r.counts.rejected + r.counts.no_bottom_lock + r.counts.dropouts);
    }
    let nees = nees / n_nees as f64;
    let n = runs as f64;
    let (jump, expect) = ((jump2 / n).sqrt(), (removed / n).max(0.0).sqrt());
    let (rb, ra) = ((before2 / n).sqrt(), (after2 / n).sqrt());
    println!("outage: RMS correction at lock return {jump:.3} m, expected √tr(P⁻−P⁺) {expect:.3} m; RMS error {rb:.3} → {ra:.3} m; NEES {nees:.3}; dropouts {dropouts} / {updates} updates");
    // 24 runs: the RMS of a 2-d.o.f. quantity has ~10 % σ; a factor 1.5 either way is > 4σ.
    assert!(jump < 1.5 * expect && jump > expect / 1.5, "correction {jump} m vs expected {expect} m");
    assert!(ra <= rb * 1.05, "error grew at lock return: {rb} → {ra}");
    assert!((nees - 2.0).abs() < 0.6, "{nees}");
    // 5 % dropouts of the pings outside the outage (binomial, 24 × 6600 pings: σ 0.05 %).
    let outside = runs as f64 * (sc.epochs - (k1 - k0)) as f64;
    assert!((dropouts as f64 / outside - 0.05).abs() < 0.003, "{}", dropouts as f64 / outside);
}

/// Same seed → bit-identical statistics for 1 and 3 threads; a different seed differs.
#[test]
fn monte_carlo_is_bit_identical_for_any_thread_count() {
    let mut sc = scenario("scenarios/dvl-outage.toml").with_imu_rate(10.0).unwrap();
    sc.epochs = 600;
    let truth = closed_loop::truth(&sc);
    let run = |threads: usize, seed: u64| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| closed_loop::monte_carlo(&sc, &truth, FilterKind::Joseph, 9, seed, &|_| {}).unwrap())
    };
    let a = run(1, 4);
    let b = run(3, 4);
    let c = run(2, 5);
    assert_eq!(a.stats, b.stats);
    assert_eq!(a.counts, b.counts);
    assert_ne!(a.stats, c.stats);
}

/// The truth generated ahead on a second thread (`RunOptions::prefetch_truth`, what a study
/// of fewer runs than threads uses) gives the run of the truth read on the run's own thread,
/// bit for bit: every epoch, row and count, from a stored and from a streamed truth, on a
/// mission with depth changes, lock loss, outliers and every filter output.
#[test]
fn prefetched_truth_gives_the_same_run_bit_for_bit() {
    let sc = scenario("scenarios/dive-transit-survey.toml").with_imu_rate(20.0).unwrap();
    let stored = closed_loop::truth(&sc);
    let streamed = closed_loop::truth_stream(&sc);
    for truth in [&stored as &dyn auvnav::sim::trajectory::TruthSource, &streamed] {
        let run = |prefetch_truth: bool| {
            let opt = RunOptions { keep_rows: true, prefetch_truth, ..Default::default() };
            closed_loop::run_once(&sc, truth, FilterKind::Joseph, 3, 1, &opt).unwrap()
        };
        let (a, b) = (run(false), run(true));
        assert!(!a.epochs.is_empty() && a.rows.len() == a.epochs.len());
        assert_eq!(format!("{:?}", a.epochs), format!("{:?}", b.epochs));
        assert_eq!(format!("{:?}", a.rows), format!("{:?}", b.rows));
        assert_eq!(format!("{:?}", a.counts), format!("{:?}", b.counts));
        assert_eq!(a.truth_distance.to_bits(), b.truth_distance.to_bits());
    }
}

/// Altitude-limited bottom lock and outliers, on the dive–transit–survey mission: a ping has
/// no bottom lock exactly when the true altitude (seabed depth − depth) exceeds the maximum;
/// the χ² gate rejects the injected 0.5 m/s outliers (50 σ of the DVL noise) and almost no good
/// pings (a consistent filter rejects 1e-4 of them at the default gate).
#[test]
fn altitude_lock_loss_and_outliers_are_handled_and_counted() {
    let sc = scenario("scenarios/dive-transit-survey.toml").with_imu_rate(20.0).unwrap();
    let truth = closed_loop::truth(&sc);
    let opt = RunOptions { keep_rows: true, ..Default::default() };
    let r = closed_loop::run_once(&sc, &truth, FilterKind::Joseph, 2, 0, &opt).unwrap();
    let (seabed, max_alt) = (sc.dvl.seabed_depth.unwrap(), sc.dvl.max_altitude.unwrap());
    let mut no_lock = 0;
    for row in &r.rows {
        let expect = seabed - (-row.truth.h) > max_alt;
        assert_eq!(row.out.status == Status::NoBottomLock, expect, "t = {}", row.out.t);
        no_lock += expect as u64;
    }
    let c = r.counts;
    assert!(no_lock > 100 && c.no_bottom_lock == no_lock);
    assert_eq!(c.pings, c.updates + c.rejected + c.no_bottom_lock + c.dropouts);
    println!("{c:?}");
    assert!(c.outliers_injected > 20);
    assert!(c.outliers_rejected as f64 >= 0.95 * c.outliers_injected as f64, "{c:?}");
    assert!(((c.rejected - c.outliers_rejected) as f64) < 0.002 * c.updates as f64 + 3.0, "{c:?}");
    // The dive back to the surface ends without bottom lock but without divergence: the last
    // horizontal error stays within 4σ.
    let last = r.epochs.last().unwrap();
    assert!(last.err_n.hypot(last.err_e) < 4.0 * (last.var_n + last.var_e).sqrt());
}

/// Stationary at 25°N with an initial misalignment: the nonlinear INS follows the solution
/// x(t) = e^{At} x₀ of the 13-state linear model (constant A for a stationary vehicle), which
/// carries the Schuler oscillation, its Foucault modulation at ω_ie sin L and the Earth-rate
/// couplings of every axis. Tolerance 1 % of each error's peak: the model is first order in
/// φ ≈ 1e-4…1e-3 rad.
#[test]
fn stationary_ins_follows_the_linear_error_model_at_25_degrees() {
    use auvnav::ins::error_model::{system_matrix, CorrelationTimes, StateMatrix, StateVector};
    let text = std::fs::read_to_string("scenarios/seed-straight.toml").unwrap().replace("speed = \"8 kn\"", "speed = \"0 kn\"");
    let mut sc = perfect(Scenario::from_str(&text, "stationary-25").unwrap()).with_imu_rate(20.0).unwrap();
    sc.epochs = 1200; // 12 000 s: 2.4 Schuler periods, 0.2 rad of Foucault rotation.
    let truth = closed_loop::truth(&sc);
    let earth = auvnav::earth::SphericalEarth::SEED;
    let phi0 = Vector3::new(1e-4, -2e-4, 1e-3);
    let mut opt = free_inertial();
    opt.inject.phi = Some(phi0);
    let r = closed_loop::run_once(&sc, &truth, FilterKind::Conventional, 1, 0, &opt).unwrap();
    let nav = truth.records[0].nav;
    let tau = CorrelationTimes { gyro: [1e9; 3], dvl_offset: 1e9, drift_angle: 1e9 };
    let f = Vector3::new(0.0, 0.0, earth.gravity);
    let a = system_matrix(&earth, &nav, &f, &tau);
    let mut x0 = StateVector::zeros();
    x0[4] = phi0.x;
    x0[5] = phi0.y;
    x0[6] = phi0.z;
    let mut peak = [0.0f64; 7];
    let mut worst = [0.0f64; 7];
    let step: StateMatrix = (a * sc.dvl.interval).exp();
    let mut x = x0;
    for row in &r.rows {
        x = step * x;
        let phi = misalignment(&row.est, &row.truth);
        let got = [
            row.est.lat - row.truth.lat,
            row.est.lon - row.truth.lon,
            row.est.vel.x - row.truth.vel.x,
            row.est.vel.y - row.truth.vel.y,
            phi.x,
            phi.y,
            phi.z,
        ];
        for i in 0..7 {
            peak[i] = peak[i].max(x[i].abs());
            worst[i] = worst[i].max((got[i] - x[i]).abs());
        }
    }
    for i in 0..7 {
        println!("state {i}: peak {:.3e}, worst difference {:.3e}", peak[i], worst[i]);
        assert!(worst[i] < 0.01 * peak[i], "state {i}: {} vs peak {}", worst[i], peak[i]);
    }
}

/// A DVL mounted 1.2 m forward and 0.4 m below the IMU on a turning vehicle sees ω × l
/// (≈ 6 cm/s at 3°/s); with error-free sensors the compensated measurement is consistent with
/// the truth, so the closed loop stays on it (a sign error in the compensation would inject
/// 6 cm/s in every turn and metres of position error).
#[test]
fn lever_arm_is_compensated_in_turns() {
    let sc = scenario("scenarios/lawnmower.toml").with_imu_rate(20.0).unwrap();
    let truth = closed_loop::truth(&sc);
    let mut dvl = sc.dvl.clone();
    dvl.offset_sigma = 0.0;
    dvl.drift_sigma = 0.0;
    dvl.scale_sigma = 0.0;
    dvl.noise_sigma = 1e-6;
    let mut sc0 = sc.clone();
    sc0.initial = Initial { position: 0.0, velocity: 0.0, tilt: 0.0, heading: 0.0 };
    let opt = RunOptions { truth_imu: Some(auvnav::ins::imu_model::ImuModel::PERFECT), truth_dvl: Some(dvl), ..Default::default() };
    let r = closed_loop::run_once(&sc0, &truth, FilterKind::Joseph, 1, 0, &opt).unwrap();
    let max = r.epochs.iter().map(|e| e.err_n.hypot(e.err_e)).fold(0.0, f64::max);
    let max_nis = r.epochs.iter().map(|e| e.nis).filter(|v| v.is_finite()).fold(0.0, f64::max);
    println!("lever arm: max horizontal error {max:.3e} m, max NIS {max_nis:.3e}");
    assert!(max < 0.01, "{max}");
    assert!(max_nis < 1e-3, "{max_nis}");
    assert_eq!(r.counts.rejected, 0);
}

/// The extended 16-state model: a known accelerometer bias (body x and y) on the lawnmower,
/// whose turns separate it from tilt, is estimated with its own sign and size; the same run with
/// the 13-state model leaves it unestimated (corrections stay zero).
#[test]
fn extended_model_estimates_an_accelerometer_bias_with_the_right_sign() {
    let mut sc = scenario("scenarios/lawnmower.toml").with_imu_rate(20.0).unwrap();
    let mut quiet_dvl = sc.dvl.clone();
    quiet_dvl.offset_sigma = 0.0;
    quiet_dvl.drift_sigma = 0.0;
    quiet_dvl.scale_sigma = 0.0;
    let truth = closed_loop::truth(&sc);
    for states in [16, 13] {
        sc.filter.states = states;
        for sign in [1.0, -1.0] {
            // 3σ of the navigation grade's 10 µg bias.
            let bias = Vector3::new(sign * 3e-4, -sign * 2e-4, 0.0);
            let opt = RunOptions {
                truth_imu: Some(auvnav::ins::imu_model::ImuModel::PERFECT),
                truth_dvl: Some(quiet_dvl.clone()),
                inject: closed_loop::Injection { phi: None, gyro_bias: Some(Vector3::zeros()), accel_bias: Some(bias) },
                ..Default::default()
            };
            let r = closed_loop::run_once(&sc, &truth, FilterKind::Joseph, 4, 0, &opt).unwrap();
            let c = r.corrections.accel;
            println!("{states} states: injected ∇ {:?}, estimated {:?}", bias.xy(), c.xy());
            if states == 16 {
                for i in 0..2 {
                    assert!(c[i] * bias[i] > 0.0 && (c[i] / bias[i] - 1.0).abs() < 0.1, "axis {i}: {} vs {}", c[i], bias[i]);
                }
            } else {
                assert_eq!(c, Vector3::zeros());
            }
        }
    }
}
