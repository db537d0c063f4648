//! `auvnav simulate SCENARIO.toml`: the full nonlinear SINS/DVL simulation and its Monte Carlo.

use crate::commands::options::{runs_bar, OutArgs, SHARD_OUTPUTS};
use crate::report::api::SimulateOptions;
use crate::sim::scenario::Scenario;
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;

#[derive(Debug, Clone, Args)]
pub(crate) struct SimulateArgs {
    /// Scenario file (see scenarios/ and docs/simulation.md).
    pub scenario: PathBuf,
    /// Monte Carlo runs.
    #[arg(long, default_value_t = 20)]
    pub runs: usize,
    /// Random seed; run r uses ChaCha8 streams 4r … 4r+3 of it.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Filter (overrides the scenario's `filter.kind`).
    #[arg(long)]
    pub filter: Option<String>,
    /// Where the filter's Jacobians are evaluated: estimate | fej | oc (overrides the
    /// scenario's `filter.jacobians`; docs/simulation.md, "EKF inconsistency").
    #[arg(long)]
    pub jacobians: Option<String>,
    /// Refuse a study whose Monte Carlo would need more CPU time than this (with its unit;
    /// the estimate is an upper bound, crate::report::limits; a shard counts its own runs).
    #[arg(long, default_value = "24 h", allow_hyphen_values = true)]
    pub max_cpu_time: String,
    /// Output folder (default: ./auvnav-out/simulate-<scenario>) and --force.
    #[command(flatten)]
    pub out: OutArgs,
    /// Run the RTS smoother after every run: summary.json gains `smoothed`, and
    /// statistics_smoothed.csv and track_smoothed.csv (run 0) are written, the smoothed track
    /// also in track.geojson and track.svg (docs/smoother.md).
    #[arg(long)]
    pub smooth: bool,
    #[command(flatten)]
    pub monitor: crate::commands::options::MonitorArgs,
    /// Also write report.html: run 0 and the Monte Carlo on one self-contained page
    /// (docs/report.md).
    #[arg(long)]
    pub report: bool,
    /// Compute only shard I of N (e.g. 2/8) of the runs and write its mergeable statistics
    /// (shard.json, partials.bin) to --out; `auvnav merge` combines the N shards.
    #[arg(long)]
    pub shard: Option<String>,
}

pub(crate) fn run(a: &SimulateArgs) -> Result<()> {
    let sc = Scenario::from_file(&a.scenario)?;
    let opts = a.options();
    a.out.check()?;
    let spec = a.shard.as_deref().map(|s| crate::report::shard::ShardSpec::parse(s, a.runs)).transpose()?;
    let max_cpu = crate::math::units::parse_option_quantity(&a.max_cpu_time, crate::math::units::Dim::Time, "max-cpu-time")?;
    crate::report::limits::check_simulate(&sc, crate::report::limits::runs_computed(a.runs, spec.as_ref().map(|s| s.count)), max_cpu)?;
    if let Some(spec) = spec {
        let text = std::fs::read_to_string(&a.scenario).with_context(|| format!("cannot read {}", a.scenario.display()))?;
        let dir = a.out.dir(&format!("simulate-{}-shard-{}-of-{}", sc.name, spec.index, spec.count), &SHARD_OUTPUTS)?;
        let bar = runs_bar(a.runs.div_ceil(spec.count), "simulate shard");
        let m = crate::report::simulate::shard(sc, &text, &opts, spec, crate::commands::merge::study_argv(), &dir, &|n| bar.inc(n));
        bar.finish_and_clear();
        println!("{}", crate::commands::merge::wrote_shard(&m?, &dir));
        return Ok(());
    }
    let bar = runs_bar(a.runs, "simulate");
    // nav.csv is written row by row as run 0 runs (memory independent of the mission's
    // length), so the folder is made first; the report page gets run 0's rows thinned.
    crate::report::simulate::validate(&sc, &opts)?;
    let text = if a.report { std::fs::read_to_string(&a.scenario).with_context(|| format!("cannot read {}", a.scenario.display()))? } else { String::new() };
    let dir = a.out.dir(&format!("simulate-{}", sc.name), &SIMULATE_OUTPUTS)?;
    let run = crate::report::simulate::run_streamed(sc, &opts, &dir.join("nav.csv"), a.report, &|n| bar.inc(n));
    bar.finish_and_clear();
    write(a, run?, &dir, &text)
}

/// Every file a simulate run may write (the smoothed table only with --smooth, the page only
/// with --report).
const SIMULATE_OUTPUTS: [&str; 10] = [
    "summary.json",
    "nav.csv",
    "statistics.csv",
    "statistics_smoothed.csv",
    "track_smoothed.csv",
    "verdict.json",
    "position_error.svg",
    "track.svg",
    "track.geojson",
    "report.html",
];

/// The files of a finished run and every other a simulate run may write.
fn output_names(run: &crate::report::simulate::SimulateRun) -> Vec<String> {
    let mut names = run.outcome.file_names();
    names.extend(SIMULATE_OUTPUTS.map(String::from));
    names
}

impl SimulateArgs {
    /// The library's options.
    fn options(&self) -> SimulateOptions {
        SimulateOptions { runs: self.runs, seed: self.seed, filter: self.filter.clone(), jacobians: self.jacobians.clone(), smooth: self.smooth, monitor: self.monitor.options() }
    }
}

/// `auvnav merge` of shards of the `simulate` study `a`: the scenario is the text the shards
/// recorded.
pub(crate) fn merge(a: &SimulateArgs, set: crate::report::shard::ShardSet, out: &OutArgs) -> Result<()> {
    let text = set.manifest.inputs.iter().find(|(k, _)| k == "scenario").map(|(_, t)| t.clone()).unwrap_or_default();
    let name = a.scenario.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let sc = Scenario::from_str(&text, &name).with_context(|| format!("in the scenario recorded by the shards ({})", a.scenario.display()))?;
    let run = crate::report::simulate::merge(sc, &a.options(), set)?;
    let dir = out.dir(&format!("simulate-{}", run.scenario.name), &output_names(&run))?;
    write(a, run, &dir, &text)
}

/// Write a finished run's outputs (and report page), print its text, exit by its verdict.
fn write(a: &SimulateArgs, run: crate::report::simulate::SimulateRun, dir: &std::path::Path, scenario_text: &str) -> Result<()> {
    let dir = dir.to_path_buf();
    run.outcome.write(&dir)?;
    crate::report::simulate::write_streamed_files(&dir, &run)?;
    crate::report::simulate::plot(&dir, &run)?;
    if a.report {
        let page = crate::report::html::ReportPage::from_simulation(&run.scenario, &run.mc, &run.outcome.summary, &a.scenario.display().to_string(), scenario_text);
        crate::report::html::write_report(&dir, &page)?;
    }
    let (t_truth, t_mc) = run.seconds;
    // Written in one piece, ignoring a closed pipe (`auvnav simulate … | head`) rather than panicking.
    let text = format!("{}wrote {} (truth {t_truth:.2} s, runs {t_mc:.2} s)\n", run.text(), dir.display());
    let _ = std::io::Write::write_all(&mut std::io::stdout(), text.as_bytes());
    for r in &run.verdict.reasons {
        eprintln!("warning: {r}");
    }
    crate::commands::options::verdict_exit(&run.verdict)
}
