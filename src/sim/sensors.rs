//! Simulated aiding sensors: one run's DVL ([`DvlSim`], the model of [`crate::aiding::dvl`]:
//! misalignment, lever arm, the seed's scale factor, offset and drift-angle errors, white
//! noise, loss of bottom lock, dropouts, outliers) and depth sensor ([`DepthSim`], the model of
//! [`crate::aiding::depth`]: depth + b + n, b ~ N(0, σ_b²) per run, n ~ N(0, σ_n²)), and the
//! position-fix and range sources: a USBL on a support ship ([`UsblSim`], the model of
//! [`crate::aiding::fix`]: σ growing with slant range, outliers), a GPS at the surface
//! ([`GpsSim`]) and acoustic beacons ([`BeaconSim`], crate::aiding::range). Each of these
//! draws a fixed count of random numbers per measurement, from its own stream.
//!
//! Beams. With `[dvl.beams]` (crate::aiding::beams) each beam of a ping loses lock on its own
//! ([`DvlSim::ping_beams`]): with probability `loss_probability`, and in the scheduled
//! `[[dvl.beams.outage]]`s. A ping keeps its velocity when at least `min_beams_for_3d` beams
//! are locked; with fewer it is [`Ping::Beams`]: the locked beams' velocities
//! m_i = u_i · v′ + σ_b n_i, v′ the ping's velocity before its white noise (scale factor,
//! offset, drift angle and misalignment included: the beams are fixed to the head) and
//! n_i ~ N(0, 1) per beam; with none locked it has no bottom lock. Each ping then draws
//! 2·count more numbers (a uniform and a normal per beam), whatever happens; a scenario
//! without beams draws none, so its numbers are as they were.
//!
//! Water track and current (crate::aiding::dvl, "Water track"). With `[dvl.water_track]` a
//! ping that has lost bottom lock by altitude (not in a scheduled outage) is a water-track
//! ping ([`Ping::Water`]): the truth's velocity through the water, v − c(t), with the
//! scenario's current field c(t) ([`CurrentField`]: a constant plus a slow rotation, the
//! trajectory being defined over ground), measured through the same head (misalignment, lever
//! arm, the seed's errors) with the water track's own white noise σ_w. It draws the same
//! random numbers as any ping. With `[dvl.beams]` its beams lose lock as bottom-track beams
//! do: with too few locked it is [`Ping::WaterBeams`], the locked beams' velocities through
//! the water m_i = u_i · v′ + σ_w n_i (the water track's σ per beam; crate::aiding::beams,
//! "Water track"), with none locked no velocity ([`Ping::NoBottomLock`]).
//!
//! Mounting. A scenario's `[mounting]` (crate::nav::config::Mounting) makes the simulated IMU
//! and DVL report in their own axes: their outputs, errors included, are modelled in the
//! vehicle frame and then written in the sensor's axes, x^s = C_s^vᵀ x^v ([`mounted`]). The
//! errors are thus drawn per vehicle axis: a mounted scenario differs from the unmounted one
//! by the rotation only (and the engine, turning the outputs back, navigates identically to
//! rounding), which is what the mounting test checks.

use crate::aiding::depth::DepthModel;
use crate::aiding::dvl::DvlModel;
use crate::aiding::fix::{GpsModel, UsblModel};
use crate::aiding::range::{slant_range, Beacon, BeaconsModel};
use crate::ins::NavState;
use crate::earth::EarthModel;
use crate::ins::{earth_rate_n, rot_exp};
use crate::sim::trajectory::TruthRecord;
use nalgebra::Vector3;
use rand::Rng;
use rand_distr::StandardNormal;

#[derive(Debug, Clone, Copy, PartialEq)]
/// One DVL ping.
pub enum Ping {
    /// A velocity in the DVL frame; `outlier` marks pings the simulation corrupted on purpose.
    Velocity {
        /// The measured velocity, m/s.
        v: Vector3<f64>,
        /// Whether the simulation made it an outlier.
        outlier: bool,
    },
    /// No bottom lock (above the maximum altitude, or in an outage).
    NoBottomLock,
    /// A lost ping.
    Dropout,
    /// Too few beams locked for a velocity: the locked beams' velocities (m/s, transducer
    /// frame directions; None: no lock), beam 1 first.
    Beams([Option<f64>; crate::aiding::beams::MAX_BEAMS]),
    /// Too few beams locked for a water-track velocity: the locked beams' velocities through
    /// the water (m/s; None: no lock), beam 1 first (module docs, "Water track").
    WaterBeams([Option<f64>; crate::aiding::beams::MAX_BEAMS]),
    /// A water-track velocity (through the water) in the DVL frame (module docs, "Water
    /// track").
    Water {
        /// The measured velocity, m/s.
        v: Vector3<f64>,
        /// Whether the simulation made it an outlier.
        outlier: bool,
    },
}

/// The simulated ocean current (east, north), m/s: a constant c₀ plus a rotating part of
/// amplitude A and period T (a tidal ellipse made a circle), plus optionally a first-order
/// Gauss–Markov part m(t) per axis (σ_m, τ_m; the filter's own model, drawn per run from the
/// DVL's stream: 2 normal numbers a ping whenever σ_m > 0),
///   c(t) = c₀ + A (sin(2πt/T + φ), cos(2πt/T + φ)) + m(t).
/// Uniform in space and depth: the water track sees the current the vehicle is in.
/// [`CurrentField::at`] is the deterministic part; a run's full current at its pings is
/// [`DvlSim::current`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CurrentField {
    /// The constant part (east, north), m/s.
    pub mean: [f64; 2],
    /// Amplitude of the rotating part, m/s.
    pub amplitude: f64,
    /// Its period, s (infinite: no rotation).
    pub period: f64,
    /// Its phase at t = 0, rad.
    pub phase: f64,
    /// σ of the Gauss–Markov part, m/s (0: none).
    pub markov_sigma: f64,
    /// Its correlation time, s.
    pub markov_time: f64,
}

impl CurrentField {
    /// The current at time t (east, north), m/s.
    pub fn at(&self, t: f64) -> nalgebra::Vector2<f64> {
        let a = if self.period.is_finite() { 2.0 * std::f64::consts::PI * t / self.period + self.phase } else { self.phase };
        nalgebra::Vector2::new(self.mean[0] + self.amplitude * a.sin(), self.mean[1] + self.amplitude * a.cos())
    }
}

/// One run's DVL: drawn scale factor and evolving Markov errors.
#[derive(Debug, Clone)]
pub struct DvlSim {
    /// This run's scale-factor error.
    pub scale: f64,
    /// The velocity offset now, m/s.
    pub offset: f64,
    /// The drift angle now, rad.
    pub drift: f64,
    phi_offset: f64,
    drive_offset: f64,
    phi_drift: f64,
    drive_drift: f64,
    c_db: nalgebra::Matrix3<f64>,
    lever: Vector3<f64>,
    /// Water track beyond the bottom-lock altitude, and the current it measures against.
    water: Option<(crate::aiding::dvl::WaterTrackModel, CurrentField)>,
    /// The Gauss–Markov part of the current now (east, north), m/s.
    markov: nalgebra::Vector2<f64>,
    /// The current at the last ping (east, north), m/s.
    current: nalgebra::Vector2<f64>,
}

impl DvlSim {
    /// One run's DVL, its run-to-run errors drawn from `rng`.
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
            water: None,
            markov: nalgebra::Vector2::zeros(),
            current: nalgebra::Vector2::zeros(),
        }
    }

    /// The simulated current at the last ping (east, north), m/s (zero without water track).
    pub fn current(&self) -> nalgebra::Vector2<f64> {
        self.current
    }

    /// The DVL water-tracks beyond its bottom-lock altitude, in the current `field` (module
    /// docs, "Water track"); None: it does not.
    pub fn with_water_track<R: Rng>(mut self, water: Option<(crate::aiding::dvl::WaterTrackModel, CurrentField)>, rng: &mut R) -> Self {
        if let Some((_, f)) = water.filter(|(_, f)| f.markov_sigma > 0.0) {
            // The Gauss–Markov part starts in its steady state.
            let mut n = || rng.sample::<f64, _>(StandardNormal);
            self.markov = nalgebra::Vector2::new(f.markov_sigma * n(), f.markov_sigma * n());
        }
        self.water = water;
        self
    }

    /// The ping at truth record `r`. The Markov errors then advance by one ping interval.
    pub fn ping<R: Rng>(&mut self, m: &DvlModel, earth: &dyn EarthModel, r: &TruthRecord, rng: &mut R) -> Ping {
        self.ping_beams(m, None, &None, earth, r, rng)
    }

    /// The ping at truth record `r` with beam-by-beam lock (module docs, "Beams"; None: as
    /// [`DvlSim::ping`]), the DVL mounted with C_d^v `c_dv` (its beams then point along
    /// C_d^v u_i in the vehicle frame). The Markov errors then advance by one ping interval.
    pub fn ping_beams<R: Rng>(
        &mut self,
        m: &DvlModel,
        beams: Option<&crate::aiding::beams::BeamsModel>,
        c_dv: &Option<nalgebra::Matrix3<f64>>,
        earth: &dyn EarthModel,
        r: &TruthRecord,
        rng: &mut R,
    ) -> Ping {
        if let Some((_, f)) = self.water {
            self.current = f.at(r.t) + self.markov;
        }
        let (mut out, clean) = self.measure(m, earth, r, rng);
        if let Some(b) = beams {
            let n = b.directions.len();
            let mut u = [0.0f64; crate::aiding::beams::MAX_BEAMS];
            let mut w = [0.0f64; crate::aiding::beams::MAX_BEAMS];
            for i in 0..n {
                u[i] = rng.gen();
                w[i] = rng.sample(StandardNormal);
            }
            if let (Ping::Velocity { .. } | Ping::Water { .. }, Some(v)) = (&out, clean) {
                let water = matches!(out, Ping::Water { .. });
                // A water-track beam has the water track's σ (module docs, "Water track").
                let sigma = match self.water {
                    Some((wt, _)) if water => wt.noise_sigma,
                    _ => b.sigma,
                };
                let mut meas = [None; crate::aiding::beams::MAX_BEAMS];
                for (i, d) in b.directions_d().iter().enumerate() {
                    let d = c_dv.map(|c| c * d).unwrap_or(*d);
                    if !(u[i] < b.loss_probability || b.beam_out(i, r.t)) {
                        meas[i] = Some(d.dot(&v) + sigma * w[i]);
                    }
                }
                let locked = meas.iter().filter(|x| x.is_some()).count();
                if locked == 0 {
                    out = Ping::NoBottomLock;
                } else if locked < b.min_beams_for_3d {
                    out = if water { Ping::WaterBeams(meas) } else { Ping::Beams(meas) };
                }
            }
        }
        self.offset = self.phi_offset * self.offset + self.drive_offset * rng.sample::<f64, _>(StandardNormal);
        self.drift = self.phi_drift * self.drift + self.drive_drift * rng.sample::<f64, _>(StandardNormal);
        if let Some((_, f)) = self.water.filter(|(_, f)| f.markov_sigma > 0.0) {
            // Exact discrete form over the ping interval.
            let phi = (-m.interval / f.markov_time).exp();
            let drive = f.markov_sigma * (1.0 - phi * phi).sqrt();
            let w = nalgebra::Vector2::new(rng.sample::<f64, _>(StandardNormal), rng.sample::<f64, _>(StandardNormal));
            self.markov = phi * self.markov + drive * w;
        }
        out
    }

    /// The ping, and its velocity before the white noise and outliers (None without one).
    fn measure<R: Rng>(&self, m: &DvlModel, earth: &dyn EarthModel, r: &TruthRecord, rng: &mut R) -> (Ping, Option<Vector3<f64>>) {
        // Draw the random events first so that every ping consumes the same random numbers
        // whatever happens, keeping runs aligned across scenarios.
        let u_drop: f64 = rng.gen();
        let u_out: f64 = rng.gen();
        let noise = Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        let extra = Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        // Water track: bottom lock lost by altitude only (a scheduled outage has no velocity).
        let water = match self.water {
            Some(w) if m.no_bottom_lock(r.t, -r.nav.h) && !m.in_outage(r.t) => Some(w),
            _ => None,
        };
        if water.is_none() && m.no_bottom_lock(r.t, -r.nav.h) {
            return (Ping::NoBottomLock, None);
        }
        if u_drop < m.dropout_probability {
            return (Ping::Dropout, None);
        }
        let c_nb = r.nav.c_bn.transpose();
        let w_eb = r.w_ib_b - c_nb * earth_rate_n(earth, r.nav.lat);
        // Through the water: the ground velocity less the current (the trajectory is over ground).
        let vel = match water {
            Some(_) => r.nav.vel - Vector3::new(self.current.x, self.current.y, 0.0),
            None => r.nav.vel,
        };
        let v_head = c_nb * vel + w_eb.cross(&self.lever);
        let v_d = self.c_db * v_head;
        let speed = v_d.x.hypot(v_d.y);
        let delta = v_d.x.atan2(v_d.y);
        let ground = (1.0 + self.scale) * speed + self.offset;
        let dir = delta + self.drift;
        let clean = Vector3::new(ground * dir.sin(), ground * dir.cos(), (1.0 + self.scale) * v_d.z);
        let sigma = water.map(|(w, _)| w.noise_sigma).unwrap_or(m.noise_sigma);
        let mut v = clean + sigma * noise;
        let outlier = u_out < m.outlier_probability;
        if outlier {
            v += m.outlier_sigma * extra;
        }
        if water.is_some() {
            return (Ping::Water { v, outlier }, Some(clean));
        }
        (Ping::Velocity { v, outlier }, Some(clean))
    }

    /// The lever arm, for the navigation's compensation.
    pub fn lever_arm(&self) -> Vector3<f64> {
        self.lever
    }
}

/// A vehicle-frame vector written in a sensor's own axes, x^s = C_s^vᵀ x^v, for a sensor
/// mounted with C_s^v (None: the sensor's axes are the vehicle's, `x` is returned as it is).
pub fn mounted(c_sv: &Option<nalgebra::Matrix3<f64>>, x: Vector3<f64>) -> Vector3<f64> {
    match c_sv {
        None => x,
        Some(c) => c.tr_mul(&x),
    }
}

/// One run's depth sensor.
#[derive(Debug, Clone)]
pub struct DepthSim {
    bias: f64,
    noise: f64,
}

impl DepthSim {
    /// One run's depth sensor, its bias drawn from `rng`.
    pub fn new<R: Rng>(m: &DepthModel, rng: &mut R) -> Self {
        DepthSim { bias: m.bias_sigma * rng.sample::<f64, _>(StandardNormal), noise: m.noise_sigma }
    }
    /// Measured depth (positive down) for the true depth.
    pub fn measure<R: Rng>(&self, depth: f64, rng: &mut R) -> f64 {
        depth + self.bias + self.noise * rng.sample::<f64, _>(StandardNormal)
    }
}

/// A simulated position fix of a transponder or antenna.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimFix {
    /// Measured latitude, longitude, rad.
    pub lat: f64,
    /// Measured longitude, rad.
    pub lon: f64,
    /// The σ per horizontal axis the source reports, m.
    pub sigma: f64,
    /// Slant range from the ship's transducer (USBL), m; 0 for GPS.
    pub slant_range: f64,
    /// The fix's own error (measured − true antenna position), north, east, m.
    pub error_ne: [f64; 2],
    /// Whether the simulation made it an outlier.
    pub outlier: bool,
}

/// (R_M + h, (R_N + h) cos L) at `nav`: metres per radian of latitude and longitude.
fn radii(earth: &dyn EarthModel, nav: &NavState) -> (f64, f64) {
    (earth.meridian_radius(nav.lat) + nav.h, (earth.transverse_radius(nav.lat) + nav.h) * nav.lat.cos())
}

/// The antenna at lever arm `lever` of the vehicle at `nav`: latitude, longitude (rad), to the
/// first order in |l|/R of crate::aiding::fix.
fn antenna(earth: &dyn EarthModel, nav: &NavState, lever: &[f64; 3]) -> (f64, f64) {
    let (rm, rn) = radii(earth, nav);
    let off = nav.c_bn * Vector3::from(*lever);
    (nav.lat + off.y / rm, nav.lon + off.x / rn)
}

/// A fix of the antenna with errors (north, east) m.
fn displaced(earth: &dyn EarthModel, nav: &NavState, lever: &[f64; 3], err: [f64; 2]) -> (f64, f64) {
    let (rm, rn) = radii(earth, nav);
    let (lat, lon) = antenna(earth, nav, lever);
    (lat + err[0] / rm, lon + err[1] / rn)
}

/// One run's USBL.
#[derive(Debug, Clone)]
pub struct UsblSim {
    /// The trajectory's start (latitude, longitude), rad: the fixed ship's offset is from it.
    origin: (f64, f64),
}

impl UsblSim {
    /// A USBL whose fixed ship is placed from the trajectory's start.
    pub fn new(lat0: f64, lon0: f64) -> Self {
        UsblSim { origin: (lat0, lon0) }
    }

    /// The fix of the truth `nav` (its ping time). Draws five normal/uniform numbers.
    pub fn fix<R: Rng>(&self, m: &UsblModel, earth: &dyn EarthModel, nav: &NavState, rng: &mut R) -> SimFix {
        let mut n = || rng.sample::<f64, _>(StandardNormal);
        let noise = [n(), n()];
        let extra = [n(), n()];
        let u_out: f64 = rng.gen();
        let (rm, rn) = radii(earth, nav);
        let (lat_t, lon_t) = antenna(earth, nav, &m.lever_arm);
        // The ship's transducer relative to the transponder (east, north, up), m.
        let (de, dn) = if m.ship_follows {
            (m.ship_offset[0], m.ship_offset[1])
        } else {
            (m.ship_offset[0] - (lon_t - self.origin.1) * rn, m.ship_offset[1] - (lat_t - self.origin.0) * rm)
        };
        let up = -m.transducer_depth - nav.h;
        let slant = (de * de + dn * dn + up * up).sqrt();
        let sigma = m.sigma(slant);
        let outlier = u_out < m.outlier_probability;
        let k = if outlier { m.outlier_sigma } else { 0.0 };
        let error_ne = [sigma * noise[0] + k * extra[0], sigma * noise[1] + k * extra[1]];
        let (lat, lon) = displaced(earth, nav, &m.lever_arm, error_ne);
        SimFix { lat, lon, sigma, slant_range: slant, error_ne, outlier }
    }
}

/// One run's GPS.
#[derive(Debug, Clone, Copy, Default)]
pub struct GpsSim;

impl GpsSim {
    /// The fix of the truth `nav`, if the antenna is clear of the water. Draws two normal
    /// numbers when it gives a fix.
    pub fn fix<R: Rng>(&self, m: &GpsModel, earth: &dyn EarthModel, nav: &NavState, rng: &mut R) -> Option<SimFix> {
        if -nav.h > m.max_depth {
            return None;
        }
        let mut n = || rng.sample::<f64, _>(StandardNormal);
        let error_ne = [m.sigma * n(), m.sigma * n()];
        let (lat, lon) = displaced(earth, nav, &m.lever_arm, error_ne);
        Some(SimFix { lat, lon, sigma: m.sigma, slant_range: 0.0, error_ne, outlier: false })
    }
}

/// A simulated compass or AHRS (crate::aiding::heading, "A simulated heading sensor").
#[derive(Debug, Clone, Copy)]
pub struct HeadingSim;

impl HeadingSim {
    /// The reported heading of the truth `nav` (rad, wrapped to (−π, π\]) and its error
    /// against the true heading (rad, bias included). Draws one normal number.
    pub fn heading<R: Rng>(&self, m: &crate::aiding::heading::HeadingSensorModel, nav: &NavState, rng: &mut R) -> (f64, f64) {
        use crate::aiding::heading::{heading_of, wrap};
        let err = m.bias + m.sigma * rng.sample::<f64, _>(StandardNormal);
        (wrap(heading_of(&nav.c_bn) + err), err)
    }
}

/// One run's beacon ranging.
#[derive(Debug, Clone)]
pub struct BeaconSim {
    /// The beacons' positions.
    pub beacons: Vec<Beacon>,
}

impl BeaconSim {
    /// The beacons of `m` for a trajectory starting at (`lat0`, `lon0`).
    pub fn new(m: &BeaconsModel, earth: &dyn EarthModel, lat0: f64, lon0: f64) -> Self {
        BeaconSim { beacons: m.positions(earth, lat0, lon0) }
    }

    /// The ranges of one cycle from the truth `nav`: (beacon index, measured range, true
    /// range), for the beacons within `max_range`. Draws one normal number per beacon.
    pub fn ranges<R: Rng>(&self, m: &BeaconsModel, earth: &dyn EarthModel, nav: &NavState, rng: &mut R) -> Vec<(usize, f64, f64)> {
        let lever = Vector3::from(m.lever_arm);
        let mut out = Vec::new();
        for (i, b) in self.beacons.iter().enumerate() {
            let noise: f64 = rng.sample(StandardNormal);
            let rho = slant_range(earth, nav, b, &lever);
            if m.max_range.map_or(true, |mr| rho <= mr) {
                out.push((i, rho + m.sigma * noise, rho));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::earth::SphericalEarth;
    use crate::ins::{dcm_from_euler, NavState};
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
