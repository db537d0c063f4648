//! The seed's parameter sets, read from TOML with explicit units (`params/seed.toml`).
//!
//! `auvnav paper --params printed|nominal` picks a built-in set; `--params FILE.toml` reads a
//! user file holding one set with the same tables and keys at its top level.

use crate::earth::SphericalEarth;
use crate::math::units::{Acceleration, Angle, AngularRate, Dimensionless, Length, Qty, Time, Velocity};
use crate::error::{invalid, Error, Result, ResultExt};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The built-in parameter file.
pub const SEED_TOML: &str = include_str!("../../params/seed.toml");

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[earth]`: the seed's spherical Earth.
pub struct EarthParams {
    /// Radius.
    pub radius: Qty<Length>,
    /// Gravity.
    pub gravity: Qty<Acceleration>,
    /// Earth rate.
    pub rate: Qty<AngularRate>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[scenario]`: the straight run.
pub struct ScenarioParams {
    /// Start latitude.
    pub latitude: Qty<Angle>,
    /// Start longitude.
    pub longitude: Qty<Angle>,
    /// Speed.
    pub speed: Qty<Velocity>,
    /// Heading.
    pub heading: Qty<Angle>,
    /// Filter step T.
    pub step: Qty<Time>,
    /// Duration.
    pub duration: Qty<Time>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[initial]`: initial 1σ errors.
pub struct InitialParams {
    /// Position (as an angle of latitude and longitude).
    pub position: Qty<Angle>,
    /// Velocity.
    pub velocity: Qty<Velocity>,
    /// Attitude.
    pub attitude: Qty<Angle>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[gyro]`: the gyro drifts.
pub struct GyroParams {
    /// σ of the first-order Markov drift.
    pub drift_sigma: Qty<AngularRate>,
    /// Its correlation time.
    pub correlation_time: Qty<Time>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[accel]`: the accelerometer errors.
pub struct AccelParams {
    /// σ of the accelerometer error.
    pub sigma: Qty<Acceleration>,
    /// The time over which `sigma` sets the process noise.
    pub q_time: Qty<Time>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[dvl]`: the DVL errors.
pub struct DvlParams {
    /// σ of the Markov velocity offset.
    pub offset_sigma: Qty<Velocity>,
    /// Its correlation time.
    pub offset_correlation_time: Qty<Time>,
    /// σ of the Markov drift angle.
    pub drift_angle_sigma: Qty<Angle>,
    /// Its correlation time.
    pub drift_angle_correlation_time: Qty<Time>,
    /// σ of the scale-factor error.
    pub scale_factor_sigma: Qty<Dimensionless>,
    /// σ of the white velocity noise.
    pub noise_sigma: Qty<Velocity>,
}

/// One complete parameter set of the seed's simulation.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamSet {
    #[serde(default)]
    /// What the set is.
    pub description: String,
    /// `[earth]`.
    pub earth: EarthParams,
    /// `[scenario]`.
    pub scenario: ScenarioParams,
    /// `[initial]`.
    pub initial: InitialParams,
    /// `[gyro]`.
    pub gyro: GyroParams,
    /// `[accel]`.
    pub accel: AccelParams,
    /// `[dvl]`.
    pub dvl: DvlParams,
}

impl ParamSet {
    /// The set's spherical Earth.
    pub fn earth_model(&self) -> SphericalEarth {
        SphericalEarth { radius: self.earth.radius.si, gravity: self.earth.gravity.si, rate: self.earth.rate.si }
    }

    /// Check values a TOML parse cannot: positive times, non-negative σ.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("earth.radius", self.earth.radius.si),
            ("earth.gravity", self.earth.gravity.si),
            ("scenario.step", self.scenario.step.si),
            ("scenario.duration", self.scenario.duration.si),
            ("gyro.correlation_time", self.gyro.correlation_time.si),
            ("dvl.offset_correlation_time", self.dvl.offset_correlation_time.si),
            ("dvl.drift_angle_correlation_time", self.dvl.drift_angle_correlation_time.si),
            ("dvl.noise_sigma", self.dvl.noise_sigma.si),
        ];
        for (k, v) in positive {
            if v <= 0.0 {
                invalid!(k, "`{k}` must be positive, got {v} (SI)");
            }
        }
        let non_negative = [
            ("initial.position", self.initial.position.si),
            ("initial.velocity", self.initial.velocity.si),
            ("initial.attitude", self.initial.attitude.si),
            ("gyro.drift_sigma", self.gyro.drift_sigma.si),
            ("accel.sigma", self.accel.sigma.si),
            ("accel.q_time", self.accel.q_time.si),
            ("dvl.offset_sigma", self.dvl.offset_sigma.si),
            ("dvl.drift_angle_sigma", self.dvl.drift_angle_sigma.si),
            ("dvl.scale_factor_sigma", self.dvl.scale_factor_sigma.si),
            ("scenario.speed", self.scenario.speed.si),
        ];
        for (k, v) in non_negative {
            if v < 0.0 {
                invalid!(k, "`{k}` must not be negative, got {v} (SI)");
            }
        }
        if self.scenario.latitude.si.abs() >= 89f64.to_radians() {
            invalid!("scenario.latitude", "`scenario.latitude` must be within ±89°: the ENU error model is singular at the poles");
        }
        let steps = self.scenario.duration.si / self.scenario.step.si;
        if (steps - steps.round()).abs() > 1e-9 * steps.max(1.0) {
            invalid!("scenario.duration", "`scenario.duration` must be a whole number of `scenario.step`s");
        }
        Ok(())
    }
}

/// A built-in set by name (`printed`, `nominal`).
pub fn builtin(name: &str) -> Result<ParamSet> {
    let sets: BTreeMap<String, ParamSet> = toml::from_str(SEED_TOML)
        .map_err(|e| Error::toml("params/seed.toml", SEED_TOML, &e))
        .context("the built-in params/seed.toml does not parse")?;
    let names: Vec<_> = sets.keys().cloned().collect();
    let set = sets
        .get(name)
        .cloned()
        .ok_or_else(|| Error::Unknown { what: "built-in parameter set", name: name.to_string(), known: names })?;
    set.validate()?;
    Ok(set)
}

/// A set from a user file (one set at the top level).
pub fn from_file(path: &Path) -> Result<ParamSet> {
    use crate::formats::bounded::{read_text_file, MAX_CONFIG_FILE};
    let text = read_text_file(path, MAX_CONFIG_FILE as usize, MAX_CONFIG_FILE)?;
    // Every number against its physical range first (src/nav/ranges.rs, PARAMS_RANGES), so
    // an absurd value is refused naming its key, as in a scenario file.
    let value: toml::Value = toml::from_str(&text)
        .map_err(|e| Error::toml(path.display().to_string(), &text, &e))
        .with_context(|| format!("in parameter file {}", path.display()))?;
    crate::nav::ranges::check_params_toml(&value).with_context(|| format!("in parameter file {}", path.display()))?;
    let set: ParamSet = toml::from_str(&text)
        .map_err(|e| Error::toml(path.display().to_string(), &text, &e))
        .with_context(|| format!("in parameter file {}", path.display()))?;
    set.validate().with_context(|| format!("in parameter file {}", path.display()))?;
    Ok(set)
}

/// `printed`, `nominal`, or a path to a TOML file.
pub fn resolve(spec: &str) -> Result<ParamSet> {
    if spec.ends_with(".toml") || Path::new(spec).exists() {
        from_file(Path::new(spec))
    } else {
        builtin(spec)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_sets_differ_exactly_in_the_two_disputed_values() {
        let p = builtin("printed").unwrap();
        let n = builtin("nominal").unwrap();
        let deg = std::f64::consts::PI / 180.0;
        assert!((p.gyro.drift_sigma.si - 4.85e-6).abs() < 1e-20);
        assert!((n.gyro.drift_sigma.si - 0.1 * deg / 3600.0).abs() < 1e-20);
        assert!((p.dvl.drift_angle_sigma.si - 1.745e-3).abs() < 1e-15);
        assert!((n.dvl.drift_angle_sigma.si - deg).abs() < 1e-15);
        // printed gyro σ is (almost exactly) ten times the nominal one, and so is the drift angle.
        assert!((p.gyro.drift_sigma.si / n.gyro.drift_sigma.si - 10.0).abs() < 1e-2);
        assert!((n.dvl.drift_angle_sigma.si / p.dvl.drift_angle_sigma.si - 10.0).abs() < 1e-2);
        assert!((p.scenario.speed.si - 4.115_555).abs() < 1e-5);
        assert!(builtin("nope").is_err());
    }

    fn table_without(key: &str) -> String {
        let mut sets: toml::Table = toml::from_str(SEED_TOML).unwrap();
        let mut printed = sets.remove("printed").unwrap().as_table().unwrap().clone();
        let (t, k) = key.split_once('.').unwrap();
        printed.get_mut(t).unwrap().as_table_mut().unwrap().remove(k);
        toml::to_string(&printed).unwrap()
    }

    #[test]
    fn missing_field_and_wrong_unit_are_named() {
        let text = table_without("gyro.correlation_time");
        let e = toml::from_str::<ParamSet>(&text).unwrap_err().to_string();
        assert!(e.contains("correlation_time"), "{e}");
        let text = SEED_TOML.split("[nominal]").next().unwrap().replace("[printed.", "[").replace("[printed]", "");
        let text = text.replace("noise_sigma = \"0.005 m/s\"", "noise_sigma = \"0.005 deg\"");
        let e = toml::from_str::<ParamSet>(&text).unwrap_err().to_string();
        assert!(e.contains("noise_sigma") && e.contains("velocity"), "{e}");
    }
}
