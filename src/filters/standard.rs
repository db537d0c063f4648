//! The covariance-form Kalman filter, in the seed's conventional update and in Joseph form.
//!
//! Time update (both): x⁻ = Φ x, P⁻ = Φ P Φᵀ + Q_k.
//! Measurement update (both): S = H P⁻ Hᵀ + R, K = P⁻ Hᵀ S⁻¹, x⁺ = x⁻ + K (z − H x⁻), and
//! - conventional (seed; Kalman 1960): P⁺ = (I − K H) P⁻, evaluated as P⁻ − K (H P⁻). Exact
//!   only for the optimal K; the rounding error of K enters P⁺ to first order and nothing
//!   keeps P⁺ symmetric.
//! - Joseph (Bucy & Joseph 1968): P⁺ = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ, a sum of a congruence
//!   and a positive semi-definite term, symmetric by construction and second-order insensitive
//!   to errors in K.
//!
//! The products skip the exact zeros of Φ, H and I − K H and equal the dense expressions above
//! bit for bit (the conventional form's as `p - k * (h * p)`); the dense forms stay in the
//! tests as the oracle. For N ≤ 32 (the seed's 13 states) Φ P Φᵀ, Φ x and the Joseph form's
//! (I − K H) P run over row blocks of four with Φ's structure cached between steps
//! (crate::math::blocked), compiled with AVX-512F/VL or else AVX when the CPU has it (the same
//! IEEE operations, so the same bits), P Hᵀ, H P and I − K H's observed columns are summed
//! over H's non-zeros directly (no per-call pattern), and the conventional P⁻ − K (H P⁻) is a
//! rank-M correction column by column; for N > 32, crate::math::structured.
//!
//! The conventional form's grouping changed once (it was (I − K H) P⁻ formed and multiplied):
//! P⁻ − K (H P⁻) is the same expression, rounded differently (within 1e-14 of max |P⁻| a step
//! on the seed's run, 1e-13 on random ones: tests/structured_kernels.rs), at less than half
//! the flops of the update (docs/performance.md, "The conventional update as a rank-M
//! correction").

use super::{normalised_innovation, FilterError, Innovation, KalmanFilter};
use crate::math::real::Real;
use crate::math::blocked::{congruence_planned_add_in_place, mul_blocks, mul_rows_t, Blocks, Plan, Rows, MAX_N};
use crate::math::structured::{congruence, mul_sparse, mul_sparse_t};
use nalgebra::{SMatrix, SVector};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Form {
    Conventional,
    Joseph,
}

#[derive(Debug, Clone)]
struct Covariance<T: Real, const N: usize> {
    x: SVector<T, N>,
    p: SMatrix<T, N, N>,
    /// Φ's zero structure, kept from the last predict (math::blocked).
    phi_plan: Plan<T, N>,
    /// I − K H's structure for the columns H observes (`ikh_key`: their bit mask, 0 = none yet):
    /// column k of I − K H is e_k where H's column k is zero.
    ikh_key: u64,
    ikh_blocks: Blocks<N>,
    ikh_rows: Rows<N>,
}

impl<T: Real, const N: usize> Covariance<T, N> {
    fn new(x: SVector<T, N>, p: SMatrix<T, N, N>) -> Self {
        Covariance { x, p, phi_plan: Plan::default(), ikh_key: 0, ikh_blocks: Blocks::empty(), ikh_rows: Rows::empty() }
    }

    fn predict(&mut self, phi: &SMatrix<T, N, N>, q: &SMatrix<T, N, N>) {
        if N <= MAX_N {
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512vl") {
                    // SAFETY: the CPU has AVX-512F and AVX-512VL.
                    return unsafe { self.predict_avx512(phi, q) };
                }
                if std::arch::is_x86_feature_detected!("avx") {
                    // SAFETY: the CPU has AVX.
                    return unsafe { self.predict_avx(phi, q) };
                }
            }
            return self.predict_blocked(phi, q);
        }
        self.x = phi * self.x;
        // Φ P Φᵀ skipping the zeros of Φ, bit for bit `phi * p * phi.transpose()`
        // (math::structured); Q is added whole (a diagonal Q costs 169 additions).
        self.p = congruence(phi, &self.p) + q;
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn predict_avx(&mut self, phi: &SMatrix<T, N, N>, q: &SMatrix<T, N, N>) {
        self.predict_blocked(phi, q)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl")]
    fn predict_avx512(&mut self, phi: &SMatrix<T, N, N>, q: &SMatrix<T, N, N>) {
        self.predict_blocked(phi, q)
    }

    /// x = Φ x, P = Φ P Φᵀ + Q over Φ's cached structure (math::blocked), bit for bit
    /// `phi * x` and `phi * p * phi.transpose() + q`.
    #[inline(always)]
    fn predict_blocked(&mut self, phi: &SMatrix<T, N, N>, q: &SMatrix<T, N, N>) {
        self.phi_plan.prepare(phi);
        self.x = mul_blocks(phi, &self.phi_plan.blocks, &self.x);
        congruence_planned_add_in_place(phi, &self.phi_plan, &mut self.p, q);
    }

    fn update<const M: usize>(
        &mut self,
        form: Form,
        z: &SVector<T, M>,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
    ) -> Result<Innovation<T, N, M>, FilterError> {
        if N <= MAX_N {
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512vl") {
                    // SAFETY: the CPU has AVX-512F and AVX-512VL.
                    return unsafe { self.update_avx512(form, z, h, r) };
                }
                if std::arch::is_x86_feature_detected!("avx") {
                    // SAFETY: the CPU has AVX.
                    return unsafe { self.update_avx(form, z, h, r) };
                }
            }
            return self.update_blocked(form, z, h, r);
        }
        let nu = z - h * self.x;
        let pht = mul_sparse_t(&self.p, h);
        let s = h * pht + r;
        let (s_inv, nis) = normalised_innovation(&nu, &s)?;
        let k = pht * s_inv;
        self.x += k * nu;
        // I − K H is the identity outside the columns H observes: the Joseph form's products
        // skip its zeros and equal the dense ones bit for bit (math::structured).
        match form {
            Form::Conventional => minus_gain_times_hp(&mut self.p, &k, &RowNonzeros::of(h)),
            Form::Joseph => {
                let ikh = SMatrix::<T, N, N>::identity() - mul_sparse(&k, h);
                self.p = congruence(&ikh, &self.p) + k * r * k.transpose();
            }
        }
        Ok(Innovation { nu, s, nis, gain: k })
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn update_avx<const M: usize>(
        &mut self,
        form: Form,
        z: &SVector<T, M>,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
    ) -> Result<Innovation<T, N, M>, FilterError> {
        self.update_blocked(form, z, h, r)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl")]
    fn update_avx512<const M: usize>(
        &mut self,
        form: Form,
        z: &SVector<T, M>,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
    ) -> Result<Innovation<T, N, M>, FilterError> {
        self.update_blocked(form, z, h, r)
    }

    /// The update over I − K H's structure (math::blocked), bit for bit the dense formulas.
    #[inline(always)]
    fn update_blocked<const M: usize>(
        &mut self,
        form: Form,
        z: &SVector<T, M>,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
    ) -> Result<Innovation<T, N, M>, FilterError> {
        let nu = z - h * self.x;
        // H's non-zeros listed once, for P Hᵀ here and H P in the conventional update.
        let hnz = RowNonzeros::of(h);
        // P Hᵀ: column m is Σ_{k: H_mk ≠ 0} P[:, k] H_mk in increasing k, as
        // `mul_sparse_t(&self.p, h)` sums it (no pattern built: H has M ≤ a few rows).
        let mut pht = SMatrix::<T, N, M>::zeros();
        for m in 0..M {
            let mut acc = [T::zero(); N];
            for e in 0..hnz.len[m] {
                let (c, hm) = hnz.at(m, e);
                let col = &self.p.as_slice()[c * N..c * N + N];
                for i in 0..N {
                    acc[i] += col[i] * hm;
                }
            }
            pht.as_mut_slice()[m * N..m * N + N].copy_from_slice(&acc);
        }
        let s = h * pht + r;
        let (s_inv, nis) = normalised_innovation(&nu, &s)?;
        let k = pht * s_inv;
        self.x += k * nu;
        match form {
            Form::Conventional => minus_gain_times_hp(&mut self.p, &k, &hnz),
            Form::Joseph => {
                let ikh = self.ikh_planned(&k, h);
                self.p = mul_rows_t(&mul_blocks(&ikh, &self.ikh_blocks, &self.p), &self.ikh_rows, &ikh) + k * r * k.transpose();
            }
        }
        Ok(Innovation { nu, s, nis, gain: k })
    }

    /// I − K H, its structure cached in `ikh_blocks` / `ikh_rows` (for the Joseph form).
    ///
    /// Column k of I − K H is e_k unless H's column k has a non-zero (NaN counts), so
    /// {k : H[:, k] ≠ 0} ∪ {the row itself} is a superset of its non-zeros by rows and by
    /// row blocks; cached by that column mask. The observed columns are formed as
    /// `identity() - mul_sparse(&k, h)` forms them: e_k − Σ_{m: H_mk ≠ 0} K[:, m] H_mk,
    /// summed in increasing m from zero.
    #[inline(always)]
    fn ikh_planned<const M: usize>(&mut self, k: &SMatrix<T, N, M>, h: &SMatrix<T, M, N>) -> SMatrix<T, N, N> {
        let mut key = 1u64 << 63;
        let mut ikh = SMatrix::<T, N, N>::identity();
        for c in 0..N {
            let mut acc = [T::zero(); N];
            let mut seen = false;
            for m in 0..M {
                let hm = h[(m, c)];
                if hm != T::zero() {
                    seen = true;
                    for i in 0..N {
                        acc[i] += k[(i, m)] * hm;
                    }
                }
            }
            if seen {
                key |= 1 << c;
                let col = &mut ikh.as_mut_slice()[c * N..c * N + N];
                for i in 0..N {
                    col[i] -= acc[i];
                }
            }
        }
        if key != self.ikh_key {
            let observed = |k: usize| key >> k & 1 == 1;
            self.ikh_blocks = Blocks::from_fn(|i, k| observed(k) || i == k);
            self.ikh_rows = Rows::from_fn(|j, k| observed(k) || j == k);
            self.ikh_key = key;
        }
        ikh
    }
}

/// The non-zeros of an M×N matrix (H) by rows, each row's in increasing column order (NaN
/// counts as non-zero).
struct RowNonzeros<T, const N: usize, const M: usize> {
    cols: [[usize; N]; M],
    vals: [[T; N]; M],
    len: [usize; M],
}

impl<T: Real, const N: usize, const M: usize> RowNonzeros<T, N, M> {
    #[inline(always)]
    fn of(h: &SMatrix<T, M, N>) -> Self {
        let mut nz = RowNonzeros { cols: [[0usize; N]; M], vals: [[T::zero(); N]; M], len: [0usize; M] };
        for m in 0..M {
            for c in 0..N {
                let v = h[(m, c)];
                if v != T::zero() {
                    nz.cols[m][nz.len[m]] = c;
                    nz.vals[m][nz.len[m]] = v;
                    nz.len[m] += 1;
                }
            }
        }
        nz
    }

    /// Row m's e-th (column, value) pair, e < `len[m]`, in increasing column order.
    #[inline(always)]
    fn at(&self, m: usize, e: usize) -> (usize, T) {
        (self.cols[m][e], self.vals[m][e])
    }
}

/// The conventional update's P⁺ = P − K (H P), bit for bit the dense `p - k * (h * p)` (up to
/// the sign of exact zeros), with H given by its non-zeros.
///
/// H P is summed over H's non-zeros only: entry (m, j) is Σ_{c: H_mc ≠ 0} H_mc P_cj in
/// increasing c, as the dense product sums it (a zero H_mc adds ±0, which changes no non-zero
/// sum); then column j of K (H P) is Σ_m K[:, m] (H P)_mj from zero in increasing m,
/// subtracted from P[:, j]. Algebraically (I − K H) P, the seed's form: the same first-order
/// sensitivity to the rounding of K and no symmetry imposed, at 2·nnz(H)·N + 2·M·N² + N²
/// flops on the non-zeros instead of the 2·nnz(H)·N + N + 2·nnz(I − K H)·N of forming
/// I − K H and multiplying (seed's DVL update with its 6 non-zeros of H: 1 001 against 2 379).
#[inline(always)]
fn minus_gain_times_hp<T: Real, const N: usize, const M: usize>(p: &mut SMatrix<T, N, N>, k: &SMatrix<T, N, M>, h: &RowNonzeros<T, N, M>) {
    let ks = k.as_slice();
    // Column j of the result needs column j of P only (H P's column j is H P[:, j]): in place.
    for pj in p.as_mut_slice().chunks_exact_mut(N) {
        let mut hp = [T::zero(); M];
        for m in 0..M {
            for e in 0..h.len[m] {
                let (c, hm) = h.at(m, e);
                hp[m] += hm * pj[c];
            }
        }
        let mut acc = [T::zero(); N];
        for m in 0..M {
            let km = &ks[m * N..m * N + N];
            for i in 0..N {
                acc[i] += km[i] * hp[m];
            }
        }
        for i in 0..N {
            pj[i] -= acc[i];
        }
    }
}

macro_rules! covariance_filter {
    ($name:ident, $form:expr, $label:literal, $doc:literal) => {
        #[doc = $doc]
        #[derive(Debug, Clone)]
        pub struct $name<T: Real, const N: usize> {
            inner: Covariance<T, N>,
        }

        impl<T: Real, const N: usize> $name<T, N> {
            /// A filter at x₀, P₀.
            pub fn new(x0: SVector<T, N>, p0: SMatrix<T, N, N>) -> Self {
                $name { inner: Covariance::new(x0, p0) }
            }
        }

        impl<T: Real, const N: usize, const M: usize> KalmanFilter<T, N, M> for $name<T, N> {
            fn name(&self) -> &'static str {
                $label
            }
            fn predict(&mut self, phi: &SMatrix<T, N, N>, q: &SMatrix<T, N, N>) {
                self.inner.predict(phi, q)
            }
            fn update(
                &mut self,
                z: &SVector<T, M>,
                h: &SMatrix<T, M, N>,
                r: &SMatrix<T, M, M>,
            ) -> Result<Innovation<T, N, M>, FilterError> {
                self.inner.update($form, z, h, r)
            }
            fn state(&self) -> SVector<T, N> {
                self.inner.x
            }
            fn set_state(&mut self, x: &SVector<T, N>) {
                self.inner.x = *x;
            }
            fn covariance(&self) -> SMatrix<T, N, N> {
                self.inner.p
            }
            fn boxed_clone(&self) -> Box<dyn KalmanFilter<T, N, M>> {
                Box::new(self.clone())
            }
        }
    };
}

covariance_filter!(Conventional, Form::Conventional, "conventional", "The seed's filter: P⁺ = (I − KH) P⁻.");
covariance_filter!(Joseph, Form::Joseph, "joseph", "Joseph form: P⁺ = (I − KH) P⁻ (I − KH)ᵀ + K R Kᵀ.");

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    /// Scalar-observed random walk: closed-form posterior variance p⁺ = p⁻ r / (p⁻ + r).
    #[test]
    fn both_forms_match_the_scalar_closed_form() {
        let p0 = SMatrix::<f64, 2, 2>::new(4.0, 0.0, 0.0, 1.0);
        let h = SMatrix::<f64, 1, 2>::new(1.0, 0.0);
        let r = SMatrix::<f64, 1, 1>::new(2.0);
        for kind in [0, 1] {
            let mut f: Box<dyn KalmanFilter<f64, 2, 1>> = if kind == 0 {
                Box::new(Conventional::new(SVector::zeros(), p0))
            } else {
                Box::new(Joseph::new(SVector::zeros(), p0))
            };
            let inn = f.update(&SVector::<f64, 1>::new(3.0), &h, &r).unwrap();
            let p = f.covariance();
            assert!((p[(0, 0)] - 4.0 * 2.0 / 6.0).abs() < 1e-14);
            assert!((f.state()[0] - 3.0 * 4.0 / 6.0).abs() < 1e-14);
            assert!((inn.nis - 9.0 / 6.0).abs() < 1e-14);
            assert!((p[(1, 1)] - 1.0).abs() < 1e-15);
        }
    }

    #[test]
    fn predict_propagates_covariance() {
        let mut f = Joseph::new(Vector2::new(1.0, 2.0), Matrix2::identity());
        let phi = Matrix2::new(1.0, 10.0, 0.0, 1.0);
        let q = Matrix2::new(0.0, 0.0, 0.0, 0.5);
        KalmanFilter::<f64, 2, 1>::predict(&mut f, &phi, &q);
        let p = KalmanFilter::<f64, 2, 1>::covariance(&f);
        assert_eq!(p, Matrix2::new(101.0, 10.0, 10.0, 1.5));
        assert_eq!(KalmanFilter::<f64, 2, 1>::state(&f), Vector2::new(21.0, 2.0));
    }
}
