//! Covariance analysis and Monte Carlo of the linear 13-state error model (seed §3).
//!
//! The truth is the linear model itself: X₀ ~ N(0, P₀ᵗ), X_k = Φ_k X_{k−1} + W_k with
//! W_k ~ N(0, Q_kᵗ), Z_k = H_k X_k + V_k with V_k ~ N(0, Rᵗ), where the superscript t marks the
//! true noise (larger than the filter's in the mis-modelled case). The filter runs with its
//! own P₀, Q_k, R from X̂₀ = 0. The truth is always simulated in f64; the filter in its own
//! precision.
//!
//! For a filter whose gain does not depend on the data, the gain sequence K_k from the
//! covariance run is the same in every run, so each Monte Carlo run only propagates the
//! estimate X̂_k = Φ X̂_{k−1} + K_k (Z_k − H_k Φ X̂_{k−1}). Adaptive filters run in full, and
//! then their σ is the RMS over runs of each run's own σ, their positive-definiteness
//! diagnostics come from run 0 (the covariance run with Z = 0 means nothing to a filter whose
//! gain depends on Z), and failed updates are counted over all runs.
//!
//! For the consistency monitor, each run's NIS sequence is either kept (runs × epochs, [`run`])
//! or, given the monitor ([`run_planned`]), reduced in its chunk to the run's
//! [`RunOutcome`] (first alarm, alarming windows), so memory does not grow with the epochs.
//!
//! # Position fixes and the RTS smoother ([`PostOptions`], off by default)
//!
//! `auvnav paper --fixes "1800 s,5 m"` adds a position fix every 1800 s (a multiple of the
//! filter step T), applied after that epoch's DVL update as a second, sequential update:
//!   z_f = [δL, δλ] + v_f,   H_f = [I₂ 0],   R_f = diag((σ_f/R)², (σ_f/(R cos L))²),
//! σ_f the fix's 1σ per horizontal axis in metres (R the seed sphere's radius, L the
//! epoch's latitude). The truth draws its two fix noises after the epoch's DVL noise, only
//! at fix epochs, so without fixes the random streams are those of the seed's set-up. Fixes
//! are not gated (`--gate-probability` gates the DVL only).
//!
//! `--smooth` adds the Rauch–Tung–Striebel backward pass ([`crate::filters::rts`]) to the
//! covariance run (P⁻_k, P_k, Φ_k of every epoch give the smoothed Pˢ_k and the smoother
//! gains C_k) and to every Monte Carlo run. The gains do not depend on the data, so a run's
//! smoothed estimation error follows from its filtered errors alone: with E_k = X_k − X̂_k and
//! E⁻_k = X_k − X̂⁻_k,
//!   Eˢ_K = E_K,   Eˢ_k = E_k + C_k (Eˢ_{k+1} − E⁻_{k+1}),
//! which is X̂ˢ_k = X̂_k + C_k (X̂ˢ_{k+1} − X̂⁻_{k+1}) subtracted from the truth. Each chunk of
//! CHUNK = 8 runs keeps E_k and E⁻_k of its runs for all K epochs: 2·K·13·8·8 bytes (2.5 MB
//! for the seed's K = 1500), one buffer per chunk in flight (one per thread); the covariance
//! run keeps K stored epochs (5 matrices 13×13, 6.8 kB each: 10 MB) and K gains C_k (2 MB).
//! Smoothing needs a gain shared by all runs: f64, a non-adaptive filter, no gate.
//!
//! Reproducibility: run r draws its normal deviates from stream r of `seed` in
//! [`crate::math::normal_lanes`] (xoshiro256++ keyed by ChaCha8(`seed`, stream r), ziggurat
//! deviates), and a chunk's CHUNK runs draw theirs together, one lane a run, vectorised. A
//! run's numbers depend only on (seed, r), not on its chunk, its lane or the thread. Runs are
//! grouped in fixed chunks whose sums are added in chunk order, so results are bit-identical
//! for any number of threads. (Until this generator, the runs drew from ChaCha8 itself through
//! rand_distr's `StandardNormal`: the Monte Carlo numbers of `paper` and `compare` changed once,
//! with the same statistics.)
//!
//! # The shared-gain kernel
//!
//! A chunk's CHUNK runs are the lanes of N×CHUNK arrays (state i of run b at `[i][b]`, so each
//! operation runs over contiguous lanes). For an f64 filter an epoch is
//!   E⁻ = Φ_k E + Q_k^{1/2} w,   ν = H_k E⁻ + V,   E = E⁻ − K_k ν,
//! and for an f32 filter the truth X and the estimate X̂ are propagated apart. Each product runs
//! over the non-zeros of its matrix only, held row by row as (column, value) pairs with the
//! row lengths; row i's sum is 0 + a_{ij₁} x_{j₁} + a_{ij₂} x_{j₂} + … in column order, so it
//! equals the dense product's bit for bit (the skipped terms x·0 do not change a sum from +0).
//! The products write into buffers the chunk reuses every epoch, and the chunks reuse the
//! per-epoch sums and NIS buffers of folded chunks. With a shared gain the covariance run keeps
//! only this sparse form of each epoch (≈ 2 kB), not the dense matrices, which only runs that
//! run their own filter need; it builds the model matrices and the diagnostics of P 64 epochs at
//! a time, in parallel, into reused buffers.
//!
//! # Streaming fold and sharding ([`ChunkPlan`])
//!
//! Chunks are computed a window at a time (4 per thread), and each window's chunks are added
//! to the running totals in chunk order before the next window starts: memory holds the
//! chunks in flight and a few numbers per run (final error, monitor outcome: 24 bytes), not
//! every chunk's per-epoch sums. The order of additions is that of a fold over chunks
//! 0, 1, 2, …, the same for any window size or thread count.
//!
//! A shard ([`ChunkPlan::Shard`]) computes only the contiguous chunks
//! [`crate::math::words::shard_chunks`] gives it and hands each chunk's partial sums, in
//! order, to a sink as exact 64-bit words ([`crate::math::words`]); a merge
//! ([`ChunkPlan::Merged`]) computes no chunk but reads them back, in global chunk order, and
//! folds them exactly as the single process does, so the merged result equals the single
//! process's bit for bit.

use super::diagnostics::{PdDiagnostics, PdSummary};
use crate::ins::error_model::{idx, MeasMatrix, StateMatrix, StateVector, M, N};
use crate::filters::rts::{self, RtsEpoch, Smoothed};
use crate::filters::{FilterError, Gate, GateCounts, GateOutcome, KalmanFilter, RejectReason};
use crate::math::real::{cast, widen, Real};
use crate::math::discretize::{transition_series, van_loan};
use crate::math::discretize::Discretisation;
use crate::analysis::consistency::{Monitor, RunOutcome};
use crate::math::words::{WordError, WordReader, WordWriter};
pub use crate::math::words::ChunkPlan;
use crate::paper::seed::{NoiseScale, SeedModel};
use nalgebra::{Matrix2, SMatrix, SVector, SymmetricEigen};
use crate::math::normal_lanes::NormalLanes;
use rayon::prelude::*;

/// Runs per chunk of the deterministic reduction; the shared-gain kernel also propagates
/// a chunk's runs together as the columns of one N×CHUNK matrix.
const CHUNK: usize = 8;

/// A linear-model experiment.
#[derive(Debug, Clone)]
pub struct LinearCase {
    /// The seed's model.
    pub model: SeedModel,
    /// Noise scale of the truth (the filter always assumes [`NoiseScale::ONE`]).
    pub truth: NoiseScale,
    /// How Φ and Q_k are discretised.
    pub discretisation: Discretisation,
    /// Monte Carlo runs.
    pub runs: usize,
    /// Seed of the first run's random stream.
    pub seed: u64,
}

/// Position fixes of the linear model: one every `interval_s` seconds, with 1σ `sigma_m`
/// metres per horizontal axis (north and east, uncorrelated).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LinearFixes {
    /// Interval between fixes, s (a multiple of the filter step).
    pub interval_s: f64,
    /// 1σ of each horizontal axis, m.
    pub sigma_m: f64,
}

impl LinearFixes {
    /// Parse `"INTERVAL,SIGMA"` with units, e.g. `"1800 s,5 m"`; `option` names the
    /// option in the error (e.g. `--fixes`).
    pub fn parse(text: &str, option: &str) -> crate::error::Result<LinearFixes> {
        use crate::math::units::{parse_quantity, Dim};
        let bad = |m: String| crate::error::Error::invalid(option, format!("{option} \"{text}\": {m}"));
        let (a, b) = text.split_once(',').ok_or_else(|| bad("expected INTERVAL,SIGMA, e.g. \"1800 s,5 m\"".into()))?;
        let interval_s = parse_quantity(a, Dim::Time).map_err(bad)?;
        let sigma_m = parse_quantity(b, Dim::Length).map_err(bad)?;
        if !(interval_s > 0.0) {
            return Err(bad(format!("the interval must be positive, got {interval_s} s")));
        }
        if !(sigma_m > 0.0) {
            return Err(bad(format!("the σ must be positive, got {sigma_m} m")));
        }
        Ok(LinearFixes { interval_s, sigma_m })
    }

    /// The fix period in filter epochs for step `step`, or an error if the interval is not a
    /// positive multiple of the step.
    pub fn period_epochs(&self, step: f64, option: &str) -> crate::error::Result<usize> {
        let m = (self.interval_s / step).round();
        if m < 1.0 || (m * step - self.interval_s).abs() > 1e-9 * self.interval_s {
            return Err(crate::error::Error::invalid(
                option,
                format!("{option}: the fix interval {} s must be a multiple of the filter step {step} s", self.interval_s),
            ));
        }
        Ok(m as usize)
    }
}

/// What an experiment adds to the seed's set-up (module docs); the default adds nothing.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PostOptions {
    /// Position fixes, if any.
    pub fixes: Option<LinearFixes>,
    /// Run the RTS smoother over the covariance run and every Monte Carlo run.
    pub smooth: bool,
}

/// Per-epoch statistics of the smoothed estimate.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct SmoothedRow {
    /// Time, s.
    pub t: f64,
    /// Smoothed 1σ north position error Pˢ, m.
    pub sigma_n: f64,
    /// Smoothed 1σ east position error, m.
    pub sigma_e: f64,
    /// Monte Carlo RMS of the smoothed north position error, m.
    pub rms_n: f64,
    /// Monte Carlo RMS of the smoothed east position error, m.
    pub rms_e: f64,
    /// Average over runs of the smoothed horizontal-position NEES (2 degrees of freedom).
    pub nees: f64,
}

impl SmoothedRow {
    /// Horizontal smoothed σ, m.
    pub fn sigma_h(&self) -> f64 {
        self.sigma_n.hypot(self.sigma_e)
    }
    /// Horizontal smoothed Monte Carlo RMS, m.
    pub fn rms_h(&self) -> f64 {
        self.rms_n.hypot(self.rms_e)
    }
}

/// Per-epoch statistics.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct EpochRow {
    /// Time, s.
    pub t: f64,
    /// Filter-predicted 1σ north and east position error, m (RMS over runs for adaptive filters).
    pub sigma_n: f64,
    /// Filter-predicted 1σ east position error, m.
    pub sigma_e: f64,
    /// Monte Carlo RMS of the actual north and east position error, m.
    pub rms_n: f64,
    /// Monte Carlo RMS of the east position error, m.
    pub rms_e: f64,
    /// Average over runs of the horizontal-position NEES (2 degrees of freedom).
    pub nees: f64,
    /// Average over runs of the NIS (2 degrees of freedom).
    pub nis: f64,
    /// Diagnostics of the covariance run's posterior P at this epoch.
    pub pd: PdDiagnostics,
}

impl EpochRow {
    /// Horizontal filter σ, √(σ_n² + σ_e²), m.
    pub fn sigma_h(&self) -> f64 {
        self.sigma_n.hypot(self.sigma_e)
    }
    /// Horizontal Monte Carlo RMS, m.
    pub fn rms_h(&self) -> f64 {
        self.rms_n.hypot(self.rms_e)
    }
}

#[derive(Debug, Clone)]
/// The result of a linear-model experiment.
pub struct LinearResult {
    /// Per-epoch statistics.
    pub rows: Vec<EpochRow>,
    /// Each run's horizontal position error at the last epoch, m, in run order.
    pub final_errors_m: Vec<f64>,
    /// Worst-case positive-definiteness summary of the covariance run.
    pub pd: PdSummary,
    /// Updates whose innovation covariance could not be inverted (covariance run; for
    /// data-dependent filters, summed over all Monte Carlo runs).
    pub failed_updates: usize,
    /// NIS of every run at every epoch (NaN where the update failed), in run order; empty
    /// when the Monte Carlo was given the monitor ([`run_planned`]).
    pub nis_runs: Vec<Vec<f64>>,
    /// Each run's consistency-monitor outcome, in run order, when the Monte Carlo was given
    /// the monitor (else empty).
    pub monitor_runs: Vec<RunOutcome>,
    /// Monte Carlo runs.
    pub runs: usize,
    /// Whether the shared-gain fast path was used.
    pub shared_gain: bool,
    /// Innovation-gate counts summed over all Monte Carlo runs, when gating was on.
    pub gate: Option<GateCounts>,
    /// Wall time of the covariance run and of the Monte Carlo, s.
    pub covariance_seconds: f64,
    /// Wall time of the Monte Carlo, s.
    pub monte_carlo_seconds: f64,
    /// Per-epoch smoothed statistics, with [`PostOptions::smooth`].
    pub smoothed: Option<Vec<SmoothedRow>>,
    /// Position fixes applied per run (0 without fixes).
    pub fixes_per_run: usize,
}

/// The model of a linear-model experiment, epoch by epoch, as the Monte Carlo draws its truth
/// and as an f64 filter sees it: for a peer implementation of the same Monte Carlo (`auvnav
/// paper --dump-model FILE.json`, python/benchmarks/paper_mc.py). Matrices are row-major.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModelDump {
    /// What the fields are (units, order), for a reader of the file.
    pub description: &'static str,
    /// Filter step T, s.
    pub step_s: f64,
    /// Filter epochs K.
    pub epochs: usize,
    /// Monte Carlo runs of the study.
    pub runs: usize,
    /// Seed of the study.
    pub seed: u64,
    /// The states' names, in index order.
    pub states: Vec<&'static str>,
    /// Diagonal of the filter's P₀.
    pub p0_filter_diag: Vec<f64>,
    /// Diagonal of the truth's P₀ (X₀ ~ N(0, P₀ᵗ)).
    pub p0_truth_diag: Vec<f64>,
    /// The filter's R, 2×2.
    pub r_filter: Vec<f64>,
    /// The truth's R, 2×2.
    pub r_truth: Vec<f64>,
    /// Φ_k of every epoch k = 1 … K, 13×13 each.
    pub phi: Vec<Vec<f64>>,
    /// The filter's Q_k of every epoch, 13×13.
    pub q_filter: Vec<Vec<f64>>,
    /// The truth's Q_k of every epoch, 13×13.
    pub q_truth: Vec<Vec<f64>>,
    /// H_k of every epoch, 2×13.
    pub h: Vec<Vec<f64>>,
    /// Metres per radian of latitude at every epoch (δL → north error).
    pub m_per_lat: Vec<f64>,
    /// Metres per radian of longitude at every epoch (δλ → east error).
    pub m_per_lon: Vec<f64>,
}

/// The model of `case` ([`ModelDump`]), from the same [`SeedModel`] calls as the covariance run.
pub fn model_dump(case: &LinearCase) -> ModelDump {
    let m = &case.model;
    let one = NoiseScale::ONE;
    let flat = |a: &[f64]| a.to_vec();
    let row_major = |a: &StateMatrix| flat(a.transpose().as_slice());
    let per_epoch: Vec<_> = (1..=m.epochs)
        .into_par_iter()
        .map(|k| {
            let (phi, q) = m.discretise(k, &one, case.discretisation);
            let (_, q_true) = m.discretise(k, &case.truth, case.discretisation);
            let h = m.measurement_matrix(k as f64 * m.step);
            let lat = m.lat_at_epoch(k);
            (row_major(&phi), row_major(&q), row_major(&q_true), flat(h.transpose().as_slice()), m.earth.radius, m.earth.radius * lat.cos())
        })
        .collect();
    let r = |s: &NoiseScale| flat(m.r(s).transpose().as_slice());
    ModelDump {
        description: "auvnav paper's linear 13-state model: X0 ~ N(0, diag(p0_truth_diag)), X_k = phi_k X_{k-1} + W_k, W_k ~ N(0, q_truth_k), Z_k = h_k X_k + V_k, V_k ~ N(0, r_truth); the filter uses p0_filter_diag, q_filter_k, r_filter from X^_0 = 0. Matrices row-major; states in radians, m/s, rad/s; north error = dL * m_per_lat, east = dlambda * m_per_lon (m).",
        step_s: m.step,
        epochs: m.epochs,
        runs: case.runs,
        seed: case.seed,
        states: idx::NAMES.to_vec(),
        p0_filter_diag: flat(m.p0_diag(&one).as_slice()),
        p0_truth_diag: flat(m.p0_diag(&case.truth).as_slice()),
        r_filter: r(&one),
        r_truth: r(&case.truth),
        m_per_lat: per_epoch.iter().map(|e| e.4).collect(),
        m_per_lon: per_epoch.iter().map(|e| e.5).collect(),
        phi: per_epoch.iter().map(|e| e.0.clone()).collect(),
        q_filter: per_epoch.iter().map(|e| e.1.clone()).collect(),
        q_truth: per_epoch.iter().map(|e| e.2.clone()).collect(),
        h: per_epoch.into_iter().map(|e| e.3).collect(),
    }
}

/// The dense model matrices of one epoch: the truth's (f64) and the filter's (T).
struct Dense<T: Real> {
    phi: StateMatrix,
    /// Square root of the truth's Q_k: diagonal (seed) or full (Van Loan).
    q_sqrt: Option<StateMatrix>,
    q_sqrt_diag: StateVector,
    h: MeasMatrix,
    phi_t: SMatrix<T, N, N>,
    q_t: SMatrix<T, N, N>,
    h_t: SMatrix<T, M, N>,
}

/// What one epoch leaves for all runs.
struct Epoch<T: Real> {
    /// The dense matrices, kept for runs that run the filter themselves (`None` when the gain
    /// is shared: the kernel reads [`SparseEpoch`]).
    dense: Option<Box<Dense<T>>>,
    /// Whether the truth's Q_k square root is full (every state driven) rather than diagonal.
    full_q: bool,
    s_inv: Matrix2<f64>,
    p_pos_inv: Option<Matrix2<f64>>,
    /// Metres per radian of latitude and of longitude.
    m_per_lat: f64,
    m_per_lon: f64,
    /// The position fix of this epoch, if any.
    fix: Option<FixEpoch<T>>,
}

/// A position fix at one epoch: H_f = [I₂ 0] (module docs), its R_f and its gain.
struct FixEpoch<T: Real> {
    h_t: SMatrix<T, M, N>,
    r_t: Matrix2<T>,
    /// Truth's fix-noise σ in radians of latitude and longitude.
    r_true_sqrt: [f64; M],
    gain: SMatrix<T, N, M>,
}

/// H_f = [I₂ 0]: the fix observes δL and δλ.
fn fix_h() -> MeasMatrix {
    let mut h = MeasMatrix::zeros();
    h[(0, idx::LAT)] = 1.0;
    h[(1, idx::LON)] = 1.0;
    h
}

/// What the covariance run leaves for smoothing: the smoother gain C_k of every epoch (the
/// last one's is unused) and the smoothed position σ and NEES weight.
struct SmootherPrep {
    gains: Vec<StateMatrix>,
    sigmas: Vec<(f64, f64)>,
    p_pos_inv: Vec<Option<Matrix2<f64>>>,
}

fn psd_sqrt(q: &StateMatrix) -> StateMatrix {
    let e = SymmetricEigen::new(0.5 * (q + q.transpose()));
    let d = e.eigenvalues.map(|v| v.max(0.0).sqrt());
    e.eigenvectors * StateMatrix::from_diagonal(&d)
}

fn is_diagonal(q: &StateMatrix) -> bool {
    (0..N).all(|i| (0..N).all(|j| i == j || q[(i, j)] == 0.0))
}

/// Epochs of the covariance run whose model matrices are built (in parallel) and whose
/// diagnostics are computed (in parallel) at a time: a few hundred kB of buffers, reused,
/// instead of every epoch's.
const COV_BLOCK: usize = 64;

/// What the covariance run leaves for the Monte Carlo.
struct Prepared<T: Real> {
    epochs: Vec<Epoch<T>>,
    /// Whether the runs share the covariance run's gains (then `epochs` keep no dense matrices).
    shared: bool,
    /// The sparse form of every epoch for the shared-gain kernel (empty unless shared and
    /// chunks are computed).
    sparse: Vec<SparseEpoch<T>>,
    sigmas: Vec<(f64, f64)>,
    pd: Vec<PdDiagnostics>,
    failed: usize,
    template: Box<dyn KalmanFilter<T, N, M>>,
    p0_true_sqrt: StateVector,
    r_true_sqrt: [f64; M],
    r_t: Matrix2<T>,
    smoother: Option<SmootherPrep>,
}

/// The covariance run: the filter on the nominal model with z = 0, recording everything the
/// runs share (Φ, the truth's Q square root, H, the gains) and the diagnostics of P.
fn covariance_run<T: Real>(
    case: &LinearCase,
    make: &dyn Fn(SVector<T, N>, SMatrix<T, N, N>) -> Box<dyn KalmanFilter<T, N, M>>,
    post: &PostOptions,
    fix_period: Option<usize>,
    allow_shared: bool,
    computes_chunks: bool,
) -> Result<Prepared<T>, FilterError> {
    let m = &case.model;
    let one = NoiseScale::ONE;
    let p0 = StateMatrix::from_diagonal(&m.p0_diag(&one));
    let r_t: Matrix2<T> = cast(&m.r(&one));
    let r_true = m.r(&case.truth);
    let mut filter = make(SVector::zeros(), cast(&p0));
    let template = filter.boxed_clone();
    let shared = allow_shared && template.gain_is_data_independent();
    let sparse = shared && computes_chunks;
    let mut sparse_epochs = Vec::with_capacity(if sparse { m.epochs } else { 0 });
    let mut epochs: Vec<Epoch<T>> = Vec::with_capacity(m.epochs);
    let mut ps = Vec::with_capacity(COV_BLOCK);
    let mut pd = Vec::with_capacity(m.epochs);
    let mut sigmas = Vec::with_capacity(m.epochs);
    let mut failed = 0;
    let mut stored: Vec<RtsEpoch<N>> = Vec::with_capacity(if post.smooth { m.epochs } else { 0 });
    // The model matrices of each epoch depend only on the trajectory, not on the filter:
    // build them in parallel (each epoch independently, so the result is thread-count free),
    // COV_BLOCK epochs at a time into one reused buffer.
    let mat_of = |k: usize| {
            let a = m.system_matrix((k - 1) as f64 * m.step);
            let (phi, q, q_true) = match case.discretisation {
                Discretisation::Seed => (
                    transition_series(&a, m.step).phi,
                    StateMatrix::from_diagonal(&m.qk_diag(&one)),
                    StateMatrix::from_diagonal(&m.qk_diag(&case.truth)),
                ),
                Discretisation::VanLoan => {
                    let (phi, q) = van_loan(&a, &StateMatrix::from_diagonal(&m.qc_diag(&one)), m.step);
                    let q_true = if case.truth == one {
                        q
                    } else {
                        van_loan(&a, &StateMatrix::from_diagonal(&m.qc_diag(&case.truth)), m.step).1
                    };
                    (phi, q, q_true)
                }
            };
            // The filter's Φ is summed in its own precision, so the series stops where that
            // precision stops seeing its terms (seed eq. 13 "at the working precision").
            let phi_t: SMatrix<T, N, N> = match case.discretisation {
                Discretisation::Seed if T::EPSILON.as_f64() != f64::EPSILON => {
                    transition_series(&cast::<T, N, N>(&a), T::from_f(m.step)).phi
                }
                _ => cast(&phi),
            };
            let h = m.measurement_matrix(k as f64 * m.step);
            let d = Dense {
                phi,
                q_sqrt: (!is_diagonal(&q_true)).then(|| psd_sqrt(&q_true)),
                q_sqrt_diag: q_true.diagonal().map(|v| v.max(0.0).sqrt()),
                h,
                phi_t,
                q_t: cast(&q),
                h_t: cast(&h),
            };
            let sp = sparse.then(|| SparseEpoch::model(&d));
            (d, sp)
    };
    let mut mats = Vec::with_capacity(COV_BLOCK);
    for start in (1..=m.epochs).step_by(COV_BLOCK) {
        let end = (start + COV_BLOCK).min(m.epochs + 1);
        mats.par_extend((start..end).into_par_iter().map(mat_of));
        for (k, (d, sp)) in (start..end).zip(mats.drain(..)) {
            filter.predict(&d.phi_t, &d.q_t);
            let p_prior = if post.smooth { widen(&filter.covariance()) } else { StateMatrix::zeros() };
            let inn = filter.update(&SVector::zeros(), &d.h_t, &r_t).ok();
            failed += usize::from(inn.is_none());
            let lat = m.lat_at_epoch(k);
            let (m_per_lat, m_per_lon) = (m.earth.radius, m.earth.radius * lat.cos());
            let fix = match (post.fixes, fix_period) {
                (Some(f), Some(period)) if k % period == 0 => {
                    let (sl, so) = (f.sigma_m / m_per_lat, f.sigma_m / m_per_lon);
                    let h_t: SMatrix<T, M, N> = cast(&fix_h());
                    let r_t: Matrix2<T> = cast(&Matrix2::new(sl * sl, 0.0, 0.0, so * so));
                    let inn = filter.update(&SVector::zeros(), &h_t, &r_t).ok();
                    failed += usize::from(inn.is_none());
                    Some(FixEpoch { h_t, r_t, r_true_sqrt: [sl, so], gain: inn.map_or_else(SMatrix::zeros, |i| i.gain) })
                }
                _ => None,
            };
            let p = filter.covariance();
            let pf = widen(&p);
            if post.smooth {
                let z = StateVector::zeros();
                stored.push(RtsEpoch { phi: d.phi, x_prior: z, p_prior, x_post: z, p_post: pf });
            }
            sigmas.push((
                pf[(idx::LAT, idx::LAT)].max(0.0).sqrt() * m_per_lat,
                pf[(idx::LON, idx::LON)].max(0.0).sqrt() * m_per_lon,
            ));
            let p_pos = Matrix2::new(pf[(0, 0)], pf[(0, 1)], pf[(1, 0)], pf[(1, 1)]);
            let (gain, s_inv) = match &inn {
                Some(i) => (i.gain, widen(&i.s).try_inverse().unwrap_or_else(Matrix2::zeros)),
                None => (SMatrix::zeros(), Matrix2::zeros()),
            };
            if let Some(sp) = sp {
                sparse_epochs.push(sp.with_gains(&gain, fix.as_ref()));
            }
            epochs.push(Epoch {
                full_q: d.q_sqrt.is_some(),
                dense: (!shared).then(|| Box::new(d)),
                s_inv,
                p_pos_inv: p_pos.cholesky().map(|c| c.inverse()),
                m_per_lat,
                m_per_lon,
                fix,
            });
            ps.push(p);
        }
        // The diagnostics of each epoch are independent: compute them in parallel.
        pd.par_extend(ps.par_iter().map(PdDiagnostics::of));
        ps.clear();
    }
    let smoother = if post.smooth { Some(smoother_prep(&stored, &epochs)?) } else { None };
    Ok(Prepared {
        epochs,
        shared,
        sparse: sparse_epochs,
        sigmas,
        pd,
        failed,
        template,
        p0_true_sqrt: m.p0_diag(&case.truth).map(f64::sqrt),
        r_true_sqrt: [r_true[(0, 0)].sqrt(), r_true[(1, 1)].sqrt()],
        r_t,
        smoother,
    })
}

/// The backward pass of the covariance run: Pˢ_k and C_k of every epoch.
fn smoother_prep<T: Real>(stored: &[RtsEpoch<N>], epochs: &[Epoch<T>]) -> Result<SmootherPrep, FilterError> {
    let k_epochs = stored.len();
    let mut gains = vec![StateMatrix::zeros(); k_epochs];
    let mut ps = vec![StateMatrix::zeros(); k_epochs];
    if let Some(last) = stored.last() {
        let mut s = Smoothed::last(last);
        ps[k_epochs - 1] = s.p;
        for k in (0..k_epochs - 1).rev() {
            let (sk, c) = rts::step(&stored[k], &stored[k + 1], &s)?;
            gains[k] = c;
            ps[k] = sk.p;
            s = sk;
        }
    }
    let sigmas = ps
        .iter()
        .zip(epochs)
        .map(|(p, e)| (p[(idx::LAT, idx::LAT)].max(0.0).sqrt() * e.m_per_lat, p[(idx::LON, idx::LON)].max(0.0).sqrt() * e.m_per_lon))
        .collect();
    let p_pos_inv = ps.iter().map(|p| Matrix2::new(p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]).cholesky().map(|c| c.inverse())).collect();
    Ok(SmootherPrep { gains, sigmas, p_pos_inv })
}

/// The random stream of run `run` alone (module docs): stream `run` of `seed`.
fn run_rng(seed: u64, run: usize) -> NormalLanes<1> {
    NormalLanes::new(seed, run as u64)
}

#[inline]
fn normal(rng: &mut NormalLanes<1>) -> f64 {
    rng.next_normal()[0]
}

/// Per-epoch sums: [Σδn², Σδe², ΣNEES, ΣNIS, Σσ_n², Σσ_e²].
type Sums = Vec<[f64; 6]>;

/// What one chunk of runs returns.
struct ChunkOut {
    acc: Sums,
    /// Each run's final horizontal error, m.
    finals: Vec<f64>,
    /// Each run's NIS sequence (emptied when a monitor reduces it to `mon`).
    nis: Vec<Vec<f64>>,
    /// Each run's monitor outcome (with a monitor).
    mon: Vec<RunOutcome>,
    /// Diagnostics of run 0's own covariance (data-dependent filters only).
    pd_run0: Option<Vec<PdDiagnostics>>,
    /// Failed updates in the chunk's runs (data-dependent filters only).
    failed: usize,
    /// Gate counts of the chunk's runs (gated runs only).
    gate: GateCounts,
    /// Per-epoch smoothed sums [Σδn², Σδe², ΣNEES] (smoothing only, else empty).
    acc_smoothed: Vec<[f64; 3]>,
}

impl ChunkOut {
    /// The chunk as exact words (module docs, sharding): runs, epochs, the sums, the
    /// smoothed sums, each run's final error and monitor outcome (or NIS sequence), the
    /// failed updates, the gate counts and run 0's diagnostics.
    fn encode(&self) -> Vec<u64> {
        let mut w = WordWriter::new();
        w.usize(self.finals.len());
        w.usize(self.acc.len());
        for a in &self.acc {
            w.f64s(a);
        }
        w.usize(self.acc_smoothed.len());
        for a in &self.acc_smoothed {
            w.f64s(a);
        }
        w.f64s(&self.finals);
        w.usize(self.mon.len());
        for m in &self.mon {
            w.opt(m.first_alarm);
            w.usize(m.alarms);
        }
        w.usize(self.nis.len());
        for n in &self.nis {
            w.usize(n.len());
            w.f64s(n);
        }
        w.usize(self.failed);
        let g = &self.gate;
        for v in [g.accepted, g.accepted_forced, g.rejected_chi2, g.rejected_non_finite, g.rejected_singular, g.rejected_filter_error] {
            w.u64(v);
        }
        match &self.pd_run0 {
            None => w.u64(0),
            Some(pd) => {
                w.u64(1);
                PdDiagnostics::encode_list(pd, &mut w);
            }
        }
        w.words
    }

    /// [`ChunkOut::encode`] read back; `epochs` bounds every length.
    fn decode(words: &[u64], epochs: usize) -> Result<ChunkOut, WordError> {
        let mut r = WordReader::new(words);
        let n = r.len("runs of the chunk", CHUNK)?;
        let k = r.len("epochs", epochs)?;
        let acc = (0..k).map(|_| r.f64s(6, "epoch sums").map(|v| [v[0], v[1], v[2], v[3], v[4], v[5]])).collect::<Result<_, _>>()?;
        let ks = r.len("smoothed epochs", epochs)?;
        let acc_smoothed = (0..ks).map(|_| r.f64s(3, "smoothed sums").map(|v| [v[0], v[1], v[2]])).collect::<Result<_, _>>()?;
        let finals = r.f64s(n, "final errors")?;
        let nm = r.len("monitor outcomes", CHUNK)?;
        let mon = (0..nm)
            .map(|_| Ok(RunOutcome { first_alarm: r.opt("first alarm")?, alarms: r.len("alarms", epochs)? }))
            .collect::<Result<_, WordError>>()?;
        let nn = r.len("NIS sequences", CHUNK)?;
        let nis = (0..nn)
            .map(|_| {
                let len = r.len("NIS sequence length", epochs)?;
                r.f64s(len, "NIS")
            })
            .collect::<Result<_, _>>()?;
        let failed = r.len("failed updates", usize::MAX)?;
        let g: [u64; 6] = r.counts("gate counts")?;
        let gate = GateCounts {
            accepted: g[0],
            accepted_forced: g[1],
            rejected_chi2: g[2],
            rejected_non_finite: g[3],
            rejected_singular: g[4],
            rejected_filter_error: g[5],
        };
        let pd_run0 = match r.len("run-0 diagnostics flag", 1)? {
            0 => None,
            _ => Some(PdDiagnostics::decode_list(&mut r, epochs, N)?),
        };
        r.finish()?;
        Ok(ChunkOut { acc, finals, nis, mon, pd_run0, failed, gate, acc_smoothed })
    }
}

/// Chunks of a Monte Carlo of `runs` runs (each of at most 8 runs).
pub fn chunks(runs: usize) -> usize {
    runs.div_ceil(CHUNK)
}

/// The truth's draws of one run, in a fixed order: X₀ (one normal per state), then per epoch
/// the process noise (the non-zero diagonal entries, or all N for a full Q) and the M
/// measurement noises. Both Monte Carlo paths use it, so they see the same numbers.
struct Truth<'a, T: Real> {
    rng: NormalLanes<1>,
    prep: &'a Prepared<T>,
}

impl<'a, T: Real> Truth<'a, T> {
    fn new(seed: u64, run: usize, prep: &'a Prepared<T>) -> (Self, StateVector) {
        let mut rng = run_rng(seed, run);
        let x0 = StateVector::from_fn(|i, _| prep.p0_true_sqrt[i] * normal(&mut rng));
        (Truth { rng, prep }, x0)
    }

    /// Advance the truth `x` through epoch `e` and return the DVL measurement and the
    /// position fix of the epoch, if it has one.
    #[inline]
    fn step(&mut self, ep: &Epoch<T>, x: &mut StateVector) -> (SVector<f64, M>, Option<SVector<f64, M>>) {
        let e = ep.dense.as_deref().expect("a run that runs its filter keeps the dense matrices");
        *x = e.phi * *x;
        match &e.q_sqrt {
            None => {
                for i in 0..N {
                    if e.q_sqrt_diag[i] != 0.0 {
                        x[i] += e.q_sqrt_diag[i] * normal(&mut self.rng);
                    }
                }
            }
            Some(l) => {
                let w = StateVector::from_fn(|_, _| normal(&mut self.rng));
                *x += l * w;
            }
        }
        let r = &self.prep.r_true_sqrt;
        let z = e.h * *x + SVector::<f64, M>::from_fn(|i, _| r[i] * normal(&mut self.rng));
        let zf = ep.fix.as_ref().map(|f| {
            SVector::<f64, M>::new(x[idx::LAT], x[idx::LON])
                + SVector::<f64, M>::from_fn(|i, _| f.r_true_sqrt[i] * normal(&mut self.rng))
        });
        (z, zf)
    }
}

/// Add one run's epoch-k outcome to the sums; `pos` is the (δL, δλ) estimation error, rad.
#[inline(always)]
fn accumulate(a: &mut [f64; 6], e: &Epoch<impl Real>, pos: (f64, f64), p_pos_inv: Option<Matrix2<f64>>, nis: f64) {
    let (dn, de) = (pos.0 * e.m_per_lat, pos.1 * e.m_per_lon);
    a[0] += dn * dn;
    a[1] += de * de;
    a[2] += match p_pos_inv {
        Some(pi) => {
            let ep = nalgebra::Vector2::new(pos.0, pos.1);
            (ep.transpose() * pi * ep)[0]
        }
        None => f64::NAN,
    };
    a[3] += nis;
}

/// Horizontal position error of `err` at epoch `e`, m.
fn horizontal_error(e: &Epoch<impl Real>, err: &StateVector) -> f64 {
    (err[idx::LAT] * e.m_per_lat).hypot(err[idx::LON] * e.m_per_lon)
}

/// The non-zeros of an R×C matrix row by row, each (column, value), rows in increasing order
/// and columns in increasing order within a row; `len[i]` is row i's count. Every column is
/// below C (built only by [`Rows::of`]), which [`Rows::mul`] relies on.
struct Rows<T, const R: usize, const C: usize> {
    len: [u8; R],
    entries: Box<[(u32, T)]>,
}

impl<T: Real, const R: usize, const C: usize> Rows<T, R, C> {
    fn of(a: &SMatrix<T, R, C>) -> Self {
        let mut len = [0u8; R];
        let mut entries = Vec::with_capacity((0..R).map(|i| (0..C).filter(|&j| a[(i, j)] != T::zero()).count()).sum());
        for (i, n) in len.iter_mut().enumerate() {
            for j in 0..C {
                if a[(i, j)] != T::zero() {
                    entries.push((j as u32, a[(i, j)]));
                    *n += 1;
                }
            }
        }
        Rows { len, entries: entries.into_boxed_slice() }
    }

    /// An empty matrix (no non-zeros).
    fn none() -> Self {
        Rows { len: [0; R], entries: Box::new([]) }
    }

    /// y = A x for L right-hand sides stored lane-wise (x[j][b] is state j of lane b), so the
    /// inner loop runs over contiguous lanes and vectorises. Row i's sum is kept in registers,
    /// 0 + a_{ij₁} x_{j₁} + a_{ij₂} x_{j₂} + … in column order, and stored once: the additions
    /// and the order of a dense product that skips the exact zeros of A (a row without
    /// non-zeros gives +0). A sum from +0 is never −0, so storing it equals adding it into a
    /// zeroed y. Each lane's arithmetic is the same whatever L, so a run's numbers do not
    /// depend on how many lanes walk together.
    #[inline(always)]
    fn mul<const L: usize>(&self, x: &[[T; L]; C], y: &mut [[T; L]; R]) {
        let mut k = 0;
        for (yi, &n) in y.iter_mut().zip(&self.len) {
            let mut acc = [T::zero(); L];
            for &(j, v) in &self.entries[k..k + n as usize] {
                debug_assert!((j as usize) < C);
                // SAFETY: every column of `entries` is below C (`Rows::of`).
                let xj = unsafe { x.get_unchecked(j as usize) };
                for (ab, xb) in acc.iter_mut().zip(xj) {
                    *ab += v * *xb;
                }
            }
            k += n as usize;
            *yi = acc;
        }
    }
}

/// The shared-gain matrices of one epoch in sparse form, as the kernel of the filter's
/// precision uses them (the f64 error recursion reads `phi`, `h`, `gain64`, `fix_gain64`; the
/// two propagations in T also `phi_t`, `h_t`, `gain`, `fix_gain`, which are empty otherwise).
struct SparseEpoch<T: Real> {
    phi: Rows<f64, N, N>,
    h: Rows<f64, M, N>,
    gain64: Rows<f64, N, M>,
    /// The fix gain of a fix epoch (empty otherwise).
    fix_gain64: Rows<f64, N, M>,
    phi_t: Rows<T, N, N>,
    h_t: Rows<T, M, N>,
    gain: Rows<T, N, M>,
    fix_gain: Rows<T, N, M>,
    /// Truth's process-noise square root (diagonal: σ_i at (i, i) for the noisy states; full:
    /// all entries).
    q_sqrt: Rows<f64, N, N>,
    /// States with non-zero diagonal process noise, in index order (the draw order).
    noisy: Vec<usize>,
}

impl<T: Real> SparseEpoch<T> {
    /// The model's matrices of an epoch; the gains are set by [`SparseEpoch::with_gains`].
    fn model(e: &Dense<T>) -> Self {
        let two = T::EPSILON.as_f64() != f64::EPSILON;
        SparseEpoch {
            phi: Rows::of(&e.phi),
            h: Rows::of(&e.h),
            gain64: Rows::none(),
            fix_gain64: Rows::none(),
            phi_t: if two { Rows::of(&e.phi_t) } else { Rows::none() },
            h_t: if two { Rows::of(&e.h_t) } else { Rows::none() },
            gain: Rows::none(),
            fix_gain: Rows::none(),
            noisy: (0..N).filter(|&i| e.q_sqrt_diag[i] != 0.0).collect(),
            q_sqrt: match &e.q_sqrt {
                None => Rows::of(&StateMatrix::from_diagonal(&e.q_sqrt_diag)),
                Some(l) => Rows::of(l),
            },
        }
    }

    /// The epoch's DVL gain and, at a fix epoch, its fix gain.
    fn with_gains(mut self, gain: &SMatrix<T, N, M>, fix: Option<&FixEpoch<T>>) -> Self {
        let two = T::EPSILON.as_f64() != f64::EPSILON;
        self.gain64 = Rows::of(&widen(gain));
        self.fix_gain64 = fix.map_or_else(Rows::none, |f| Rows::of(&widen(&f.gain)));
        if two {
            self.gain = Rows::of(gain);
            self.fix_gain = fix.map_or_else(Rows::none, |f| Rows::of(&f.gain));
        }
        self
    }
}

/// R×L lane arrays: `x[i][b]` is state i of lane b.
type Lanes<T, const R: usize, const L: usize> = [[T; L]; R];

/// The random draws of a chunk's runs, one stream per lane, in the order of [`Truth`]: lane b
/// is run `runs.start + b`'s stream, every draw is made for all L lanes at once (the lanes
/// past the chunk's last run draw too, from the streams of the next runs' numbers, and are
/// never read). The buffers are the kernel's, reused every epoch.
struct LaneNoise<const L: usize> {
    gen: NormalLanes<L>,
    /// The standard deviates driving Q_k's square root (rows of quiet states stay 0 and are
    /// never read by the diagonal square root).
    w: Lanes<f64, N, L>,
    /// W = Q_k^{1/2} w.
    lw: Lanes<f64, N, L>,
    /// V and V_f.
    v: Lanes<f64, M, L>,
    vf: Lanes<f64, M, L>,
}

impl<const L: usize> LaneNoise<L> {
    fn new(seed: u64, runs: &std::ops::Range<usize>) -> Box<Self> {
        Box::new(LaneNoise {
            gen: NormalLanes::new(seed, runs.start as u64),
            w: [[0.0; L]; N],
            lw: [[0.0; L]; N],
            v: [[0.0; L]; M],
            vf: [[0.0; L]; M],
        })
    }

    /// X₀ (or E₀, since X̂₀ = 0) of every lane.
    #[inline(always)]
    fn initial<T: Real>(&mut self, prep: &Prepared<T>, x: &mut Lanes<f64, N, L>) {
        for (i, xi) in x.iter_mut().enumerate() {
            let z = self.gen.next_normal();
            for b in 0..L {
                xi[b] = prep.p0_true_sqrt[i] * z[b];
            }
        }
    }

    /// The truth's process noise W (already multiplied by Q_k's square root) into `lw`, DVL
    /// noise V into `v` and, at a fix epoch, the fix noise V_f into `vf`.
    #[inline(always)]
    fn epoch<T: Real>(&mut self, prep: &Prepared<T>, e: &Epoch<T>, sp: &SparseEpoch<T>) {
        let g = &mut self.gen;
        if e.full_q {
            for wi in self.w.iter_mut() {
                *wi = g.next_normal();
            }
        } else {
            for &i in &sp.noisy {
                self.w[i] = g.next_normal();
            }
        }
        for (i, vi) in self.v.iter_mut().enumerate() {
            let z = g.next_normal();
            for b in 0..L {
                vi[b] = prep.r_true_sqrt[i] * z[b];
            }
        }
        if let Some(f) = &e.fix {
            for (i, vi) in self.vf.iter_mut().enumerate() {
                let z = g.next_normal();
                for b in 0..L {
                    vi[b] = f.r_true_sqrt[i] * z[b];
                }
            }
        }
        sp.q_sqrt.mul(&self.w, &mut self.lw);
    }
}

/// Buffers of folded chunks handed back to the shared-gain kernel (per-epoch sums, NIS
/// sequences), so that the next chunks reuse them instead of allocating, and faulting in, fresh
/// memory: at most one window of chunks' buffers.
#[derive(Default)]
struct Spare {
    acc: std::sync::Mutex<Vec<Sums>>,
    nis: std::sync::Mutex<Vec<Vec<Vec<f64>>>>,
}

impl Spare {
    /// Zeroed sums of `k_epochs` epochs.
    fn acc(&self, k_epochs: usize) -> Sums {
        let old = self.acc.lock().map(|mut v| v.pop()).unwrap_or(None);
        match old {
            Some(mut a) => {
                a.clear();
                a.resize(k_epochs, [0.0; 6]);
                a
            }
            None => vec![[0.0f64; 6]; k_epochs],
        }
    }

    /// `runs` empty NIS sequences with room for `k_epochs` epochs.
    fn nis(&self, runs: usize, k_epochs: usize) -> Vec<Vec<f64>> {
        let mut v = self.nis.lock().map(|mut v| v.pop()).unwrap_or(None).unwrap_or_default();
        v.truncate(runs);
        v.iter_mut().for_each(Vec::clear);
        v.resize_with(runs, || Vec::with_capacity(k_epochs));
        v
    }

    fn give_acc(&self, a: Sums) {
        if let Ok(mut v) = self.acc.lock() {
            v.push(a);
        }
    }

    fn give_nis(&self, n: Vec<Vec<f64>>) {
        if let Ok(mut v) = self.nis.lock() {
            v.push(n);
        }
    }
}

/// The output of the chunk of `runs`, sums zeroed and NIS sequences empty.
fn chunk_out<T: Real>(prep: &Prepared<T>, runs: &std::ops::Range<usize>, spare: &Spare) -> ChunkOut {
    let k_epochs = prep.epochs.len();
    ChunkOut {
        acc: spare.acc(k_epochs),
        finals: Vec::with_capacity(runs.len()),
        nis: spare.nis(runs.len(), k_epochs),
        mon: Vec::new(),
        pd_run0: None,
        failed: 0,
        gate: GateCounts::default(),
        acc_smoothed: Vec::new(),
    }
}

/// Sums of epoch k over the chunk's active lanes (in lane order), from each lane's innovation
/// ν and estimation error `err(b)`; pushes each lane's NIS onto its run's sequence.
#[inline(always)]
fn record_epoch<T: Real, const L: usize>(
    out: &mut ChunkOut,
    k: usize,
    e: &Epoch<T>,
    nu: &Lanes<f64, M, L>,
    err: impl Fn(usize) -> (f64, f64),
) {
    let a = &mut out.acc[k];
    for (b, nis_run) in out.nis.iter_mut().enumerate() {
        let nu64 = nalgebra::Vector2::new(nu[0][b], nu[1][b]);
        let nis = (nu64.transpose() * e.s_inv * nu64)[0];
        nis_run.push(nis);
        accumulate(a, e, err(b), e.p_pos_inv, nis);
    }
}

/// Each active lane's final horizontal error.
fn final_errors<T: Real>(prep: &Prepared<T>, out: &mut ChunkOut, err: impl Fn(usize) -> StateVector) {
    for b in 0..out.nis.len() {
        out.finals.push(prep.epochs.last().map_or(f64::NAN, |e| horizontal_error(e, &err(b))));
    }
}

/// The lane arrays of the two-propagation kernel, reused every epoch.
struct TwoState<T: Real, const L: usize> {
    x: Lanes<f64, N, L>,
    xh: Lanes<T, N, L>,
    xp: Lanes<T, N, L>,
    hx: Lanes<f64, M, L>,
    hxh: Lanes<T, M, L>,
    nu: Lanes<T, M, L>,
    nu64: Lanes<f64, M, L>,
    knu: Lanes<T, N, L>,
}

/// A chunk of runs of a filter whose gain is shared: X̂ = Φ X̂ + K (Z − H Φ X̂) with the
/// covariance run's K. The chunk's runs are propagated together as the lanes of N×L arrays
/// (L = CHUNK) with sparse products ([`Rows::mul`]) into buffers reused every epoch; each lane
/// draws from its own run's stream in the same order as [`Truth`], so the numbers are those of
/// the run-by-run path. The truth runs in f64, the estimate in the filter's precision T.
#[inline(always)]
fn shared_gain_chunk<T: Real, const L: usize>(
    seed: u64,
    runs: std::ops::Range<usize>,
    prep: &Prepared<T>,
    sparse: &[SparseEpoch<T>],
    spare: &Spare,
) -> ChunkOut {
    let mut out = chunk_out(prep, &runs, spare);
    let mut noise = LaneNoise::<L>::new(seed, &runs);
    let z64 = [[0.0f64; L]; N];
    let zt = [[T::zero(); L]; N];
    let mut s = Box::new(TwoState {
        x: z64,
        xh: zt,
        xp: zt,
        hx: [[0.0; L]; M],
        hxh: [[T::zero(); L]; M],
        nu: [[T::zero(); L]; M],
        nu64: [[0.0; L]; M],
        knu: zt,
    });
    let mut xn = Box::new(z64);
    noise.initial(prep, &mut s.x);
    for (k, (e, sp)) in prep.epochs.iter().zip(sparse).enumerate() {
        let s = &mut *s;
        // Truth: X = Φ X + W, Z = H X + V.
        noise.epoch(prep, e, sp);
        sp.phi.mul(&s.x, &mut xn);
        for i in 0..N {
            for b in 0..L {
                s.x[i][b] = xn[i][b] + noise.lw[i][b];
            }
        }
        sp.h.mul(&s.x, &mut s.hx);
        // Estimate: X̂ = Φ X̂, ν = Z − H X̂, X̂ += K ν.
        sp.phi_t.mul(&s.xh, &mut s.xp);
        sp.h_t.mul(&s.xp, &mut s.hxh);
        for i in 0..M {
            for b in 0..L {
                s.nu[i][b] = T::from_f(s.hx[i][b] + noise.v[i][b]) - s.hxh[i][b];
            }
        }
        sp.gain.mul(&s.nu, &mut s.knu);
        for i in 0..N {
            for b in 0..L {
                s.xh[i][b] = s.xp[i][b] + s.knu[i][b];
            }
        }
        if e.fix.is_some() {
            // ν_f = Z_f − H_f X̂, Z_f = H_f X + V_f; X̂ += K_f ν_f.
            let mut nuf = [[T::zero(); L]; M];
            for (i, st) in [idx::LAT, idx::LON].into_iter().enumerate() {
                for b in 0..L {
                    nuf[i][b] = T::from_f(s.x[st][b] + noise.vf[i][b]) - s.xh[st][b];
                }
            }
            sp.fix_gain.mul(&nuf, &mut s.knu);
            for i in 0..N {
                for b in 0..L {
                    s.xh[i][b] += s.knu[i][b];
                }
            }
        }
        for i in 0..M {
            for b in 0..L {
                s.nu64[i][b] = s.nu[i][b].as_f64();
            }
        }
        let (x, xh) = (&s.x, &s.xh);
        record_epoch(&mut out, k, e, &s.nu64, |b| {
            (x[idx::LAT][b] - xh[idx::LAT][b].as_f64(), x[idx::LON][b] - xh[idx::LON][b].as_f64())
        });
    }
    let (x, xh) = (&s.x, &s.xh);
    final_errors(prep, &mut out, |b| StateVector::from_fn(|i, _| x[i][b] - xh[i][b].as_f64()));
    out
}

/// The lane arrays of the error-recursion kernel, reused every epoch.
struct ErrorState<const L: usize> {
    e: Lanes<f64, N, L>,
    e_pred: Lanes<f64, N, L>,
    nu: Lanes<f64, M, L>,
    knu: Lanes<f64, N, L>,
}

/// The shared-gain kernel of an f64 filter: truth and filter share Φ and H exactly, so the
/// estimation error E = X − X̂ obeys its own recursion
///   E⁻ = Φ E + W,   ν = Z − H X̂⁻ = H E⁻ + V,   E = E⁻ − K ν,
/// one sparse product with Φ per epoch instead of two. The draws are those of [`Truth`]; the
/// results equal the two-propagation kernel's up to rounding (tested against full filters).
/// Lanes as in [`shared_gain_chunk`]; smoothing keeps every epoch's E and E⁻ of the lanes.
#[inline(always)]
fn shared_gain_error_chunk<T: Real, const L: usize>(
    seed: u64,
    runs: std::ops::Range<usize>,
    prep: &Prepared<T>,
    sparse: &[SparseEpoch<T>],
    spare: &Spare,
) -> ChunkOut {
    let mut out = chunk_out(prep, &runs, spare);
    let mut noise = LaneNoise::<L>::new(seed, &runs);
    let z = [[0.0f64; L]; N];
    let mut s = Box::new(ErrorState { e: z, e_pred: z, nu: [[0.0; L]; M], knu: z });
    noise.initial(prep, &mut s.e);
    // With smoothing: every epoch's E (posterior) and E⁻ (prior) of the chunk's lanes.
    let keep = if prep.smoother.is_some() { prep.epochs.len() } else { 0 };
    let (mut e_post, mut e_prior) = (Vec::with_capacity(keep), Vec::with_capacity(keep));
    for (k, (ep, sp)) in prep.epochs.iter().zip(sparse).enumerate() {
        let s = &mut *s;
        noise.epoch(prep, ep, sp);
        sp.phi.mul(&s.e, &mut s.e_pred);
        for i in 0..N {
            for b in 0..L {
                s.e_pred[i][b] += noise.lw[i][b];
            }
        }
        sp.h.mul(&s.e_pred, &mut s.nu);
        for i in 0..M {
            for b in 0..L {
                s.nu[i][b] += noise.v[i][b];
            }
        }
        sp.gain64.mul(&s.nu, &mut s.knu);
        for i in 0..N {
            for b in 0..L {
                s.e[i][b] = s.e_pred[i][b] - s.knu[i][b];
            }
        }
        if ep.fix.is_some() {
            // ν_f = H_f E + V_f; E −= K_f ν_f.
            let mut nuf = [[0.0f64; L]; M];
            for (i, st) in [idx::LAT, idx::LON].into_iter().enumerate() {
                for b in 0..L {
                    nuf[i][b] = s.e[st][b] + noise.vf[i][b];
                }
            }
            sp.fix_gain64.mul(&nuf, &mut s.knu);
            for i in 0..N {
                for b in 0..L {
                    s.e[i][b] -= s.knu[i][b];
                }
            }
        }
        let e = &s.e;
        record_epoch(&mut out, k, ep, &s.nu, |b| (e[idx::LAT][b], e[idx::LON][b]));
        if keep > 0 {
            e_prior.push(s.e_pred);
            e_post.push(s.e);
        }
    }
    let e = &s.e;
    final_errors(prep, &mut out, |b| StateVector::from_fn(|i, _| e[i][b]));
    if let Some(sm) = &prep.smoother {
        let active = out.finals.len();
        out.acc_smoothed = smoothed_sums(prep, sm, &e_post, &e_prior, active);
    }
    out
}

/// The backward pass of a chunk's runs (module docs): Eˢ_k = E_k + C_k (Eˢ_{k+1} − E⁻_{k+1}),
/// summed per epoch over the active lanes as [Σδn², Σδe², ΣNEES].
fn smoothed_sums<T: Real, const L: usize>(
    prep: &Prepared<T>,
    sm: &SmootherPrep,
    e_post: &[Lanes<f64, N, L>],
    e_prior: &[Lanes<f64, N, L>],
    active: usize,
) -> Vec<[f64; 3]> {
    let k_epochs = e_post.len();
    let mut acc = vec![[0.0f64; 3]; k_epochs];
    let Some(&last) = e_post.last() else { return acc };
    let mut es = last;
    for k in (0..k_epochs).rev() {
        if k + 1 < k_epochs {
            let c = &sm.gains[k];
            let mut d = [[0.0f64; L]; N];
            for j in 0..N {
                for b in 0..L {
                    d[j][b] = es[j][b] - e_prior[k + 1][j][b];
                }
            }
            es = e_post[k];
            for i in 0..N {
                for j in 0..N {
                    let cij = c[(i, j)];
                    if cij != 0.0 {
                        for b in 0..L {
                            es[i][b] += cij * d[j][b];
                        }
                    }
                }
            }
        }
        let e = &prep.epochs[k];
        for b in 0..active {
            let pos = (es[idx::LAT][b], es[idx::LON][b]);
            let (dn, de) = (pos.0 * e.m_per_lat, pos.1 * e.m_per_lon);
            acc[k][0] += dn * dn;
            acc[k][1] += de * de;
            acc[k][2] += match sm.p_pos_inv[k] {
                Some(pi) => {
                    let v = nalgebra::Vector2::new(pos.0, pos.1);
                    (v.transpose() * pi * v)[0]
                }
                None => f64::NAN,
            };
        }
    }
    acc
}

/// The shared-gain kernel for the filter's precision, L lanes: the error recursion in f64, the
/// two propagations (truth in f64, estimate in T) otherwise.
#[inline(always)]
fn shared_gain_kernel<T: Real, const L: usize>(
    seed: u64,
    runs: std::ops::Range<usize>,
    prep: &Prepared<T>,
    sparse: &[SparseEpoch<T>],
    spare: &Spare,
) -> ChunkOut {
    if T::EPSILON.as_f64() == f64::EPSILON {
        shared_gain_error_chunk::<T, L>(seed, runs, prep, sparse, spare)
    } else {
        shared_gain_chunk::<T, L>(seed, runs, prep, sparse, spare)
    }
}

/// [`shared_gain_kernel`], compiled for AVX2 where the processor has it (checked at run time).
/// The kernel's lane loops then run 4 f64 (8 f32) wide. No FMA contraction is enabled, so every
/// operation rounds as in the baseline build and the results are bit-identical on any x86-64.
fn shared_gain_lanes<T: Real, const L: usize>(
    seed: u64,
    runs: std::ops::Range<usize>,
    prep: &Prepared<T>,
    sparse: &[SparseEpoch<T>],
    spare: &Spare,
) -> ChunkOut {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn avx2<T: Real, const L: usize>(
            seed: u64,
            runs: std::ops::Range<usize>,
            prep: &Prepared<T>,
            sparse: &[SparseEpoch<T>],
            spare: &Spare,
        ) -> ChunkOut {
            shared_gain_kernel::<T, L>(seed, runs, prep, sparse, spare)
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor supports AVX2, checked just above.
            return unsafe { avx2::<T, L>(seed, runs, prep, sparse, spare) };
        }
    }
    shared_gain_kernel::<T, L>(seed, runs, prep, sparse, spare)
}

/// Runs of a data-dependent (adaptive) filter: every run runs the filter itself.
fn full_filter_chunk<T: Real>(
    seed: u64,
    runs: std::ops::Range<usize>,
    prep: &Prepared<T>,
    gate: Option<&Gate>,
) -> ChunkOut {
    let k_epochs = prep.epochs.len();
    let mut out = ChunkOut {
        acc: vec![[0.0f64; 6]; k_epochs],
        finals: Vec::with_capacity(runs.len()),
        nis: Vec::with_capacity(runs.len()),
        mon: Vec::new(),
        pd_run0: None,
        failed: 0,
        gate: GateCounts::default(),
        acc_smoothed: Vec::new(),
    };
    for run in runs {
        let mut run_gate = gate.cloned();
        let (mut truth, mut x) = Truth::new(seed, run, prep);
        let mut f = prep.template.boxed_clone();
        let mut err = StateVector::zeros();
        let mut nis_run = Vec::with_capacity(k_epochs);
        let mut pd_this = (run == 0).then(|| Vec::with_capacity(k_epochs));
        for (k, e) in prep.epochs.iter().enumerate() {
            let (z, zf) = truth.step(e, &mut x);
            let d = e.dense.as_deref().expect("a run that runs its filter keeps the dense matrices");
            f.predict(&d.phi_t, &d.q_t);
            let z_t = cast(&z);
            let nis = match &mut run_gate {
                None => f.update(&z_t, &d.h_t, &prep.r_t).map(|i| i.nis.as_f64()).unwrap_or_else(|_| {
                    out.failed += 1;
                    f64::NAN
                }),
                Some(g) => match g.update(f.as_mut(), &z_t, &d.h_t, &prep.r_t) {
                    GateOutcome::Accepted(i) | GateOutcome::Forced(i) => i.nis.as_f64(),
                    GateOutcome::Rejected { reason, nis } => {
                        out.failed += usize::from(reason == RejectReason::FilterError);
                        nis
                    }
                },
            };
            if let (Some(fe), Some(zf)) = (&e.fix, zf) {
                out.failed += usize::from(f.update(&cast(&zf), &fe.h_t, &fe.r_t).is_err());
            }
            nis_run.push(nis);
            let p_own = f.covariance();
            if let Some(v) = &mut pd_this {
                v.push(PdDiagnostics::of(&p_own));
            }
            let pf = widen(&p_own);
            let pp = Matrix2::new(pf[(0, 0)], pf[(0, 1)], pf[(1, 0)], pf[(1, 1)]);
            let a = &mut out.acc[k];
            err = x - widen(&f.state());
            accumulate(a, e, (err[idx::LAT], err[idx::LON]), pp.cholesky().map(|c| c.inverse()), nis);
            a[4] += pf[(0, 0)] * e.m_per_lat * e.m_per_lat;
            a[5] += pf[(1, 1)] * e.m_per_lon * e.m_per_lon;
        }
        out.finals.push(prep.epochs.last().map_or(f64::NAN, |e| horizontal_error(e, &err)));
        out.nis.push(nis_run);
        if let Some(g) = &run_gate {
            out.gate.add(&g.counts);
        }
        if pd_this.is_some() {
            out.pd_run0 = pd_this;
        }
    }
    out
}

/// Run the covariance analysis and the Monte Carlo. `make` builds the filter from (X̂₀, P₀).
pub fn run<T: Real>(
    case: &LinearCase,
    make: &dyn Fn(SVector<T, N>, SMatrix<T, N, N>) -> Box<dyn KalmanFilter<T, N, M>>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<LinearResult, FilterError> {
    filter_only(run_inner(case, make, None, progress, false, &PostOptions::default(), None, &mut ChunkPlan::All))
}

/// With [`ChunkPlan::All`] and no monitor the only errors are the filter's.
fn filter_only(r: crate::error::Result<LinearResult>) -> Result<LinearResult, FilterError> {
    r.map_err(|e| match e {
        crate::error::Error::Filter(f) => f,
        // Only a sink or a source (sharding) or a monitor raise other errors.
        other => unreachable!("a single-process Monte Carlo without sink or source failed: {other}"),
    })
}

/// [`run`] with every Monte Carlo measurement passed through a copy of `gate` (one per run).
///
/// A gate makes the gain sequence data dependent (a rejected measurement skips its update), so
/// with a gate every run carries its own filter and the shared-gain path is not used; the
/// positive-definiteness diagnostics are then those of run 0's own covariance, as for the
/// adaptive filters. The covariance run (z = 0, ν = 0) is never gated.
pub fn run_gated<T: Real>(
    case: &LinearCase,
    make: &dyn Fn(SVector<T, N>, SMatrix<T, N, N>) -> Box<dyn KalmanFilter<T, N, M>>,
    gate: Option<&Gate>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<LinearResult, FilterError> {
    filter_only(run_inner(case, make, gate, progress, false, &PostOptions::default(), None, &mut ChunkPlan::All))
}

/// [`run_gated`] with position fixes and the RTS smoother ([`PostOptions`], module docs).
///
/// Errors: a fix interval that is not a multiple of the filter step (naming `--fixes`);
/// smoothing with a filter whose gain depends on the data (adaptive filters, a gate) or in
/// f32 (naming `--smooth`); a failed smoother step.
pub fn run_post<T: Real>(
    case: &LinearCase,
    make: &dyn Fn(SVector<T, N>, SMatrix<T, N, N>) -> Box<dyn KalmanFilter<T, N, M>>,
    gate: Option<&Gate>,
    post: &PostOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> crate::error::Result<LinearResult> {
    run_planned(case, make, gate, post, None, &mut ChunkPlan::All, progress)
}

/// [`run_post`] with the consistency monitor applied in each chunk (the result has
/// [`LinearResult::monitor_runs`] and no NIS sequences) and the chunks computed, sharded or
/// merged as `plan` says (module docs). A shard's result folds only its own chunks. Errors:
/// those of [`run_post`], and a sink's or a source's.
pub fn run_planned<T: Real>(
    case: &LinearCase,
    make: &dyn Fn(SVector<T, N>, SMatrix<T, N, N>) -> Box<dyn KalmanFilter<T, N, M>>,
    gate: Option<&Gate>,
    post: &PostOptions,
    monitor: Option<&Monitor>,
    plan: &mut ChunkPlan,
    progress: &(dyn Fn(u64) + Sync),
) -> crate::error::Result<LinearResult> {
    if let Some(f) = &post.fixes {
        f.period_epochs(case.model.step, "--fixes")?;
    }
    if post.smooth {
        let shared = gate.is_none() && make(SVector::zeros(), SMatrix::identity()).gain_is_data_independent();
        if !shared || T::EPSILON.as_f64() != f64::EPSILON {
            return Err(crate::error::Error::invalid(
                "--smooth",
                "--smooth needs a gain shared by every run: f64 precision, a non-adaptive filter (conventional, joseph, ud, sqrt) and no --gate-probability",
            ));
        }
    }
    run_inner(case, make, gate, progress, false, post, monitor, plan)
}

/// As [`run`]; `force_full = Some(true)` runs every filter in full even when its gain could be
/// shared (the test that the shared-gain kernel is exact uses it).
pub fn run_with<T: Real>(
    case: &LinearCase,
    make: &dyn Fn(SVector<T, N>, SMatrix<T, N, N>) -> Box<dyn KalmanFilter<T, N, M>>,
    progress: &(dyn Fn(u64) + Sync),
    force_full: Option<bool>,
) -> Result<LinearResult, FilterError> {
    filter_only(run_inner(case, make, None, progress, force_full.unwrap_or(false), &PostOptions::default(), None, &mut ChunkPlan::All))
}

#[allow(clippy::too_many_arguments)]
fn run_inner<T: Real>(
    case: &LinearCase,
    make: &dyn Fn(SVector<T, N>, SMatrix<T, N, N>) -> Box<dyn KalmanFilter<T, N, M>>,
    gate: Option<&Gate>,
    progress: &(dyn Fn(u64) + Sync),
    force_full: bool,
    post: &PostOptions,
    monitor: Option<&Monitor>,
    plan: &mut ChunkPlan,
) -> crate::error::Result<LinearResult> {
    let clock = std::time::Instant::now();
    let fix_period = post.fixes.and_then(|f| f.period_epochs(case.model.step, "--fixes").ok());
    let computes_chunks = !matches!(plan, ChunkPlan::Merged { .. });
    let prep = covariance_run(case, make, post, fix_period, !force_full && gate.is_none(), computes_chunks)?;
    let covariance_seconds = clock.elapsed().as_secs_f64();
    let shared_gain = prep.shared;
    let k_epochs = prep.epochs.len();
    let n_chunks = chunks(case.runs);
    // The shared-gain kernel reuses the buffers of folded chunks (none are computed in a merge).
    let reuse = shared_gain && computes_chunks;
    let spare = Spare::default();
    let compute = |c: usize| {
        let runs = c * CHUNK..((c + 1) * CHUNK).min(case.runs);
        let n = runs.len() as u64;
        let mut out = if shared_gain {
            shared_gain_lanes::<T, CHUNK>(case.seed, runs, &prep, &prep.sparse, &spare)
        } else {
            full_filter_chunk(case.seed, runs, &prep, gate)
        };
        if let Some(m) = monitor {
            out.mon = out.nis.iter().map(|r| m.outcome(r)).collect();
            let nis = std::mem::take(&mut out.nis);
            if reuse {
                spare.give_nis(nis);
            }
        }
        progress(n);
        Ok(out)
    };
    let range = plan.range(n_chunks);
    let runs_here = (range.start * CHUNK).min(case.runs)..(range.end * CHUNK).min(case.runs);

    // Streaming, fixed-order reduction: chunk 0, 1, 2, … whatever thread computed them, a
    // window of chunks at a time (module docs).
    let mut total = vec![[0.0f64; 6]; k_epochs];
    let mut final_errors_m = Vec::with_capacity(runs_here.len());
    let mut nis_runs = Vec::with_capacity(if monitor.is_some() { 0 } else { runs_here.len() });
    let mut monitor_runs = Vec::with_capacity(if monitor.is_some() { runs_here.len() } else { 0 });
    let mut pd = prep.pd.clone();
    let mut failed = if shared_gain { prep.failed } else { 0 };
    let mut gate_counts = GateCounts::default();
    let mut total_s = vec![[0.0f64; 3]; if prep.smoother.is_some() { k_epochs } else { 0 }];
    let decode = |c: usize, words: &[u64]| {
        let out = ChunkOut::decode(words, k_epochs).map_err(|e| crate::error::Error::invalid("shard", format!("chunk {c} of the Monte Carlo: {e}")))?;
        let want = ((c + 1) * CHUNK).min(case.runs) - c * CHUNK;
        if out.finals.len() != want || out.acc.len() != k_epochs || (monitor.is_some() && out.mon.len() != want) {
            return Err(crate::error::Error::invalid(
                "shard",
                format!("chunk {c} of the Monte Carlo holds {} runs and {} epochs, the study has {want} and {k_epochs}", out.finals.len(), out.acc.len()),
            ));
        }
        progress(want as u64);
        Ok(out)
    };
    plan.fold(n_chunks, decode, compute, ChunkOut::encode, |out| {
        for (t, a) in total_s.iter_mut().zip(&out.acc_smoothed) {
            for j in 0..3 {
                t[j] += a[j];
            }
        }
        for (t, a) in total.iter_mut().zip(&out.acc) {
            for j in 0..6 {
                t[j] += a[j];
            }
        }
        if reuse {
            spare.give_acc(out.acc);
        }
        final_errors_m.extend_from_slice(&out.finals);
        nis_runs.extend(out.nis);
        monitor_runs.extend(out.mon);
        failed += out.failed;
        gate_counts.add(&out.gate);
        if let Some(p) = out.pd_run0 {
            pd = p;
        }
        Ok(())
    })?;
    let monte_carlo_seconds = clock.elapsed().as_secs_f64() - covariance_seconds;
    let n = runs_here.len().max(1) as f64;
    let rows = (0..k_epochs)
        .map(|k| {
            let a = &total[k];
            let (sigma_n, sigma_e) =
                if shared_gain { prep.sigmas[k] } else { ((a[4] / n).sqrt(), (a[5] / n).sqrt()) };
            EpochRow {
                t: (k + 1) as f64 * case.model.step,
                sigma_n,
                sigma_e,
                rms_n: (a[0] / n).sqrt(),
                rms_e: (a[1] / n).sqrt(),
                nees: a[2] / n,
                nis: a[3] / n,
                pd: pd[k],
            }
        })
        .collect();
    Ok(LinearResult {
        rows,
        final_errors_m,
        pd: PdSummary::of(&pd),
        failed_updates: failed,
        nis_runs,
        monitor_runs,
        runs: runs_here.len(),
        shared_gain,
        gate: gate.map(|_| gate_counts),
        covariance_seconds,
        monte_carlo_seconds,
        smoothed: prep.smoother.as_ref().map(|sm| {
            (0..k_epochs)
                .map(|k| SmoothedRow {
                    t: (k + 1) as f64 * case.model.step,
                    sigma_n: sm.sigmas[k].0,
                    sigma_e: sm.sigmas[k].1,
                    rms_n: (total_s[k][0] / n).sqrt(),
                    rms_e: (total_s[k][1] / n).sqrt(),
                    nees: total_s[k][2] / n,
                })
                .collect()
        }),
        fixes_per_run: prep.epochs.iter().filter(|e| e.fix.is_some()).count(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic stream of numbers in (−1, 1) (SplitMix64), for random test matrices.
    struct Mix(u64);
    impl Mix {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    /// A random R×C matrix with about `density` of its entries non-zero and some −0 entries.
    fn sparse_matrix<const R: usize, const C: usize>(mix: &mut Mix, density: f64) -> SMatrix<f64, R, C> {
        SMatrix::from_fn(|_, _| {
            let u = mix.next();
            let v = mix.next() * 10f64.powi((mix.next() * 6.0) as i32);
            if u.abs() < density {
                v
            } else if u > 0.9 {
                -0.0
            } else {
                0.0
            }
        })
    }

    /// Oracle: nalgebra's dense product of each lane's column, which sums every term (the zeros
    /// included) in increasing column order. `Rows::mul` must give the same numbers bit for bit
    /// (an exact zero may differ only in sign: a row of zeros is +0 here), whatever the sparsity.
    fn check<const R: usize, const C: usize>(mix: &mut Mix, density: f64) {
        let a = sparse_matrix::<R, C>(mix, density);
        let rows = Rows::of(&a);
        assert_eq!(rows.entries.len(), a.iter().filter(|v| **v != 0.0).count());
        let mut x = [[0.0f64; CHUNK]; C];
        for xj in x.iter_mut() {
            for v in xj.iter_mut() {
                *v = mix.next() * 1e3;
            }
        }
        let mut y = [[f64::NAN; CHUNK]; R];
        rows.mul(&x, &mut y);
        for b in 0..CHUNK {
            let xb = SVector::<f64, C>::from_fn(|j, _| x[j][b]);
            let dense = a * xb;
            for i in 0..R {
                let (got, want) = (y[i][b], dense[i]);
                assert!(got == want && (want == 0.0 || got.to_bits() == want.to_bits()), "row {i} lane {b}: {got:e} against {want:e}");
            }
        }
    }

    #[test]
    fn sparse_rows_product_equals_the_dense_product_bit_for_bit() {
        let mut mix = Mix(7);
        for k in 0..200 {
            let density = [0.0, 0.1, 0.4, 0.8, 1.0][k % 5];
            check::<N, N>(&mut mix, density);
            check::<M, N>(&mut mix, density);
            check::<N, M>(&mut mix, density);
        }
    }
}
