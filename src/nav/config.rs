//! The engine's configuration: one schema for the `[filter]` table of a scenario file and of a
//! process configuration ([`FilterSpec`], serde, units written out), resolved and validated
//! into [`FilterOptions`]; with the sensor models and the initial uncertainty it makes the
//! [`NavConfig`] a [`crate::nav::Navigator`] is built from.
//!
//! Defaults (the same for simulation and real data): `kind = "joseph"`,
//! `discretisation = "van-loan"`, `jacobians = "oc"`, `states = 13`, a χ² gate accepting a
//! fraction `gate_probability = 0.9999` of consistent measurements, with the lock-out guard
//! `gate_max_rejections = 10` (after ten χ² rejections in a row of one aid, its next
//! measurement is used whatever its NIS; `filters::gate`, "Lock-out").

use crate::aiding::{depth::DepthModel, dvl::DvlModel};
use crate::filters::{FilterKind, SageHusaTuning, Tuning, VbTuning};
use crate::ins::imu_model::ImuModel;
use crate::math::discretize::Discretisation;
use crate::math::units::{Angle, Dimensionless, Length, Qty, Time, Velocity};
use crate::ins::error_model::Jacobians;
use super::layout::StateLayout;
use crate::error::{invalid, Error, Result, ResultExt};
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;

pub use crate::earth::EarthChoice;

/// Initial 1σ errors in SI.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Initial {
    /// Horizontal position, per axis, m.
    pub position: f64,
    /// Horizontal velocity, per axis, m/s.
    pub velocity: f64,
    /// Tilt (roll, pitch), rad.
    pub tilt: f64,
    /// Heading, rad.
    pub heading: f64,
}

impl Initial {
    /// Check that every σ is a finite, non-negative number.
    pub fn validate(&self) -> Result<()> {
        for (k, v) in [
            ("initial.position", self.position),
            ("initial.velocity", self.velocity),
            ("initial.attitude", self.tilt),
            ("initial.heading", self.heading),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                invalid!(k, "`{k}` is a standard deviation and must be finite and not negative, got {v}");
            }
        }
        self.check_ranges()
    }

    /// The physical ranges of the initial σ (docs/simulation.md): position ≤ 100 km, velocity
    /// ≤ 50 m/s, tilt ≤ 90°, heading ≤ 180°. Beyond them the linearised filter is meaningless
    /// (a 1e30 m σ turns its covariance into infinities and its outputs into NaN).
    pub fn check_ranges(&self) -> Result<()> {
        for (k, v, max, unit, scale) in [
            ("initial.position", self.position, 1e5, "m", 1.0),
            ("initial.velocity", self.velocity, 50.0, "m/s", 1.0),
            ("initial.attitude", self.tilt, 90.0, "deg", 180.0 / std::f64::consts::PI),
            ("initial.heading", self.heading, 180.0, "deg", 180.0 / std::f64::consts::PI),
        ] {
            if v * scale > max {
                invalid!(k, "`{k}` = {} {unit} is out of range: at most {max} {unit}", v * scale);
            }
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// The `[initial]` table: the filter's initial 1σ errors (also the truth's spread).
pub struct InitialSpec {
    /// 1σ horizontal position error per axis.
    pub position: Qty<Length>,
    /// 1σ horizontal velocity error per axis.
    pub velocity: Qty<Velocity>,
    /// 1σ tilt (and heading, unless `heading` is given) error.
    pub attitude: Qty<Angle>,
    /// 1σ heading error (default: `attitude`).
    pub heading: Option<Qty<Angle>>,
}

impl InitialSpec {
    /// The σ in SI (heading defaults to the tilt σ).
    pub fn si(&self) -> Initial {
        Initial {
            position: self.position.si,
            velocity: self.velocity.si,
            tilt: self.attitude.si,
            heading: self.heading.map(|q| q.si).unwrap_or(self.attitude.si),
        }
    }
}

/// Sage–Husa tuning as written (`[filter.sage_husa]`).
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SageHusaSpec {
    /// Fading factor b ∈ (0, 1).
    pub fading: Option<f64>,
    /// Floor of each adapted Q_ii, multiple of the nominal.
    pub floor: Option<f64>,
    /// Ceiling of each adapted Q_ii, multiple of the nominal.
    pub ceiling: Option<f64>,
}

/// Variational-Bayes tuning as written (`[filter.vb]`).
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct VbSpec {
    /// τ ≥ 0, weight of the nominal predicted covariance.
    pub tau: Option<f64>,
    /// ρ ∈ (0, 1], forgetting factor of R.
    pub rho: Option<f64>,
    /// Fixed-point iterations ≥ 1.
    pub iterations: Option<usize>,
}

/// The `[filter]` table, the same in a scenario file and in a process configuration.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FilterSpec {
    /// A filter name of `--filter` (conventional, joseph, sage-husa, vb, ud, sqrt).
    pub kind: Option<String>,
    /// `seed` (Φ by series, diagonal Q_k) or `van-loan` (Φ, Q_k exact), over the actual
    /// interval between filter epochs.
    pub discretisation: Option<String>,
    /// NIS threshold above which a measurement is rejected (2 degrees of freedom); 0 disables
    /// the gate. Give this or `gate_probability`, not both.
    pub gate: Option<Qty<Dimensionless>>,
    /// Fraction of consistent measurements the χ² gate accepts (default 0.9999).
    pub gate_probability: Option<f64>,
    /// After this many consecutive χ² rejections of one aid its next measurement is used
    /// whatever its NIS (default 10; 0 turns the guard off).
    pub gate_max_rejections: Option<u32>,
    /// 13 (the seed's model), 16 (plus accelerometer biases), or a list of named blocks
    /// (crate::nav::layout: `["nav", "gyro_bias", "dvl_scale", "dvl_misalignment"]`).
    pub states: Option<StatesSpec>,
    /// `[filter.calibration]`: prior σ of the calibration blocks that have no σ elsewhere.
    pub calibration: Option<CalibrationSpec>,
    /// `[filter.current]`: the ocean-current block's Gauss–Markov model (crate::nav::layout,
    /// "Ocean current"); required by, and only with, the block `current`.
    pub current: Option<CurrentSpec>,
    /// `[filter.time_offset]`: the prior σ of the DVL–IMU clock-offset block
    /// (crate::nav::layout, "DVL–IMU clock offset"); required by, and only with, the block
    /// `time_offset`.
    pub time_offset: Option<TimeOffsetSpec>,
    /// `estimate` (plain EKF), `fej` (first-estimates Jacobian) or `oc`
    /// (observability-constrained, default; docs/simulation.md).
    pub jacobians: Option<String>,
    /// Longest interval the covariance is propagated over in one step; longer stretches
    /// without a measurement are cut into steps of at most this (default 10 s).
    pub max_step: Option<Qty<Time>>,
    /// Tuning of the Sage–Husa filter (only with `kind = "sage-husa"`).
    pub sage_husa: Option<SageHusaSpec>,
    /// Tuning of the VB filter (only with `kind = "vb"`).
    pub vb: Option<VbSpec>,
}

/// `filter.states` as written: a count or a list of block names.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum StatesSpec {
    /// 13 or 16.
    Count(u32),
    /// Named blocks (crate::nav::layout).
    Blocks(Vec<String>),
}

/// The `[filter.calibration]` table (docs/calibration.md, "Calibration states"): the prior 1σ
/// of the calibration blocks whose σ no sensor table declares. (The `dvl_scale` prior is
/// `dvl.scale_factor_sigma`, the IMU scale factors' `imu.gyro/accel.scale_factor`, the
/// accelerometer biases' the `[imu.accel]` bias.)
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct CalibrationSpec {
    /// Prior σ of each of the three DVL mounting misalignment angles (block
    /// `dvl_misalignment`, required by it).
    pub dvl_misalignment: Option<Qty<Angle>>,
}

/// The `[filter.current]` table: each current axis a first-order Gauss–Markov process
/// (crate::nav::layout, "Ocean current").
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentSpec {
    /// Steady-state σ of each axis (east, north), also the prior σ.
    pub sigma: Qty<Velocity>,
    /// Correlation time τ.
    pub correlation_time: Qty<Time>,
}

/// The `[filter.time_offset]` table: the DVL–IMU clock offset δt is a random constant of prior
/// σ `sigma` (crate::nav::layout, "DVL–IMU clock offset").
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeOffsetSpec {
    /// Prior 1σ of the offset (a time, e.g. "0.5 s").
    pub sigma: Qty<Time>,
}

/// The gate of one aid: χ² threshold (None: no gate) and lock-out guard.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GateOptions {
    /// Acceptance probability of the χ² test; None disables the test.
    pub probability: Option<f64>,
    /// Consecutive χ² rejections after which the next measurement is forced in.
    pub max_rejections: Option<u32>,
}

/// The `[filter]` table, validated.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FilterOptions {
    /// Covariance form.
    pub kind: FilterKind,
    /// Adaptive tuning (used by `sage-husa` and `vb`).
    pub tuning: Tuning,
    /// Discretisation of the actual interval.
    pub discretisation: Discretisation,
    /// Where the Jacobians are evaluated.
    pub jacobians: Jacobians,
    /// Number of error states (13 or 16, or the size of a named layout).
    pub states: usize,
    /// The blocks of the state vector (for a count: the seed's or the extended layout).
    pub layout: StateLayout,
    /// Prior σ of each DVL misalignment angle (`filter.calibration.dvl_misalignment`), rad.
    pub misalignment_sigma: f64,
    /// The current block's model (`[filter.current]`), with the block `current`.
    pub current: Option<super::layout::CurrentModel>,
    /// Prior σ of the DVL–IMU clock offset (`[filter.time_offset] sigma`), s; 0 without the
    /// block `time_offset`.
    pub time_offset_sigma: f64,
    /// Diagnostic (no configuration key): run the layout in an engine of this many states
    /// (13, 16, 20 or 28; the extra ones are decoupled padding, crate::nav::layout) instead of
    /// the smallest that holds it. None by default.
    pub engine_size: Option<usize>,
    /// Gate of every aid.
    pub gate: GateOptions,
    /// Longest covariance step, s.
    pub max_step: f64,
}

impl Default for FilterOptions {
    fn default() -> Self {
        FilterSpec::default().resolve().expect("the default filter table is valid")
    }
}

/// Largest prior σ of the DVL–IMU clock offset, s: the measurement model is first order in
/// the offset (crate::aiding::dvl, "Clock offset").
pub const MAX_TIME_OFFSET_SIGMA: f64 = 5.0;

/// The χ²(2) probability of the default gate (one good ping in 10 000 rejected).
pub const DEFAULT_GATE_PROBABILITY: f64 = 0.9999;
/// The default lock-out guard.
pub const DEFAULT_MAX_REJECTIONS: u32 = 10;

/// A filter name of `--filter` / `filter.kind`.
pub fn parse_filter_kind(name: &str) -> Result<FilterKind> {
    name.parse::<FilterKind>().map_err(|e| Error::invalid("filter.kind", e))
}

impl FilterSpec {
    /// Validate every key, naming it on error.
    pub fn resolve(&self) -> Result<FilterOptions> {
        let kind = parse_filter_kind(self.kind.as_deref().unwrap_or("joseph")).context("in `filter.kind`")?;
        let discretisation = match self.discretisation.as_deref().unwrap_or("van-loan") {
            "seed" => Discretisation::Seed,
            "van-loan" => Discretisation::VanLoan,
            other => invalid!("filter.discretisation", "`filter.discretisation` must be `seed` or `van-loan`, got `{other}`"),
        };
        let probability = match (self.gate.map(|q| q.si), self.gate_probability) {
            (Some(_), Some(_)) => invalid!("filter.gate", "give `filter.gate` (a NIS threshold) or `filter.gate_probability`, not both"),
            (None, None) => Some(DEFAULT_GATE_PROBABILITY),
            (Some(g), None) if g == 0.0 => None,
            // χ²(2): P(NIS ≤ g) = 1 − e^{−g/2}.
            (Some(g), None) if g > 0.0 && g.is_finite() => Some(-(-0.5 * g).exp_m1()),
            (Some(g), None) => invalid!("filter.gate", "`filter.gate` must be a positive NIS threshold (or 0 to disable), got {g}"),
            (None, Some(p)) if p > 0.0 && p < 1.0 => Some(p),
            (None, Some(p)) => invalid!("filter.gate_probability", "`filter.gate_probability` must be strictly between 0 and 1, got {p}"),
        };
        let max_rejections = match self.gate_max_rejections.unwrap_or(DEFAULT_MAX_REJECTIONS) {
            0 => None,
            n => Some(n),
        };
        let layout = match &self.states {
            None | Some(StatesSpec::Count(13)) => StateLayout::SEED,
            Some(StatesSpec::Count(16)) => StateLayout::EXTENDED,
            Some(StatesSpec::Count(n)) => invalid!("filter.states", "`filter.states` must be 13 (the seed's model), 16 (with accelerometer biases) or a list of blocks, got {n}"),
            Some(StatesSpec::Blocks(names)) => StateLayout::from_names(names)?,
        };
        let states = layout.size;
        let cal = self.calibration.clone().unwrap_or_default();
        let misalignment_sigma = match (cal.dvl_misalignment.map(|q| q.si), layout.dvl_misalignment.is_some()) {
            (Some(s), true) if s > 0.0 && s.is_finite() && s < 0.2 => s,
            (Some(s), true) => invalid!("filter.calibration.dvl_misalignment", "`filter.calibration.dvl_misalignment` must be a positive angle below 0.2 rad (11°: a small-angle model), got {s} rad"),
            (None, true) => invalid!("filter.calibration.dvl_misalignment", "the block `dvl_misalignment` of `filter.states` needs its prior σ `filter.calibration.dvl_misalignment` (e.g. \"1 deg\")"),
            (Some(_), false) => invalid!("filter.calibration.dvl_misalignment", "`filter.calibration.dvl_misalignment` is given but `filter.states` does not list the block `dvl_misalignment`"),
            (None, false) => 0.0,
        };
        let current = match (&self.current, layout.current.is_some()) {
            (Some(c), true) => {
                let (sigma, tau) = (c.sigma.si, c.correlation_time.si);
                if !(sigma > 0.0 && sigma.is_finite()) {
                    invalid!("filter.current.sigma", "`filter.current.sigma` must be a positive speed, got {sigma} m/s");
                }
                if !(tau > 0.0 && tau.is_finite()) {
                    invalid!("filter.current.correlation_time", "`filter.current.correlation_time` must be a positive, finite time, got {tau} s (a random walk is not offered: give a long time, e.g. \"24 h\")");
                }
                Some(super::layout::CurrentModel { sigma, tau })
            }
            (None, true) => invalid!("filter.current", "the block `current` of `filter.states` needs `[filter.current]` (`sigma`, e.g. \"0.3 m/s\", and `correlation_time`, e.g. \"6 h\")"),
            (Some(_), false) => invalid!("filter.current", "`[filter.current]` is given but `filter.states` does not list the block `current`"),
            (None, false) => None,
        };
        let time_offset_sigma = match (&self.time_offset, layout.time_offset.is_some()) {
            (Some(t), true) => {
                let s = t.sigma.si;
                if !(s > 0.0 && s <= MAX_TIME_OFFSET_SIGMA) {
                    invalid!("filter.time_offset.sigma", "`filter.time_offset.sigma` must be a positive time of at most {MAX_TIME_OFFSET_SIGMA} s (the first-order model of crate::aiding::dvl, \"Clock offset\"), got {s} s");
                }
                s
            }
            (None, true) => invalid!("filter.time_offset", "the block `time_offset` of `filter.states` needs `[filter.time_offset]` (`sigma`, e.g. \"0.5 s\")"),
            (Some(_), false) => invalid!("filter.time_offset", "`[filter.time_offset]` is given but `filter.states` does not list the block `time_offset`"),
            (None, false) => 0.0,
        };
        let jacobians = Jacobians::parse(self.jacobians.as_deref().unwrap_or("oc")).context("in `filter.jacobians`")?;
        let max_step = self.max_step.map(|q| q.si).unwrap_or(10.0);
        if !(max_step > 0.0 && max_step.is_finite()) {
            invalid!("filter.max_step", "`filter.max_step` must be a positive time, got {max_step} s");
        }
        let mut tuning = Tuning::default();
        if let Some(s) = &self.sage_husa {
            if kind != FilterKind::SageHusa {
                invalid!("filter.sage_husa", "`[filter.sage_husa]` applies only to `filter.kind = \"sage-husa\"` (kind is `{}`)", kind.name());
            }
            let d = SageHusaTuning::default();
            tuning.sage_husa = SageHusaTuning {
                fading: s.fading.unwrap_or(d.fading),
                floor: s.floor.unwrap_or(d.floor),
                ceiling: s.ceiling.unwrap_or(d.ceiling),
                states: d.states,
            };
        }
        if let Some(v) = &self.vb {
            if kind != FilterKind::Vb {
                invalid!("filter.vb", "`[filter.vb]` applies only to `filter.kind = \"vb\"` (kind is `{}`)", kind.name());
            }
            let d = VbTuning::default();
            tuning.vb = VbTuning { tau: v.tau.unwrap_or(d.tau), rho: v.rho.unwrap_or(d.rho), iterations: v.iterations.unwrap_or(d.iterations) };
        }
        tuning.validate().map_err(|e| Error::invalid("filter", format!("in `[filter]` tuning: {e}")))?;
        Ok(FilterOptions { kind, tuning, discretisation, jacobians, states, layout, misalignment_sigma, current, time_offset_sigma, engine_size: None, gate: GateOptions { probability, max_rejections }, max_step })
    }
}

/// The `[mounting.imu]` or `[mounting.dvl]` table: how one sensor sits on the vehicle.
///
/// The vehicle frame v is the crate's body frame: x right, y forward, z up. The sensor frame s
/// is the sensor's own axes after the log's `frame` directive (rfu/frd/flu) has been read, i.e.
/// x the sensor's right, y its forward, z its up as they are marked on its case. The mounting
/// is the rotation C_s^v that takes a vector written in sensor axes into vehicle axes,
/// x^v = C_s^v x^s, given either as
/// - `yaw`, `pitch`, `roll` (any may be omitted, 0 by default): the sensor's attitude in the
///   vehicle frame with the meaning a vehicle's heading, pitch and roll have in the local level
///   frame, C_s^v = R_z(−yaw) R_x(pitch) R_y(roll) (crate::ins::dcm_from_euler): first yaw
///   (the sensor's forward axis turned towards the vehicle's right, clockwise seen from
///   above), then pitch (its forward axis raised), then roll (its right side lowered); or
/// - `matrix`: C_s^v written by rows (row i = vehicle axis i; column j = sensor axis j in
///   vehicle axes), orthonormal with determinant +1 (to 1e-6), refused otherwise.
///
/// `lever_arm` is the sensor's position from the vehicle's reference point, in vehicle axes.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SensorMountingSpec {
    /// Yaw of the sensor in the vehicle frame (clockwise seen from above).
    pub yaw: Option<Qty<Angle>>,
    /// Pitch of the sensor in the vehicle frame (forward axis up).
    pub pitch: Option<Qty<Angle>>,
    /// Roll of the sensor in the vehicle frame (right side down).
    pub roll: Option<Qty<Angle>>,
    /// C_s^v by rows (instead of the angles).
    pub matrix: Option<[[f64; 3]; 3]>,
    /// Position of the sensor from the vehicle's reference point, vehicle axes.
    pub lever_arm: Option<[Qty<Length>; 3]>,
}

/// The `[mounting]` table of a scenario or a process configuration (absent: every sensor's
/// axes are the vehicle's and the DVL's lever arm is `dvl.lever_arm`).
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct MountingSpec {
    /// The IMU's mounting.
    pub imu: Option<SensorMountingSpec>,
    /// The DVL's mounting.
    pub dvl: Option<SensorMountingSpec>,
}

/// The sensors' mountings, validated: rotations C_s^v (None: the identity, and nothing is
/// computed) and the DVL's lever arm from the IMU.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Mounting {
    /// C_imu^v: IMU axes to vehicle axes.
    pub imu: Option<Matrix3<f64>>,
    /// C_dvl^v: DVL axes to vehicle axes.
    pub dvl: Option<Matrix3<f64>>,
}

impl SensorMountingSpec {
    /// C_s^v (None when no rotation is given); `key` (`mounting.imu`) names the table.
    pub fn rotation(&self, key: &str) -> Result<Option<Matrix3<f64>>> {
        let angles = self.yaw.is_some() || self.pitch.is_some() || self.roll.is_some();
        match (&self.matrix, angles) {
            (Some(_), true) => invalid!(format!("{key}.matrix"), "give `{key}.matrix` or `{key}.yaw`/`pitch`/`roll`, not both"),
            (Some(m), false) => {
                let c = Matrix3::from_fn(|i, j| m[i][j]);
                if !c.iter().all(|x| x.is_finite()) {
                    invalid!(format!("{key}.matrix"), "`{key}.matrix` has a non-finite element");
                }
                let ortho = (c.transpose() * c - Matrix3::identity()).abs().max();
                if ortho > 1e-6 {
                    invalid!(format!("{key}.matrix"), "`{key}.matrix` is not orthonormal (|CᵀC − I| = {ortho:.2e} > 1e-6): it must be a rotation");
                }
                let det = c.determinant();
                if (det - 1.0).abs() > 1e-6 {
                    invalid!(format!("{key}.matrix"), "`{key}.matrix` has determinant {det:.6}, not +1: a reflection swaps handedness (check the log's `frame` directive instead)");
                }
                Ok(Some(c))
            }
            (None, true) => {
                let a = |q: Option<Qty<Angle>>| q.map(|x| x.si).unwrap_or(0.0);
                let (y, p, r) = (a(self.yaw), a(self.pitch), a(self.roll));
                if ![y, p, r].iter().all(|x| x.is_finite()) {
                    invalid!(key, "`{key}` angles must be finite");
                }
                Ok(Some(crate::ins::dcm_from_euler(y, p, r)))
            }
            (None, false) => Ok(None),
        }
    }

    fn lever(&self) -> Option<Vector3<f64>> {
        self.lever_arm.map(|a| Vector3::new(a[0].si, a[1].si, a[2].si))
    }
}

impl MountingSpec {
    /// Resolve the mountings and the DVL's lever arm from the IMU (the navigated point):
    /// `l_dvl − l_imu` when `mounting.dvl.lever_arm` is given (`mounting.imu.lever_arm`
    /// defaults to 0), else `dvl_lever_arm` (the `dvl.lever_arm` key, already from the IMU).
    /// `dvl_lever_given` says whether `dvl.lever_arm` was written (then a mounting lever arm
    /// is refused: one key per quantity).
    pub fn resolve(&self, dvl_lever_arm: [f64; 3], dvl_lever_given: bool) -> Result<(Mounting, [f64; 3])> {
        let imu = self.imu.as_ref().map(|s| s.rotation("mounting.imu")).transpose()?.flatten();
        let dvl = self.dvl.as_ref().map(|s| s.rotation("mounting.dvl")).transpose()?.flatten();
        let l_imu = self.imu.as_ref().and_then(SensorMountingSpec::lever);
        let l_dvl = self.dvl.as_ref().and_then(SensorMountingSpec::lever);
        for (k, l) in [("mounting.imu.lever_arm", l_imu), ("mounting.dvl.lever_arm", l_dvl)] {
            if let Some(l) = l {
                if !l.iter().all(|x| x.is_finite()) {
                    invalid!(k, "`{k}` must be finite");
                }
                if dvl_lever_given {
                    invalid!(k, "give the DVL's lever arm once: `{k}` (from the vehicle's reference point) or `dvl.lever_arm` (the DVL from the IMU), not both");
                }
            }
        }
        let lever = match (l_imu, l_dvl) {
            (None, None) => dvl_lever_arm,
            (Some(_), None) => invalid!("mounting.dvl.lever_arm", "`mounting.imu.lever_arm` needs `mounting.dvl.lever_arm` (both from the vehicle's reference point)"),
            (i, Some(d)) => (d - i.unwrap_or_else(Vector3::zeros)).into(),
        };
        Ok((Mounting { imu, dvl }, lever))
    }
}

/// Everything a [`crate::nav::Navigator`] is built from, in SI.
#[derive(Debug, Clone)]
pub struct NavConfig {
    /// Earth model of the mechanization and the error model.
    pub earth: EarthChoice,
    /// The filter.
    pub filter: FilterOptions,
    /// The IMU's error model as the filter assumes it.
    pub imu: ImuModel,
    /// The DVL's error model as the filter assumes it (noise, offset, drift angle, scale,
    /// lever arm); `interval` is the nominal ping interval (the seed discretisation's Q_k
    /// refers to it; the actual intervals are used).
    pub dvl: DvlModel,
    /// The depth sensor and the vertical damping loop.
    pub depth: DepthModel,
    /// Initial 1σ errors.
    pub initial: Initial,
    /// Longest interval between two IMU samples the mechanization bridges (s); a longer gap
    /// is an error.
    pub max_imu_gap: f64,
    /// How far a measurement may lie before the mechanized state and still be applied (to the
    /// state at its arrival, the lag reported), s.
    pub max_lag: f64,
    /// Diagnostic: run the INS without aiding (DVL and fixes are recorded as unused).
    pub free_inertial: bool,
    /// Latitude at which the initial position σ (m) is turned into radians of latitude and
    /// longitude (default: the start's).
    pub p0_latitude: Option<f64>,
    /// The sensors' mounting rotations: the engine turns IMU increments and DVL velocities
    /// (and their covariance) into the vehicle frame on arrival (default: identity).
    pub mounting: Mounting,
    /// The DVL's beam geometry and per-beam updates (`[dvl.beams]`, crate::aiding::beams);
    /// None: beam velocities are refused by the engine.
    pub beams: Option<crate::aiding::beams::BeamsModel>,
    /// The DVL's water track (`[dvl.water_track]`, crate::aiding::dvl, "Water track"): the
    /// noise of its pings; None: water-track pings are refused by the engine.
    pub water_track: Option<crate::aiding::dvl::WaterTrackModel>,
}

impl NavConfig {
    /// A configuration with the given sensor models and the default filter.
    pub fn new(earth: EarthChoice, imu: ImuModel, dvl: DvlModel, depth: DepthModel, initial: Initial) -> NavConfig {
        NavConfig { earth, filter: FilterOptions::default(), imu, dvl, depth, initial, max_imu_gap: 1.0, max_lag: 0.1, free_inertial: false, p0_latitude: None, mounting: Mounting::default(), beams: None, water_track: None }
    }

    /// Check what the types do not.
    pub fn validate(&self) -> Result<()> {
        self.initial.validate()?;
        self.imu.validate("imu")?;
        if !(self.max_imu_gap > 0.0 && self.max_imu_gap.is_finite()) {
            invalid!("max_imu_gap", "the maximum IMU gap must be a positive time, got {} s", self.max_imu_gap);
        }
        if !(self.max_lag >= 0.0 && self.max_lag.is_finite()) {
            invalid!("max_lag", "the maximum measurement lag must be a non-negative time, got {} s", self.max_lag);
        }
        if !(self.dvl.interval > 0.0 && self.dvl.interval.is_finite()) {
            invalid!("dvl.interval", "`dvl.interval` must be positive");
        }
        self.validate_layout()
    }

    /// The layout of a named `filter.states` list against the sensor models: a listed block
    /// needs a non-zero prior σ (its key named).
    fn validate_layout(&self) -> Result<()> {
        let l = &self.filter.layout;
        match (self.water_track.is_some(), l.current.is_some()) {
            (true, false) => invalid!("filter.states", "the DVL water-tracks (`[dvl.water_track]`): add the block \"current\" to `filter.states` (and `[filter.current]`), the ocean current its pings measure against"),
            (false, true) => invalid!("dvl.water_track", "the block `current` of `filter.states` is observed only by water-track pings: give `[dvl.water_track]` (`noise_sigma`)"),
            _ => {}
        }
        if !l.named {
            return Ok(());
        }
        let need = [
            (l.seed_dvl[0], self.dvl.offset_sigma, "dvl_offset", "dvl.offset_sigma"),
            (l.seed_dvl[1], self.dvl.drift_sigma, "dvl_drift_angle", "dvl.drift_angle_sigma"),
            (l.seed_dvl[2], self.dvl.scale_sigma, "dvl_scale", "dvl.scale_factor_sigma"),
            (l.gyro_scale.is_some(), self.imu.gyro.scale_factor, "gyro_scale", "imu.gyro.scale_factor"),
            (l.accel_scale.is_some(), self.imu.accel.scale_factor, "accel_scale", "imu.accel.scale_factor"),
            (l.accel_bias.is_some(), self.imu.accel.bias.hypot(self.imu.accel.markov_sigma), "accel_bias", "imu.accel.bias"),
            (l.gyro_bias_constant.is_some(), self.imu.gyro.bias, "gyro_bias_constant", "imu.gyro.bias"),
            (l.accel_bias_constant.is_some(), self.imu.accel.bias, "accel_bias_constant", "imu.accel.bias"),
        ];
        for (listed, sigma, block, key) in need {
            if listed && !(sigma > 0.0) {
                invalid!(key, "the block `{block}` of `filter.states` estimates an error of prior σ `{key}`, which is 0: give it, or leave the block out (the error is then pinned to 0)");
            }
        }
        Ok(())
    }
}
