//! Doppler velocity log and depth sensor error models.
//!
//! The DVL reports the bottom-track velocity of its transducer head in its own frame d, which
//! is the body frame b rotated by an unknown mounting misalignment m (C_d^b = exp([m×])):
//!   v_head^b = C_n^b v^n + ω_eb^b × l,   ω_eb^b = ω_ib^b − C_n^b ω_ie^n   (lever arm l, in b),
//!   v^d = exp(−[m×]) v_head^b.
//! On it act the seed's errors (§2.2, eqs. 6, 9), applied to its horizontal ground speed
//! V = |v^d_xy| and drift angle Δ = atan2(v^d_x, v^d_y) (clockwise from the forward axis):
//!   V' = (1 + δK) V + δV_d,  Δ' = Δ + δΔ,  v'_z = (1 + δK) v_z,
//! with δK ~ N(0, σ_K²) constant, δV_d and δΔ first-order Markov (exact discrete form at the
//! ping interval), then white noise σ_η per axis. Pings are lost while bottom lock is lost
//! (given intervals, or an altitude above the seabed beyond the maximum), dropped at random
//! with a given probability, and a given fraction are outliers with extra noise σ_out.
//!
//! The depth sensor (pressure) reads depth + b + n, b ~ N(0, σ_b²) per run, n ~ N(0, σ_n²).

use crate::nav::{earth_rate_n, rot_exp};
use crate::earth::EarthModel;
use crate::trajectory::TruthRecord;
use crate::units::{Angle, Dimensionless, Length, Qty, Time, Velocity};
use anyhow::{bail, Result};
use nalgebra::Vector3;
use rand::Rng;
use rand_distr::StandardNormal;
use serde::Deserialize;

fn one_second() -> Qty<Time> {
    Qty::new(1.0)
}

/// The `[dvl]` table of a scenario.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DvlSpec {
    /// Ping (update) interval; default 1 s.
    #[serde(default = "one_second")]
    pub interval: Qty<Time>,
    pub offset_sigma: Qty<Velocity>,
    pub offset_correlation_time: Qty<Time>,
    pub drift_angle_sigma: Qty<Angle>,
    pub drift_angle_correlation_time: Qty<Time>,
    pub scale_factor_sigma: Qty<Dimensionless>,
    pub noise_sigma: Qty<Velocity>,
    /// Transducer position in b (right, forward, up); known to the navigation.
    pub lever_arm: Option<[Qty<Length>; 3]>,
    /// Mounting misalignment about b's x, y, z; unknown to the navigation.
    pub misalignment: Option<[Qty<Angle>; 3]>,
    /// Bottom lock is lost above this altitude over the seabed (needs `seabed_depth`).
    pub max_altitude: Option<Qty<Length>>,
    pub seabed_depth: Option<Qty<Length>>,
    /// Bottom-lock loss intervals [start, end].
    #[serde(default)]
    pub outages: Vec<[Qty<Time>; 2]>,
    pub dropout_probability: Option<Qty<Dimensionless>>,
    pub outlier_probability: Option<Qty<Dimensionless>>,
    pub outlier_sigma: Option<Qty<Velocity>>,
}

/// The DVL model in SI.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DvlModel {
    pub interval: f64,
    pub offset_sigma: f64,
    pub offset_time: f64,
    pub drift_sigma: f64,
    pub drift_time: f64,
    pub scale_sigma: f64,
    pub noise_sigma: f64,
    pub lever_arm: [f64; 3],
    pub misalignment: [f64; 3],
    pub max_altitude: Option<f64>,
    pub seabed_depth: Option<f64>,
    pub outages: Vec<(f64, f64)>,
    pub dropout_probability: f64,
    pub outlier_probability: f64,
    pub outlier_sigma: f64,
}

impl DvlSpec {
    pub fn model(&self) -> Result<DvlModel> {
        let pos = [
            ("dvl.interval", self.interval.si),
            ("dvl.offset_correlation_time", self.offset_correlation_time.si),
            ("dvl.drift_angle_correlation_time", self.drift_angle_correlation_time.si),
            ("dvl.noise_sigma", self.noise_sigma.si),
        ];
        for (k, v) in pos {
            if !(v > 0.0) {
                bail!("`{k}` must be positive, got {v} (SI)");
            }
        }
        for (k, v) in [
            ("dvl.offset_sigma", self.offset_sigma.si),
            ("dvl.drift_angle_sigma", self.drift_angle_sigma.si),
            ("dvl.scale_factor_sigma", self.scale_factor_sigma.si),
        ] {
            if !(v >= 0.0) {
                bail!("`{k}` is a standard deviation and must not be negative, got {v}");
            }
        }
        let prob = |k: &str, q: &Option<Qty<Dimensionless>>| -> Result<f64> {
            let v = q.map(|x| x.si).unwrap_or(0.0);
            if !(0.0..=1.0).contains(&v) {
                bail!("`dvl.{k}` is a probability and must be within 0 … 1 (0 … 100 %), got {v}");
            }
            Ok(v)
        };
        let mut outages = Vec::new();
        for (i, [a, b]) in self.outages.iter().enumerate() {
            if !(a.si >= 0.0 && b.si > a.si) {
                bail!("`dvl.outages` entry {}: needs 0 ≤ start < end, got [{} s, {} s]", i + 1, a.si, b.si);
            }
            outages.push((a.si, b.si));
        }
        if self.max_altitude.is_some() != self.seabed_depth.is_some() {
            bail!("`dvl.max_altitude` and `dvl.seabed_depth` must be given together");
        }
        if let Some(m) = self.max_altitude {
            if !(m.si > 0.0) {
                bail!("`dvl.max_altitude` must be positive");
            }
        }
        let outlier_sigma = self.outlier_sigma.map(|x| x.si).unwrap_or(0.0);
        if outlier_sigma < 0.0 {
            bail!("`dvl.outlier_sigma` must not be negative");
        }
        let outlier_probability = prob("outlier_probability", &self.outlier_probability)?;
        if outlier_probability > 0.0 && outlier_sigma == 0.0 {
            bail!("`dvl.outlier_probability` needs `dvl.outlier_sigma`");
        }
        Ok(DvlModel {
            interval: self.interval.si,
            offset_sigma: self.offset_sigma.si,
            offset_time: self.offset_correlation_time.si,
            drift_sigma: self.drift_angle_sigma.si,
            drift_time: self.drift_angle_correlation_time.si,
            scale_sigma: self.scale_factor_sigma.si,
            noise_sigma: self.noise_sigma.si,
            lever_arm: self.lever_arm.map(|a| a.map(|q| q.si)).unwrap_or([0.0; 3]),
            misalignment: self.misalignment.map(|a| a.map(|q| q.si)).unwrap_or([0.0; 3]),
            max_altitude: self.max_altitude.map(|q| q.si),
            seabed_depth: self.seabed_depth.map(|q| q.si),
            outages,
            dropout_probability: prob("dropout_probability", &self.dropout_probability)?,
            outlier_probability,
            outlier_sigma,
        })
    }
}

impl DvlModel {
    /// Whether bottom lock is lost at time t at depth `depth` (scheduled intervals, altitude).
    pub fn no_bottom_lock(&self, t: f64, depth: f64) -> bool {
        if self.outages.iter().any(|&(a, b)| t >= a && t < b) {
            return true;
        }
        match (self.max_altitude, self.seabed_depth) {
            (Some(m), Some(s)) => s - depth > m,
            _ => false,
        }
    }
}

/// What one ping produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ping {
    /// A velocity in the DVL frame; `outlier` marks pings the simulation corrupted on purpose.
    Velocity { v: Vector3<f64>, outlier: bool },
    NoBottomLock,
    Dropout,
}

/// One run's DVL: drawn scale factor and evolving Markov errors.
#[derive(Debug, Clone)]
pub struct DvlSim {
    pub scale: f64,
    pub offset: f64,
    pub drift: f64,
    phi_offset: f64,
    drive_offset: f64,
    phi_drift: f64,
    drive_drift: f64,
    c_db: nalgebra::Matrix3<f64>,
    lever: Vector3<f64>,
}

impl DvlSim {
    pub fn new<R: Rng>(m: &DvlModel, rng: &mut R) -> Self {
        let mut n = || rng.sample::<f64, _>(StandardNormal);
        let scale = m.scale_sigma * n();
        let offset = m.offset_sigma * n();
        let drift = m.drift_sigma * n();
        let phi_offset = (-m.interval / m.offset_time).exp();
        let phi_drift = (-m.interval / m.drift_time).exp();
        DvlSim {
            scale,
            offset,
            drift,
            phi_offset,
            drive_offset: m.offset_sigma * (1.0 - phi_offset * phi_offset).sqrt(),
            phi_drift,
            drive_drift: m.drift_sigma * (1.0 - phi_drift * phi_drift).sqrt(),
            c_db: rot_exp(&(-Vector3::from(m.misalignment))),
            lever: Vector3::from(m.lever_arm),
        }
    }

    /// The ping at truth record `r`. The Markov errors then advance by one ping interval.
    pub fn ping<R: Rng>(&mut self, m: &DvlModel, earth: &dyn EarthModel, r: &TruthRecord, rng: &mut R) -> Ping {
        let out = self.measure(m, earth, r, rng);
        self.offset = self.phi_offset * self.offset + self.drive_offset * rng.sample::<f64, _>(StandardNormal);
        self.drift = self.phi_drift * self.drift + self.drive_drift * rng.sample::<f64, _>(StandardNormal);
        out
    }

    fn measure<R: Rng>(&self, m: &DvlModel, earth: &dyn EarthModel, r: &TruthRecord, rng: &mut R) -> Ping {
        // Draw the random events first so that every ping consumes the same random numbers
        // whatever happens, keeping runs aligned across scenarios.
        let u_drop: f64 = rng.gen();
        let u_out: f64 = rng.gen();
        let noise = Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        let extra = Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        if m.no_bottom_lock(r.t, -r.nav.h) {
            return Ping::NoBottomLock;
        }
        if u_drop < m.dropout_probability {
            return Ping::Dropout;
        }
        let c_nb = r.nav.c_bn.transpose();
        let w_eb = r.w_ib_b - c_nb * earth_rate_n(earth, r.nav.lat);
        let v_head = c_nb * r.nav.vel + w_eb.cross(&self.lever);
        let v_d = self.c_db * v_head;
        let speed = v_d.x.hypot(v_d.y);
        let delta = v_d.x.atan2(v_d.y);
        let ground = (1.0 + self.scale) * speed + self.offset;
        let dir = delta + self.drift;
        let mut v = Vector3::new(ground * dir.sin(), ground * dir.cos(), (1.0 + self.scale) * v_d.z);
        v += m.noise_sigma * noise;
        let outlier = u_out < m.outlier_probability;
        if outlier {
            v += m.outlier_sigma * extra;
        }
        Ping::Velocity { v, outlier }
    }

    /// The lever arm, for the navigation's compensation.
    pub fn lever_arm(&self) -> Vector3<f64> {
        self.lever
    }
}

fn zero_m() -> Qty<Length> {
    Qty::new(0.0)
}

/// The `[depth_sensor]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthSpec {
    /// σ of the run-to-run constant bias.
    #[serde(default = "zero_m")]
    pub bias: Qty<Length>,
    pub noise: Qty<Length>,
    #[serde(default = "one_second")]
    pub interval: Qty<Time>,
    /// Time constant of the vertical damping loop (default 20 s).
    pub loop_time_constant: Option<Qty<Time>>,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DepthModel {
    pub bias_sigma: f64,
    pub noise_sigma: f64,
    pub interval: f64,
    pub loop_time_constant: f64,
}

impl DepthSpec {
    pub fn model(&self) -> Result<DepthModel> {
        if !(self.bias.si >= 0.0 && self.noise.si >= 0.0) {
            bail!("`depth_sensor.bias` and `depth_sensor.noise` are standard deviations and must not be negative");
        }
        if !(self.interval.si > 0.0) {
            bail!("`depth_sensor.interval` must be positive");
        }
        let tc = self.loop_time_constant.map(|q| q.si).unwrap_or(20.0);
        if !(tc > 2.0 * self.interval.si) {
            bail!("`depth_sensor.loop_time_constant` must exceed twice `depth_sensor.interval`");
        }
        Ok(DepthModel { bias_sigma: self.bias.si, noise_sigma: self.noise.si, interval: self.interval.si, loop_time_constant: tc })
    }
}

impl DepthModel {
    pub const DEFAULT: DepthModel = DepthModel { bias_sigma: 0.0, noise_sigma: 0.01, interval: 1.0, loop_time_constant: 20.0 };
}

/// One run's depth sensor.
#[derive(Debug, Clone)]
pub struct DepthSim {
    bias: f64,
    noise: f64,
}

impl DepthSim {
    pub fn new<R: Rng>(m: &DepthModel, rng: &mut R) -> Self {
        DepthSim { bias: m.bias_sigma * rng.sample::<f64, _>(StandardNormal), noise: m.noise_sigma }
    }
    /// Measured depth (positive down) for the true depth.
    pub fn measure<R: Rng>(&self, depth: f64, rng: &mut R) -> f64 {
        depth + self.bias + self.noise * rng.sample::<f64, _>(StandardNormal)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::earth::SphericalEarth;
    use crate::nav::{dcm_from_euler, NavState};
    use rand::SeedableRng;

    fn model() -> DvlModel {
        DvlModel {
            interval: 1.0,
            offset_sigma: 0.0,
            offset_time: 300.0,
            drift_sigma: 0.0,
            drift_time: 300.0,
            scale_sigma: 0.0,
            noise_sigma: 0.0,
            lever_arm: [0.0; 3],
            misalignment: [0.0; 3],
            max_altitude: None,
            seabed_depth: None,
            outages: vec![(10.0, 20.0)],
            dropout_probability: 0.0,
            outlier_probability: 0.0,
            outlier_sigma: 0.0,
        }
    }

    fn record(heading: f64, speed: f64, w_nb_z: f64, t: f64) -> TruthRecord {
        let earth = SphericalEarth::SEED;
        let c = dcm_from_euler(heading, 0.0, 0.0);
        let lat = 0.4;
        let vel = c * Vector3::new(0.0, speed, 0.0);
        let w_ie_b = c.transpose() * earth_rate_n(&earth, lat);
        TruthRecord {
            t,
            nav: NavState { lat, lon: 1.0, h: -50.0, vel, c_bn: c },
            heading,
            pitch: 0.0,
            roll: 0.0,
            w_ib_b: Vector3::new(0.0, 0.0, w_nb_z) + w_ie_b,
            distance: 0.0,
        }
    }

    /// Closed forms: a yaw misalignment +α (DVL frame turned counter-clockwise about up) shows a
    /// forward velocity V at drift angle +α; a clockwise turn at rate r (ω_eb^b = [0, 0, −r])
    /// with the head a metres forward adds ω × l = (r·a, 0, 0), to starboard; the seed's errors
    /// act on ground speed and drift angle as stated; a scheduled outage gives no ping.
    #[test]
    fn ping_applies_misalignment_lever_arm_and_seed_errors_as_stated() {
        let earth = SphericalEarth::SEED;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut m = model();
        m.misalignment = [0.0, 0.0, 0.01];
        let mut sim = DvlSim::new(&m, &mut rng);
        let Ping::Velocity { v, .. } = sim.ping(&m, &earth, &record(0.3, 2.0, 0.0, 0.0), &mut rng) else { panic!() };
        assert!((v.x.atan2(v.y) - 0.01).abs() < 1e-12 && (v.norm() - 2.0).abs() < 1e-12, "{v:?}");
        // Lever arm: 1.5 m forward, turning clockwise at 0.05 rad/s (ω_nb^b = [0, 0, −0.05]).
        let mut m = model();
        m.lever_arm = [0.0, 1.5, 0.0];
        let mut sim = DvlSim::new(&m, &mut rng);
        let Ping::Velocity { v, .. } = sim.ping(&m, &earth, &record(0.3, 2.0, -0.05, 0.0), &mut rng) else { panic!() };
        assert!((v.x - 0.05 * 1.5).abs() < 1e-9 && (v.y - 2.0).abs() < 1e-9, "{v:?}");
        // Seed errors: V' = (1+δK)V + δV_d, Δ' = Δ + δΔ.
        let m = model();
        let mut sim = DvlSim::new(&m, &mut rng);
        sim.scale = 0.01;
        sim.offset = 0.05;
        sim.drift = -0.002;
        let Ping::Velocity { v, .. } = sim.ping(&m, &earth, &record(1.0, 3.0, 0.0, 0.0), &mut rng) else { panic!() };
        assert!((v.x.hypot(v.y) - (1.01 * 3.0 + 0.05)).abs() < 1e-12);
        assert!((v.x.atan2(v.y) + 0.002).abs() < 1e-12);
        // Scheduled loss of bottom lock.
        assert_eq!(sim.ping(&m, &earth, &record(1.0, 3.0, 0.0, 15.0), &mut rng), Ping::NoBottomLock);
    }
}
