//! The U-D and square-root filters against the Joseph form: the same estimates, covariances,
//! gains and innovation statistics in f64, on the seed's model and on random systems.
//!
//! The oracle is a second, independent algorithm (the covariance-form Joseph update, which
//! shares no code with the factored updates).

use auvnav::ins::error_model::{M, N};
use auvnav::filters::{make_filter, FilterKind, KalmanFilter};
use auvnav::paper::params::builtin;
use auvnav::math::discretize::Discretisation;
use auvnav::paper::seed::{NoiseScale, SeedModel};
use nalgebra::{DMatrix, SMatrix, SVector};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// max_ij |A_ij − B_ij| / √(B_ii B_jj): covariance difference in correlation units.
fn cov_rel_diff<const K: usize>(a: &SMatrix<f64, K, K>, b: &SMatrix<f64, K, K>) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 0..K {
        for j in 0..K {
            let scale = (b[(i, i)] * b[(j, j)]).sqrt();
            let d = (a[(i, j)] - b[(i, j)]).abs();
            if scale > 0.0 {
                worst = worst.max(d / scale);
            } else {
                assert!(d == 0.0 || a[(i, j)].abs() < 1e-300, "nonzero entry where the oracle has zero variance");
            }
        }
    }
    worst
}

/// max_i |a_i − b_i| / √P_ii: estimate difference in σ units.
fn state_rel_diff<const K: usize>(a: &SVector<f64, K>, b: &SVector<f64, K>, p: &SMatrix<f64, K, K>) -> f64 {
    (0..K)
        .filter(|&i| p[(i, i)] > 0.0)
        .map(|i| (a[i] - b[i]).abs() / p[(i, i)].sqrt())
        .fold(0.0, f64::max)
}

/// Run Joseph, UD and sqrt on the seed's matched case with one simulated measurement record
/// and compare at every epoch.
fn seed_case_agrees(params: &str, how: Discretisation) {
    let model = SeedModel::new(builtin(params).unwrap());
    let one = NoiseScale::ONE;
    let p0 = SMatrix::<f64, N, N>::from_diagonal(&model.p0_diag(&one));
    let r = model.r(&one);
    let mut filters: Vec<Box<dyn KalmanFilter<f64, N, M>>> = [FilterKind::Joseph, FilterKind::Ud, FilterKind::Sqrt]
        .iter()
        .map(|&k| make_filter::<f64, N, M>(k, SVector::zeros(), p0))
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut normal = || -> f64 { rng.sample(StandardNormal) };
    let mut x = SVector::<f64, N>::from_fn(|i, _| p0[(i, i)].sqrt() * normal());
    let (mut worst_p, mut worst_x, mut worst_k, mut worst_nis) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for k in 1..=model.epochs {
        let t = k as f64 * model.step;
        let (phi, q) = model.discretise(k, &one, how);
        let sq = {
            let e = nalgebra::SymmetricEigen::new(q);
            e.eigenvectors * SMatrix::<f64, N, N>::from_diagonal(&e.eigenvalues.map(|v| v.max(0.0).sqrt()))
        };
        x = phi * x + sq * SVector::<f64, N>::from_fn(|_, _| normal());
        let h = model.measurement_matrix(t);
        let z = h * x + SVector::<f64, M>::from_fn(|i, _| r[(i, i)].sqrt() * normal());
        let mut inns = Vec::new();
        for f in filters.iter_mut() {
            f.predict(&phi, &q);
            inns.push(f.update(&z, &h, &r).unwrap());
        }
        let pj = filters[0].covariance();
        let xj = filters[0].state();
        for (f, inn) in filters.iter().zip(&inns).skip(1) {
            worst_p = worst_p.max(cov_rel_diff(&f.covariance(), &pj));
            worst_x = worst_x.max(state_rel_diff(&f.state(), &xj, &pj));
            // Gains relative to their column norm; NIS relative.
            for c in 0..M {
                let d = (inn.gain.column(c) - inns[0].gain.column(c)).norm() / inns[0].gain.column(c).norm();
                worst_k = worst_k.max(d);
            }
            worst_nis = worst_nis.max((inn.nis - inns[0].nis).abs() / inns[0].nis.max(1e-3));
            assert!(cov_rel_diff(&inn.s, &inns[0].s) < 1e-12);
        }
    }
    eprintln!("{params} {how:?}: max |ΔP| {worst_p:e} (corr. units), |Δx| {worst_x:e} σ, |ΔK| {worst_k:e}, |ΔNIS| {worst_nis:e}");
    assert!(worst_p < 1e-9, "{params} {how:?}: covariance differs by {worst_p:e} (correlation units)");
    assert!(worst_x < 1e-9, "{params} {how:?}: estimate differs by {worst_x:e} σ");
    assert!(worst_k < 1e-9, "{params} {how:?}: gain differs by {worst_k:e}");
    assert!(worst_nis < 1e-9, "{params} {how:?}: NIS differs by {worst_nis:e}");
}

#[test]
fn ud_and_sqrt_equal_joseph_on_the_seed_case() {
    seed_case_agrees("printed", Discretisation::Seed);
    seed_case_agrees("nominal", Discretisation::Seed);
}

#[test]
fn ud_and_sqrt_equal_joseph_with_full_van_loan_q() {
    seed_case_agrees("printed", Discretisation::VanLoan);
}

/// The effective gain really is the one applied: x⁺ − x⁻ = K ν, for a full (non-diagonal) R.
#[test]
fn effective_gain_reproduces_the_state_change_with_correlated_r() {
    let model = SeedModel::new(builtin("printed").unwrap());
    let p0 = SMatrix::<f64, N, N>::from_diagonal(&model.p0_diag(&NoiseScale::ONE));
    let r = SMatrix::<f64, M, M>::new(2.5e-5, 1.0e-5, 1.0e-5, 3.0e-5);
    let h = model.measurement_matrix(0.0);
    let (phi, q) = model.discretise(1, &NoiseScale::ONE, Discretisation::Seed);
    for kind in [FilterKind::Ud, FilterKind::Sqrt] {
        let mut f = make_filter::<f64, N, M>(kind, SVector::zeros(), p0);
        let mut j = make_filter::<f64, N, M>(FilterKind::Joseph, SVector::zeros(), p0);
        f.predict(&phi, &q);
        j.predict(&phi, &q);
        let z = SVector::<f64, M>::new(0.03, -0.02);
        let before = f.state();
        let inn = f.update(&z, &h, &r).unwrap();
        let ij = j.update(&z, &h, &r).unwrap();
        let dx = f.state() - before;
        assert!((dx - inn.gain * inn.nu).norm() <= 1e-12 * dx.norm(), "{kind:?}");
        assert!(cov_rel_diff(&f.covariance(), &j.covariance()) < 1e-12, "{kind:?}");
        assert!((inn.nis - ij.nis).abs() < 1e-12 * ij.nis, "{kind:?}");
    }
}

/// One step of a random system: (Φ, Q, H, R, z).
type Step<const K: usize, const L: usize> =
    (SMatrix<f64, K, K>, SMatrix<f64, K, K>, SMatrix<f64, L, K>, SMatrix<f64, L, L>, SVector<f64, L>);

/// A random well-conditioned system of size (K, L).
struct System<const K: usize, const L: usize> {
    p0: SMatrix<f64, K, K>,
    steps: Vec<Step<K, L>>,
}

fn random_system<const K: usize, const L: usize>(seed: u64, full_r: bool, q_rank: usize) -> System<K, L> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut g = |s: f64| -> f64 { s * rng.sample::<f64, _>(StandardNormal) };
    let a = SMatrix::<f64, K, K>::from_fn(|_, _| g(1.0));
    let p0 = a * a.transpose() + SMatrix::<f64, K, K>::identity() * 0.5;
    let steps = (0..6)
        .map(|_| {
            // ‖Φ − I‖ ≈ 0.4 whatever K, so P neither explodes nor collapses over the steps.
            let phi = SMatrix::<f64, K, K>::identity() + SMatrix::<f64, K, K>::from_fn(|_, _| g(0.2 / (K as f64).sqrt()));
            // Q of rank q_rank (semi-definite when q_rank < K), full.
            let b = DMatrix::<f64>::from_fn(K, q_rank, |_, _| g(0.2));
            let qd = &b * b.transpose();
            let q = SMatrix::<f64, K, K>::from_fn(|i, j| qd[(i, j)]);
            let h = SMatrix::<f64, L, K>::from_fn(|_, _| g(1.0));
            let r = if full_r {
                let c = SMatrix::<f64, L, L>::from_fn(|_, _| g(0.5));
                c * c.transpose() + SMatrix::<f64, L, L>::identity() * 0.2
            } else {
                SMatrix::<f64, L, L>::from_diagonal(&SVector::<f64, L>::from_fn(|_, _| 0.2 + g(1.0).abs()))
            };
            let z = SVector::<f64, L>::from_fn(|_, _| g(2.0));
            (phi, q, h, r, z)
        })
        .collect();
    System { p0, steps }
}

fn check_random<const K: usize, const L: usize>(seed: u64, full_r: bool, q_rank: usize) -> Result<(), TestCaseError> {
    let sys = random_system::<K, L>(seed, full_r, q_rank);
    let x0 = SVector::<f64, K>::from_fn(|i, _| i as f64 * 0.1);
    let mut j = make_filter::<f64, K, L>(FilterKind::Joseph, x0, sys.p0);
    let mut others: Vec<_> = [FilterKind::Ud, FilterKind::Sqrt].iter().map(|&k| make_filter::<f64, K, L>(k, x0, sys.p0)).collect();
    for (phi, q, h, r, z) in &sys.steps {
        j.predict(phi, q);
        let ij = j.update(z, h, r).unwrap();
        for f in others.iter_mut() {
            f.predict(phi, q);
            let inn = f.update(z, h, r).unwrap();
            let pj = j.covariance();
            prop_assert!(cov_rel_diff(&f.covariance(), &pj) < 1e-9, "{} P: {:e}", f.name(), cov_rel_diff(&f.covariance(), &pj));
            prop_assert!(state_rel_diff(&f.state(), &j.state(), &pj) < 1e-9, "{} x", f.name());
            prop_assert!((inn.gain - ij.gain).norm() <= 1e-9 * ij.gain.norm(), "{} K", f.name());
            prop_assert!((inn.nis - ij.nis).abs() <= 1e-9 * ij.nis.max(1e-6), "{} NIS", f.name());
            prop_assert!((inn.s - ij.s).norm() <= 1e-10 * ij.s.norm(), "{} S", f.name());
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn factored_filters_equal_joseph_n3_m1(seed in any::<u64>(), q_rank in 0usize..=3) {
        check_random::<3, 1>(seed, false, q_rank)?;
    }

    #[test]
    fn factored_filters_equal_joseph_n5_m2(seed in any::<u64>(), full_r in any::<bool>(), q_rank in 0usize..=5) {
        check_random::<5, 2>(seed, full_r, q_rank)?;
    }

    #[test]
    fn factored_filters_equal_joseph_n8_m3(seed in any::<u64>(), full_r in any::<bool>(), q_rank in 1usize..=8) {
        check_random::<8, 3>(seed, full_r, q_rank)?;
    }

    #[test]
    fn factored_filters_equal_joseph_n13_m2(seed in any::<u64>(), full_r in any::<bool>(), q_rank in 1usize..=13) {
        check_random::<13, 2>(seed, full_r, q_rank)?;
    }
}

/// f32: on random well-conditioned systems the factored filters in single precision follow
/// the f64 Joseph filter to single-precision accuracy (the oracle is the f64 run).
fn check_random_f32<const K: usize, const L: usize>(seed: u64, full_r: bool, q_rank: usize) -> Result<(), TestCaseError> {
    use auvnav::math::real::{cast, widen};
    let sys = random_system::<K, L>(seed, full_r, q_rank);
    let x0 = SVector::<f64, K>::from_fn(|i, _| i as f64 * 0.1);
    let mut j = make_filter::<f64, K, L>(FilterKind::Joseph, x0, sys.p0);
    let mut others: Vec<_> =
        [FilterKind::Ud, FilterKind::Sqrt].iter().map(|&k| make_filter::<f32, K, L>(k, cast(&x0), cast(&sys.p0))).collect();
    for (phi, q, h, r, z) in &sys.steps {
        j.predict(phi, q);
        j.update(z, h, r).unwrap();
        let pj = j.covariance();
        for f in others.iter_mut() {
            f.predict(&cast(phi), &cast(q));
            f.update(&cast(z), &cast(h), &cast(r)).unwrap();
            let p = widen(&f.covariance());
            let lam = auvnav::analysis::diagnostics::PdDiagnostics::of(&pj).min_corr_eigenvalue;
            prop_assert!(cov_rel_diff(&p, &pj) < 2e-3, "{} P: {:e}, min corr eig {lam:e}", f.name(), cov_rel_diff(&p, &pj));
            prop_assert!(state_rel_diff(&widen(&f.state()), &j.state(), &pj) < 2e-3, "{} x", f.name());
            prop_assert!(auvnav::analysis::diagnostics::PdDiagnostics::of(&f.covariance()).negative_diagonals == 0);
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    #[test]
    fn factored_filters_f32_follow_f64_n5_m2(seed in any::<u64>(), full_r in any::<bool>(), q_rank in 1usize..=5) {
        check_random_f32::<5, 2>(seed, full_r, q_rank)?;
    }

    #[test]
    fn factored_filters_f32_follow_f64_n13_m2(seed in any::<u64>(), full_r in any::<bool>(), q_rank in 1usize..=13) {
        check_random_f32::<13, 2>(seed, full_r, q_rank)?;
    }
}

