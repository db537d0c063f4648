//! Statistical checks of the linear covariance analysis and Monte Carlo (issue: the seed's
//! 13-state filter). The oracle is the filter's own predicted covariance: in the matched case
//! the Monte Carlo errors must be distributed as the filter says, within tolerances derived
//! from the number of runs; in the mis-modelled case they must not be.

use auvnav::analysis::linear_mc::{run, run_with, LinearCase, LinearResult};
use auvnav::filters::{make_filter, FilterKind};
use auvnav::paper::params::builtin;
use auvnav::math::discretize::Discretisation;
use auvnav::paper::seed::{NoiseScale, SeedModel};

fn case(params: &str, truth: NoiseScale, runs: usize) -> LinearCase {
    LinearCase {
        model: SeedModel::new(builtin(params).unwrap()),
        truth,
        discretisation: Discretisation::Seed,
        runs,
        seed: 7,
    }
}

fn run_case(c: &LinearCase, kind: FilterKind) -> LinearResult {
    run::<f64>(c, &|x0, p0| make_filter::<f64, 13, 2>(kind, x0, p0), &|_| {}).unwrap()
}

const CHECKPOINTS: [f64; 5] = [3000.0, 6000.0, 9000.0, 12000.0, 15000.0];

fn row(r: &LinearResult, t: f64) -> &auvnav::analysis::linear_mc::EpochRow {
    r.rows.iter().find(|row| (row.t - t).abs() < 1.0).unwrap()
}

/// N runs; at each checkpoint:
/// - the average NEES of the horizontal position (χ²₂ per run: mean 2, variance 4) has standard
///   deviation 2/√N; we allow 4 of them;
/// - the mean squared horizontal error over the predicted σ_H² has relative standard deviation
///   √(2 tr(P²))/tr(P)/√N ≤ √(2/N) (equality for one dominant axis); we allow 4 of them.
/// With 5 checkpoints × 2 parameter sets the family-wise false-failure rate is below 1e-3.
#[test]
fn matched_case_monte_carlo_agrees_with_predicted_sigma() {
    let n = 400;
    for params in ["printed", "nominal"] {
        let r = run_case(&case(params, NoiseScale::ONE, n), FilterKind::Joseph);
        let nees_tol = 4.0 * 2.0 / (n as f64).sqrt();
        let ratio_tol = 4.0 * (2.0 / n as f64).sqrt();
        for t in CHECKPOINTS {
            let e = row(&r, t);
            assert!((e.nees - 2.0).abs() < nees_tol, "{params} t={t}: NEES {} not within 2 ± {nees_tol}", e.nees);
            let ratio = (e.rms_h() / e.sigma_h()).powi(2);
            assert!((ratio - 1.0).abs() < ratio_tol, "{params} t={t}: RMS²/σ² = {ratio}, tolerance {ratio_tol}");
            // NIS: the innovations are white with covariance S (mean 2, variance 4).
            assert!((e.nis - 2.0).abs() < nees_tol, "{params} t={t}: NIS {}", e.nis);
        }
    }
}

#[test]
fn mismodelled_case_error_exceeds_predicted_sigma() {
    for params in ["printed", "nominal"] {
        let r = run_case(&case(params, NoiseScale::mismatched(3.0), 200), FilterKind::Conventional);
        for t in CHECKPOINTS {
            let e = row(&r, t);
            assert!(e.rms_h() > 1.5 * e.sigma_h(), "{params} t={t}: RMS {} vs σ {}", e.rms_h(), e.sigma_h());
            assert!(e.nees > 4.0, "{params} t={t}: NEES {}", e.nees);
        }
    }
}

/// The shared-gain kernel (8 runs as lanes, sparse products, the covariance run's gains)
/// against every run running its own filter object on the same random numbers.
#[test]
fn shared_gain_kernel_equals_running_each_filter() {
    for truth in [NoiseScale::ONE, NoiseScale::mismatched(3.0)] {
        let c = case("nominal", truth, 21);
        let make = |x0, p0| make_filter::<f64, 13, 2>(FilterKind::Joseph, x0, p0);
        let fast = run_with::<f64>(&c, &make, &|_| {}, None).unwrap();
        let full = run_with::<f64>(&c, &make, &|_| {}, Some(true)).unwrap();
        assert!(fast.shared_gain && !full.shared_gain);
        for (a, b) in fast.rows.iter().zip(&full.rows) {
            for (x, y) in [(a.rms_n, b.rms_n), (a.rms_e, b.rms_e), (a.sigma_n, b.sigma_n), (a.nees, b.nees), (a.nis, b.nis)] {
                assert!((x - y).abs() <= 1e-9 * x.abs().max(1e-300), "t={}: {x} vs {y}", a.t);
            }
        }
        for (x, y) in fast.final_errors_m.iter().zip(&full.final_errors_m) {
            assert!((x - y).abs() <= 1e-9 * x.abs());
        }
    }
}

/// The seed's conventional update and the Joseph form give the same covariance in f64 on the
/// seed's case (they differ only by terms of the order of rounding).
#[test]
fn conventional_and_joseph_agree_in_f64() {
    let c = case("printed", NoiseScale::ONE, 8);
    let a = run_case(&c, FilterKind::Conventional);
    let b = run_case(&c, FilterKind::Joseph);
    for (x, y) in a.rows.iter().zip(&b.rows) {
        assert!((x.sigma_h() / y.sigma_h() - 1.0).abs() < 1e-9);
    }
    assert_eq!(a.pd.cholesky_failures, 0);
    assert!(a.pd.min_corr_eigenvalue > 0.0);
}

/// f32 arithmetic changes the seed's figures by far less than their statistical uncertainty.
#[test]
fn f32_filter_tracks_f64_on_the_seed_case() {
    let c = case("printed", NoiseScale::ONE, 16);
    let a = run_case(&c, FilterKind::Conventional);
    let b = run::<f32>(&c, &|x0, p0| make_filter::<f32, 13, 2>(FilterKind::Conventional, x0, p0), &|_| {}).unwrap();
    for (x, y) in a.rows.iter().zip(&b.rows) {
        assert!((x.sigma_h() / y.sigma_h() - 1.0).abs() < 1e-2, "t={}: {} vs {}", x.t, x.sigma_h(), y.sigma_h());
    }
}
