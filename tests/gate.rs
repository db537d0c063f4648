//! The χ² innovation gate: its rejection rate under the null hypothesis (measurements drawn
//! from the filter's own model) is 1 − p; every measurement is counted with its reason; an
//! accepted measurement is exactly the filter's own update.

use auvnav::analysis::linear_mc::{self, LinearCase};
use auvnav::ins::error_model::{M, N};
use auvnav::filters::{make_filter, FilterKind, Gate, GateOutcome, RejectReason};
use auvnav::paper::params::builtin;
use auvnav::math::discretize::Discretisation;
use auvnav::paper::seed::{NoiseScale, SeedModel};
use nalgebra::{SMatrix, SVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// One gate decision per trial, each on a fresh copy of a consistent filter: x ~ N(x̂, P),
/// z = H x + v, v ~ N(0, R). The NIS is then exactly χ²_L, so the rejection count is
/// Binomial(n, 1 − p) — the oracle is the χ² distribution, not the gate's own arithmetic.
fn null_rejection_rate<const K: usize, const L: usize>(kind: FilterKind, p: f64, trials: usize, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut g = |s: f64| -> f64 { s * rng.sample::<f64, _>(StandardNormal) };
    let a = SMatrix::<f64, K, K>::from_fn(|_, _| g(1.0));
    let p0 = a * a.transpose() + SMatrix::<f64, K, K>::identity();
    let h = SMatrix::<f64, L, K>::from_fn(|_, _| g(1.0));
    let c = SMatrix::<f64, L, L>::from_fn(|_, _| g(0.5));
    let r = c * c.transpose() + SMatrix::<f64, L, L>::identity() * 0.3;
    let xhat = SVector::<f64, K>::from_fn(|_, _| g(1.0));
    let lp = p0.cholesky().unwrap().l();
    let lr = r.cholesky().unwrap().l();
    let template = make_filter::<f64, K, L>(kind, xhat, p0);
    let mut gate = Gate::new(p, L).unwrap();
    for _ in 0..trials {
        let x = xhat + lp * SVector::<f64, K>::from_fn(|_, _| g(1.0));
        let z = h * x + lr * SVector::<f64, L>::from_fn(|_, _| g(1.0));
        let mut f = template.boxed_clone();
        let _ = gate.update(f.as_mut(), &z, &h, &r);
    }
    assert_eq!(gate.counts.total(), trials as u64);
    assert_eq!(gate.counts.rejected(), gate.counts.rejected_chi2);
    gate.counts.rejected_chi2 as f64 / trials as f64
}

#[test]
fn null_rejection_rate_is_one_minus_p() {
    let trials = 40_000;
    for (i, &(p, kind)) in [(0.95, FilterKind::Joseph), (0.99, FilterKind::Ud), (0.9, FilterKind::Sqrt)].iter().enumerate() {
        let tol = 4.0 * (p * (1.0 - p) / trials as f64).sqrt();
        let r2 = null_rejection_rate::<4, 2>(kind, p, trials, 10 + i as u64);
        assert!((r2 - (1.0 - p)).abs() < tol, "M = 2, p = {p}: rate {r2}");
        let r3 = null_rejection_rate::<6, 3>(kind, p, trials, 20 + i as u64);
        assert!((r3 - (1.0 - p)).abs() < tol, "M = 3, p = {p}: rate {r3}");
        let r1 = null_rejection_rate::<3, 1>(kind, p, trials, 30 + i as u64);
        assert!((r1 - (1.0 - p)).abs() < tol, "M = 1, p = {p}: rate {r1}");
    }
}

#[test]
fn rejections_are_counted_by_reason_and_leave_the_filter_unchanged() {
    let p0 = SMatrix::<f64, 2, 2>::identity();
    let h = SMatrix::<f64, 1, 2>::new(1.0, 0.0);
    let r = SMatrix::<f64, 1, 1>::new(1.0);
    let mut gate = Gate::new(0.99, 1).unwrap();
    let mut f = make_filter::<f64, 2, 1>(FilterKind::Ud, SVector::zeros(), p0);
    // NIS = 1²/2: accepted, and equal to the ungated update.
    let mut plain = f.boxed_clone();
    let want = plain.update(&SVector::<f64, 1>::new(1.0), &h, &r).unwrap();
    match gate.update(f.as_mut(), &SVector::<f64, 1>::new(1.0), &h, &r) {
        GateOutcome::Accepted(inn) => assert_eq!(inn.nis, want.nis),
        _ => panic!("rejected a 0.7σ innovation"),
    }
    assert_eq!(f.state(), plain.state());
    assert_eq!(f.covariance(), plain.covariance());
    // A 100σ outlier, a NaN and a singular S are rejected, each for its reason, and the
    // filter is not touched.
    let before = (f.state(), f.covariance());
    match gate.update(f.as_mut(), &SVector::<f64, 1>::new(100.0), &h, &r) {
        GateOutcome::Rejected { reason, nis } => {
            assert_eq!(reason, RejectReason::Chi2);
            let s = (h * before.1 * h.transpose() + r)[0];
            let nu = 100.0 - before.0[0];
            assert!((nis - nu * nu / s).abs() < 1e-9 * nis);
        }
        _ => panic!("accepted an outlier"),
    }
    assert!(matches!(
        gate.update(f.as_mut(), &SVector::<f64, 1>::new(f64::NAN), &h, &r),
        GateOutcome::Rejected { reason: RejectReason::NonFinite, .. }
    ));
    let hz = SMatrix::<f64, 1, 2>::zeros();
    let rz = SMatrix::<f64, 1, 1>::new(0.0);
    assert!(matches!(
        gate.update(f.as_mut(), &SVector::<f64, 1>::new(1.0), &hz, &rz),
        GateOutcome::Rejected { reason: RejectReason::Singular, .. }
    ));
    assert_eq!((f.state(), f.covariance()), before);
    let c = gate.counts;
    assert_eq!((c.accepted, c.rejected_chi2, c.rejected_non_finite, c.rejected_singular), (1, 1, 1, 1));
    assert_eq!(c.total(), 4);
}

/// The Monte Carlo with a gate: every measurement of every run is counted, the full per-run
/// filters are used, and with a loose gate (p = 1 − 10⁻⁶, ≈ 0.3 expected rejections) the
/// statistics equal those of the ungated shared-gain path.
#[test]
fn gated_monte_carlo_counts_every_measurement() {
    let model = SeedModel::new(builtin("printed").unwrap());
    let case = LinearCase { model, truth: NoiseScale::ONE, discretisation: Discretisation::Seed, runs: 20, seed: 3 };
    let make = |x0, p0| make_filter::<f64, N, M>(FilterKind::Joseph, x0, p0);
    let plain = linear_mc::run::<f64>(&case, &make, &|_| {}).unwrap();
    let gate = Gate::new(1.0 - 1e-6, M).unwrap();
    let gated = linear_mc::run_gated::<f64>(&case, &make, Some(&gate), &|_| {}).unwrap();
    assert!(plain.shared_gain && !gated.shared_gain);
    let c = gated.gate.unwrap();
    assert_eq!(c.total(), (20 * case.model.epochs) as u64);
    assert!(c.rejected() <= 2, "{c:?}");
    if c.rejected() == 0 {
        for (a, b) in plain.rows.iter().zip(&gated.rows) {
            assert!((a.rms_h() / b.rms_h() - 1.0).abs() < 1e-9, "t = {}", a.t);
            assert!((a.nis / b.nis - 1.0).abs() < 1e-9);
            assert!((a.sigma_h() / b.sigma_h() - 1.0).abs() < 1e-9);
        }
    }
    // Bit-identical on one thread (fixed chunking, per-run streams).
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let again = pool.install(|| linear_mc::run_gated::<f64>(&case, &make, Some(&gate), &|_| {}).unwrap());
    assert_eq!(again.gate, gated.gate);
    assert!(again.rows.iter().zip(&gated.rows).all(|(a, b)| a.rms_h() == b.rms_h() && a.nis == b.nis));
}

/// With a bound on the run of rejections, the measurement after n χ² rejections in a row is
/// used (and counted as forced); a good measurement in between resets the run.
#[test]
fn forced_acceptance_after_the_maximum_run_of_rejections() {
    let p0 = SMatrix::<f64, 1, 1>::identity();
    let h = SMatrix::<f64, 1, 1>::identity();
    let r = SMatrix::<f64, 1, 1>::identity();
    let mut gate = Gate::new(0.99, 1).unwrap().with_max_consecutive(2);
    let mut f = make_filter::<f64, 1, 1>(FilterKind::Sqrt, SVector::zeros(), p0);
    let outlier = SVector::<f64, 1>::new(1e3);
    let kinds: Vec<u8> = [outlier, outlier, SVector::<f64, 1>::new(0.1), outlier, outlier, outlier]
        .iter()
        .map(|z| match gate.update(f.as_mut(), z, &h, &r) {
            GateOutcome::Accepted(_) => b'a',
            GateOutcome::Forced(_) => b'f',
            GateOutcome::Rejected { .. } => b'r',
        })
        .collect();
    assert_eq!(String::from_utf8(kinds).unwrap(), "rrarrf");
    assert_eq!((gate.counts.accepted, gate.counts.accepted_forced, gate.counts.rejected_chi2), (1, 1, 4));
}
