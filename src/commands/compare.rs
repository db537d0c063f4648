//! `auvnav compare`: every filter on the same case and random numbers; the comparison is
//! [`crate::report::compare`], this module parses the options, writes and plots.

use crate::analysis::cases::Precision;
use crate::commands::options::{MonitorArgs, OutArgs, TuningArgs, SHARD_OUTPUTS};
use crate::math::discretize::Discretisation;
use crate::report::api::{CompareCase, CompareOptions};
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

#[derive(Debug, Clone, Args)]
pub(crate) struct CompareArgs {
    #[arg(long, value_enum, default_value_t = CompareCase::Seed)]
    pub case: CompareCase,
    /// Parameter set of the seed cases: `printed`, `nominal`, or a TOML file.
    #[arg(long, default_value = "printed")]
    pub params: String,
    /// In the mis-modelled seed case, true σ of gyro drifts, DVL offset and drift angle divided
    /// by the filter's.
    #[arg(long, default_value_t = 3.0)]
    pub mismatch_factor: f64,
    /// Discretisation of Φ and Q_k (seed cases).
    #[arg(long, value_enum, default_value_t = Discretisation::Seed)]
    pub discretisation: Discretisation,
    /// Arithmetic of the filters.
    #[arg(long, value_enum, default_value_t = Precision::F64)]
    pub precision: Precision,
    /// Monte Carlo runs.
    #[arg(long, default_value_t = 200)]
    pub runs: usize,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A scenario file of the full nonlinear simulation (see scenarios/): every filter runs
    /// the closed loop on it with the same sensor noise; replaces `--case`.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Output folder (default: ./auvnav-out/compare-<case>) and --force.
    #[command(flatten)]
    pub out: OutArgs,
    /// Compute only shard I of N (e.g. 2/8) of every filter's Monte Carlo runs (seed cases,
    /// --scenario) and
    /// write their mergeable statistics to --out; `auvnav merge` combines the N shards.
    #[arg(long)]
    pub shard: Option<String>,
    #[command(flatten)]
    pub tuning: TuningArgs,
    #[command(flatten)]
    pub monitor: MonitorArgs,
    /// Refuse a study whose Monte Carlo would need more CPU time than this (with its unit;
    /// the estimate is an upper bound over every filter, crate::report::limits; a shard counts
    /// its own runs).
    #[arg(long, default_value = "24 h", allow_hyphen_values = true)]
    pub max_cpu_time: String,
}

impl CompareArgs {
    /// The library's options.
    fn options(&self) -> CompareOptions {
        CompareOptions {
            case: self.case,
            params: self.params.clone(),
            mismatch_factor: self.mismatch_factor,
            discretisation: self.discretisation,
            precision: self.precision,
            runs: self.runs,
            seed: self.seed,
            scenario: self.scenario.clone(),
            tuning: self.tuning.options(),
            monitor: self.monitor.options(),
        }
    }
}

pub(crate) fn run(a: &CompareArgs) -> Result<()> {
    let opts = a.options();
    a.out.check()?;
    let spec = a.shard.as_deref().map(|s| crate::report::shard::ShardSpec::parse(s, a.runs)).transpose()?;
    let max_cpu = crate::math::units::parse_option_quantity(&a.max_cpu_time, crate::math::units::Dim::Time, "max-cpu-time")?;
    crate::report::limits::check_compare(&opts, crate::report::limits::runs_computed(a.runs, spec.as_ref().map(|s| s.count)), max_cpu)?;
    if let Some(spec) = spec {
        let dir = a.out.dir(&format!("compare-shard-{}-of-{}", spec.index, spec.count), &SHARD_OUTPUTS)?;
        let m = crate::report::compare::shard(&opts, spec, crate::commands::merge::study_argv(), &dir)?;
        println!("{}", crate::commands::merge::wrote_shard(&m, &dir));
        return Ok(());
    }
    // A spinner with the elapsed time between the per-filter lines (a comparison takes minutes).
    let bar = crate::commands::options::busy("compare: Monte Carlo of every filter");
    let run = crate::report::compare::run(&opts, &mut |text| bar.suspend(|| print!("{text}")));
    bar.finish_and_clear();
    write(run?, &a.out)
}

/// `auvnav merge` of shards of the comparison `a`.
pub(crate) fn merge(a: &CompareArgs, set: crate::report::shard::ShardSet, out: &OutArgs) -> Result<()> {
    let run = crate::report::compare::merge(&a.options(), set, &mut |text| print!("{text}"))?;
    write(run, out)
}

fn write(run: crate::report::compare::CompareRun, out: &OutArgs) -> Result<()> {
    let mut names = run.outcome.file_names();
    names.extend(run.figures.iter().map(|f| f.0.clone()));
    let dir = out.dir(&run.dir_name, &names)?;
    run.outcome.write(&dir)?;
    for (file, title, rows, huang) in &run.figures {
        crate::report::compare::plot(&dir.join(file), title, rows, *huang)?;
    }
    print!("{}", run.text);
    println!("wrote {}", dir.display());
    Ok(())
}
