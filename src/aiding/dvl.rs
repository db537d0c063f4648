//! Doppler velocity log error model: the `[dvl]` table and its validated SI model (the
//! per-run simulator of this model is [`crate::sim::sensors::DvlSim`]).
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
//! Water track (`[dvl.water_track]`). Beyond its bottom-lock altitude a DVL can still track a
//! layer of water: the velocity it reports is then the vehicle's velocity through the water,
//! v − c (c the horizontal ocean current, ENU), in the same frame and with the same seed
//! errors (scale, offset, drift angle, misalignment: they belong to the instrument), but with
//! its own, larger white noise σ_w (`noise_sigma`: the water's scatterers move, and the
//! layer's velocity varies with depth). The engine's measurement ([`water_innovation`]) is
//! the bottom-track one with the estimated current ĉ added to the resolved velocity,
//!   z = V_SINS − C_b^p v_b − ĉ,   ∂z/∂ĉ = −I (E, N),
//! so with the current's error δc = ĉ − c as states (crate::nav::layout, "Ocean current")
//! H gains −I on the current columns ([`CURRENT_H`]); a bottom-track ping has zeros there.
//! The simulation ([`crate::sim::sensors::DvlSim`]) water-tracks whenever it has lost bottom
//! lock by altitude (`max_altitude` over `seabed_depth`); the scheduled `outages` stay pings
//! without any velocity. A water-track ping with too few beams is used beam by beam
//! (crate::aiding::beams, "Water track").
//!
//! Clock offset (state block `time_offset`, crate::nav::layout). A ping stamped t (on the
//! IMU's clock, after any configured `dvl.time_offset`) reports the head velocity the vehicle
//! had at t − δt: δt > 0 when the DVL stamps late (its processing and transport delay). To
//! first order in δt,
//!   ṽ_b(t) = v_b(t − δt) ≈ v_b(t) − δt a_b(t),   a_b = d/dt (C_n^b v^n),
//! with a_b the rate of the body-frame velocity, which the mechanization gives from the
//! navigation equations (crate::ins::rates: Ċ_b^n = C_b^n [ω_ib^b×] − [ω_in^n×] C_b^n,
//! v̇^n = C_b^n f^b − (2ω_ie^n + ω_en^n) × v^n + g^n):
//!   a_b = (Ċ_b^n)ᵀ v^n + C_n^b v̇^n
//!       = C_n^b (C_b^n f^b − (2ω_ie^n + ω_en^n) × v^n + g^n) − ω_nb^b × v_b,
//!   ω_nb^b = ω_ib^b − C_n^b (ω_ie^n + ω_en^n)   ([`body_velocity_rate`]).
//! For water track v^n is replaced by the velocity through the water v^n − c (c constant over
//! the offset), which changes only the −ω_nb^b × v_b term. The Navigator takes for a_b the
//! head velocity's mean rate over the last ping interval T from its own mechanization,
//!   ā = (v_h(t) − v_h(t − T))/T,   v_h = C_n^b V + ω_eb^b × l   (feedback jumps taken out),
//! (plus ω_nb^b × C_n^b ĉ for water track), and [`body_velocity_rate`] only at the first ping
//! and after a gap of more than 30 s: the last IMU pair's noise in a_b would be
//! errors-in-variables noise in H (docs/calibration.md, "The DVL–IMU clock offset"). The
//! engine keeps an estimate δt̂ and extrapolates each ping to its stamp, v_used = ṽ_b + δt̂ ā,
//! so the velocity it resolves is v_b − δτ ā with δτ = δt − δt̂ the state, and
//! z = V_SINS − C_b^n v_used gains
//!   H_δτ = ∂z/∂δτ = +(C_b^n ā)_{E,N}   ([`time_offset_h`]),
//! the navigation-frame image of the body-frame acceleration (the sign is that of the state
//! δt − δt̂; ∂z/∂δt̂ = −(C_b^n a_b)_{E,N}). The estimate is fed back into this extrapolation,
//! not into the time the ping is applied at: a positive δt̂ would move the ping into the
//! past of the mechanized state, which the navigator (no delayed-state buffer) cannot
//! re-align to. A negative δt̂ (a DVL stamping early: the ping reports a later instant than
//! its stamp) is the exception: the Navigator holds a whole-velocity ping (bottom or water
//! track) until the IMU reaches t − δt̂ and applies it there, extrapolated by the residual
//! δt̂ − δt̂_h only (δt̂_h the estimate it was held by; one ping is held at a time: when the
//! next ping arrives first, at t_a, the held one is applied then, extrapolated from its stamp
//! t_s by δt̂ + t_a − t_s). Extrapolated by δt̂ ā from t, it biased the
//! estimate by ≈ +0.014 s at δt = −0.3 s (noise-free): ā lags T/2 behind t while the ping
//! reports t + |δt| (docs/calibration.md, "The DVL–IMU clock offset"). Per-beam pings are
//! not held. What is neglected: the O(δt² |ä_b|/2) term of the expansion and ā's lag of
//! T/2 behind t (with ā the lever-arm rate ω̇ × l is included), and the DVL's own
//! scale/misalignment acting on the correction δt̂ ā (a product of two small errors). Observability: δτ enters only through a_b, so a straight run
//! at constant speed — and, for a vehicle that flies along its own x-axis without sideslip, a
//! steady turn, in which v_b is constant — carries no information about it; speed changes do
//! (and turns, when the velocity has a sideways component: a current in water track, a lever
//! arm, sideslip). The per-beam update has its own column, the same three-vector projected on
//! each beam (crate::aiding::beams, "Calibration states").

use crate::earth::EarthModel;
use crate::ins::corrections::Corrections;
use crate::ins::error_model::{idx, measurement_matrix, MeasVector};
use crate::ins::{earth_rate_n, NavState};
use crate::math::units::{Angle, Dimensionless, Length, Qty, Time, Velocity};
use nalgebra::{SMatrix, Vector2, Vector3};
use crate::error::{invalid, Result};
use serde::Deserialize;

pub(super) fn one_second() -> Qty<Time> {
    Qty::new(1.0)
}

/// The `[dvl]` table of a scenario.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DvlSpec {
    /// Ping (update) interval; default 1 s.
    #[serde(default = "one_second")]
    pub interval: Qty<Time>,
    /// σ of the first-order Markov velocity offset δV_d.
    pub offset_sigma: Qty<Velocity>,
    /// Correlation time of the velocity offset.
    pub offset_correlation_time: Qty<Time>,
    /// σ of the first-order Markov drift angle δΔ.
    pub drift_angle_sigma: Qty<Angle>,
    /// Correlation time of the drift angle.
    pub drift_angle_correlation_time: Qty<Time>,
    /// σ of the run-to-run constant scale-factor error δC.
    pub scale_factor_sigma: Qty<Dimensionless>,
    /// σ of the white velocity noise.
    pub noise_sigma: Qty<Velocity>,
    /// Transducer position in b (right, forward, up); known to the navigation.
    pub lever_arm: Option<[Qty<Length>; 3]>,
    /// Recorded logs only: added to the DVL log's times to put them on the common clock
    /// (crate::formats::log_source, "Clocks"); a scenario refuses it.
    pub time_offset: Option<Qty<Time>>,
    /// Scenarios only: the simulated DVL's clock offset δt (a ping stamped t reports the
    /// vehicle's velocity at t − δt; module docs, "Clock offset"); a process configuration
    /// refuses it (its clock is corrected by `time_offset`, or estimated by the state block
    /// `time_offset`).
    pub clock_offset: Option<Qty<Time>>,
    /// Mounting misalignment about b's x, y, z; unknown to the navigation.
    pub misalignment: Option<[Qty<Angle>; 3]>,
    /// Bottom lock is lost above this altitude over the seabed (needs `seabed_depth`).
    pub max_altitude: Option<Qty<Length>>,
    /// Depth of the seabed (positive down), with `max_altitude`: no bottom lock above it.
    pub seabed_depth: Option<Qty<Length>>,
    /// Bottom-lock loss intervals [start, end].
    #[serde(default)]
    pub outages: Vec<[Qty<Time>; 2]>,
    /// Probability that a ping is lost (no velocity).
    pub dropout_probability: Option<Qty<Dimensionless>>,
    /// Probability that a ping is an outlier (a gross error of σ `outlier_sigma`).
    pub outlier_probability: Option<Qty<Dimensionless>>,
    /// σ of an outlier's added velocity error.
    pub outlier_sigma: Option<Qty<Velocity>>,
    /// `[dvl.beams]`: the Janus geometry and the per-beam updates (crate::aiding::beams).
    pub beams: Option<crate::aiding::beams::BeamsSpec>,
    /// `[dvl.water_track]`: the DVL tracks the water beyond its bottom-lock altitude (module
    /// docs, "Water track").
    pub water_track: Option<WaterTrackSpec>,
}

/// The `[dvl.water_track]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaterTrackSpec {
    /// σ of the white noise of a water-track velocity, per axis.
    pub noise_sigma: Qty<Velocity>,
}

/// The water track in SI (module docs, "Water track").
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct WaterTrackModel {
    /// σ of the white noise of a water-track velocity, per axis, m/s.
    pub noise_sigma: f64,
}

/// H of the current states (E, N rows; module docs, "Water track"): ∂z/∂ĉ = −I.
pub const CURRENT_H: nalgebra::Matrix2<f64> = nalgebra::Matrix2::new(-1.0, 0.0, 0.0, -1.0);

/// The DVL model in SI.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DvlModel {
    /// Ping interval, s.
    pub interval: f64,
    /// σ of the velocity offset, m/s.
    pub offset_sigma: f64,
    /// Correlation time of the velocity offset, s.
    pub offset_time: f64,
    /// σ of the drift angle, rad.
    pub drift_sigma: f64,
    /// Correlation time of the drift angle, s.
    pub drift_time: f64,
    /// σ of the scale-factor error (dimensionless).
    pub scale_sigma: f64,
    /// σ of the white velocity noise, m/s.
    pub noise_sigma: f64,
    /// Lever arm of the DVL from the IMU in the body frame, m.
    pub lever_arm: [f64; 3],
    /// Misalignment of the DVL frame from the body frame (small angles), rad.
    pub misalignment: [f64; 3],
    /// Maximum altitude above the seabed for bottom lock, m.
    pub max_altitude: Option<f64>,
    /// Depth of the seabed, m (positive down).
    pub seabed_depth: Option<f64>,
    /// Outage intervals [start, end), s.
    pub outages: Vec<(f64, f64)>,
    /// Probability that a ping is lost.
    pub dropout_probability: f64,
    /// Probability that a ping is an outlier.
    pub outlier_probability: f64,
    /// σ of an outlier's velocity error, m/s.
    pub outlier_sigma: f64,
}

impl DvlSpec {
    /// The `[dvl.beams]` table validated (None when absent).
    pub fn beams_model(&self) -> Result<Option<crate::aiding::beams::BeamsModel>> {
        self.beams.as_ref().map(|b| b.model(self.noise_sigma.si)).transpose()
    }

    /// The `[dvl.water_track]` table validated (None when absent); it needs the bottom-lock
    /// altitude (`max_altitude`, `seabed_depth`) it takes over beyond.
    pub fn water_track_model(&self) -> Result<Option<WaterTrackModel>> {
        let Some(w) = &self.water_track else { return Ok(None) };
        let s = w.noise_sigma.si;
        if !(s > 0.0 && s.is_finite()) {
            invalid!("dvl.water_track.noise_sigma", "`dvl.water_track.noise_sigma` must be a positive speed, got {s} m/s");
        }
        Ok(Some(WaterTrackModel { noise_sigma: s }))
    }

    /// Validate the table and convert it to SI, naming the offending key.
    pub fn model(&self) -> Result<DvlModel> {
        let pos = [
            ("dvl.interval", self.interval.si),
            ("dvl.offset_correlation_time", self.offset_correlation_time.si),
            ("dvl.drift_angle_correlation_time", self.drift_angle_correlation_time.si),
            ("dvl.noise_sigma", self.noise_sigma.si),
        ];
        for (k, v) in pos {
            if !(v > 0.0) {
                invalid!(k, "`{k}` must be positive, got {v} (SI)");
            }
        }
        for (k, v) in [
            ("dvl.offset_sigma", self.offset_sigma.si),
            ("dvl.drift_angle_sigma", self.drift_angle_sigma.si),
            ("dvl.scale_factor_sigma", self.scale_factor_sigma.si),
        ] {
            if !(v >= 0.0) {
                invalid!(k, "`{k}` is a standard deviation and must not be negative, got {v}");
            }
        }
        let prob = |k: &str, q: &Option<Qty<Dimensionless>>| -> Result<f64> {
            let v = q.map(|x| x.si).unwrap_or(0.0);
            if !(0.0..=1.0).contains(&v) {
                invalid!(format!("dvl.{k}"), "`dvl.{k}` is a probability and must be within 0 … 1 (0 … 100 %), got {v}");
            }
            Ok(v)
        };
        let mut outages = Vec::new();
        for (i, [a, b]) in self.outages.iter().enumerate() {
            if !(a.si >= 0.0 && b.si > a.si) {
                invalid!("dvl.outages", "`dvl.outages` entry {}: needs 0 ≤ start < end, got [{} s, {} s]", i + 1, a.si, b.si);
            }
            outages.push((a.si, b.si));
        }
        if self.max_altitude.is_some() != self.seabed_depth.is_some() {
            invalid!("dvl.max_altitude", "`dvl.max_altitude` and `dvl.seabed_depth` must be given together");
        }
        if let Some(m) = self.max_altitude {
            if !(m.si > 0.0) {
                invalid!("dvl.max_altitude", "`dvl.max_altitude` must be positive");
            }
        }
        let outlier_sigma = self.outlier_sigma.map(|x| x.si).unwrap_or(0.0);
        if outlier_sigma < 0.0 {
            invalid!("dvl.outlier_sigma", "`dvl.outlier_sigma` must not be negative");
        }
        let outlier_probability = prob("outlier_probability", &self.outlier_probability)?;
        if outlier_probability > 0.0 && outlier_sigma == 0.0 {
            invalid!("dvl.outlier_probability", "`dvl.outlier_probability` needs `dvl.outlier_sigma`");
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
    /// Whether time t is in a scheduled outage (no velocity at all, water track included).
    pub fn in_outage(&self, t: f64) -> bool {
        self.outages.iter().any(|&(a, b)| t >= a && t < b)
    }

    /// Whether bottom lock is lost at time t at depth `depth` (scheduled intervals, altitude).
    pub fn no_bottom_lock(&self, t: f64, depth: f64) -> bool {
        if self.in_outage(t) {
            return true;
        }
        match (self.max_altitude, self.seabed_depth) {
            (Some(m), Some(s)) => s - depth > m,
            _ => false,
        }
    }
}

/// The head velocity in body axes the engine resolves from a DVL velocity `v_d` (DVL axes):
/// the seed's errors undone (V_c = (V − δV̂_d)/(1 + δK̂), Δ_c = Δ − δΔ̂, v_z/(1 + δK̂)), then
/// the estimated mounting misalignment m̂ (crate::nav::layout, `dvl_misalignment`) undone,
/// v_head = exp([m̂×]) v_c (skipped while m̂ = 0).
pub fn dvl_head_velocity(v_d: &Vector3<f64>, corr: &Corrections) -> Vector3<f64> {
    let speed = v_d.x.hypot(v_d.y);
    let delta = v_d.x.atan2(v_d.y);
    let vc = (speed - corr.dvl_offset) / (1.0 + corr.scale);
    let dc = delta - corr.drift_angle;
    let v_c = Vector3::new(vc * dc.sin(), vc * dc.cos(), v_d.z / (1.0 + corr.scale));
    if corr.dvl_misalignment == Vector3::zeros() {
        v_c
    } else {
        crate::ins::rot_exp(&corr.dvl_misalignment) * v_c
    }
}

/// The rate of the body-frame velocity, a_b = d/dt (C_n^b (v^n − c)) (module docs, "Clock
/// offset"), at state `nav`, body specific force `f_b`, body rate ω_ib^b `w_ib_b`, for a
/// constant horizontal velocity `c` (east, north, m/s: the current for water track, zero for
/// bottom track) subtracted from v^n. From the navigation equations (crate::ins::rates).
pub fn body_velocity_rate(earth: &dyn EarthModel, nav: &NavState, f_b: &Vector3<f64>, w_ib_b: &Vector3<f64>, c: &Vector2<f64>) -> Vector3<f64> {
    let r = crate::ins::rates(earth, nav, f_b, w_ib_b);
    let v_rel = nav.vel - Vector3::new(c.x, c.y, 0.0);
    r.c_bn.transpose() * v_rel + nav.c_bn.transpose() * r.vel
}

/// H of the time-offset state δτ = δt − δt̂ (E, N rows; module docs, "Clock offset"):
/// +(C_b^n a_b)_{E,N} for the body-frame velocity rate `a_b` ([`body_velocity_rate`]).
pub fn time_offset_h(c_bn: &nalgebra::Matrix3<f64>, a_b: &Vector3<f64>) -> Vector2<f64> {
    let a = c_bn * a_b;
    Vector2::new(a.x, a.y)
}

/// The water-track measurement (module docs, "Water track"): [`dvl_innovation`] of the
/// velocity through the water `v_d`, with the estimated current `current` (east, north, m/s)
/// added to the resolved velocity, z = V_SINS − C_b^p v_b − ĉ. H's current columns are
/// [`CURRENT_H`]; the returned H has the 13 seed columns (the same as bottom track's), at the
/// INS ground velocity. The attitude and DVL-error columns belong at the velocity through the
/// water, V − c: the Navigator (which allows water track only in a named layout) evaluates
/// them at its held DVL velocity, which is that velocity (docs/calibration.md, "The DVL scale
/// bias").
pub fn water_innovation(
    earth: &dyn EarthModel,
    nav: &NavState,
    v_d: &Vector3<f64>,
    corr: &Corrections,
    current: &Vector2<f64>,
    w_ib_b: &Vector3<f64>,
    lever: &Vector3<f64>,
) -> (MeasVector, SMatrix<f64, 2, 13>) {
    let (z, h) = dvl_innovation(earth, nav, v_d, corr, w_ib_b, lever);
    (z - current, h)
}

/// The DVL measurement model: the body-frame velocity is turned into the seed's ground speed
/// V and drift angle Δ, corrected by the estimated DVL errors (V_c = (V − δV̂_d)/(1 + δK̂),
/// Δ_c = Δ − δΔ̂), rebuilt as a body vector, compensated for the lever arm l
/// (v_b = v_c − ω_eb^b × l) and resolved through the computed attitude:
/// z = V_SINS − C_b^p v_b (E, N), z ≈ H x + v with H the Jacobian of the nonlinear DVL function
/// (error_model::measurement_matrix, plus the φ_E, φ_N terms of a non-zero v_U).
pub fn dvl_innovation(
    earth: &dyn EarthModel,
    nav: &NavState,
    v_d: &Vector3<f64>,
    corr: &Corrections,
    w_ib_b: &Vector3<f64>,
    lever: &Vector3<f64>,
) -> (MeasVector, SMatrix<f64, 2, 13>) {
    let v_c = dvl_head_velocity(v_d, corr);
    let c_nb = nav.c_bn.transpose();
    let w_eb = w_ib_b - c_nb * earth_rate_n(earth, nav.lat);
    let v_b = v_c - w_eb.cross(lever);
    let v_n = nav.c_bn * v_b;
    let z = Vector2::new(nav.vel.x - v_n.x, nav.vel.y - v_n.y);
    let mut h = measurement_matrix(&nav.vel);
    // (φ × v)_E = φ_N v_U − φ_U v_N, (φ × v)_N = φ_U v_E − φ_E v_U.
    h[(0, idx::PHI_N)] += nav.vel.z;
    h[(1, idx::PHI_E)] -= nav.vel.z;
    (z, h)
}


