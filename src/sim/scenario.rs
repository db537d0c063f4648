//! Scenario files for `auvnav simulate` (`scenarios/*.toml`): the trajectory, the sensors and
//! their errors, the initial uncertainty and the filter. Every table denies unknown keys, every
//! physical value carries its unit (crate::math::units::Qty), and [`Scenario::from_file`] validates
//! what a parse cannot, naming the key and the file.

use crate::aiding::{depth::{DepthModel, DepthSpec}, dvl::{DvlModel, DvlSpec}};
use crate::aiding::fix::{GpsModel, GpsSpec, UsblModel, UsblSpec};
use crate::aiding::range::{BeaconsModel, BeaconsSpec};
use crate::nav::config::{FilterOptions, Mounting, MountingSpec};
use crate::ins::imu_model::{AccelErrors, GyroErrors, ImuModel};
use crate::sim::trajectory::{Profile, Surfacing, TrajectorySpec};
use crate::math::units::{Frequency, Qty};
use crate::error::{invalid, Error, Result, ResultExt};
use serde::Deserialize;
use std::path::Path;

pub use crate::nav::config::{EarthChoice, FilterSpec, Initial, InitialSpec};

fn hundred_hz() -> Qty<Frequency> {
    Qty::new(100.0)
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// The `[imu]` table.
pub struct ImuSpec {
    /// A grade of params/imu.toml; `gyro` / `accel` tables override its triads.
    pub grade: Option<String>,
    #[serde(default = "hundred_hz")]
    /// Sample rate (default 100 Hz).
    pub rate: Qty<Frequency>,
    /// `[imu.gyro]`: gyro errors, overriding the grade's.
    pub gyro: Option<GyroErrors>,
    /// `[imu.accel]`: accelerometer errors, overriding the grade's.
    pub accel: Option<AccelErrors>,
}

/// The file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    #[serde(default)]
    /// What the scenario shows.
    pub description: String,
    #[serde(default)]
    /// `earth`: the Earth model (default WGS-84).
    pub earth: EarthChoice,
    /// `[trajectory]`.
    pub trajectory: TrajectorySpec,
    /// `[imu]`.
    pub imu: ImuSpec,
    /// `[dvl]`.
    pub dvl: DvlSpec,
    /// `[depth_sensor]` (default [`DepthModel::DEFAULT`]).
    pub depth_sensor: Option<DepthSpec>,
    /// `[initial]`.
    pub initial: ScenarioInitialSpec,
    #[serde(default)]
    /// `[filter]` (default: the defaults of every key).
    pub filter: FilterSpec,
    #[serde(default)]
    /// `[mounting]`: how the IMU and the DVL sit on the vehicle (default: their axes are the
    /// vehicle's). The simulated sensors then report in their own axes, and the engine turns
    /// them back (crate::sim::sensors::mounted).
    pub mounting: MountingSpec,
    /// `[usbl]`: USBL fixes from a support ship (default none).
    pub usbl: Option<UsblSpec>,
    /// `[gps]`: surfacings with GPS fixes (default none).
    pub gps: Option<GpsSpec>,
    /// `[beacons]`: ranges to acoustic beacons (default none).
    pub beacons: Option<BeaconsSpec>,
    /// `[heading_sensor]`: a compass or AHRS heading (crate::aiding::heading; default none).
    pub heading_sensor: Option<crate::aiding::heading::HeadingSensorSpec>,
    /// `[output]`: how often the per-epoch outputs are kept (default every DVL epoch).
    pub output: Option<OutputSpec>,
    /// `[current]`: the ocean current the water track measures against (needs
    /// `[dvl.water_track]`; default none).
    pub current: Option<CurrentSpec>,
}

/// The `[initial]` table of a scenario: the filter's initial 1σ errors (also the truth's
/// spread), as a process configuration's [`InitialSpec`], and the in-motion start
/// (`alignment_mode = "in-motion"`, `alignment = "120 s"`: [`InMotionStart`]), which a process
/// configuration writes in `[start]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioInitialSpec {
    /// 1σ horizontal position error per axis.
    pub position: Qty<crate::math::units::Length>,
    /// 1σ horizontal velocity error per axis.
    pub velocity: Qty<crate::math::units::Velocity>,
    /// 1σ tilt (and heading, unless `heading` is given) error; required unless the start is
    /// in motion (then refused: the alignment gives the attitude and its σ).
    pub attitude: Option<Qty<crate::math::units::Angle>>,
    /// 1σ heading error (default: `attitude`); refused with an in-motion start.
    pub heading: Option<Qty<crate::math::units::Angle>>,
    /// The in-motion alignment's window (with `alignment_mode = "in-motion"`).
    pub alignment: Option<Qty<crate::math::units::Time>>,
    /// `"in-motion"`: the filter starts at the end of the window from the in-motion DVL-aided
    /// alignment (crate::ins::oba) of the run's own IMU and DVL samples over it.
    pub alignment_mode: Option<String>,
}

/// An in-motion start of a scenario (`[initial] alignment_mode = "in-motion"`): the IMU
/// samples and DVL pings of the first `window` seconds go to the in-motion alignment of the
/// navigator (crate::nav::Start::InMotion, what `process` runs); the filter starts at the
/// window's end with the alignment's attitude and σ, the last ping's velocity, and the true
/// position plus the drawn `[initial] position` error (crate::sim::closed_loop).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InMotionStart {
    /// The window, s: a whole number of DVL intervals.
    pub window: f64,
    /// DVL epochs in the window: the outputs start at the first DVL epoch after it.
    pub epochs: usize,
    /// The heading σ the alignment predicts with a bottom-track ping at every DVL epoch of
    /// the window (crate::ins::oba::heading_sigma), rad.
    pub predicted_sigma: f64,
}

/// Fewest DVL intervals an in-motion alignment window may hold.
pub const MIN_ALIGNMENT_PINGS: usize = 5;

impl ScenarioInitialSpec {
    /// The σ in SI, and whether the start is in motion (with its window, s); naming the
    /// offending key. With an in-motion start the tilt and heading σ are 0 here: the filter
    /// takes them from the alignment.
    pub fn resolve(&self) -> Result<(Initial, Option<f64>)> {
        let window = match (self.alignment_mode.as_deref(), self.alignment) {
            (Some("in-motion"), Some(w)) => Some(w.si),
            (Some("in-motion"), None) => invalid!("initial.alignment", "`initial.alignment_mode = \"in-motion\"` needs `initial.alignment`, the window (e.g. \"120 s\")"),
            (Some("at-rest"), _) => invalid!("initial.alignment_mode", "`initial.alignment_mode = \"at-rest\"` is not simulated: a scenario's vehicle is under way; use \"in-motion\", or give `initial.attitude` (a start from the truth plus drawn errors)"),
            (Some(m), _) => invalid!("initial.alignment_mode", "`initial.alignment_mode` must be \"in-motion\", got {m:?}"),
            (None, Some(_)) => invalid!("initial.alignment", "`initial.alignment` (the window) needs `initial.alignment_mode = \"in-motion\"`"),
            (None, None) => None,
        };
        let (tilt, heading) = match (window, self.attitude, self.heading) {
            (Some(_), Some(_), _) => invalid!("initial.attitude", "`initial.attitude` is given with `initial.alignment_mode = \"in-motion\"`: the alignment finds the attitude and its σ; remove `initial.attitude`"),
            (Some(_), None, Some(_)) => invalid!("initial.heading", "`initial.heading` is given with `initial.alignment_mode = \"in-motion\"`: the alignment finds the heading from nothing, and its σ; remove `initial.heading`"),
            (Some(_), None, None) => (0.0, 0.0),
            (None, None, _) => invalid!("initial.attitude", "`initial.attitude` (the initial tilt σ) is required, unless the start is in motion (`initial.alignment_mode = \"in-motion\"`)"),
            (None, Some(a), h) => (a.si, h.map(|q| q.si).unwrap_or(a.si)),
        };
        let initial = Initial { position: self.position.si, velocity: self.velocity.si, tilt, heading };
        initial.validate()?;
        if let Some(w) = window {
            if !(w > 0.0 && w.is_finite()) {
                invalid!("initial.alignment", "`initial.alignment` must be a positive time, got {w} s");
            }
        }
        Ok((initial, window))
    }
}

/// The `[current]` table: the simulated current field (crate::sim::sensors::CurrentField),
/// c(t) = (east, north) + amplitude (sin(2πt/period + phase), cos(2πt/period + phase)).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentSpec {
    /// Constant eastward part (default 0).
    pub east: Option<Qty<crate::math::units::Velocity>>,
    /// Constant northward part (default 0).
    pub north: Option<Qty<crate::math::units::Velocity>>,
    /// Amplitude of the rotating part (default 0).
    pub amplitude: Option<Qty<crate::math::units::Velocity>>,
    /// Period of the rotating part (required with an amplitude).
    pub period: Option<Qty<crate::math::units::Time>>,
    /// Phase of the rotating part at t = 0 (default 0).
    pub phase: Option<Qty<crate::math::units::Angle>>,
    /// σ of a Gauss–Markov part per axis, drawn per run (default 0: none).
    pub markov_sigma: Option<Qty<crate::math::units::Velocity>>,
    /// Its correlation time (required with `markov_sigma`).
    pub markov_time: Option<Qty<crate::math::units::Time>>,
}

impl CurrentSpec {
    /// The field in SI, naming the offending key.
    pub fn model(&self) -> Result<crate::sim::sensors::CurrentField> {
        let v = |q: &Option<Qty<crate::math::units::Velocity>>| q.map(|x| x.si).unwrap_or(0.0);
        let (east, north, amplitude) = (v(&self.east), v(&self.north), v(&self.amplitude));
        for (k, x) in [("current.east", east), ("current.north", north)] {
            if !x.is_finite() {
                invalid!(k, "`{k}` must be a finite speed");
            }
        }
        if !(amplitude >= 0.0 && amplitude.is_finite()) {
            invalid!("current.amplitude", "`current.amplitude` must be a non-negative speed, got {amplitude} m/s");
        }
        let period = match (self.period.map(|q| q.si), amplitude > 0.0) {
            (Some(p), _) if !(p > 0.0 && p.is_finite()) => invalid!("current.period", "`current.period` must be a positive time, got {p} s"),
            (Some(p), true) => p,
            (Some(_), false) => invalid!("current.period", "`current.period` is given without `current.amplitude`"),
            (None, true) => invalid!("current.period", "`current.amplitude` needs `current.period`"),
            (None, false) => f64::INFINITY,
        };
        let markov_sigma = self.markov_sigma.map(|q| q.si).unwrap_or(0.0);
        if !(markov_sigma >= 0.0 && markov_sigma.is_finite()) {
            invalid!("current.markov_sigma", "`current.markov_sigma` must be a non-negative speed, got {markov_sigma} m/s");
        }
        let markov_time = match (self.markov_time.map(|q| q.si), markov_sigma > 0.0) {
            (Some(t), true) if t > 0.0 && t.is_finite() => t,
            (Some(t), true) => invalid!("current.markov_time", "`current.markov_time` must be a positive time, got {t} s"),
            (Some(_), false) => invalid!("current.markov_time", "`current.markov_time` is given without `current.markov_sigma`"),
            (None, true) => invalid!("current.markov_time", "`current.markov_sigma` needs `current.markov_time`"),
            (None, false) => f64::INFINITY,
        };
        Ok(crate::sim::sensors::CurrentField { mean: [east, north], amplitude, period, phase: self.phase.map(|q| q.si).unwrap_or(0.0), markov_sigma, markov_time })
    }
}

/// The `[output]` table: the per-epoch outputs (nav.csv rows, statistics.csv rows, the plots'
/// series) are kept every `interval`, a whole number of `dvl.interval`s (docs/simulation.md,
/// "Memory and length"); the filter still runs at every DVL epoch.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Output interval (default `dvl.interval`).
    pub interval: Qty<crate::math::units::Time>,
}

/// A validated scenario in SI, with its timing resolved.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file's stem.
    pub name: String,
    /// What the scenario shows.
    pub description: String,
    /// The Earth model.
    pub earth: EarthChoice,
    /// The trajectory as written.
    pub trajectory: TrajectorySpec,
    /// The trajectory's motion profile.
    pub profile: Profile,
    /// The IMU's error model.
    pub imu: ImuModel,
    /// IMU sample interval, s.
    pub dt: f64,
    /// The DVL's error model.
    pub dvl: DvlModel,
    /// The depth sensor's error model.
    pub depth: DepthModel,
    /// Initial 1σ errors.
    pub initial: Initial,
    /// The filter (kind, discretisation, Jacobians, states, gate), the same schema as a
    /// process configuration's.
    pub filter: FilterOptions,
    /// Filter epochs (one per DVL ping interval) and IMU samples per epoch.
    pub epochs: usize,
    /// IMU samples per filter epoch (DVL ping).
    pub epoch_samples: usize,
    /// IMU samples per depth reading.
    pub depth_samples: usize,
    /// Truth is recorded every this many samples.
    pub record_every: usize,
    /// The sensors' mounting rotations (the DVL's lever arm from the IMU is in `dvl`).
    pub mounting: Mounting,
    /// USBL fixes.
    pub usbl: Option<UsblModel>,
    /// Surfacings and GPS fixes.
    pub gps: Option<GpsModel>,
    /// Beacon ranges.
    pub beacons: Option<BeaconsModel>,
    /// Compass or AHRS headings.
    pub heading_sensor: Option<crate::aiding::heading::HeadingSensorModel>,
    /// The DVL's beams (`[dvl.beams]`, crate::aiding::beams): beam-by-beam lock loss and
    /// per-beam updates.
    pub beams: Option<crate::aiding::beams::BeamsModel>,
    /// The outputs are kept every this many DVL epochs (`[output] interval`, default 1).
    pub output_every: usize,
    /// The DVL's water track beyond its bottom-lock altitude (`[dvl.water_track]`).
    pub water_track: Option<crate::aiding::dvl::WaterTrackModel>,
    /// The ocean current (`[current]`; zero when absent).
    pub current: Option<crate::sim::sensors::CurrentField>,
    /// The simulated DVL's clock offset δt (`dvl.clock_offset`), s: a ping stamped t reports
    /// the velocity of t − δt (crate::aiding::dvl, "Clock offset"); 0 by default.
    pub dvl_clock_offset: f64,
    /// An in-motion start (`[initial] alignment_mode = "in-motion"`); None: the filter starts
    /// at t = 0 from the truth plus errors drawn from `initial`.
    pub in_motion: Option<InMotionStart>,
}

/// DVL epochs in `interval` (and in `start`), which must be whole numbers: the simulation
/// emits fixes and ranges at DVL epochs, where the truth is recorded.
fn epochs_in(key: &str, interval: f64, dvl_interval: f64) -> Result<usize> {
    samples_in(key, interval, dvl_interval).map_err(|_| {
        Error::invalid(key, format!("`{key}` ({interval} s) must be a whole number of `dvl.interval`s ({dvl_interval} s)"))
    })
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// Number of IMU samples in `interval`, which must be a whole number (the simulation emits
/// each measurement on an IMU sample; the engine itself takes measurements at any time).
fn samples_in(key: &str, interval: f64, dt: f64) -> Result<usize> {
    let n = interval / dt;
    let r = n.round();
    if (n - r).abs() > 1e-6 || r < 1.0 {
        invalid!(key, "`{key}` ({interval} s) must be a whole number of IMU samples (IMU interval {dt} s)");
    }
    Ok(r as usize)
}

pub use crate::nav::config::parse_filter_kind;

/// Largest vehicle speed a scenario may reach (30 m/s ≈ 58 kn): beyond any AUV.
pub const MAX_SPEED: f64 = 30.0;
/// IMU rates accepted, Hz.
pub const IMU_RATE_RANGE: (f64, f64) = (1.0, 10_000.0);
/// Longest DVL interval, s.
pub const MAX_DVL_INTERVAL: f64 = 3600.0;

/// The physical ranges of a scenario's quantities (docs/simulation.md), checked at load so
/// that an absurd value is an error naming its key, not NaN in the outputs: the IMU rate,
/// the DVL interval, and the speed along the whole trajectory (sampled at 10 000 points and
/// every second of the first hour).
fn check_ranges(rate: f64, dvl: &crate::aiding::dvl::DvlModel, profile: &crate::sim::trajectory::Profile) -> Result<()> {
    if !(rate >= IMU_RATE_RANGE.0 && rate <= IMU_RATE_RANGE.1) {
        invalid!("imu.rate", "`imu.rate` = {rate} Hz is out of range: {} to {} Hz", IMU_RATE_RANGE.0, IMU_RATE_RANGE.1);
    }
    if !(dvl.interval <= MAX_DVL_INTERVAL) {
        invalid!("dvl.interval", "`dvl.interval` = {} s is out of range: at most {MAX_DVL_INTERVAL} s", dvl.interval);
    }
    let d = profile.duration;
    let times = (0..=10_000).map(|k| d * k as f64 / 10_000.0).chain((0..3600).map(f64::from).filter(|&t| t <= d));
    for t in times {
        let v = profile.kinematics(t).vel.norm();
        if !(v <= MAX_SPEED) {
            invalid!("trajectory", "the trajectory's speed reaches {v} m/s at t = {t:.0} s: out of range, at most {MAX_SPEED} m/s");
        }
    }
    Ok(())
}

/// The in-motion start of a window of `window` s, checked against the mission (`epochs` DVL
/// epochs, outputs every `output_every`) and the declared sensors: a whole number of DVL
/// intervals, at least [`MIN_ALIGNMENT_PINGS`] of them, shorter than the mission with an output
/// epoch after it, and a predicted heading σ (a bottom-track ping at every DVL epoch) within
/// crate::ins::oba::MAX_IN_MOTION_HEADING_SIGMA, the navigator's limit.
fn in_motion_start(window: f64, epochs: usize, output_every: usize, imu: &ImuModel, dvl: &DvlModel, traj: &TrajectorySpec, earth: &dyn crate::earth::EarthModel) -> Result<InMotionStart> {
    let k = "initial.alignment";
    let n = epochs_in(k, window, dvl.interval)?;
    if n < MIN_ALIGNMENT_PINGS {
        invalid!(k, "`{k}` ({window} s) holds {n} DVL intervals ({} s each): an in-motion alignment needs at least {MIN_ALIGNMENT_PINGS} pings", dvl.interval);
    }
    let after = epochs / output_every - n / output_every;
    if n >= epochs || after == 0 {
        invalid!(k, "`{k}` ({window} s) is not shorter than the mission ({:.0} s): the filter would start after its last output epoch", epochs as f64 * dvl.interval);
    }
    let times: Vec<f64> = (1..=n).map(|i| i as f64 * dvl.interval).collect();
    let (lat, h) = (traj.latitude.si, -traj.depth.si);
    let errors = crate::ins::oba::AlignmentErrors::white(imu, dvl.noise_sigma).with_dvl(dvl.scale_sigma, dvl.offset_sigma, dvl.offset_time, dvl.drift_sigma, dvl.drift_time);
    let sigma = crate::ins::oba::heading_sigma(&times, window, lat, earth.gravity(lat, h), earth.rate(), &errors);
    if !(sigma <= crate::ins::oba::MAX_IN_MOTION_HEADING_SIGMA) {
        invalid!(
            k,
            "with the declared gyro (`[imu]`) an in-motion alignment over `{k}` = {window} s would find the heading only to {:.1}° (1σ), beyond the {:.0}° the navigator starts from (the heading comes from the Earth rate: crate::ins::oba); use a better gyro or a longer window, or start from `initial.attitude` without `initial.alignment_mode`",
            sigma.to_degrees(),
            crate::ins::oba::MAX_IN_MOTION_HEADING_SIGMA.to_degrees()
        );
    }
    Ok(InMotionStart { window, epochs: n, predicted_sigma: sigma })
}

impl ScenarioFile {
    /// Validate the file and resolve its timing; `name` names the scenario.
    pub fn resolve(self, name: &str) -> Result<Scenario> {
        let earth = self.earth.model();
        let gps = self.gps.as_ref().map(GpsSpec::model).transpose()?;
        let surfacing = gps.as_ref().map(|g| Surfacing { at: &g.surface_at, duration: g.surface_duration, vertical_speed: g.vertical_speed });
        let profile = self.trajectory.profile_with_surfacings(earth.as_ref(), surfacing.as_ref())?;
        let rate = self.imu.rate.si;
        if !(rate > 0.0) {
            invalid!("imu.rate", "`imu.rate` must be positive, got {rate} Hz");
        }
        let dt = 1.0 / rate;
        let imu = crate::ins::imu_model::model_from(self.imu.grade.as_deref(), self.imu.gyro.as_ref(), self.imu.accel.as_ref())?;
        for (key, given) in [("dvl.time_offset", self.dvl.time_offset.is_some()), ("depth_sensor.time_offset", self.depth_sensor.as_ref().is_some_and(|d| d.time_offset.is_some()))] {
            if given {
                invalid!(key, "`{key}` corrects a recorded log's clock and does not apply to a simulation; remove it");
            }
        }
        let mut dvl = self.dvl.model()?;
        let beams = self.dvl.beams_model()?;
        let water_track = self.dvl.water_track_model()?;
        if water_track.is_some() && dvl.max_altitude.is_none() {
            invalid!("dvl.water_track", "`[dvl.water_track]` takes over beyond the bottom-lock altitude: give `dvl.max_altitude` and `dvl.seabed_depth`");
        }
        let current = self.current.as_ref().map(CurrentSpec::model).transpose()?;
        if current.is_some() && water_track.is_none() {
            invalid!("current", "`[current]` is measured only by a water-tracking DVL: give `[dvl.water_track]`, or remove `[current]`");
        }
        let (mounting, lever) = self.mounting.resolve(dvl.lever_arm, self.dvl.lever_arm.is_some())?;
        dvl.lever_arm = lever;
        let depth = match &self.depth_sensor {
            Some(d) => d.model()?,
            None => DepthModel::DEFAULT,
        };
        let (initial, window) = self.initial.resolve()?;
        let filter = self.filter.resolve()?;
        // A named `filter.states` layout against the sensor models (crate::nav::layout).
        let mut check = crate::nav::NavConfig::new(self.earth, imu, dvl.clone(), depth, initial);
        check.filter = filter;
        check.beams = beams.clone();
        check.water_track = water_track;
        check.validate()?;
        let epoch_samples = samples_in("dvl.interval", dvl.interval, dt)?;
        let depth_samples = samples_in("depth_sensor.interval", depth.interval, dt)?;
        let epochs = (profile.duration / dvl.interval + 1e-9).floor() as usize;
        if epochs == 0 {
            invalid!("dvl.interval", "the trajectory ({:.1} s) is shorter than one `dvl.interval`", profile.duration);
        }
        // The truth keeps every IMU increment (48 bytes a sample) for all runs to share.
        if profile.duration / dt > 2.0e7 {
            invalid!(
                "imu.rate",
                "the trajectory ({:.0} s at {rate} Hz = {:.0} IMU samples) would need {:.1} GB for its truth (48 bytes a sample), above the 2e7 samples (≈ 1 GB) a truth may hold; lower `imu.rate` or shorten it",
                profile.duration,
                profile.duration / dt,
                profile.duration / dt * 48.0 / 1e9);
        }
        check_ranges(rate, &dvl, &profile)?;
        let record_every = gcd(epoch_samples, depth_samples);
        let usbl = self.usbl.as_ref().map(UsblSpec::model).transpose()?;
        if let Some(u) = &usbl {
            epochs_in("usbl.interval", u.interval, dvl.interval)?;
            epochs_in("usbl.start", u.start, dvl.interval)?;
        }
        if let Some(g) = &gps {
            epochs_in("gps.interval", g.interval, dvl.interval)?;
        }
        let beacons = self.beacons.as_ref().map(BeaconsSpec::model).transpose()?;
        if let Some(b) = &beacons {
            epochs_in("beacons.interval", b.interval, dvl.interval)?;
        }
        let heading_sensor = self.heading_sensor.as_ref().map(|h| h.model()).transpose()?;
        if let Some(h) = &heading_sensor {
            epochs_in("heading_sensor.interval", h.interval, dvl.interval)?;
        }
        let output_every = match &self.output {
            None => 1,
            Some(o) => {
                let iv = o.interval.si;
                if !(iv.is_finite() && iv > 0.0) {
                    invalid!("output.interval", "`output.interval` must be a positive time, got {iv} s");
                }
                let n = epochs_in("output.interval", iv, dvl.interval)?;
                if n > epochs {
                    invalid!("output.interval", "`output.interval` ({iv} s) is longer than the simulation ({:.0} s): no output epoch", epochs as f64 * dvl.interval);
                }
                n
            }
        };
        let dvl_clock_offset = self.dvl.clock_offset.map(|q| q.si).unwrap_or(0.0);
        if !(dvl_clock_offset.abs() <= 5.0) {
            invalid!("dvl.clock_offset", "`dvl.clock_offset` must be a time between -5 s and 5 s, got {dvl_clock_offset} s");
        }
        let in_motion = match window {
            None => None,
            Some(w) => Some(in_motion_start(w, epochs, output_every, &imu, &dvl, &self.trajectory, earth.as_ref())?),
        };
        Ok(Scenario {
            in_motion,
            dvl_clock_offset,
            output_every,
            name: name.to_string(),
            description: self.description,
            earth: self.earth,
            trajectory: self.trajectory,
            profile,
            imu,
            dt,
            dvl,
            depth,
            initial,
            filter,
            epochs,
            epoch_samples,
            depth_samples,
            record_every,
            mounting,
            usbl,
            gps,
            beacons,
            heading_sensor,
            beams,
            water_track,
            current,
        })
    }
}

impl Scenario {
    /// Parse and validate a scenario from TOML text.
    pub fn from_str(text: &str, name: &str) -> Result<Scenario> {
        // Every number against its physical range first (crate::nav::ranges), naming the key.
        let value: toml::Value = toml::from_str(text).map_err(|e| Error::toml(name, text, &e))?;
        crate::nav::ranges::check_toml(&value)?;
        let f: ScenarioFile = toml::from_str(text).map_err(|e| Error::toml(name, text, &e))?;
        f.resolve(name)
    }

    /// Read, parse and validate a scenario file; errors name the file and the key.
    pub fn from_file(path: &Path) -> Result<Scenario> {
        // At most 16 MiB (the size limit of formats::bounded, which this sibling layer
        // cannot use): `/dev/zero` or an endless FIFO is refused, not read until memory runs out.
        const MAX: u64 = 16 << 20;
        let mut text = String::new();
        std::fs::File::open(path)
            .and_then(|f| std::io::Read::read_to_string(&mut std::io::Read::take(f, MAX + 1), &mut text))
            .map_err(|e| Error::io("read scenario file", path, e))?;
        if text.len() as u64 > MAX {
            return Err(Error::Parse { what: path.display().to_string(), line: None, message: format!("{}: more than {MAX} bytes: not a scenario file", path.display()) });
        }
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        Scenario::from_str(&text, &name).with_context(|| format!("in scenario file {}", path.display()))
    }

    /// The same scenario at another IMU rate (tests use lower rates where the statistics do
    /// not depend on it).
    pub fn with_imu_rate(&self, hz: f64) -> Result<Scenario> {
        let mut s = self.clone();
        s.dt = 1.0 / hz;
        s.epoch_samples = samples_in("dvl.interval", s.dvl.interval, s.dt)?;
        s.depth_samples = samples_in("depth_sensor.interval", s.depth.interval, s.dt)?;
        s.record_every = gcd(s.epoch_samples, s.depth_samples);
        Ok(s)
    }

    /// Simulated duration, s.
    pub fn duration(&self) -> f64 {
        self.epochs as f64 * self.dvl.interval
    }

    /// Output epochs: every [`Scenario::output_every`]-th DVL epoch (after the in-motion
    /// alignment's window, if any: [`Scenario::first_epoch`]).
    pub fn output_epochs(&self) -> usize {
        self.epochs / self.output_every - self.first_epoch() / self.output_every
    }

    /// DVL epochs before the filter starts: the in-motion alignment's window (0 without it).
    /// The outputs are of epochs k > this (1-based).
    pub fn first_epoch(&self) -> usize {
        self.in_motion.map_or(0, |m| m.epochs)
    }

    /// IMU samples of the simulated duration.
    pub fn samples(&self) -> usize {
        self.epochs * self.epoch_samples
    }
}
