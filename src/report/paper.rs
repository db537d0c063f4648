//! `auvnav paper`: the seed's linear model through the chosen filter, covariance run and Monte
//! Carlo ([`crate::analysis::linear_mc`]), assembled into `summary.json` (checkpoints at
//! 3000 … 15 000 s: predicted σ_H = √(σ_N² + σ_E²), Monte Carlo RMS_H, mean NEES_H (2 when
//! consistent), mean NIS, the consistency monitor, positive-definiteness diagnostics, the
//! gate's counts), `position_error.csv` and `diagnostics.csv`.

use crate::analysis::cases::{check_mismatch, check_runs_positive, ill_conditioned, params_name, Case, NoiseCase, CHECKPOINTS};
use crate::analysis::consistency::Monitor;
use crate::analysis::cases::MC_MEMORY_LIMIT;
use crate::analysis::linear_mc::{self, ChunkPlan, LinearCase, LinearResult};
use crate::error::{Error, Result};
use crate::filters::{make_filter_tuned, FilterKind, Gate, Tuning};
use crate::math::real::Real;
use crate::paper::seed::{NoiseScale, SeedModel};
use crate::report::api::{Outcome, PaperOptions, Style, Table};
use crate::report::num;
use serde_json::json;
use std::fmt::Write as _;

/// A finished `paper` run: the outcome, and what the command prints and draws.
pub(crate) struct PaperRun {
    /// summary.json and the tables.
    pub outcome: Outcome,
    /// The default output folder's name.
    pub dir_name: String,
    /// The figure's and the printout's title.
    pub title: String,
    /// The printout (checkpoint table, consistency, gate).
    pub text: String,
    /// The Monte Carlo's result.
    pub res: LinearResult,
}

impl PaperRun {
    /// The printout's last line: where the outputs are and the time taken.
    pub fn wrote(&self, dir: &std::path::Path, elapsed: f64) -> String {
        let res = &self.res;
        let steps = (res.runs * res.rows.len()) as f64;
        format!(
            "wrote {} ({elapsed:.3} s: covariance run {:.3} s, Monte Carlo {:.3} s = {:.1} ns per run-step)",
            dir.display(),
            res.covariance_seconds,
            res.monte_carlo_seconds,
            res.monte_carlo_seconds / steps * 1e9
        )
    }
}

#[allow(clippy::too_many_arguments)]
fn run_in<T: Real>(
    case: &LinearCase,
    kind: FilterKind,
    tuning: &Tuning,
    gate: Option<&Gate>,
    post: &linear_mc::PostOptions,
    monitor: &Monitor,
    plan: &mut ChunkPlan,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<LinearResult> {
    let make = |x0, p0| make_filter_tuned::<T, 13, 2>(kind, x0, p0, tuning);
    linear_mc::run_planned::<T>(case, &make, gate, post, Some(monitor), plan, progress)
}

/// Bytes the Monte Carlo keeps per run whatever the run count (final error, monitor outcome);
/// everything else streams (linear_mc module docs).
const BYTES_PER_RUN: f64 = 24.0;

/// Refuse a run count whose per-run records cannot fit in [`MC_MEMORY_LIMIT`], saying what it
/// needs; memory no longer grows with runs × epochs, time still does (the message says how much).
pub(crate) fn check_runs_streaming(runs: usize, epochs: usize) -> Result<()> {
    let need = runs as f64 * BYTES_PER_RUN;
    if need > MC_MEMORY_LIMIT {
        return Err(Error::invalid(
            "runs",
            format!(
                "--runs {runs}: the Monte Carlo keeps {BYTES_PER_RUN} bytes per run (final error, consistency-monitor outcome), {:.3} GB in all, above the {:.0} GiB limit; at most {:.0} runs fit (and {runs} runs of {epochs} epochs would take about {:.1e} run-epochs of computing, a few ns each; split them with --shard I/N)",
                need / 1e9,
                MC_MEMORY_LIMIT / (1024.0 * 1024.0 * 1024.0),
                (MC_MEMORY_LIMIT / BYTES_PER_RUN).floor(),
                runs as f64 * epochs as f64,
            ),
        ));
    }
    Ok(())
}

/// The linear-model experiment of options `a`: the parameter set (ill-conditioned if asked),
/// the truth's noise scale, discretisation, runs and seed.
fn linear_case(a: &PaperOptions) -> Result<LinearCase> {
    let mut params = crate::paper::params::resolve(&a.params)?;
    if a.case == Case::IllConditioned {
        params = ill_conditioned(params);
    }
    let model = SeedModel::new(params);
    let truth = match a.noise {
        NoiseCase::Matched => NoiseScale::ONE,
        NoiseCase::Mismatched => NoiseScale::mismatched(a.mismatch_factor),
    };
    Ok(LinearCase { model, truth, discretisation: a.discretisation, runs: a.runs, seed: a.seed })
}

/// `paper --dump-model`: the model of study `a` as its Monte Carlo uses it
/// ([`linear_mc::ModelDump`]), for a peer implementation (python/benchmarks/paper_mc.py).
pub(crate) fn model_dump(a: &PaperOptions) -> Result<linear_mc::ModelDump> {
    check_runs_positive(a.runs)?;
    check_mismatch(a.mismatch_factor)?;
    Ok(linear_mc::model_dump(&linear_case(a)?))
}

/// Run `auvnav paper` with options `a`; `progress` is told of each finished Monte Carlo run.
pub(crate) fn run(a: &PaperOptions, progress: &(dyn Fn(u64) + Sync)) -> Result<PaperRun> {
    run_planned(a, &mut ChunkPlan::All, progress)
}

/// [`run`] with the Monte Carlo's chunks computed, sharded or merged as `plan` says
/// ([`crate::report::shard`]). A shard's run folds only its own runs: its outcome is not a
/// study's and is not written.
pub(crate) fn run_planned(a: &PaperOptions, plan: &mut ChunkPlan, progress: &(dyn Fn(u64) + Sync)) -> Result<PaperRun> {
    check_runs_positive(a.runs)?;
    check_mismatch(a.mismatch_factor)?;
    let tuning = a.tuning.tuning()?;
    let monitor_cfg = a.monitor.config()?;
    let gate = match a.gate_probability {
        None => None,
        Some(p) => {
            let g = Gate::new(p, crate::ins::error_model::M)
                .map_err(|e| Error::invalid("gate_probability", format!("--gate-probability: {e}")))?;
            Some(match a.gate_max_rejections {
                Some(n) => g.with_max_consecutive(n),
                None => g,
            })
        }
    };
    let case = linear_case(a)?;
    check_runs_streaming(a.runs, case.model.epochs)?;
    let fixes = a.fixes.as_deref().map(|t| linear_mc::LinearFixes::parse(t, "--fixes")).transpose()?;
    let post = linear_mc::PostOptions { fixes, smooth: a.smooth };
    if fixes.is_some() && matches!(a.filter, FilterKind::SageHusa | FilterKind::Vb) {
        return Err(Error::invalid("fixes", "--fixes: the adaptive filters estimate their noise from the DVL updates only; use conventional, joseph, ud or sqrt"));
    }
    let params_name = params_name(&a.params);
    let precision_name = a.precision.name();
    let noise_name = a.noise.name();
    let case_prefix = match a.case {
        Case::Seed => "",
        Case::IllConditioned => "ill-conditioned-",
    };
    let dir_name = format!("paper-{case_prefix}{params_name}-{noise_name}-{}-{precision_name}", a.filter.name());
    let monitor = Monitor::new(monitor_cfg, crate::ins::error_model::M, case.model.epochs);
    let res = match a.precision {
        crate::analysis::cases::Precision::F64 => run_in::<f64>(&case, a.filter, &tuning, gate.as_ref(), &post, &monitor, plan, progress)?,
        crate::analysis::cases::Precision::F32 => run_in::<f32>(&case, a.filter, &tuning, gate.as_ref(), &post, &monitor, plan, progress)?,
    };

    let step = case.model.step;
    let at = |t: f64| res.rows.iter().find(|r| (r.t - t).abs() < 0.5 * step);
    let cps: Vec<f64> = CHECKPOINTS.iter().cloned().filter(|&t| at(t).is_some()).collect();
    let sig: Vec<f64> = cps.iter().map(|&t| at(t).unwrap().sigma_h()).collect();
    let rms: Vec<f64> = cps.iter().map(|&t| at(t).unwrap().rms_h()).collect();
    let nees_vals: Vec<f64> = res.rows.iter().map(|r| r.nees).filter(|v| v.is_finite()).collect();
    let nees_mean = nees_vals.iter().sum::<f64>() / nees_vals.len().max(1) as f64;
    let nis_mean = res.rows.iter().map(|r| r.nis).sum::<f64>() / res.rows.len().max(1) as f64;
    // Spread of single runs at the end: what one realisation (as the seed may have plotted) looks like.
    let mut finals = res.final_errors_m.clone();
    finals.sort_by(f64::total_cmp);
    let pct = |p: f64| finals.get((finals.len().saturating_sub(1) as f64 * p).round() as usize).cloned().unwrap_or(f64::NAN);
    let times: Vec<f64> = res.rows.iter().map(|r| r.t).collect();
    let mon = monitor.summarise_outcomes(&res.monitor_runs, &times);
    let title = format!(
        "{}{}: {} noise, {} params, {} filter ({}), {} runs",
        if a.case == Case::IllConditioned { "Ill-conditioned case, seed Fig. " } else { "Seed Fig. " },
        if a.noise == NoiseCase::Matched { 2 } else { 3 },
        noise_name,
        params_name,
        a.filter.name(),
        precision_name,
        a.runs
    );
    let gate_rejected = res.gate.map(|g| g.rejected());
    let mut summary = json!({
        "case": a.case,
        "params": params_name,
        "params_description": case.model.params.description,
        "noise": noise_name,
        "mismatch_factor": if a.noise == NoiseCase::Mismatched { a.mismatch_factor } else { 1.0 },
        "filter": a.filter.name(),
        "precision": precision_name,
        "discretisation": a.discretisation,
        "runs": a.runs,
        "seed": a.seed,
        "step_s": step,
        "epochs": res.rows.len(),
        "times_s": cps,
        "sigma_horizontal_m": sig.iter().cloned().map(num).collect::<Vec<_>>(),
        "rms_horizontal_m": rms.iter().cloned().map(num).collect::<Vec<_>>(),
        "nees_horizontal_mean": num(nees_mean),
        "nis_mean": num(nis_mean),
        "consistency_alarm": mon.consistency_alarm,
        "first_alarm_s": mon.first_alarm_s.map(num),
        "consistency_monitor": {
            "window_epochs": monitor_cfg.window,
            "false_alarm_per_run": monitor_cfg.false_alarm,
            "tail": monitor_cfg.tail,
            "alpha_per_window": monitor.alpha_window,
            "alarmed_runs": mon.alarmed_runs,
            "earliest_alarm_s": mon.earliest_alarm_s.map(num),
            "alarmed_window_fraction": num(mon.alarmed_window_fraction),
            "first_alarm_s_definition": "median over alarmed runs of the end time of the first alarming window",
        },
        "tuning": tuning,
        "max_asymmetry": num(res.pd.max_asymmetry),
        "max_relative_asymmetry": num(res.pd.max_relative_asymmetry),
        "min_corr_eigenvalue": num(res.pd.min_corr_eigenvalue),
        "cholesky_failures": res.pd.cholesky_failures,
        "negative_diagonal_epochs": res.pd.negative_diagonal_epochs,
        "failed_updates": res.failed_updates,
        "shared_gain": res.shared_gain,
        "final_single_run_error_m": {"p10": num(pct(0.1)), "p50": num(pct(0.5)), "p90": num(pct(0.9))},
        "gate_probability": a.gate_probability,
        "gate_threshold": gate.as_ref().map(|g| g.threshold()),
        "gate_max_rejections": a.gate_max_rejections,
        "gate": res.gate,
        "gate_rejection_rate": res.gate.map(|g| g.rejected() as f64 / g.total().max(1) as f64),
    });
    if let Some(f) = fixes {
        summary["fixes"] = json!({"interval_s": f.interval_s, "sigma_m": f.sigma_m, "per_run": res.fixes_per_run});
    }
    let mut smoothed_table = None;
    let mut smoothed_text = String::new();
    if let Some(sm) = &res.smoothed {
        let at_s = |t: f64| sm.iter().find(|r| (r.t - t).abs() < 0.5 * step).expect("same epochs as rows");
        let nees_s: Vec<f64> = sm.iter().map(|r| r.nees).filter(|v| v.is_finite()).collect();
        summary["sigma_horizontal_smoothed_m"] = json!(cps.iter().map(|&t| num(at_s(t).sigma_h())).collect::<Vec<_>>());
        summary["rms_horizontal_smoothed_m"] = json!(cps.iter().map(|&t| num(at_s(t).rms_h())).collect::<Vec<_>>());
        summary["nees_horizontal_smoothed_mean"] = num(nees_s.iter().sum::<f64>() / nees_s.len().max(1) as f64);
        let c = |f: &dyn Fn(&crate::analysis::linear_mc::SmoothedRow) -> f64| sm.iter().map(f).collect::<Vec<f64>>();
        smoothed_table = Some(
            Table::new("position_error_smoothed")
                .num("time_s", Style::Fixed(6), c(&|r| r.t))
                .num("sigma_north_m", Style::Fixed(6), c(&|r| r.sigma_n))
                .num("sigma_east_m", Style::Fixed(6), c(&|r| r.sigma_e))
                .num("sigma_horizontal_m", Style::Fixed(6), c(&|r| r.sigma_h()))
                .num("rms_horizontal_m", Style::Fixed(6), c(&|r| r.rms_h()))
                .num("nees_horizontal", Style::Fixed(6), c(&|r| r.nees)),
        );
        smoothed_text = format!(
            "smoothed (RTS): σ_H {:?} m, RMS_H {:?} m at {cps:?} s\n",
            summary["sigma_horizontal_smoothed_m"], summary["rms_horizontal_smoothed_m"]
        );
    }
    let rows = &res.rows;
    let col = |f: &dyn Fn(&crate::analysis::linear_mc::EpochRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let position_error = Table::new("position_error")
        .num("time_s", Style::Plain, col(&|r| r.t))
        .num("sigma_north_m", Style::Fixed(6), col(&|r| r.sigma_n))
        .num("sigma_east_m", Style::Fixed(6), col(&|r| r.sigma_e))
        .num("sigma_horizontal_m", Style::Fixed(6), col(&|r| r.sigma_h()))
        .num("rms_north_m", Style::Fixed(6), col(&|r| r.rms_n))
        .num("rms_east_m", Style::Fixed(6), col(&|r| r.rms_e))
        .num("rms_horizontal_m", Style::Fixed(6), col(&|r| r.rms_h()));
    let diagnostics = Table::new("diagnostics")
        .num("time_s", Style::Plain, col(&|r| r.t))
        .num("nees_horizontal", Style::Fixed(6), col(&|r| r.nees))
        .num("nis", Style::Fixed(6), col(&|r| r.nis))
        .num("max_asymmetry", Style::Exp, col(&|r| r.pd.max_asymmetry))
        .num("max_relative_asymmetry", Style::Exp, col(&|r| r.pd.max_relative_asymmetry))
        .num("min_corr_eigenvalue", Style::Exp, col(&|r| r.pd.min_corr_eigenvalue))
        .text("cholesky_ok", rows.iter().map(|r| r.pd.cholesky_ok.to_string()).collect())
        .num("negative_diagonals", Style::Plain, col(&|r| r.pd.negative_diagonals as f64));

    let mut text = String::new();
    let _ = writeln!(text, "{title}");
    let _ = writeln!(text, "{:>8}  {:>14}  {:>14}", "t [s]", "σ_H pred [m]", "RMS_H MC [m]");
    for ((t, s), r) in cps.iter().zip(&sig).zip(&rms) {
        let _ = writeln!(text, "{t:>8.0}  {s:>14.1}  {r:>14.1}");
    }
    let _ = writeln!(
        text,
        "NEES_H mean {nees_mean:.3} (2 if consistent), NIS mean {nis_mean:.3}; min corr. eigenvalue {:.3e}, Cholesky failures {}, max |P−Pᵀ| {:.2e}",
        res.pd.min_corr_eigenvalue, res.pd.cholesky_failures, res.pd.max_asymmetry
    );
    let _ = writeln!(
        text,
        "consistency monitor ({} epochs, {} % per run, {}): alarm in {}/{} runs{}",
        monitor_cfg.window,
        100.0 * monitor_cfg.false_alarm,
        monitor_cfg.tail.name(),
        mon.alarmed_runs,
        mon.runs,
        mon.first_alarm_s.map(|t| format!(", median first alarm at {t:.0} s")).unwrap_or_default()
    );
    if let (Some(g), Some(rej)) = (res.gate, gate_rejected) {
        let _ = writeln!(
            text,
            "gate p = {}: {rej} of {} measurements rejected ({} χ², {} non-finite, {} singular S, {} filter errors), {} forced after the maximum run of rejections",
            a.gate_probability.unwrap_or(f64::NAN),
            g.total(),
            g.rejected_chi2,
            g.rejected_non_finite,
            g.rejected_singular,
            g.rejected_filter_error,
            g.accepted_forced
        );
    }
    text += &smoothed_text;
    let mut tables = vec![position_error, diagnostics];
    tables.extend(smoothed_table);
    let outcome = Outcome { summary, tables, files: Vec::new() };
    Ok(PaperRun { outcome, dir_name, title, text, res })
}

/// `position_error.svg`: the seed's Fig. 2/3 redrawn, predicted σ and Monte Carlo RMS.
#[cfg(feature = "cli")]
pub(crate) fn plot(path: &std::path::Path, run: &PaperRun) -> Result<()> {
    use crate::report::plot::{line_plot, Curve, PALETTE};
    let t = run.outcome.tables[0].f64("time_s").unwrap_or_default();
    let sig = run.outcome.tables[0].f64("sigma_horizontal_m").unwrap_or_default();
    let rms = run.outcome.tables[0].f64("rms_horizontal_m").unwrap_or_default();
    let sn = run.outcome.tables[0].f64("sigma_north_m").unwrap_or_default();
    let se = run.outcome.tables[0].f64("sigma_east_m").unwrap_or_default();
    line_plot(
        path,
        &run.title,
        "time [s]",
        "horizontal position error [m]",
        &[
            Curve { label: "filter σ (horizontal)", x: t, y: sig, color: PALETTE[0], dashed: false },
            Curve { label: "Monte Carlo RMS (horizontal)", x: t, y: rms, color: PALETTE[1], dashed: false },
            Curve { label: "filter σ north", x: t, y: sn, color: PALETTE[2], dashed: true },
            Curve { label: "filter σ east", x: t, y: se, color: PALETTE[3], dashed: true },
        ],
        &[],
    )?;
    Ok(())
}

/// Compute shard `spec` of study `a` into the shard folder `dir` ([`crate::report::shard`]);
/// `argv` are the study's arguments without `--shard` and `--out`.
pub(crate) fn shard(
    a: &PaperOptions,
    spec: crate::report::shard::ShardSpec,
    argv: Vec<String>,
    dir: &std::path::Path,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<crate::report::shard::Manifest> {
    use crate::report::shard::{write_shard, Manifest};
    let manifest = Manifest::new("paper", argv, &format!("{a:#?}"), crate::report::shard::params_inputs(&a.params), spec, a.runs);
    let ((), m) = write_shard(dir, manifest, |sink| {
        let mut one = |c: usize, w: Vec<u64>| sink(0, c, w);
        run_planned(a, &mut ChunkPlan::Shard { index: spec.index, count: spec.count, sink: &mut one }, progress).map(|_| ())
    })?;
    Ok(m)
}

/// The study `a` from its shards `set`: every Monte Carlo chunk read back and folded in
/// order, so the outcome equals [`run`]'s bit for bit.
pub(crate) fn merge(a: &PaperOptions, mut set: crate::report::shard::ShardSet, progress: &(dyn Fn(u64) + Sync)) -> Result<PaperRun> {
    crate::report::shard::check_configuration(&set, &format!("{a:#?}"))?;
    crate::report::shard::check_inputs(&set, &crate::report::shard::params_inputs(&a.params))?;
    let chunks = linear_mc::chunks(a.runs);
    let run = run_planned(a, &mut ChunkPlan::Merged { source: &mut |c| set.chunk(0, c, chunks) }, progress)?;
    set.finish()?;
    Ok(run)
}
