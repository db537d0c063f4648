//! `auvnav identify`: which of the seed model's noise levels can one run's DVL record reveal?
//! The analysis is [`crate::analysis::identify_seed`], its outputs [`crate::report::identify`];
//! this module parses the options, writes and prints.

use crate::analysis::cases::NoiseCase;
use crate::math::discretize::Discretisation;
use crate::report::api::IdentifyOptions;
use anyhow::Result;
use clap::Args;

#[derive(Debug, Clone, Args)]
pub(crate) struct IdentifyArgs {
    /// Parameter set: `printed`, `nominal`, or a TOML file with one set.
    #[arg(long, default_value = "printed")]
    pub params: String,
    /// Evaluation point: the filter's own noise (matched) or the seed's mis-modelled truth
    /// (gains stay the nominal filter's; the Fisher information is taken at the truth).
    #[arg(long, value_enum, default_value_t = NoiseCase::Matched)]
    pub noise: NoiseCase,
    /// In the mis-modelled case, true σ of gyro drifts, DVL offset and drift angle divided by
    /// the filter's.
    #[arg(long, default_value_t = 3.0)]
    pub mismatch_factor: f64,
    /// Discretisation of Φ and Q_k.
    #[arg(long, value_enum, default_value_t = Discretisation::Seed)]
    pub discretisation: Discretisation,
    /// Output folder (default: ./auvnav-out/identify-<params>-<noise>) and --force.
    #[command(flatten)]
    pub out: crate::commands::options::OutArgs,
}

pub(crate) fn run(a: &IdentifyArgs) -> Result<()> {
    let opts = IdentifyOptions { params: a.params.clone(), noise: a.noise, mismatch_factor: a.mismatch_factor, discretisation: a.discretisation };
    a.out.check()?;
    let start = std::time::Instant::now();
    let bar = crate::commands::options::busy("identify: Fisher information of the DVL record");
    let run = crate::report::identify::run(&opts);
    bar.finish_and_clear();
    let run = run?;
    let elapsed = start.elapsed().as_secs_f64();
    let dir = a.out.dir(&run.dir_name, &run.outcome.file_names())?;
    run.outcome.write(&dir)?;
    print!("{}", run.text);
    println!("wrote {} ({elapsed:.2} s)", dir.display());
    Ok(())
}
