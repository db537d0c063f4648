//! `auvnav process logs CONFIG.toml [--out DIR]`: recorded IMU + DVL (+ depth) CSV logs
//! through the one engine (crate::formats::log_source → crate::nav::Navigator), assembled in
//! [`crate::report::process`]: `track.csv` (the common schema, crate::nav::track, with the
//! extra columns `sigma_tilt_east_deg`, `sigma_tilt_north_deg`), `track.geojson`, `track.svg`
//! and `summary.json`.

use anyhow::Result;
use crate::commands::options::OutArgs;
use std::path::Path;

/// Run a process configuration; outputs in `out` (default `./auvnav-out/process-<stem>`; a
/// previous run's are never overwritten, crate::report::out_dir), with `report.html` if
/// `report` and `track_smoothed.csv` if `smooth`.
pub fn run(config: &Path, out: &OutArgs, report: bool, smooth: bool) -> Result<()> {
    out.check()?;
    let bar = crate::commands::options::bytes_bar(format!("process logs {}", config.display()));
    let run = crate::report::process::logs(config, smooth, true);
    bar.finish();
    let run = run?;
    let dir = out.dir(&run.dir_name, &crate::report::RUN_OUTPUTS)?;
    crate::commands::process::finish(&run, &dir, report)
}
