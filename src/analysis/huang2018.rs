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
//! same truth and measurements; runs are summed in chunks of [`CHUNK`] and the chunks folded
//! in chunk order ([`run_planned`]), so the results do not depend on the thread count, and
//! `compare --case huang2018 --shard I/N` merges to the same bits (crate::report::shard).

use crate::analysis::consistency::{Monitor, RunOutcome};
use crate::analysis::diagnostics::PdDiagnostics;
use crate::filters::{Joseph, KalmanFilter};
use crate::math::words::{ChunkPlan, WordError, WordReader, WordWriter};
use crate::math::real::{cast, widen, Real};
use nalgebra::{Matrix2, SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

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
    /// Each run's consistency-monitor outcome (first alarm, alarming windows), in run order:
    /// what [`Monitor::summarise_outcomes`] needs, instead of every run's NIS sequence.
    pub monitor_runs: Vec<RunOutcome>,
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

/// Runs a chunk holds: the unit of the fixed-order fold and of `--shard`.
pub const CHUNK: usize = 8;

/// Chunks of a Monte Carlo of `runs` runs (each of at most [`CHUNK`] runs).
pub fn chunks(runs: usize) -> usize {
    runs.div_ceil(CHUNK)
}

/// Largest number of entries a chunk record may claim (a corrupt record must not allocate
/// without bound).
const MAX_ENTRIES: usize = 64;

/// What one chunk of runs returns, per entry: the per-step sums over the chunk's runs
/// [Σ pos err², Σ vel err², Σ NEES_pos, Σ NIS] (summed in run order from 0), each run's
/// monitor outcome, the failed updates, and (chunk 0 only) run 0's diagnostics.
#[derive(Debug, Clone, PartialEq)]
struct ChunkOut {
    runs: usize,
    sums: Vec<Vec<[f64; 4]>>,
    mon: Vec<Vec<RunOutcome>>,
    failed: Vec<usize>,
    pd: Option<Vec<Vec<PdDiagnostics>>>,
}

impl ChunkOut {
    /// The chunk as exact words (crate::math::words): runs, entries, then per entry the steps,
    /// the sums, the monitor outcomes and the failed updates; then run 0's diagnostics.
    fn encode(&self) -> Vec<u64> {
        let mut w = WordWriter::new();
        w.usize(self.runs);
        w.usize(self.sums.len());
        for ((s, m), f) in self.sums.iter().zip(&self.mon).zip(&self.failed) {
            w.usize(s.len());
            for a in s {
                w.f64s(a);
            }
            w.usize(m.len());
            for o in m {
                w.opt(o.first_alarm);
                w.usize(o.alarms);
            }
            w.usize(*f);
        }
        match &self.pd {
            None => w.u64(0),
            Some(pd) => {
                w.u64(1);
                w.usize(pd.len());
                for e in pd {
                    PdDiagnostics::encode_list(e, &mut w);
                }
            }
        }
        w.words
    }

    /// [`ChunkOut::encode`] read back.
    fn decode(words: &[u64]) -> Result<ChunkOut, WordError> {
        let mut r = WordReader::new(words);
        let runs = r.len("runs of the chunk", CHUNK)?;
        let n = r.len("entries", MAX_ENTRIES)?;
        let (mut sums, mut mon, mut failed) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        for _ in 0..n {
            let k = r.len("steps", STEPS)?;
            sums.push((0..k).map(|_| r.f64s(4, "step sums").map(|v| [v[0], v[1], v[2], v[3]])).collect::<Result<Vec<_>, _>>()?);
            let m = r.len("monitor outcomes", CHUNK)?;
            mon.push((0..m).map(|_| Ok(RunOutcome { first_alarm: r.opt("first alarm")?, alarms: r.len("alarms", STEPS)? })).collect::<Result<Vec<_>, WordError>>()?);
            failed.push(r.len("failed updates", CHUNK * STEPS)?);
        }
        let pd = match r.len("run-0 diagnostics flag", 1)? {
            0 => None,
            _ => {
                let ne = r.len("run-0 diagnostics entries", MAX_ENTRIES)?;
                let mut all = Vec::with_capacity(ne);
                for _ in 0..ne {
                    all.push(PdDiagnostics::decode_list(&mut r, STEPS, 4)?);
                }
                Some(all)
            }
        };
        r.finish()?;
        Ok(ChunkOut { runs, sums, mon, failed, pd })
    }
}

/// Every entry on the runs `runs` (one chunk).
fn chunk<T: Real>(entries: &[Entry<T>], runs: std::ops::Range<usize>, seed: u64, monitor: &Monitor) -> ChunkOut {
    let (f_t, h_t): (SMatrix<T, 4, 4>, SMatrix<T, 2, 4>) = (cast(&transition()), cast(&observation()));
    let with_pd = runs.start == 0;
    let mut out = ChunkOut {
        runs: runs.len(),
        sums: vec![vec![[0.0; 4]; STEPS]; entries.len()],
        mon: vec![Vec::with_capacity(runs.len()); entries.len()],
        failed: vec![0; entries.len()],
        pd: with_pd.then(Vec::new),
    };
    let mut nis = Vec::with_capacity(STEPS);
    for run in runs {
        let (xh0, xs, zs) = simulate_run(seed, run);
        for (i, e) in entries.iter().enumerate() {
            let mut filt = (e.make)(cast(&xh0), cast(&p0()));
            let mut pd = Vec::new();
            nis.clear();
            for k in 1..=STEPS {
                let (q, r) = e.noise.at(k);
                filt.predict(&f_t, &cast(&q));
                let v = match filt.update(&cast(&zs[k - 1]), &h_t, &cast(&r)) {
                    Ok(i) => i.nis.as_f64(),
                    Err(_) => {
                        out.failed[i] += 1;
                        f64::NAN
                    }
                };
                let err = xs[k - 1] - widen(&filt.state());
                let p = filt.covariance();
                if with_pd && run == 0 {
                    pd.push(PdDiagnostics::of(&p));
                }
                let p = widen(&p);
                let pp = Matrix2::new(p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]);
                let ep = nalgebra::Vector2::new(err[0], err[1]);
                let nees = pp.cholesky().map(|c| (ep.transpose() * c.inverse() * ep)[0]).unwrap_or(f64::NAN);
                let s = &mut out.sums[i][k - 1];
                for (j, x) in [err[0] * err[0] + err[1] * err[1], err[2] * err[2] + err[3] * err[3], nees, v].into_iter().enumerate() {
                    s[j] += x;
                }
                nis.push(v);
            }
            out.mon[i].push(monitor.outcome(&nis));
            if let (Some(all), 0) = (&mut out.pd, run) {
                all.push(pd);
            }
        }
    }
    out
}

/// Run every entry on the same `runs` Monte Carlo runs, each run's NIS sequence tested by
/// `monitor` (its windows for [`STEPS`] steps of 2 components).
pub fn run<T: Real>(entries: &[Entry<T>], runs: usize, seed: u64, monitor: &Monitor) -> Vec<FilterResult> {
    run_planned(entries, runs, seed, monitor, &mut ChunkPlan::All).expect("a single-process run reads and writes no shard")
}

/// [`run`] with its chunks computed, sharded or read back as `plan` says
/// (crate::report::shard): runs are cut into chunks of [`CHUNK`], each chunk's sums start
/// from zero and are added in run order, and the chunks are folded in chunk order, a window
/// of chunks at a time — so the results are the same bits for any thread count and for any
/// sharding, and memory does not grow with the run count beyond each run's monitor outcome.
/// A shard's results are those of its own runs (the command writes its chunks instead).
pub fn run_planned<T: Real>(entries: &[Entry<T>], runs: usize, seed: u64, monitor: &Monitor, plan: &mut ChunkPlan) -> crate::error::Result<Vec<FilterResult>> {
    let n_chunks = chunks(runs);
    let range = plan.range(n_chunks);
    let runs_here = (range.start * CHUNK).min(runs)..(range.end * CHUNK).min(runs);
    let mut total = vec![vec![[0.0f64; 4]; STEPS]; entries.len()];
    let mut mon = vec![Vec::with_capacity(runs_here.len()); entries.len()];
    let mut failed = vec![0usize; entries.len()];
    let mut pd_run0: Vec<Vec<PdDiagnostics>> = vec![Vec::new(); entries.len()];
    let decode = |c: usize, words: &[u64]| {
        let bad = |m: String| crate::error::Error::invalid("shard", format!("chunk {c} of the Huang et al. Monte Carlo: {m}"));
        let out = ChunkOut::decode(words).map_err(|e| bad(e.to_string()))?;
        let want = ((c + 1) * CHUNK).min(runs) - c * CHUNK;
        if out.runs != want || out.sums.len() != entries.len() || out.sums.iter().any(|s| s.len() != STEPS) || out.mon.iter().any(|m| m.len() != want) {
            return Err(bad(format!("it holds {} runs of {} filters, the study has {want} runs of {} filters of {STEPS} steps", out.runs, out.sums.len(), entries.len())));
        }
        Ok(out)
    };
    let compute = |c: usize| Ok(chunk(entries, c * CHUNK..((c + 1) * CHUNK).min(runs), seed, monitor));
    plan.fold(n_chunks, decode, compute, ChunkOut::encode, |out| {
        for i in 0..entries.len() {
            for (t, a) in total[i].iter_mut().zip(&out.sums[i]) {
                for j in 0..4 {
                    t[j] += a[j];
                }
            }
            mon[i].extend_from_slice(&out.mon[i]);
            failed[i] += out.failed[i];
        }
        if let Some(pd) = out.pd {
            for (d, p) in pd_run0.iter_mut().zip(pd) {
                *d = p;
            }
        }
        Ok(())
    })?;
    let n = runs_here.len().max(1) as f64;
    Ok(entries
            .iter()
            .zip(total)
            .zip(mon.into_iter().zip(failed).zip(pd_run0))
            .map(|((e, sum), ((monitor_runs, failed_updates), pd_run0))| FilterResult {
                label: e.label.clone(),
                rmse_pos: sum.iter().map(|s| (s[0] / n).sqrt()).collect(),
                rmse_vel: sum.iter().map(|s| (s[1] / n).sqrt()).collect(),
                nees_pos: sum.iter().map(|s| s[2] / n).collect(),
                nis: sum.iter().map(|s| s[3] / n).collect(),
                monitor_runs,
                failed_updates,
                pd_run0,
            })
            .collect())
}

/// The Joseph filter as a constructor, for the kf-nominal/kf-true references.
pub fn joseph<T: Real>(x0: SVector<T, 4>, p0: SMatrix<T, 4, 4>) -> Box<dyn KalmanFilter<T, 4, 2>> {
    Box::new(Joseph::new(x0, p0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chunked fold against a direct computation (oracle: each run filtered on its own by
    /// the Joseph filter and the squared errors summed in run order): the same RMSE to
    /// rounding, 19 runs = 3 chunks; the same bits with 1 and 2 threads; each run's monitor
    /// outcome equals the monitor applied to that run's own NIS sequence.
    #[test]
    fn chunked_fold_equals_runs_filtered_one_by_one_and_ignores_threads() {
        let jos = joseph::<f64>;
        let entries = [Entry { label: "kf-nominal".into(), noise: NoiseModel::Nominal, make: &jos }];
        let monitor = Monitor::new(crate::analysis::consistency::MonitorConfig::default(), 2, STEPS);
        let runs = 19;
        let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
        let a = pool(1).install(|| run(&entries, runs, 4, &monitor));
        let b = pool(2).install(|| run(&entries, runs, 4, &monitor));
        for (x, y) in a[0].rmse_pos.iter().zip(&b[0].rmse_pos).chain(a[0].nees_pos.iter().zip(&b[0].nees_pos)) {
            assert_eq!(x.to_bits(), y.to_bits());
        }
        let (f, h) = (transition(), observation());
        let mut sum = vec![0.0; STEPS];
        for r in 0..runs {
            let (xh0, xs, zs) = simulate_run(4, r);
            let mut filt: Box<dyn KalmanFilter<f64, 4, 2>> = joseph::<f64>(xh0, p0());
            let mut nis = Vec::new();
            for k in 1..=STEPS {
                let (q, rr) = NoiseModel::Nominal.at(k);
                filt.predict(&f, &q);
                nis.push(filt.update(&zs[k - 1], &h, &rr).unwrap().nis);
                let e = xs[k - 1] - filt.state();
                sum[k - 1] += e[0] * e[0] + e[1] * e[1];
            }
            assert_eq!(a[0].monitor_runs[r], monitor.outcome(&nis), "run {r}");
        }
        for k in 0..STEPS {
            let want = (sum[k] / runs as f64).sqrt();
            assert!((a[0].rmse_pos[k] - want).abs() <= 1e-12 * want, "step {k}: {} vs {want}", a[0].rmse_pos[k]);
        }
    }

    /// A chunk record survives its words exactly, and a record that claims more runs than a
    /// chunk holds is refused, naming the word.
    #[test]
    fn chunk_records_round_trip_and_bad_lengths_are_refused() {
        let jos = joseph::<f64>;
        let entries = [Entry { label: "kf-true".into(), noise: NoiseModel::TrueConstant, make: &jos }];
        let monitor = Monitor::new(crate::analysis::consistency::MonitorConfig::default(), 2, STEPS);
        let c = chunk(&entries, 0..2, 1, &monitor);
        let w = c.encode();
        assert_eq!(ChunkOut::decode(&w).unwrap(), c);
        let mut bad = w.clone();
        bad[0] = 99;
        assert!(ChunkOut::decode(&bad).unwrap_err().to_string().contains("word 0"));
        assert!(ChunkOut::decode(&w[..w.len() - 1]).is_err());
    }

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
