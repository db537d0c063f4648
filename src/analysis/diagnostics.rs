//! Positive-definiteness diagnostics of a covariance matrix.
//!
//! The seed blames round-off for a loss of non-negative-definiteness; these measure it:
//! - asymmetry max |P − Pᵀ| (absolute, and relative to √(P_ii P_jj));
//! - the smallest eigenvalue of the correlation-normalised symmetric part
//!   C = D^{-1/2} ½(P + Pᵀ) D^{-1/2}, D = diag P: 1 for uncorrelated states, 0 for a singular
//!   P, negative for an indefinite one; scale-free, so states of very different units
//!   (radians of latitude and rad/s of drift) can be compared;
//! - whether a Cholesky factorisation in the filter's own precision succeeds;
//! - the number of negative diagonal entries.

use crate::math::real::Real;
use nalgebra::SMatrix;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
/// Positive-definiteness diagnostics of one covariance matrix.
pub struct PdDiagnostics {
    /// Largest |P_ij − P_ji|.
    pub max_asymmetry: f64,
    /// Largest |P_ij − P_ji| / √(P_ii P_jj).
    pub max_relative_asymmetry: f64,
    /// Smallest eigenvalue of the correlation matrix (over states with positive variance).
    pub min_corr_eigenvalue: f64,
    /// Whether a Cholesky factorisation succeeds.
    pub cholesky_ok: bool,
    /// Number of negative or non-finite diagonal entries.
    pub negative_diagonals: usize,
}

impl PdDiagnostics {
    /// A list of diagnostics (a run's, epoch by epoch) as shard-record words: the length, then
    /// each one's three numbers, Cholesky flag and negative-diagonal count.
    pub fn encode_list(list: &[PdDiagnostics], w: &mut crate::math::words::WordWriter) {
        w.usize(list.len());
        for d in list {
            w.f64s(&[d.max_asymmetry, d.max_relative_asymmetry, d.min_corr_eigenvalue]);
            w.u64(u64::from(d.cholesky_ok));
            w.usize(d.negative_diagonals);
        }
    }

    /// [`PdDiagnostics::encode_list`] read back: at most `max_len` entries, of a matrix of
    /// `states` states.
    pub fn decode_list(r: &mut crate::math::words::WordReader, max_len: usize, states: usize) -> Result<Vec<PdDiagnostics>, crate::math::words::WordError> {
        let len = r.len("run-0 diagnostics", max_len)?;
        (0..len)
            .map(|_| {
                let v = r.f64s(3, "diagnostics")?;
                Ok(PdDiagnostics {
                    max_asymmetry: v[0],
                    max_relative_asymmetry: v[1],
                    min_corr_eigenvalue: v[2],
                    cholesky_ok: r.len("Cholesky flag", 1)? == 1,
                    negative_diagonals: r.len("negative diagonals", states)?,
                })
            })
            .collect()
    }

    /// Diagnostics of `p`, held in precision T (the factorisation test runs in T; the
    /// eigenvalues are computed in f64 of the exactly widened entries).
    pub fn of<T: Real, const N: usize>(p: &SMatrix<T, N, N>) -> PdDiagnostics {
        let pf = p.map(|v| v.as_f64());
        let mut max_asym: f64 = 0.0;
        let mut max_rel: f64 = 0.0;
        let mut negative = 0;
        for i in 0..N {
            if pf[(i, i)] < 0.0 || !pf[(i, i)].is_finite() {
                negative += 1;
            }
            for j in 0..N {
                let d = (pf[(i, j)] - pf[(j, i)]).abs();
                max_asym = max_asym.max(d);
                let scale = (pf[(i, i)] * pf[(j, j)]).abs().sqrt();
                if scale > 0.0 {
                    max_rel = max_rel.max(d / scale);
                }
            }
        }
        // Correlation matrix over the states whose variance is positive.
        let keep: Vec<usize> = (0..N).filter(|&i| pf[(i, i)] > 0.0).collect();
        let n = keep.len();
        let mut c = nalgebra::DMatrix::<f64>::zeros(n, n);
        for (a, &i) in keep.iter().enumerate() {
            for (b, &j) in keep.iter().enumerate() {
                let sym = 0.5 * (pf[(i, j)] + pf[(j, i)]);
                c[(a, b)] = sym / (pf[(i, i)] * pf[(j, j)]).sqrt();
            }
        }
        let min_eig = if n == 0 || !c.iter().all(|v| v.is_finite()) {
            f64::NAN
        } else {
            // Eigenvalues only: the vectors are not needed and cost most of the work.
            c.symmetric_eigenvalues().iter().cloned().fold(f64::INFINITY, f64::min)
        };
        let cholesky_ok = nalgebra::Cholesky::new(*p).is_some();
        PdDiagnostics {
            max_asymmetry: max_asym,
            max_relative_asymmetry: max_rel,
            min_corr_eigenvalue: min_eig,
            cholesky_ok,
            negative_diagonals: negative,
        }
    }
}

/// Worst-case summary over many epochs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PdSummary {
    /// Largest absolute asymmetry over the epochs.
    pub max_asymmetry: f64,
    /// Largest relative asymmetry over the epochs.
    pub max_relative_asymmetry: f64,
    /// Smallest correlation-matrix eigenvalue over the epochs.
    pub min_corr_eigenvalue: f64,
    /// Epochs whose covariance failed a Cholesky factorisation.
    pub cholesky_failures: usize,
    /// Epochs with at least one negative diagonal entry.
    pub negative_diagonal_epochs: usize,
}

impl PdSummary {
    /// The worst case over `it`.
    pub fn of<'a>(it: impl IntoIterator<Item = &'a PdDiagnostics>) -> PdSummary {
        let mut s = PdSummary {
            max_asymmetry: 0.0,
            max_relative_asymmetry: 0.0,
            min_corr_eigenvalue: f64::INFINITY,
            cholesky_failures: 0,
            negative_diagonal_epochs: 0,
        };
        for d in it {
            s.max_asymmetry = s.max_asymmetry.max(d.max_asymmetry);
            s.max_relative_asymmetry = s.max_relative_asymmetry.max(d.max_relative_asymmetry);
            if d.min_corr_eigenvalue.is_nan() {
                s.min_corr_eigenvalue = f64::NAN;
            } else if !s.min_corr_eigenvalue.is_nan() {
                s.min_corr_eigenvalue = s.min_corr_eigenvalue.min(d.min_corr_eigenvalue);
            }
            s.cholesky_failures += usize::from(!d.cholesky_ok);
            s.negative_diagonal_epochs += usize::from(d.negative_diagonals > 0);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn detects_indefinite_and_asymmetric_matrices() {
        let good = Matrix3::new(4.0, 1.0, 0.0, 1.0, 9.0, 0.0, 0.0, 0.0, 1e-12);
        let d = PdDiagnostics::of(&good);
        assert!(d.cholesky_ok && d.negative_diagonals == 0 && d.max_asymmetry == 0.0);
        // Correlation of states 0,1 is 1/6: eigenvalues 1 ± 1/6 and 1.
        assert!((d.min_corr_eigenvalue - (1.0 - 1.0 / 6.0)).abs() < 1e-12);
        let bad = Matrix3::new(1.0, 1.5, 0.0, 1.4, 1.0, 0.0, 0.0, 0.0, -1.0);
        let d = PdDiagnostics::of(&bad);
        assert!(!d.cholesky_ok);
        assert_eq!(d.negative_diagonals, 1);
        assert!((d.max_asymmetry - 0.1).abs() < 1e-12);
        assert!((d.min_corr_eigenvalue - (1.0 - 1.45)).abs() < 1e-12);
    }
}
