//! Innovation gating: a χ² test on the normalised innovation before a measurement update.
//!
//! A measurement is accepted when νᵀ S⁻¹ ν ≤ χ²_M(p), where ν = z − H x⁻,
//! S = H P⁻ Hᵀ + R are formed from the filter's current estimate and covariance (so the gate
//! works for every [`KalmanFilter`], whatever factored form it keeps) and χ²_M(p) is the
//! p-quantile of the χ² distribution with M degrees of freedom. Under the filter's own model
//! ν ~ N(0, S), so a consistent filter rejects a fraction 1 − p of good measurements (Bar-Shalom,
//! Li & Kirubarajan 2001, on χ² tests of the innovations). Every measurement is counted: accepted, or
//! rejected with its reason.
//!
//! Lock-out. A skipped update leaves the error that caused the large innovation in the
//! estimate while P shrinks no further, so the next innovation is larger still; with aiding by
//! velocity (the DVL) the filter can stop accepting anything and drift away (measured in
//! docs/filters-numerics.md). [`Gate::with_max_consecutive`] bounds the run of χ² rejections:
//! after n in a row the next measurement is used whatever its NIS (counted as
//! `accepted_forced`), the usual guard in aided navigation.
//!
//! χ² quantiles: closed form −2 ln(1 − p) for M = 2; otherwise the inverse of the regularised
//! incomplete gamma function P(M/2, x/2) by safeguarded Newton iteration from the
//! Wilson–Hilferty approximation (Numerical Recipes, 3rd ed., §6.2 and §6.14).

use super::{Innovation, KalmanFilter};
use crate::math::real::{widen, Real};
use nalgebra::{SMatrix, SVector};

/// Why a measurement was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RejectReason {
    /// NIS above the χ² threshold.
    Chi2,
    /// z, H or R held a NaN or an infinity.
    NonFinite,
    /// S = H P Hᵀ + R was not positive definite.
    Singular,
    /// The filter's own update failed after the gate had accepted the measurement.
    FilterError,
}

/// Counts of gated measurements, by outcome.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct GateCounts {
    /// Measurements accepted.
    pub accepted: u64,
    /// Accepted despite a NIS above the threshold, after the maximum run of rejections.
    pub accepted_forced: u64,
    /// Rejected: NIS above the χ² threshold.
    pub rejected_chi2: u64,
    /// Rejected: a non-finite innovation or NIS.
    pub rejected_non_finite: u64,
    /// Rejected: a singular innovation covariance.
    pub rejected_singular: u64,
    /// Rejected: the filter's update failed otherwise.
    pub rejected_filter_error: u64,
}

impl GateCounts {
    /// All rejections.
    pub fn rejected(&self) -> u64 {
        self.rejected_chi2 + self.rejected_non_finite + self.rejected_singular + self.rejected_filter_error
    }
    /// All measurements tested.
    pub fn total(&self) -> u64 {
        self.accepted + self.accepted_forced + self.rejected()
    }
    /// Add another gate's counts.
    pub fn add(&mut self, o: &GateCounts) {
        self.accepted += o.accepted;
        self.accepted_forced += o.accepted_forced;
        self.rejected_chi2 += o.rejected_chi2;
        self.rejected_non_finite += o.rejected_non_finite;
        self.rejected_singular += o.rejected_singular;
        self.rejected_filter_error += o.rejected_filter_error;
    }
    fn count(&mut self, r: RejectReason) {
        match r {
            RejectReason::Chi2 => self.rejected_chi2 += 1,
            RejectReason::NonFinite => self.rejected_non_finite += 1,
            RejectReason::Singular => self.rejected_singular += 1,
            RejectReason::FilterError => self.rejected_filter_error += 1,
        }
    }
}

/// What the gate did with one measurement.
#[derive(Debug, Clone, Copy)]
pub enum GateOutcome<T: Real, const N: usize, const M: usize> {
    /// Used: its NIS was within the threshold.
    Accepted(Innovation<T, N, M>),
    /// Used although its NIS exceeded the threshold, because the maximum run of consecutive
    /// χ² rejections had been reached.
    Forced(Innovation<T, N, M>),
    /// Not used; `nis` is the normalised innovation that was tested (NaN when it could not be
    /// formed).
    Rejected {
        /// Why.
        reason: RejectReason,
        /// The NIS tested.
        nis: f64,
    },
}

#[derive(Debug, Clone, thiserror::Error, PartialEq)]
/// Why a gate could not be built.
pub enum GateError {
    #[error("gate probability must be strictly between 0 and 1, got {0}")]
    /// The acceptance probability is not strictly between 0 and 1.
    Probability(f64),
    #[error("gate degrees of freedom must be at least 1")]
    /// Zero measurement components.
    Dof,
}

/// A χ² innovation gate with acceptance probability p.
#[derive(Debug, Clone)]
pub struct Gate {
    probability: f64,
    dof: usize,
    threshold: f64,
    max_consecutive: Option<u32>,
    consecutive: u32,
    /// What the gate has done so far.
    pub counts: GateCounts,
}

impl Gate {
    /// A gate for M = `dof` measurement components accepting a fraction `probability` of
    /// consistent measurements.
    pub fn new(probability: f64, dof: usize) -> Result<Gate, GateError> {
        if !(probability > 0.0 && probability < 1.0) {
            return Err(GateError::Probability(probability));
        }
        if dof == 0 {
            return Err(GateError::Dof);
        }
        Ok(Gate {
            probability,
            dof,
            threshold: chi2_quantile(probability, dof),
            max_consecutive: None,
            consecutive: 0,
            counts: GateCounts::default(),
        })
    }

    /// Use the measurement that follows `n` consecutive χ² rejections whatever its NIS
    /// (module docs, "Lock-out"). `n = 0` disables the gate's χ² test entirely.
    pub fn with_max_consecutive(mut self, n: u32) -> Gate {
        self.max_consecutive = Some(n);
        self
    }

    /// The acceptance probability p.
    pub fn probability(&self) -> f64 {
        self.probability
    }

    /// χ²_M(p).
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    /// Test (z, H, R) against the filter's prediction and update the filter only if accepted.
    pub fn update<T: Real, const N: usize, const M: usize, F: KalmanFilter<T, N, M> + ?Sized>(
        &mut self,
        filter: &mut F,
        z: &SVector<T, M>,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
    ) -> GateOutcome<T, N, M> {
        let out = self.decide(filter, z, h, r);
        match &out {
            GateOutcome::Accepted(_) => {
                self.counts.accepted += 1;
                self.consecutive = 0;
            }
            GateOutcome::Forced(_) => {
                self.counts.accepted_forced += 1;
                self.consecutive = 0;
            }
            GateOutcome::Rejected { reason, .. } => {
                self.counts.count(*reason);
                if *reason == RejectReason::Chi2 {
                    self.consecutive += 1;
                }
            }
        }
        out
    }

    fn decide<T: Real, const N: usize, const M: usize, F: KalmanFilter<T, N, M> + ?Sized>(
        &self,
        filter: &mut F,
        z: &SVector<T, M>,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
    ) -> GateOutcome<T, N, M> {
        let finite = z.iter().chain(h.iter()).chain(r.iter()).all(|v| v.is_finite());
        if !finite {
            return GateOutcome::Rejected { reason: RejectReason::NonFinite, nis: f64::NAN };
        }
        let nu = widen(&(z - h * filter.state()));
        let s = widen(&(h * filter.covariance() * h.transpose() + r));
        let s = 0.5 * (s + s.transpose());
        let Some(chol) = s.cholesky() else {
            return GateOutcome::Rejected { reason: RejectReason::Singular, nis: f64::NAN };
        };
        let y = chol.l().solve_lower_triangular(&nu).unwrap_or_else(|| SVector::repeat(f64::NAN));
        let nis = y.norm_squared();
        let threshold = if M == self.dof { self.threshold } else { chi2_quantile(self.probability, M) };
        if !nis.is_finite() {
            return GateOutcome::Rejected { reason: RejectReason::Singular, nis };
        }
        let forced = nis > threshold;
        if forced && self.max_consecutive.map_or(true, |n| self.consecutive < n) {
            return GateOutcome::Rejected { reason: RejectReason::Chi2, nis };
        }
        match filter.update(z, h, r) {
            Ok(inn) if forced => GateOutcome::Forced(inn),
            Ok(inn) => GateOutcome::Accepted(inn),
            Err(_) => GateOutcome::Rejected { reason: RejectReason::FilterError, nis },
        }
    }
}

/// ln Γ(a), a > 0 (Lanczos, g = 7, 9 terms; relative error ≈ 1e-15).
fn ln_gamma(a: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if a < 0.5 {
        // Reflection: Γ(a) Γ(1 − a) = π / sin(πa).
        return (std::f64::consts::PI / (std::f64::consts::PI * a).sin()).ln() - ln_gamma(1.0 - a);
    }
    let a = a - 1.0;
    let mut x = C[0];
    for (i, c) in C.iter().enumerate().skip(1) {
        x += c / (a + i as f64);
    }
    let t = a + G + 0.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (a + 0.5) * t.ln() - t + x.ln()
}

/// The regularised incomplete gamma functions (P(a, x), Q(a, x) = 1 − P), each computed
/// where it is accurate: series for x < a + 1, Lentz continued fraction otherwise.
fn gamma_pq(a: f64, x: f64) -> (f64, f64) {
    if x <= 0.0 {
        return (0.0, 1.0);
    }
    let front = (-x + a * x.ln() - ln_gamma(a)).exp();
    if x < a + 1.0 {
        let (mut term, mut sum, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..10_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-17 {
                break;
            }
        }
        let p = sum * front;
        (p, 1.0 - p)
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        let q = front * h;
        (1.0 - q, q)
    }
}

/// χ² cumulative distribution with k degrees of freedom.
pub fn chi2_cdf(x: f64, k: usize) -> f64 {
    gamma_pq(0.5 * k as f64, 0.5 * x).0
}

/// Standard normal quantile (Acklam's rational approximation, relative error < 1.2e-9);
/// used only as the starting point of the χ² Newton iteration.
fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [-3.969683028665376e1, 2.209460984245205e2, -2.759285104469687e2, 1.38357751867269e2, -3.066479806614716e1, 2.506628277459239];
    const B: [f64; 5] = [-5.447609879822406e1, 1.615858368580409e2, -1.556989798598866e2, 6.680131188771972e1, -1.328068155288572e1];
    const C: [f64; 6] = [-7.784894002430293e-3, -3.223964580411365e-1, -2.400758277161838, -2.549732539343734, 4.374664141464968, 2.938163982698783];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    let pl = 0.02425;
    if p < pl {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5]) / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - pl {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -normal_quantile(1.0 - p)
    }
}

/// The p-quantile of the χ² distribution with k ≥ 1 degrees of freedom, 0 < p < 1.
pub fn chi2_quantile(p: f64, k: usize) -> f64 {
    assert!(p > 0.0 && p < 1.0 && k >= 1, "chi2_quantile({p}, {k})");
    if k == 2 {
        // F(x) = 1 − e^{−x/2}.
        return -2.0 * (-p).ln_1p();
    }
    let kf = k as f64;
    let a = 0.5 * kf;
    // Residual F(x) − p from whichever tail is accurate.
    let resid = |x: f64| {
        let (pp, qq) = gamma_pq(a, 0.5 * x);
        if p < 0.5 {
            pp - p
        } else {
            (1.0 - p) - qq
        }
    };
    let ln_norm = a * 2f64.ln() + ln_gamma(a);
    let pdf = |x: f64| ((a - 1.0) * x.ln() - 0.5 * x - ln_norm).exp();
    // Wilson–Hilferty start: (X/k)^{1/3} ≈ N(1 − 2/(9k), 2/(9k)).
    let c = 2.0 / (9.0 * kf);
    let mut x = (kf * (1.0 - c + normal_quantile(p) * c.sqrt()).powi(3)).max(1e-12 * kf);
    let (mut lo, mut hi) = (0.0, x.max(1.0));
    while resid(hi) < 0.0 {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..200 {
        let f = resid(x);
        if f == 0.0 {
            return x;
        }
        if f < 0.0 {
            lo = lo.max(x);
        } else {
            hi = hi.min(x);
        }
        let mut xn = x - f / pdf(x);
        if !(xn > lo && xn < hi) {
            xn = 0.5 * (lo + hi);
        }
        if (xn - x).abs() <= 1e-14 * x.abs() {
            return xn;
        }
        x = xn;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tabulated χ² quantiles (Abramowitz & Stegun Table 26.8; NIST/SEMATECH e-Handbook §1.3.6.7.4),
    /// to the tables' six significant figures.
    #[test]
    fn chi2_quantiles_match_tables() {
        let table = [
            (0.95, 1, 3.841459),
            (0.95, 2, 5.991465),
            (0.95, 3, 7.814728),
            (0.95, 4, 9.487729),
            (0.95, 5, 11.070498),
            (0.95, 10, 18.307038),
            (0.99, 1, 6.634897),
            (0.99, 2, 9.210340),
            (0.99, 3, 11.344867),
            (0.99, 13, 27.688250),
            (0.999, 1, 10.827566),
            (0.999, 4, 18.466827),
            (0.05, 1, 0.00393214),
            (0.05, 3, 0.351846),
            (0.5, 1, 0.454936),
            (0.5, 5, 4.351460),
            (0.9, 30, 40.256024),
            (0.01, 10, 2.558212),
        ];
        for (p, k, want) in table {
            let got = chi2_quantile(p, k);
            assert!((got / want - 1.0).abs() < 2e-6, "χ²_{k}({p}) = {got}, table {want}");
            // Round trip through the CDF, an independent code path for k = 2.
            assert!((chi2_cdf(got, k) - p).abs() < 1e-12, "cdf round trip {p} {k}");
        }
    }

    #[test]
    fn chi2_cdf_matches_closed_forms() {
        // k = 2: 1 − e^{−x/2}; k = 1: erf(√(x/2)); k = 4: 1 − e^{−x/2}(1 + x/2).
        for x in [0.01, 0.3, 1.0, 2.5, 7.0, 20.0, 60.0] {
            assert!((chi2_cdf(x, 2) - (1.0 - (-x / 2.0).exp())).abs() < 1e-14, "{x}");
            assert!((chi2_cdf(x, 4) - (1.0 - (-x / 2.0).exp() * (1.0 + x / 2.0))).abs() < 1e-14, "{x}");
        }
        // Γ(n) = (n − 1)!
        assert!((ln_gamma(10.0) - 362_880f64.ln()).abs() < 1e-13);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-14);
    }

    /// A second, independent implementation: statrs's χ² distribution (its CDF; its inverse
    /// is a bisection of that CDF), over a grid of p and k.
    #[test]
    fn chi2_quantiles_match_statrs() {
        use statrs::distribution::{ChiSquared, ContinuousCDF};
        for k in [1usize, 2, 3, 4, 6, 13, 26, 100] {
            let d = ChiSquared::new(k as f64).unwrap();
            for p in [1e-4, 0.01, 0.1, 0.5, 0.9, 0.95, 0.99, 0.999, 0.9999] {
                let x = chi2_quantile(p, k);
                assert!((d.cdf(x) - p).abs() < 1e-10 * p.max(1e-2), "k {k} p {p}: statrs cdf {}", d.cdf(x));
                assert!((chi2_cdf(x, k) - d.cdf(x)).abs() < 1e-12, "k {k} p {p}");
            }
        }
    }

    #[test]
    fn gate_rejects_bad_probabilities() {
        assert!(Gate::new(0.0, 2).is_err());
        assert!(Gate::new(1.0, 2).is_err());
        assert!(Gate::new(f64::NAN, 2).is_err());
        assert!(Gate::new(0.99, 0).is_err());
        assert!((Gate::new(0.99, 2).unwrap().threshold() - 9.210340371976184).abs() < 1e-12);
    }
}
