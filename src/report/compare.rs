//! `auvnav compare`: every filter of [`FilterKind`] on the same scenario and the same random
//! numbers, tabulated (Markdown + CSV) and plotted (RMS position error against time).
//!
//! Cases: the seed's linear 13-state model in its matched and mis-modelled noise cases
//! (default: both), or the validation example of Huang et al. (2018) (`huang2018`), or the
//! full nonlinear simulation of a scenario file. Every filter sees the same truth and
//! measurements because the Monte Carlo engines seed run r with stream r of their generator
//! (the seed cases: [`crate::math::normal_lanes`]; the others: ChaCha8(seed)) independently of
//! the filter. The seed cases add `kf-true`, the Joseph filter given the
//! truth's noise (the optimal filter); the Huang case adds the paper's reference filters.
//!
//! The `us_per_step` column is single-thread wall time of one predict + update over repeated
//! runs of at least 0.2 s (the scenario case: a whole closed-loop epoch on all threads): an
//! indication, not a benchmark (see benches/); it differs from one run to the next.
//!
//! Extension point: a further case adds a variant to [`CompareCase`] and a function returning
//! rows; the tables, the plot and summary.json are built from rows only.

use crate::analysis::cases::{check_mismatch, check_runs, check_runs_positive, monitor_of, truth_params, Precision, CHECKPOINTS};
use crate::analysis::consistency::{Monitor, MonitorConfig};
use crate::analysis::diagnostics::PdSummary;
use crate::analysis::huang2018::{self, Entry, NoiseModel};
use crate::analysis::linear_mc::{self, ChunkPlan, LinearCase};
use crate::error::{Error, Result};
use crate::filters::{make_filter_tuned, FilterKind, KalmanFilter, Tuning};
use crate::ins::error_model::{M, N};
use crate::math::real::{cast, Real};
use crate::paper::seed::{NoiseScale, SeedModel};
use crate::report::api::{CompareOptions, Outcome, Style, Table};
use crate::report::num;
use nalgebra::{SMatrix, SVector};
use serde_json::{json, Map, Value};
use std::path::Path;
use std::time::Instant;

/// Which comparison `auvnav compare` makes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum CompareCase {
    /// The seed's matched and mis-modelled cases, one after the other.
    Seed,
    /// The seed's model with the filter's noise model right (seed Fig. 2).
    Matched,
    /// The seed's model with the true system noise larger than modelled (seed Fig. 3).
    Mismatched,
    /// Huang et al. (IEEE TAC 2018) §III: 2-D target, time-varying Q and R.
    #[cfg_attr(feature = "cli", value(name = "huang2018"))]
    #[serde(rename = "huang2018")]
    Huang2018,
}

impl CompareCase {
    /// The name in outputs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            CompareCase::Seed => "seed",
            CompareCase::Matched => "matched",
            CompareCase::Mismatched => "mismatched",
            CompareCase::Huang2018 => "huang2018",
        }
    }
}

/// One filter's line of the comparison.
#[derive(Debug, Clone)]
pub(crate) struct Row {
    /// The filter's name.
    pub filter: String,
    /// (t, RMS, σ) of horizontal position at the checkpoints (seed cases).
    pub checkpoints: Vec<(f64, f64, f64)>,
    /// Position ARMSE, m, and velocity ARMSE, m/s (Huang case: the paper's metric).
    pub armse_pos: f64,
    /// Velocity ARMSE, m/s (Huang case; None otherwise).
    pub armse_vel: Option<f64>,
    /// Mean NEES over the epochs.
    pub nees_mean: f64,
    /// Mean NIS over the updates.
    pub nis_mean: f64,
    /// Whether the consistency monitor raised an alarm.
    pub alarm: bool,
    /// Runs in which the monitor alarmed.
    pub alarmed_runs: usize,
    /// Median over alarmed runs of the first alarm time, s.
    pub first_alarm_s: Option<f64>,
    /// Worst-case covariance diagnostics (asymmetry, correlation eigenvalues) over the epochs.
    pub pd: PdSummary,
    /// Updates that failed in the filter, all runs.
    pub failed_updates: usize,
    /// Wall time of one predict + update, µs (single thread).
    pub us_per_step: f64,
    /// Curve for the plot.
    pub t: Vec<f64>,
    /// RMS of horizontal position at the times `t`, m.
    pub rms: Vec<f64>,
    /// The filter's predicted 1σ of horizontal position at the times `t`, m (empty where the
    /// case has none: huang2018 reports RMSE and NEES).
    pub sigma: Vec<f64>,
}

/// A finished comparison: the outcome, and what the command draws and prints.
pub(crate) struct CompareRun {
    /// summary.json, the tables, compare.md.
    pub outcome: Outcome,
    /// The default output folder's name.
    pub dir_name: String,
    /// The figures: (file name, title, rows, Huang case).
    pub figures: Vec<(String, String, Vec<Row>, bool)>,
    /// What is printed after the cases' own printouts.
    pub text: String,
}

/// Run the comparison; `on_case` receives each case's printout (title, time, table) as it
/// finishes.
pub(crate) fn run(a: &CompareOptions, on_case: &mut dyn FnMut(String)) -> Result<CompareRun> {
    run_planned(a, on_case, &mut Planned::All)
}

/// How the comparison's Monte Carlos run: in one process, as one shard, or merged from shards
/// ([`crate::report::shard`]). Monte Carlo j of the study is the j-th (case, filter) pair.
pub(crate) enum Planned<'a> {
    /// Every run in this process.
    All,
    /// Shard `index` of `count`; `sink(j, chunk, words)` receives Monte Carlo j's chunks.
    Shard {
        /// This shard, 1-based.
        index: usize,
        /// Shards in all.
        count: usize,
        /// Receives the chunks.
        sink: &'a mut dyn FnMut(usize, usize, Vec<u64>) -> Result<()>,
    },
    /// Read every chunk back from the shards.
    Merged(&'a mut crate::report::shard::ShardSet),
}

impl Planned<'_> {
    /// Run Monte Carlo `j` of the study (of `chunks` chunks) with the chunk plan this plan
    /// gives it: every chunk, this shard's chunks into the sink, or the shards' chunks read
    /// back.
    fn for_mc<R>(&mut self, j: usize, chunks: usize, f: impl FnOnce(&mut ChunkPlan) -> R) -> R {
        match self {
            Planned::All => f(&mut ChunkPlan::All),
            Planned::Shard { index, count, sink } => {
                let mut one = |ch: usize, w: Vec<u64>| sink(j, ch, w);
                f(&mut ChunkPlan::Shard { index: *index, count: *count, sink: &mut one })
            }
            Planned::Merged(set) => {
                let mut src = |ch: usize| set.chunk(j, ch, chunks);
                f(&mut ChunkPlan::Merged { source: &mut src })
            }
        }
    }
}

/// The input files a comparison's shards record and its merge reads again: the parameter
/// file, and with `--scenario` the scenario's text.
fn inputs(a: &CompareOptions) -> Vec<(String, String)> {
    let mut v = crate::report::shard::params_inputs(&a.params);
    if let Some(p) = &a.scenario {
        v.push(("scenario".into(), std::fs::read_to_string(p).unwrap_or_default()));
    }
    v
}

/// Compute shard `spec` of comparison `a` into the shard folder `dir`.
pub(crate) fn shard(a: &CompareOptions, spec: crate::report::shard::ShardSpec, argv: Vec<String>, dir: &Path) -> Result<crate::report::shard::Manifest> {
    use crate::report::shard::{write_shard, Manifest};
    let manifest = Manifest::new("compare", argv, &format!("{a:#?}"), inputs(a), spec, a.runs);
    let (_, m) = write_shard(dir, manifest, |sink| run_planned(a, &mut |_| {}, &mut Planned::Shard { index: spec.index, count: spec.count, sink }).map(|_| ()))?;
    Ok(m)
}

/// Comparison `a` from its shards: equal to [`run`]'s outcome bit for bit except the wall-time
/// column `us_per_step`.
pub(crate) fn merge(a: &CompareOptions, mut set: crate::report::shard::ShardSet, on_case: &mut dyn FnMut(String)) -> Result<CompareRun> {
    crate::report::shard::check_configuration(&set, &format!("{a:#?}"))?;
    crate::report::shard::check_inputs(&set, &inputs(a))?;
    let run = run_planned(a, on_case, &mut Planned::Merged(&mut set))?;
    set.finish()?;
    Ok(run)
}

/// [`run`] with its Monte Carlos planned by `plan`.
pub(crate) fn run_planned(a: &CompareOptions, on_case: &mut dyn FnMut(String), plan: &mut Planned) -> Result<CompareRun> {
    check_runs_positive(a.runs)?;
    check_mismatch(a.mismatch_factor)?;
    let tuning = a.tuning.tuning()?;
    let monitor = a.monitor.config()?;
    if let Some(path) = &a.scenario {
        return run_scenario(a, path, &monitor, plan);
    }
    // The seed's cases have 1500 filter epochs, Huang et al.'s 1000.
    check_runs(a.runs, 1500)?;
    let case_name = a.case.name();
    let prec = a.precision.name();
    let dir_name = format!("compare-{case_name}-{prec}");
    let cases: Vec<(&str, CompareCase)> = match a.case {
        CompareCase::Seed => vec![("matched", CompareCase::Matched), ("mismatched", CompareCase::Mismatched)],
        c => vec![(c.name(), c)],
    };
    let mut summary = Map::new();
    summary.insert("case".into(), json!(case_name));
    summary.insert("precision".into(), json!(prec));
    summary.insert("runs".into(), json!(a.runs));
    summary.insert("seed".into(), json!(a.seed));
    summary.insert("tuning".into(), serde_json::to_value(tuning).map_err(|e| Error::Other(Box::new(e)))?);
    summary.insert("consistency_monitor".into(), serde_json::to_value(monitor).map_err(|e| Error::Other(Box::new(e)))?);
    let mut md = String::new();
    let mut per_case = Map::new();
    let mut tables = Vec::new();
    let mut figures = Vec::new();
    let mut mc_index = 0;
    for (name, c) in &cases {
        let start = Instant::now();
        let rows = match (c, a.precision) {
            (CompareCase::Huang2018, Precision::F64) => huang_rows::<f64>(a, &tuning, &monitor, plan, &mut mc_index)?,
            (CompareCase::Huang2018, Precision::F32) => huang_rows::<f32>(a, &tuning, &monitor, plan, &mut mc_index)?,
            (_, Precision::F64) => seed_rows::<f64>(a, *c, &tuning, &monitor, plan, &mut mc_index)?,
            (_, Precision::F32) => seed_rows::<f32>(a, *c, &tuning, &monitor, plan, &mut mc_index)?,
        };
        let elapsed = start.elapsed().as_secs_f64();
        let huang = *c == CompareCase::Huang2018;
        let title = if huang {
            format!("Huang et al. 2018 example, {} runs, {prec}", a.runs)
        } else {
            format!("Seed model, {name} noise, {} params, {} runs, {prec}", a.params, a.runs)
        };
        md += &format!("## {title}\n\n");
        md += &markdown(&rows, huang);
        md += "\n";
        tables.push(table(&format!("compare-{name}"), &rows, huang));
        let mut filters = Map::new();
        for r in &rows {
            filters.insert(r.filter.clone(), row_json(r, huang));
        }
        if cases.len() == 1 {
            summary.insert("filters".into(), Value::Object(filters));
        } else {
            per_case.insert((*name).into(), json!({ "filters": Value::Object(filters) }));
        }
        on_case(format!("{title} ({elapsed:.1} s)\n{}\n", markdown(&rows, huang)));
        figures.push((format!("rms_position-{name}.svg"), title, rows, huang));
    }
    if cases.len() > 1 {
        summary.insert("cases".into(), Value::Object(per_case));
    }
    let outcome = Outcome { summary: Value::Object(summary), tables, files: vec![("compare.md".into(), md)] };
    Ok(CompareRun { outcome, dir_name, figures, text: String::new() })
}

/// `scenario`: every filter on the full nonlinear simulation of one scenario, with the same
/// random numbers (run r uses the same sensor-noise streams for every filter).
/// Monte Carlo j of a sharded study is the j-th filter of [`FilterKind::ALL`].
fn run_scenario(a: &CompareOptions, path: &Path, mon: &MonitorConfig, plan: &mut Planned) -> Result<CompareRun> {
    use crate::sim::closed_loop;
    use crate::sim::scenario::Scenario;
    let sc = Scenario::from_file(path)?;
    check_runs(a.runs, sc.epochs)?;
    let dir_name = format!("compare-{}", sc.name);
    let truth = closed_loop::truth(&sc);
    let mut rows = Vec::new();
    let alarm = crate::analysis::cases::window_test(*mon);
    let test = closed_loop::WindowTest { window: mon.window, first_alarm: &alarm };
    for (j, kind) in FilterKind::ALL.into_iter().enumerate() {
        let start = Instant::now();
        let mc = plan.for_mc(j, closed_loop::chunks(a.runs), |p| closed_loop::monte_carlo_planned(&sc, &truth, kind, a.runs, a.seed, None, Some(&test), p, &|_| {}))?;
        // A shard's chunks went to its sink: it has no rows.
        let Some(mc) = mc else { continue };
        let secs = start.elapsed().as_secs_f64();
        let n = mc.stats.len();
        let cps: Vec<usize> = (1..=5).map(|i| (i * n / 5).max(1) - 1).collect();
        let rms: Vec<f64> = mc.stats.iter().map(|s| s.rms_h()).collect();
        let nees: Vec<f64> = mc.stats.iter().map(|s| s.nees()).filter(|v| v.is_finite()).collect();
        let nis = mc.stats.iter().fold((0.0, 0u64), |(s, k), e| (s + e.sum_nis, k + e.n_nis));
        let m = monitor_of(&mc);
        rows.push(Row {
            filter: kind.name().to_string(),
            checkpoints: cps.iter().map(|&k| (mc.times[k], mc.stats[k].rms_h(), mc.stats[k].sigma_h())).collect(),
            armse_pos: rms.iter().sum::<f64>() / n.max(1) as f64,
            armse_vel: None,
            nees_mean: nees.iter().sum::<f64>() / nees.len().max(1) as f64,
            nis_mean: if nis.1 > 0 { nis.0 / nis.1 as f64 } else { f64::NAN },
            alarm: m.alarm,
            alarmed_runs: m.alarmed_runs,
            first_alarm_s: m.first_alarm_s,
            // The closed loop does not keep each epoch's covariance diagnostics.
            pd: PdSummary {
                max_asymmetry: f64::NAN,
                max_relative_asymmetry: f64::NAN,
                min_corr_eigenvalue: f64::NAN,
                cholesky_failures: 0,
                negative_diagonal_epochs: 0,
            },
            failed_updates: 0,
            // Whole closed-loop step (mechanization at the IMU rate, filter, sensors) per
            // filter epoch and run, on all threads.
            us_per_step: secs / (a.runs * n.max(1)) as f64 * 1e6,
            t: mc.times.clone(),
            rms,
            sigma: mc.stats.iter().map(|s| s.sigma_h()).collect(),
        });
    }
    let title = format!("Scenario {}, {} runs", sc.name, a.runs);
    let md = format!("## {title}\n\n{}\n(positive-definiteness diagnostics are not tracked in the closed loop; µs/step is a whole closed-loop filter epoch, sensors and mechanization included)\n", markdown(&rows, false));
    let tables = vec![table("compare-scenario", &rows, false)];
    let mut filters = Map::new();
    for r in &rows {
        filters.insert(r.filter.clone(), row_json(r, false));
    }
    let summary = json!({ "scenario": sc.name, "runs": a.runs, "seed": a.seed, "filters": Value::Object(filters) });
    let outcome = Outcome { summary, tables, files: vec![("compare.md".into(), md.clone())] };
    Ok(CompareRun { outcome, dir_name, figures: vec![("rms_position-scenario.svg".into(), title, rows, false)], text: md })
}

fn seed_rows<T: Real>(
    a: &CompareOptions,
    c: CompareCase,
    tuning: &Tuning,
    mon: &MonitorConfig,
    plan: &mut Planned,
    mc_index: &mut usize,
) -> Result<Vec<Row>> {
    let params = crate::paper::params::resolve(&a.params)?;
    let model = SeedModel::new(params.clone());
    let truth = if c == CompareCase::Mismatched { NoiseScale::mismatched(a.mismatch_factor) } else { NoiseScale::ONE };
    let case = LinearCase { model, truth, discretisation: a.discretisation, runs: a.runs, seed: a.seed };
    let mut rows = Vec::new();
    // The filters of FilterKind with the nominal noise, then `kf-true`: the Joseph filter
    // given the truth's noise (the optimal filter, the best any adaptation could reach). It
    // runs on a model whose parameters are the truth's with a matched truth: the same normal
    // draws in the same order, hence the same truth trajectories up to rounding.
    let true_params = if c == CompareCase::Mismatched { truth_params(params, a.mismatch_factor) } else { params };
    let oracle_case = LinearCase { model: SeedModel::new(true_params), truth: NoiseScale::ONE, ..case.clone() };
    let mut entries: Vec<(String, FilterKind, &LinearCase)> =
        FilterKind::ALL.iter().map(|k| (k.name().to_string(), *k, &case)).collect();
    entries.push(("kf-true".into(), FilterKind::Joseph, &oracle_case));
    for (label, kind, case) in entries {
        let make = |x0, p0| make_filter_tuned::<T, N, M>(kind, x0, p0, tuning);
        let monitor = Monitor::new(*mon, M, case.model.epochs);
        let post = linear_mc::PostOptions::default();
        let j = *mc_index;
        *mc_index += 1;
        let res = plan.for_mc(j, linear_mc::chunks(case.runs), |p| linear_mc::run_planned::<T>(case, &make, None, &post, Some(&monitor), p, &|_| {}))?;
        let step = case.model.step;
        let at = |t: f64| res.rows.iter().find(|r| (r.t - t).abs() < 0.5 * step);
        let checkpoints =
            CHECKPOINTS.iter().filter_map(|&t| at(t).map(|r| (t, r.rms_h(), r.sigma_h()))).collect::<Vec<_>>();
        let nees: Vec<f64> = res.rows.iter().map(|r| r.nees).filter(|v| v.is_finite()).collect();
        let times: Vec<f64> = res.rows.iter().map(|r| r.t).collect();
        let ms = monitor.summarise_outcomes(&res.monitor_runs, &times);
        let rms: Vec<f64> = res.rows.iter().map(|r| r.rms_h()).collect();
        rows.push(Row {
            filter: label,
            checkpoints,
            armse_pos: rms.iter().sum::<f64>() / rms.len().max(1) as f64,
            armse_vel: None,
            nees_mean: nees.iter().sum::<f64>() / nees.len().max(1) as f64,
            nis_mean: res.rows.iter().map(|r| r.nis).sum::<f64>() / res.rows.len().max(1) as f64,
            alarm: ms.consistency_alarm,
            alarmed_runs: ms.alarmed_runs,
            first_alarm_s: ms.first_alarm_s,
            pd: res.pd,
            failed_updates: res.failed_updates,
            // A shard's rows are not written: no need to time the filter.
            us_per_step: if matches!(plan, Planned::Shard { .. }) { f64::NAN } else { time_seed::<T>(case, &make) },
            sigma: res.rows.iter().map(|r| r.sigma_h()).collect(),
            t: times,
            rms,
        });
    }
    Ok(rows)
}

/// Single-thread wall time of predict + update on the seed's matrices, µs per step, over
/// repeated whole runs of at least 0.2 s (an indication, not a benchmark; see benches/).
fn time_seed<T: Real>(
    case: &LinearCase,
    make: &dyn Fn(SVector<T, N>, SMatrix<T, N, N>) -> Box<dyn KalmanFilter<T, N, M>>,
) -> f64 {
    let m = &case.model;
    let one = NoiseScale::ONE;
    let mats: Vec<_> = (1..=m.epochs)
        .map(|k| {
            let (phi, q) = m.discretise(k, &one, case.discretisation);
            let h = m.measurement_matrix(k as f64 * m.step);
            (cast::<T, N, N>(&phi), cast::<T, N, N>(&q), cast::<T, M, N>(&h))
        })
        .collect();
    let r: SMatrix<T, M, M> = cast(&m.r(&one));
    let p0: SMatrix<T, N, N> = cast(&SMatrix::from_diagonal(&m.p0_diag(&one)));
    let z = SVector::<T, M>::from_element(T::from_f(1e-3));
    time_loop(|| {
        let mut f = make(SVector::zeros(), p0);
        for (phi, q, h) in &mats {
            f.predict(phi, q);
            let _ = std::hint::black_box(f.update(&z, h, &r));
        }
        mats.len()
    })
}

fn time_loop(mut one_run: impl FnMut() -> usize) -> f64 {
    let start = Instant::now();
    let mut steps = 0usize;
    while start.elapsed().as_secs_f64() < 0.2 || steps == 0 {
        steps += one_run();
    }
    start.elapsed().as_secs_f64() / steps as f64 * 1e6
}

/// Huang et al.'s example: Monte Carlo `mc_index` of the study holds every filter (one chunk
/// record per 8 runs, crate::analysis::huang2018::run_planned).
fn huang_rows<T: Real>(a: &CompareOptions, tuning: &Tuning, mon: &MonitorConfig, plan: &mut Planned, mc_index: &mut usize) -> Result<Vec<Row>> {
    let kinds: Vec<FilterKind> = FilterKind::ALL.to_vec();
    let makers: Vec<Box<dyn Fn(SVector<T, 4>, SMatrix<T, 4, 4>) -> Box<dyn KalmanFilter<T, 4, 2>> + Sync>> = kinds
        .iter()
        .map(|&k| {
            let t = *tuning;
            Box::new(move |x0, p0| make_filter_tuned::<T, 4, 2>(k, x0, p0, &t))
                as Box<dyn Fn(SVector<T, 4>, SMatrix<T, 4, 4>) -> Box<dyn KalmanFilter<T, 4, 2>> + Sync>
        })
        .collect();
    let jos = huang2018::joseph::<T>;
    let mut entries: Vec<Entry<T>> = vec![
        Entry { label: "kf-nominal".into(), noise: NoiseModel::Nominal, make: &jos },
        Entry { label: "kf-true".into(), noise: NoiseModel::TrueConstant, make: &jos },
        Entry { label: "kf-true-varying".into(), noise: NoiseModel::TrueVarying, make: &jos },
    ];
    for (k, m) in kinds.iter().zip(&makers) {
        entries.push(Entry { label: k.name().into(), noise: NoiseModel::Nominal, make: m.as_ref() });
    }
    let monitor = Monitor::new(*mon, 2, huang2018::STEPS);
    let j = *mc_index;
    *mc_index += 1;
    let results = plan.for_mc(j, huang2018::chunks(a.runs), |p| huang2018::run_planned::<T>(&entries, a.runs, a.seed, &monitor, p))?;
    let shard = matches!(plan, Planned::Shard { .. });
    let (f, h) = (cast::<T, 4, 4>(&huang2018::transition()), cast::<T, 2, 4>(&huang2018::observation()));
    let (_, zs) = {
        let (_, xs, zs) = huang2018::simulate_run(a.seed, 0);
        (xs, zs)
    };
    let times: Vec<f64> = (1..=huang2018::STEPS).map(|k| k as f64 * huang2018::DT).collect();
    Ok(results
        .into_iter()
        .zip(&entries)
        .map(|(r, e)| {
            let ms = monitor.summarise_outcomes(&r.monitor_runs, &times);
            // A shard's rows are not written: no need to time the filter.
            let us = if shard { f64::NAN } else { time_loop(|| {
                let mut filt = (e.make)(cast(&huang2018::x0()), cast(&huang2018::p0()));
                for (k, z) in zs.iter().enumerate() {
                    let (q, rr) = e.noise.at(k + 1);
                    filt.predict(&f, &cast(&q));
                    let _ = std::hint::black_box(filt.update(&cast(z), &h, &cast(&rr)));
                }
                zs.len()
            }) };
            Row {
                filter: r.label.clone(),
                checkpoints: Vec::new(),
                armse_pos: r.armse_pos(),
                armse_vel: Some(r.armse_vel()),
                nees_mean: r.nees_pos_mean(),
                nis_mean: r.nis.iter().sum::<f64>() / r.nis.len().max(1) as f64,
                alarm: ms.consistency_alarm,
                alarmed_runs: ms.alarmed_runs,
                first_alarm_s: ms.first_alarm_s,
                pd: PdSummary::of(&r.pd_run0),
                failed_updates: r.failed_updates,
                us_per_step: us,
                t: times.clone(),
                rms: r.rmse_pos,
                sigma: Vec::new(),
            }
        })
        .collect())
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map(|t| format!("{t:.0}")).unwrap_or_else(|| "–".into())
}

/// The Markdown cells every case has, after its own: NEES, NIS, alarm, PD diagnostics, time.
fn common_cells(r: &Row) -> String {
    format!(
        " {:.2} | {:.2} | {} ({}) | {} | {:.2e} | {} | {} | {:.2} |\n",
        r.nees_mean,
        r.nis_mean,
        if r.alarm { "yes" } else { "no" },
        r.alarmed_runs,
        fmt_opt(r.first_alarm_s),
        r.pd.min_corr_eigenvalue,
        r.pd.cholesky_failures,
        r.failed_updates,
        r.us_per_step
    )
}

fn markdown(rows: &[Row], huang: bool) -> String {
    let mut s = String::new();
    if huang {
        s += "| filter | ARMSE pos [m] | ARMSE vel [m/s] | NEES pos (2) | NIS (2) | alarm (runs) | first alarm [s] | min corr. eig. | Cholesky fail. | failed upd. | µs/step |\n";
        s += "|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|\n";
        for r in rows {
            s += &format!("| {} | {:.2} | {:.2} |{}", r.filter, r.armse_pos, r.armse_vel.unwrap_or(f64::NAN), common_cells(r));
        }
    } else {
        let cps: Vec<f64> = rows.first().map(|r| r.checkpoints.iter().map(|c| c.0).collect()).unwrap_or_default();
        s += "| filter |";
        for t in &cps {
            s += &format!(" RMS_H {t:.0} s [m] |");
        }
        for t in &cps {
            s += &format!(" σ_H {t:.0} s [m] |");
        }
        s += " NEES_H (2) | NIS (2) | alarm (runs) | first alarm [s] | min corr. eig. | Cholesky fail. | failed upd. | µs/step |\n|---|";
        s += &"---:|".repeat(2 * cps.len());
        s += "---:|---:|---|---:|---:|---:|---:|---:|\n";
        for r in rows {
            s += &format!("| {} |", r.filter);
            for c in &r.checkpoints {
                s += &format!(" {:.1} |", c.1);
            }
            for c in &r.checkpoints {
                s += &format!(" {:.1} |", c.2);
            }
            s += &common_cells(r);
        }
    }
    s
}

/// The comparison's CSV table: one row per filter.
fn table(name: &str, rows: &[Row], huang: bool) -> Table {
    let col = |f: &dyn Fn(&Row) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let f6 = Style::Fixed(6);
    let mut t = Table::new(name).text("filter", rows.iter().map(|r| r.filter.clone()).collect());
    if huang {
        t = t.num("armse_position_m", f6, col(&|r| r.armse_pos)).num("armse_velocity_mps", f6, col(&|r| r.armse_vel.unwrap_or(f64::NAN)));
    } else {
        // Fixed columns for the five checkpoints; missing checkpoints (shorter runs) blank.
        let at = |r: &Row, t: f64, k: usize| r.checkpoints.iter().find(|c| c.0 == t).map(|c| if k == 1 { c.1 } else { c.2 }).unwrap_or(f64::NAN);
        for (k, what) in [(1, "rms_h"), (2, "sigma_h")] {
            for cp in CHECKPOINTS {
                t = t.num_or_blank(&format!("{what}_{cp:.0}s_m"), f6, col(&|r| at(r, cp, k)));
            }
        }
    }
    t.num("nees_mean", f6, col(&|r| r.nees_mean))
        .num("nis_mean", f6, col(&|r| r.nis_mean))
        .text("consistency_alarm", rows.iter().map(|r| r.alarm.to_string()).collect())
        .num("alarmed_runs", Style::Plain, col(&|r| r.alarmed_runs as f64))
        .num_or_blank("first_alarm_s", Style::Plain, col(&|r| r.first_alarm_s.unwrap_or(f64::NAN)))
        .num("min_corr_eigenvalue", Style::Exp, col(&|r| r.pd.min_corr_eigenvalue))
        .num("cholesky_failures", Style::Plain, col(&|r| r.pd.cholesky_failures as f64))
        .num("max_asymmetry", Style::Exp, col(&|r| r.pd.max_asymmetry))
        .num("failed_updates", Style::Plain, col(&|r| r.failed_updates as f64))
        .num("us_per_step", Style::Fixed(3), col(&|r| r.us_per_step))
}

fn row_json(r: &Row, huang: bool) -> Value {
    let mut o = json!({
        "armse_position_m": num(r.armse_pos),
        "nees_position_mean": num(r.nees_mean),
        "nis_mean": num(r.nis_mean),
        "consistency_alarm": r.alarm,
        "alarmed_runs": r.alarmed_runs,
        "first_alarm_s": r.first_alarm_s.map(num),
        "min_corr_eigenvalue": num(r.pd.min_corr_eigenvalue),
        "cholesky_failures": r.pd.cholesky_failures,
        "max_asymmetry": num(r.pd.max_asymmetry),
        "failed_updates": r.failed_updates,
        "time_per_step_us": num(r.us_per_step),
    });
    if huang {
        o["armse_velocity_mps"] = num(r.armse_vel.unwrap_or(f64::NAN));
    } else {
        o["times_s"] = json!(r.checkpoints.iter().map(|c| c.0).collect::<Vec<_>>());
        o["rms_horizontal_m"] = json!(r.checkpoints.iter().map(|c| num(c.1)).collect::<Vec<_>>());
        o["sigma_horizontal_m"] = json!(r.checkpoints.iter().map(|c| num(c.2)).collect::<Vec<_>>());
    }
    o
}

#[cfg(feature = "cli")]
pub(crate) fn plot(path: &Path, title: &str, rows: &[Row], huang: bool) -> Result<()> {
    use crate::report::plot::{line_plot, Curve, PALETTE};
    // Each filter in its colour: Monte Carlo RMS solid, its predicted σ dashed (legend: the
    // filter once, and one key for the two line styles).
    let mut curves: Vec<Curve> = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        curves.push(Curve { label: &r.filter, x: &r.t, y: &r.rms, color, dashed: false });
        if !r.sigma.is_empty() {
            curves.push(Curve { label: "", x: &r.t, y: &r.sigma, color, dashed: true });
        }
    }
    if rows.iter().any(|r| !r.sigma.is_empty()) {
        let black = plotters::style::RGBColor(0, 0, 0);
        curves.push(Curve { label: "solid: Monte Carlo RMS", x: &[], y: &[], color: black, dashed: false });
        curves.push(Curve { label: "dashed: filter σ", x: &[], y: &[], color: black, dashed: true });
    }
    let y = if huang { "RMSE of position [m]" } else { "RMS horizontal position error [m]" };
    line_plot(path, title, "time [s]", y, &curves, &[])?;
    Ok(())
}
