//! The first-estimates-Jacobian closed loop (`filter.jacobians = "fej"`) on the seed's straight
//! run with its printed 1°/h gyro, against the linear covariance analysis of `auvnav paper`.

use auvnav::ins::error_model::Jacobians;
use auvnav::sim::closed_loop::{self, RunOptions};
use auvnav::filters::FilterKind;
use auvnav::sim::scenario::Scenario;
use auvnav::math::discretize::Discretisation;
use auvnav::paper::seed::{NoiseScale, SeedModel};
use nalgebra::{SMatrix, SVector};

fn scenario(path: &str) -> Scenario {
    Scenario::from_file(std::path::Path::new(path)).unwrap()
}

/// σ_H per epoch of the linear covariance analysis of `auvnav paper` (SeedModel, seed
/// discretisation, conventional filter).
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

struct Measured {
    /// (t, MC RMS_H, filter σ_H, linear σ_H) at the fifths of the run.
    checkpoints: Vec<(f64, f64, f64, f64)>,
    nees: f64,
}

fn measure(path: &str, params: &str, jac: Jacobians, runs: u64, seed: u64) -> Measured {
    let mut sc = scenario(path).with_imu_rate(20.0).unwrap();
    sc.filter.jacobians = jac;
    let truth = closed_loop::truth(&sc);
    let lin = linear_sigma(params);
    let mut ms = vec![0.0; sc.epochs];
    let mut var = vec![0.0; sc.epochs];
    let (mut nees, mut n_nees) = (0.0, 0);
    for run in 0..runs {
        let r = closed_loop::run_once(&sc, &truth, FilterKind::Conventional, seed, run, &RunOptions::default()).unwrap();
        for (k, e) in r.epochs.iter().enumerate() {
            ms[k] += (e.err_n * e.err_n + e.err_e * e.err_e) / runs as f64;
            var[k] += (e.var_n + e.var_e) / runs as f64;
            if e.nees.is_finite() && k >= 10 {
                nees += e.nees;
                n_nees += 1;
            }
        }
    }
    let checkpoints = [3000.0, 6000.0, 9000.0, 12000.0, 15000.0]
        .iter()
        .map(|&t| {
            let k = (t / sc.dvl.interval) as usize - 1;
            (t, ms[k].sqrt(), var[k].sqrt(), lin[k])
        })
        .collect();
    Measured { checkpoints, nees: nees / n_nees as f64 }
}

fn print(tag: &str, m: &Measured) {
    for (t, rms, sig, lin) in &m.checkpoints {
        println!("{tag} t={t}: MC RMS {rms:.1} m, filter σ {sig:.1} m, linear σ {lin:.1} m");
    }
    println!("{tag}: NEES_H {:.3}", m.nees);
}

/// Diagnostic (not run by default): both Jacobian choices side by side.
/// `cargo test --release --test fej compare_jacobians -- --ignored --nocapture`
#[test]
#[ignore]
fn compare_jacobians() {
    let runs = std::env::var("RUNS").ok().and_then(|s| s.parse().ok()).unwrap_or(16);
    for jac in [Jacobians::Estimate, Jacobians::Fej, Jacobians::Oc] {
        print(&format!("printed {jac:?}"), &measure("scenarios/seed-straight.toml", "printed", jac, runs, 11));
    }
}

/// Tolerances (the same as tests/simulation.rs `compare_with_linear`, 64 runs): the squared
/// horizontal error summed over runs is ≈ χ² with 2N degrees of freedom, so RMS/σ has a
/// relative standard deviation of 1/√(4N) = 6.25 %; ±20 % is 3.2 σ. The run- and epoch-averaged
/// NEES must lie within 2 ± 0.4. The IMU rate is 20 Hz for speed (the seed's errors do not
/// depend on it).
const RUNS: u64 = 64;

fn check_rms_and_nees(tag: &str, m: &Measured) {
    print(tag, m);
    for (t, rms, _, lin) in &m.checkpoints {
        assert!((rms / lin - 1.0).abs() < 0.2, "{tag} t={t}: MC RMS {rms} vs linear σ {lin}");
    }
    assert!((m.nees - 2.0).abs() < 0.4, "{tag}: NEES {}", m.nees);
}

/// The check, with the real (truth-free) observability-constrained filter: Monte Carlo
/// RMS agrees with `auvnav paper`'s linear σ, NEES ≈ 2, and the filter's own σ equals the
/// linear σ within 3 % (the tolerance of the truth-linearised test: the same Φ, Q, H, R up to
/// the mechanization's second-order errors) — so the constraint removes the spurious heading
/// information and nothing else.
#[test]
fn oc_filter_is_consistent_on_the_printed_seed_run() {
    let m = measure("scenarios/seed-straight.toml", "printed", Jacobians::Oc, RUNS, 11);
    check_rms_and_nees("oc", &m);
    for (t, _, sig, lin) in &m.checkpoints {
        assert!((sig / lin - 1.0).abs() < 0.03, "oc t={t}: filter σ {sig} vs linear σ {lin}");
    }
}

/// The first-estimates transition (only the feedback jump in Φ) is consistent too; its σ stays
/// below the linear σ by up to 9 % (measured at 15 000 s), because its Φ, frozen at t_{k−1} with
/// the previous interval's specific force, maps the heading direction only to first order. The
/// 15 % bound separates it from the plain EKF (60 % low).
#[test]
fn fej_filter_is_consistent_on_the_printed_seed_run() {
    let m = measure("scenarios/seed-straight.toml", "printed", Jacobians::Fej, RUNS, 11);
    check_rms_and_nees("fej", &m);
    for (t, _, sig, lin) in &m.checkpoints {
        assert!(sig / lin > 0.85 && sig / lin < 1.03, "fej t={t}: filter σ {sig} vs linear σ {lin}");
    }
}

/// The diagnosis, kept as a test so that the rig above is known to detect the inconsistency:
/// the plain EKF (Jacobians at its own estimate) on the same runs is overconfident — its σ at
/// 15 000 s is under half the linear σ and the NEES far above 2 (measured 0.40 and 6.0).
#[test]
fn plain_ekf_is_overconfident_on_the_printed_seed_run() {
    let m = measure("scenarios/seed-straight.toml", "printed", Jacobians::Estimate, RUNS, 11);
    print("estimate", &m);
    let (_, rms, sig, lin) = *m.checkpoints.last().unwrap();
    assert!(sig < 0.5 * lin, "σ {sig} vs linear σ {lin}");
    assert!(rms > 2.0 * sig, "RMS {rms} vs own σ {sig}");
    assert!(m.nees > 4.0, "NEES {}", m.nees);
}

fn auvnav(args: &[&str]) -> (i32, String, String) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_auvnav")).args(args).output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// `--jacobians` and `filter.jacobians`: an unknown value is an error naming the option (and,
/// in a scenario file, the key and the file), exit 2; the choice is written to summary.json.
#[test]
fn jacobians_option_is_validated_and_reported() {
    let dir = std::env::temp_dir().join(format!("auvnav-fej-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string("scenarios/seed-straight.toml").unwrap();
    assert!(text.contains("jacobians = \"oc\""));
    let short = text.replace("duration = \"15000 s\"", "duration = \"100 s\"");
    let good = dir.join("short.toml");
    std::fs::write(&good, &short).unwrap();
    let out = dir.join("out");
    let (code, _, err) = auvnav(&["simulate", good.to_str().unwrap(), "--runs", "1", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["jacobians"], "oc");
    let (code, _, err) =
        auvnav(&["simulate", good.to_str().unwrap(), "--runs", "1", "--jacobians", "fej", "--force", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["jacobians"], "fej");
    let (code, _, err) =
        auvnav(&["simulate", good.to_str().unwrap(), "--runs", "1", "--jacobians", "truth", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("jacobians") && err.contains("truth") && !err.contains("panicked"), "{err}");
    let bad = dir.join("bad-jacobians.toml");
    std::fs::write(&bad, short.replace("jacobians = \"oc\"", "jacobians = \"first\"")).unwrap();
    let (code, _, err) = auvnav(&["simulate", bad.to_str().unwrap(), "--runs", "1", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("filter.jacobians") && err.contains("bad-jacobians.toml") && err.contains("first"), "{err}");
}
