//! The covariance square-root Kalman filter: P = S Sᵀ with S upper triangular.
//!
//! - Measurement update: Carlson's triangular update (Carlson 1973, "Fast triangular
//!   formulation of the square root filter", AIAA J. 11(9); Bierman 1977; Grewal &
//!   Andrews ch. 6), one scalar component at a time after decorrelating R
//!   (the crate-internal `filters::sequential`). For z = h x + v, v ~ N(0, r): f = Sᵀ hᵀ and
//!   P⁺ = S (I − f fᵀ/α) Sᵀ, α = r + fᵀ f. With α_j = r + Σ_{k≤j} f_k² the bracket is Ŝ Ŝᵀ for
//!   the upper triangular Ŝ_jj = √(α_{j−1}/α_j), Ŝ_ij = −f_i f_j/√(α_{j−1} α_j), so column j
//!   of S⁺ = S Ŝ is √(α_{j−1}/α_j) s_j − f_j/√(α_{j−1} α_j) e_{j−1}, e_j = Σ_{k≤j} f_k s_k,
//!   and the gain is k = e_{N−1}/α_{N−1} = P hᵀ/α.
//! - Time update: Φ P Φᵀ + Q = A Aᵀ with A = [Φ S | G], Q = G Gᵀ. Householder reflections
//!   applied from the right, row by row from the last (Bierman 1977, the "triangular
//!   square-root time update"), bring A to [S⁻ 0] with S⁻ upper triangular; the reflections
//!   are orthogonal, so S⁻ S⁻ᵀ = A Aᵀ exactly in exact arithmetic and to rounding otherwise.
//!   G = diag √Q_ii for a diagonal Q (zeros skipped), else G_q D_q^{1/2} from
//!   the crate-internal `sequential::psd_factor` (U-D, or eigenvectors for a semi-definite Q; unlike
//!   Cholesky it accepts a semi-definite Q). S₀ = U D^{1/2} from the same factorisation of P₀,
//!   or the triangularisation of G D^{1/2} when that is not triangular.
//!
//! P itself is never formed inside the filter; it is positive semi-definite by construction
//! whatever the rounding, and the working range of S is the square root of that of P.

use super::sequential::{effective_gain, g_rows, psd_factor, whiten};
use super::{FilterError, Innovation, KalmanFilter};
use crate::math::real::Real;
use nalgebra::{SMatrix, SVector};

/// Square-root filter (Carlson measurement update, Householder time update).
#[derive(Debug, Clone)]
pub struct SquareRoot<T: Real, const N: usize> {
    x: SVector<T, N>,
    /// Upper triangular S, P = S Sᵀ.
    s: SMatrix<T, N, N>,
}

impl<T: Real, const N: usize> SquareRoot<T, N> {
    /// Start from x₀ and a symmetric positive semi-definite P₀.
    pub fn new(x0: SVector<T, N>, p0: SMatrix<T, N, N>) -> Self {
        let f = psd_factor(&p0);
        if f.triangular {
            return SquareRoot { x: x0, s: f.g * SMatrix::<T, N, N>::from_diagonal(&f.d.map(|v| v.sqrt())) };
        }
        let (g, dq, nq) = g_rows(&f);
        let g = SMatrix::<T, N, N>::from_diagonal(&dq.map(|v| v.sqrt())) * g;
        SquareRoot { x: x0, s: triangularise(SMatrix::zeros(), g, nq) }
    }

    /// The upper triangular square root S.
    pub fn factor(&self) -> &SMatrix<T, N, N> {
        &self.s
    }

    fn time_update(&mut self, phi: &SMatrix<T, N, N>, q: &SMatrix<T, N, N>) {
        self.x = phi * self.x;
        // Columns of `a` are the rows of Φ S; columns of `g` (first `nq` used) the rows of
        // G D_q^{1/2}.
        let a = (phi * self.s).transpose();
        let (g, dq, nq) = g_rows(&psd_factor(q));
        let g = SMatrix::<T, N, N>::from_diagonal(&dq.map(|v| v.sqrt())) * g;
        self.s = triangularise(a, g, nq);
    }

    fn measurement_update<const M: usize>(
        &mut self,
        z: &SVector<T, M>,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
    ) -> Result<Innovation<T, N, M>, FilterError> {
        let w = whiten(z, h, r)?;
        let nu = z - h * self.x;
        let hs = h * self.s;
        let s_inn = hs * hs.transpose() + r;
        let (mut x, mut s) = (self.x, self.s);
        let mut k_seq = SMatrix::<T, N, M>::zeros();
        let mut nis = T::zero();
        for i in 0..M {
            let hi = w.h.row(i).transpose();
            let nu_i = w.z[i] - hi.dot(&x);
            let f = s.transpose() * hi;
            let mut alpha = w.r[i];
            let mut e = SVector::<T, N>::zeros();
            for j in 0..N {
                let fj = f[j];
                let alpha_new = alpha + fj * fj;
                if fj != T::zero() {
                    let beta = (alpha / alpha_new).sqrt();
                    let gamma = fj / (alpha * alpha_new).sqrt();
                    for ii in 0..=j {
                        let sij = s[(ii, j)];
                        s[(ii, j)] = beta * sij - gamma * e[ii];
                        e[ii] += fj * sij;
                    }
                }
                alpha = alpha_new;
            }
            if !(alpha > T::zero() && alpha.is_finite()) {
                return Err(FilterError::SingularInnovation);
            }
            let k = e / alpha;
            x += k * nu_i;
            nis += nu_i * nu_i / alpha;
            k_seq.set_column(i, &k);
        }
        let gain = effective_gain(&k_seq, &w)?;
        self.x = x;
        self.s = s;
        Ok(Innovation { nu, s: s_inn, nis, gain })
    }
}

/// Upper triangular S with S Sᵀ = A Aᵀ for A = [A₁ | A₂] (module docs, time update): `a`
/// holds the rows of A₁ as columns, `g` the rows of A₂ as columns (first `nq` rows used).
fn triangularise<T: Real, const N: usize>(mut a: SMatrix<T, N, N>, mut g: SMatrix<T, N, N>, nq: usize) -> SMatrix<T, N, N> {
    let two = T::one() + T::one();
    for i in (0..N).rev() {
        // Row i over its active columns: block 1 columns 0..=i (rows 0..=i of column i of
        // `a`; the rest hold finished entries of S), block 2 columns 0..nq.
        let ni = i + 1;
        let sigma2 = a.column(i).rows(0, ni).norm_squared() + g.column(i).rows(0, nq).norm_squared();
        if sigma2 == T::zero() {
            continue;
        }
        let sigma = sigma2.sqrt();
        let xi = a[(i, i)];
        // v = x + sign(x_i) σ e_i maps x to −sign(x_i) σ e_i without cancellation.
        let sgn = if xi >= T::zero() { T::one() } else { -T::one() };
        a[(i, i)] = xi + sgn * sigma;
        let vtv = two * sigma * (sigma + xi.abs());
        let va = a.column(i).rows(0, ni).into_owned();
        let vg = g.column(i).into_owned();
        for r in 0..i {
            let dot = a.column(r).rows(0, ni).dot(&va) + g.column(r).rows(0, nq).dot(&vg.rows(0, nq));
            let c = two * dot / vtv;
            a.column_mut(r).rows_mut(0, ni).axpy(-c, &va, T::one());
            if nq > 0 {
                g.column_mut(r).rows_mut(0, nq).axpy(-c, &vg.rows(0, nq), T::one());
            }
        }
        // Row i is now σ e_i (sign chosen positive: flipping a column of S keeps S Sᵀ).
        for k in 0..i {
            a[(k, i)] = T::zero();
        }
        for k in 0..nq {
            g[(k, i)] = T::zero();
        }
        a[(i, i)] = sigma;
        if sgn > T::zero() {
            // The reflection left −σ in column i of row i; flip column i for the rows
            // above as well (rows r < i hold their column-i entry in a[(i, r)]).
            for r in 0..i {
                a[(i, r)] = -a[(i, r)];
            }
        }
    }
    let mut s = a.transpose();
    for j in 0..N {
        for i in j + 1..N {
            s[(i, j)] = T::zero();
        }
    }
    s
}

impl<T: Real, const N: usize, const M: usize> KalmanFilter<T, N, M> for SquareRoot<T, N> {
    fn name(&self) -> &'static str {
        "sqrt"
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
        let mut p = SMatrix::<T, N, N>::zeros();
        // (S Sᵀ)_ij = Σ_{k ≥ max(i,j)} S_ik S_jk, assembled symmetric.
        for j in 0..N {
            for i in 0..=j {
                let mut acc = T::zero();
                for k in j..N {
                    acc += self.s[(i, k)] * self.s[(j, k)];
                }
                p[(i, j)] = acc;
                p[(j, i)] = acc;
            }
        }
        p
    }
    fn boxed_clone(&self) -> Box<dyn KalmanFilter<T, N, M>> {
        Box::new(self.clone())
    }
}
