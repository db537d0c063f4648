//! `auvnav process bag BAG --config CONFIG.toml [--out DIR]`: a ROS 2 bag (MCAP file, `.db3`
//! file, or rosbag2 folder with its `metadata.yaml`) through the one engine
//! (crate::formats::rosbag → crate::nav::Navigator): read the configuration, run, write
//! `track.csv` (the common schema, crate::nav::track, with the extra columns
//! `sigma_tilt_east_deg`, `sigma_tilt_north_deg`, as `process logs`), `track.geojson`,
//! `track.svg` and `summary.json` (with the accounting of every configured topic); with
//! `--report`, `report.html` (crate::report::html, as `process logs`). The run, its verdict
//! (exit 3 when it failed) and its noise self-check are `process logs`' (crate::report::process::bag).

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub(crate) struct BagArgs {
    /// The bag: an MCAP file, a rosbag2 SQLite3 `.db3` file, or a rosbag2 folder with its
    /// metadata.yaml.
    #[arg(value_name = "BAG")]
    pub bag: PathBuf,
    /// The configuration file (docs/formats.md, "ROS 2 bags").
    #[arg(long, value_name = "CONFIG.toml")]
    pub config: PathBuf,
    /// Output folder (default ./auvnav-out/bag-<bag stem>) and --force.
    #[command(flatten)]
    pub out: crate::commands::options::OutArgs,
    /// Also write report.html: the run on one self-contained page (docs/report.md).
    #[arg(long)]
    pub report: bool,
}

pub(crate) fn run(a: &BagArgs) -> Result<()> {
    a.out.check()?;
    let bar = crate::commands::options::busy(format!("process bag {}", a.bag.display()));
    let run = crate::report::process::bag(&a.bag, &a.config);
    bar.finish_and_clear();
    let run = run?;
    let dir = a.out.dir(&run.dir_name, &crate::report::RUN_OUTPUTS)?;
    crate::commands::process::finish(&run, &dir, a.report)
}
