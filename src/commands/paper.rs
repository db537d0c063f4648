//! `auvnav paper`: the seed's simulation, reproduced with statistics.

use crate::analysis::cases::{Case, NoiseCase, Precision};
use crate::commands::options::{runs_bar, MonitorArgs, OutArgs, TuningArgs, SHARD_OUTPUTS};
use crate::filters::FilterKind;
use crate::math::discretize::Discretisation;
use crate::report::api::PaperOptions;
use anyhow::Result;
use clap::Args;

#[derive(Debug, Clone, Args)]
pub(crate) struct PaperArgs {
    /// Scenario: the seed's, or the deliberately ill-conditioned variant of it.
    #[arg(long, value_enum, default_value_t = Case::Seed)]
    pub case: Case,
    /// Parameter set: `printed`, `nominal`, or a TOML file with one set.
    #[arg(long, default_value = "printed")]
    pub params: String,
    /// Noise case.
    #[arg(long, value_enum, default_value_t = NoiseCase::Matched)]
    pub noise: NoiseCase,
    /// In the mis-modelled case, true σ of the gyro drifts, DVL offset and drift angle divided
    /// by the filter's.
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
    pub mismatch_factor: f64,
    /// Filter.
    #[arg(long, value_enum, default_value_t = FilterKind::Conventional)]
    pub filter: FilterKind,
    /// Arithmetic of the filter.
    #[arg(long, value_enum, default_value_t = Precision::F64)]
    pub precision: Precision,
    /// Discretisation of Φ and Q_k.
    #[arg(long, value_enum, default_value_t = Discretisation::Seed)]
    pub discretisation: Discretisation,
    /// Monte Carlo runs.
    #[arg(long, default_value_t = 200, allow_negative_numbers = true)]
    pub runs: usize,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Innovation gate: reject a DVL measurement whose NIS exceeds the χ²(2) quantile of this
    /// probability (e.g. 0.999). Default: no gating.
    #[arg(long)]
    pub gate_probability: Option<f64>,
    /// With --gate-probability: use the measurement after this many consecutive χ² rejections
    /// whatever its NIS, against gate lock-out. Default: no limit.
    #[arg(long, requires = "gate_probability")]
    pub gate_max_rejections: Option<u32>,
    /// Position fixes "INTERVAL,SIGMA" (e.g. "1800 s,5 m"): a fix of σ per horizontal axis
    /// every INTERVAL (a multiple of the filter step). Default: none.
    #[arg(long)]
    pub fixes: Option<String>,
    /// Add the Rauch–Tung–Striebel smoother (summary.json: `sigma_horizontal_smoothed_m`,
    /// `rms_horizontal_smoothed_m`; position_error_smoothed.csv).
    #[arg(long)]
    pub smooth: bool,
    /// Refuse a study whose Monte Carlo would need more CPU time than this (with its unit;
    /// the estimate is an upper bound, crate::report::limits; a shard counts its own runs).
    #[arg(long, default_value = "24 h", allow_hyphen_values = true)]
    pub max_cpu_time: String,
    /// Output folder (default: ./auvnav-out/paper-<case>) and --force.
    #[command(flatten)]
    pub out: OutArgs,
    /// Compute only shard I of N (e.g. 2/8) of the Monte Carlo runs and write its mergeable
    /// statistics (shard.json, partials.bin) to --out; `auvnav merge` combines the N shards.
    #[arg(long)]
    pub shard: Option<String>,
    /// Also write the study's model (Φ_k, Q_k, H_k of every epoch, P₀, R of the filter and of
    /// the truth) to this JSON file, for a peer implementation of the same Monte Carlo
    /// (python/benchmarks/paper_mc.py).
    #[arg(long)]
    pub dump_model: Option<std::path::PathBuf>,
    #[command(flatten)]
    pub tuning: TuningArgs,
    #[command(flatten)]
    pub monitor: MonitorArgs,
}

impl PaperArgs {
    /// The library's options.
    pub(crate) fn options(&self) -> PaperOptions {
        PaperOptions {
            case: self.case,
            params: self.params.clone(),
            noise: self.noise,
            mismatch_factor: self.mismatch_factor,
            filter: self.filter,
            precision: self.precision,
            discretisation: self.discretisation,
            runs: self.runs,
            seed: self.seed,
            gate_probability: self.gate_probability,
            gate_max_rejections: self.gate_max_rejections,
            fixes: self.fixes.clone(),
            smooth: self.smooth,
            tuning: self.tuning.options(),
            monitor: self.monitor.options(),
        }
    }
}

pub(crate) fn run(a: &PaperArgs) -> Result<()> {
    a.out.check()?;
    let spec = a.shard.as_deref().map(|s| crate::report::shard::ShardSpec::parse(s, a.runs)).transpose()?;
    let max_cpu = crate::math::units::parse_option_quantity(&a.max_cpu_time, crate::math::units::Dim::Time, "max-cpu-time")?;
    crate::report::limits::check_paper(&a.options(), crate::report::limits::runs_computed(a.runs, spec.as_ref().map(|s| s.count)), max_cpu)?;
    if let Some(path) = &a.dump_model {
        let dump = crate::report::paper::model_dump(&a.options())?;
        std::fs::write(path, serde_json::to_vec(&dump)?)
            .map_err(|e| anyhow::anyhow!("--dump-model {}: cannot write: {e}", path.display()))?;
    }
    if let Some(spec) = spec {
        let dir = a.out.dir(&format!("paper-shard-{}-of-{}", spec.index, spec.count), &SHARD_OUTPUTS)?;
        let bar = runs_bar(a.runs.div_ceil(spec.count), "Monte Carlo shard");
        let m = crate::report::paper::shard(&a.options(), spec, crate::commands::merge::study_argv(), &dir, &|n| bar.inc(n));
        bar.finish_and_clear();
        println!("{}", crate::commands::merge::wrote_shard(&m?, &dir));
        return Ok(());
    }
    let bar = runs_bar(a.runs, "Monte Carlo");
    let start = std::time::Instant::now();
    let run = crate::report::paper::run(&a.options(), &|n| bar.inc(n));
    bar.finish_and_clear();
    write(run?, &a.out, start)
}

/// `auvnav merge` of shards of `paper` study `a`.
pub(crate) fn merge(a: &PaperArgs, set: crate::report::shard::ShardSet, out: &OutArgs) -> Result<()> {
    let start = std::time::Instant::now();
    let run = crate::report::paper::merge(&a.options(), set, &|_| {})?;
    write(run, out, start)
}

/// Write a finished run's outputs and print its text.
fn write(run: crate::report::paper::PaperRun, out: &OutArgs, start: std::time::Instant) -> Result<()> {
    let elapsed = start.elapsed().as_secs_f64();
    // Every file a paper run may write (the smoothed table only with --smooth).
    let mut names = run.outcome.file_names();
    names.extend(["position_error.svg", "position_error_smoothed.csv"].map(String::from));
    let dir = out.dir(&run.dir_name, &names)?;
    run.outcome.write(&dir)?;
    crate::report::paper::plot(&dir.join("position_error.svg"), &run)?;
    print!("{}", run.text);
    println!("{}", run.wrote(&dir, elapsed));
    Ok(())
}
