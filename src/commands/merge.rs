//! `auvnav merge DIR... --out DIR`: combine the shards of a `paper`, `simulate` or `compare`
//! study (written with `--shard I/N`) into the outputs one process running every run writes
//! ([`crate::report::shard`], docs/scaling.md).

use crate::report::shard::{Manifest, ShardSet};
use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Args)]
pub(crate) struct MergeArgs {
    /// The shard folders (any order; each of the study's N shards exactly once).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder of the merged study. One that holds a previous run's outputs is never
    /// overwritten: the outputs go to <folder>-2, -3, … (named on stderr) unless --force.
    #[arg(long)]
    pub out: PathBuf,
    /// Write into --out even when it holds a previous run's outputs: the files of the names
    /// the study writes are removed first; files of other names are kept.
    #[arg(long)]
    pub force: bool,
}

/// The study's command line as the shards recorded it.
#[derive(Debug, Parser)]
#[command(name = "auvnav")]
struct Study {
    #[command(subcommand)]
    command: StudyCommand,
}

#[derive(Debug, Subcommand)]
enum StudyCommand {
    Paper(crate::commands::paper::PaperArgs),
    Simulate(crate::commands::simulate::SimulateArgs),
    Compare(crate::commands::compare::CompareArgs),
}

/// The study's arguments after the subcommand, without `--shard`, `--out`, `--max-cpu-time`
/// (and their values) and `--force`, which say where and how one process runs, not what the
/// study is: what the shard records and the merge runs again (a shard re-run with `--force`
/// records the same line as the others).
pub(crate) fn study_argv() -> Vec<String> {
    let mut out = Vec::new();
    let mut args = std::env::args().skip(2);
    while let Some(a) = args.next() {
        if a == "--shard" || a == "--out" || a == "--max-cpu-time" {
            args.next();
        } else if !(a.starts_with("--shard=") || a.starts_with("--out=") || a.starts_with("--max-cpu-time=") || a == "--force") {
            out.push(a);
        }
    }
    out
}

/// The line a shard prints.
pub(crate) fn wrote_shard(m: &Manifest, dir: &Path) -> String {
    format!("wrote shard {}/{} of {} runs to {} ({} chunk records, {} bytes); combine with `auvnav merge`", m.shard, m.shards, m.runs, dir.display(), m.records, m.bytes)
}

pub(crate) fn run(a: &MergeArgs) -> Result<()> {
    let out = crate::commands::options::OutArgs { out: Some(a.out.clone()), force: a.force };
    out.check()?;
    let set = ShardSet::open(&a.dirs)?;
    let m = &set.manifest;
    let argv = ["auvnav".to_string(), m.command.clone()].into_iter().chain(m.argv.iter().cloned());
    let study = Study::try_parse_from(argv)
        .with_context(|| format!("{}: the recorded arguments `{} {}` do not parse", a.dirs[0].display(), m.command, m.argv.join(" ")))?;
    match study.command {
        StudyCommand::Paper(p) => crate::commands::paper::merge(&p, set, &out),
        StudyCommand::Simulate(s) => crate::commands::simulate::merge(&s, set, &out),
        StudyCommand::Compare(c) => crate::commands::compare::merge(&c, set, &out),
    }
}
