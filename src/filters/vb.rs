//! Variational-Bayesian adaptive Kalman filter with inaccurate process and measurement noise
//! covariances: Y. Huang, Y. Zhang, Z. Wu, N. Li, J. Chambers, "A Novel Adaptive Kalman Filter
//! With Inaccurate Process and Measurement Noise Covariance Matrices", IEEE TAC 63(2), 2018,
//! Algorithm 1 (the paper's equation numbers below).
//!
//! Instead of trusting the nominal Q̃, the filter treats the predicted error covariance
//! P_{k|k−1} and the measurement noise covariance R_k as unknown, with inverse-Wishart priors
//! IW(P; t, T) and IW(R; u, U), and infers them jointly with x_k by fixed-point iterations of
//! the mean-field VB equations.
//!
//! Time update (5), (6), (10), (11), (14), (15):
//!   x⁻ = Φ x, P̃⁻ = Φ P Φᵀ + Q̃,
//!   t⁻ = n + τ + 1, T⁻ = τ P̃⁻  (so that E[P⁻] = T⁻/(t⁻ − n − 1) = P̃⁻),
//!   u⁻ = ρ (u − m − 1) + m + 1, U⁻ = ρ U  (spreading the previous posterior of R by ρ).
//! Measurement update, iterations i = 0 … N−1 from x⁽⁰⁾ = x⁻, P⁽⁰⁾ = P̃⁻:
//!   A = P⁽ⁱ⁾ + (x⁽ⁱ⁾ − x⁻)(x⁽ⁱ⁾ − x⁻)ᵀ,        t = t⁻ + 1, T = T⁻ + A          (25)–(28)
//!   B = (z − H x⁽ⁱ⁾)(z − H x⁽ⁱ⁾)ᵀ + H P⁽ⁱ⁾ Hᵀ, u = u⁻ + 1, U = U⁻ + B          (30)–(33)
//!   P̂⁻ = {E[P⁻¹]}⁻¹ = T/(t − n − 1),  R̂ = {E[R⁻¹]}⁻¹ = U/(u − m − 1)         (35), (36), (39)
//!   K = P̂⁻ Hᵀ (H P̂⁻ Hᵀ + R̂)⁻¹, x⁽ⁱ⁺¹⁾ = x⁻ + K (z − H x⁻), P⁽ⁱ⁺¹⁾ = P̂⁻ − K H P̂⁻   (42)–(45)
//! The posterior after N iterations is (x⁽ᴺ⁾, P⁽ᴺ⁾, u, U) (46)–(48).
//!
//! The paper writes P̂⁻ as the inverse of E[P⁻¹] = (t − n − 1) T⁻¹; the two inversions cancel
//! exactly, so T/(t − n − 1) is used directly (no loss of precision from inverting an n×n
//! matrix twice; the results are the same up to rounding).
//!
//! Initial R prior (17): E\[R₀\] = Û₀/(û₀ − m − 1) = R̃₀ with û₀ = m + 1 + τ, Û₀ = τ R̃₀ (the
//! authors' simulation code); R̃₀ is the R that the driver passes on the first update.
//! Defaults are the paper's: τ = 3, ρ = 1 − e⁻⁴, N = 10.
//!
//! The [`Innovation`] returned is that of the last iteration: ν = z − H x⁻ with
//! S = H P̂⁻ Hᵀ + R̂ and the final gain, so the NIS is judged against the filter's own final
//! belief (which the adaptation pulls towards m — see docs/filters.md on the monitor).

use super::{normalised_innovation, FilterError, Innovation, KalmanFilter};
use crate::math::real::Real;
use nalgebra::{SMatrix, SVector};

/// Tuning of the VB filter.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct VbTuning {
    /// τ ≥ 0: weight of the nominal predicted covariance in the IW prior (paper: τ ∈ [2, 6]).
    pub tau: f64,
    /// ρ ∈ (0, 1]: forgetting factor of the R posterior (paper: ρ ∈ [0.9, 1]).
    pub rho: f64,
    /// Number of fixed-point iterations N ≥ 1.
    pub iterations: usize,
}

impl Default for VbTuning {
    fn default() -> Self {
        VbTuning { tau: 3.0, rho: 1.0 - (-4.0f64).exp(), iterations: 10 }
    }
}

impl VbTuning {
    /// Check the tuning's ranges.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.tau.is_finite() && self.tau > 0.0) {
            return Err(format!("VB τ must be a positive number, got {}", self.tau));
        }
        if !(self.rho > 0.0 && self.rho <= 1.0) {
            return Err(format!("VB ρ must lie in (0, 1], got {}", self.rho));
        }
        if self.iterations == 0 {
            return Err("VB iterations must be at least 1".into());
        }
        Ok(())
    }
}

/// Huang et al. (2018) VB adaptive filter.
#[derive(Debug, Clone)]
pub struct Vb<T: Real, const N: usize, const M: usize> {
    x: SVector<T, N>,
    /// Posterior covariance P_{k|k} (after an update), or the nominal prediction (after predict).
    p: SMatrix<T, N, N>,
    /// Nominal predicted covariance P̃_{k|k−1}, set by `predict`.
    p_pred: Option<SMatrix<T, N, N>>,
    /// IW posterior of R: dof u and inverse scale U; None until the first update.
    u: T,
    big_u: Option<SMatrix<T, M, M>>,
    /// The last P̂_{k|k−1} and R̂_k the iterations converged to.
    p_hat: SMatrix<T, N, N>,
    r_hat: SMatrix<T, M, M>,
    tuning: VbTuning,
}

impl<T: Real, const N: usize, const M: usize> Vb<T, N, M> {
    /// A filter at x₀, P₀ with the given tuning.
    pub fn new(x0: SVector<T, N>, p0: SMatrix<T, N, N>, tuning: VbTuning) -> Self {
        Vb {
            x: x0,
            p: p0,
            p_pred: None,
            u: T::zero(),
            big_u: None,
            p_hat: p0,
            r_hat: SMatrix::zeros(),
            tuning,
        }
    }

    /// The estimate R̂_k of the last update (zero before the first).
    pub fn r_estimate(&self) -> SMatrix<T, M, M> {
        self.r_hat
    }

    /// The estimate P̂_{k|k−1} of the last update.
    pub fn predicted_covariance_estimate(&self) -> SMatrix<T, N, N> {
        self.p_hat
    }
}

impl<T: Real, const N: usize, const M: usize> KalmanFilter<T, N, M> for Vb<T, N, M> {
    fn name(&self) -> &'static str {
        "vb"
    }

    fn predict(&mut self, phi: &SMatrix<T, N, N>, q: &SMatrix<T, N, N>) {
        self.x = phi * self.x;
        let pp = phi * self.p * phi.transpose() + q;
        self.p = pp;
        self.p_pred = Some(pp);
    }

    fn update(
        &mut self,
        z: &SVector<T, M>,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
    ) -> Result<Innovation<T, N, M>, FilterError> {
        let f = T::from_f;
        let n = f(N as f64);
        let m = f(M as f64);
        let one = T::one();
        let tau = f(self.tuning.tau);
        let rho = f(self.tuning.rho);
        // An update without a preceding predict uses the current covariance as P̃⁻.
        let p_nom = self.p_pred.take().unwrap_or(self.p);
        // Prior of R: initialised from the nominal R̃₀ on the first update (17), then (14)–(15).
        let (u_prior, big_u_prior) = match self.big_u {
            None => (m + one + tau, *r * tau),
            Some(bu) => (rho * (self.u - m - one) + m + one, bu * rho),
        };
        let t_prior = n + tau + one;
        let big_t_prior = p_nom * tau;
        let x_pred = self.x;
        let nu = z - h * x_pred;

        let mut x_i = x_pred;
        let mut p_i = p_nom;
        let mut result = None;
        let (t_post, u_post) = (t_prior + one, u_prior + one);
        let mut big_u_post = big_u_prior;
        for _ in 0..self.tuning.iterations {
            let dx = x_i - x_pred;
            let big_t = big_t_prior + p_i + dx * dx.transpose();
            let e = z - h * x_i;
            big_u_post = big_u_prior + e * e.transpose() + h * p_i * h.transpose();
            let p_hat = big_t / (t_post - n - one);
            let r_hat = big_u_post / (u_post - m - one);
            let pht = p_hat * h.transpose();
            let s = h * pht + r_hat;
            let (s_inv, nis) = normalised_innovation(&nu, &s)?;
            let k = pht * s_inv;
            x_i = x_pred + k * nu;
            p_i = p_hat - k * h * p_hat;
            self.p_hat = p_hat;
            self.r_hat = r_hat;
            result = Some(Innovation { nu, s, nis, gain: k });
        }
        self.x = x_i;
        self.p = p_i;
        self.u = u_post;
        self.big_u = Some(big_u_post);
        // iterations ≥ 1 is enforced by the tuning's validation; guard anyway.
        result.ok_or(FilterError::Factorisation("VB filter run with zero iterations"))
    }

    fn state(&self) -> SVector<T, N> {
        self.x
    }
    fn set_state(&mut self, x: &SVector<T, N>) {
        self.x = *x;
    }
    fn covariance(&self) -> SMatrix<T, N, N> {
        self.p
    }
    fn gain_is_data_independent(&self) -> bool {
        false
    }
    fn boxed_clone(&self) -> Box<dyn KalmanFilter<T, N, M>> {
        Box::new(self.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filters::Joseph;
    use nalgebra::{Matrix1, Vector1};

    /// One VB iteration from a zero-mean-innovation start reproduces the closed forms:
    /// with z = H x⁻ the innovation is zero, so x stays at x⁻ and A = P̃⁻, B = H P̃⁻ Hᵀ; the
    /// estimates are P̂ = (τ+1)P̃/(τ+1) = P̃ and R̂ = (τ R̃ + H P̃ Hᵀ)/(τ + 1).
    #[test]
    fn first_iteration_matches_hand_computation() {
        let tuning = VbTuning { tau: 3.0, rho: 0.9, iterations: 1 };
        let mut f = Vb::<f64, 1, 1>::new(Vector1::new(0.0), Matrix1::new(2.0), tuning);
        f.predict(&Matrix1::new(1.0), &Matrix1::new(0.5));
        let inn = f.update(&Vector1::new(0.0), &Matrix1::new(1.0), &Matrix1::new(4.0)).unwrap();
        // P̃⁻ = 2.5; t⁻ = 5, T = 3·2.5 + 2.5 = 10, t = 6 → P̂ = 10/(6−2) = 2.5.
        assert!((f.predicted_covariance_estimate()[0] - 2.5).abs() < 1e-14);
        // u⁻ = 1+1+3 = 5, U = 12 + 2.5 = 14.5, u = 6 → R̂ = 14.5/4.
        assert!((f.r_estimate()[0] - 14.5 / 4.0).abs() < 1e-14);
        assert!((inn.s[0] - (2.5 + 14.5 / 4.0)).abs() < 1e-14);
        assert!((f.covariance()[0] - 2.5 * (14.5 / 4.0) / (2.5 + 14.5 / 4.0)).abs() < 1e-14);
    }

    /// The IW recursion of R alone is a fading-memory average: with P̃⁻ → 0 (a perfectly known
    /// state) and z = v_k, B = v vᵀ and R̂_k is the ρ-weighted mean of v² with prior weight τ.
    /// With ρ = 1 and many samples of variance σ², R̂ → σ² (an independent Monte Carlo oracle).
    #[test]
    fn r_estimate_converges_to_true_variance() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let tuning = VbTuning { tau: 3.0, rho: 1.0, iterations: 3 };
        let mut f = Vb::<f64, 1, 1>::new(Vector1::new(0.0), Matrix1::new(0.0), tuning);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let sigma = 3.0;
        let d = Normal::new(0.0, sigma).unwrap();
        let n = 20000;
        for _ in 0..n {
            f.predict(&Matrix1::new(1.0), &Matrix1::new(0.0));
            f.update(&Vector1::new(d.sample(&mut rng)), &Matrix1::new(1.0), &Matrix1::new(1.0)).unwrap();
        }
        // Sampling sd of a variance estimate from n samples: σ²·√(2/n) ≈ 0.09 for σ² = 9.
        let r = f.r_estimate()[0];
        assert!((r - 9.0).abs() < 4.0 * 9.0 * (2.0 / n as f64).sqrt(), "{r}");
    }

    /// With τ → ∞ the prior pins P̂⁻ to P̃⁻ and with ρ = 1, τ → ∞ R̂ stays R̃: VB becomes the
    /// Kalman filter (second method: the Joseph filter).
    #[test]
    fn large_tau_recovers_the_kalman_filter() {
        let tuning = VbTuning { tau: 1e12, rho: 1.0, iterations: 5 };
        let phi = SMatrix::<f64, 2, 2>::new(1.0, 1.0, 0.0, 1.0);
        let q = SMatrix::<f64, 2, 2>::new(0.3, 0.1, 0.1, 0.2);
        let h = SMatrix::<f64, 1, 2>::new(1.0, 0.0);
        let r = Matrix1::new(2.0);
        let p0 = SMatrix::<f64, 2, 2>::identity() * 3.0;
        let mut vb = Vb::<f64, 2, 1>::new(SVector::zeros(), p0, tuning);
        let mut kf = Joseph::new(SVector::<f64, 2>::zeros(), p0);
        for k in 0..50 {
            let z = Vector1::new((k as f64 * 0.7).sin() * 5.0);
            vb.predict(&phi, &q);
            KalmanFilter::<f64, 2, 1>::predict(&mut kf, &phi, &q);
            vb.update(&z, &h, &r).unwrap();
            kf.update(&z, &h, &r).unwrap();
        }
        let dx = (vb.state() - KalmanFilter::<f64, 2, 1>::state(&kf)).norm();
        let dp = (vb.covariance() - KalmanFilter::<f64, 2, 1>::covariance(&kf)).norm();
        assert!(dx < 1e-6 && dp < 1e-6, "{dx} {dp}");
    }
}
