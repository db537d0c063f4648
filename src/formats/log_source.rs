//! Recorded IMU + DVL (+ depth) CSV logs (crate::formats::logs) as a source of events for the
//! one engine, crate::nav::Navigator: the process configuration (`process logs CONFIG.toml`,
//! docs/formats.md), the IMU clock (grid snapping or the rows' own times), the time merge of
//! the three logs, and the accounting of every row.
//!
//! IMU clock. With `imu.rate` given, rows sit on the grid of that rate: a row more than half an
//! interval off the grid, or on a grid point already taken, is rejected; a missing row (gap)
//! is bridged by holding the next row's rate and force over it (the engine does this), up to
//! `imu.max_gap` — a longer gap stops the run. A rate that does not match the log (more than
//! 5 % of the rows off its grid) is an error. Without `imu.rate` each row's interval is the
//! time since the previous row (any clock, regular or not; the first row's interval is the
//! median of the log's).
//!
//! Clocks. `imu.time_offset`, `dvl.time_offset` and `depth_sensor.time_offset` are added to
//! their log's times as the rows are read (t_common = t_log + offset; default 0, when the times
//! are taken as read), before the grid, the alignment window and the merge. Before the run the
//! DVL–IMU offset that remains is estimated from the data (crate::formats::clock) and reported
//! in [`LogsRun::dvl_clock`]; it is not applied.
//!
//! Merge. Events go to the engine in time order; at equal times the IMU row first, then the
//! depth row, then the DVL row, then the fixes (USBL, then GPS) and the beacon ranges, so that a
//! measurement sees the state at its own time. The engine applies a measurement that falls
//! between two IMU rows at its own time.
//!
//! Fixes and ranges (optional `logs.usbl`, `logs.gps`, `logs.ranges`, crate::formats::logs):
//! each row is a [`crate::nav::FixEvent`] (covariance diag(σ_N², σ_E²)) or a
//! [`crate::nav::RangeEvent`], with the lever arm of the `[aiding]` table. A USBL fix describes
//! the vehicle at its acoustic ping: if the log's times are the fixes' arrival times, give the
//! latency as `aiding.usbl_latency` and the fix is applied at `time_s − latency` (post-
//! processing applies it at its ping time; a live system would need a delayed-state update,
//! which is not built). Every row is counted: used, or not used with its reason (the χ² gate's
//! rejections included). An `[aiding]` key whose log is not given is refused by name.
//!
//! Headings (optional `logs.heading`, crate::formats::logs): each row is a
//! [`crate::nav::HeadingEvent`] with the 1σ `aiding.heading_sigma` (an angle with its unit,
//! default 1 deg). A row flagged magnetic has the declination added: `aiding.heading_declination`
//! (east positive) when given, else the World Magnetic Model's at the start position on
//! `aiding.heading_date` (`YYYY-MM-DD`, crate::earth::magnetic); a magnetic row with neither is
//! refused by name (`aiding.heading_declination`). [`LogsRun::heading_declination`] says which
//! was used.
//!
//! Mounting. `[mounting.imu]` and `[mounting.dvl]` (crate::nav::config::MountingSpec) give the
//! rotations from the sensors' axes to the vehicle's, which the engine applies to every IMU row
//! and DVL ping, and the lever arms from the vehicle's reference point.
//!
//! Start. `start.alignment` alone: levelling and gyrocompassing; with `start.heading`: levelling
//! only; `start.heading`/`pitch`/`roll`: given. `start.velocity` (vehicle frame) starts a vehicle
//! under way ([`StartAttitude`]).
//!
//! Water track. A DVL row marked `track` = `water` (crate::formats::logs) is the velocity
//! through the water, v_w^b = C_n^b (v^n − c^n), and goes to [`Navigator::dvl_water`]; it needs
//! `[dvl.water_track]` and the state block `current` (the configuration is refused at the first
//! such row, before the run, with the navigator's message). Water rows are not used by the
//! in-motion alignment (it integrates the velocity over ground); with too few beams they are
//! used beam by beam as bottom-track rows are (below; [`Navigator::dvl_water_beams`]);
//! [`LogsRun::dvl_water`] counts them (used, and not
//! used by reason, among the DVL log's accounting).
//!
//! Beams. With `[dvl.beams]` (crate::aiding::beams) the DVL log's `beam1 … beamN` columns are
//! used: a row with at least two beam velocities (one with `dvl.beams.vertical = "inflate"`)
//! that is `valid = 0`, or has fewer beams than
//! `dvl.beams.min_beams_for_3d`, is one per-beam update ([`crate::nav::BeamsEvent`]) when
//! `dvl.beams.per_beam` is on (default) — counted used, and in [`LogsRun::dvl_per_beam`] — else
//! it is a ping without bottom lock as before. A log with more beam columns than
//! `dvl.beams.count` is refused, naming the file. Without `[dvl.beams]` the beam columns are
//! checked and counted but not used.
//!
//! Memory. The IMU log, by far the longest, is never held in memory: it is read row by row
//! (crate::formats::logs::ImuReader, one line in memory) five times — its reader's accounting,
//! count, first and last times and median interval (with more than 4096 distinct intervals,
//! a jittered clock, once more for the exact median: `MedianOfIntervals`); the three grids of
//! the DVL clock estimate
//! (crate::formats::clock::estimate_dvl_offset_streamed, a sliding window of the rows); and
//! the IMU clock's accounting — and a sixth time by the run, which turns each row into its
//! event as the merge asks for it. A log that is not a regular file (a FIFO, a device) cannot
//! be read twice: its rows are kept from the first reading. The DVL and depth logs are read
//! the same way (crate::formats::logs::DvlReader, DepthReader; a FIFO's rows kept from the
//! first reading): once for their readers' accounting and what the checks before the run need
//! (the first row's beam columns, the first water-track row, the first depth), once for the
//! clock estimate — which holds at most [`CLOCK_ROWS`] DVL rows, the log's first, without
//! their beams — and once by the run, merged with the IMU rows one row ahead each. The fix,
//! range and heading logs (a fix every few seconds) are read whole.
//!
//! Keys that do not apply to recorded data are refused with the key named: the simulation's
//! `[dvl]` error injections (`misalignment`, `outages`, `dropout_probability`,
//! `outlier_probability`, `outlier_sigma`, `max_altitude`, `seabed_depth`) and the depth
//! sensor's `bias` (a per-run draw of the simulation; the engine has no depth-bias state).

use super::accounting::At;
use super::logs::{DepthReader, DepthRow, DvlReader, DvlRow, FixReader, FixRow, HeadingReader, HeadingRow, ImuRow, ImuReader, LogStats, RangeReader, RangeRow};
use crate::aiding::range::Beacon;
use crate::aiding::depth::{DepthModel, DepthSpec};
use crate::aiding::dvl::DvlSpec;
use crate::earth::EarthChoice;
use crate::ins::imu_model::{AccelErrors, GyroErrors};
use crate::ins::{dcm_from_euler, NavState};
use crate::math::units::{Angle, Frequency, Length, Qty, Time, Velocity};
use crate::nav::config::{InitialSpec, MountingSpec};
use crate::nav::{Aid, BeamsEvent, DepthEvent, DvlEvent, Event, FilterSpec, FixEvent, HeadingEvent, ImuEvent, NavConfig, NavError, Navigator, RangeEvent, Start, UpdateRecord};
use crate::error::{invalid, Error, Result};
use nalgebra::Vector3;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The `[logs]` table: paths relative to the configuration file's folder.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogFiles {
    /// IMU log.
    pub imu: PathBuf,
    /// DVL log.
    pub dvl: PathBuf,
    /// Depth log (optional).
    pub depth: Option<PathBuf>,
    /// USBL fix log (optional).
    pub usbl: Option<PathBuf>,
    /// GPS fix log (optional).
    pub gps: Option<PathBuf>,
    /// Beacon range log (optional).
    pub ranges: Option<PathBuf>,
    /// Heading log (compass, AHRS; optional).
    pub heading: Option<PathBuf>,
}

/// The `[aiding]` table: how the fix and range logs are applied.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AidingSpec {
    /// The USBL transponder in the body frame (right, forward, up).
    pub usbl_lever_arm: Option<[Qty<Length>; 3]>,
    /// Time from a USBL ping to its logged time (subtracted; default 0: the log's times are
    /// the ping times).
    pub usbl_latency: Option<Qty<Time>>,
    /// The GPS antenna in the body frame.
    pub gps_lever_arm: Option<[Qty<Length>; 3]>,
    /// The ranging transducer in the body frame.
    pub range_lever_arm: Option<[Qty<Length>; 3]>,
    /// 1σ of a heading (default 1 deg).
    pub heading_sigma: Option<Qty<Angle>>,
    /// Declination added to a magnetic heading, east positive (default: from the WMM on
    /// `heading_date`).
    pub heading_declination: Option<Qty<Angle>>,
    /// The date of the log, `YYYY-MM-DD`, for the WMM declination.
    pub heading_date: Option<String>,
}

/// The heading log, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadingLog {
    /// The file.
    pub path: PathBuf,
    /// 1σ, rad.
    pub sigma: f64,
    /// The declination given (rad), else None.
    pub declination: Option<f64>,
    /// The date for the WMM: (year, day of the year).
    pub date: Option<(i32, u16)>,
}

/// A fix or range log, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct AidLog {
    /// The file.
    pub path: PathBuf,
    /// The antenna's, transponder's or transducer's lever arm (body frame), m.
    pub lever_arm: [f64; 3],
    /// Subtracted from the logged times, s.
    pub latency: f64,
}

/// The `[start]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    /// Start latitude.
    pub latitude: Qty<Angle>,
    /// Start longitude.
    pub longitude: Qty<Angle>,
    /// Start depth, positive down (default: the first depth row, else 0).
    pub depth: Option<Qty<Length>>,
    /// Initial heading; give heading, pitch and roll, or `alignment`.
    pub heading: Option<Qty<Angle>>,
    /// Initial pitch.
    pub pitch: Option<Qty<Angle>>,
    /// Initial roll.
    pub roll: Option<Qty<Angle>>,
    /// Alignment over this start of the IMU log: gyrocompassing alone, or levelling with
    /// `heading` given (without `pitch`/`roll`).
    pub alignment: Option<Qty<Time>>,
    /// How `alignment` aligns: `"at-rest"` (default: levelling, gyrocompassing) or
    /// `"in-motion"` (crate::ins::oba: the vehicle under way, DVL-aided, any heading; no
    /// `heading`/`pitch`/`roll`/`velocity`).
    pub alignment_mode: Option<String>,
    /// Velocity at the start in the vehicle frame (right, forward, up), for a vehicle already
    /// moving (with a given attitude, or levelling at steady velocity); default at rest.
    pub velocity: Option<[Qty<Velocity>; 3]>,
}

/// How the attitude at the start is found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StartAttitude {
    /// Given heading, pitch, roll, rad.
    Given(f64, f64, f64),
    /// Levelling over the window (s) with the heading given (rad).
    Level {
        /// Window, s.
        window: f64,
        /// Heading, rad.
        heading: f64,
    },
    /// Levelling and gyrocompassing over the window, s.
    Align(f64),
    /// In-motion DVL-aided alignment over the window, s (crate::ins::oba).
    InMotion(f64),
}

impl StartAttitude {
    /// The alignment window, s (None: the attitude is given).
    pub fn window(&self) -> Option<f64> {
        match *self {
            StartAttitude::Given(..) => None,
            StartAttitude::Level { window, .. } | StartAttitude::Align(window) | StartAttitude::InMotion(window) => Some(window),
        }
    }
    /// What `summary.json` says of the initial attitude.
    pub fn source(&self) -> &'static str {
        match self {
            StartAttitude::Given(..) => "given in [start]",
            StartAttitude::Level { .. } => "levelling (tilt from the accelerometers), heading given in [start]",
            StartAttitude::Align(_) => "coarse alignment (levelling + gyrocompassing)",
            StartAttitude::InMotion(_) => "in-motion DVL-aided alignment (optimisation-based, any heading)",
        }
    }
}

/// The `[imu]` table of a process configuration.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuLogSpec {
    /// A grade of params/imu.toml; `gyro` / `accel` override its triads.
    pub grade: Option<String>,
    /// Sample rate of the log's grid; absent: the rows' own times (module docs).
    pub rate: Option<Qty<Frequency>>,
    /// Gyro triad errors.
    pub gyro: Option<GyroErrors>,
    /// Accelerometer triad errors.
    pub accel: Option<AccelErrors>,
    /// Longest gap between IMU rows bridged by holding (default 5 sample intervals, or 0.5 s
    /// without `rate`).
    pub max_gap: Option<Qty<Time>>,
    /// Added to the IMU log's times to put them on the common clock (module docs, "Clocks").
    pub time_offset: Option<Qty<Time>>,
}

/// A process configuration (`process logs CONFIG.toml`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogsConfig {
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Earth model.
    #[serde(default)]
    pub earth: EarthChoice,
    /// The log files.
    pub logs: LogFiles,
    /// Where and how the navigation starts.
    pub start: StartSpec,
    /// The IMU.
    pub imu: ImuLogSpec,
    /// The DVL's errors as the filter assumes them (a scenario's `[dvl]` table without the
    /// simulated truth's keys, which [`LogsConfig::from_str`] refuses).
    pub dvl: DvlSpec,
    /// The depth sensor.
    pub depth_sensor: Option<DepthSpec>,
    /// Initial uncertainty.
    pub initial: InitialSpec,
    /// The filter (the same table as a scenario file's).
    #[serde(default)]
    pub filter: FilterSpec,
    /// How the IMU and the DVL sit on the vehicle (default: their axes are the vehicle's).
    #[serde(default)]
    pub mounting: MountingSpec,
    /// Lever arms and latency of the fix and range logs.
    pub aiding: Option<AidingSpec>,
}

/// Keys of a scenario file that describe the simulated truth, not the filter's model.
pub(crate) const SIMULATION_KEYS: [(&str, &str); 9] = [
    ("dvl", "misalignment"),
    ("dvl", "clock_offset"),
    ("dvl", "outages"),
    ("dvl", "dropout_probability"),
    ("dvl", "outlier_probability"),
    ("dvl", "outlier_sigma"),
    ("dvl", "max_altitude"),
    ("dvl", "seabed_depth"),
    ("depth_sensor", "bias"),
];

impl LogsConfig {
    /// Parse a configuration's text (`name` for messages), refusing keys of the simulation.
    pub fn from_str(text: &str, name: &str) -> Result<LogsConfig> {
        let value: toml::Value = toml::from_str(text).map_err(|e| Error::toml(name, text, &e).context(format!("in configuration {name}")))?;
        // Every number against its physical range (crate::nav::ranges), naming the key.
        crate::nav::ranges::check_toml(&value).map_err(|e| e.context(format!("in configuration {name}")))?;
        if let Some(b) = value.get("dvl").and_then(|d| d.get("beams")) {
            for key in ["loss_probability", "outage"] {
                if b.get(key).is_some() {
                    invalid!(
                        format!("dvl.beams.{key}"),
                        "in configuration {name}: `dvl.beams.{key}` describes a simulated sensor's truth and does not apply to recorded data; remove it"
                    );
                }
            }
        }
        for (table, key) in SIMULATION_KEYS {
            if value.get(table).and_then(|t| t.get(key)).is_some() {
                invalid!(
                    format!("{table}.{key}"),
                    "in configuration {name}: `{table}.{key}` describes a simulated sensor's truth and does not apply to recorded data; remove it"
                );
            }
        }
        toml::from_str(text).map_err(|e| Error::toml(name, text, &e).context(format!("in configuration {name}")))
    }
}

/// A configuration resolved: the engine's configuration, the start, the files, the clock.
#[derive(Debug, Clone)]
pub struct LogsSetup {
    /// The engine configuration.
    pub nav: NavConfig,
    /// Start latitude, longitude (rad) and depth (m).
    pub position: (f64, f64, f64),
    /// Given attitude, or how it is found.
    pub attitude: StartAttitude,
    /// Velocity at the start, vehicle frame (right, forward, up), m/s.
    pub velocity: Vector3<f64>,
    /// The log files, resolved against the configuration's folder.
    pub imu: PathBuf,
    /// DVL log.
    pub dvl: PathBuf,
    /// Depth log.
    pub depth: Option<PathBuf>,
    /// IMU grid rate, Hz (None: the rows' own times).
    pub rate: Option<f64>,
    /// Longest IMU gap bridged, s (None: the default for the clock).
    pub max_gap: Option<f64>,
    /// Record the run's epochs for the RTS smoother (`process logs --smooth`; not a
    /// configuration key). None from [`LogsConfig::resolve`].
    pub smoothing: Option<crate::nav::SmoothingConfig>,
    /// USBL fixes.
    pub usbl: Option<AidLog>,
    /// GPS fixes.
    pub gps: Option<AidLog>,
    /// Beacon ranges.
    pub ranges: Option<AidLog>,
    /// Headings.
    pub heading: Option<HeadingLog>,
    /// Time offsets added to the IMU, DVL and depth logs' times, s (module docs, "Clocks").
    pub time_offsets: TimeOffsets,
}

/// Per-log clock corrections: t_common = t_log + offset, s.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct TimeOffsets {
    /// `imu.time_offset`.
    pub imu: f64,
    /// `dvl.time_offset`.
    pub dvl: f64,
    /// `depth_sensor.time_offset`.
    pub depth: f64,
}

/// An [`Error::Parse`] of log `path`; `message` is the whole sentence, naming the file and
/// the line.
fn log_error(path: &Path, line: Option<u64>, message: String) -> Error {
    Error::Parse { what: path.display().to_string(), line, message }
}

fn resolve_path(path: &Path, base: &Path, key: &str) -> Result<PathBuf> {
    let p = if path.is_absolute() { path.to_path_buf() } else { base.join(path) };
    if !p.exists() {
        invalid!(format!("logs.{key}"), "`logs.{key}` = {}: no such file ({})", path.display(), p.display());
    }
    Ok(p)
}

impl LogsConfig {
    /// Validate and resolve (paths relative to `base`).
    pub fn resolve(&self, base: &Path) -> Result<LogsSetup> {
        let s = &self.imu;
        let imu = crate::ins::imu_model::model_from(s.grade.as_deref(), s.gyro.as_ref(), s.accel.as_ref())?;
        let rate = s.rate.map(|q| q.si);
        if let Some(r) = rate {
            if !(r > 0.0 && r.is_finite()) {
                invalid!("imu.rate", "`imu.rate` must be a positive frequency, got {r} Hz");
            }
        }
        let max_gap = s.max_gap.map(|q| q.si);
        if let Some(g) = max_gap {
            if !(g > 0.0 && g.is_finite()) {
                invalid!("imu.max_gap", "`imu.max_gap` must be a positive time, got {g} s");
            }
        }
        let mut dvl = self.dvl.model()?;
        let (mounting, lever) = self.mounting.resolve(dvl.lever_arm, self.dvl.lever_arm.is_some())?;
        dvl.lever_arm = lever;
        if !(dvl.noise_sigma > 0.0) {
            invalid!("dvl.noise_sigma", "`dvl.noise_sigma` must be positive: a noiseless DVL leaves the filter nothing to weigh");
        }
        let depth = match &self.depth_sensor {
            Some(ds) => {
                let m = ds.model()?;
                if !(m.noise_sigma.is_finite() && m.interval.is_finite() && m.loop_time_constant.is_finite()) {
                    invalid!("depth_sensor", "`depth_sensor.noise`, `interval` and `loop_time_constant` must be finite");
                }
                m
            }
            None => DepthModel::DEFAULT,
        };
        let offset = |key: &str, q: Option<Qty<Time>>| -> Result<f64> {
            let v = q.map(|q| q.si).unwrap_or(0.0);
            if !v.is_finite() {
                invalid!(key, "`{key}` must be a finite time, got {v} s");
            }
            Ok(v)
        };
        let time_offsets = TimeOffsets {
            imu: offset("imu.time_offset", s.time_offset)?,
            dvl: offset("dvl.time_offset", self.dvl.time_offset)?,
            depth: offset("depth_sensor.time_offset", self.depth_sensor.as_ref().and_then(|d| d.time_offset))?,
        };
        let initial = self.initial.si();
        let beams = self.dvl.beams_model()?;
        let mut nav = NavConfig::new(self.earth, imu, dvl, depth, initial);
        nav.beams = beams;
        nav.water_track = self.dvl.water_track_model()?;
        nav.filter = self.filter.resolve()?;
        nav.mounting = mounting;
        nav.max_lag = 0.0;
        nav.validate()?;
        let st = &self.start;
        let (lat, lon) = (st.latitude.si, st.longitude.si);
        if !(lat.abs() <= std::f64::consts::FRAC_PI_2 && lon.abs() <= 2.0 * std::f64::consts::PI) {
            invalid!("start.latitude", "`start.latitude`/`start.longitude` out of range");
        }
        if let Some(a) = st.alignment {
            if !(a.si > 0.0 && a.si.is_finite()) {
                invalid!("start.alignment", "`start.alignment` must be a positive time, got {} s", a.si);
            }
        }
        let in_motion = match st.alignment_mode.as_deref() {
            None | Some("at-rest") => false,
            Some("in-motion") => true,
            Some(m) => invalid!("start.alignment_mode", "`start.alignment_mode` = \"{m}\": give \"at-rest\" or \"in-motion\""),
        };
        if in_motion {
            if st.alignment.is_none() {
                invalid!("start.alignment_mode", "`start.alignment_mode` = \"in-motion\" needs the window `start.alignment` (a time, e.g. \"120 s\")");
            }
            for (key, given) in [("heading", st.heading.is_some()), ("pitch", st.pitch.is_some()), ("roll", st.roll.is_some()), ("velocity", st.velocity.is_some())] {
                if given {
                    invalid!(format!("start.{key}"), "with `start.alignment_mode` = \"in-motion\" give no `start.{key}`: the alignment finds the attitude and the DVL the velocity");
                }
            }
        } else if st.alignment_mode.is_some() && st.alignment.is_none() {
            invalid!("start.alignment_mode", "`start.alignment_mode` applies only with `start.alignment`");
        }
        let attitude = match (st.alignment, st.heading, st.pitch, st.roll) {
            (Some(a), None, None, None) if in_motion => StartAttitude::InMotion(a.si),
            (Some(_), _, p, r) if p.is_some() || r.is_some() => {
                invalid!("start.alignment", "with `start.alignment` give no `start.pitch`/`roll` (they come from the accelerometers); `start.heading` alone selects levelling only")
            }
            (Some(a), Some(h), None, None) => StartAttitude::Level { window: a.si, heading: h.si },
            (Some(a), None, None, None) => StartAttitude::Align(a.si),
            (None, Some(h), Some(p), Some(r)) => StartAttitude::Given(h.si, p.si, r.si),
            _ => invalid!("start", "give `start.alignment` (with `start.heading` to level only), or all of `start.heading`, `pitch`, `roll`"),
        };
        let velocity = st.velocity.map(|v| Vector3::new(v[0].si, v[1].si, v[2].si)).unwrap_or_else(Vector3::zeros);
        if !velocity.iter().all(|v| v.is_finite()) {
            invalid!("start.velocity", "`start.velocity` must be finite");
        }
        if velocity != Vector3::zeros() && matches!(attitude, StartAttitude::Align(_)) {
            invalid!("start.velocity", "gyrocompassing needs the vehicle at rest: with `start.velocity` give `start.heading` (levelling) or the whole attitude");
        }
        let a = self.aiding.clone().unwrap_or_default();
        let lever = |v: Option<[Qty<Length>; 3]>| v.map(|l| l.map(|q| q.si)).unwrap_or([0.0; 3]);
        for (key, given, log) in [
            ("usbl_lever_arm", a.usbl_lever_arm.is_some(), &self.logs.usbl),
            ("usbl_latency", a.usbl_latency.is_some(), &self.logs.usbl),
            ("gps_lever_arm", a.gps_lever_arm.is_some(), &self.logs.gps),
            ("range_lever_arm", a.range_lever_arm.is_some(), &self.logs.ranges),
            ("heading_sigma", a.heading_sigma.is_some(), &self.logs.heading),
            ("heading_declination", a.heading_declination.is_some(), &self.logs.heading),
            ("heading_date", a.heading_date.is_some(), &self.logs.heading),
        ] {
            if given && log.is_none() {
                let log = key.split('_').next().map(|k| if k == "range" { "ranges" } else { k }).unwrap_or(key);
                invalid!(format!("aiding.{key}"), "`aiding.{key}` applies only with `logs.{log}`, which is not given");
            }
        }
        let latency = a.usbl_latency.map(|q| q.si).unwrap_or(0.0);
        if !(latency >= 0.0 && latency.is_finite()) {
            invalid!("aiding.usbl_latency", "`aiding.usbl_latency` must be a non-negative time, got {latency} s");
        }
        let aid_log = |p: &Option<PathBuf>, key: &str, lever_arm: [f64; 3], latency: f64| -> Result<Option<AidLog>> {
            p.as_ref().map(|p| Ok(AidLog { path: resolve_path(p, base, key)?, lever_arm, latency })).transpose()
        };
        let heading = match &self.logs.heading {
            None => None,
            Some(p) => {
                let sigma = a.heading_sigma.map(|q| q.si).unwrap_or(1f64.to_radians());
                if !(sigma > 0.0 && sigma.is_finite()) {
                    invalid!("aiding.heading_sigma", "`aiding.heading_sigma` must be a positive angle, got {sigma} rad");
                }
                let declination = a.heading_declination.map(|q| q.si);
                if let Some(d) = declination {
                    if !(d.abs() <= std::f64::consts::PI) {
                        invalid!("aiding.heading_declination", "`aiding.heading_declination` must be within ±180 deg, got {} deg", d.to_degrees());
                    }
                }
                let date = a.heading_date.as_deref().map(parse_date).transpose()?;
                Some(HeadingLog { path: resolve_path(p, base, "heading")?, sigma, declination, date })
            }
        };
        Ok(LogsSetup {
            heading,
            usbl: aid_log(&self.logs.usbl, "usbl", lever(a.usbl_lever_arm), latency)?,
            gps: aid_log(&self.logs.gps, "gps", lever(a.gps_lever_arm), 0.0)?,
            ranges: aid_log(&self.logs.ranges, "ranges", lever(a.range_lever_arm), 0.0)?,
            nav,
            position: (lat, lon, st.depth.map(|d| d.si).unwrap_or(f64::NAN)),
            attitude,
            velocity,
            imu: resolve_path(&self.logs.imu, base, "imu")?,
            dvl: resolve_path(&self.logs.dvl, base, "dvl")?,
            depth: self.logs.depth.as_ref().map(|p| resolve_path(p, base, "depth")).transpose()?,
            rate,
            max_gap,
            time_offsets,
            smoothing: None,
        })
    }
}

/// What a run of the logs produced: per DVL epoch the solution and its record, and the
/// accounting of every row.
#[derive(Debug)]
pub struct LogsRun {
    /// The navigator at the end (its solution, counts, corrections).
    pub navigator: Navigator,
    /// Accounting of the IMU, DVL and depth logs.
    pub imu: LogStats,
    /// DVL log accounting.
    pub dvl: LogStats,
    /// Depth log accounting.
    pub depth: Option<LogStats>,
    /// Time the navigation started (end of the alignment window, or the first IMU row's
    /// start), s.
    pub t_start: f64,
    /// Largest |lag| of an applied measurement, s.
    pub max_abs_lag: f64,
    /// Intervals between DVL rows longer than five nominal intervals: all counted, the first
    /// and last [`GapList::KEEP`] listed.
    pub dvl_gaps: GapList,
    /// IMU rows on the grid whose predecessors were missing (bridged).
    pub imu_rows_bridged: usize,
    /// The DVL–IMU clock offset estimated from the logs before the run (reported, not
    /// applied; crate::formats::clock).
    pub dvl_clock: super::clock::ClockEstimate,
    /// USBL log accounting.
    pub usbl: Option<LogStats>,
    /// GPS log accounting.
    pub gps: Option<LogStats>,
    /// Range log accounting.
    pub ranges: Option<LogStats>,
    /// Heading log accounting.
    pub heading: Option<LogStats>,
    /// The declination added to the magnetic headings (None: no magnetic row).
    pub heading_declination: Option<HeadingDeclination>,
    /// Every fix, range and heading applied, with the filter's outcome ([`run_logs`]; empty
    /// from [`run_logs_streamed`], which hands each to its caller).
    pub aid_records: Vec<AidRecord>,
    /// DVL rows used beam by beam (module docs, "Beams"; among the rows used).
    pub dvl_per_beam: u64,
    /// The water-track rows (`track` = `water`, module docs, "Water track") among the DVL
    /// log's.
    pub dvl_water: WaterTrackCounts,
}

/// The gaps between DVL rows (from, to), s, in bounded memory: every gap counted and its
/// length summed, the first [`GapList::KEEP`] and the last [`GapList::KEEP`] listed (a log
/// that alternates rows and gaps would otherwise list as many gaps as rows).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GapList {
    /// The first gaps, in time order (at most [`GapList::KEEP`]).
    pub first: Vec<(f64, f64)>,
    /// The last gaps after those, in time order (at most [`GapList::KEEP`]).
    pub last: std::collections::VecDeque<(f64, f64)>,
    /// Every gap.
    pub count: u64,
    /// Their summed length, s.
    pub total_s: f64,
    /// The gaps neither among the first nor the last, and their summed length, s.
    pub omitted: (u64, f64),
}

impl GapList {
    /// Gaps listed at each end.
    pub const KEEP: usize = 500;

    /// Count the gap (from, to).
    pub fn push(&mut self, from: f64, to: f64) {
        self.count += 1;
        self.total_s += to - from;
        if self.first.len() < Self::KEEP {
            self.first.push((from, to));
            return;
        }
        if self.last.len() == Self::KEEP {
            let (a, b) = self.last.pop_front().expect("KEEP > 0");
            self.omitted.0 += 1;
            self.omitted.1 += b - a;
        }
        self.last.push_back((from, to));
    }

    /// The gaps listed, in time order.
    pub fn listed(&self) -> impl Iterator<Item = &(f64, f64)> {
        self.first.iter().chain(self.last.iter())
    }
}

/// What became of the DVL log's water-track rows (among the DVL log's accounting).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct WaterTrackCounts {
    /// Water-track rows the reader accepted.
    pub rows: u64,
    /// Of those, used by the filter (updated or forced).
    pub used: u64,
    /// Not used, by reason (the DVL log's reasons).
    pub rejected: std::collections::BTreeMap<String, u64>,
}

/// Which log a fix or range came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AidSource {
    /// `logs.usbl`.
    Usbl,
    /// `logs.gps`.
    Gps,
    /// `logs.ranges`.
    Range,
    /// `logs.heading`.
    Heading,
}

impl AidSource {
    /// The log's key in `[logs]` (`usbl`, `gps`, `ranges`, `heading`).
    pub fn name(self) -> &'static str {
        match self {
            AidSource::Usbl => "usbl",
            AidSource::Gps => "gps",
            AidSource::Range => "ranges",
            AidSource::Heading => "heading",
        }
    }
}

/// The declination the magnetic headings of a run had added, and where it came from.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct HeadingDeclination {
    /// Declination, degrees, east positive.
    pub deg: f64,
    /// `aiding.heading_declination`, or the World Magnetic Model at the start position and
    /// `aiding.heading_date`.
    pub source: String,
}

/// `YYYY-MM-DD` as (year, day of the year); an error naming `aiding.heading_date`.
fn parse_date(s: &str) -> Result<(i32, u16)> {
    let bad = || Error::invalid("aiding.heading_date", format!("`aiding.heading_date` = \"{s}\" is not a date YYYY-MM-DD"));
    let parts: Vec<&str> = s.trim().split('-').collect();
    let [y, m, d] = parts[..] else { return Err(bad()) };
    let (y, m, d): (i32, u32, u32) = (y.parse().map_err(|_| bad())?, m.parse().map_err(|_| bad())?, d.parse().map_err(|_| bad())?);
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    let days = [31, if leap { 29 } else { 28 }, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    if !(1..=12).contains(&m) || d < 1 || d > days[m as usize - 1] {
        return Err(bad());
    }
    Ok((y, (days[..m as usize - 1].iter().sum::<u32>() + d) as u16))
}

/// A fix or range row and what the filter did with it.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct AidRecord {
    /// The log.
    pub source: AidSource,
    /// Its line.
    pub line: u64,
    /// The time it was applied at, s.
    pub t: f64,
    /// The outcome (crate::nav::UpdateStatus names).
    pub status: &'static str,
    /// NIS.
    pub nis: f64,
    /// The filter before the update minus the measurement: (north, east) m for a fix,
    /// (range, NaN) m for a range.
    pub innovation: [f64; 2],
    /// The time of the state it was applied to, s (crate::nav::UpdateRecord::t_state).
    pub t_state: f64,
    /// The measurement as given to the engine (for residuals against a smoothed track,
    /// crate::nav::smoothing::aid_residual).
    #[serde(skip)]
    pub event: Option<crate::nav::Event>,
}

/// Fix, range and heading records kept outside memory while a run goes on
/// (`process logs --smooth`: their smoothed residuals are known only after the run): each
/// record as [`AidRecordFile::LEN`] f64 bit patterns (152 bytes) appended to an anonymous
/// temporary file, removed when dropped; [`AidRecordFile::reader`] gives them back in the
/// order written, bit for bit (the status names interned in memory: a handful).
#[derive(Debug)]
pub struct AidRecordFile {
    w: std::io::BufWriter<std::fs::File>,
    n: usize,
    statuses: Vec<&'static str>,
    /// Whether the records' `t_state` never decreased.
    in_state_order: bool,
    last_t_state: f64,
}

impl AidRecordFile {
    /// f64 slots a record.
    pub const LEN: usize = 19;

    /// An empty file.
    pub fn new() -> std::io::Result<AidRecordFile> {
        Ok(AidRecordFile { w: std::io::BufWriter::with_capacity(1 << 16, tempfile::tempfile()?), n: 0, statuses: Vec::new(), in_state_order: true, last_t_state: f64::NEG_INFINITY })
    }

    /// Append a record.
    pub fn push(&mut self, a: &AidRecord) -> std::io::Result<()> {
        use std::io::Write;
        let status = match self.statuses.iter().position(|s| *s == a.status) {
            Some(k) => k,
            None => {
                self.statuses.push(a.status);
                self.statuses.len() - 1
            }
        };
        let bits = |u: u64| f64::from_bits(u);
        let mut v = [0.0f64; Self::LEN];
        v[0] = bits(a.source as u64);
        v[1] = bits(a.line);
        v[2] = a.t;
        v[3] = bits(status as u64);
        v[4] = a.nis;
        v[5] = a.innovation[0];
        v[6] = a.innovation[1];
        v[7] = a.t_state;
        match a.event {
            Some(Event::Fix(f)) => {
                v[8] = bits(1);
                v[9..19].copy_from_slice(&[f.t, f.lat, f.lon, f.covariance[(0, 0)], f.covariance[(1, 0)], f.covariance[(0, 1)], f.covariance[(1, 1)], f.lever_arm.x, f.lever_arm.y, f.lever_arm.z]);
            }
            Some(Event::Range(r)) => {
                v[8] = bits(2);
                v[9..18].copy_from_slice(&[r.t, r.beacon.lat, r.beacon.lon, r.beacon.depth, r.range, r.sigma, r.lever_arm.x, r.lever_arm.y, r.lever_arm.z]);
            }
            Some(Event::Heading(h)) => {
                v[8] = bits(3);
                v[9..12].copy_from_slice(&[h.t, h.heading, h.sigma]);
            }
            // A fix log's record holds no other event (run_logs).
            Some(_) | None => v[8] = bits(0),
        }
        for x in v {
            self.w.write_all(&x.to_bits().to_le_bytes())?;
        }
        self.in_state_order &= a.t_state >= self.last_t_state;
        self.last_t_state = a.t_state;
        self.n += 1;
        Ok(())
    }

    /// Records written.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True when no record was written.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Whether the records came in order of `t_state` (each not before the previous).
    pub fn in_state_order(&self) -> bool {
        self.in_state_order
    }

    /// The records from the first, in the order written.
    pub fn reader(self) -> std::io::Result<AidRecordReader> {
        use std::io::Seek;
        let mut f = self.w.into_inner().map_err(|e| e.into_error())?;
        f.rewind()?;
        Ok(AidRecordReader { r: std::io::BufReader::with_capacity(1 << 16, f), left: self.n, statuses: self.statuses })
    }
}

/// The records of an [`AidRecordFile`], read back in order.
#[derive(Debug)]
pub struct AidRecordReader {
    r: std::io::BufReader<std::fs::File>,
    left: usize,
    statuses: Vec<&'static str>,
}

impl AidRecordReader {
    /// The next record, None after the last.
    pub fn next_record(&mut self) -> std::io::Result<Option<AidRecord>> {
        use std::io::Read;
        if self.left == 0 {
            return Ok(None);
        }
        let mut b = [0u8; AidRecordFile::LEN * 8];
        self.r.read_exact(&mut b)?;
        self.left -= 1;
        let v: Vec<f64> = b.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect();
        let u = |x: f64| x.to_bits();
        let source = [AidSource::Usbl, AidSource::Gps, AidSource::Range, AidSource::Heading][u(v[0]) as usize];
        let v3 = |a: usize| Vector3::new(v[a], v[a + 1], v[a + 2]);
        let event = match u(v[8]) {
            1 => Some(Event::Fix(FixEvent { t: v[9], lat: v[10], lon: v[11], covariance: nalgebra::Matrix2::new(v[12], v[14], v[13], v[15]), lever_arm: v3(16) })),
            2 => Some(Event::Range(RangeEvent { t: v[9], beacon: Beacon { lat: v[10], lon: v[11], depth: v[12] }, range: v[13], sigma: v[14], lever_arm: v3(15) })),
            3 => Some(Event::Heading(HeadingEvent { t: v[9], heading: v[10], sigma: v[11] })),
            _ => None,
        };
        Ok(Some(AidRecord {
            source,
            line: u(v[1]),
            t: v[2],
            status: self.statuses[u(v[3]) as usize],
            nis: v[4],
            innovation: [v[5], v[6]],
            t_state: v[7],
            event,
        }))
    }
}

/// Read the logs of a resolved configuration and run them through the engine, calling
/// `epoch` after each DVL row's update with the record and the navigator (for the track) and
/// once at the start with no record. Every fix, range and heading record is kept in
/// [`LogsRun::aid_records`] (one per row of those logs: [`run_logs_streamed`] does not keep
/// them).
pub fn run_logs(setup: &LogsSetup, epoch: impl FnMut(Option<&UpdateRecord>, &Navigator, &str)) -> Result<LogsRun> {
    let mut records = Vec::new();
    let mut run = run_logs_streamed(setup, epoch, |a| records.push(*a))?;
    run.aid_records = records;
    Ok(run)
}

/// [`run_logs`], handing each fix, range and heading record to `aid` as the filter produces
/// it instead of keeping it ([`LogsRun::aid_records`] is empty): what the run holds does not
/// grow with the logs (module docs, "Memory").
pub fn run_logs_streamed(
    setup: &LogsSetup,
    mut epoch: impl FnMut(Option<&UpdateRecord>, &Navigator, &str),
    mut aid: impl FnMut(&AidRecord),
) -> Result<LogsRun> {
    // The IMU log is read row by row, several times (module docs, "Memory"): here its reader's
    // accounting, count, first and last times and median interval.
    let off = setup.time_offsets;
    let imu = ImuSource::open(&setup.imu, off.imu)?;
    let mut imu_st = imu.st.clone();
    let (n_imu, t_first_row, t_last_row, median) = (imu.n, imu.t_first, imu.t_last, imu.median);
    // The DVL and depth logs likewise (module docs, "Memory"): here their readers'
    // accounting and what the checks before the run need of them.
    let (mut dvl_first_line, mut dvl_beam_columns, mut dvl_first_water, mut dvl_water_rows) = (None, 0usize, None, 0u64);
    let dvl = Passes::<DvlReader>::open(&setup.dvl, off.dvl, |r| {
        dvl_first_line.get_or_insert(r.line);
        dvl_beam_columns = r.beams.len();
        if r.water {
            dvl_first_water.get_or_insert(r.line);
            dvl_water_rows += 1;
        }
    })?;
    let mut dvl_st = dvl.st.clone();
    let mut first_depth = None;
    let depth = setup.depth.as_deref().map(|p| Passes::<DepthReader>::open(p, off.depth, |r| {
        first_depth.get_or_insert(r.depth);
    })).transpose()?;
    let mut depth_st = depth.as_ref().map(|d| d.st.clone());
    // The clock estimate holds its DVL rows (their beams dropped): at most CLOCK_ROWS, the
    // log's first.
    let clock_rows = dvl
        .rows()?
        .take(CLOCK_ROWS)
        .map(|r| {
            r.map(|mut r| {
                r.beams = Vec::new();
                r
            })
        })
        .collect::<Result<Vec<DvlRow>>>()?;
    let dvl_clock = super::clock::estimate_dvl_offset_streamed(
        n_imu,
        (t_first_row, t_last_row, median),
        || imu.rows(),
        &clock_rows,
        &setup.nav.mounting,
        super::clock::MAX_OFFSET,
    )?;
    drop(clock_rows);
    let (aid_logs, mut aid_st) = aid_events(setup)?;
    if let (Some(b), Some(line)) = (setup.nav.beams.as_ref(), dvl_first_line) {
        if dvl_beam_columns > b.directions.len() {
            return Err(log_error(
                &setup.dvl,
                Some(line),
                format!("{} line {line}: {dvl_beam_columns} beam columns, but `dvl.beams.count` = {}", setup.dvl.display(), b.directions.len()),
            ));
        }
    }
    let mut dvl_per_beam = 0u64;
    let mut dvl_water = WaterTrackCounts { rows: dvl_water_rows, ..Default::default() };
    if n_imu < 4 {
        return Err(log_error(&setup.imu, None, format!("{}: fewer than 4 usable IMU rows", setup.imu.display())));
    }
    // The IMU clock.
    let ImuClockSummary { clock: mut imu_clock, first: imu_first, last: imu_last, bridged, dt_nominal } =
        imu_clock_check(imu.rows()?, (n_imu, t_first_row, median), &mut imu_st, setup.rate, &setup.imu)?;
    let max_gap = setup.max_gap.unwrap_or(if setup.rate.is_some() { 5.0 * dt_nominal } else { 0.5f64.max(5.0 * dt_nominal) });
    let mut cfg = setup.nav.clone();
    // The engine bridges up to the configured gap (a gap is the missing rows' time plus the
    // row's own interval).
    cfg.max_imu_gap = max_gap + dt_nominal * (1.0 + 1e-6);
    let (lat, lon, depth0) = setup.position;
    let depth0 = if depth0.is_finite() { depth0 } else { first_depth.unwrap_or(0.0) };
    let t_first = imu_first.t - imu_first.dt;
    if let Some(window) = setup.attitude.window() {
        if window >= imu_last.t - t_first {
            invalid!("start.alignment", "`start.alignment` = {window} s needs between 2 IMU rows and the whole log");
        }
    }
    let velocity = setup.velocity;
    let (mut nav, t_start) = match setup.attitude {
        StartAttitude::Given(h, p, r) => {
            let c_bn = dcm_from_euler(h, p, r);
            let nav0 = NavState { lat, lon, h: -depth0, vel: c_bn * velocity, c_bn };
            (Navigator::new(&cfg, Start::Given { t: t_first, nav: nav0 })?, t_first)
        }
        StartAttitude::Level { window, heading } => (Navigator::new(&cfg, Start::Level { lat, lon, depth: depth0, window, heading, velocity })?, f64::NAN),
        StartAttitude::Align(window) => (Navigator::new(&cfg, Start::Align { lat, lon, depth: depth0, window })?, f64::NAN),
        StartAttitude::InMotion(window) => (Navigator::new(&cfg, Start::InMotion { lat, lon, depth: depth0, window })?, f64::NAN),
    };
    let in_motion = matches!(setup.attitude, StartAttitude::InMotion(_));
    if let Some(s) = setup.smoothing {
        nav.enable_smoothing(s);
    }
    let mut t_start = t_start;
    // Aids up to the window's end are the alignment's (not used); later ones wait in the
    // engine for the navigation to start.
    let align_end = match setup.attitude.window() {
        None => f64::NEG_INFINITY,
        Some(window) => t_first + window + 1e-9,
    };
    // A water-track row needs the current states: refused before the run, at the first one.
    if let (Some(line), Err(e)) = (dvl_first_water, nav.water_track_ready()) {
        return Err(log_error(&setup.dvl, Some(line), format!("{} line {line}: `track` = water: {e}", setup.dvl.display())));
    }
    // A DVL row not used, counted also among the water-track ones when it is one.
    fn dvl_unuse(st: &mut LogStats, wt: &mut WaterTrackCounts, line: u64, water: bool, reason: &str, detail: String) {
        if water {
            *wt.rejected.entry(reason.to_string()).or_default() += 1;
        }
        st.unuse(At::Line(line), reason, detail);
    }
    let mut started = nav.is_aligned();
    if started {
        epoch(None, &nav, "start");
    }
    let imu_name = setup.imu.display().to_string();
    let mut max_abs_lag: f64 = 0.0;
    let mut dvl_gaps = GapList::default();
    let mut last_dvl_t: Option<f64> = None;
    let nominal = cfg.dvl.interval;
    // The fixes, ranges and headings, one ahead per log, merged by time.
    let mut aid_rows = aid_logs.merge()?;
    // The DVL and depth rows, one ahead, as the merge takes them.
    let mut dvl_iter = dvl.rows()?;
    let mut dvl_next = dvl_iter.next().transpose()?;
    let mut depth_iter = match &depth {
        Some(d) => d.rows()?,
        None => Box::new(std::iter::empty()),
    };
    let mut depth_next = depth_iter.next().transpose()?;
    // Lines of the DVL rows that wait in the engine's queue, in order.
    let mut dvl_lines: std::collections::VecDeque<(u64, bool, bool)> = std::collections::VecDeque::new();
    // The same for the fixes and ranges.
    let mut aid_lines: std::collections::VecDeque<(AidSource, u64, Option<Event>)> = std::collections::VecDeque::new();
    let t_imu_end = imu_last.t;
    // The IMU rows through the clock, one event ahead (the rows it does not use were counted).
    let mut imu_iter = imu.rows()?;
    let mut next_imu = move || -> Result<Option<(ImuEvent, u64)>> {
        for r in imu_iter.by_ref() {
            let r = r?;
            if let Ok(e) = imu_clock.event(&r) {
                return Ok(Some((e, r.line)));
            }
        }
        Ok(None)
    };
    let mut imu_next = next_imu()?;
    loop {
        let ti = imu_next.map(|e| e.0.t).unwrap_or(f64::INFINITY);
        let tk = depth_next.as_ref().map(|d| d.t).unwrap_or(f64::INFINITY);
        let tj = dvl_next.as_ref().map(|d| d.t).unwrap_or(f64::INFINITY);
        let ta = aid_rows.peek_time();
        if ti.is_infinite() && tk.is_infinite() && tj.is_infinite() && ta.is_infinite() {
            break;
        }
        if ta < ti && ta < tk && ta < tj {
            let (t, ev, src, line) = aid_rows.next()?.expect("an aiding event is next");
            let st = aid_st.get_mut(src);
            if t > t_imu_end + 1e-9 {
                st.unuse(At::Line(line), "after the end of the IMU log", format!("time {t} s after the last IMU row"));
            } else if t <= align_end {
                st.unuse(At::Line(line), "during the alignment window", format!("time {t} s before the navigation start"));
            } else {
                match nav.push(&ev) {
                    Ok(()) => aid_lines.push_back((src, line, Some(ev))),
                    Err(e) => st.unuse(At::Line(line), "refused by the navigator", e.to_string()),
                }
            }
        } else if ti <= tk && ti <= tj {
            let (ev, line) = imu_next.expect("an IMU event is next");
            imu_next = next_imu()?;
            match nav.imu(&ev) {
                Ok(()) => {}
                Err(NavError::Gap { gap, .. }) => return Err(log_error(
                    &setup.imu,
                    Some(line),
                    format!("{imu_name} line {line}: gap of {gap:.3} s before this row exceeds `imu.max_gap` = {max_gap} s: the strapdown cannot bridge it"),
                )),
                Err(e @ (NavError::Alignment(_) | NavError::Config(_))) => return Err(log_error(&setup.imu, Some(line), format!("{imu_name} line {line}: {e}"))),
                Err(e) => {
                    imu_st.unuse(At::Line(line), "refused by the navigator", e.to_string());
                    continue;
                }
            }
            if !started && nav.is_aligned() {
                started = true;
                t_start = nav.time();
                epoch(None, &nav, "start");
            }
        } else if tk <= tj {
            let d: DepthRow = depth_next.take().expect("a depth row is next");
            depth_next = depth_iter.next().transpose()?;
            let st = depth_st.as_mut().expect("depth rows have stats");
            if d.t > t_imu_end + 1e-9 {
                st.unuse(At::Line(d.line), "after the end of the IMU log", format!("time {} s after the last IMU row", d.t));
                continue;
            }
            if d.t <= align_end {
                st.unuse(At::Line(d.line), "during the alignment window", format!("time {} s before the navigation start", d.t));
                continue;
            }
            if let Err(e) = nav.depth(&DepthEvent { t: d.t, depth: d.depth, sigma: cfg.depth.noise_sigma }) {
                st.unuse(At::Line(d.line), "refused by the navigator", e.to_string());
            }
        } else {
            let r: DvlRow = dvl_next.take().expect("a DVL row is next");
            dvl_next = dvl_iter.next().transpose()?;
            let r = &r;
            let w = r.water;
            if r.t > t_imu_end + 1e-9 {
                dvl_unuse(&mut dvl_st, &mut dvl_water, r.line, w, "after the end of the IMU log", format!("time {} s after the last IMU row", r.t));
                continue;
            }
            if r.t <= align_end {
                // The in-motion alignment uses the window's bottom-track velocities (counted used).
                match (in_motion, r.v) {
                    (true, _) if w => dvl_unuse(&mut dvl_st, &mut dvl_water, r.line, w, "water track during the alignment window", "the in-motion alignment needs bottom track".into()),
                    (true, Some(v)) => {
                        if let Err(e) = nav.dvl(&DvlEvent { t: r.t, velocity: Some(v), covariance: None }) {
                            dvl_st.unuse(At::Line(r.line), "refused by the navigator", e.to_string());
                        }
                    }
                    (true, None) => dvl_st.unuse(At::Line(r.line), "invalid (no bottom lock)", "valid = 0: not used by the in-motion alignment"),
                    _ => dvl_unuse(&mut dvl_st, &mut dvl_water, r.line, w, "during the alignment window", format!("time {} s before the navigation start", r.t)),
                }
                continue;
            }
            if let Some(t0) = last_dvl_t {
                if r.t - t0 > 5.0 * nominal {
                    dvl_gaps.push(t0, r.t);
                }
            }
            last_dvl_t = Some(r.t);
            // Too few beams: beam by beam, in bottom or water track (crate::aiding::beams).
            let per_beam = setup.nav.beams.as_ref().and_then(|b| {
                let locked = r.beams.iter().filter(|x| x.is_some()).count();
                let too_few = r.v.is_none() || locked < b.min_beams_for_3d;
                (b.per_beam && locked >= b.min_per_beam() && too_few).then(|| {
                    let mut beams = [None; crate::aiding::beams::MAX_BEAMS];
                    beams[..r.beams.len()].copy_from_slice(&r.beams);
                    BeamsEvent { t: r.t, beams }
                })
            });
            let pushed = match &per_beam {
                Some(e) if w => nav.dvl_water_beams(e),
                Some(e) => nav.dvl_beams(e),
                None if w => nav.dvl_water(&DvlEvent { t: r.t, velocity: r.v, covariance: None }),
                None => nav.dvl(&DvlEvent { t: r.t, velocity: r.v, covariance: None }),
            };
            match pushed {
                Ok(()) => dvl_lines.push_back((r.line, r.v.is_some() || per_beam.is_some(), w)),
                Err(e) => dvl_unuse(&mut dvl_st, &mut dvl_water, r.line, w, "refused by the navigator", e.to_string()),
            }
        }
        // Records of the DVL rows (and the fixes and ranges) applied by this event.
        let mut recs: Vec<UpdateRecord> = Vec::new();
        for r in nav.take_records() {
            if r.aid == Aid::Fix || r.aid == Aid::Range || r.aid == Aid::Heading {
                let (src, line, event) = aid_lines.pop_front().unwrap_or((AidSource::Usbl, 0, None));
                aid_st.account(src, line, &r);
                aid(&AidRecord { source: src, line, t: r.t, status: r.status.name(), nis: r.nis, innovation: r.innovation, t_state: r.t_state, event });
            } else if r.aid == Aid::Dvl || r.aid == Aid::DvlBeams {
                recs.push(r);
            }
        }
        for rec in recs {
            let (line, _, w) = dvl_lines.pop_front().unwrap_or((0, true, false));
            max_abs_lag = max_abs_lag.max(rec.lag.abs());
            use crate::nav::UpdateStatus as S;
            let beams = rec.aid == Aid::DvlBeams;
            match rec.status {
                S::Updated | S::Forced => {
                    dvl_per_beam += beams as u64;
                    if w {
                        dvl_water.used += 1;
                    }
                }
                S::Rejected(crate::filters::RejectReason::Chi2) if beams => {
                    dvl_unuse(&mut dvl_st, &mut dvl_water, line, w, "rejected by the χ² gate (per beam)", format!("NIS {:.1} of the locked beams", rec.nis))
                }
                S::Rejected(_) | S::Failed if beams => dvl_unuse(&mut dvl_st, &mut dvl_water, line, w, "filter update failed (per beam)", "the per-beam update failed".into()),
                S::Unused if beams => {}
                S::NoBottomLock => dvl_unuse(&mut dvl_st, &mut dvl_water, line, w, "invalid (no bottom lock)", "valid = 0: the filter coasts".into()),
                S::Rejected(crate::filters::RejectReason::Chi2) => dvl_unuse(&mut dvl_st, &mut dvl_water, line, w, "rejected by the χ² gate", format!("NIS {:.1}", rec.nis)),
                S::Rejected(_) | S::Failed => dvl_unuse(&mut dvl_st, &mut dvl_water, line, w, "filter update failed", "the Kalman update failed".into()),
                S::Unused | S::Propagated => {}
            }
            epoch(Some(&rec), &nav, rec.status.name());
        }
    }
    // DVL rows still waiting (beyond the last IMU row) were not applied.
    for (line, _, w) in dvl_lines {
        dvl_unuse(&mut dvl_st, &mut dvl_water, line, w, "after the end of the IMU log", "no IMU row reached its time".into());
    }
    for (src, line, _) in aid_lines {
        aid_st.get_mut(src).unuse(At::Line(line), "after the end of the IMU log", "no IMU row reached its time");
    }
    if !nav.is_aligned() {
        return Err(log_error(&setup.imu, None, format!("{}: the IMU log ends inside the alignment window", setup.imu.display())));
    }
    nav.flush();
    epoch(None, &nav, "end-of-imu-log");
    let AidStats { usbl, gps, ranges, heading, declination: heading_declination } = aid_st;
    Ok(LogsRun {
        navigator: nav,
        imu: imu_st,
        dvl: dvl_st,
        depth: depth_st,
        t_start,
        max_abs_lag,
        dvl_gaps,
        imu_rows_bridged: bridged,
        dvl_clock,
        usbl,
        gps,
        ranges,
        heading,
        heading_declination,
        aid_records: Vec::new(),
        dvl_per_beam,
        dvl_water,
    })
}

/// The accounting of the fix and range logs.
struct AidStats {
    usbl: Option<LogStats>,
    gps: Option<LogStats>,
    ranges: Option<LogStats>,
    heading: Option<LogStats>,
    declination: Option<HeadingDeclination>,
}

impl AidStats {
    fn get_mut(&mut self, s: AidSource) -> &mut LogStats {
        match s {
            AidSource::Usbl => self.usbl.as_mut(),
            AidSource::Gps => self.gps.as_mut(),
            AidSource::Range => self.ranges.as_mut(),
            AidSource::Heading => self.heading.as_mut(),
        }
        .expect("a row comes from a log that was read")
    }

    /// Count a fix's or range's outcome.
    fn account(&mut self, s: AidSource, line: u64, r: &UpdateRecord) {
        use crate::nav::UpdateStatus as S;
        let st = self.get_mut(s);
        match r.status {
            S::Updated | S::Forced => {}
            S::Rejected(crate::filters::RejectReason::Chi2) => st.unuse(At::Line(line), "rejected by the χ² gate", format!("NIS {:.1}", r.nis)),
            S::Rejected(_) | S::Failed => st.unuse(At::Line(line), "filter update failed", "the Kalman update failed (or no line of sight)"),
            S::Unused => st.unuse(At::Line(line), "not used", "a free-inertial run"),
            S::NoBottomLock | S::Propagated => {}
        }
    }
}

/// A fix, range or heading as the merge gives it to the run: (time, event, log, line).
type AidEvent = (f64, Event, AidSource, u64);

/// One aiding log's events in its row order (times increasing: the readers refuse a row that
/// does not advance, and a constant latency keeps the order).
type AidIter<'a> = Box<dyn Iterator<Item = Result<AidEvent>> + 'a>;

/// The fix, range and heading logs of a setup (module docs, "Memory"), each read once by
/// [`aid_events`] for its accounting (and whether a heading is magnetic), then again from its
/// start by [`AidLogs::merge`] for the run.
struct AidLogs<'a> {
    usbl: Option<(Passes<'a, FixReader>, &'a AidLog)>,
    gps: Option<(Passes<'a, FixReader>, &'a AidLog)>,
    ranges: Option<(Passes<'a, RangeReader>, &'a AidLog)>,
    /// The log, and the declination added to its magnetic rows, rad.
    heading: Option<(Passes<'a, HeadingReader>, &'a HeadingLog, f64)>,
}

impl<'a> AidLogs<'a> {
    /// The events of every log, merged by time: at equal times USBL before GPS before ranges
    /// before headings (the order of a stable sort of the logs' rows concatenated in that
    /// order, which the run used before the logs were streamed).
    fn merge(&self) -> Result<AidMerge<'_>> {
        let mut streams: Vec<AidIter<'_>> = Vec::new();
        for (src, log) in [(AidSource::Usbl, &self.usbl), (AidSource::Gps, &self.gps)] {
            let Some((p, log)) = log else { continue };
            let (latency, lever) = (log.latency, Vector3::from(log.lever_arm));
            streams.push(Box::new(p.rows()?.map(move |r| {
                r.map(|r: FixRow| {
                    let t = r.t - latency;
                    let covariance = nalgebra::Matrix2::new(r.sigma_north * r.sigma_north, 0.0, 0.0, r.sigma_east * r.sigma_east);
                    (t, Event::Fix(FixEvent { t, lat: r.lat, lon: r.lon, covariance, lever_arm: lever }), src, r.line)
                })
            })));
        }
        if let Some((p, log)) = &self.ranges {
            let lever = Vector3::from(log.lever_arm);
            streams.push(Box::new(p.rows()?.map(move |r| {
                r.map(|r: RangeRow| {
                    let beacon = Beacon { lat: r.beacon_lat, lon: r.beacon_lon, depth: r.beacon_depth };
                    (r.t, Event::Range(RangeEvent { t: r.t, beacon, range: r.range, sigma: r.sigma, lever_arm: lever }), AidSource::Range, r.line)
                })
            })));
        }
        if let Some((p, log, d_rad)) = &self.heading {
            let (sigma, d_rad) = (log.sigma, *d_rad);
            streams.push(Box::new(p.rows()?.map(move |r| {
                r.map(|r: HeadingRow| {
                    let heading = if r.magnetic { r.heading + d_rad } else { r.heading };
                    (r.t, Event::Heading(HeadingEvent { t: r.t, heading, sigma }), AidSource::Heading, r.line)
                })
            })));
        }
        AidMerge::new(streams)
    }
}

/// A k-way merge of the aiding logs' events by time, one event ahead per log.
struct AidMerge<'a> {
    streams: Vec<(AidIter<'a>, Option<AidEvent>)>,
}

impl<'a> AidMerge<'a> {
    fn new(streams: Vec<AidIter<'a>>) -> Result<AidMerge<'a>> {
        let mut out = Vec::with_capacity(streams.len());
        for mut it in streams {
            let head = it.next().transpose()?;
            out.push((it, head));
        }
        Ok(AidMerge { streams: out })
    }

    /// The log whose event is next: the earliest time (`f64::total_cmp`, as the sort), the
    /// first log on a tie.
    fn next_index(&self) -> Option<usize> {
        let mut best: Option<(usize, f64)> = None;
        for (i, (_, head)) in self.streams.iter().enumerate() {
            if let Some((t, ..)) = head {
                if best.map_or(true, |(_, tb)| t.total_cmp(&tb).is_lt()) {
                    best = Some((i, *t));
                }
            }
        }
        best.map(|b| b.0)
    }

    /// The next event's time (∞ when every log is done).
    fn peek_time(&self) -> f64 {
        self.next_index().and_then(|i| self.streams[i].1.map(|e| e.0)).unwrap_or(f64::INFINITY)
    }

    /// The next event, its log read one event further.
    fn next(&mut self) -> Result<Option<AidEvent>> {
        let Some(i) = self.next_index() else { return Ok(None) };
        let (it, head) = &mut self.streams[i];
        let e = head.take();
        *head = it.next().transpose()?;
        Ok(e)
    }
}

/// The fix, range and heading logs of a setup read once (their readers' errors and
/// accounting, and the declination of the magnetic headings), ready to be read again by the
/// run ([`AidLogs::merge`]).
fn aid_events(setup: &LogsSetup) -> Result<(AidLogs<'_>, AidStats)> {
    let mut logs = AidLogs { usbl: None, gps: None, ranges: None, heading: None };
    let mut stats = AidStats { usbl: None, gps: None, ranges: None, heading: None, declination: None };
    for (src, log) in [(AidSource::Usbl, &setup.usbl), (AidSource::Gps, &setup.gps)] {
        let Some(log) = log else { continue };
        let p = Passes::<FixReader>::open(&log.path, 0.0, |_| {})?;
        let st = Some(p.st.clone());
        match src {
            AidSource::Usbl => (logs.usbl, stats.usbl) = (Some((p, log)), st),
            _ => (logs.gps, stats.gps) = (Some((p, log)), st),
        }
    }
    if let Some(log) = &setup.ranges {
        let p = Passes::<RangeReader>::open(&log.path, 0.0, |_| {})?;
        stats.ranges = Some(p.st.clone());
        logs.ranges = Some((p, log));
    }
    if let Some(log) = &setup.heading {
        let mut magnetic = false;
        let p = Passes::<HeadingReader>::open(&log.path, 0.0, |r| magnetic |= r.magnetic)?;
        let declination = match (magnetic, log.declination, log.date) {
            (false, _, _) => None,
            (true, Some(d), _) => Some(HeadingDeclination { deg: d.to_degrees(), source: "aiding.heading_declination".into() }),
            (true, None, Some((y, day))) => {
                let (lat, lon, depth) = setup.position;
                let depth = if depth.is_finite() { depth } else { 0.0 };
                let d = crate::earth::magnetic::declination(lat.to_degrees(), lon.to_degrees(), -depth, y, day)
                    .map_err(|e| Error::invalid("aiding.heading_date", format!("`aiding.heading_date`: {e}")))?;
                Some(HeadingDeclination { deg: d.deg, source: format!("World Magnetic Model at the start position on {}", d.date) })
            }
            (true, None, None) => invalid!(
                "aiding.heading_declination",
                "{}: magnetic headings need the declination: give `aiding.heading_declination` (e.g. \"-3.5 deg\") or `aiding.heading_date` (YYYY-MM-DD, for the World Magnetic Model)",
                log.path.display()
            ),
        };
        let d_rad = declination.as_ref().map(|d| d.deg.to_radians()).unwrap_or(0.0);
        stats.heading = Some(p.st.clone());
        stats.declination = declination;
        logs.heading = Some((p, log, d_rad));
    }
    Ok((logs, stats))
}

/// Fix metrics of a real-data run, against the fixes themselves (there is no truth): for each
/// fix log, the distance between the forward filter's position just before each fix and the
/// fix, its CEP50 and CEP95, and the outcomes.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct FixResiduals {
    /// Fixes applied (used or rejected).
    pub fixes: u64,
    /// Fixes used by the filter.
    pub used: u64,
    /// Outcomes by name.
    pub by_status: std::collections::BTreeMap<&'static str, u64>,
    /// Median of |filter − fix| before the update, m.
    pub cep50_m: f64,
    /// 95th percentile of |filter − fix| before the update, m.
    pub cep95_m: f64,
    /// RMS of |filter − fix| before the update, m.
    pub rms_m: f64,
    /// With smoothing: median of |smoothed track − fix| at the fix's epoch, m (None without).
    pub smoothed_cep50_m: Option<f64>,
    /// With smoothing: 95th percentile of |smoothed track − fix|, m.
    pub smoothed_cep95_m: Option<f64>,
    /// With smoothing: RMS of |smoothed track − fix|, m.
    pub smoothed_rms_m: Option<f64>,
}

impl FixResiduals {
    /// The residuals of one source's records, and with `smoothed` (each record's residual
    /// against the smoothed track, crate::nav::smoothing::aid_residual, in record order) the
    /// smoothed metrics too.
    pub fn of_smoothed(records: &[AidRecord], source: AidSource, smoothed: Option<&[Option<[f64; 2]>]>) -> FixResiduals {
        let mut r = FixResiduals::default();
        let mut d: Vec<f64> = Vec::new();
        let norm = |e: [f64; 2]| if source == AidSource::Range { e[0].abs() } else { e[0].hypot(e[1]) };
        if let Some(sm) = smoothed {
            let mut ds: Vec<f64> =
                records.iter().zip(sm).filter(|(a, _)| a.source == source).filter_map(|(_, e)| e.map(norm)).filter(|e| e.is_finite()).collect();
            if !ds.is_empty() {
                r.smoothed_rms_m = Some((ds.iter().map(|e| e * e).sum::<f64>() / ds.len() as f64).sqrt());
                let (c50, c95) = crate::aiding::fix::cep(&mut ds);
                (r.smoothed_cep50_m, r.smoothed_cep95_m) = (Some(c50), Some(c95));
            }
        }
        for a in records.iter().filter(|a| a.source == source) {
            r.fixes += 1;
            *r.by_status.entry(a.status).or_default() += 1;
            if a.status == "updated" || a.status == "forced" {
                r.used += 1;
            }
            let e = if source == AidSource::Range { a.innovation[0].abs() } else { a.innovation[0].hypot(a.innovation[1]) };
            if e.is_finite() {
                d.push(e);
            }
        }
        r.rms_m = (d.iter().map(|e| e * e).sum::<f64>() / d.len().max(1) as f64).sqrt();
        (r.cep50_m, r.cep95_m) = crate::aiding::fix::cep(&mut d);
        r
    }
}

/// [`FixResiduals`] of one log accumulated record by record, for a run whose records are not
/// kept ([`run_logs_streamed`]): the counts and the sum of squares as they come, the distances
/// for the CEPs in [`OrderStatistics`] (exact, in bounded memory). Without smoothing the
/// result is [`FixResiduals::of_smoothed`]'s of the same records, bit for bit.
#[derive(Debug)]
pub struct FixResidualsStream {
    source: AidSource,
    r: FixResiduals,
    sum_sq: f64,
    d: OrderStatistics,
}

impl FixResidualsStream {
    /// The metrics of `source`'s records (the others are ignored).
    pub fn new(source: AidSource) -> FixResidualsStream {
        FixResidualsStream { source, r: FixResiduals::default(), sum_sq: std::iter::empty::<f64>().sum(), d: OrderStatistics::new(OrderStatistics::IN_MEMORY) }
    }

    /// Count a record.
    pub fn push(&mut self, a: &AidRecord) -> Result<()> {
        if a.source != self.source {
            return Ok(());
        }
        self.r.fixes += 1;
        *self.r.by_status.entry(a.status).or_default() += 1;
        if a.status == "updated" || a.status == "forced" {
            self.r.used += 1;
        }
        let e = if self.source == AidSource::Range { a.innovation[0].abs() } else { a.innovation[0].hypot(a.innovation[1]) };
        if e.is_finite() {
            self.sum_sq += e * e;
            self.d.push(e)?;
        }
        Ok(())
    }

    /// The metrics (no smoothed ones).
    pub fn finish(mut self) -> Result<FixResiduals> {
        let n = self.d.len();
        self.r.rms_m = (self.sum_sq / n.max(1) as f64).sqrt();
        (self.r.cep50_m, self.r.cep95_m) = (self.d.rank_quantile(0.5)?, self.d.rank_quantile(0.95)?);
        Ok(self.r)
    }
}

/// Order statistics of a stream of numbers, exact, in bounded memory: the numbers are held in
/// memory up to a cap, past it all of them go to a temporary file (8 bytes each), and a
/// quantile is found by radix selection over the file — four readings, each counting the
/// next 16 bits of the numbers' total-order keys among those that share the bits found so far
/// (2¹⁶ counters) — instead of a sort. The element is the one
/// [`crate::aiding::fix::cep`] picks from the sorted numbers (rank ⌈p·n⌉, at least 1).
#[derive(Debug)]
pub struct OrderStatistics {
    mem: Vec<f64>,
    cap: usize,
    file: Option<std::io::BufWriter<std::fs::File>>,
    n: usize,
}

impl OrderStatistics {
    /// Numbers held in memory before they go to a file (2 MiB of them).
    pub const IN_MEMORY: usize = 1 << 18;

    /// Empty, holding up to `cap` numbers in memory.
    pub fn new(cap: usize) -> OrderStatistics {
        OrderStatistics { mem: Vec::new(), cap, file: None, n: 0 }
    }

    /// How many numbers were pushed.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether none was.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Add `x`.
    pub fn push(&mut self, x: f64) -> Result<()> {
        use std::io::Write;
        let io = |e| Error::io("write", std::env::temp_dir(), e);
        self.n += 1;
        if self.file.is_none() && self.mem.len() < self.cap {
            self.mem.push(x);
            return Ok(());
        }
        if self.file.is_none() {
            let mut w = std::io::BufWriter::with_capacity(64 << 10, tempfile::tempfile().map_err(io)?);
            for v in self.mem.drain(..) {
                w.write_all(&v.to_le_bytes()).map_err(io)?;
            }
            self.mem = Vec::new();
            self.file = Some(w);
        }
        self.file.as_mut().expect("the file").write_all(&x.to_le_bytes()).map_err(io)
    }

    /// The element of rank ⌈p·n⌉ (at least 1) in `f64::total_cmp` order; NaN when empty.
    pub fn rank_quantile(&mut self, p: f64) -> Result<f64> {
        let n = self.n;
        if n == 0 {
            return Ok(f64::NAN);
        }
        let k = ((p * n as f64).ceil() as usize).clamp(1, n) - 1;
        let Some(w) = self.file.as_mut() else {
            let mut v = self.mem.clone();
            v.sort_by(f64::total_cmp);
            return Ok(v[k]);
        };
        use std::io::{Read, Seek, Write};
        let io = |e| Error::io("read", std::env::temp_dir(), e);
        w.flush().map_err(io)?;
        // The total-order key: unsigned order of the keys is f64::total_cmp's order.
        let key = |x: f64| {
            let b = x.to_bits();
            if b >> 63 == 1 { !b } else { b | (1 << 63) }
        };
        let unkey = |u: u64| f64::from_bits(if u >> 63 == 1 { u & !(1 << 63) } else { !u });
        let (mut prefix, mut rank) = (0u64, k as u64);
        let mut counts = vec![0u64; 1 << 16];
        let mut buf = vec![0u8; 64 << 10];
        for pass in 0..4u32 {
            let shift = 48 - 16 * pass;
            counts.iter_mut().for_each(|c| *c = 0);
            let f = w.get_mut();
            f.seek(std::io::SeekFrom::Start(0)).map_err(io)?;
            let mut left = n * 8;
            while left > 0 {
                let m = left.min(buf.len());
                f.read_exact(&mut buf[..m]).map_err(io)?;
                for c in buf[..m].chunks_exact(8) {
                    let u = key(f64::from_le_bytes(c.try_into().expect("8 bytes")));
                    // Only the numbers whose higher digits are those found so far.
                    if pass == 0 || (u >> (shift + 16)) == prefix {
                        counts[((u >> shift) & 0xFFFF) as usize] += 1;
                    }
                }
                left -= m;
            }
            let mut digit = 0usize;
            while rank >= counts[digit] {
                rank -= counts[digit];
                digit += 1;
            }
            prefix = (prefix << 16) | digit as u64;
        }
        let f = w.get_mut();
        f.seek(std::io::SeekFrom::End(0)).map_err(io)?;
        Ok(unkey(prefix))
    }
}

/// The IMU clock (module docs, "IMU clock") as a state machine over the rows in order: each
/// row becomes its engine event, or the reason it is not used. The accounting pass
/// ([`imu_clock_check`]) and the run each drive their own copy over the same rows, so the run
/// needs no list of events.
#[derive(Debug, Clone)]
struct ImuClock {
    /// `imu.rate` (None: the rows' own times).
    rate: Option<f64>,
    /// 1/rate, or the rows' median interval (the first row's without a rate).
    dt: f64,
    /// Grid origin: the first row's time; its index on the t = 0 grid; whether it is on it.
    t0: f64,
    k0: f64,
    aligned: bool,
    /// The previous used row's grid index (−1 before the first), or its time.
    k_prev: i64,
    prev: Option<f64>,
    /// Rows on the grid whose predecessors were missing.
    bridged: usize,
}

impl ImuClock {
    fn new(rate: Option<f64>, t_first_row: f64, median: f64) -> ImuClock {
        let dt = rate.map(|r| 1.0 / r).unwrap_or(median);
        // Grid times as whole multiples of dt where the grid is aligned with t = 0 (they then
        // match the other logs' printed times exactly), else offsets from t0.
        let k0 = (t_first_row / dt).round();
        let aligned = ((t_first_row / dt) - k0).abs() < 1e-6;
        ImuClock { rate, dt, t0: t_first_row, k0, aligned, k_prev: -1, prev: None, bridged: 0 }
    }

    /// The event of row `r`, or why it is not used (reason, detail).
    fn event(&mut self, r: &ImuRow) -> std::result::Result<ImuEvent, (&'static str, String)> {
        match self.rate {
            Some(rate) => {
                let dt = self.dt;
                let kf = (r.t - self.t0) / dt;
                let k = kf.round() as i64;
                if (kf - k as f64).abs() > 0.5 - 1e-9 || k <= self.k_prev {
                    return Err(("off the sample grid", format!("time {} s is not on the {rate} Hz grid after the previous row", r.t)));
                }
                if self.k_prev >= 0 && k - self.k_prev > 1 {
                    self.bridged += 1;
                }
                self.k_prev = k;
                let t = if self.aligned { (self.k0 + k as f64) * dt } else { self.t0 + k as f64 * dt };
                Ok(ImuEvent::from_rates(t, dt, &r.w, &r.f))
            }
            None => {
                let dt = match self.prev {
                    None => self.dt,
                    Some(p) => r.t - p,
                };
                if !(dt > 0.0) {
                    return Err(("time not increasing", format!("time {} s is not after the previous row", r.t)));
                }
                self.prev = Some(r.t);
                Ok(ImuEvent::from_rates(r.t, dt, &r.w, &r.f))
            }
        }
    }
}

/// What the IMU clock makes of a log, found before the run.
struct ImuClockSummary {
    /// The clock at the first row (the run drives it).
    clock: ImuClock,
    /// The first and the last event.
    first: ImuEvent,
    last: ImuEvent,
    /// Rows bridged after gaps.
    bridged: usize,
    /// The nominal interval, s.
    dt_nominal: f64,
}

/// Run the IMU clock over the rows once, counting each row it does not use (in `st`, in row
/// order), and refuse a rate that does not match the log (more than 5 % of the rows off its
/// grid). At least 2 rows.
fn imu_clock_check(
    rows: impl Iterator<Item = Result<ImuRow>>,
    (n, t_first_row, median): (usize, f64, f64),
    st: &mut LogStats,
    rate: Option<f64>,
    path: &Path,
) -> Result<ImuClockSummary> {
    let clock = ImuClock::new(rate, t_first_row, median);
    let mut c = clock.clone();
    let (mut first, mut last, mut off) = (None, None, 0usize);
    for r in rows {
        let r = r?;
        match c.event(&r) {
            Ok(e) => {
                first.get_or_insert(e);
                last = Some(e);
            }
            Err((reason, detail)) => {
                st.unuse(At::Line(r.line), reason, detail);
                off += 1;
            }
        }
    }
    if let Some(rate) = rate {
        if off as f64 > 0.05 * n as f64 {
            invalid!(
                "imu.rate",
                "{}: {off} of {} IMU rows are off the grid of `imu.rate` = {rate} Hz (the rows' median interval is {:.6} s, {:.3} Hz): give the log's rate, or omit `imu.rate` to use the rows' own times",
                path.display(),
                n,
                median,
                1.0 / median
            );
        }
    }
    // The first row is used (on the grid at k = 0, or with the median interval) unless the
    // offset made the times equal.
    let (Some(first), Some(last)) = (first, last) else {
        return Err(log_error(path, None, format!("{}: no IMU row with an increasing time", path.display())));
    };
    Ok(ImuClockSummary { dt_nominal: clock.dt, clock, first, last, bridged: c.bridged })
}

/// The IMU log as the run reads it: a regular file is read again from its start for each
/// pass (its rows are never all in memory); anything else (a FIFO, a device) cannot be read
/// twice, so its rows are kept from the first reading.
struct ImuSource<'a> {
    path: &'a Path,
    /// `imu.time_offset`, s, added to each row's time (not when 0: the times as read).
    offset: f64,
    /// The rows, when the log is not a regular file.
    memory: Option<Vec<ImuRow>>,
    /// From the first reading: the reader's accounting, the rows, the first and last row's
    /// times and the median interval between rows (NaN with fewer than 2 rows).
    st: LogStats,
    n: usize,
    t_first: f64,
    t_last: f64,
    median: f64,
}

impl<'a> ImuSource<'a> {
    /// Read the log once (the reader's errors and accounting, [`crate::formats::logs::read_imu`]).
    fn open(path: &'a Path, offset: f64) -> Result<ImuSource<'a>> {
        let regular = std::fs::metadata(path).map(|m| m.is_file()).unwrap_or(false);
        let mut rdr = ImuReader::open_path(path)?;
        let mut memory = (!regular).then(Vec::new);
        let (mut n, mut t_first, mut t_last) = (0usize, f64::NAN, f64::NAN);
        let mut intervals = MedianOfIntervals::default();
        while let Some(mut r) = rdr.next_row()? {
            if offset != 0.0 {
                r.t += offset;
            }
            if n == 0 {
                t_first = r.t;
            } else {
                intervals.push(r.t - t_last);
            }
            t_last = r.t;
            n += 1;
            if let Some(m) = memory.as_mut() {
                m.push(r);
            }
        }
        let mut src = ImuSource { path, offset, memory, st: rdr.st, n, t_first, t_last, median: intervals.median() };
        // A jittered clock's median bin, exactly, from a second reading (MedianOfIntervals).
        if intervals.shift.is_some() {
            let mut prev: Option<f64> = None;
            let again = src.rows()?.filter_map(move |r| match r {
                Ok(r) => prev.replace(r.t).map(|p| Ok(r.t - p)),
                Err(e) => Some(Err(e)),
            });
            src.median = intervals.refine(again)?;
        }
        Ok(src)
    }

    /// The rows from the first, again (the reader's rejections are not counted again).
    fn rows(&self) -> Result<Box<dyn Iterator<Item = Result<ImuRow>> + '_>> {
        if let Some(m) = &self.memory {
            return Ok(Box::new(m.iter().map(|r| Ok(*r))));
        }
        let mut rdr = ImuReader::open_path(self.path)?;
        let offset = self.offset;
        Ok(Box::new(std::iter::from_fn(move || rdr.next_row().transpose()).map(move |r| {
            r.map(|mut r| {
                if offset != 0.0 {
                    r.t += offset;
                }
                r
            })
        })))
    }
}

/// The most DVL rows the clock estimate (crate::formats::clock) holds: the log's first
/// 100 000 (28 h of a 1 Hz DVL); a longer log's estimate is that of its first rows.
pub const CLOCK_ROWS: usize = 100_000;

/// A log read row by row ([`DvlReader`], [`DepthReader`], [`FixReader`], [`RangeReader`],
/// [`HeadingReader`]) for [`Passes`].
trait RowLog: Sized {
    type Row: Clone;
    fn open_path(path: &Path) -> Result<Self>;
    fn next_row(&mut self) -> Result<Option<Self::Row>>;
    fn into_stats(self) -> LogStats;
    /// Add `offset` to the row's time.
    fn shift(row: &mut Self::Row, offset: f64);
}

/// [`RowLog`] for a reader with `open_path`, `next_row`, its `st` and rows with a time `t`.
macro_rules! row_log {
    ($($reader:ty => $row:ty),+ $(,)?) => {$(
        impl RowLog for $reader {
            type Row = $row;
            fn open_path(path: &Path) -> Result<Self> {
                <$reader>::open_path(path)
            }
            fn next_row(&mut self) -> Result<Option<$row>> {
                <$reader>::next_row(self)
            }
            fn into_stats(self) -> LogStats {
                self.st
            }
            fn shift(row: &mut $row, offset: f64) {
                row.t += offset;
            }
        }
    )+};
}

row_log!(DvlReader => DvlRow, DepthReader => DepthRow, FixReader => FixRow, RangeReader => RangeRow, HeadingReader => HeadingRow);

/// An aiding log (DVL, depth, fixes, ranges, headings) as the run reads it, as [`ImuSource`] the IMU log: a regular
/// file is read again from its start for each pass, one row in memory; anything else (a FIFO)
/// cannot be read twice, so its rows are kept from the first reading.
struct Passes<'a, L: RowLog> {
    path: &'a Path,
    /// Added to each row's time (not when 0: the times as read).
    offset: f64,
    memory: Option<Vec<L::Row>>,
    /// The reader's accounting, from the first reading.
    st: LogStats,
}

impl<'a, L: RowLog + 'a> Passes<'a, L> {
    /// Read the log once (its reader's errors and accounting), calling `each` with every row
    /// (on the common clock).
    fn open(path: &'a Path, offset: f64, mut each: impl FnMut(&L::Row)) -> Result<Passes<'a, L>> {
        let regular = std::fs::metadata(path).map(|m| m.is_file()).unwrap_or(false);
        let mut rdr = L::open_path(path)?;
        let mut memory = (!regular).then(Vec::new);
        while let Some(mut r) = rdr.next_row()? {
            if offset != 0.0 {
                L::shift(&mut r, offset);
            }
            each(&r);
            if let Some(m) = memory.as_mut() {
                m.push(r);
            }
        }
        Ok(Passes { path, offset, memory, st: rdr.into_stats() })
    }

    /// The rows from the first, again (the reader's rejections are not counted again).
    fn rows(&self) -> Result<Box<dyn Iterator<Item = Result<L::Row>> + '_>> {
        if let Some(m) = &self.memory {
            return Ok(Box::new(m.iter().map(|r| Ok(r.clone()))));
        }
        let mut rdr = L::open_path(self.path)?;
        let offset = self.offset;
        Ok(Box::new(std::iter::from_fn(move || rdr.next_row().transpose()).map(move |r| {
            r.map(|mut r| {
                if offset != 0.0 {
                    L::shift(&mut r, offset);
                }
                r
            })
        })))
    }
}

/// The most distinct intervals (or bins) [`MedianOfIntervals`] holds.
const MEDIAN_CAP: usize = 4096;

/// The median of the intervals between rows in bounded memory. A log on a clock has few
/// distinct intervals: while there are at most [`MEDIAN_CAP`] the count of each is kept and
/// the median is exact, as `sort` then the element at n/2 gives it. A jittered clock has as
/// many as rows: past the cap the intervals are counted in bins of width w = 1 µs · 2^s
/// (bin ⌊⌊x / 1 µs⌋ / 2^s⌋), s raised (two bins merged into one) until at most [`MEDIAN_CAP`]
/// bins remain; [`MedianOfIntervals::median`] is then the midpoint of the bin holding the
/// element at n/2 (within w/2 of it), and [`MedianOfIntervals::refine`], given the intervals
/// again (a second reading of the log), keeps that bin's intervals exactly and returns the
/// exact median — unless the one bin holds more than [`MEDIAN_CAP`] distinct intervals (not
/// a clock: a hostile log), when it stays the midpoint. The state is at most [`MEDIAN_CAP`]
/// tree nodes whatever the log's length (the unit test checks both against the sort).
#[derive(Default)]
struct MedianOfIntervals {
    counts: std::collections::BTreeMap<u64, u64>,
    n: u64,
    /// s, once binned (None: exact).
    shift: Option<u32>,
}

impl MedianOfIntervals {
    /// The key ordering like f64::total_cmp.
    fn key(x: f64) -> u64 {
        let b = x.to_bits();
        if b >> 63 == 1 {
            !b
        } else {
            b | 1 << 63
        }
    }

    fn unkey(k: u64) -> f64 {
        f64::from_bits(if k >> 63 == 1 { k & !(1 << 63) } else { !k })
    }

    /// The bin of `x` at shift `s`, as an ordered key (the bin's sign bit flipped).
    fn bin(x: f64, s: u32) -> u64 {
        let us = (x / 1e-6).floor() as i64;
        (us.div_euclid(1i64 << s.min(62)) as u64) ^ (1 << 63)
    }

    fn push(&mut self, x: f64) {
        let k = match self.shift {
            None => Self::key(x),
            Some(s) => Self::bin(x, s),
        };
        *self.counts.entry(k).or_default() += 1;
        self.n += 1;
        if self.counts.len() > MEDIAN_CAP {
            self.coarsen();
        }
    }

    /// Exact → bins of 1 µs, or shift s → s + 1, until within the cap.
    fn coarsen(&mut self) {
        while self.counts.len() > MEDIAN_CAP {
            let old = std::mem::take(&mut self.counts);
            let s = match self.shift {
                None => {
                    for (k, c) in old {
                        *self.counts.entry(Self::bin(Self::unkey(k), 0)).or_default() += c;
                    }
                    0
                }
                Some(s) => {
                    for (k, c) in old {
                        let b = ((k ^ (1 << 63)) as i64).div_euclid(2);
                        *self.counts.entry(b as u64 ^ (1 << 63)).or_default() += c;
                    }
                    s + 1
                }
            };
            self.shift = Some(s);
        }
    }

    /// The key holding the element at n/2 and that element's rank among the key's.
    fn median_key(&self) -> Option<(u64, u64)> {
        let mut rank = self.n / 2;
        for (&k, &c) in &self.counts {
            if rank < c {
                return Some((k, rank));
            }
            rank -= c;
        }
        None
    }

    /// The element at n/2 of the sorted intervals, or the midpoint of its bin (NaN when there
    /// is none).
    fn median(&self) -> f64 {
        match (self.median_key(), self.shift) {
            (None, _) => f64::NAN,
            (Some((k, _)), None) => Self::unkey(k),
            (Some((k, _)), Some(s)) => (((k ^ (1 << 63)) as i64) as f64 + 0.5) * 1e-6 * (1u64 << s.min(62)) as f64,
        }
    }

    /// The exact median from the same intervals read again, in any order (module docs of
    /// [`MedianOfIntervals`]); [`MedianOfIntervals::median`] when exact already.
    fn refine(&self, intervals: impl Iterator<Item = Result<f64>>) -> Result<f64> {
        let (Some(s), Some((target, rank))) = (self.shift, self.median_key()) else { return Ok(self.median()) };
        let mut exact = MedianOfIntervals::default();
        for x in intervals {
            let x = x?;
            if Self::bin(x, s) == target {
                *exact.counts.entry(Self::key(x)).or_default() += 1;
                if exact.counts.len() > MEDIAN_CAP {
                    return Ok(self.median());
                }
            }
        }
        let mut rank = rank;
        for (&k, &c) in &exact.counts {
            if rank < c {
                return Ok(Self::unkey(k));
            }
            rank -= c;
        }
        Ok(self.median())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fixed LCG in [0, 1).
    fn lcg(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Oracle: crate::aiding::fix::cep's sort. Held in memory, or past a cap of 100 in a file
    /// and selected by radix passes: the same element bit for bit, for distances with repeats,
    /// a negative zero, negative and huge numbers, and for every rank 1 … n of a small set.
    #[test]
    fn order_statistics_select_the_sorted_element_in_memory_and_from_the_file() {
        let mut u = lcg(11);
        let mut xs: Vec<f64> = (0..20_000).map(|i| if i % 9 == 0 { 0.25 } else { 3.0 * u() * u() }).collect();
        xs.extend([0.0, -0.0, -7.5, 1e300, f64::MIN_POSITIVE, 5e-324]);
        for cap in [usize::MAX, 100] {
            let mut o = OrderStatistics::new(cap);
            xs.iter().for_each(|&x| o.push(x).unwrap());
            assert_eq!((o.len(), o.file.is_some()), (xs.len(), cap == 100));
            let (c50, c95) = crate::aiding::fix::cep(&mut xs.clone());
            assert_eq!(o.rank_quantile(0.5).unwrap().to_bits(), c50.to_bits(), "cap {cap}");
            assert_eq!(o.rank_quantile(0.95).unwrap().to_bits(), c95.to_bits(), "cap {cap}");
            // Pushing after a selection appends (the file is read from its start each time).
            o.push(-1e9).unwrap();
            assert_eq!(o.rank_quantile(0.0).unwrap(), -1e9);
        }
        let small = [3.0, 1.0, 2.0, 2.0, -0.0, 0.0, 9.0];
        let mut sorted = small.to_vec();
        sorted.sort_by(f64::total_cmp);
        let mut o = OrderStatistics::new(2);
        small.iter().for_each(|&x| o.push(x).unwrap());
        for k in 1..=small.len() {
            let p = k as f64 / small.len() as f64;
            assert_eq!(o.rank_quantile(p).unwrap().to_bits(), sorted[k - 1].to_bits(), "rank {k}");
        }
        assert!(OrderStatistics::new(4).rank_quantile(0.5).unwrap().is_nan());
    }

    /// Oracle: FixResiduals::of_smoothed over the kept records (without smoothing): the
    /// accumulated metrics equal it field for field, bit for bit, with the distances past the
    /// in-memory cap spilled.
    #[test]
    fn accumulated_fix_metrics_are_those_of_the_kept_records() {
        let mut u = lcg(5);
        let statuses = ["updated", "rejected", "forced", "updated"];
        let records: Vec<AidRecord> = (0..3000)
            .map(|i| {
                let source = [AidSource::Usbl, AidSource::Gps, AidSource::Range, AidSource::Heading][i % 4];
                let innovation = if i % 37 == 0 { [f64::NAN, 1.0] } else { [4.0 * u() - 2.0, 4.0 * u() - 2.0] };
                AidRecord { source, line: i as u64, t: i as f64, status: statuses[i % 7 % 4], nis: u(), innovation, t_state: i as f64, event: None }
            })
            .collect();
        for src in [AidSource::Usbl, AidSource::Gps, AidSource::Range] {
            let mut s = FixResidualsStream::new(src);
            s.d = OrderStatistics::new(50);
            records.iter().for_each(|a| s.push(a).unwrap());
            let got = s.finish().unwrap();
            let want = FixResiduals::of_smoothed(&records, src, None);
            assert_eq!(got, want, "{src:?}");
            assert_eq!((got.rms_m.to_bits(), got.cep50_m.to_bits(), got.cep95_m.to_bits()), (want.rms_m.to_bits(), want.cep50_m.to_bits(), want.cep95_m.to_bits()));
        }
        // No record: the same NaN CEPs and zero RMS as the kept-records path.
        let (a, b) = (FixResidualsStream::new(AidSource::Gps).finish().unwrap(), FixResiduals::of_smoothed(&[], AidSource::Gps, None));
        assert_eq!((a.rms_m.to_bits(), a.cep50_m.is_nan(), a.fixes), (b.rms_m.to_bits(), b.cep50_m.is_nan(), b.fixes));
    }

    /// Oracle: the whole list. A log alternating rows and gaps 10⁵ times lists the first and
    /// last GapList::KEEP gaps exactly, counts every gap, and the omitted ones' count and length
    /// are the whole list's minus the listed.
    #[test]
    fn the_gap_list_keeps_its_ends_and_counts_the_rest() {
        let all: Vec<(f64, f64)> = (0..100_000).map(|k| (10.0 * k as f64, 10.0 * k as f64 + 6.0 + (k % 3) as f64)).collect();
        let mut g = GapList::default();
        all.iter().for_each(|&(a, b)| g.push(a, b));
        let k = GapList::KEEP;
        let listed: Vec<(f64, f64)> = g.listed().copied().collect();
        assert_eq!(listed.len(), 2 * k);
        assert_eq!(&listed[..k], &all[..k]);
        assert_eq!(&listed[k..], &all[all.len() - k..]);
        assert_eq!((g.count, g.omitted.0), (all.len() as u64, (all.len() - 2 * k) as u64));
        let len = |v: &[(f64, f64)]| v.iter().map(|(a, b)| b - a).sum::<f64>();
        assert!((g.total_s - len(&all)).abs() < 1e-6 && (g.omitted.1 - len(&all[k..all.len() - k])).abs() < 1e-6);
        // Fewer gaps than KEEP: all listed, none omitted.
        let mut g = GapList::default();
        all[..10].iter().for_each(|&(a, b)| g.push(a, b));
        assert_eq!((g.listed().count(), g.omitted.0), (10, 0));
    }

    /// Oracle: a stable sort of the logs' events concatenated in log order (what the run did
    /// before the logs were streamed). Four logs with many equal times merge in that order.
    /// Records of every kind through the temporary file come back bit for bit, in order (NaN,
    /// −0, the largest line number, a record without an event), and the t_state order is
    /// tracked.
    #[test]
    fn aid_records_round_trip_through_their_file() {
        let fix = FixEvent { t: 1.5, lat: 0.52, lon: -2.1, covariance: nalgebra::Matrix2::new(1.0, 0.25, 0.5, 4.0), lever_arm: Vector3::new(0.1, -0.2, 0.3) };
        let range = RangeEvent { t: 2.5, beacon: Beacon { lat: 0.5, lon: 0.2, depth: 150.0 }, range: 99.0, sigma: 1.5, lever_arm: Vector3::new(-1.0, 2.0, -3.0) };
        let heading = HeadingEvent { t: 3.5, heading: -0.7, sigma: 0.01 };
        let rec = |source, line, status, t_state: f64, event| AidRecord { source, line, t: t_state + 0.125, status, nis: f64::NAN, innovation: [-0.0, 1e-300], t_state, event };
        let records = [
            rec(AidSource::Usbl, 4, "updated", 1.0, Some(Event::Fix(fix))),
            rec(AidSource::Range, u64::MAX, "rejected", 2.0, Some(Event::Range(range))),
            rec(AidSource::Heading, 7, "updated", 2.0, Some(Event::Heading(heading))),
            rec(AidSource::Gps, 9, "late", 3.0, None),
        ];
        let mut f = AidRecordFile::new().unwrap();
        for r in &records {
            f.push(r).unwrap();
        }
        assert_eq!(f.len(), 4);
        assert!(f.in_state_order());
        let mut back = f.reader().unwrap();
        for r in &records {
            let b = back.next_record().unwrap().expect("a record");
            assert_eq!(format!("{b:?}"), format!("{r:?}"));
            assert_eq!((b.innovation[0].to_bits(), b.nis.is_nan(), b.event), (r.innovation[0].to_bits(), true, r.event));
        }
        assert!(back.next_record().unwrap().is_none());
        let mut f = AidRecordFile::new().unwrap();
        f.push(&records[1]).unwrap();
        f.push(&records[0]).unwrap();
        assert!(!f.in_state_order());
    }

    #[test]
    fn the_aid_merge_is_the_stable_sort_of_the_logs() {
        let mut u = lcg(2);
        let mut logs: Vec<Vec<AidEvent>> = Vec::new();
        let srcs = [AidSource::Usbl, AidSource::Gps, AidSource::Range, AidSource::Heading];
        for (i, src) in srcs.iter().enumerate() {
            let mut t = -0.0f64;
            let v = (0..500)
                .map(|k| {
                    // Times on a 0.5 s grid (many ties across logs), increasing within a log.
                    t += 0.5 * (1.0 + (4.0 * u()).floor());
                    (t, Event::Tick(t), *src, (i * 1000 + k) as u64)
                })
                .collect();
            logs.push(v);
        }
        let mut want: Vec<AidEvent> = logs.concat();
        want.sort_by(|a, b| a.0.total_cmp(&b.0));
        let streams: Vec<AidIter<'_>> = logs.iter().map(|v| Box::new(v.clone().into_iter().map(Ok)) as AidIter<'_>).collect();
        let mut m = AidMerge::new(streams).unwrap();
        let mut got = Vec::new();
        while m.peek_time().is_finite() {
            let t = m.peek_time();
            let e = m.next().unwrap().unwrap();
            assert_eq!(e.0, t);
            got.push((e.0, e.2, e.3));
        }
        assert!(m.next().unwrap().is_none());
        assert_eq!(got, want.iter().map(|e| (e.0, e.2, e.3)).collect::<Vec<_>>());
    }

    /// The oracle: sort, then the element at n/2.
    fn sorted_median(xs: &[f64]) -> f64 {
        let mut v = xs.to_vec();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    }

    #[test]
    fn median_of_intervals_is_exact_on_a_clock_and_bounded_on_a_jittered_one() {
        let fed = |xs: &[f64]| {
            let mut m = MedianOfIntervals::default();
            xs.iter().for_each(|&x| m.push(x));
            m
        };
        let again = |xs: &[f64]| xs.iter().map(|&x| Ok(x)).collect::<Vec<Result<f64>>>().into_iter();
        // A clock with a few distinct intervals (rounding of 1/200 s, a dropped row): exact.
        let xs: Vec<f64> = (0..10_000).map(|i| [0.005, 0.005000000000000001, 0.004999999999999999, 0.01][i % 7 % 4]).collect();
        let m = fed(&xs);
        assert_eq!((m.median().to_bits(), m.shift), (sorted_median(&xs).to_bits(), None));
        assert_eq!(m.refine(again(&xs)).unwrap().to_bits(), sorted_median(&xs).to_bits());
        // A jittered 100 Hz clock (±200 µs uniform, a fixed LCG): as many distinct intervals
        // as rows, held in at most MEDIAN_CAP bins of 1 µs, the median within w/2, and exact
        // after the second reading.
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut u = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let xs: Vec<f64> = (0..1_000_000).map(|_| 0.01 + 400e-6 * (u() - 0.5)).collect();
        let m = fed(&xs);
        assert!(m.counts.len() <= MEDIAN_CAP);
        assert_eq!(m.shift, Some(0));
        let exact = sorted_median(&xs);
        assert!((m.median() - exact).abs() <= 0.5e-6 + 1e-15, "{} vs {exact}", m.median());
        assert_eq!(m.refine(again(&xs)).unwrap().to_bits(), exact.to_bits());
        // Intervals spread over seconds (an irregular clock): the bins widen, the bound holds,
        // the second reading is exact.
        let xs: Vec<f64> = (0..200_000).map(|_| 0.01 + 5.0 * u() * u()).collect();
        let m = fed(&xs);
        let s = m.shift.expect("binned");
        let w = 1e-6 * (1u64 << s) as f64;
        assert!(m.counts.len() <= MEDIAN_CAP && s > 0, "{} bins of {w}", m.counts.len());
        let exact = sorted_median(&xs);
        assert!((m.median() - exact).abs() <= 0.5 * w + 1e-12, "{} vs {exact}, w {w}", m.median());
        assert_eq!(m.refine(again(&xs)).unwrap().to_bits(), exact.to_bits());
        // A bin with more distinct intervals than the cap (no clock does that): the midpoint.
        let xs: Vec<f64> = (0..20_000).map(|i| 0.01 + 1e-10 * i as f64).chain((0..20_000).map(|i| i as f64 * 1e-3)).collect();
        let m = fed(&xs);
        assert_eq!(m.refine(again(&xs)).unwrap().to_bits(), m.median().to_bits());
    }
}
