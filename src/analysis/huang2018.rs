//! The validation example of Huang, Zhang, Wu, Li, Chambers, IEEE TAC 63(2) 2018, §III: a 2-D
//! target with the continuous white-noise acceleration model, position measured, and slowly
//! varying true noise that the filters do not know.
//!
//! State x = [x, y, ẋ, ẏ]; F = [[I₂, Δt I₂], [0, I₂]], H = [I₂, 0], Δt = 1 s, 1000 steps.
//! True noise at step k = 1 … 1000 (the paper's eq. (67), T = 1000 s):
//!   Q_k = (6.5 + 0.5 cos(πk/T)) · q [[Δt³/3 I₂, Δt²/2 I₂], [Δt²/2 I₂, Δt I₂]], q = 1 m²/s³,
//!   R_k = (0.1 + 0.05 cos(πk/T)) · r I₂, r = 100 m².
//! Nominal noise given to the filters: Q̃ = α I₄, R̃ = β I₂ with α = 1, β = 100.
//! Initial conditions (the authors' simulation code): x₀ = [100, 100, 10, 10]ᵀ,
//! P₀ = diag(100, 100, 100, 100), and the filters start at x̂₀ = x₀ + P₀^{1/2} n, n ~ N(0, I).
//! (The authors' later code uses a correlated R₁ = r [[1, 0.5], [0.5, 1]]; the paper and this
//! case use r I₂.)
//!
//! Metrics (the paper's eq. (68)): RMSE_pos(k) = √(mean over runs of (Δx² + Δy²)), ARMSE_pos =
//! mean over k of RMSE_pos(k); NEES of the position block (2 dof) averaged over runs and time.
//!
//! Reproducibility: run s draws from ChaCha8 seeded with `seed`, stream s; all filters see the
//! same truth and measurements; per-run results are reduced in run order (thread-count
//! independent).

use crate::filters::{Joseph, KalmanFilter};
use crate::math::real::{cast, widen, Real};
use nalgebra::{Matrix2, SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// Steps of one run.
pub const STEPS: usize = 1000;
/// Step Δt, s.
pub const DT: f64 = 1.0;
/// A 4×4 matrix of the target-tracking model.
pub type M4 = SMatrix<f64, 4, 4>;
/// A state (east, north position; east, north velocity).
pub type V4 = SVector<f64, 4>;

/// Q(q) = q [[Δt³/3 I₂, Δt²/2 I₂], [Δt²/2 I₂, Δt I₂]].
pub fn q_cwna(q: f64) -> M4 {
    let (a, b, c) = (DT.powi(3) / 3.0, DT * DT / 2.0, DT);
    M4::new(a, 0.0, b, 0.0, 0.0, a, 0.0, b, b, 0.0, c, 0.0, 0.0, b, 0.0, c) * q
}

/// The constant-velocity transition F.
pub fn transition() -> M4 {
    let mut f = M4::identity();
    f[(0, 2)] = DT;
    f[(1, 3)] = DT;
    f
}

/// The position observation H = [I₂ 0].
pub fn observation() -> SMatrix<f64, 2, 4> {
    SMatrix::<f64, 2, 4>::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
}

/// True Q_k and R_k of step k (1-based).
pub fn true_noise(k: usize) -> (M4, Matrix2<f64>) {
    let c = (std::f64::consts::PI * k as f64 / STEPS as f64).cos();
    (q_cwna(1.0) * (6.5 + 0.5 * c), Matrix2::identity() * ((0.1 + 0.05 * c) * 100.0))
}

/// The initial state x₀.
pub fn x0() -> V4 {
    V4::new(100.0, 100.0, 10.0, 10.0)
}
/// The initial covariance P₀ = 100 I₄.
pub fn p0() -> M4 {
    M4::identity() * 100.0
}
/// α of the nominal Q̃ = α I₄.
pub const ALPHA: f64 = 1.0;
/// β of the nominal R̃ = β I₂.
pub const BETA: f64 = 100.0;

/// Which noise model a filter is given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NoiseModel {
    /// Q̃ = α I₄, R̃ = β I₂ (what the adaptive filters get).
    Nominal,
    /// Q = 6.5 Q(q=1), R = 10 I₂: the true noise at its mean level.
    TrueConstant,
    /// The true Q_k, R_k of every step (the paper's KFTCM).
    TrueVarying,
}

impl NoiseModel {
    /// Q_k and R_k of step k (1-based) under this model.
    pub fn at(self, k: usize) -> (M4, Matrix2<f64>) {
        match self {
            NoiseModel::Nominal => (M4::identity() * ALPHA, Matrix2::identity() * BETA),
            NoiseModel::TrueConstant => (q_cwna(1.0) * 6.5, Matrix2::identity() * 10.0),
            NoiseModel::TrueVarying => true_noise(k),
        }
    }
}

/// One filter entered in the comparison.
pub struct Entry<'a, T: Real> {
    /// Name in outputs.
    pub label: String,
    /// The noise model the filter is given.
    pub noise: NoiseModel,
    /// Builds the filter from x₀ and P₀.
    pub make: &'a (dyn Fn(SVector<T, 4>, SMatrix<T, 4, 4>) -> Box<dyn KalmanFilter<T, 4, 2>> + Sync),
}

/// Per-filter results.
#[derive(Debug, Clone)]
pub struct FilterResult {
    /// The entry's label.
    pub label: String,
    /// RMSE of position at each step, m.
    pub rmse_pos: Vec<f64>,
    /// RMSE of velocity at each step, m/s.
    pub rmse_vel: Vec<f64>,
    /// Mean over runs of the position NEES at each step.
    pub nees_pos: Vec<f64>,
    /// Mean over runs of the NIS at each step.
    pub nis: Vec<f64>,
    /// Per run, per step NIS.
    pub nis_runs: Vec<Vec<f64>>,
    /// Updates that failed (singular innovation covariance, factorisation).
    pub failed_updates: usize,
    /// Run 0: positive-definiteness diagnostics of the posterior at every step.
    pub pd_run0: Vec<crate::analysis::diagnostics::PdDiagnostics>,
}

impl FilterResult {
    /// Average over steps of the position RMSE, m.
    pub fn armse_pos(&self) -> f64 {
        self.rmse_pos.iter().sum::<f64>() / self.rmse_pos.len() as f64
    }
    /// Average over steps of the velocity RMSE, m/s.
    pub fn armse_vel(&self) -> f64 {
        self.rmse_vel.iter().sum::<f64>() / self.rmse_vel.len() as f64
    }
    /// Average over the finite steps of the mean position NEES.
    pub fn nees_pos_mean(&self) -> f64 {
        let v: Vec<f64> = self.nees_pos.iter().cloned().filter(|v| v.is_finite()).collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    }
}

/// The truth and measurements of one run.
pub fn simulate_run(seed: u64, run: usize) -> (V4, Vec<V4>, Vec<SVector<f64, 2>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(run as u64);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let l0 = p0().cholesky().expect("P0 is positive definite").l();
    let xh0 = x0() + l0 * V4::from_fn(|_, _| normal());
    let (f, h) = (transition(), observation());
    let mut x = x0();
    let mut xs = Vec::with_capacity(STEPS);
    let mut zs = Vec::with_capacity(STEPS);
    for k in 1..=STEPS {
        let (q, r) = true_noise(k);
        let lq = q.cholesky().expect("Q_k is positive definite").l();
        x = f * x + lq * V4::from_fn(|_, _| normal());
        let v = SVector::<f64, 2>::from_fn(|_, _| normal());
        let z = h * x + r.cholesky().expect("R_k is positive definite").l() * v;
        xs.push(x);
        zs.push(z);
    }
    (xh0, xs, zs)
}

struct RunOut {
    /// Per filter, per step: [pos err², vel err², NEES_pos, NIS].
    per_filter: Vec<Vec<[f64; 4]>>,
    failed: Vec<usize>,
    pd: Option<Vec<Vec<crate::analysis::diagnostics::PdDiagnostics>>>,
}

/// Run every entry on the same `runs` Monte Carlo runs.
pub fn run<T: Real>(entries: &[Entry<T>], runs: usize, seed: u64) -> Vec<FilterResult> {
    let f64_f = transition();
    let h64 = observation();
    let (f_t, h_t): (SMatrix<T, 4, 4>, SMatrix<T, 2, 4>) = (cast(&f64_f), cast(&h64));
    let outs: Vec<RunOut> = (0..runs)
        .into_par_iter()
        .map(|run| {
            let (xh0, xs, zs) = simulate_run(seed, run);
            let mut per_filter = Vec::with_capacity(entries.len());
            let mut failed = Vec::with_capacity(entries.len());
            let mut pd_all = (run == 0).then(Vec::new);
            for e in entries {
                let mut filt = (e.make)(cast(&xh0), cast(&p0()));
                let mut rows = Vec::with_capacity(STEPS);
                let mut fails = 0;
                let mut pd = Vec::new();
                for k in 1..=STEPS {
                    let (q, r) = e.noise.at(k);
                    filt.predict(&f_t, &cast(&q));
                    let nis = match filt.update(&cast(&zs[k - 1]), &h_t, &cast(&r)) {
                        Ok(i) => i.nis.as_f64(),
                        Err(_) => {
                            fails += 1;
                            f64::NAN
                        }
                    };
                    let err = xs[k - 1] - widen(&filt.state());
                    let p = filt.covariance();
                    if pd_all.is_some() {
                        pd.push(crate::analysis::diagnostics::PdDiagnostics::of(&p));
                    }
                    let p = widen(&p);
                    let pp = Matrix2::new(p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]);
                    let ep = nalgebra::Vector2::new(err[0], err[1]);
                    let nees = pp.cholesky().map(|c| (ep.transpose() * c.inverse() * ep)[0]).unwrap_or(f64::NAN);
                    rows.push([err[0] * err[0] + err[1] * err[1], err[2] * err[2] + err[3] * err[3], nees, nis]);
                }
                if let Some(v) = &mut pd_all {
                    v.push(pd);
                }
                per_filter.push(rows);
                failed.push(fails);
            }
            RunOut { per_filter, failed, pd: pd_all }
        })
        .collect();

    let n = runs.max(1) as f64;
    let mut pd_run0 = outs.first().and_then(|o| o.pd.clone()).unwrap_or_default();
    entries
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let mut sum = vec![[0.0f64; 4]; STEPS];
            let mut nis_runs = Vec::with_capacity(runs);
            let mut failed = 0;
            for o in &outs {
                for (s, r) in sum.iter_mut().zip(&o.per_filter[i]) {
                    for j in 0..4 {
                        s[j] += r[j];
                    }
                }
                nis_runs.push(o.per_filter[i].iter().map(|r| r[3]).collect());
                failed += o.failed[i];
            }
            FilterResult {
                label: e.label.clone(),
                rmse_pos: sum.iter().map(|s| (s[0] / n).sqrt()).collect(),
                rmse_vel: sum.iter().map(|s| (s[1] / n).sqrt()).collect(),
                nees_pos: sum.iter().map(|s| s[2] / n).collect(),
                nis: sum.iter().map(|s| s[3] / n).collect(),
                nis_runs,
                failed_updates: failed,
                pd_run0: if pd_run0.len() > i { std::mem::take(&mut pd_run0[i]) } else { Vec::new() },
            }
        })
        .collect()
}

/// The Joseph filter as a constructor, for the kf-nominal/kf-true references.
pub fn joseph<T: Real>(x0: SVector<T, 4>, p0: SMatrix<T, 4, 4>) -> Box<dyn KalmanFilter<T, 4, 2>> {
    Box::new(Joseph::new(x0, p0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The simulated truth has the specified noise: the sample covariance of the process
    /// increments w_k = x_k − F x_{k−1} at k ≈ 500 matches Q_k (Monte Carlo oracle).
    #[test]
    fn simulated_noise_has_the_papers_covariance() {
        let f = transition();
        let runs = 400;
        let mut acc = M4::zeros();
        let mut accr = 0.0;
        for r in 0..runs {
            let (_, xs, zs) = simulate_run(5, r);
            for k in 490..510 {
                let w = xs[k] - f * xs[k - 1];
                acc += w * w.transpose();
                let v = zs[k] - observation() * xs[k];
                accr += v[0] * v[0];
            }
        }
        let cov = acc / (20.0 * runs as f64);
        let (q, r) = true_noise(500);
        for (i, j) in [(0, 0), (2, 2), (0, 2), (1, 3)] {
            // 8000 samples: relative sd of a variance estimate ≈ √(2/8000) ≈ 1.6 %.
            assert!((cov[(i, j)] / q[(i, j)] - 1.0).abs() < 0.08, "{i}{j}: {} vs {}", cov[(i, j)], q[(i, j)]);
        }
        assert!((accr / (20.0 * runs as f64) / r[(0, 0)] - 1.0).abs() < 0.08);
        // q_cwna is the double-integrator Van Loan integral (checked in discretize's tests).
        assert!((q_cwna(1.0)[(0, 2)] - 0.5).abs() < 1e-15);
    }
}
