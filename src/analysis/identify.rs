//! Noise identifiability: which noise levels can one run's measurement record reveal?
//!
//! The model is linear-Gaussian with independent noise sources j: source j contributes P₀ʲ to
//! the initial covariance, Q_kʲ to the process noise and Rʲ to the measurement noise. A source
//! with a parameter has a scale s_j multiplying its σ, so all three of its contributions scale
//! with s_j² (a Markov source's driving noise and stationary initial variance together).
//!
//! Shares (gain held fixed at the nominal filter's sequence K_k, so the error is a linear
//! function of the independent sources and their covariances add):
//!   e_k⁻ = Φ_k e_{k−1}⁺ + w_k, ν_k = H_k e_k⁻ + v_k, e_k⁺ = (I − K_k H_k) e_k⁻ − K_k v_k;
//!   with only source j active: P_kʲ⁻ = Φ P_{k−1}ʲ⁺ Φᵀ + Q_kʲ, C_kʲ = H P_kʲ⁻ Hᵀ + Rʲ,
//!   P_kʲ⁺ = (I − KH) P_kʲ⁻ (I − KH)ᵀ + K Rʲ Kᵀ.
//!   innovation_share_j = Σ_k tr C_kʲ / Σ_i Σ_k tr C_kⁱ,
//!   position_share_j = (horizontal position variance of P_Kʲ⁺) / Σ_i (same of P_Kⁱ⁺),
//! the sums running over every source including the initial state (which has no parameter).
//! When the filter's model is the truth, Σ_i C_kⁱ = S_k and Σ_i P_kⁱ⁺ = P_k⁺ (tested).
//!
//! Fisher information of the whole measurement record Z = (z₁ … z_K) ~ N(0, Σ(θ)) about the
//! log scales λ_j = ln s_j at the evaluation point: ∂Σ/∂λ_j = 2Σʲ (Σʲ = source j's part), so
//!   I_ij = ½ tr(Σ⁻¹ ∂_iΣ Σ⁻¹ ∂_jΣ) = 2 tr(Σ⁻¹ Σⁱ Σ⁻¹ Σʲ).
//! Computed exactly without forming the 2K × 2K matrices: the Kalman filter that is optimal at
//! the evaluation point whitens Z (ν = A Z, Σ = A⁻¹ S A⁻ᵀ with S = blockdiag S_k), so
//!   I_ij = 2 tr(S⁻¹ Gⁱ S⁻¹ Gʲ), Gʲ = A Σʲ Aᵀ = covariance of that filter's innovation sequence
//! due to source j, whose blocks are Gʲ(k, k) = C_kʲ and, for l > k,
//!   Gʲ(l, k) = H_l Φ_l Y_{l−1}, Y_k = E[e_k⁺ ν_kᵀ] = (I − K_k H_k) P_kʲ⁻ H_kᵀ − K_k Rʲ,
//!   Y_l = (I − K_l H_l) Φ_l Y_{l−1}.
//! O(K² p n²) work; the result is checked against the direct 2 tr(Σ⁻¹ Σⁱ Σ⁻¹ Σʲ) on a short
//! record, and against the closed form 2n for n white samples. The Cramér–Rao bound of the
//! joint estimation of all scales is sd(λ̂_j) ≥ √((I⁻¹)_jj) (infinite when I is singular;
//! `auvnav identify` writes it as `crlb_log_scale_sd_joint`), and with every other scale known
//! sd(λ̂_j) ≥ 1/√I_jj (written as `crlb_log_scale_sd`).

use nalgebra::{DMatrix, SMatrix};
use rayon::prelude::*;

/// One independent noise source of a linear-Gaussian model.
#[derive(Debug, Clone)]
pub struct Source<const N: usize, const M: usize> {
    /// Name in outputs.
    pub name: String,
    /// Its contribution to P₀.
    pub p0: SMatrix<f64, N, N>,
    /// Q_kʲ for k = 1 … K (one entry: the same at every step).
    pub q: Vec<SMatrix<f64, N, N>>,
    /// Its contribution to R.
    pub r: SMatrix<f64, M, M>,
    /// Whether the source has a scale parameter (the initial state does not).
    pub parameter: bool,
}

impl<const N: usize, const M: usize> Source<N, M> {
    fn q_at(&self, k: usize) -> &SMatrix<f64, N, N> {
        if self.q.len() == 1 {
            &self.q[0]
        } else {
            &self.q[k]
        }
    }
}

/// A linear-Gaussian model over K steps, in the truth's noise (the evaluation point) and,
/// for the shares, the gain sequence of the nominal filter.
#[derive(Debug, Clone)]
pub struct Model<const N: usize, const M: usize> {
    /// Φ_k, k = 1 … K (index k−1).
    pub phi: Vec<SMatrix<f64, N, N>>,
    /// H_k, k = 1 … K (index k−1).
    pub h: Vec<SMatrix<f64, M, N>>,
    /// Truth's sources (at the evaluation point).
    pub sources: Vec<Source<N, M>>,
}

#[derive(Debug, Clone)]
/// What the analysis finds about one source.
pub struct SourceResult {
    /// The source's name.
    pub name: String,
    /// Whether it has a scale parameter.
    pub parameter: bool,
    /// Its share of the innovation variance, Σ_k tr C_kʲ / Σ_k tr S_k.
    pub innovation_share: f64,
    /// Σ_k tr C_kʲ (the numerator of the share).
    pub innovation_variance_sum: f64,
    /// Final position variance due to this source alone.
    pub position_variance: f64,
    /// Share of the final variance of `position` (see [`analyse`]).
    pub position_share: f64,
    /// √((I⁻¹)_jj), joint estimation of all scales; infinite if I is singular (the command
    /// writes it as `crlb_log_scale_sd_joint`).
    pub crlb_log_scale_sd: f64,
    /// 1/√I_jj: this scale alone, all others known (the command's `crlb_log_scale_sd`).
    pub crlb_log_scale_sd_alone: f64,
}

#[derive(Debug, Clone)]
/// The result of [`analyse`]: per-source shares and the Cramér–Rao bounds of the scales.
pub struct Identifiability {
    /// Per source, in the model's order.
    pub sources: Vec<SourceResult>,
    /// Fisher information about the log scales of the parameter sources (in their order).
    pub fisher: DMatrix<f64>,
    /// Correlation matrix of the joint CRLB (None if I is singular).
    pub crlb_correlation: Option<DMatrix<f64>>,
}

/// Gain sequence, S_k⁻¹ of the filter whose model is `sources` (Joseph form).
fn filter_pass<const N: usize, const M: usize>(
    model: &Model<N, M>,
    sources: &[Source<N, M>],
) -> Vec<(SMatrix<f64, N, M>, SMatrix<f64, M, M>)> {
    let mut p: SMatrix<f64, N, N> = sources.iter().map(|s| s.p0).sum();
    let r: SMatrix<f64, M, M> = sources.iter().map(|s| s.r).sum();
    let mut out = Vec::with_capacity(model.phi.len());
    for k in 0..model.phi.len() {
        let q: SMatrix<f64, N, N> = sources.iter().map(|s| *s.q_at(k)).sum();
        let (phi, h) = (&model.phi[k], &model.h[k]);
        p = phi * p * phi.transpose() + q;
        let s = h * p * h.transpose() + r;
        let s_inv = s.try_inverse().unwrap_or_else(SMatrix::zeros);
        let kk = p * h.transpose() * s_inv;
        let ikh = SMatrix::<f64, N, N>::identity() - kk * h;
        p = ikh * p * ikh.transpose() + kk * r * kk.transpose();
        out.push((kk, s_inv));
    }
    out
}

/// Shares under the gains of a filter that assumes `nominal` (same source order as the
/// model's), and the Fisher information at the model's (true) sources. `position(P)` gives the
/// variance whose final value is shared (e.g. horizontal position in m²).
pub fn analyse<const N: usize, const M: usize>(
    model: &Model<N, M>,
    nominal: &[Source<N, M>],
    position: &dyn Fn(&SMatrix<f64, N, N>) -> f64,
) -> Identifiability {
    let kk = model.phi.len();
    let ns = model.sources.len();
    // Shares with the nominal gains.
    let nominal_gains = filter_pass(model, nominal);
    let mut innov = vec![0.0; ns];
    let mut pos = vec![0.0; ns];
    for (j, src) in model.sources.iter().enumerate() {
        let mut p = src.p0;
        for k in 0..kk {
            let (phi, h) = (&model.phi[k], &model.h[k]);
            let (g, _) = &nominal_gains[k];
            p = phi * p * phi.transpose() + src.q_at(k);
            innov[j] += (h * p * h.transpose() + src.r).trace();
            let ikh = SMatrix::<f64, N, N>::identity() - g * h;
            p = ikh * p * ikh.transpose() + g * src.r * g.transpose();
        }
        pos[j] = position(&p);
    }
    let (ti, tp): (f64, f64) = (innov.iter().sum(), pos.iter().sum());

    // Fisher information at the truth: whitening filter = the truth-optimal filter.
    let opt = filter_pass(model, &model.sources);
    let params: Vec<usize> = (0..ns).filter(|&j| model.sources[j].parameter).collect();
    let np = params.len();
    // Per step and parameter source: C_kʲ and Y_kʲ.
    let mut c = vec![vec![SMatrix::<f64, M, M>::zeros(); np]; kk];
    let mut y = vec![vec![SMatrix::<f64, N, M>::zeros(); np]; kk];
    for (a, &j) in params.iter().enumerate() {
        let src = &model.sources[j];
        let mut p = src.p0;
        for k in 0..kk {
            let (phi, h) = (&model.phi[k], &model.h[k]);
            let (g, _) = &opt[k];
            p = phi * p * phi.transpose() + src.q_at(k);
            c[k][a] = h * p * h.transpose() + src.r;
            let ikh = SMatrix::<f64, N, N>::identity() - g * h;
            y[k][a] = ikh * p * h.transpose() - g * src.r;
            p = ikh * p * ikh.transpose() + g * src.r * g.transpose();
        }
    }
    let hphi: Vec<SMatrix<f64, M, N>> = (0..kk).map(|l| model.h[l] * model.phi[l]).collect();
    let closed: Vec<SMatrix<f64, N, N>> =
        (0..kk).map(|l| (SMatrix::<f64, N, N>::identity() - opt[l].0 * model.h[l]) * model.phi[l]).collect();
    // Contributions of each k (rows of the sum), reduced in k order: thread-count independent.
    let per_k: Vec<DMatrix<f64>> = (0..kk)
        .into_par_iter()
        .map(|k| {
            let mut acc = DMatrix::<f64>::zeros(np, np);
            let sk = &opt[k].1;
            // Diagonal block (k, k).
            let w: Vec<SMatrix<f64, M, M>> = (0..np).map(|a| sk * c[k][a] * sk).collect();
            for a in 0..np {
                for b in 0..np {
                    acc[(a, b)] += c[k][a].component_mul(&w[b]).sum();
                }
            }
            // Off-diagonal blocks (l, k), l > k, counted twice.
            let mut yy: Vec<SMatrix<f64, N, M>> = y[k].clone();
            let mut x = vec![SMatrix::<f64, M, M>::zeros(); np];
            let mut wx = vec![SMatrix::<f64, M, M>::zeros(); np];
            for l in k + 1..kk {
                let sl = &opt[l].1;
                for a in 0..np {
                    x[a] = hphi[l] * yy[a];
                    yy[a] = closed[l] * yy[a];
                    wx[a] = sl * x[a] * sk;
                }
                for a in 0..np {
                    for b in 0..np {
                        acc[(a, b)] += 2.0 * x[a].component_mul(&wx[b]).sum();
                    }
                }
            }
            acc
        })
        .collect();
    let mut fisher = DMatrix::<f64>::zeros(np, np);
    for m in &per_k {
        fisher += m;
    }
    fisher *= 2.0;
    let fisher = 0.5 * (&fisher + fisher.transpose());
    let inv = fisher.clone().cholesky().map(|ch| ch.inverse());
    let crlb_correlation = inv.as_ref().map(|iv| {
        DMatrix::from_fn(np, np, |a, b| iv[(a, b)] / (iv[(a, a)] * iv[(b, b)]).sqrt())
    });
    let sources = (0..ns)
        .map(|j| {
            let a = params.iter().position(|&p| p == j);
            let (joint, alone) = match a {
                Some(a) => (
                    inv.as_ref().map(|iv| iv[(a, a)].max(0.0).sqrt()).unwrap_or(f64::INFINITY),
                    1.0 / fisher[(a, a)].sqrt(),
                ),
                None => (f64::NAN, f64::NAN),
            };
            SourceResult {
                name: model.sources[j].name.clone(),
                parameter: model.sources[j].parameter,
                innovation_share: innov[j] / ti,
                innovation_variance_sum: innov[j],
                position_variance: pos[j],
                position_share: pos[j] / tp,
                crlb_log_scale_sd: joint,
                crlb_log_scale_sd_alone: alone,
            }
        })
        .collect();
    Identifiability { sources, fisher, crlb_correlation }
}

/// The direct Fisher information 2 tr(Σ⁻¹ Σⁱ Σ⁻¹ Σʲ) from the stacked 2K × 2K covariances
/// (for checking [`analyse`] on short records).
pub fn fisher_direct<const N: usize, const M: usize>(model: &Model<N, M>) -> DMatrix<f64> {
    let kk = model.phi.len();
    let dim = kk * M;
    let params: Vec<usize> = (0..model.sources.len()).filter(|&j| model.sources[j].parameter).collect();
    // Σʲ(k, l) = H_k Φ(k, l) P_lʲ H_lᵀ for k ≥ l (+ Rʲ on the diagonal), P_lʲ the truth's
    // state covariance due to source j alone.
    let sigma_of = |src: &Source<N, M>| -> DMatrix<f64> {
        let mut p = src.p0;
        let mut ps = Vec::with_capacity(kk);
        for k in 0..kk {
            p = model.phi[k] * p * model.phi[k].transpose() + src.q_at(k);
            ps.push(p);
        }
        let mut s = DMatrix::<f64>::zeros(dim, dim);
        for l in 0..kk {
            // Cov(x_k, x_l) = Φ(k, l) P_l for k ≥ l.
            let mut cov = ps[l];
            for k in l..kk {
                if k > l {
                    cov = model.phi[k] * cov;
                }
                let mut blk = model.h[k] * cov * model.h[l].transpose();
                if k == l {
                    blk += src.r;
                }
                for a in 0..M {
                    for b in 0..M {
                        s[(k * M + a, l * M + b)] = blk[(a, b)];
                        s[(l * M + b, k * M + a)] = blk[(a, b)];
                    }
                }
            }
        }
        s
    };
    let parts: Vec<DMatrix<f64>> = model.sources.iter().map(sigma_of).collect();
    let mut total = DMatrix::<f64>::zeros(dim, dim);
    for p in &parts {
        total += p;
    }
    let inv = total.cholesky().expect("Σ positive definite").inverse();
    let w: Vec<DMatrix<f64>> = params.iter().map(|&j| &inv * &parts[j]).collect();
    DMatrix::from_fn(params.len(), params.len(), |a, b| 2.0 * (&w[a] * &w[b]).trace())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix1, Matrix2};

    /// n white samples of variance s²σ²: I = 2n about ln s, i.e. var(ln σ̂²) = 4/I = 2/n.
    #[test]
    fn white_noise_closed_form() {
        let k = 250;
        let model = Model::<1, 2> {
            phi: vec![Matrix1::new(1.0); k],
            h: vec![SMatrix::<f64, 2, 1>::new(1.0, 0.0); k],
            sources: vec![Source {
                name: "noise".into(),
                p0: Matrix1::zeros(),
                q: vec![Matrix1::zeros()],
                r: Matrix2::identity() * 0.3,
                parameter: true,
            }],
        };
        let res = analyse(&model, &model.sources, &|p| p[(0, 0)]);
        let n = (2 * k) as f64;
        assert!((res.fisher[(0, 0)] / (2.0 * n) - 1.0).abs() < 1e-12, "{}", res.fisher[(0, 0)]);
        assert!((res.sources[0].crlb_log_scale_sd - (1.0 / (2.0 * n)).sqrt()).abs() < 1e-12);
    }

    /// The innovation-form Fisher information equals the direct stacked-covariance formula on
    /// a random 3-state, 2-measurement model with a Markov state, a random walk, measurement
    /// noise and an initial-state source (second method).
    #[test]
    fn innovation_form_matches_the_stacked_covariance() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let k = 60;
        let phi: Vec<SMatrix<f64, 3, 3>> = (0..k)
            .map(|_| {
                let mut m = SMatrix::<f64, 3, 3>::from_fn(|_, _| rng.gen_range(-0.2..0.2));
                m[(0, 0)] += 1.0;
                m[(1, 1)] += 0.9;
                m[(2, 2)] += 0.95;
                m
            })
            .collect();
        let h: Vec<SMatrix<f64, 2, 3>> = (0..k).map(|_| SMatrix::<f64, 2, 3>::from_fn(|_, _| rng.gen_range(-1.0..1.0))).collect();
        let diag = |a: f64, b: f64, c: f64| SMatrix::<f64, 3, 3>::from_diagonal(&nalgebra::Vector3::new(a, b, c));
        let sources = vec![
            Source { name: "init".into(), p0: diag(1.0, 0.0, 0.0), q: vec![SMatrix::zeros()], r: Matrix2::zeros(), parameter: false },
            Source { name: "markov".into(), p0: diag(0.0, 0.5, 0.0), q: vec![diag(0.0, 0.5 * (1.0 - 0.81), 0.0)], r: Matrix2::zeros(), parameter: true },
            Source { name: "walk".into(), p0: diag(0.0, 0.0, 0.1), q: vec![diag(0.0, 0.0, 0.05)], r: Matrix2::zeros(), parameter: true },
            Source { name: "meas".into(), p0: SMatrix::zeros(), q: vec![SMatrix::zeros()], r: Matrix2::new(0.4, 0.1, 0.1, 0.3), parameter: true },
        ];
        let model = Model { phi, h, sources };
        let fast = analyse(&model, &model.sources, &|p| p[(0, 0)]);
        let direct = fisher_direct(&model);
        let rel = (&fast.fisher - &direct).norm() / direct.norm();
        assert!(rel < 1e-9, "{rel}\n{}\n{}", fast.fisher, direct);
        // With the filter's model the truth's, the source parts add up to the innovation
        // covariance S_k and the posterior P_K of the Joseph filter (independent code).
        use crate::filters::{Joseph, KalmanFilter};
        let p0: SMatrix<f64, 3, 3> = model.sources.iter().map(|s| s.p0).sum();
        let q: SMatrix<f64, 3, 3> = model.sources.iter().map(|s| s.q[0]).sum();
        let r: Matrix2<f64> = model.sources.iter().map(|s| s.r).sum();
        let mut f = Joseph::new(nalgebra::Vector3::zeros(), p0);
        let mut tr_s = 0.0;
        for i in 0..k {
            KalmanFilter::<f64, 3, 2>::predict(&mut f, &model.phi[i], &q);
            tr_s += f.update(&nalgebra::Vector2::zeros(), &model.h[i], &r).unwrap().s.trace();
        }
        let sum_c: f64 = fast.sources.iter().map(|s| s.innovation_variance_sum).sum();
        assert!((sum_c / tr_s - 1.0).abs() < 1e-10, "{sum_c} vs {tr_s}");
        let sum_p: f64 = fast.sources.iter().map(|s| s.position_variance).sum();
        let pk = KalmanFilter::<f64, 3, 2>::covariance(&f)[(0, 0)];
        assert!((sum_p / pk - 1.0).abs() < 1e-10, "{sum_p} vs {pk}");
    }
}
