//! The structured filter step (crate::math::structured: products that skip the zeros of Φ, H
//! and I − K H) against the dense formulas it replaced, on the seed's 13-state model.
//!
//! Oracle: the dense nalgebra expressions of the covariance filter, written out here
//! independently of src/filters/standard.rs (the conventional update as P − K (H P), the
//! grouping the filter uses, itself checked against (I − K H) P to rounding at every step:
//! `regrouping_error`), and the dense series Φ = Σ (AT)ⁿ/n!. The
//! structured code promises equality bit for bit (up to the sign of exact zeros), which is
//! stronger than the ~1e-12 relative a reordering would give; checked over 300 epochs of the
//! seed's covariance run in f64 and f32, for the seed's and Van Loan's Q_k.

use auvnav::filters::{Conventional, Joseph, KalmanFilter};
use auvnav::ins::error_model::{M, N};
use auvnav::math::discretize::{transition_series, Discretisation};
use auvnav::math::real::{cast, widen, Real};
use auvnav::math::structured::nonzeros;
use auvnav::paper::params::builtin;
use auvnav::paper::seed::{NoiseScale, SeedModel};
use nalgebra::{SMatrix, SVector};

fn same<T: Real, const R: usize, const C: usize>(a: &SMatrix<T, R, C>, b: &SMatrix<T, R, C>) -> bool {
    a.iter().zip(b.iter()).all(|(x, y)| x == y)
}

/// The dense covariance filter, for reference.
struct Dense<T: Real> {
    x: SVector<T, N>,
    p: SMatrix<T, N, N>,
}

impl<T: Real> Dense<T> {
    fn predict(&mut self, phi: &SMatrix<T, N, N>, q: &SMatrix<T, N, N>) {
        self.x = phi * self.x;
        self.p = phi * self.p * phi.transpose() + q;
    }
    fn update(&mut self, joseph: bool, z: &SVector<T, M>, h: &SMatrix<T, M, N>, r: &SMatrix<T, M, M>) {
        let nu = z - h * self.x;
        let pht = self.p * h.transpose();
        let s = h * pht + r;
        let s_inv = s.try_inverse().unwrap();
        let k = pht * s_inv;
        self.x += k * nu;
        let ikh = SMatrix::<T, N, N>::identity() - k * h;
        // The conventional form as the filter groups it, P − K (H P) (algebraically (I − K H) P:
        // `regrouping_error` checks the two agree to rounding).
        self.p = if joseph { ikh * self.p * ikh.transpose() + k * r * k.transpose() } else { self.p - k * (h * self.p) };
    }
}

/// max |(P − K (H P)) − (I − K H) P| / max |P| for one conventional update of `p`, in f64: the
/// rounding of the regrouping, which must stay a few ulps of P.
fn regrouping_error<const NN: usize, const MM: usize>(p: &SMatrix<f64, NN, NN>, h: &SMatrix<f64, MM, NN>, r: &SMatrix<f64, MM, MM>) -> f64 {
    let pht = p * h.transpose();
    let k = pht * (h * pht + r).try_inverse().unwrap();
    let a = p - k * (h * p);
    let b = (SMatrix::<f64, NN, NN>::identity() - k * h) * p;
    (a - b).amax() / p.amax()
}

fn run<T: Real>(how: Discretisation) {
    let model = SeedModel::new(builtin("printed").unwrap());
    let one = NoiseScale::ONE;
    let p0: SMatrix<T, N, N> = cast(&SMatrix::<f64, N, N>::from_diagonal(&model.p0_diag(&one)));
    let r: SMatrix<T, M, M> = cast(&model.r(&one));
    for joseph in [false, true] {
        let mut f: Box<dyn KalmanFilter<T, N, M>> =
            if joseph { Box::new(Joseph::new(SVector::zeros(), p0)) } else { Box::new(Conventional::new(SVector::zeros(), p0)) };
        let mut d = Dense { x: SVector::zeros(), p: p0 };
        for k in 1..=300 {
            let (phi, q) = model.discretise(k, &one, how);
            let (phi, q): (SMatrix<T, N, N>, SMatrix<T, N, N>) = (cast(&phi), cast(&q));
            f.predict(&phi, &q);
            d.predict(&phi, &q);
            assert!(same(&f.covariance(), &d.p), "predict {k} (joseph {joseph}, {})", T::NAME);
            let h: SMatrix<T, M, N> = cast(&model.measurement_matrix(k as f64 * model.step));
            // A non-zero innovation so the state path is exercised too.
            let z = SVector::<T, M>::new(T::from_f(0.004 * (k as f64).sin()), T::from_f(-0.003));
            if !joseph {
                let (p64, h64, r64) = (widen(&d.p), widen(&h), widen(&r));
                let e = regrouping_error(&p64, &h64, &r64);
                assert!(e <= 1e-14, "epoch {k}: P − K (H P) and (I − K H) P differ by {e:e} of max |P|");
            }
            f.update(&z, &h, &r).unwrap();
            d.update(joseph, &z, &h, &r);
            assert!(same(&f.covariance(), &d.p), "update {k} (joseph {joseph}, {})", T::NAME);
            assert!(same(&f.state(), &d.x), "state {k} (joseph {joseph}, {})", T::NAME);
        }
    }
}

#[test]
fn structured_filter_step_equals_the_dense_one_bit_for_bit_f64() {
    run::<f64>(Discretisation::Seed);
    run::<f64>(Discretisation::VanLoan);
}

#[test]
fn structured_filter_step_equals_the_dense_one_bit_for_bit_f32() {
    run::<f32>(Discretisation::Seed);
}

#[test]
fn structured_series_equals_the_dense_series_bit_for_bit() {
    let model = SeedModel::new(builtin("printed").unwrap());
    for k in [1, 50, 101, 700] {
        let a = model.system_matrix((k - 1) as f64 * model.step);
        // The dense series, written out (the oracle).
        let at = a * model.step;
        let (mut phi, mut term) = (SMatrix::<f64, N, N>::identity(), SMatrix::<f64, N, N>::identity());
        for n in 1..=60 {
            term = term * at / n as f64;
            let before = phi;
            phi += term;
            if phi == before {
                break;
            }
        }
        assert!(same(&transition_series(&a, model.step).phi, &phi), "epoch {k}");
    }
}

/// The structure the kernels exploit, as counted in docs/performance.md: Φ's non-zeros at the
/// seed's 10 s step and the DVL's H. (If the model gains couplings these counts change, and so
/// do the roofline's flop counts.)
#[test]
fn structure_of_the_seed_step() {
    let model = SeedModel::new(builtin("printed").unwrap());
    let (phi, _) = model.discretise(101, &NoiseScale::ONE, Discretisation::Seed);
    let h = model.measurement_matrix(1000.0);
    let a = model.system_matrix(1000.0);
    eprintln!("nnz(A) = {}, nnz(Φ) = {}, nnz(H) = {}", nonzeros(&a), nonzeros(&phi), nonzeros(&h));
    assert!(nonzeros(&phi) < N * N, "Φ is dense: nothing to skip");
    assert!(nonzeros(&h) < M * N);
    // math::blocked's row blocks of four, as counted in docs/performance.md: Φ's 24 (block, k)
    // pairs and I − K H's 31 (H observes 6 columns).
    use auvnav::math::blocked::{Blocks, Rows};
    let blocks = Blocks::<N>::from_fn(|i, k| phi[(i, k)] != 0.0);
    let observed: Vec<usize> = (0..N).filter(|&k| (0..M).any(|m| h[(m, k)] != 0.0)).collect();
    let ikh = Blocks::<N>::from_fn(|i, k| observed.contains(&k) || i == k);
    eprintln!("(block, k) pairs: Φ {}, I − K H {}; H observes {:?}", blocks.count(), ikh.count(), observed);
    assert_eq!((nonzeros(&phi), blocks.count(), Rows::<N>::from_fn(|i, k| phi[(i, k)] != 0.0).count()), (70, 24, 70));
    assert_eq!((observed.len(), ikh.count()), (6, 31));
}

/// The filter step over random structures (math::blocked caches Φ's structure between calls
/// and I − K H's by H's observed columns): random Φ = I + (a random sparse coupling), random
/// SPD P, a random 2×13 H with random zeros, random SPD R, a diagonal or full symmetric Q; three
/// steps with Φ's pattern and H's changing between them (a denser pattern after a sparser one
/// must rebuild the cache, a sparser one may keep it). Oracle: the dense formulas (`Dense`),
/// bit for bit up to the sign of exact zeros (stronger than the 1e-12 relative a reordering
/// would allow, which is also asserted so that a failure says how far apart they are).
mod random_steps {
    use super::{regrouping_error, Dense, M, N};
    use auvnav::filters::{Conventional, Joseph, KalmanFilter};
    use nalgebra::{SMatrix, SVector};
    use proptest::prelude::*;

    fn bits<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<u64> {
        m.iter().map(|v| if *v == 0.0 { 0 } else { v.to_bits() }).collect()
    }

    fn close<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> bool {
        let scale = b.amax().max(f64::MIN_POSITIVE);
        (a - b).amax() <= 1e-12 * scale
    }

    /// A value of magnitude 1e-6…1 from u ∈ [−1, 1], zero when `keep` < `sparsity`.
    fn entry(u: f64, keep: f64, sparsity: f64) -> f64 {
        if keep < sparsity {
            0.0
        } else {
            u.signum() * 10f64.powf(6.0 * u.abs() - 6.0)
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        #[test]
        fn blocked_filter_steps_equal_the_dense_formulas(
            vals in prop::collection::vec(-1.0f64..1.0, 3 * 169),
            keep in prop::collection::vec(0.0f64..1.0, 3 * 169 + 3 * 26),
            sparsity in prop::collection::vec(0.0f64..1.0, 6),
            l in prop::collection::vec(-1.0f64..1.0, 169),
            hv in prop::collection::vec(-1.0f64..1.0, 3 * 26),
            full_q in any::<bool>(),
            joseph in any::<bool>(),
        ) {
            // P₀ = L Lᵀ + 1e-6 I: symmetric positive definite.
            let lm = SMatrix::<f64, N, N>::from_fn(|i, j| if j <= i { l[i * N + j] } else { 0.0 });
            let p0 = lm * lm.transpose() + SMatrix::<f64, N, N>::identity() * 1e-6;
            let r = SMatrix::<f64, M, M>::new(2e-3, 1e-4, 1e-4, 3e-3);
            let mut f: Box<dyn KalmanFilter<f64, N, M>> =
                if joseph { Box::new(Joseph::new(SVector::zeros(), p0)) } else { Box::new(Conventional::new(SVector::zeros(), p0)) };
            let mut d = Dense { x: SVector::from_fn(|i, _| 0.01 * i as f64), p: p0 };
            f.set_state(&d.x);
            for step in 0..3 {
                let phi = SMatrix::<f64, N, N>::identity()
                    + SMatrix::<f64, N, N>::from_fn(|i, j| 0.1 * entry(vals[step * 169 + i * N + j], keep[step * 169 + i * N + j], sparsity[step]));
                let qd = SMatrix::<f64, N, N>::from_fn(|i, j| if i == j { 1e-8 * (1.0 + i as f64) } else { 0.0 });
                let q = if full_q { qd + lm.column(step) * lm.column(step).transpose() * 1e-9 } else { qd };
                let h = SMatrix::<f64, M, N>::from_fn(|m, j| {
                    let k = step * 26 + m * N + j;
                    entry(hv[k], keep[3 * 169 + k], sparsity[3 + step])
                });
                let z = SVector::<f64, M>::new(0.004 * (step as f64 + 1.0), -0.003);
                f.predict(&phi, &q);
                d.predict(&phi, &q);
                prop_assert!(close(&f.covariance(), &d.p), "predict {}", step);
                prop_assert_eq!(bits(&f.covariance()), bits(&d.p), "predict {}", step);
                prop_assert_eq!(bits(&f.state()), bits(&d.x), "predict state {}", step);
                // A singular S (H all zeros, R kept) cannot occur: R is SPD.
                if !joseph {
                    let e = regrouping_error(&d.p, &h, &r);
                    prop_assert!(e <= 1e-13, "step {}: P − K (H P) and (I − K H) P differ by {:e} of max |P|", step, e);
                }
                f.update(&z, &h, &r).unwrap();
                d.update(joseph, &z, &h, &r);
                prop_assert!(close(&f.covariance(), &d.p), "update {}", step);
                prop_assert_eq!(bits(&f.covariance()), bits(&d.p), "update {}", step);
                prop_assert_eq!(bits(&f.state()), bits(&d.x), "update state {}", step);
            }
        }
    }

    /// The seed's Φ pattern, then a Φ with a non-zero where the seed's has a structural zero
    /// (the cached plan must be rebuilt), then the seed's again, on one filter.
    #[test]
    fn a_denser_phi_after_the_seeds_rebuilds_the_cached_structure() {
        use auvnav::math::discretize::Discretisation;
        use auvnav::paper::params::builtin;
        use auvnav::paper::seed::{NoiseScale, SeedModel};
        let model = SeedModel::new(builtin("printed").unwrap());
        let one = NoiseScale::ONE;
        let p0 = SMatrix::<f64, N, N>::from_diagonal(&model.p0_diag(&one));
        let r = model.r(&one);
        let mut f = Conventional::<f64, N>::new(SVector::zeros(), p0);
        let mut d = Dense { x: SVector::zeros(), p: p0 };
        for k in 1..=6 {
            let (mut phi, q) = model.discretise(k, &one, Discretisation::Seed);
            if k % 3 == 2 {
                phi[(12, 0)] = 1e-3;
                phi[(1, 12)] = -2e-3;
            }
            let h = model.measurement_matrix(k as f64 * model.step);
            let z = SVector::<f64, M>::new(0.004, -0.003);
            KalmanFilter::<f64, N, M>::predict(&mut f, &phi, &q);
            d.predict(&phi, &q);
            assert_eq!(bits(&KalmanFilter::<f64, N, M>::covariance(&f)), bits(&d.p), "predict {k}");
            KalmanFilter::<f64, N, M>::update(&mut f, &z, &h, &r).unwrap();
            d.update(false, &z, &h, &r);
            assert_eq!(bits(&KalmanFilter::<f64, N, M>::covariance(&f)), bits(&d.p), "update {k}");
            assert_eq!(bits(&KalmanFilter::<f64, N, M>::state(&f)), bits(&d.x), "state {k}");
        }
    }
}

mod products {
    use auvnav::math::structured::{congruence, left_mul_sparse, mul_sparse, mul_sparse_t, mul_with_pattern, nonzeros, Pattern};
    use nalgebra::SMatrix;
    use proptest::prelude::*;

    /// A matrix with entries of magnitude 1e-8…1e3 and each entry zero with probability
    /// `sparsity`; a twentieth of the zeros are −0.
    fn structured<const R: usize, const C: usize>(vals: &[f64], mask: &[f64], sparsity: f64) -> SMatrix<f64, R, C> {
        SMatrix::from_fn(|i, j| {
            let k = i * C + j;
            if mask[k] < sparsity {
                if mask[k] < 0.05 * sparsity {
                    -0.0
                } else {
                    0.0
                }
            } else {
                let v = vals[k];
                v.signum() * 10f64.powf(11.0 * v.abs() - 8.0)
            }
        })
    }

    /// +0 and −0 are the one difference allowed (math::structured): they compare equal here.
    fn bits<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<u64> {
        m.iter().map(|v| if *v == 0.0 { 0 } else { v.to_bits() }).collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        /// Oracle: nalgebra's dense products, bit for bit.
        #[test]
        fn structured_products_equal_the_dense_ones_bit_for_bit(
            a in prop::collection::vec(-1.0f64..1.0, 169),
            am in prop::collection::vec(0.0f64..1.0, 169),
            b in prop::collection::vec(-1.0f64..1.0, 169),
            bm in prop::collection::vec(0.0f64..1.0, 169),
            sa in 0.0f64..0.95,
            sb in 0.0f64..0.95,
        ) {
            let x: SMatrix<f64, 13, 13> = structured(&a, &am, sa);
            let y: SMatrix<f64, 13, 13> = structured(&b, &bm, sb);
            prop_assert_eq!(bits(&mul_sparse(&x, &y)), bits(&(x * y)));
            prop_assert_eq!(bits(&mul_with_pattern(&x, &y, &Pattern::of(&y))), bits(&(x * y)));
            prop_assert_eq!(Pattern::of(&y).count(), nonzeros(&y));
            prop_assert_eq!(bits(&mul_sparse_t(&x, &y)), bits(&(x * y.transpose())));
            prop_assert_eq!(bits(&left_mul_sparse(&x, &y)), bits(&(x * y)));
            let p = y * y.transpose();
            prop_assert_eq!(bits(&congruence(&x, &p)), bits(&(x * p * x.transpose())));
            // Rectangular shapes: the DVL's 2×13 H against a 13×13 P, a 13×2 gain.
            let h: SMatrix<f64, 2, 13> = structured(&a[..26], &am[..26], sa);
            prop_assert_eq!(bits(&mul_sparse_t(&p, &h)), bits(&(p * h.transpose())));
            let k: SMatrix<f64, 13, 2> = SMatrix::from_fn(|i, j| b[2 * i + j]);
            prop_assert_eq!(bits(&mul_sparse(&k, &h)), bits(&(k * h)));
        }
    }

    #[test]
    fn f32_products_equal_the_dense_ones() {
        let x = SMatrix::<f32, 13, 13>::from_fn(|i, j| if (i * 7 + j * 3) % 4 == 0 { 0.0 } else { ((i + 2 * j) as f32).sin() });
        let y = SMatrix::<f32, 13, 13>::from_fn(|i, j| ((3 * i + j) as f32).cos() * 1e-3);
        assert_eq!(congruence(&x, &y), x * y * x.transpose());
        assert_eq!(left_mul_sparse(&x, &y), x * y);
        assert_eq!(mul_sparse(&y, &x), y * x);
    }

    /// A dense and an all-zero factor: the pattern's two extremes.
    #[test]
    fn dense_and_zero_factors() {
        let x = SMatrix::<f64, 13, 13>::from_fn(|i, j| 1.0 + (i * 13 + j) as f64 * 1e-3);
        let z = SMatrix::<f64, 13, 13>::zeros();
        assert_eq!(Pattern::of(&x).count(), 169);
        assert_eq!(Pattern::of(&z).count(), 0);
        assert_eq!(mul_sparse(&x, &x), x * x);
        assert_eq!(mul_sparse(&x, &z), z);
        assert_eq!(congruence(&z, &x), z);
    }
}
