//! The U-D factorised Kalman filter: P = U D Uᵀ, U unit upper triangular, D diagonal ≥ 0.
//!
//! - Measurement update: Bierman's algorithm (Bierman 1977, "Factorization Methods for
//!   Discrete Sequential Estimation"; Grewal & Andrews, "Kalman Filtering: Theory and
//!   Practice", ch. 6), one scalar component at a time after decorrelating R
//!   (the crate-internal `filters::sequential`). For a scalar z = h x + v, v ~ N(0, r): f = Uᵀ hᵀ, v = D f,
//!   α₀ = r + f₀ v₀, d₀ ← d₀ r/α₀, b₀ = v₀, and for j = 1 … N−1:
//!   α_j = α_{j−1} + f_j v_j, d_j ← d_j α_{j−1}/α_j, λ = −f_j/α_{j−1},
//!   U_ij ← U_ij + λ b_i and b_i ← b_i + v_j U_ij(old) for i < j, b_j = v_j;
//!   then k = b/α_{N−1} and x ← x + k (z − h x). Every new d_j is an old one times a ratio of
//!   positive numbers, so D stays non-negative whatever the rounding.
//! - Time update: Thornton's modified weighted Gram–Schmidt (Thornton 1976; Bierman 1977;
//!   Grewal & Andrews ch. 6). With Q = G D_q Gᵀ, Φ P Φᵀ + Q = W D̃ Wᵀ for W = [Φ U | G],
//!   D̃ = diag(D, D_q); the rows w_j of W are D̃-orthogonalised from the last:
//!   d_j = w_jᵀ D̃ w_j, U_ij = w_iᵀ D̃ w_j / d_j, w_i ← w_i − U_ij w_j (i < j).
//!   Q is factored by the crate-internal `sequential::psd_factor` (U-D, or eigenvectors for a
//!   semi-definite Q); a diagonal Q (the seed's Q_k) is used as it is, G = I, zero entries
//!   skipped. P₀ is factored the same way; when that gives a non-triangular G (a semi-definite
//!   full P₀), U and D come from one Thornton step with an empty first block.
//!
//! The work is done on columns of Wᵀ, which are contiguous in nalgebra's column-major storage.

use super::sequential::{effective_gain, g_rows, psd_factor, whiten};
use super::{FilterError, Innovation, KalmanFilter};
use crate::math::real::Real;
use nalgebra::{SMatrix, SVector};

/// U-D filter (Bierman measurement update, Thornton time update).
#[derive(Debug, Clone)]
pub struct Ud<T: Real, const N: usize> {
    x: SVector<T, N>,
    u: SMatrix<T, N, N>,
    d: SVector<T, N>,
}

impl<T: Real, const N: usize> Ud<T, N> {
    /// Start from x₀ and a symmetric positive semi-definite P₀.
    pub fn new(x0: SVector<T, N>, p0: SMatrix<T, N, N>) -> Self {
        let f = psd_factor(&p0);
        if f.triangular {
            return Ud { x: x0, u: f.g, d: f.d };
        }
        let (mut g, dq, nq) = g_rows(&f);
        let (u, d) = thornton(&mut SMatrix::zeros(), &SVector::zeros(), &mut g, &dq, nq);
        Ud { x: x0, u, d }
    }

    /// The factors (U, D).
    pub fn factors(&self) -> (&SMatrix<T, N, N>, &SVector<T, N>) {
        (&self.u, &self.d)
    }

    fn time_update(&mut self, phi: &SMatrix<T, N, N>, q: &SMatrix<T, N, N>) {
        self.x = phi * self.x;
        // Columns of `a` are the rows of Φ U; columns of `g` (first `nq` used) the rows of G.
        let mut a = (phi * self.u).transpose();
        let (mut g, dq, nq) = g_rows(&psd_factor(q));
        let (u, d) = thornton(&mut a, &self.d, &mut g, &dq, nq);
        self.u = u;
        self.d = d;
    }

    fn measurement_update<const M: usize>(
        &mut self,
        z: &SVector<T, M>,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
    ) -> Result<Innovation<T, N, M>, FilterError> {
        let w = whiten(z, h, r)?;
        let nu = z - h * self.x;
        let hu = h * self.u;
        let s = hu * SMatrix::<T, N, N>::from_diagonal(&self.d) * hu.transpose() + r;
        // Work on copies so that a failed update leaves the filter unchanged.
        let (mut x, mut u, mut d) = (self.x, self.u, self.d);
        let mut k_seq = SMatrix::<T, N, M>::zeros();
        let mut nis = T::zero();
        for i in 0..M {
            let hi = w.h.row(i).transpose();
            let nu_i = w.z[i] - hi.dot(&x);
            let f = u.transpose() * hi;
            let v = f.component_mul(&d);
            let mut alpha = w.r[i] + f[0] * v[0];
            if !(alpha > T::zero()) {
                return Err(FilterError::SingularInnovation);
            }
            d[0] = d[0] * w.r[i] / alpha;
            let mut b = SVector::<T, N>::zeros();
            b[0] = v[0];
            for j in 1..N {
                let beta = alpha;
                alpha += f[j] * v[j];
                let lambda = -f[j] / beta;
                d[j] = d[j] * beta / alpha;
                for ii in 0..j {
                    let uij = u[(ii, j)];
                    u[(ii, j)] = uij + b[ii] * lambda;
                    b[ii] += v[j] * uij;
                }
                b[j] = v[j];
            }
            if !alpha.is_finite() {
                return Err(FilterError::SingularInnovation);
            }
            let k = b / alpha;
            x += k * nu_i;
            nis += nu_i * nu_i / alpha;
            k_seq.set_column(i, &k);
        }
        let gain = effective_gain(&k_seq, &w)?;
        self.x = x;
        self.u = u;
        self.d = d;
        Ok(Innovation { nu, s, nis, gain })
    }
}

/// Modified weighted Gram–Schmidt (module docs): W D̃ Wᵀ = U D Uᵀ for W = [W₁ | W₂],
/// D̃ = diag(d₁, d₂). `a` holds the rows of W₁ as columns, `g` the rows of W₂ as columns (only
/// its first `nq` rows are used); both are overwritten.
fn thornton<T: Real, const N: usize>(
    a: &mut SMatrix<T, N, N>,
    d1: &SVector<T, N>,
    g: &mut SMatrix<T, N, N>,
    dq: &SVector<T, N>,
    nq: usize,
) -> (SMatrix<T, N, N>, SVector<T, N>) {
    let mut u = SMatrix::<T, N, N>::identity();
    let mut d = SVector::<T, N>::zeros();
    for j in (0..N).rev() {
        // Row j of W, weighted by D̃: the columns a_j ∘ d₁, g_j ∘ d₂.
        let aj = a.column(j).into_owned();
        let gj = g.column(j).into_owned();
        let waj = aj.component_mul(d1);
        let wgj = gj.component_mul(dq);
        let dj = aj.dot(&waj) + gj.dot(&wgj);
        d[j] = dj;
        // d_j is a sum of squares with non-negative weights: zero means the row is zero in
        // the D̃-metric and there is nothing to remove from the others (a NaN from a NaN Φ
        // or Q is left to propagate, so the diagnostics see it).
        if dj == T::zero() {
            continue;
        }
        for i in 0..j {
            let uij = (a.column(i).dot(&waj) + g.column(i).dot(&wgj)) / dj;
            u[(i, j)] = uij;
            a.column_mut(i).axpy(-uij, &aj, T::one());
            if nq > 0 {
                g.column_mut(i).axpy(-uij, &gj, T::one());
            }
        }
    }
    (u, d)
}

impl<T: Real, const N: usize, const M: usize> KalmanFilter<T, N, M> for Ud<T, N> {
    fn name(&self) -> &'static str {
        "ud"
    }
    fn predict(&mut self, phi: &SMatrix<T, N, N>, q: &SMatrix<T, N, N>) {
        self.time_update(phi, q)
    }
    fn update(
        &mut self,
        z: &SVector<T, M>,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
    ) -> Result<Innovation<T, N, M>, FilterError> {
        self.measurement_update(z, h, r)
    }
    fn state(&self) -> SVector<T, N> {
        self.x
    }
    fn set_state(&mut self, x: &SVector<T, N>) {
        self.x = *x;
    }
    fn covariance(&self) -> SMatrix<T, N, N> {
        // U D Uᵀ = Σ_k d_k u_k u_kᵀ, assembled symmetric.
        let mut p = SMatrix::<T, N, N>::zeros();
        for k in 0..N {
            let dk = self.d[k];
            if dk == T::zero() {
                continue;
            }
            for j in 0..=k {
                let ujk = self.u[(j, k)] * dk;
                for i in 0..=j {
                    p[(i, j)] += self.u[(i, k)] * ujk;
                }
            }
        }
        for j in 0..N {
            for i in j + 1..N {
                p[(i, j)] = p[(j, i)];
            }
        }
        p
    }
    fn boxed_clone(&self) -> Box<dyn KalmanFilter<T, N, M>> {
        Box::new(self.clone())
    }
}
