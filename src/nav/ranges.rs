//! The physical range of every number a scenario file or a process configuration holds
//! (issue 9, "Physical ranges"): one table, [`RANGES`], checked on the parsed TOML before the
//! tables are deserialised, so that an absurd value (`speed = "1e6 m/s"`, a σ of `1e30 m`,
//! `rate = "0 Hz"`, `latitude = "95 deg"`, a negative duration, `nan`) is refused with the key
//! named instead of running into NaN or an allocation failure. docs/formats.md and
//! docs/simulation.md show the same table ([`markdown_table`] writes it; a unit test checks the
//! docs hold every row).
//!
//! A key is dotted as in the file, with array indices left out: every element of
//! `dvl.lever_arm = ["0 m", "1 m", "0 m"]` is checked against `dvl.lever_arm`, every
//! `[[trajectory.segment]]`'s `duration` against `trajectory.segment.duration`. A key may have
//! rows of several dimensions (a segment's `to` is a speed or a depth); the row whose dimension
//! the written unit belongs to applies. A value that does not parse (unknown unit, wrong
//! dimension) is left to the deserialiser, whose message names the unit problem; strings that
//! are names (`kind`, `grade`) and booleans have no row.
//!
//! The ranges are wide, the envelope of any vehicle and sensor this crate models, not
//! recommendations: an AUV's speed is at most 30 m/s (≈ 58 kn), a depth at most 12 000 m
//! (the deepest ocean is 10 935 m), a lever arm at most 100 m, a gyro bias at most 10 deg/s,
//! a time offset between two clocks at most 10¹⁰ s (a log in Unix time against one from zero
//! is ≈ 1.7·10⁹ s). Relations between keys (a turn longer than its ramps, an interval that is
//! a whole number of IMU samples, a trajectory's speed everywhere) are checked where the
//! tables are resolved.

use crate::error::{Error, Result};
use crate::math::units::{parse_quantity, Dim};

/// What a key holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// A quantity written with its unit, `"<number> <unit>"` of this dimension.
    Qty(Dim),
    /// A bare number (TOML float or integer).
    Number,
    /// A bare integer.
    Integer,
}

/// The valid range of one key: `min ≤ v ≤ max` (`min < v` when `open_min`), SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// The key, dotted, without array indices.
    pub key: &'static str,
    /// What the key holds.
    pub kind: Kind,
    /// Smallest value, SI.
    pub min: f64,
    /// Whether `min` itself is excluded (a rate, an interval, a duration of 0 is meaningless).
    pub open_min: bool,
    /// Largest value, SI.
    pub max: f64,
    /// The unit the range is written in (messages, docs); "" for numbers.
    pub unit: &'static str,
}

const DEG: f64 = std::f64::consts::PI / 180.0;
const DAY: f64 = 86_400.0;
/// Longest duration of a simulated or recorded mission accepted anywhere, s (30 days).
pub const MAX_DURATION: f64 = 30.0 * DAY;
/// Longest correlation time, s (≈ 32 years: beyond it a Markov process is a constant).
pub const MAX_CORRELATION_TIME: f64 = 1e9;
/// Largest |time offset| between two logs' clocks, s.
pub const MAX_TIME_OFFSET: f64 = 1e10;

macro_rules! r {
    ($key:literal, $dim:ident, $min:expr, open, $max:expr, $unit:literal) => {
        Range { key: $key, kind: Kind::Qty(Dim::$dim), min: $min, open_min: true, max: $max, unit: $unit }
    };
    ($key:literal, $dim:ident, $min:expr, $max:expr, $unit:literal) => {
        Range { key: $key, kind: Kind::Qty(Dim::$dim), min: $min, open_min: false, max: $max, unit: $unit }
    };
}
macro_rules! n {
    ($key:literal, $kind:ident, $min:expr, open, $max:expr) => {
        Range { key: $key, kind: Kind::$kind, min: $min, open_min: true, max: $max, unit: "" }
    };
    ($key:literal, $kind:ident, $min:expr, $max:expr) => {
        Range { key: $key, kind: Kind::$kind, min: $min, open_min: false, max: $max, unit: "" }
    };
}

/// Every numeric key of a scenario file and a process configuration, with its range (SI).
pub const RANGES: &[Range] = &[
    // [trajectory] (scenario)
    r!("trajectory.latitude", Angle, -85.0 * DEG, 85.0 * DEG, "deg"),
    r!("trajectory.longitude", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    r!("trajectory.depth", Length, -100.0, 12_000.0, "m"),
    r!("trajectory.heading", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    r!("trajectory.speed", Velocity, 0.0, 30.0, "m/s"),
    r!("trajectory.ramp", Time, 0.0, 3600.0, "s"),
    r!("trajectory.preset.duration", Time, 0.0, open, MAX_DURATION, "s"),
    n!("trajectory.preset.lines", Integer, 1.0, 1000.0),
    r!("trajectory.preset.line_length", Length, 0.0, open, 1e6, "m"),
    r!("trajectory.preset.spacing", Length, 0.0, 1e5, "m"),
    r!("trajectory.preset.turn_rate", AngularRate, 0.0, open, 30.0 * DEG, "deg/s"),
    r!("trajectory.preset.dive_depth", Length, 0.0, 12_000.0, "m"),
    r!("trajectory.preset.vertical_speed", Velocity, 0.0, open, 10.0, "m/s"),
    r!("trajectory.preset.transit_length", Length, 0.0, 1e7, "m"),
    r!("trajectory.segment.duration", Time, 0.0, open, MAX_DURATION, "s"),
    r!("trajectory.segment.angle", Angle, -3600.0 * DEG, 3600.0 * DEG, "deg"),
    r!("trajectory.segment.rate", AngularRate, 0.0, open, 30.0 * DEG, "deg/s"),
    r!("trajectory.segment.to", Velocity, 0.0, 30.0, "m/s"),
    r!("trajectory.segment.to", Length, -100.0, 12_000.0, "m"),
    // [start] (process configuration)
    r!("start.latitude", Angle, -85.0 * DEG, 85.0 * DEG, "deg"),
    r!("start.longitude", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    r!("start.depth", Length, -100.0, 12_000.0, "m"),
    r!("start.heading", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    r!("start.pitch", Angle, -90.0 * DEG, 90.0 * DEG, "deg"),
    r!("start.roll", Angle, -180.0 * DEG, 180.0 * DEG, "deg"),
    r!("start.alignment", Time, 0.0, open, DAY, "s"),
    r!("start.velocity", Velocity, -30.0, 30.0, "m/s"),
    // [imu]
    r!("imu.rate", Frequency, 1.0, 10_000.0, "Hz"),
    r!("imu.max_gap", Time, 0.0, open, 60.0, "s"),
    r!("imu.time_offset", Time, -MAX_TIME_OFFSET, MAX_TIME_OFFSET, "s"),
    r!("imu.gyro.bias", AngularRate, 0.0, 10.0 * DEG, "deg/s"),
    r!("imu.gyro.markov_sigma", AngularRate, 0.0, 10.0 * DEG, "deg/s"),
    r!("imu.gyro.markov_time", Time, 0.0, open, MAX_CORRELATION_TIME, "s"),
    r!("imu.gyro.white", AngleRandomWalk, 0.0, 100.0 * DEG / 60.0, "deg/sqrt(h)"),
    r!("imu.gyro.scale_factor", Dimensionless, 0.0, 0.1, ""),
    r!("imu.accel.bias", Acceleration, 0.0, 1.0 * crate::math::units::G0, "g"),
    r!("imu.accel.markov_sigma", Acceleration, 0.0, 1.0 * crate::math::units::G0, "g"),
    r!("imu.accel.markov_time", Time, 0.0, open, MAX_CORRELATION_TIME, "s"),
    r!("imu.accel.white", VelocityRandomWalk, 0.0, 1.0, "m/s/sqrt(s)"),
    r!("imu.accel.scale_factor", Dimensionless, 0.0, 0.1, ""),
    // [dvl]
    r!("dvl.interval", Time, 0.0, open, 3600.0, "s"),
    r!("dvl.offset_sigma", Velocity, 0.0, 1.0, "m/s"),
    r!("dvl.offset_correlation_time", Time, 0.0, open, MAX_CORRELATION_TIME, "s"),
    r!("dvl.drift_angle_sigma", Angle, 0.0, 10.0 * DEG, "deg"),
    r!("dvl.drift_angle_correlation_time", Time, 0.0, open, MAX_CORRELATION_TIME, "s"),
    r!("dvl.scale_factor_sigma", Dimensionless, 0.0, 0.1, ""),
    r!("dvl.noise_sigma", Velocity, 0.0, open, 1.0, "m/s"),
    r!("dvl.lever_arm", Length, -100.0, 100.0, "m"),
    r!("dvl.time_offset", Time, -MAX_TIME_OFFSET, MAX_TIME_OFFSET, "s"),
    r!("dvl.clock_offset", Time, -5.0, 5.0, "s"),
    r!("dvl.misalignment", Angle, -10.0 * DEG, 10.0 * DEG, "deg"),
    r!("dvl.max_altitude", Length, 0.0, open, 1000.0, "m"),
    r!("dvl.seabed_depth", Length, 0.0, 12_000.0, "m"),
    r!("dvl.outages", Time, 0.0, MAX_DURATION, "s"),
    r!("dvl.dropout_probability", Dimensionless, 0.0, 1.0, ""),
    r!("dvl.outlier_probability", Dimensionless, 0.0, 1.0, ""),
    r!("dvl.outlier_sigma", Velocity, 0.0, 100.0, "m/s"),
    // [dvl.beams]
    r!("dvl.beams.angle", Angle, 0.0, open, 80.0 * DEG, "deg"),
    n!("dvl.beams.count", Integer, 3.0, 4.0),
    r!("dvl.beams.azimuth", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    n!("dvl.beams.min_beams_for_3d", Integer, 3.0, 4.0),
    r!("dvl.beams.sigma", Velocity, 0.0, open, 1.0, "m/s"),
    r!("dvl.beams.vertical_sigma", Velocity, 0.0, open, 10.0, "m/s"),
    r!("dvl.beams.loss_probability", Dimensionless, 0.0, 1.0, ""),
    n!("dvl.beams.outage.beams", Integer, 1.0, 4.0),
    r!("dvl.beams.outage.start", Time, 0.0, MAX_DURATION, "s"),
    r!("dvl.beams.outage.end", Time, 0.0, MAX_DURATION, "s"),
    // [dvl.water_track]
    r!("dvl.water_track.noise_sigma", Velocity, 0.0, open, 1.0, "m/s"),
    // [current] (scenario)
    r!("current.east", Velocity, -10.0, 10.0, "m/s"),
    r!("current.north", Velocity, -10.0, 10.0, "m/s"),
    r!("current.amplitude", Velocity, 0.0, 10.0, "m/s"),
    r!("current.period", Time, 0.0, open, MAX_CORRELATION_TIME, "s"),
    r!("current.phase", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    r!("current.markov_sigma", Velocity, 0.0, 10.0, "m/s"),
    r!("current.markov_time", Time, 0.0, open, MAX_CORRELATION_TIME, "s"),
    // [depth_sensor]
    r!("depth_sensor.bias", Length, 0.0, 100.0, "m"),
    r!("depth_sensor.noise", Length, 0.0, 100.0, "m"),
    r!("depth_sensor.interval", Time, 0.0, open, 3600.0, "s"),
    r!("depth_sensor.loop_time_constant", Time, 0.0, open, 1e5, "s"),
    r!("depth_sensor.time_offset", Time, -MAX_TIME_OFFSET, MAX_TIME_OFFSET, "s"),
    // [output] (scenario): how often the per-epoch outputs are kept; also a whole number of
    // `dvl.interval`s and at most the mission (checked by the scenario).
    r!("output.interval", Time, 0.0, open, MAX_DURATION, "s"),
    // [initial]
    r!("initial.position", Length, 0.0, 1e5, "m"),
    r!("initial.velocity", Velocity, 0.0, 50.0, "m/s"),
    r!("initial.attitude", Angle, 0.0, 90.0 * DEG, "deg"),
    r!("initial.heading", Angle, 0.0, 180.0 * DEG, "deg"),
    r!("initial.alignment", Time, 0.0, open, DAY, "s"),
    // [filter]
    n!("filter.gate", Number, 0.0, 1e6),
    n!("filter.gate_probability", Number, 0.0, open, 1.0),
    n!("filter.gate_max_rejections", Integer, 0.0, 1e6),
    n!("filter.states", Integer, 13.0, 16.0),
    r!("filter.max_step", Time, 0.0, open, 3600.0, "s"),
    r!("filter.current.sigma", Velocity, 0.0, open, 10.0, "m/s"),
    r!("filter.current.correlation_time", Time, 0.0, open, MAX_CORRELATION_TIME, "s"),
    r!("filter.time_offset.sigma", Time, 0.0, open, 5.0, "s"),
    n!("filter.sage_husa.fading", Number, 0.0, open, 1.0),
    n!("filter.sage_husa.floor", Number, 0.0, open, 1e6),
    n!("filter.sage_husa.ceiling", Number, 0.0, open, 1e6),
    n!("filter.vb.tau", Number, 0.0, open, 1e6),
    n!("filter.vb.rho", Number, 0.0, open, 1.0),
    n!("filter.vb.iterations", Integer, 1.0, 1000.0),
    // [mounting]
    r!("mounting.imu.yaw", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    r!("mounting.imu.pitch", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    r!("mounting.imu.roll", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    n!("mounting.imu.matrix", Number, -1.0, 1.0),
    r!("mounting.imu.lever_arm", Length, -100.0, 100.0, "m"),
    r!("mounting.dvl.yaw", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    r!("mounting.dvl.pitch", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    r!("mounting.dvl.roll", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    n!("mounting.dvl.matrix", Number, -1.0, 1.0),
    r!("mounting.dvl.lever_arm", Length, -100.0, 100.0, "m"),
    // [usbl] (scenario)
    r!("usbl.interval", Time, 0.0, open, DAY, "s"),
    r!("usbl.start", Time, 0.0, MAX_DURATION, "s"),
    r!("usbl.sigma_fraction", Dimensionless, 0.0, 1.0, ""),
    r!("usbl.sigma_floor", Length, 0.0, 1e4, "m"),
    r!("usbl.ship_offset", Length, -1e5, 1e5, "m"),
    r!("usbl.transducer_depth", Length, -100.0, 12_000.0, "m"),
    r!("usbl.latency", Time, 0.0, 60.0, "s"),
    r!("usbl.lever_arm", Length, -100.0, 100.0, "m"),
    r!("usbl.outlier_probability", Dimensionless, 0.0, 1.0, ""),
    r!("usbl.outlier_sigma", Length, 0.0, 1e5, "m"),
    // [gps] (scenario)
    r!("gps.surface_at", Time, 0.0, MAX_DURATION, "s"),
    r!("gps.surface_duration", Time, 0.0, open, DAY, "s"),
    r!("gps.vertical_speed", Velocity, 0.0, open, 10.0, "m/s"),
    r!("gps.interval", Time, 0.0, open, 3600.0, "s"),
    r!("gps.sigma", Length, 0.0, 1e4, "m"),
    r!("gps.max_depth", Length, 0.0, 100.0, "m"),
    r!("gps.dvl_min_depth", Length, 0.0, 1000.0, "m"),
    r!("gps.lever_arm", Length, -100.0, 100.0, "m"),
    // [beacons] (scenario)
    r!("beacons.interval", Time, 0.0, open, DAY, "s"),
    r!("beacons.sigma", Length, 0.0, 1e4, "m"),
    r!("beacons.max_range", Length, 0.0, open, 1e6, "m"),
    r!("beacons.lever_arm", Length, -100.0, 100.0, "m"),
    r!("beacons.beacon.east", Length, -1e6, 1e6, "m"),
    r!("beacons.beacon.north", Length, -1e6, 1e6, "m"),
    r!("beacons.beacon.depth", Length, -100.0, 12_000.0, "m"),
    // [heading_sensor] (scenario)
    r!("heading_sensor.interval", Time, 0.0, open, DAY, "s"),
    r!("heading_sensor.sigma", Angle, 0.0, open, 180.0 * DEG, "deg"),
    r!("heading_sensor.bias", Angle, -180.0 * DEG, 180.0 * DEG, "deg"),
    // [aiding] (process configuration)
    r!("aiding.usbl_lever_arm", Length, -100.0, 100.0, "m"),
    r!("aiding.usbl_latency", Time, 0.0, 60.0, "s"),
    r!("aiding.gps_lever_arm", Length, -100.0, 100.0, "m"),
    r!("aiding.range_lever_arm", Length, -100.0, 100.0, "m"),
    r!("aiding.heading_sigma", Angle, 0.0, open, 180.0 * DEG, "deg"),
    r!("aiding.heading_declination", Angle, -180.0 * DEG, 180.0 * DEG, "deg"),
    // [bag.topics."NAME"] (process bag configuration; `*` is any topic)
    r!("bag.topics.*.mounting", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    r!("bag.topics.*.water_density", Density, 500.0, 2000.0, "kg/m^3"),
    r!("bag.topics.*.atmospheric_pressure", Pressure, 0.0, 2e5, "Pa"),
    r!("bag.topics.*.gravity", Acceleration, 9.7, 9.9, "m/s^2"),
    r!("bag.topics.*.sigma", Length, 0.0, open, 1e4, "m"),
    r!("bag.topics.*.lever_arm", Length, -100.0, 100.0, "m"),
];

/// Every numeric key of a parameter set of the seed's model (`auvnav paper --params FILE`,
/// src/paper/params.rs; one set at the top level), with its range (SI). The names are the
/// file's own (`initial.position` is the σ of δL and δλ, an angle, not a scenario's metres),
/// so they are a table of their own, checked by [`check_params_toml`]. The relations of the
/// set (a duration that is a whole number of steps, |latitude| < 89°) stay in
/// `ParamSet::validate`.
pub const PARAMS_RANGES: &[Range] = &[
    r!("earth.radius", Length, 1e6, 1e8, "km"),
    r!("earth.gravity", Acceleration, 1.0, 30.0, "m/s^2"),
    r!("earth.rate", AngularRate, 0.0, 1e-3, "rad/s"),
    r!("scenario.latitude", Angle, -89.0 * DEG, 89.0 * DEG, "deg"),
    r!("scenario.longitude", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    r!("scenario.speed", Velocity, 0.0, 30.0, "m/s"),
    r!("scenario.heading", Angle, -360.0 * DEG, 360.0 * DEG, "deg"),
    r!("scenario.step", Time, 0.0, open, 3600.0, "s"),
    r!("scenario.duration", Time, 0.0, open, MAX_DURATION, "s"),
    r!("initial.position", Angle, 0.0, 10.0 * DEG, "deg"),
    r!("initial.velocity", Velocity, 0.0, 50.0, "m/s"),
    r!("initial.attitude", Angle, 0.0, 90.0 * DEG, "deg"),
    r!("gyro.drift_sigma", AngularRate, 0.0, 10.0 * DEG, "deg/s"),
    r!("gyro.correlation_time", Time, 0.0, open, MAX_CORRELATION_TIME, "s"),
    r!("accel.sigma", Acceleration, 0.0, 1.0 * crate::math::units::G0, "g"),
    r!("accel.q_time", Time, 0.0, 3600.0, "s"),
    r!("dvl.offset_sigma", Velocity, 0.0, 1.0, "m/s"),
    r!("dvl.offset_correlation_time", Time, 0.0, open, MAX_CORRELATION_TIME, "s"),
    r!("dvl.drift_angle_sigma", Angle, 0.0, 10.0 * DEG, "deg"),
    r!("dvl.drift_angle_correlation_time", Time, 0.0, open, MAX_CORRELATION_TIME, "s"),
    r!("dvl.scale_factor_sigma", Dimensionless, 0.0, 0.1, ""),
    r!("dvl.noise_sigma", Velocity, 0.0, open, 1.0, "m/s"),
];

/// The rows of `key`.
pub fn ranges_of(key: &str) -> impl Iterator<Item = &'static Range> + '_ {
    rows(RANGES, key)
}

fn rows<'a>(table: &'static [Range], key: &'a str) -> impl Iterator<Item = &'static Range> + 'a {
    table.iter().filter(move |r| r.key == key)
}

impl Range {
    /// SI value of one `unit`.
    fn factor(&self) -> f64 {
        match self.kind {
            Kind::Qty(d) if !self.unit.is_empty() => parse_quantity(&format!("1 {}", self.unit), d).unwrap_or(1.0),
            _ => 1.0,
        }
    }

    /// Whether `v` (SI) is inside the range (NaN is not).
    pub fn contains(&self, v: f64) -> bool {
        let lo = if self.open_min { v > self.min } else { v >= self.min };
        lo && v <= self.max
    }

    /// The range as written in messages and the docs: `0 … 30 m/s`, `> 0 … 3600 s`.
    pub fn describe(&self) -> String {
        let f = self.factor();
        let g = |x: f64| {
            let v = x / f;
            // Round away the binary noise of the unit conversions (85° → 84.99999999999999).
            let r = (v * 1e9).round() / 1e9;
            format!("{}", if r == 0.0 { 0.0 } else { r })
        };
        let unit = if self.unit.is_empty() { String::new() } else { format!(" {}", self.unit) };
        let lo = if self.open_min { format!("> {}", g(self.min)) } else { g(self.min) };
        format!("{lo} … {}{unit}", g(self.max))
    }
}

/// Check every numeric leaf of a parsed scenario file or process configuration against
/// [`RANGES`]; the error names the key (and, through the caller's context, the file).
pub fn check_toml(value: &toml::Value) -> Result<()> {
    walk(value, &mut String::new(), RANGES)
}

/// Check every numeric leaf of a parsed parameter file (`paper --params FILE`) against
/// [`PARAMS_RANGES`]; the error names the key.
pub fn check_params_toml(value: &toml::Value) -> Result<()> {
    walk(value, &mut String::new(), PARAMS_RANGES)
}

fn walk(v: &toml::Value, path: &mut String, table: &'static [Range]) -> Result<()> {
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                let len = path.len();
                // The tables of `[bag.topics."NAME"]` are named by the user: one row for all.
                let any = path == "bag.topics";
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(if any { "*" } else { k });
                walk(x, path, table)?;
                path.truncate(len);
            }
            Ok(())
        }
        toml::Value::Array(a) => a.iter().try_for_each(|x| walk(x, path, table)),
        toml::Value::String(s) => {
            let Some((r, si)) = rows(table, path).find_map(|r| match r.kind {
                Kind::Qty(d) => parse_quantity(s, d).ok().map(|si| (r, si)),
                _ => None,
            }) else {
                // NaN and ∞ are refused here, naming the key: the deserialiser's own message
                // names only the table inside a `[[trajectory.segment]]`.
                if let Some(r) = rows(table, path).next() {
                    let number = s.trim().split(|c: char| c.is_whitespace()).next().unwrap_or("");
                    if number.parse::<f64>().is_ok_and(|x| !x.is_finite()) {
                        return Err(out_of_range(path, &format!("\"{s}\""), r));
                    }
                }
                // No row, or a unit the deserialiser will refuse with its own message.
                return Ok(());
            };
            if r.contains(si) {
                Ok(())
            } else {
                Err(out_of_range(path, &format!("\"{s}\""), r))
            }
        }
        toml::Value::Integer(i) => number(path, *i as f64, &i.to_string(), table),
        toml::Value::Float(x) => number(path, *x, &x.to_string(), table),
        _ => Ok(()),
    }
}

fn number(path: &str, v: f64, written: &str, table: &'static [Range]) -> Result<()> {
    // A bare number where a quantity with a unit is expected is left to the deserialiser
    // ("has no unit"); a dimensionless quantity may be written bare.
    let bare = |r: &&Range| matches!(r.kind, Kind::Number | Kind::Integer | Kind::Qty(Dim::Dimensionless));
    match rows(table, path).find(bare) {
        Some(r) if !r.contains(v) || (r.kind == Kind::Integer && v.fract() != 0.0) => Err(out_of_range(path, written, r)),
        _ => Ok(()),
    }
}

fn out_of_range(path: &str, written: &str, r: &Range) -> Error {
    Error::invalid(path, format!("`{path}` = {written} is out of range: {} (docs/formats.md, \"Valid ranges\")", r.describe()))
}

/// The table as Markdown rows `| key | range |`, in [`RANGES`] order (docs/formats.md).
pub fn markdown_table() -> String {
    markdown_of(RANGES)
}

/// [`PARAMS_RANGES`] as Markdown rows, in its order (docs/formats.md, "Valid ranges").
pub fn params_markdown_table() -> String {
    markdown_of(PARAMS_RANGES)
}

fn markdown_of(table: &[Range]) -> String {
    let mut s = String::from("| key | valid range |\n|---|---|\n");
    for r in table {
        s += &format!("| `{}` | {} |\n", r.key, r.describe());
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_docs_show_every_range_as_the_table_has_it() {
        let docs = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/formats.md")).unwrap();
        for line in markdown_table().lines().skip(2).chain(params_markdown_table().lines().skip(2)) {
            assert!(docs.contains(line), "docs/formats.md lacks the row {line}");
        }
    }

    #[test]
    fn the_built_in_parameter_sets_lie_inside_their_ranges_and_bad_values_name_the_key() {
        let text = include_str!("../../params/seed.toml");
        let sets: toml::Value = toml::from_str(text).unwrap();
        for (name, set) in sets.as_table().unwrap() {
            check_params_toml(set).unwrap_or_else(|e| panic!("built-in set {name}: {e}"));
        }
        // Each row's bound, crossed: the row's own message, naming the key. A value one
        // hundredth of the span beyond the bound (or 0 for an open lower bound).
        for r in PARAMS_RANGES {
            let (table, leaf) = r.key.split_once('.').unwrap();
            let f = r.factor();
            let beyond = if r.open_min { r.min } else { r.max + 0.01 * (r.max - r.min).max(1.0) };
            let unit = if r.unit.is_empty() { String::new() } else { format!(" {}", r.unit) };
            let t: toml::Value = toml::from_str(&format!("[{table}]\n{leaf} = \"{:e}{unit}\"", beyond / f)).unwrap();
            let e = check_params_toml(&t).unwrap_err();
            assert!(matches!(&e, Error::Invalid { key, .. } if key == r.key), "{}: {e}", r.key);
            assert!(e.to_string().contains(&r.describe()), "{}: {e}", r.key);
        }
        // The scenario table does not apply: a scenario's initial.position is metres.
        let t: toml::Value = toml::from_str("[initial]\nposition = \"5 deg\"").unwrap();
        assert!(check_params_toml(&t).is_ok());
    }

    #[test]
    fn describe_writes_the_bounds_in_the_rows_unit() {
        let r = ranges_of("trajectory.latitude").next().unwrap();
        assert_eq!(r.describe(), "-85 … 85 deg");
        let r = ranges_of("dvl.interval").next().unwrap();
        assert_eq!(r.describe(), "> 0 … 3600 s");
        assert!(!r.contains(f64::NAN) && !r.contains(0.0) && r.contains(1.0));
    }

    #[test]
    fn nan_and_infinity_are_refused_by_key_even_inside_a_tagged_table() {
        for v in ["nan s", "inf s", "-inf s", "NaN s"] {
            let t: toml::Value = toml::from_str(&format!("[[trajectory.segment]]\ntype = \"hold\"\nduration = \"{v}\"")).unwrap();
            let e = check_toml(&t).unwrap_err().to_string();
            assert!(e.contains("`trajectory.segment.duration`"), "{v}: {e}");
        }
    }

    #[test]
    fn a_segment_target_is_checked_in_the_dimension_it_is_written_in() {
        let t: toml::Value = toml::from_str("[[trajectory.segment]]\ntype = \"depth\"\nto = \"20000 m\"\nduration = \"1 s\"").unwrap();
        assert!(check_toml(&t).unwrap_err().to_string().contains("trajectory.segment.to"));
        let t: toml::Value = toml::from_str("[[trajectory.segment]]\ntype = \"speed\"\nto = \"20 m/s\"\nduration = \"1 s\"").unwrap();
        check_toml(&t).unwrap();
    }
}
