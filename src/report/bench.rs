//! `auvnav bench`: the hot kernels timed on this machine, each against its target and its
//! limit (docs/performance.md explains the counts).
//!
//! Each kernel runs in batches for about `seconds`; the figure is the fastest batch's time per
//! call (the least-disturbed one: on a shared machine the others include other processes).
//! - **peak**: nalgebra's dense 13×13 f64 product C = A B, 2·13³ = 4394 flops a call: this
//!   core's rate for the filter's kind of small dense kernel (GFLOP/s);
//! - **bandwidth**: a 64 MiB copy (2 × 64 MiB moved a call, GB/s);
//! - **predict**, **update**, **predict + update**: the conventional filter on the seed's
//!   13-state model at its 10 s step (diagonal Q_k, the DVL's 2×13 H, a state after 100
//!   epochs); flops counted from the non-zeros the structured products touch
//!   (crate::math::structured), the limit = flops / peak;
//! - **series Φ**: Φ = Σ (AT)ⁿ/n! of the same A (the Navigator's discretisation each epoch);
//! - **mechanization**: [`Strapdown::update`] on 100 Hz samples of the seed's straight run,
//!   on the sphere and on WGS-84 (M samples/s; two samples an update);
//! - **normal deviates**: [`crate::math::normal_lanes`] on 8 lanes, ns a deviate (limit: the
//!   generator's measured ns a word), and ChaCha8 + rand_distr's ziggurat (the generator the
//!   paper Monte Carlo used before), for comparison;
//! - **PD0 decode** (with a file): [`crate::formats::pd0::decode`] of the file repeated to at
//!   least 32 MiB in memory (MB/s; limit: one read of the bytes at the copy bandwidth), and
//!   the same followed by the `pd0` command's CSV rows written to a sink;
//! - with `whole`: `paper --runs 1000` and one `simulate` run of the seed's straight
//!   15 000 s at 100 Hz, each timed once, without writing outputs.
//!
//! Targets are issue 10's. A measured figure is reported as it is: the table says "met" or
//! "missed", it never rounds a miss into a pass.

use crate::earth::{SphericalEarth, Wgs84};
use crate::error::{Error, Result};
use crate::filters::{Conventional, KalmanFilter};
use crate::ins::error_model::{M, N};
use crate::ins::strapdown::Strapdown;
use crate::math::discretize::{transition_series, Discretisation};
use crate::math::structured::nonzeros;
use crate::paper::params::builtin;
use crate::paper::seed::{NoiseScale, SeedModel};
use crate::sim::closed_loop;
use crate::sim::scenario::Scenario;
use nalgebra::{SMatrix, SVector};
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The seed's straight-line scenario, compiled in so the command needs no file.
const SEED_SCENARIO: &str = include_str!("../../scenarios/seed-straight.toml");

/// What to run.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Wall time per kernel, s (0.05 to 60).
    pub seconds: f64,
    /// A PD0 file to time the decoder on (none: the PD0 row says "not measured").
    pub pd0: Option<PathBuf>,
    /// Also time the whole jobs of issue 10's table (`paper --runs 1000`, one `simulate`
    /// run), once each.
    pub whole: bool,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions { seconds: 1.0, pd0: None, whole: false }
    }
}

/// Which way a figure is better.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Better {
    /// A time: lower is better.
    Lower,
    /// A rate: higher is better.
    Higher,
}

/// One row of the table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchRow {
    /// Kernel name.
    pub kernel: String,
    /// Unit of `measured`, `target` and `limit` ("µs", "M samples/s", "MB/s", …).
    pub unit: &'static str,
    /// Measured figure (NaN when not measured).
    pub measured: f64,
    /// Issue 10's target, if it sets one.
    pub target: Option<f64>,
    /// The limit: the best figure this machine's peak (or bandwidth) allows for the work
    /// counted in the kernel, if counted.
    pub limit: Option<f64>,
    /// Which way is better.
    pub better: Better,
    /// How the limit is counted, or why the row is not measured.
    pub note: String,
}

impl BenchRow {
    /// Fraction of the limit reached (1 = at the limit).
    pub fn fraction(&self) -> Option<f64> {
        let l = self.limit?;
        Some(match self.better {
            Better::Lower => l / self.measured,
            Better::Higher => self.measured / l,
        })
    }

    /// Whether the target is met (None without a target or a measurement).
    pub fn meets_target(&self) -> Option<bool> {
        let t = self.target?;
        if !self.measured.is_finite() {
            return None;
        }
        Some(match self.better {
            Better::Lower => self.measured <= t,
            Better::Higher => self.measured >= t,
        })
    }
}

/// Seconds per call of `f`: the fastest of the batches run in about `seconds` of wall time
/// (batch size doubled until a batch lasts ≥ 1/500 of the budget, 2 ms for 1 s: short
/// batches, so that on a shared machine some run without being descheduled).
pub fn time_per_call<F: FnMut()>(seconds: f64, mut f: F) -> f64 {
    let mut n: u64 = 1;
    loop {
        let t0 = Instant::now();
        for _ in 0..n {
            f();
        }
        let dt = t0.elapsed().as_secs_f64();
        if dt >= seconds / 500.0 || n >= 1 << 40 {
            break;
        }
        n *= 2;
    }
    let start = Instant::now();
    let mut best = f64::INFINITY;
    while start.elapsed().as_secs_f64() < seconds || !best.is_finite() {
        let t0 = Instant::now();
        for _ in 0..n {
            f();
        }
        best = best.min(t0.elapsed().as_secs_f64() / n as f64);
    }
    best
}

/// Flops of one structured predict: x = Φ x (dense, 2N²), Φ P Φᵀ (two products, 2·nnz(Φ)·N
/// each) and + Q (N²).
pub fn predict_flops(nnz_phi: usize) -> f64 {
    (2 * N * N + 2 * 2 * nnz_phi * N + N * N) as f64
}

/// Flops of one structured conventional update with M = 2: ν (2MN), P Hᵀ (2·nnz(H)·N),
/// S (2M²N + M²), S⁻¹ and νᵀS⁻¹ν (≈ 20), K (2M²N), x (2MN), H P (2·nnz(H)·N), K (H P)
/// (2MN²), P − K (H P) (N²).
pub fn update_flops(nnz_h: usize) -> f64 {
    (2 * M * N + 2 * nnz_h * N + 2 * M * M * N + M * M + 20 + 2 * M * M * N + 2 * M * N + 2 * nnz_h * N + 2 * M * N * N + N * N)
        as f64
}

fn row(kernel: &str, unit: &'static str, measured: f64, target: Option<f64>, limit: Option<f64>, better: Better, note: String) -> BenchRow {
    BenchRow { kernel: kernel.to_string(), unit, measured, target, limit, better, note }
}

/// The normal-deviate rows: xoshiro256++ words and ziggurat deviates on 8 lanes
/// ([`crate::math::normal_lanes`]), ns each, and ChaCha8 + rand_distr's ziggurat, one stream
/// (the generator before it), for comparison.
fn normal_rows(secs: f64) -> Vec<BenchRow> {
    use crate::math::normal_lanes::NormalLanes;
    use rand::SeedableRng;
    use rand_distr::Distribution;
    const BATCH: usize = 1024;
    let mut g = NormalLanes::<8>::new(1, 0);
    let t_word = time_per_call(secs, || {
        let mut acc = [0u64; 8];
        for _ in 0..BATCH {
            let w = g.next_u64();
            for b in 0..8 {
                acc[b] ^= w[b];
            }
        }
        black_box(acc);
    }) / (8 * BATCH) as f64;
    let t_normal = time_per_call(secs, || {
        let mut acc = [0.0f64; 8];
        for _ in 0..BATCH {
            let z = g.next_normal();
            for b in 0..8 {
                acc[b] += z[b];
            }
        }
        black_box(acc);
    }) / (8 * BATCH) as f64;
    let mut c = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let t_chacha = time_per_call(secs, || {
        let mut acc = 0.0f64;
        for _ in 0..BATCH {
            let z: f64 = rand_distr::StandardNormal.sample(&mut c);
            acc += z;
        }
        black_box(acc);
    }) / BATCH as f64;
    vec![
        row("xoshiro256++ words, 8 lanes", "ns", t_word * 1e9, None, None, Better::Lower, "a 64-bit word a lane a step: the normals' limit".into()),
        row(
            "normal deviates, 8 lanes (paper's Monte Carlo)",
            "ns",
            t_normal * 1e9,
            None,
            Some(t_word * 1e9),
            Better::Lower,
            "ziggurat on xoshiro256++ words; limit: one word a deviate".into(),
        ),
        row("normal deviates, ChaCha8 + rand_distr (before)", "ns", t_chacha * 1e9, None, None, Better::Lower, "one stream, for comparison".into()),
    ]
}

/// Run every kernel and return the table's rows.
pub fn run(opt: &BenchOptions) -> Result<Vec<BenchRow>> {
    if !(opt.seconds.is_finite() && (0.05..=60.0).contains(&opt.seconds)) {
        return Err(Error::invalid("--seconds", format!("bench: --seconds {} is outside 0.05..60 s", opt.seconds)));
    }
    let secs = opt.seconds;
    let mut rows = Vec::new();

    // Peak of a small dense kernel.
    let a = SMatrix::<f64, 13, 13>::from_fn(|i, j| 1.0 + ((i * 13 + j) as f64).sin() * 1e-3);
    let b = SMatrix::<f64, 13, 13>::from_fn(|i, j| 1.0 - ((i + 7 * j) as f64).cos() * 1e-3);
    let t = time_per_call(secs, || {
        black_box(black_box(&a) * black_box(&b));
    });
    let peak = 2.0 * 13f64.powi(3) / t; // flop/s
    rows.push(row("peak: dense 13×13 f64 product", "GFLOP/s", peak * 1e-9, None, None, Better::Higher, "4394 flops a call".into()));

    // Memory bandwidth.
    let len = 8 << 20; // 8 Mi f64 = 64 MiB
    let src = vec![1.0f64; len];
    let mut dst = vec![0.0f64; len];
    let t = time_per_call(secs, || {
        dst.copy_from_slice(black_box(&src));
        black_box(&mut dst);
    });
    let bandwidth = 2.0 * (len * 8) as f64 / t; // bytes/s, read + write
    rows.push(row("bandwidth: 64 MiB copy", "GB/s", bandwidth * 1e-9, None, None, Better::Higher, "read + write counted".into()));

    // The filter step on the seed's model.
    let model = SeedModel::new(builtin("printed")?);
    let one = NoiseScale::ONE;
    let p0 = SMatrix::<f64, N, N>::from_diagonal(&model.p0_diag(&one));
    let r = model.r(&one);
    let mut f = Conventional::<f64, N>::new(SVector::zeros(), p0);
    for k in 1..=100 {
        let (ph, qq) = model.discretise(k, &one, Discretisation::Seed);
        KalmanFilter::<f64, N, M>::predict(&mut f, &ph, &qq);
        let _ = KalmanFilter::<f64, N, M>::update(&mut f, &SVector::zeros(), &model.measurement_matrix(k as f64 * model.step), &r);
    }
    let (phi, q) = model.discretise(101, &one, Discretisation::Seed);
    let h = model.measurement_matrix(1000.0);
    let z = SVector::<f64, M>::new(0.004, -0.003);
    let nnz_phi = nonzeros(&phi);
    let nnz_h = nonzeros(&h);
    let fl_p = predict_flops(nnz_phi);
    let fl_u = update_flops(nnz_h);

    let base = f.clone();
    let mut g = base.clone();
    let mut count = 0u32;
    let t_pred = time_per_call(secs, || {
        count += 1;
        if count % 1000 == 0 {
            g = base.clone();
        }
        KalmanFilter::<f64, N, M>::predict(&mut g, black_box(&phi), black_box(&q));
        black_box(&g);
    });
    let mut g = base.clone();
    KalmanFilter::<f64, N, M>::predict(&mut g, &phi, &q);
    let after_predict = g.clone();
    let mut count = 0u32;
    let t_upd = time_per_call(secs, || {
        count += 1;
        if count % 1000 == 0 {
            g = after_predict.clone();
        }
        let _ = black_box(KalmanFilter::<f64, N, M>::update(&mut g, black_box(&z), black_box(&h), black_box(&r)));
    });
    let mut g = base.clone();
    let mut count = 0u32;
    let t_step = time_per_call(secs, || {
        count += 1;
        if count % 1000 == 0 {
            g = base.clone();
        }
        KalmanFilter::<f64, N, M>::predict(&mut g, black_box(&phi), black_box(&q));
        let _ = black_box(KalmanFilter::<f64, N, M>::update(&mut g, black_box(&z), black_box(&h), black_box(&r)));
    });
    let us = |flops: f64| 1e6 * flops / peak;
    rows.push(row(
        "filter predict (13 states, diagonal Q)",
        "µs",
        t_pred * 1e6,
        None,
        Some(us(fl_p)),
        Better::Lower,
        format!("{fl_p:.0} flops: nnz(Φ) = {nnz_phi}"),
    ));
    rows.push(row(
        "filter update (2×13 DVL H)",
        "µs",
        t_upd * 1e6,
        None,
        Some(us(fl_u)),
        Better::Lower,
        format!("{fl_u:.0} flops: nnz(H) = {nnz_h}, P − K (H P)"),
    ));
    rows.push(row(
        "filter predict + update",
        "µs",
        t_step * 1e6,
        Some(1.0),
        Some(us(fl_p + fl_u)),
        Better::Lower,
        format!("{:.0} flops", fl_p + fl_u),
    ));

    // The series for Φ.
    let a_sys = model.system_matrix(1000.0);
    let terms = transition_series(&a_sys, model.step).terms;
    let nnz_a = nonzeros(&a_sys);
    let t_ser = time_per_call(secs, || {
        black_box(transition_series(black_box(&a_sys), black_box(model.step)));
    });
    let fl_s = (terms * (2 * nnz_a * N + 2 * N * N)) as f64;
    rows.push(row(
        "series Φ = Σ (AT)ⁿ/n!",
        "µs",
        t_ser * 1e6,
        None,
        Some(us(fl_s)),
        Better::Lower,
        format!("{terms} terms, nnz(A) = {nnz_a}: {fl_s:.0} flops"),
    ));

    // Mechanization on 100 000 samples of the seed's straight run.
    let mut sc = Scenario::from_str(SEED_SCENARIO, "seed-straight")?;
    sc.epochs = 100;
    let truth = closed_loop::truth(&sc);
    let nav0 = truth.records[0].nav;
    let samples = (truth.imu.len() / 2 * 2) as f64;
    let t_sph = time_per_call(secs, || {
        let mut sd = Strapdown::new(SphericalEarth::SEED, &nav0, sc.dt);
        for p in truth.imu.chunks_exact(2) {
            sd.update(&p[0].dtheta, &p[0].dv, &p[1].dtheta, &p[1].dv);
        }
        black_box(sd.lat);
    });
    let t_wgs = time_per_call(secs, || {
        let mut sd = Strapdown::new(Wgs84, &nav0, sc.dt);
        for p in truth.imu.chunks_exact(2) {
            sd.update(&p[0].dtheta, &p[0].dv, &p[1].dtheta, &p[1].dv);
        }
        black_box(sd.lat);
    });
    let fl_mech = MECH_FLOPS_PER_UPDATE / 2.0; // per sample
    rows.push(row(
        "mechanization, sphere",
        "M samples/s",
        samples / t_sph * 1e-6,
        Some(20.0),
        Some(peak / fl_mech * 1e-6),
        Better::Higher,
        format!("≈ {MECH_FLOPS_PER_UPDATE:.0} flops + one sin_cos a 2-sample update (docs/performance.md)"),
    ));
    rows.push(row(
        "mechanization, WGS-84",
        "M samples/s",
        samples / t_wgs * 1e-6,
        Some(15.0),
        Some(peak / (fl_mech + WGS84_EXTRA_FLOPS / 2.0) * 1e-6),
        Better::Higher,
        format!("+ ≈ {WGS84_EXTRA_FLOPS:.0} flops of radii and normal gravity"),
    ));

    // Normal deviates of the paper Monte Carlo (crate::math::normal_lanes), 8 lanes, per
    // deviate; the limit is the generator's own word rate (a deviate needs at least a word).
    rows.extend(normal_rows(secs));

    // PD0 decode, and decode + the `pd0` command's CSV rows.
    match &opt.pd0 {
        Some(path) => rows.extend(pd0_rows(path, secs, bandwidth)?),
        None => rows.push(row("PD0 decode", "MB/s", f64::NAN, Some(300.0), None, Better::Higher, "not measured: give --pd0 FILE".into())),
    }

    // Whole jobs, timed once each (they last longer than a kernel's budget).
    if opt.whole {
        // As `simulate --runs 1` runs it: the truth generated as it is consumed, ahead on a
        // second thread when there is one (closed_loop::RunOptions::prefetch_truth); and on
        // one thread, for the per-core rate.
        let sc = Scenario::from_str(SEED_SCENARIO, "seed-straight")?;
        let threads = closed_loop::thread_budget();
        let time_run = |prefetch_truth: bool| -> Result<f64> {
            let t0 = Instant::now();
            let truth = closed_loop::truth_stream(&sc);
            black_box(closed_loop::run_once(&sc, &truth, crate::filters::FilterKind::Conventional, 1, 1, &closed_loop::RunOptions { keep_rows: true, prefetch_truth, ..Default::default() })?);
            Ok(t0.elapsed().as_secs_f64())
        };
        let t_one = time_run(false)?;
        let t_run = if threads > 1 { time_run(true)? } else { t_one };
        rows.push(row(
            "simulate: one 15 000 s 100 Hz run",
            "s",
            t_run,
            Some(0.3),
            None,
            Better::Lower,
            if threads > 1 { "as `simulate --runs 1`: truth generated ahead on a second thread; no outputs written".into() } else { "one thread (no second for the truth); no outputs written".into() },
        ));
        rows.push(row(
            "simulate: end to end, one core",
            "M IMU samples/s",
            sc.samples() as f64 / t_one * 1e-6,
            Some(5.0),
            None,
            Better::Higher,
            format!("{} samples, truth on the same thread", sc.samples()),
        ));
        // After the simulate rows: rayon's workers keep spinning for a while after `paper`,
        // and would take the core the prefetched truth runs on.
        let paper = crate::report::api::PaperOptions { runs: 1000, ..Default::default() };
        let t0 = Instant::now();
        black_box(crate::report::paper::run(&paper, &|_| {})?);
        rows.push(row("paper --runs 1000 (no outputs written)", "s", t0.elapsed().as_secs_f64(), Some(0.1), None, Better::Lower, format!("{} threads", rayon::current_num_threads())));
    }
    Ok(rows)
}

/// Flops of one two-sample strapdown update on the sphere, counted from
/// [`Strapdown::update_interval`] (docs/performance.md has the itemised count; each sin,
/// cos, sqrt or division counted as one).
pub const MECH_FLOPS_PER_UPDATE: f64 = 300.0;
/// Extra flops of WGS-84 over the sphere (src/earth `radii_gravity`: from the update's sin L,
/// one square root shared by R_M = a(1 − e²)/(x√x), R_N and normal gravity, three divisions
/// and ≈ 20 multiply–adds; ≈ 30 flops with the root and each division counted as one).
pub const WGS84_EXTRA_FLOPS: f64 = 30.0;

fn pd0_rows(path: &Path, secs: f64, bandwidth: f64) -> Result<Vec<BenchRow>> {
    let one = std::fs::read(path).map_err(|e| Error::io("read PD0 file", path, e))?;
    if one.is_empty() {
        return Err(Error::invalid("--pd0", format!("bench: {}: the PD0 file is empty", path.display())));
    }
    let copies = (32usize << 20).div_ceil(one.len()).max(1);
    let mut bytes = Vec::with_capacity(one.len() * copies);
    for _ in 0..copies {
        bytes.extend_from_slice(&one);
    }
    let decoded = crate::formats::pd0::decode(&bytes);
    let ensembles = decoded.ensembles.len();
    if ensembles == 0 {
        return Err(Error::invalid("--pd0", format!("bench: {}: no checksum-valid PD0 ensemble", path.display())));
    }
    let t = time_per_call(secs, || {
        black_box(crate::formats::pd0::decode(black_box(&bytes)));
    });
    let mb = bytes.len() as f64 * 1e-6;
    let decode = row(
        "PD0 decode",
        "MB/s",
        mb / t,
        Some(300.0),
        Some(bandwidth / 2.0 * 1e-6),
        Better::Higher,
        format!("{} × {} ({:.0} MB, {ensembles} ensembles); limit: one read at the copy bandwidth", copies, path.display(), mb),
    );
    // The `pd0` command's work: decode, then one CSV row per ensemble (to a sink).
    let t_csv = time_per_call(secs, || {
        // As the command writes them (crate::report::pd0::write_table): rows into a reused
        // buffer, emptied every MiB.
        let p = crate::formats::pd0::decode(black_box(&bytes));
        let mut buf = Vec::with_capacity((1 << 20) + 4096);
        for e in &p.ensembles {
            crate::report::pd0::push_ensemble_row(&mut buf, e);
            if buf.len() >= 1 << 20 {
                black_box(&buf);
                buf.clear();
            }
        }
        black_box(&buf);
    });
    let with_csv = row(
        "PD0 decode + CSV rows (`auvnav pd0`)",
        "MB/s",
        mb / t_csv,
        Some(300.0),
        Some(bandwidth / 2.0 * 1e-6),
        Better::Higher,
        format!("CSV writing takes {:.0}% of the time", 100.0 * (1.0 - t / t_csv)),
    );
    Ok(vec![decode, with_csv])
}

/// The table as text: kernel, measured, target, limit, fraction of the limit, verdict.
pub fn table(rows: &[BenchRow]) -> String {
    let fmt = |v: f64| if v.is_finite() { if v >= 100.0 { format!("{v:.0}") } else if v >= 1.0 { format!("{v:.2}") } else { format!("{v:.3}") } } else { "—".into() };
    let mut s = format!("{:<40} {:>10} {:>8} {:>8} {:>8} {:>7}  {:<12} {}\n", "kernel", "measured", "target", "limit", "fraction", "target?", "unit", "counted");
    for r in rows {
        let verdict = match r.meets_target() {
            Some(true) => "met",
            Some(false) => "missed",
            None => "—",
        };
        s += &format!(
            "{:<40} {:>10} {:>8} {:>8} {:>8} {:>7}  {:<12} {}\n",
            r.kernel,
            fmt(r.measured),
            r.target.map_or("—".into(), fmt),
            r.limit.map_or("—".into(), fmt),
            r.fraction().filter(|f| f.is_finite()).map_or("—".into(), |f| format!("{:.0}%", 100.0 * f)),
            verdict,
            r.unit,
            r.note
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Oracle: a closed form. A loop of known length timed by [`time_per_call`] reports the
    /// same per-call time as the wall clock of one long run of it (within a factor 3 on a
    /// busy machine), and fractions/verdicts follow their definitions.
    #[test]
    fn time_per_call_agrees_with_the_wall_clock_and_rows_follow_their_definitions() {
        let work = || {
            let mut x = 1.0f64;
            for i in 0..10_000 {
                x = black_box(x * 1.000_000_1 + i as f64 * 1e-12);
            }
            black_box(x);
        };
        let per = time_per_call(0.1, work);
        // The oracle: the wall clock over batches of 10 calls, its fastest batch (a mean over
        // all batches would count the time other processes took on a loaded machine).
        let wall = (0..40)
            .map(|_| {
                let t0 = Instant::now();
                for _ in 0..10 {
                    work();
                }
                t0.elapsed().as_secs_f64() / 10.0
            })
            .fold(f64::INFINITY, f64::min);
        assert!(per <= wall * 1.5 && per >= wall / 3.0, "{per} vs {wall}");
        let r = row("x", "µs", 2.0, Some(1.0), Some(0.5), Better::Lower, String::new());
        assert_eq!(r.fraction(), Some(0.25));
        assert_eq!(r.meets_target(), Some(false));
        let r = row("x", "MB/s", 400.0, Some(300.0), Some(800.0), Better::Higher, String::new());
        assert_eq!(r.fraction(), Some(0.5));
        assert_eq!(r.meets_target(), Some(true));
        assert!(run(&BenchOptions { seconds: 0.0, pd0: None, whole: false }).is_err());
    }
}
