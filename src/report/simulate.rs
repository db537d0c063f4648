//! `auvnav simulate SCENARIO.toml`: the closed-loop Monte Carlo of a scenario
//! ([`crate::sim::closed_loop`]) assembled into `summary.json` (final and time-RMS horizontal
//! error, the filter's σ, mean NEES_H, checkpoints at fifths of the run, the DVL accounting,
//! the consistency monitor over each run's update NIS), `nav.csv` (run 0: estimate, truth,
//! error, σ, NEES, NIS and DVL status per filter epoch) and `statistics.csv` (over runs per
//! epoch: RMS, σ, NEES, NIS, updates, epochs without bottom lock), `track.geojson` (run 0's
//! true and estimated tracks) and, with `--smooth`, `statistics_smoothed.csv` and
//! `track_smoothed.csv` (run 0's RTS-smoothed track: position, error against the truth, σ,
//! NEES), the smoothed track also in `track.geojson` and `track.svg`.

use crate::analysis::cases::{check_runs, check_runs_positive, monitor_of, window_test};
use crate::analysis::consistency::MonitorConfig;
use crate::error::Result;
use crate::filters::FilterKind;
use crate::report::api::{Outcome, SimulateOptions, Style, Table};
use crate::report::{fixed, num};
use crate::report::track_csv::{Thinned, MAX_DRAWN_POINTS};
use crate::math::words::ChunkPlan;
use crate::sim::closed_loop::{self, McResult};
#[cfg(feature = "cli")]
use crate::sim::closed_loop::Status;
use crate::sim::scenario::{parse_filter_kind, Scenario};
use serde_json::json;
#[cfg(feature = "cli")]
use std::path::Path;
#[cfg(feature = "cli")]
use crate::report::plot::{line_plot, track_plot, Curve, LIGHT, PALETTE};

/// A finished `simulate` run: the outcome, and what the command prints and draws.
pub(crate) struct SimulateRun {
    /// summary.json and the tables.
    pub outcome: Outcome,
    /// The scenario.
    pub scenario: Scenario,
    /// The run's verdict (in verdict.json; in summary.json only when failed).
    pub verdict: crate::report::verdict::Verdict,
    /// The Monte Carlo.
    pub mc: McResult,
    /// The filter.
    pub kind: FilterKind,
    /// Length of the truth trajectory, m.
    pub distance: f64,
    /// Seconds spent on the truth and on the runs.
    pub seconds: (f64, f64),
    /// The noise self-check of run 0 (crate::analysis::noise_check).
    pub noise: Vec<crate::analysis::noise_check::NoiseSuggestion>,
    /// A streamed run ([`run_streamed`]): nav.csv is written and track.geojson is left out of
    /// the outcome's files for [`write_streamed_files`].
    pub streamed: bool,
}

/// A sink feeding run 0's update records to the noise self-check `check` as the run goes.
fn noise_sink(check: &std::sync::Arc<std::sync::Mutex<crate::analysis::noise_check::NoiseCheck>>) -> closed_loop::RecordSink {
    let check = std::sync::Arc::clone(check);
    closed_loop::RecordSink(std::sync::Arc::new(move |r: &crate::nav::UpdateRecord| check.lock().unwrap_or_else(|p| p.into_inner()).push(r)))
}

fn monitor_summary(cfg: MonitorConfig, mc: &McResult) -> serde_json::Value {
    let m = monitor_of(mc);
    json!({
        "consistency_alarm": m.alarm,
        "first_alarm_s": m.first_alarm_s,
        "consistency_monitor": {
            "window_updates": cfg.window,
            "false_alarm_per_run": cfg.false_alarm,
            "tail": cfg.tail.name(),
            "alarmed_runs": m.alarmed_runs,
            "runs": mc.monitor.runs,
            "earliest_alarm_s": m.earliest_alarm_s,
        },
    })
}

/// Run `auvnav simulate` on scenario `sc`; `progress` is told of each finished run.
pub(crate) fn run(sc: Scenario, a: &SimulateOptions, progress: &(dyn Fn(u64) + Sync)) -> Result<SimulateRun> {
    Ok(run_planned(sc, a, &mut ChunkPlan::All, progress)?.expect("a whole Monte Carlo"))
}

/// [`run`], writing nav.csv to `nav_csv` row by row as run 0 produces its epochs (the same
/// bytes as the table [`run`] returns, which is then left out of the outcome's tables): the
/// rows are never all in memory. With `page_rows`, run 0's rows are also kept thinned to at
/// most [`MAX_DRAWN_POINTS`] evenly spaced rows and the last
/// ([`crate::report::track_csv::Thinned`]) in the run's `run0.rows`, for the report page (a
/// run of at most that many rows keeps them all). On an error the partial file is removed.
pub(crate) fn run_streamed(sc: Scenario, a: &SimulateOptions, nav_csv: &std::path::Path, page_rows: bool, progress: &(dyn Fn(u64) + Sync)) -> Result<SimulateRun> {
    let sink = NavCsvSink::create(nav_csv, page_rows)?;
    let rows = closed_loop::RowSink(sink.as_sink());
    let run = run_inner(sc, a, &mut ChunkPlan::All, Some(rows), progress).and_then(|r| {
        sink.finish()?;
        let mut r = r.expect("a whole Monte Carlo");
        if let Some(t) = sink.page.lock().unwrap_or_else(|p| p.into_inner()).take() {
            r.mc.run0.rows = t.finish();
        }
        Ok(r)
    });
    if run.is_err() {
        let _ = std::fs::remove_file(nav_csv);
    }
    run
}

/// The checks [`run`] makes of the options before it computes anything (the runs, the
/// monitor, the Jacobians and the filter): a caller that prepares outputs first (the command
/// makes its folder before a streamed run) makes them first.
pub(crate) fn validate(sc: &Scenario, a: &SimulateOptions) -> Result<()> {
    check_runs_positive(a.runs)?;
    a.monitor.config()?;
    check_runs(a.runs, sc.epochs)?;
    if let Some(j) = &a.jacobians {
        crate::ins::error_model::Jacobians::parse(j)?;
    }
    if let Some(f) = &a.filter {
        parse_filter_kind(f)?;
    }
    Ok(())
}

/// nav.csv written as the rows come: the rows are formatted by [`nav_rows_table`] (the table's
/// own cell formatting), so the file is byte for byte the one the whole table writes. They are
/// formatted [`NAV_BATCH`] at a time: a one-row table built and dropped for every row was a
/// third of the sink's instructions (docs/performance.md, session 12).
struct NavCsvSink {
    path: std::path::PathBuf,
    /// The writer and the rows not yet written (fewer than [`NAV_BATCH`]).
    w: std::sync::Mutex<(csv::Writer<std::fs::File>, Vec<closed_loop::NavRow>)>,
    /// The rows kept for the report page, thinned.
    page: std::sync::Mutex<Option<Thinned<closed_loop::NavRow>>>,
}

/// Rows of nav.csv formatted as one table by [`NavCsvSink`].
const NAV_BATCH: usize = 64;

impl NavCsvSink {
    fn create(path: &std::path::Path, page_rows: bool) -> Result<std::sync::Arc<NavCsvSink>> {
        let mut w = csv::Writer::from_path(path).map_err(|e| crate::error::Error::write(path, e))?;
        w.write_record(nav_rows_table(&[]).headers()).map_err(|e| crate::error::Error::write(path, e))?;
        let page = std::sync::Mutex::new(page_rows.then(|| Thinned::new(MAX_DRAWN_POINTS)));
        Ok(std::sync::Arc::new(NavCsvSink { path: path.to_path_buf(), w: std::sync::Mutex::new((w, Vec::with_capacity(NAV_BATCH))), page }))
    }
    fn write(&self, row: &closed_loop::NavRow) -> Result<()> {
        if let Some(t) = self.page.lock().unwrap_or_else(|p| p.into_inner()).as_mut() {
            t.push(*row);
        }
        let mut g = self.w.lock().unwrap_or_else(|p| p.into_inner());
        let (w, batch) = &mut *g;
        batch.push(*row);
        if batch.len() < NAV_BATCH {
            return Ok(());
        }
        self.write_batch(w, batch)
    }
    /// Write the rows of `batch` and empty it.
    fn write_batch(&self, w: &mut csv::Writer<std::fs::File>, batch: &mut Vec<closed_loop::NavRow>) -> Result<()> {
        let t = nav_rows_table(batch);
        for i in 0..batch.len() {
            w.write_record((0..t.columns.len()).map(|j| t.cell(i, j))).map_err(|e| crate::error::Error::write(&self.path, e))?;
        }
        batch.clear();
        Ok(())
    }
    fn finish(&self) -> Result<()> {
        let mut g = self.w.lock().unwrap_or_else(|p| p.into_inner());
        let (w, batch) = &mut *g;
        self.write_batch(w, batch)?;
        w.flush().map_err(|e| crate::error::Error::io("write", &self.path, e))
    }
}

impl NavCsvSink {
    fn as_sink(self: &std::sync::Arc<Self>) -> std::sync::Arc<dyn Fn(&closed_loop::NavRow) -> Result<()> + Send + Sync> {
        let me = std::sync::Arc::clone(self);
        std::sync::Arc::new(move |r: &closed_loop::NavRow| me.write(r))
    }
}

/// The configuration a shard records: the options and the parsed scenario.
fn configuration(sc: &Scenario, a: &SimulateOptions) -> String {
    format!("{a:#?}\n{sc:#?}")
}

/// Compute shard `spec` of the study (scenario `sc` from the file text `text`, options `a`)
/// into the shard folder `dir` ([`crate::report::shard`]).
pub(crate) fn shard(
    sc: Scenario,
    text: &str,
    a: &SimulateOptions,
    spec: crate::report::shard::ShardSpec,
    argv: Vec<String>,
    dir: &std::path::Path,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<crate::report::shard::Manifest> {
    use crate::report::shard::{write_shard, Manifest};
    let manifest = Manifest::new("simulate", argv, &configuration(&sc, a), vec![("scenario".into(), text.into())], spec, a.runs);
    let (_, m) = write_shard(dir, manifest, |sink| {
        let mut one = |c: usize, w: Vec<u64>| sink(0, c, w);
        run_planned(sc, a, &mut ChunkPlan::Shard { index: spec.index, count: spec.count, sink: &mut one }, progress).map(|_| ())
    })?;
    Ok(m)
}

/// The study from its shards `set` (scenario `sc`, parsed from the text the shards recorded):
/// the outcome equals [`run`]'s bit for bit.
pub(crate) fn merge(sc: Scenario, a: &SimulateOptions, mut set: crate::report::shard::ShardSet) -> Result<SimulateRun> {
    crate::report::shard::check_configuration(&set, &configuration(&sc, a))?;
    let chunks = closed_loop::chunks(a.runs);
    let run = run_planned(sc, a, &mut ChunkPlan::Merged { source: &mut |c| set.chunk(0, c, chunks) }, &|_| {})?;
    set.finish()?;
    Ok(run.expect("a merged Monte Carlo"))
}

/// Up to this many IMU samples (48 bytes each: 96 MB) a Monte Carlo's truth is generated once
/// and shared by its runs; beyond, each run generates it as it consumes it.
pub(crate) const SHARED_TRUTH_SAMPLES: usize = 2_000_000;

/// [`run`] with the Monte Carlo's chunks computed, sharded or merged as `plan` says; a shard
/// returns None (its statistics went to the plan's sink).
pub(crate) fn run_planned(sc: Scenario, a: &SimulateOptions, plan: &mut ChunkPlan, progress: &(dyn Fn(u64) + Sync)) -> Result<Option<SimulateRun>> {
    run_inner(sc, a, plan, None, progress)
}

/// [`run_planned`], run 0's nav rows given to `rows` when it is given (nav.csv is then not
/// among the outcome's tables: [`run_streamed`]).
fn run_inner(mut sc: Scenario, a: &SimulateOptions, plan: &mut ChunkPlan, rows: Option<closed_loop::RowSink>, progress: &(dyn Fn(u64) + Sync)) -> Result<Option<SimulateRun>> {
    check_runs_positive(a.runs)?;
    let monitor_cfg = a.monitor.config()?;
    check_runs(a.runs, sc.epochs)?;
    if let Some(j) = &a.jacobians {
        sc.filter.jacobians = crate::ins::error_model::Jacobians::parse(j)?;
    }
    let kind: FilterKind = match &a.filter {
        Some(f) => parse_filter_kind(f)?,
        None => sc.filter.kind,
    };
    let t0 = std::time::Instant::now();
    // The truth: generated once and shared by the runs when it is small and there are
    // several runs (each run generating it again costs about as much as the run), else
    // generated by each run as it consumes it (memory independent of the mission's length:
    // docs/simulation.md, "Memory and length"). Both give the same numbers bit for bit.
    let stream = closed_loop::truth_stream(&sc);
    let stored = (a.runs > 1 && sc.samples() <= SHARED_TRUTH_SAMPLES).then(|| closed_loop::truth(&sc));
    let truth: &dyn crate::sim::trajectory::TruthSource = match &stored {
        Some(t) => t,
        None => &stream,
    };
    let t_truth = t0.elapsed().as_secs_f64();
    let t1 = std::time::Instant::now();
    let smooth = a.smooth.then(crate::nav::SmoothingConfig::default);
    // The consistency monitor's windows are summed as the runs go (memory independent of the
    // run count and of the updates per run: closed_loop::NisTally).
    let alarm = window_test(monitor_cfg);
    let test = closed_loop::WindowTest { window: monitor_cfg.window, first_alarm: &alarm };
    let streamed = rows.is_some();
    let noise_check = std::sync::Arc::new(std::sync::Mutex::new(crate::analysis::noise_check::NoiseCheck::new()));
    let run0 = closed_loop::Run0Sinks { rows, records: Some(noise_sink(&noise_check)) };
    let Some(mc) = closed_loop::monte_carlo_streamed(&sc, truth, kind, a.runs, a.seed, smooth, Some(&test), plan, run0, progress)? else {
        return Ok(None);
    };
    let noise = noise_check.lock().unwrap_or_else(|p| p.into_inner()).finish();
    let t_mc = t1.elapsed().as_secs_f64();
    let distance = mc.run0.truth_distance;
    let mut summary = summarise(&sc, &mc, distance, kind, a.seed);
    if let (Some(obj), serde_json::Value::Object(m)) = (summary.as_object_mut(), monitor_summary(monitor_cfg, &mc)) {
        obj.extend(m);
    }
    // A streamed run writes statistics.csv a slice at a time later (write_streamed_files).
    let mut tables = if streamed { vec![] } else { vec![nav_table(&mc), stats_table(&mc)] };
    if let Some(sm) = &mc.smoothed {
        summary["smoothed"] = smoothed_summary(sm, &mc);
        let mut t = stats_table(&McResult { stats: sm.clone(), ..mc.clone() });
        t.name = "statistics_smoothed".into();
        tables.push(t);
        if !mc.run0.track.is_empty() {
            tables.push(smoothed_track_table(&sc, &mc));
            summary["smoothed"]["track_file"] = json!("track_smoothed.csv");
        }
    }
    // The noise self-check of run 0: what σ its innovations support beside the declared ones.
    summary["noise_check"] = json!(noise);
    let mut verdict = crate::report::verdict::judge(&simulate_facts(&summary, &mc), &Default::default());
    verdict.noise(&noise);
    // The verdict is in verdict.json; summary.json gets it only when the run failed, so that
    // the golden outputs of good runs (tests/golden_simulate.rs) stay bit for bit as recorded.
    let mut v = json!({});
    verdict.insert_into(&mut v);
    if verdict.failed() {
        verdict.insert_into(&mut summary);
    }
    let mut files = vec![("verdict.json".to_string(), serde_json::to_string_pretty(&v).unwrap_or_default())];
    // A streamed run prints track.geojson into its file later (write_streamed_files).
    if !streamed && !mc.run0.track.is_empty() {
        files.push(("track.geojson".to_string(), track_geojson(&sc, &mc)?));
    }
    let outcome = Outcome { summary, tables, files };
    Ok(Some(SimulateRun { outcome, scenario: sc, mc, kind, distance, seconds: (t_truth, t_mc), verdict, noise, streamed }))
}

impl SimulateRun {
    /// The printout: scenario, final error, DVL accounting.
    pub fn text(&self) -> String {
        use std::fmt::Write as _;
        let (sc, mc, summary) = (&self.scenario, &self.mc, &self.outcome.summary);
        let g = |k: &str| summary[k].as_f64().unwrap_or(f64::NAN);
        let mut text = String::new();
        let _ = writeln!(
            text,
            "{}: {:.0} s, {:.1} km, {} runs, filter {}",
            sc.name,
            sc.duration(),
            self.distance / 1000.0,
            mc.runs,
            self.kind.name()
        );
        let _ = writeln!(
            text,
            "final horizontal error RMS {} m (filter σ {} m, {}); RMS over time {} m; NEES_H mean {} (2 if consistent)",
            fixed(g("final_horizontal_error_m"), 2),
            fixed(g("final_sigma_horizontal_m"), 2),
            if g("percent_dt_final").is_finite() { format!("{} % of distance", fixed(g("percent_dt_final"), 4)) } else { "% of distance n/a: the vehicle did not move".to_string() },
            fixed(g("rms_horizontal_error_m"), 2),
            fixed(g("nees_horizontal_mean"), 3)
        );
        let c = &mc.counts;
        let _ = writeln!(
            text,
            "DVL pings {} = {} updates + {} rejected + {} without bottom lock + {} dropouts (all runs)",
            c.pings, c.updates, c.rejected, c.no_bottom_lock, c.dropouts
        );
        if let Some(m) = sc_in_motion(mc) {
            let _ = writeln!(
                text,
                "in-motion start: {} of the pings (those of the first {} s) used by the alignment, {} unused (all runs); run 0 heading {:.3}° ± {:.3}° (true {:.3}°); over runs RMS heading error {:.3}°, its σ {:.3}° (RMS), mean (error/σ)² {:.2} (1 if consistent)",
                c.alignment,
                m.0,
                c.unused,
                m.1,
                m.2,
                m.3,
                m.4,
                m.5,
                m.6
            );
        }
        if c.water_updates > 0 {
            let _ = writeln!(text, "of the updates, {} water-track pings (all runs; summary.json `current`: the estimated current against the simulated one)", c.water_updates);
        }
        if c.beam_pings > 0 {
            let _ = writeln!(
                text,
                "DVL pings with too few beams for a velocity {} = {} per-beam updates + {} dropped for too few beams + {} per-beam rejected or failed (all runs)",
                c.beam_pings,
                c.beam_updates,
                c.beam_dropped,
                c.beam_pings.saturating_sub(c.beam_updates + c.beam_dropped)
            );
        }
        if let Some(last) = mc.run0.current.last() {
            let sd = |v: f64| v.max(0.0).sqrt();
            let _ = writeln!(
                text,
                "estimated current at the end (run 0): east {:.3} ± {:.3} m/s, north {:.3} ± {:.3} m/s (simulated {:.3}, {:.3} m/s)",
                last.estimate[0],
                sd(last.covariance[0]),
                last.estimate[1],
                sd(last.covariance[2]),
                last.truth[0],
                last.truth[1]
            );
        }
        if let Some(m) = &mc.aids {
            for (name, t) in [("USBL fixes", &m.usbl), ("GPS fixes", &m.gps), ("beacon ranges", &m.ranges)] {
                if let Some(t) = t {
                    let used = t.by_status.get("updated").copied().unwrap_or(0) + t.by_status.get("forced").copied().unwrap_or(0);
                    let _ = writeln!(
                        text,
                        "{name}: {} = {used} used + {} not used ({} of {} injected outliers, {} good); error before them RMS {:.2} m, max {:.2} m; mean NIS {:.2}",
                        t.emitted,
                        t.emitted - used,
                        t.outliers_rejected,
                        t.outliers_injected,
                        t.good_rejected,
                        t.rms_error_before_m,
                        t.max_error_before_m,
                        t.mean_nis_used
                    );
                }
            }
            if let Some(h) = &m.heading {
                let used = h.emitted - h.not_used;
                let _ = writeln!(
                    text,
                    "headings: {} = {used} used + {} not used; heading error before them RMS {:.3}°, max {:.3}°; mean NIS {:.2}",
                    h.emitted, h.not_used, h.rms_error_before_deg, h.max_error_before_deg, h.mean_nis_used
                );
            }
            let _ = writeln!(text, "horizontal error CEP50 {:.2} m, CEP95 {:.2} m (every epoch of every run)", m.cep50_m, m.cep95_m);
        }
        // The noise self-check (run 0), printed where a suggested σ differs from the declared
        // one by more than the flag ratio.
        for s in self.noise.iter().filter(|s| s.flagged) {
            let _ = writeln!(text, "{} (run 0)", s.line());
        }
        text
    }
}

/// The in-motion start's figures for the text (window, run 0's heading, σ and true heading,
/// the RMS error, RMS σ and mean normalised error² over runs; degrees), if the run had one.
fn sc_in_motion(mc: &McResult) -> Option<(f64, f64, f64, f64, f64, f64, f64)> {
    let (o, a) = (mc.run0.in_motion?, mc.alignment?);
    let deg = 180.0 / std::f64::consts::PI;
    let s = &o.solution;
    Some((s.window, s.heading * deg, s.sigma_heading * deg, o.true_heading.rem_euclid(2.0 * std::f64::consts::PI) * deg, a.rms_error() * deg, a.rms_sigma() * deg, a.mean_z2()))
}

/// summary.json.
pub(crate) fn summarise(sc: &Scenario, mc: &McResult, distance: f64, kind: FilterKind, seed: u64) -> serde_json::Value {
    let last = mc.stats.last().copied().unwrap_or_default();
    let n_ep = mc.stats.len().max(1) as f64;
    let rms_time = (mc.stats.iter().map(|s| s.rms_h().powi(2)).sum::<f64>() / n_ep).sqrt();
    let nees: Vec<f64> = mc.stats.iter().map(|s| s.nees()).filter(|v| v.is_finite()).collect();
    let nees_mean = nees.iter().sum::<f64>() / nees.len().max(1) as f64;
    let nis_all: (f64, u64) = mc.stats.iter().fold((0.0, 0), |(s, n), e| (s + e.sum_nis, n + e.n_nis));
    let final_err = last.rms_h();
    // Five checkpoints at fifths of the run (3000 … 15 000 s for the seed's run, as `auvnav paper`).
    let n = mc.stats.len();
    let cps: Vec<usize> = (1..=5).map(|i| (i * n / 5).max(1) - 1).collect();
    let c = &mc.counts;
    let runs = mc.runs as f64;
    let mut v = json!({
        "scenario": sc.name,
        "description": sc.description,
        "earth": sc.earth,
        "filter": kind.name(),
        "jacobians": sc.filter.jacobians,
        "discretisation": sc.filter.discretisation,
        "error_states": sc.filter.states,
        "runs": mc.runs,
        "seed": seed,
        "imu_rate_hz": 1.0 / sc.dt,
        "dvl_interval_s": sc.dvl.interval,
        "epochs": mc.stats.len(),
        "duration_s": sc.duration(),
        "distance_m": num(distance),
        "final_horizontal_error_m": num(final_err),
        "final_north_error_rms_m": num(last.rms_n()),
        "final_east_error_rms_m": num(last.rms_e()),
        "rms_horizontal_error_m": num(rms_time),
        "final_sigma_horizontal_m": num(last.sigma_h()),
        "percent_dt_final": num(if distance > 0.0 { final_err / distance * 100.0 } else { f64::NAN }),
        "nees_horizontal_mean": num(nees_mean),
        "checkpoints": {
            "times_s": cps.iter().map(|&k| mc.times[k]).collect::<Vec<_>>(),
            "rms_horizontal_m": cps.iter().map(|&k| num(mc.stats[k].rms_h())).collect::<Vec<_>>(),
            "sigma_horizontal_m": cps.iter().map(|&k| num(mc.stats[k].sigma_h())).collect::<Vec<_>>(),
            "nees_horizontal": cps.iter().map(|&k| num(mc.stats[k].nees())).collect::<Vec<_>>(),
        },
        "nis_mean": num(if nis_all.1 > 0 { nis_all.0 / nis_all.1 as f64 } else { f64::NAN }),
        "counts_are": "totals over all runs; *_per_run divide by runs",
        "dvl_pings": c.pings,
        "dvl_updates": c.updates,
        "dvl_rejected": c.rejected,
        "dvl_no_bottom_lock": c.no_bottom_lock,
        "dvl_dropouts": c.dropouts,
        "dvl_outliers_injected": c.outliers_injected,
        "dvl_outliers_rejected": c.outliers_rejected,
        "dvl_failed_updates": c.failed_updates,
        "dvl_unused": c.unused,
        "dvl_updates_per_run": c.updates as f64 / runs,
        "dvl_rejected_per_run": c.rejected as f64 / runs,
        "depth_updates": c.depth_updates,
        "imu": sc.imu,
        "dvl": sc.dvl,
        "depth_sensor": sc.depth,
        "initial_sigma": sc.initial,
    });
    // An in-motion start (only for scenarios with one, so the other summaries are unchanged):
    // run 0's alignment as `process` reports it, against the truth, and the heading errors over
    // the runs against the alignments' own σ.
    if let (Some(m), Some(obj)) = (&sc.in_motion, v.as_object_mut()) {
        let deg = 180.0 / std::f64::consts::PI;
        let run0 = mc.run0.in_motion.map(|o| {
            let a = &o.solution;
            json!({
                "heading_deg": num(a.heading * deg), "sigma_heading_deg": num(a.sigma_heading * deg),
                "sigma_tilt_deg": num(a.sigma_tilt * deg), "window_s": a.window, "dvl_pings": a.pings,
                "residual_rms_mps": num(a.residual_rms),
                "true_heading_deg": num(o.true_heading.rem_euclid(2.0 * std::f64::consts::PI) * deg),
                "heading_error_deg": num(o.heading_error * deg),
            })
        });
        let over = mc.alignment.map(|a| {
            json!({
                "runs": a.n,
                "rms_heading_error_deg": num(a.rms_error() * deg),
                "rms_sigma_heading_deg": num(a.rms_sigma() * deg),
                "mean_normalised_error2": num(a.mean_z2()),
                "mean_normalised_error2_is": "mean over runs of (heading error / the alignment's σ)²: 1 for a consistent σ, within 1 ± 2√(2/runs) (χ²(runs)/runs)",
                "within_2sigma": a.within_2sigma,
            })
        });
        obj.insert("in_motion_alignment".into(), json!({
            "window_s": m.window,
            "predicted_sigma_heading_deg": num(m.predicted_sigma * deg),
            "run0": run0,
            "over_runs": over,
            "dvl_alignment": c.alignment,
            "outputs_start_s": ((m.epochs / sc.output_every + 1) * sc.output_every) as f64 * sc.dvl.interval,
            "note": "the IMU samples and bottom-track pings of the window go to the navigator's in-motion alignment (crate::ins::oba); the filter starts at the window's end from its attitude and σ, the last ping's velocity, and the true position plus the drawn initial position error; the statistics and nav.csv start at the first DVL epoch after the window; initial_sigma's tilt and heading are the alignment's (per run)",
        }));
        if let Some(i) = obj.get_mut("initial_sigma").and_then(|x| x.as_object_mut()) {
            i.insert("tilt".into(), serde_json::Value::Null);
            i.insert("heading".into(), serde_json::Value::Null);
        }
    }
    // The output interval, only when it decimates (so the other summaries are unchanged): the
    // per-epoch statistics and the time averages above are over the output epochs.
    if let (true, Some(obj)) = (sc.output_every > 1, v.as_object_mut()) {
        obj.insert("output_interval_s".into(), json!(sc.dvl.interval * sc.output_every as f64));
    }
    // Fixes and ranges (only for scenarios with them, so the others' summaries are unchanged).
    if let (Some(m), Some(obj)) = (&mc.aids, v.as_object_mut()) {
        let mut fixes = json!({
            "metrics_are": "over all runs; error_before: the forward filter's error (computed − true) just before each measurement; CEP over every DVL epoch against the truth; run0_*: run 0 one by one",
            "metrics": m,
            "usbl": sc.usbl,
            "gps": sc.gps,
            "beacons": sc.beacons,
        });
        // The heading sensor only when there is one (the other summaries unchanged).
        if let (Some(h), Some(f)) = (&sc.heading_sensor, fixes.as_object_mut()) {
            f.insert("heading_sensor".into(), json!({"interval_s": h.interval, "sigma_deg": h.sigma.to_degrees(), "bias_deg": h.bias.to_degrees()}));
        }
        obj.insert("fixes".into(), fixes);
    }
    // Per-beam counts (only for scenarios whose pings lacked beams, so the others' summaries
    // are unchanged).
    if let (true, Some(obj)) = (c.beam_pings > 0, v.as_object_mut()) {
        obj.insert("dvl_beam_pings".into(), json!(c.beam_pings));
        obj.insert("dvl_beam_updates".into(), json!(c.beam_updates));
        obj.insert("dvl_beam_dropped".into(), json!(c.beam_dropped));
    }
    // Water track (only for scenarios with the current states, so the others' summaries are
    // unchanged): run 0's current estimate against the simulated current.
    if let (Some(last), Some(obj)) = (mc.run0.current.last(), v.as_object_mut()) {
        let cur = &mc.run0.current;
        let water: Vec<&closed_loop::CurrentOut> = cur.iter().filter(|o| o.water).collect();
        let rms = |sel: &[&closed_loop::CurrentOut], i: usize| num((sel.iter().map(|o| o.error()[i].powi(2)).sum::<f64>() / sel.len().max(1) as f64).sqrt());
        let all: Vec<&closed_loop::CurrentOut> = cur.iter().collect();
        obj.insert("current".into(), json!({
            "metrics_are": "run 0, at the output epochs; error = estimate − simulated (m/s); water_track: the epochs whose ping was a water-track update",
            "water_updates": c.water_updates,
            "water_updates_per_run": c.water_updates as f64 / runs,
            "final_estimate_mps": [num(last.estimate[0]), num(last.estimate[1])],
            "final_truth_mps": [num(last.truth[0]), num(last.truth[1])],
            "final_sigma_mps": [num(last.covariance[0].max(0.0).sqrt()), num(last.covariance[2].max(0.0).sqrt())],
            "rms_error_mps": [rms(&all, 0), rms(&all, 1)],
            "rms_error_water_track_mps": [rms(&water, 0), rms(&water, 1)],
            "water_track_epochs": water.len(),
            "current": sc.current,
            "water_track": sc.water_track,
        }));
    }
    // Calibration states (a named `filter.states` layout only, so the others' summaries are
    // unchanged): each estimate at the end of the runs against the simulated truth.
    if let (false, Some(obj)) = (mc.calibration.is_empty(), v.as_object_mut()) {
        let rows: Vec<serde_json::Value> = mc
            .calibration
            .iter()
            .map(|c| {
                let (n, nt) = (c.n.max(1) as f64, c.n_truth.max(1) as f64);
                let known = c.n_truth > 0;
                let mean = c.sum_est / n;
                json!({
                    "name": c.name,
                    "unit": c.unit,
                    "runs": c.n,
                    "estimate_mean": num(mean),
                    "estimate_sd": num((c.sum_est2 / n - mean * mean).max(0.0).sqrt()),
                    "truth_mean": num(if known { c.sum_truth / nt } else { f64::NAN }),
                    "error_rms": num(if known { (c.sum_err2 / nt).sqrt() } else { f64::NAN }),
                    "sigma_rms": num((c.sum_var / n).sqrt()),
                    "normalised_error_mean": num(if known { c.sum_z2 / nt } else { f64::NAN }),
                    "within_1sigma": num(if known { c.within[0] as f64 / nt } else { f64::NAN }),
                    "within_2sigma": num(if known { c.within[1] as f64 / nt } else { f64::NAN }),
                })
            })
            .collect();
        obj.insert("calibration".into(), json!({
            "metrics_are": "at the end of each run, over the runs: estimate = the engine's estimated sensor error (output − true) in `unit`; error = estimate − simulated truth (truth null where the simulation does not expose it: the IMU scale factors); sigma_rms = sqrt(mean σ²) of the filter's σ; normalised_error_mean = mean (error/σ)², 1 for a consistent filter; within_kσ = fraction of runs with |error| ≤ kσ (Gaussian: 0.683, 0.954)",
            "dvl_clock_offset_s": sc.dvl_clock_offset,
            "states": rows,
        }));
    }
    // A percentage of no distance is not a number: null, with the reason beside it.
    if let (false, Some(obj)) = (distance > 0.0, v.as_object_mut()) {
        obj.insert("percent_dt_final_note".into(), json!("null: the vehicle did not move (distance 0 m), a percentage of it is not defined"));
    }
    v
}

/// nav.csv: run 0, one row per kept epoch.
fn nav_table(mc: &McResult) -> Table {
    nav_rows_table(&mc.run0.rows)
}

/// nav.csv of these rows.
fn nav_rows_table(rows: &[closed_loop::NavRow]) -> Table {
    let col = |f: &dyn Fn(&closed_loop::NavRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let deg = |f: &dyn Fn(&closed_loop::NavRow) -> f64| rows.iter().map(|r| f(r).to_degrees()).collect::<Vec<f64>>();
    let (d, f, e) = (Style::Fixed(9), Style::Fixed(6), Style::ExpFixed(6));
    let dh = |r: &closed_loop::NavRow| {
        (r.est_euler.0 - r.true_euler.0 + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
    };
    Table::new("nav")
        .num("time_s", Style::Plain, col(&|r| r.out.t))
        .num("lat_est_deg", d, deg(&|r| r.est.lat))
        .num("lon_est_deg", d, deg(&|r| r.est.lon))
        .num("depth_est_m", f, col(&|r| -r.est.h))
        .num("lat_true_deg", d, deg(&|r| r.truth.lat))
        .num("lon_true_deg", d, deg(&|r| r.truth.lon))
        .num("depth_true_m", f, col(&|r| -r.truth.h))
        .num("ve_est_mps", f, col(&|r| r.est.vel.x))
        .num("vn_est_mps", f, col(&|r| r.est.vel.y))
        .num("vu_est_mps", f, col(&|r| r.est.vel.z))
        .num("ve_true_mps", f, col(&|r| r.truth.vel.x))
        .num("vn_true_mps", f, col(&|r| r.truth.vel.y))
        .num("vu_true_mps", f, col(&|r| r.truth.vel.z))
        .num("heading_est_deg", d, deg(&|r| r.est_euler.0))
        .num("pitch_est_deg", d, deg(&|r| r.est_euler.1))
        .num("roll_est_deg", d, deg(&|r| r.est_euler.2))
        .num("heading_true_deg", d, deg(&|r| r.true_euler.0))
        .num("pitch_true_deg", d, deg(&|r| r.true_euler.1))
        .num("roll_true_deg", d, deg(&|r| r.true_euler.2))
        .num("err_north_m", f, col(&|r| r.out.err_n))
        .num("err_east_m", f, col(&|r| r.out.err_e))
        .num("err_horizontal_m", f, col(&|r| r.out.err_n.hypot(r.out.err_e)))
        .num("err_depth_m", f, col(&|r| r.truth.h - r.est.h))
        .num("err_heading_deg", e, deg(&dh))
        .num("sigma_north_m", f, col(&|r| r.out.var_n.sqrt()))
        .num("sigma_east_m", f, col(&|r| r.out.var_e.sqrt()))
        .num("sigma_horizontal_m", f, col(&|r| (r.out.var_n + r.out.var_e).sqrt()))
        .num("sigma_heading_deg", e, deg(&|r| r.var_heading.max(0.0).sqrt()))
        .num("nees_horizontal", f, col(&|r| r.out.nees))
        .num("nis", f, col(&|r| r.out.nis))
        .text("dvl", rows.iter().map(|r| r.out.status.name().to_string()).collect())
}

/// statistics.csv: over runs, per epoch.
/// What the verdict needs of a simulation: pings and updates over all runs, the consistency
/// alarm and the updates accepted after the earliest alarm, the summary's non-finite results.
fn simulate_facts(summary: &serde_json::Value, mc: &McResult) -> crate::report::verdict::RunFacts {
    let keys = ["final_horizontal_error_m", "final_sigma_horizontal_m", "rms_horizontal_error_m", "distance_m"];
    let alarm_at = summary["consistency_monitor"]["earliest_alarm_s"].as_f64();
    crate::report::verdict::RunFacts {
        aiding_name: "DVL pings".into(),
        aiding_read: mc.counts.pings as usize,
        aiding_used: mc.counts.updates as usize,
        consistency_alarm: summary["consistency_alarm"].as_bool().unwrap_or(false),
        // The updates after the earliest alarm (the tally's epoch counts: alarm_at is its time).
        updates_after_alarm: alarm_at.map_or(0, |_| mc.monitor.updates_after_earliest_alarm() as usize),
        non_finite: keys.iter().filter(|k| !summary[**k].is_number()).map(|k| k.to_string()).collect(),
        ..Default::default()
    }
}

/// summary.json's `smoothed` object: the smoothed estimate's RMS, σ and NEES over runs.
fn smoothed_summary(sm: &[closed_loop::EpochStats], mc: &McResult) -> serde_json::Value {
    let n_ep = sm.len().max(1) as f64;
    let nees: Vec<f64> = sm.iter().map(|s| s.nees()).filter(|v| v.is_finite()).collect();
    let last = sm.last().copied().unwrap_or_default();
    json!({
        "rms_horizontal_error_m": num((sm.iter().map(|s| s.rms_h().powi(2)).sum::<f64>() / n_ep).sqrt()),
        "final_horizontal_error_m": num(last.rms_h()),
        "nees_horizontal_mean": num(nees.iter().sum::<f64>() / nees.len().max(1) as f64),
        "max_rms_ratio_smoothed_over_forward": num(sm.iter().zip(&mc.stats).map(|(s, f)| s.rms_h() / f.rms_h()).fold(f64::NAN, f64::max)),
        "store_run0": mc.run0.smoothing,
    })
}

/// Run 0's smoothed positions (lat, lon, rad) at its output epochs: the truth moved by the
/// smoothed error (closed_loop's smoothed errors are (L̂ˢ − L)(R_M + h) north and
/// (λ̂ˢ − λ)(R_N + h) cos L east, inverted here), NaN where the smoother had no epoch.
fn smoothed_positions(sc: &Scenario, mc: &McResult) -> Vec<(f64, f64)> {
    let earth = sc.earth.model();
    mc.run0
        .track
        .iter()
        .zip(&mc.run0.smoothed)
        .map(|(&[_, _, lat, lon, h], s)| {
            let rm = earth.meridian_radius(lat) + h;
            let rn = (earth.transverse_radius(lat) + h) * lat.cos();
            (lat + s.err_n / rm, lon + s.err_e / rn)
        })
        .collect()
}

/// track_smoothed.csv: run 0's RTS-smoothed track at its output epochs.
fn smoothed_track_table(sc: &Scenario, mc: &McResult) -> Table {
    let sm = &mc.run0.smoothed;
    let pos = smoothed_positions(sc, mc);
    let col = |f: &dyn Fn(&closed_loop::EpochOut) -> f64| sm.iter().map(f).collect::<Vec<f64>>();
    let (d, f) = (Style::Fixed(9), Style::Fixed(6));
    Table::new("track_smoothed")
        .num("time_s", Style::Plain, col(&|e| e.t))
        .num_or_blank("lat_smoothed_deg", d, pos.iter().map(|p| p.0.to_degrees()).collect())
        .num_or_blank("lon_smoothed_deg", d, pos.iter().map(|p| p.1.to_degrees()).collect())
        .num_or_blank("err_north_m", f, col(&|e| e.err_n))
        .num_or_blank("err_east_m", f, col(&|e| e.err_e))
        .num_or_blank("err_horizontal_m", f, col(&|e| e.err_n.hypot(e.err_e)))
        .num_or_blank("sigma_north_m", f, col(&|e| e.var_n.sqrt()))
        .num_or_blank("sigma_east_m", f, col(&|e| e.var_e.sqrt()))
        .num_or_blank("nees_horizontal", f, col(&|e| e.nees))
}

/// track.geojson: run 0's true and estimated tracks, and with smoothing the smoothed one
/// (RFC 7946 positions, \[lon, lat\] in degrees), printed position by position
/// (crate::report::track_csv::GeoJsonStream: no per-point JSON value in memory, only the text).
fn track_geojson(sc: &Scenario, mc: &McResult) -> Result<String> {
    let mut g = crate::report::track_csv::GeoJsonStream::in_memory("track.geojson", &track_geojson_props(sc, mc))?;
    track_geojson_positions(&mut g, sc, mc)?;
    g.into_text()
}

/// [`track_geojson`] written to `path` as it is printed (the command's streamed run: the text
/// is never all in memory).
#[cfg(feature = "cli")]
fn write_track_geojson(path: &Path, sc: &Scenario, mc: &McResult) -> Result<()> {
    let mut g = crate::report::track_csv::GeoJsonStream::create(path, &track_geojson_props(sc, mc))?;
    track_geojson_positions(&mut g, sc, mc)?;
    g.finish()
}

/// Whether track.geojson has a smoothed line.
fn geojson_smoothed(mc: &McResult) -> bool {
    mc.smoothed.is_some() && mc.run0.smoothed.len() == mc.run0.track.len()
}

/// track.geojson's lines' properties.
fn track_geojson_props(sc: &Scenario, mc: &McResult) -> Vec<serde_json::Value> {
    let mut props = vec![
        json!({"name": "truth", "scenario": sc.name, "run": 0, "stroke": "#1f77b4"}),
        json!({"name": "SINS/DVL estimate", "scenario": sc.name, "run": 0, "stroke": "#ff7f0e"}),
    ];
    if geojson_smoothed(mc) {
        props.push(json!({"name": "SINS/DVL smoothed (RTS)", "scenario": sc.name, "run": 0, "stroke": "#d62728"}));
    }
    props
}

/// track.geojson's positions, line by line.
fn track_geojson_positions<W: std::io::Write>(g: &mut crate::report::track_csv::GeoJsonStream<W>, sc: &Scenario, mc: &McResult) -> Result<()> {
    let rows = &mc.run0.track;
    for r in rows {
        g.position(r[3].to_degrees(), r[2].to_degrees())?;
    }
    g.next_line()?;
    for r in rows {
        g.position(r[1].to_degrees(), r[0].to_degrees())?;
    }
    if geojson_smoothed(mc) {
        g.next_line()?;
        for (lat, lon) in smoothed_positions(sc, mc).into_iter().filter(|p| p.0.is_finite() && p.1.is_finite()) {
            g.position(lon.to_degrees(), lat.to_degrees())?;
        }
    }
    Ok(())
}

/// The files a streamed run ([`run_streamed`]) leaves out of its outcome, written into `dir`
/// as they are printed (never all their text in memory): statistics.csv, a slice of epochs at a
/// time, and track.geojson, the same bytes as the outcome's.
#[cfg(feature = "cli")]
pub(crate) fn write_streamed_files(dir: &Path, run: &SimulateRun) -> Result<()> {
    if !run.streamed {
        return Ok(());
    }
    let (mc, path) = (&run.mc, dir.join("statistics.csv"));
    let mut w = csv::Writer::from_path(&path).map_err(|e| crate::error::Error::write(&path, e))?;
    w.write_record(stats_table_of(&[], &[]).headers()).map_err(|e| crate::error::Error::write(&path, e))?;
    const SLICE: usize = 4096;
    for a in (0..mc.stats.len()).step_by(SLICE) {
        let b = (a + SLICE).min(mc.stats.len());
        stats_table_of(&mc.times[a..b], &mc.stats[a..b]).append_rows(&mut w, &path)?;
    }
    w.flush().map_err(|e| crate::error::Error::io("write", &path, e))?;
    if !mc.run0.track.is_empty() {
        write_track_geojson(&dir.join("track.geojson"), &run.scenario, mc)?;
    }
    Ok(())
}

fn stats_table(mc: &McResult) -> Table {
    stats_table_of(&mc.times, &mc.stats)
}

/// statistics.csv of the epochs at `times` with the statistics `stats`.
fn stats_table_of(times: &[f64], stats: &[closed_loop::EpochStats]) -> Table {
    let col = |f: &dyn Fn(&closed_loop::EpochStats) -> f64| stats.iter().map(f).collect::<Vec<f64>>();
    let f = Style::Fixed(6);
    Table::new("statistics")
        .num("time_s", Style::Plain, times.to_vec())
        .num("rms_north_m", f, col(&|s| s.rms_n()))
        .num("rms_east_m", f, col(&|s| s.rms_e()))
        .num("rms_horizontal_m", f, col(&|s| s.rms_h()))
        .num("sigma_north_m", f, col(&|s| s.sigma_n()))
        .num("sigma_east_m", f, col(&|s| s.sigma_e()))
        .num("sigma_horizontal_m", f, col(&|s| s.sigma_h()))
        .num("nees_horizontal", f, col(&|s| s.nees()))
        .num("nis", f, col(&|s| s.nis()))
        .num("updates", Style::Plain, col(&|s| s.updates as f64))
        .num("no_bottom_lock", Style::Plain, col(&|s| s.no_lock as f64))
}

#[cfg(feature = "cli")]
/// Bottom-lock losses of run 0 (configured intervals and altitude losses) as time intervals.
fn outage_intervals(sc: &Scenario, mc: &McResult) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    // One output epoch (a DVL epoch unless `[output] interval` decimates them).
    let t_ping = sc.dvl.interval * sc.output_every as f64;
    for e in &mc.run0.epochs {
        if e.status == Status::NoBottomLock {
            let a = e.t - t_ping;
            match out.last_mut() {
                Some(l) if (l.1 - a).abs() < 1e-6 => l.1 = e.t,
                _ => out.push((a, e.t)),
            }
        }
    }
    out
}

/// `position_error.svg` (run 0's error and ±σ, the Monte Carlo RMS, grey where bottom lock
/// was lost) and `track.svg` (run 0's true and estimated track).
#[cfg(feature = "cli")]
pub(crate) fn plot(dir: &Path, run: &SimulateRun) -> Result<()> {
    let shaded = outage_intervals(&run.scenario, &run.mc);
    plot_errors(&dir.join("position_error.svg"), &run.scenario, &run.mc, &shaded, run.kind)?;
    plot_track(&dir.join("track.svg"), &run.scenario, &run.mc)
}

#[cfg(feature = "cli")]
fn plot_errors(path: &Path, sc: &Scenario, mc: &McResult, shaded: &[(f64, f64)], kind: FilterKind) -> Result<()> {
    // At most MAX_DRAWN_POINTS epochs of each line, evenly spaced with the first and the last
    // (the shading is of every epoch): the figure does not grow with the mission.
    let drawn = Thinned::of(0..mc.run0.epochs.len().min(mc.times.len()), MAX_DRAWN_POINTS, |_| false);
    let e = &mc.run0.epochs;
    let of_epochs = |f: &dyn Fn(&closed_loop::EpochOut) -> f64| drawn.iter().map(|&i| f(&e[i])).collect::<Vec<f64>>();
    let of_stats = |f: &dyn Fn(&closed_loop::EpochStats) -> f64| drawn.iter().map(|&i| mc.stats.get(i).map_or(f64::NAN, f)).collect::<Vec<f64>>();
    let t: Vec<f64> = drawn.iter().map(|&i| mc.times[i]).collect();
    let en = of_epochs(&|e| e.err_n);
    let ee = of_epochs(&|e| e.err_e);
    let sn = of_epochs(&|e| e.var_n.sqrt());
    let se = of_epochs(&|e| e.var_e.sqrt());
    let msn: Vec<f64> = sn.iter().map(|v| -v).collect();
    let mse: Vec<f64> = se.iter().map(|v| -v).collect();
    let rms = of_stats(&|s| s.rms_h());
    let sig = of_stats(&|s| s.sigma_h());
    let mut curves = vec![
        Curve { label: "run 0 north error", x: &t, y: &en, color: PALETTE[0], dashed: false },
        Curve { label: "±σ north", x: &t, y: &sn, color: LIGHT[0], dashed: true },
        Curve { label: "", x: &t, y: &msn, color: LIGHT[0], dashed: true },
        Curve { label: "run 0 east error", x: &t, y: &ee, color: PALETTE[1], dashed: false },
        Curve { label: "±σ east", x: &t, y: &se, color: LIGHT[1], dashed: true },
        Curve { label: "", x: &t, y: &mse, color: LIGHT[1], dashed: true },
        Curve { label: "filter σ horizontal", x: &t, y: &sig, color: PALETTE[2], dashed: true },
    ];
    if mc.runs > 1 {
        curves.push(Curve { label: "Monte Carlo RMS horizontal", x: &t, y: &rms, color: PALETTE[3], dashed: false });
    }
    let title = format!("{}: position error, {} filter, {} runs (grey: no bottom lock)", sc.name, kind.name(), mc.runs);
    line_plot(path, &title, "time [s]", "position error [m]", &curves, shaded)?;
    Ok(())
}

#[cfg(feature = "cli")]
fn plot_track(path: &Path, sc: &Scenario, mc: &McResult) -> Result<()> {
    // Run 0's tracks (RunResult::track: kept also when nav.csv was streamed).
    let rows = &mc.run0.track;
    if rows.is_empty() {
        return Ok(());
    }
    let lat0 = sc.trajectory.latitude.si;
    let lon0 = sc.trajectory.longitude.si;
    let earth = sc.earth.model();
    let rm = earth.meridian_radius(lat0);
    let rn = earth.transverse_radius(lat0) * lat0.cos();
    let xy = |lat: f64, lon: f64| ((lon - lon0) * rn, (lat - lat0) * rm);
    // At most MAX_DRAWN_POINTS points a line (evenly spaced, with the first and the last).
    let truth = Thinned::of(std::iter::once((0.0, 0.0)).chain(rows.iter().map(|r| xy(r[2], r[3]))), MAX_DRAWN_POINTS, |_| false);
    let est = Thinned::of(std::iter::once((0.0, 0.0)).chain(rows.iter().map(|r| xy(r[0], r[1]))), MAX_DRAWN_POINTS, |_| false);
    let mut series: Vec<crate::report::plot::TrackSeries> = vec![("true", &truth[..], PALETTE[0]), ("estimated", &est[..], PALETTE[1])];
    // With --smooth, run 0's smoothed track (from its first smoothed epoch).
    let smoothed: Vec<(f64, f64)> = if mc.smoothed.is_some() && mc.run0.smoothed.len() == rows.len() {
        Thinned::of(smoothed_positions(sc, mc).into_iter().filter(|p| p.0.is_finite() && p.1.is_finite()).map(|(a, b)| xy(a, b)), MAX_DRAWN_POINTS, |_| false)
    } else {
        Vec::new()
    };
    if !smoothed.is_empty() {
        series.push(("RTS smoothed", &smoothed[..], PALETTE[3]));
    }
    // Equal scales on both axes (plot::track_plot), so that the shape reads true.
    track_plot(path, &format!("{}: track of run 0", sc.name), &series)?;
    Ok(())
}
