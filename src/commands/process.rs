//! `auvnav process`: navigate from recorded or live data, one sub-command per source, each
//! with only the options that apply to it:
//!
//! - `process logs CONFIG.toml [--out DIR]`: IMU + DVL (+ depth) CSV logs through the SINS/DVL
//!   filter (commands::logs);
//! - `process pd0 FILE [DR options] [--max-speed …] [--max-gap …] [--out DIR]`: dead reckoning
//!   from a DVL with its own compass, compared with the file's GPS (this module);
//! - `process waterlinked (--file F | --tcp HOST:PORT) [--duration …] [--idle-timeout …]
//!   [--max-attitude-age …] [DR options] [--out DIR]` (commands::waterlinked).
//!
//! The old spellings still run, with a note naming the new one on stderr: `process CONFIG.toml`
//! is `process logs CONFIG.toml` (silently: it is the documented shorthand), `--pd0 FILE` is
//! `process pd0 FILE`, `--waterlinked HOST:PORT` is `process waterlinked --tcp HOST:PORT`,
//! `--waterlinked-file F` is `process waterlinked --file F`. The old command line is rewritten
//! to the new one and parsed again, so an option that does not apply to the mode is refused
//! there too (exit 2, naming it).
//!
//! Outputs of `process pd0` in DIR: `summary.json`, `track.csv` (the common schema plus
//! [`crate::formats::pd0::source::EXTRAS`]), `gps_error.csv`, `track.geojson`, `track.svg`;
//! they are assembled in [`crate::report::process`].

use crate::filters::FilterKind;
use crate::report::api::{DrOptions, Pd0ProcessOptions};
use crate::commands::options::OutArgs;
use crate::report::RUN_OUTPUTS;
use anyhow::{anyhow, bail, Result};
use clap::{Args, Parser, Subcommand};
use std::ffi::OsString;
use std::path::PathBuf;

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub(crate) struct ProcessArgs {
    #[command(subcommand)]
    pub mode: Option<Mode>,
    /// Shorthand of `auvnav process logs CONFIG.toml`.
    #[arg(value_name = "CONFIG.toml")]
    pub config: Option<PathBuf>,
    /// Output folder and --force (with CONFIG.toml).
    #[command(flatten)]
    pub out: OutArgs,
    #[command(flatten)]
    pub legacy: LegacyArgs,
}

#[derive(Debug, Subcommand)]
pub(crate) enum Mode {
    /// IMU + DVL (+ depth) CSV logs described by a configuration file (docs/formats.md):
    /// coarse alignment or given attitude, then the closed-loop SINS/DVL filter.
    Logs(LogsArgs),
    /// A PD0 file from a DVL with its own compass: dead reckoning from its heading and bottom
    /// track; GPS in the file (WinRiver II) is used only as the reference.
    Pd0(Pd0ProcessArgs),
    /// A Water Linked DVL, live from its JSON TCP port or from a recording of that stream:
    /// dead reckoning as its reports arrive.
    Waterlinked(WaterlinkedArgs),
    /// A ROS 2 bag (MCAP, or SQLite3 with its metadata.yaml) with the topics named in a
    /// configuration file (docs/formats.md, "ROS 2 bags"): the SINS/DVL filter, as `logs`.
    Bag(crate::commands::bag::BagArgs),
}

#[derive(Debug, Args)]
pub(crate) struct LogsArgs {
    /// The configuration file (docs/formats.md, "CSV logs").
    #[arg(value_name = "CONFIG.toml")]
    pub config: PathBuf,
    /// Output folder (default ./auvnav-out/process-<config stem>) and --force.
    #[command(flatten)]
    pub out: OutArgs,
    /// Also write report.html: the run on one self-contained page (docs/report.md).
    #[arg(long)]
    pub report: bool,
    /// Also write the RTS-smoothed track, track_smoothed.csv (docs/smoother.md).
    #[arg(long)]
    pub smooth: bool,
}

/// The dead-reckoning options shared by the modes that dead-reckon a DVL with its own compass.
#[derive(Debug, Clone, Args)]
pub struct DrArgs {
    /// Magnetic declination added to the heading, degrees, east positive (PD0 default: the World
    /// Magnetic Model's at the start position and the file's date; otherwise 0).
    #[arg(long, allow_negative_numbers = true)]
    pub declination: Option<f64>,
    /// Start latitude, degrees (PD0: only used when the file has no GPS; default 0).
    #[arg(long, allow_negative_numbers = true)]
    pub start_lat: Option<f64>,
    /// Start longitude, degrees (PD0: only used when the file has no GPS; default 0).
    #[arg(long, allow_negative_numbers = true)]
    pub start_lon: Option<f64>,
    /// Bottom-track velocity noise, 1σ per axis, with its unit.
    #[arg(long, default_value = "0.03 m/s", allow_hyphen_values = true)]
    pub bt_noise: String,
    /// Heading noise, 1σ, with its unit.
    #[arg(long, default_value = "1 deg", allow_hyphen_values = true)]
    pub heading_noise: String,
    /// Unmodelled acceleration, 1σ over one second (the white-acceleration PSD is its square
    /// times 1 s), with its unit.
    #[arg(long, default_value = "0.1 m/s^2", allow_hyphen_values = true)]
    pub accel_noise: String,
    /// Form of the Kalman filter's covariance update.
    #[arg(long, value_enum, default_value_t = FilterKind::Joseph)]
    pub filter: FilterKind,
}

#[derive(Debug, Args)]
pub(crate) struct Pd0ProcessArgs {
    /// A Teledyne RDI PD0 file (e.g. *.PD0, *.000, *.ENR).
    pub file: PathBuf,
    #[command(flatten)]
    pub dr: DrArgs,
    /// Speeds above this are out of physical range for the vehicle: the ping is rejected.
    #[arg(long, default_value = "10 m/s", allow_hyphen_values = true)]
    pub max_speed: String,
    /// An interval longer than this without a measured velocity (no ensemble, or no bottom
    /// lock) is a gap: dead reckoning stops across it instead of inventing a track, and the
    /// gap is listed with its cause.
    #[arg(long, default_value = "30 s", allow_hyphen_values = true)]
    pub max_gap: String,
    /// Give up on the file as not (or no longer) PD0 after this many bytes without a
    /// checksum-valid ensemble, at the start or after the last valid one: a data size with
    /// its unit (64 KiB … 1 TiB), or `none` to read to the end whatever it holds.
    #[arg(long, default_value = crate::formats::bounded::DEFAULT_SCAN_LIMIT_TEXT, allow_hyphen_values = true)]
    pub scan_limit: String,
    /// Output folder (default ./auvnav-out/process-<file stem>) and --force.
    #[command(flatten)]
    pub out: OutArgs,
    /// Also write report.html: the run on one self-contained page (docs/report.md).
    #[arg(long)]
    pub report: bool,
}

/// What a live run writes on stdout for other programs, one line per track row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum StreamFormat {
    /// A JSON object per line: time_s, lat_deg, lon_deg, east_m, north_m, sigma_east_m,
    /// sigma_north_m, status.
    Json,
    /// An NMEA 0183 GGA sentence per row (fix quality 6, dead reckoning).
    Gga,
}

#[derive(Debug, Args)]
pub(crate) struct WaterlinkedArgs {
    /// A recording of a Water Linked DVL's JSON stream (one report per line).
    #[arg(long, value_name = "FILE", required_unless_present = "tcp", conflicts_with = "tcp")]
    pub file: Option<PathBuf>,
    /// Live: connect to the DVL's JSON TCP port (HOST:PORT, the DVL serves 16171) and
    /// dead-reckon as its reports arrive, until it closes the connection (or --duration).
    #[arg(long, value_name = "HOST:PORT", required_unless_present = "file")]
    pub tcp: Option<String>,
    /// Live: stop after this long (with its unit, e.g. "10 min"); default: until the stream
    /// ends.
    #[arg(long, conflicts_with = "file", allow_hyphen_values = true)]
    pub duration: Option<String>,
    /// Live: stop when no data arrived for this long (default 10 s).
    #[arg(long, conflicts_with = "file", allow_hyphen_values = true)]
    pub idle_timeout: Option<String>,
    /// Live: when the stream is lost (the DVL closes or drops the connection, or is silent
    /// for --idle-timeout), connect again, waiting 0.5 s, 1 s, 2 s, … (at most 10 s) between
    /// tries; the time without data is a gap of cause "connection lost".
    #[arg(long, conflicts_with = "file")]
    pub reconnect: bool,
    /// Live with --reconnect: give up when this long has passed since the last track row
    /// (default 1 min), connected or not (a peer that accepts and stays silent ends too).
    #[arg(long, requires = "reconnect", allow_hyphen_values = true)]
    pub reconnect_for: Option<String>,
    /// Live: also write each track row on stdout (flushed per line) for other programs.
    #[arg(long, value_enum, conflicts_with = "file")]
    pub stream: Option<StreamFormat>,
    /// A velocity report uses the latest position_local attitude only if it is at most this
    /// far from it in time.
    #[arg(long, default_value = "2 s", allow_hyphen_values = true)]
    pub max_attitude_age: String,
    /// An interval longer than this without a measured velocity (no report, no bottom lock,
    /// a lost connection) is a gap: dead reckoning stops across it, the gap is listed with
    /// its cause.
    #[arg(long, default_value = "30 s", allow_hyphen_values = true)]
    pub max_gap: String,
    /// Give up on the stream as not (or no longer) a Water Linked DVL's after this many bytes
    /// without a decodable report, at the start or after the last one: a data size with its
    /// unit (64 KiB … 1 TiB), or `none` to read on whatever it holds.
    #[arg(long, default_value = crate::formats::bounded::DEFAULT_SCAN_LIMIT_TEXT, allow_hyphen_values = true)]
    pub scan_limit: String,
    #[command(flatten)]
    pub dr: DrArgs,
    /// Output folder (default ./auvnav-out/process-<file stem> or live-<host_port>) and
    /// --force.
    #[command(flatten)]
    pub out: OutArgs,
    /// Also write report.html: the run on one self-contained page (docs/report.md).
    #[arg(long)]
    pub report: bool,
}

/// The options of the old single-command spelling (hidden): recognised so that the old command
/// line can be rewritten to the new one and parsed again.
#[derive(Debug, Default, Args)]
pub(crate) struct LegacyArgs {
    #[arg(long, hide = true)]
    pub pd0: Option<PathBuf>,
    #[arg(long, hide = true)]
    pub waterlinked: Option<String>,
    #[arg(long, hide = true)]
    pub waterlinked_file: Option<PathBuf>,
    #[arg(long = "duration", hide = true, allow_hyphen_values = true)]
    pub duration: Option<String>,
    #[arg(long = "idle-timeout", hide = true, allow_hyphen_values = true)]
    pub idle_timeout: Option<String>,
    #[arg(long = "max-attitude-age", hide = true, allow_hyphen_values = true)]
    pub max_attitude_age: Option<String>,
    #[arg(long = "declination", hide = true, allow_hyphen_values = true)]
    pub declination: Option<String>,
    #[arg(long = "start-lat", hide = true, allow_hyphen_values = true)]
    pub start_lat: Option<String>,
    #[arg(long = "start-lon", hide = true, allow_hyphen_values = true)]
    pub start_lon: Option<String>,
    #[arg(long = "bt-noise", hide = true, allow_hyphen_values = true)]
    pub bt_noise: Option<String>,
    #[arg(long = "heading-noise", hide = true, allow_hyphen_values = true)]
    pub heading_noise: Option<String>,
    #[arg(long = "accel-noise", hide = true, allow_hyphen_values = true)]
    pub accel_noise: Option<String>,
    #[arg(long = "max-speed", hide = true, allow_hyphen_values = true)]
    pub max_speed: Option<String>,
    #[arg(long = "max-gap", hide = true, allow_hyphen_values = true)]
    pub max_gap: Option<String>,
    #[arg(long = "filter", hide = true, allow_hyphen_values = true)]
    pub filter: Option<String>,
}

/// The new command line of an old-spelling `process` invocation (without `auvnav process`),
/// and the note naming the new spelling (None for the `CONFIG.toml` shorthand).
pub(crate) fn rewrite_legacy(a: &ProcessArgs) -> Result<(Vec<OsString>, Option<String>)> {
    let l = &a.legacy;
    let given = [a.config.is_some(), l.pd0.is_some(), l.waterlinked.is_some(), l.waterlinked_file.is_some()];
    if given.iter().filter(|&&g| g).count() > 1 {
        bail!("give only one of: `auvnav process logs CONFIG.toml`, `auvnav process pd0 FILE`, `auvnav process waterlinked --tcp HOST:PORT`, `auvnav process waterlinked --file FILE`");
    }
    let mut argv: Vec<OsString> = Vec::new();
    let note = if let Some(c) = &a.config {
        argv.extend(["logs".into(), c.clone().into()]);
        None
    } else if let Some(f) = &l.pd0 {
        argv.extend(["pd0".into(), f.clone().into()]);
        Some("`auvnav process --pd0 FILE` is now `auvnav process pd0 FILE`")
    } else if let Some(h) = &l.waterlinked {
        argv.extend(["waterlinked".into(), "--tcp".into(), h.into()]);
        Some("`auvnav process --waterlinked HOST:PORT` is now `auvnav process waterlinked --tcp HOST:PORT`")
    } else if let Some(f) = &l.waterlinked_file {
        argv.extend(["waterlinked".into(), "--file".into(), f.clone().into()]);
        Some("`auvnav process --waterlinked-file FILE` is now `auvnav process waterlinked --file FILE`")
    } else {
        bail!(
            "nothing to process: use `auvnav process logs CONFIG.toml`, `auvnav process pd0 FILE` or `auvnav process waterlinked (--file FILE | --tcp HOST:PORT)` (see `auvnav process --help`)"
        );
    };
    let opts = [
        ("duration", &l.duration),
        ("idle-timeout", &l.idle_timeout),
        ("max-attitude-age", &l.max_attitude_age),
        ("declination", &l.declination),
        ("start-lat", &l.start_lat),
        ("start-lon", &l.start_lon),
        ("bt-noise", &l.bt_noise),
        ("heading-noise", &l.heading_noise),
        ("accel-noise", &l.accel_noise),
        ("max-speed", &l.max_speed),
        ("max-gap", &l.max_gap),
        ("filter", &l.filter),
    ];
    for (name, v) in opts {
        if let Some(v) = v {
            argv.push(format!("--{name}={v}").into());
        }
    }
    if let Some(o) = &a.out.out {
        let mut s = OsString::from("--out=");
        s.push(o);
        argv.push(s);
    }
    if a.out.force {
        argv.push("--force".into());
    }
    Ok((argv, note.map(str::to_string)))
}

/// Parses a rewritten command line.
#[derive(Debug, Parser)]
#[command(name = "auvnav process")]
struct Reparse {
    #[command(subcommand)]
    mode: Mode,
}

/// Parse the new-spelling command line `argv` (after `auvnav process`); a clap error becomes
/// this command's error with clap's message.
pub(crate) fn parse_mode(argv: &[OsString]) -> Result<Mode> {
    let full = std::iter::once(OsString::from("auvnav process")).chain(argv.iter().cloned());
    match Reparse::try_parse_from(full) {
        Ok(r) => Ok(r.mode),
        Err(e) => {
            let text = e.render().to_string();
            Err(anyhow!("{}", text.trim_end().strip_prefix("error: ").unwrap_or(text.trim_end())))
        }
    }
}

pub(crate) fn run(a: &ProcessArgs) -> Result<()> {
    let rewritten;
    let mode = match &a.mode {
        Some(m) => m,
        None => {
            let (argv, note) = rewrite_legacy(a)?;
            if let Some(n) = note {
                let line: Vec<String> = argv.iter().map(|s| s.to_string_lossy().into_owned()).collect();
                eprintln!("auvnav: note: {n}; running `auvnav process {}`", line.join(" "));
            }
            rewritten = parse_mode(&argv)?;
            &rewritten
        }
    };
    match mode {
        Mode::Logs(l) => crate::commands::logs::run(&l.config, &l.out, l.report, l.smooth),
        Mode::Pd0(p) => run_pd0(p),
        Mode::Waterlinked(w) => crate::commands::waterlinked::run(w),
        Mode::Bag(b) => crate::commands::bag::run(b),
    }
}

impl DrArgs {
    /// The library's options.
    pub fn options(&self) -> DrOptions {
        DrOptions {
            declination: self.declination,
            start_lat: self.start_lat,
            start_lon: self.start_lon,
            bt_noise: self.bt_noise.clone(),
            heading_noise: self.heading_noise.clone(),
            accel_noise: self.accel_noise.clone(),
            filter: self.filter,
        }
    }
}

/// Write a processing run's outputs into `dir` (chosen by [`OutArgs::dir`] with
/// [`RUN_OUTPUTS`]) and print its report on stderr.
pub(crate) fn finish(run: &crate::report::process::ProcessRun, dir: &std::path::Path, report: bool) -> Result<()> {
    let dir = dir.to_path_buf();
    run.outcome.write(&dir)?;
    if let Some(spill) = &run.spill {
        spill.move_into(&dir)?;
    }
    crate::report::process::plot(&dir.join("track.svg"), run)?;
    if report {
        let p = run.page.as_ref().ok_or_else(|| anyhow::anyhow!("--report: this mode has no report page"))?;
        // The dead-reckoning modes (no filter records) get the dead-reckoning page.
        let page = if matches!(p.mode, "process pd0" | "process waterlinked") {
            crate::report::html::ReportPage::from_dead_reckoning(&p.track, &run.outcome.summary, &p.frame, &p.config.0, &p.config.1).with_mode(p.mode)
        } else {
            let page = crate::report::html::ReportPage::from_logs(&p.track, &p.records, &run.outcome.summary, &p.frame, p.gate_probability, &p.config.0, &p.config.1)
                .with_mode(p.mode);
            match &p.tally {
                Some(t) => page.with_tally(t.clone()),
                None => page,
            }
        };
        crate::report::html::write_report(&dir, &page)?;
    }
    eprint!("{}", run.text);
    for r in &run.verdict.reasons {
        eprintln!("warning: {r}");
    }
    eprintln!("outputs in {}", dir.display());
    crate::commands::options::verdict_exit(&run.verdict)
}

/// `process pd0 FILE`: decode, dead-reckon, place on the first GPS fix, compare, write.
pub(crate) fn run_pd0(a: &Pd0ProcessArgs) -> Result<()> {
    let opts = Pd0ProcessOptions { dr: a.dr.options(), max_speed: a.max_speed.clone(), max_gap: a.max_gap.clone(), scan_limit: a.scan_limit.clone() };
    a.out.check()?;
    let bar = crate::commands::options::bytes_bar(format!("process pd0 {}", a.file.display()));
    let run = crate::report::process::pd0(&a.file, &opts);
    bar.finish();
    let run = run?;
    let dir = a.out.dir(&run.dir_name, &RUN_OUTPUTS)?;
    finish(&run, &dir, a.report)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn legacy(args: &[&str]) -> Result<(Vec<String>, Option<String>)> {
        #[derive(Parser)]
        struct T {
            #[command(flatten)]
            p: ProcessArgs,
        }
        let t = T::try_parse_from(std::iter::once("t").chain(args.iter().copied())).map_err(|e| anyhow!("{e}"))?;
        let (v, n) = rewrite_legacy(&t.p)?;
        Ok((v.iter().map(|s| s.to_string_lossy().into_owned()).collect(), n))
    }

    #[test]
    fn old_spellings_rewrite_to_the_new_ones() {
        let (v, n) = legacy(&["--pd0", "f.PD0", "--declination", "-16.5", "--out", "d"]).unwrap();
        assert_eq!(v, ["pd0", "f.PD0", "--declination=-16.5", "--out=d"]);
        assert!(n.unwrap().contains("process pd0 FILE"));
        let (v, _) = legacy(&["--waterlinked", "h:1", "--duration", "5 s"]).unwrap();
        assert_eq!(v, ["waterlinked", "--tcp", "h:1", "--duration=5 s"]);
        let (v, n) = legacy(&["c.toml"]).unwrap();
        assert_eq!((v, n), (vec!["logs".to_string(), "c.toml".into()], None));
        assert!(legacy(&["c.toml", "--pd0", "f"]).unwrap_err().to_string().contains("only one"));
        assert!(legacy(&[]).unwrap_err().to_string().contains("nothing to process"));
        // The rewritten line is parsed with the mode's own options: a foreign one is refused.
        let e = parse_mode(&["waterlinked".into(), "--tcp".into(), "h:1".into(), "--max-speed=3 m/s".into()]).unwrap_err();
        assert!(e.to_string().contains("--max-speed"), "{e}");
    }
}
