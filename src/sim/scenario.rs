//! Scenario files for `auvnav simulate` (`scenarios/*.toml`): the trajectory, the sensors and
//! their errors, the initial uncertainty and the filter. Every table denies unknown keys, every
//! physical value carries its unit (crate::math::units::Qty), and [`Scenario::from_file`] validates
//! what a parse cannot, naming the key and the file.

use crate::aiding::depth::{DepthModel, DepthSpec};
use crate::aiding::dvl::{DvlModel, DvlSpec};
use crate::earth::{EarthModel, SphericalEarth, Wgs84};
use crate::filters::FilterKind;
use crate::ins::imu_model::{AccelErrors, GyroErrors, ImuModel};
use crate::math::discretize::Discretisation;
use crate::sim::trajectory::{Profile, TrajectorySpec};
use crate::math::units::{Angle, Dimensionless, Frequency, Length, Qty, Velocity};
use anyhow::{bail, Context, Result};
use serde::Deserialize;
use std::path::Path;

/// Which Earth the truth and the navigation use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EarthChoice {
    /// The seed's sphere, R = 6371 km, constant g = 9.80665 m/s².
    #[default]
    Seed,
    /// WGS-84 ellipsoid with normal gravity.
    Wgs84,
}

impl EarthChoice {
    pub fn model(self) -> Box<dyn EarthModel> {
        match self {
            EarthChoice::Seed => Box::new(SphericalEarth::SEED),
            EarthChoice::Wgs84 => Box::new(Wgs84),
        }
    }
}

fn hundred_hz() -> Qty<Frequency> {
    Qty::new(100.0)
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuSpec {
    /// A grade of params/imu.toml; `gyro` / `accel` tables override its triads.
    pub grade: Option<String>,
    #[serde(default = "hundred_hz")]
    pub rate: Qty<Frequency>,
    pub gyro: Option<GyroErrors>,
    pub accel: Option<AccelErrors>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// 1σ horizontal position error per axis.
    pub position: Qty<Length>,
    /// 1σ horizontal velocity error per axis.
    pub velocity: Qty<Velocity>,
    /// 1σ tilt (and heading, unless `heading` is given) error.
    pub attitude: Qty<Angle>,
    pub heading: Option<Qty<Angle>>,
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FilterSpec {
    /// A filter name of `--filter` (conventional, joseph, …).
    pub kind: Option<String>,
    /// `seed` (Φ by series, diagonal Q_k) or `van-loan`.
    pub discretisation: Option<String>,
    /// NIS threshold above which a DVL ping is rejected (2 degrees of freedom); 0 disables.
    pub gate: Option<Qty<Dimensionless>>,
    /// 13 (the seed's model) or 16 (plus accelerometer biases).
    pub states: Option<u32>,
    /// `estimate` (plain EKF, default), `fej` (first-estimates Jacobian of the transition) or
    /// `oc` (observability-constrained transition); both keep the heading-rotation direction
    /// unobserved by the measurements (docs/simulation.md).
    pub jacobians: Option<String>,
}

/// The file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub earth: EarthChoice,
    pub trajectory: TrajectorySpec,
    pub imu: ImuSpec,
    pub dvl: DvlSpec,
    pub depth_sensor: Option<DepthSpec>,
    pub initial: InitialSpec,
    #[serde(default)]
    pub filter: FilterSpec,
}

/// Initial 1σ errors in SI.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Initial {
    pub position: f64,
    pub velocity: f64,
    pub tilt: f64,
    pub heading: f64,
}

/// A validated scenario in SI, with its timing resolved.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    pub earth: EarthChoice,
    pub trajectory: TrajectorySpec,
    pub profile: Profile,
    pub imu: ImuModel,
    /// IMU sample interval, s.
    pub dt: f64,
    pub dvl: DvlModel,
    pub depth: DepthModel,
    pub initial: Initial,
    pub filter: FilterKind,
    pub discretisation: Discretisation,
    /// NIS gate (None: accept every ping).
    pub gate: Option<f64>,
    /// Error states: 13 (seed) or 16 (with accelerometer biases).
    pub states: usize,
    /// Where the filter's Jacobians are evaluated.
    pub jacobians: crate::ins::error_model::Jacobians,
    /// Filter epochs (one per DVL ping interval) and IMU samples per epoch.
    pub epochs: usize,
    pub epoch_samples: usize,
    pub depth_samples: usize,
    /// Truth is recorded every this many samples.
    pub record_every: usize,
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// Number of IMU samples in `interval`, which must be a whole even number.
fn samples_in(key: &str, interval: f64, dt: f64) -> Result<usize> {
    let n = interval / dt;
    let r = n.round();
    if (n - r).abs() > 1e-6 || r < 2.0 || (r as usize) % 2 != 0 {
        bail!(
            "`{key}` ({interval} s) must be a whole, even number of IMU samples (IMU interval {dt} s): the mechanization takes samples in pairs"
        );
    }
    Ok(r as usize)
}

pub fn parse_filter_kind(name: &str) -> Result<FilterKind> {
    name.parse::<FilterKind>().map_err(anyhow::Error::msg)
}

impl ScenarioFile {
    pub fn resolve(self, name: &str) -> Result<Scenario> {
        let earth = self.earth.model();
        let profile = self.trajectory.profile(earth.as_ref())?;
        let rate = self.imu.rate.si;
        if !(rate > 0.0) {
            bail!("`imu.rate` must be positive, got {rate} Hz");
        }
        let dt = 1.0 / rate;
        let mut imu = match &self.imu.grade {
            Some(g) => crate::ins::imu_model::grade(g).context("in `imu.grade`")?,
            None => {
                if self.imu.gyro.is_none() || self.imu.accel.is_none() {
                    bail!("`imu` needs a `grade` or both `[imu.gyro]` and `[imu.accel]` tables");
                }
                ImuModel::PERFECT
            }
        };
        if let Some(g) = &self.imu.gyro {
            imu.gyro = g.si();
        }
        if let Some(a) = &self.imu.accel {
            imu.accel = a.si();
        }
        imu.validate("imu")?;
        let dvl = self.dvl.model()?;
        let depth = match &self.depth_sensor {
            Some(d) => d.model()?,
            None => DepthModel::DEFAULT,
        };
        let initial = Initial {
            position: self.initial.position.si,
            velocity: self.initial.velocity.si,
            tilt: self.initial.attitude.si,
            heading: self.initial.heading.map(|q| q.si).unwrap_or(self.initial.attitude.si),
        };
        for (k, v) in [
            ("initial.position", initial.position),
            ("initial.velocity", initial.velocity),
            ("initial.attitude", initial.tilt),
            ("initial.heading", initial.heading),
        ] {
            if !(v >= 0.0) {
                bail!("`{k}` is a standard deviation and must not be negative");
            }
        }
        let filter = parse_filter_kind(self.filter.kind.as_deref().unwrap_or("conventional")).context("in `filter.kind`")?;
        let discretisation = match self.filter.discretisation.as_deref().unwrap_or("seed") {
            "seed" => Discretisation::Seed,
            "van-loan" => Discretisation::VanLoan,
            other => bail!("`filter.discretisation` must be `seed` or `van-loan`, got `{other}`"),
        };
        let gate = match self.filter.gate.map(|q| q.si) {
            None => Some(crate::filters::gate::DEFAULT_GATE),
            Some(g) if g == 0.0 => None,
            Some(g) if g > 0.0 => Some(g),
            Some(g) => bail!("`filter.gate` must be positive (or 0 to disable), got {g}"),
        };
        let states = match self.filter.states.unwrap_or(13) {
            13 => 13,
            16 => 16,
            n => bail!("`filter.states` must be 13 (the seed's model) or 16 (with accelerometer biases), got {n}"),
        };
        let jacobians = crate::ins::error_model::Jacobians::parse(self.filter.jacobians.as_deref().unwrap_or("oc"))
            .context("in `filter.jacobians`")?;
        let epoch_samples = samples_in("dvl.interval", dvl.interval, dt)?;
        let depth_samples = samples_in("depth_sensor.interval", depth.interval, dt)?;
        let epochs = (profile.duration / dvl.interval + 1e-9).floor() as usize;
        if epochs == 0 {
            bail!("the trajectory ({:.1} s) is shorter than one `dvl.interval`", profile.duration);
        }
        // The truth keeps every IMU increment (48 bytes a sample) for all runs to share.
        if profile.duration / dt > 2.0e7 {
            bail!(
                "the trajectory ({:.0} s at {rate} Hz = {:.0} IMU samples) exceeds the 2e7 samples (≈ 1 GB) a truth may hold; lower `imu.rate` or shorten it",
                profile.duration,
                profile.duration / dt
            );
        }
        let record_every = gcd(epoch_samples, depth_samples);
        Ok(Scenario {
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
            discretisation,
            gate,
            states,
            jacobians,
            epochs,
            epoch_samples,
            depth_samples,
            record_every,
        })
    }
}

impl Scenario {
    pub fn from_str(text: &str, name: &str) -> Result<Scenario> {
        let f: ScenarioFile = toml::from_str(text)?;
        f.resolve(name)
    }

    pub fn from_file(path: &Path) -> Result<Scenario> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("cannot read scenario file {}", path.display()))?;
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

    pub fn samples(&self) -> usize {
        self.epochs * self.epoch_samples
    }
}
