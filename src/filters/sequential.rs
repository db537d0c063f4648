//! Pieces shared by the factored filters (UD and square root), which process a vector
//! measurement as M scalar measurements in sequence.
//!
//! Sequential processing is exact only when the components of v are uncorrelated. For a full R
//! the measurement is first whitened with the Cholesky factor R = L Lᵀ (Bierman 1977):
//! z' = L⁻¹ z, H' = L⁻¹ H, R' = I.
//!
//! The effective gain of the whole update (x⁺ = x⁻ + K ν, ν = z − H x⁻) follows from the
//! scalar gains k_i, each applied to its own sequential innovation ν'_i = z'_i − h'_i x⁽ⁱ⁻¹⁾.
//! Since x⁽ⁱ⁻¹⁾ − x⁻ = Σ_{j<i} k_j ν'_j, ν' = B⁻¹ L⁻¹ ν with B unit lower triangular,
//! B_ij = h'_i k_j (j < i); hence K = [k_1 … k_M] B⁻¹ L⁻¹. In exact arithmetic this is
//! P⁻ Hᵀ S⁻¹; built this way it is the gain the filter actually applied, so the Monte Carlo
//! shared-gain path reproduces the filter's own estimates.

use super::FilterError;
use crate::math::real::Real;
use nalgebra::{SMatrix, SVector};

/// A measurement made ready for sequential scalar processing.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Whitened<T: Real, const N: usize, const M: usize> {
    pub z: SVector<T, M>,
    pub h: SMatrix<T, M, N>,
    /// Variance of each decorrelated component (R_ii, or 1 after whitening).
    pub r: SVector<T, M>,
    /// The Cholesky factor L of R when R was not diagonal.
    pub l: Option<SMatrix<T, M, M>>,
}

fn is_diagonal<T: Real, const M: usize>(r: &SMatrix<T, M, M>) -> bool {
    (0..M).all(|i| (0..M).all(|j| i == j || r[(i, j)] == T::zero()))
}

/// Decorrelate (z, H, R). R must be symmetric positive definite: the factored updates divide
/// by the running innovation variance, which starts at R_ii.
pub(crate) fn whiten<T: Real, const N: usize, const M: usize>(
    z: &SVector<T, M>,
    h: &SMatrix<T, M, N>,
    r: &SMatrix<T, M, M>,
) -> Result<Whitened<T, N, M>, FilterError> {
    if is_diagonal(r) {
        let rd = r.diagonal();
        if !rd.iter().all(|&v| v > T::zero() && v.is_finite()) {
            return Err(FilterError::Factorisation("R is not positive definite"));
        }
        return Ok(Whitened { z: *z, h: *h, r: rd, l: None });
    }
    let l = nalgebra::Cholesky::new(*r).ok_or(FilterError::Factorisation("R is not positive definite"))?.l();
    let zw = l.solve_lower_triangular(z).ok_or(FilterError::Factorisation("R is singular"))?;
    let hw = l.solve_lower_triangular(h).ok_or(FilterError::Factorisation("R is singular"))?;
    Ok(Whitened { z: zw, h: hw, r: SVector::repeat(T::one()), l: Some(l) })
}

/// K = K_seq B⁻¹ L⁻¹ (module docs).
pub(crate) fn effective_gain<T: Real, const N: usize, const M: usize>(
    k_seq: &SMatrix<T, N, M>,
    w: &Whitened<T, N, M>,
) -> Result<SMatrix<T, N, M>, FilterError> {
    let mut b = SMatrix::<T, M, M>::identity();
    for i in 0..M {
        for j in 0..i {
            b[(i, j)] = (w.h.row(i) * k_seq.column(j))[0];
        }
    }
    // X = K_seq B⁻¹  ⇔  Bᵀ Xᵀ = K_seqᵀ.
    let xt = b
        .transpose()
        .solve_upper_triangular(&k_seq.transpose())
        .ok_or(FilterError::Factorisation("sequential gain matrix"))?;
    match &w.l {
        None => Ok(xt.transpose()),
        Some(l) => {
            // K = X L⁻¹  ⇔  Lᵀ Kᵀ = Xᵀ.
            let kt = l.transpose().solve_upper_triangular(&xt).ok_or(FilterError::Factorisation("R is singular"))?;
            Ok(kt.transpose())
        }
    }
}

/// A factorisation P = G diag(d) Gᵀ of a symmetric positive semi-definite matrix, d ≥ 0.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PsdFactor<T: Real, const N: usize> {
    pub g: SMatrix<T, N, N>,
    pub d: SVector<T, N>,
    /// G is unit upper triangular (a U-D factorisation; identity for a diagonal P).
    pub triangular: bool,
}

/// Factor a symmetric positive semi-definite matrix (P₀, or Q_k for the time update).
///
/// - Diagonal: G = I, d = diag (the seed's P₀ and Q_k).
/// - Otherwise U-D (Bierman 1977, "upper triangular" algorithm, columns from the last) on the
///   correlation matrix C = S⁻¹ P S⁻¹, S = diag √P_ii, which makes the pivot test scale-free
///   (states in rad and in m/s do not mix): U = S U_C S⁻¹, D = D_C ∘ diag P. Without pivoting
///   U-D is backward stable for a positive definite matrix.
/// - A semi-definite P (Van Loan's Q_k, of low rank) has pivots that are zero in exact
///   arithmetic; a pivot below N·ε may only be dropped if the rest of its column is equally
///   negligible, otherwise dropping it loses entries of order √(ε) (measured: 3·10⁻³ relative
///   in f32 on a random rank-2 Q). Then the factorisation falls back to [`pivoted_ldl`],
///   backward stable for semi-definite matrices; the filters' triangularising time updates
///   accept its non-triangular G.
pub(crate) fn psd_factor<T: Real, const N: usize>(p: &SMatrix<T, N, N>) -> PsdFactor<T, N> {
    if is_diagonal(p) {
        return PsdFactor { g: SMatrix::identity(), d: p.diagonal().map(|v| v.max(T::zero())), triangular: true };
    }
    if let Some((u, d)) = ud_factor_checked(p) {
        return PsdFactor { g: u, d, triangular: true };
    }
    let (g, d) = pivoted_ldl(p);
    PsdFactor { g, d, triangular: false }
}

/// L D Lᵀ with symmetric diagonal pivoting (largest remaining pivot first), on the correlation
/// scale, stopped when every remaining pivot is below N·ε: for a semi-definite matrix the
/// neglected Schur complement is then below N·ε in every entry (|s_ij| ≤ √(s_ii s_jj)), so the
/// factorisation is backward stable (Higham, "Analysis of the Cholesky decomposition of a
/// semi-definite matrix", 1990). G = S L (S = diag √P_ii) is lower triangular up to the
/// pivot permutation, which the filters' triangularising time updates do not need.
fn pivoted_ldl<T: Real, const N: usize>(p: &SMatrix<T, N, N>) -> (SMatrix<T, N, N>, SVector<T, N>) {
    let sd = SVector::<T, N>::from_fn(|i, _| if p[(i, i)] > T::zero() { p[(i, i)].sqrt() } else { T::zero() });
    let mut a = SMatrix::<T, N, N>::zeros();
    for j in 0..N {
        for i in 0..N {
            if sd[i] > T::zero() && sd[j] > T::zero() {
                a[(i, j)] = (p[(i, j)] + p[(j, i)]) * T::from_f(0.5) / sd[i] / sd[j];
            }
        }
    }
    let tol = T::from_f(N as f64) * T::EPSILON;
    let mut remaining = [true; N];
    let mut g = SMatrix::<T, N, N>::zeros();
    let mut d = SVector::<T, N>::zeros();
    for step in 0..N {
        let mut k = usize::MAX;
        let mut best = tol;
        for i in 0..N {
            if remaining[i] && a[(i, i)] > best {
                best = a[(i, i)];
                k = i;
            }
        }
        if k == usize::MAX {
            break;
        }
        remaining[k] = false;
        let dk = a[(k, k)];
        d[step] = dk;
        g[(k, step)] = T::one();
        for i in 0..N {
            if remaining[i] {
                g[(i, step)] = a[(i, k)] / dk;
            }
        }
        for j in 0..N {
            if !remaining[j] {
                continue;
            }
            let ljd = g[(j, step)] * dk;
            for i in 0..N {
                if remaining[i] {
                    a[(i, j)] -= g[(i, step)] * ljd;
                }
            }
        }
    }
    // Back from the correlation scale: P = (S L) D (S L)ᵀ.
    (SMatrix::<T, N, N>::from_diagonal(&sd) * g, d)
}

/// U-D factorisation on the correlation scale (see [`psd_factor`]); None when a negligible
/// pivot has a non-negligible column.
fn ud_factor_checked<T: Real, const N: usize>(p: &SMatrix<T, N, N>) -> Option<(SMatrix<T, N, N>, SVector<T, N>)> {
    let sd = SVector::<T, N>::from_fn(|i, _| if p[(i, i)] > T::zero() { p[(i, i)].sqrt() } else { T::zero() });
    let mut c = SMatrix::<T, N, N>::zeros();
    for j in 0..N {
        for i in 0..N {
            if sd[i] > T::zero() && sd[j] > T::zero() {
                // Symmetrised, so an input asymmetric by rounding factors consistently.
                let pij = (p[(i, j)] + p[(j, i)]) * T::from_f(0.5);
                c[(i, j)] = if i == j { T::one() } else { pij / sd[i] / sd[j] };
            } else if p[(i, j)] != T::zero() {
                // A non-zero covariance with a state of zero variance: not PSD as given.
                return None;
            }
        }
    }
    let mut u = SMatrix::<T, N, N>::identity();
    let mut d = SVector::<T, N>::zeros();
    let tol = T::from_f(N as f64) * T::EPSILON;
    for j in (0..N).rev() {
        if sd[j] == T::zero() {
            continue;
        }
        let mut dj = c[(j, j)];
        for k in j + 1..N {
            dj -= u[(j, k)] * u[(j, k)] * d[k];
        }
        let big = dj > tol;
        for i in 0..j {
            let mut s = c[(i, j)];
            for k in j + 1..N {
                s -= u[(i, k)] * d[k] * u[(j, k)];
            }
            if big {
                u[(i, j)] = s / dj;
            } else if s.abs() > tol {
                return None;
            }
        }
        if big {
            d[j] = dj;
        } else if !(dj.abs() <= tol) {
            // Negative beyond rounding, or NaN.
            return None;
        }
    }
    // Back from the correlation scale.
    for j in 0..N {
        d[j] *= p[(j, j)].max(T::zero());
        if sd[j] > T::zero() {
            for i in 0..j {
                u[(i, j)] = u[(i, j)] * sd[i] / sd[j];
            }
        }
    }
    Some((u, d))
}

/// Rows of G (columns of the returned matrix, the first `nq` used) for the factors with d > 0,
/// and their d: the second block of the filters' time-update arrays.
pub(crate) fn g_rows<T: Real, const N: usize>(f: &PsdFactor<T, N>) -> (SMatrix<T, N, N>, SVector<T, N>, usize) {
    let mut g = SMatrix::<T, N, N>::zeros();
    let mut dq = SVector::<T, N>::zeros();
    let mut nq = 0;
    for k in 0..N {
        if f.d[k] > T::zero() {
            for i in 0..N {
                g[(nq, i)] = f.g[(i, k)];
            }
            dq[nq] = f.d[k];
            nq += 1;
        }
    }
    (g, dq, nq)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    /// Semi-definite full matrices (rank 2 of 5) in f32: the factorisation must reproduce them
    /// to rounding. Dropping a negligible pivot with its non-negligible column (the plain U-D
    /// with a pivot threshold) left errors of 3·10⁻³ relative here.
    #[test]
    fn psd_factor_is_backward_stable_on_rank_deficient_f32_matrices() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut worst: f64 = 0.0;
        for _ in 0..2000 {
            let b = SMatrix::<f64, 5, 2>::from_fn(|_, _| rng.gen::<f64>() - 0.5);
            let q = b * b.transpose();
            let qf = q.map(|v| v as f32);
            let f = psd_factor(&qf);
            assert!(f.d.iter().all(|&v| v >= 0.0));
            let back = (f.g * SMatrix::<f32, 5, 5>::from_diagonal(&f.d) * f.g.transpose()).map(|v| v as f64);
            worst = worst.max((back - q).abs().max() / q.abs().max());
        }
        assert!(worst < 2e-6, "worst relative reconstruction error {worst:e}");
    }

    #[test]
    fn ud_factor_reproduces_spd_and_psd_matrices() {
        let a = Matrix3::new(2.0, 0.3, -0.1, 0.0, 1.0, 0.4, 0.0, 0.0, 0.5);
        let p = a * a.transpose();
        let f = psd_factor(&p);
        let (u, d) = (f.g, f.d);
        let back = u * Matrix3::from_diagonal(&d) * u.transpose();
        assert!((back - p).abs().max() < 1e-14);
        for j in 0..3 {
            assert_eq!(u[(j, j)], 1.0);
            for i in j + 1..3 {
                assert_eq!(u[(i, j)], 0.0);
            }
        }
        // Rank one: v vᵀ (either path: U-D with two dropped pivots, or eigenvectors).
        let v = Vector3::new(1.0, 2.0, 3.0);
        let p = v * v.transpose();
        let f = psd_factor(&p);
        assert!((f.g * Matrix3::from_diagonal(&f.d) * f.g.transpose() - p).abs().max() < 1e-13);
        assert_eq!(f.d.iter().filter(|&&x| x > 1e-12).count(), 1);
        // A diagonal semi-definite matrix: G = I, zeros kept.
        let f = psd_factor(&Matrix3::from_diagonal(&Vector3::new(0.0, 2.0, 0.0)));
        assert!(f.triangular && f.g == Matrix3::identity() && f.d == Vector3::new(0.0, 2.0, 0.0));
    }

    #[test]
    fn effective_gain_of_whitened_measurement_is_p_ht_s_inv() {
        // One-state-per-component check with a full R: K_eff must equal P Hᵀ S⁻¹ for the
        // sequential scalar gains of the whitened problem.
        let p = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        let h = SMatrix::<f64, 2, 3>::new(1.0, 0.5, 0.0, 0.0, 1.0, -1.0);
        let r = SMatrix::<f64, 2, 2>::new(0.5, 0.2, 0.2, 0.8);
        let w = whiten(&SVector::<f64, 2>::zeros(), &h, &r).unwrap();
        // Sequential covariance-form updates of the whitened components.
        let mut pp = p;
        let mut k_seq = SMatrix::<f64, 3, 2>::zeros();
        for i in 0..2 {
            let hi = w.h.row(i);
            let pht = pp * hi.transpose();
            let s = (hi * pht)[0] + w.r[i];
            let k = pht / s;
            k_seq.set_column(i, &k);
            pp -= k * hi * pp;
        }
        let k_eff = effective_gain(&k_seq, &w).unwrap();
        let direct = p * h.transpose() * (h * p * h.transpose() + r).try_inverse().unwrap();
        assert!((k_eff - direct).abs().max() < 1e-14, "{k_eff} vs {direct}");
    }
}
