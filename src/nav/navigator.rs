//! The streaming navigation engine.
//!
//! A [`Navigator`] is built from a validated [`NavConfig`] and a [`Start`], and is fed events
//! in time order: IMU samples ([`ImuEvent`], each with its own interval), DVL bottom-track
//! velocities ([`DvlEvent`]), depth readings ([`DepthEvent`]), position fixes ([`FixEvent`]),
//! ranges to acoustic beacons ([`RangeEvent`]) and ticks (a filter epoch without a measurement). It does no IO, prints nothing, starts no
//! thread and keeps a bounded amount of memory whatever the mission length.
//!
//! ## Time
//! The mechanization (crate::strapdown) takes IMU samples in pairs (two-sample coning and
//! sculling); a sample's interval is the time since the previous sample. If that differs from
//! the sample's own `dt` (jitter, a short gap of at most `max_imu_gap`), the sample's mean
//! rates are held over the actual interval (its increments scaled by interval/dt); a longer
//! gap is an error. An aiding event at time t_m is applied at its own time: when t_m falls
//! inside an IMU sample's interval, the sample's increments are split in proportion to time
//! (rates constant over the sample), the first part is mechanized, the measurement applied, and
//! the rest mechanized after it; a measurement later than the last IMU sample waits (a bounded
//! queue) for the sample that reaches it. A measurement up to `max_lag` older than the
//! mechanized state is applied to the current state. Every update record reports the lag
//! t_state − t_m (zero, to rounding, except in that last case).
//!
//! ## Sensor axes
//! IMU increments and DVL velocities arrive in their sensors' own axes; with a mounting
//! ([`crate::nav::config::Mounting`], C_s^v) the navigator turns them into the vehicle frame on
//! arrival (Δθ^v = C_imu^v Δθ^s, Δv^v = C_imu^v Δv^s, v^v = C_dvl^v v^d, R^v = C_dvl^v R^d
//! C_dvl^vᵀ), before the alignment, the mechanization and the filter see them; without one they
//! are taken as they come.
//!
//! ## Filter epochs
//! The error covariance is propagated at each aiding event or tick over the actual interval
//! since the previous one (and, in a stretch without any, every `filter.max_step`), with Φ from
//! A(t) frozen at the state after the previous epoch's updates and the mean specific force over
//! the interval, Q_k by the configured discretisation of that interval, FEJ/OC modifications of
//! Φ (crate::nav::model). Every aid goes through its own χ² gate ([`crate::filters::Gate`],
//! with its lock-out guard) and, when used, the estimate is fed back into the mechanization and
//! the sensor corrections and the filter state reset to zero; between epochs the corrections of
//! Markov sensor errors decay as the filter's prediction of them does.
//!
//! ## DVL linearisation points (named layouts)
//! A DVL ping's H is not taken at one velocity for all its columns. The DVL-error columns (δK,
//! δΔ; the misalignment's) are at a held body-frame velocity, re-taken when the 30-ping running
//! mean of the pings moves by 2 cm/s: at the INS velocity their gain would correlate with the
//! ping's own noise (docs/calibration.md, "The DVL scale bias"). A per-beam ping's δV_d, δΔ,
//! δK columns are at the same held velocity, which it feeds with the INS head velocity
//! (crate::aiding::beams, "The held velocity"). The attitude columns (φ_E,
//! φ_N, φ_U) are at the INS velocity, as in the count layouts and as OC's null space assumes:
//! at the held velocity, which lags each speed change by up to its size, φ_U's column no
//! longer cancels the heading's effect on the INS velocity and the filter learns a heading the
//! DVL does not observe (docs/calibration.md, "The DVL–IMU clock offset", cause 1). The
//! exception is a ping at which the INS velocity is not tied to the DVL: when the larger σ of
//! P's horizontal velocity block before the update exceeds `RETIE_VEL_SIGMA` (0.1 m/s, the
//! bound of [`MAX_CONSTRAINED_JUMP`]) the attitude columns are at the ping's own velocity.
//! That is the first ping after an outage (after scenarios/calibration.toml's 10 minutes the
//! INS velocity is off by 8–26 m/s, σ 7–8 m/s), where a column at the INS velocity is wrong by
//! the whole error and gave the filter heading information the ping does not hold (heading
//! NEES 275 over the 10 minutes after the outage, 0.88 with the rule). The rule is on the
//! covariance, not on a count of pings, because what it asks is whether the INS velocity is
//! known to the linearisation's accuracy: the first accepted ping ties it (gain ≈ 1), and from
//! the second on σ_V is at the DVL noise again. A ping's own noise in those columns is
//! harmless for one ping (its correlation with z matters for the DVL scale averaged over
//! hours). The switch is [`attitude_linearisation_velocity`] (tests/dvl_linearisation.rs: in
//! isolation against the block's largest eigenvalue, and a water-track ping after an outage).
//! Rates for the time offset: crate::aiding::dvl, "Clock offset".
//!
//! ## Ranges
//! A beacon range is a scalar measurement (crate::aiding::range). The filters are built for
//! two-component measurements, so the range is padded to two: z = (z_ρ, 0), H = (h_ρ; 0),
//! R = diag(σ², 1). The second component carries no information (its row of H is zero), so the
//! update, the gain on the state and the NIS ν²/S are exactly those of the scalar update for
//! every non-adaptive filter (conventional, Joseph, U-D, square root: the U-D and square-root
//! filters process a diagonal R one component at a time, and the zero row gives a zero gain).
//! The χ² gate of ranges is the same [`crate::filters::Gate`] with its lock-out guard; it tests
//! that two-component NIS against χ²₂(p′) with p′ = 1 − exp(−χ²₁(p)/2), which is the one-degree-
//! of-freedom threshold χ²₁(p): the configured probability p holds for ranges too. The adaptive
//! filters (Sage–Husa, VB) adapt their noise from every aid's innovations in one estimate, fixes
//! and ranges included, as they already do for DVL pings and fixes.
//!
//! ## Headings
//! A compass, AHRS or gyrocompass heading ([`HeadingEvent`], the true heading: a magnetic one
//! plus its declination, crate::earth::magnetic) is a scalar measurement of the Euler yaw
//! (crate::aiding::heading: z = wrap(ψ̂ − ψ), H on φ_E, φ_N, φ_U), padded to two components and
//! gated with the one-degree-of-freedom threshold exactly as a range (above).
//! ## Beams
//! A ping with too few beams of bottom lock for a velocity ([`BeamsEvent`], the configured
//! `[dvl.beams]`) is a k-component measurement (crate::aiding::beams): z_i = m̂_i − m_i for the
//! k locked beams with the vertical direction removed (k − 1 components, R = σ_b² I; the
//! default) or kept with R = σ_b² I + σ_U² a aᵀ (`vertical = "inflate"`), H (k × 13). Its NIS ν = zᵀ (H P Hᵀ + R)⁻¹ z is gated against χ²_k(p)
//! (the configured probability; its own lock-out count), and an accepted ping is processed as
//! its whitened components w = L⁻¹ z, G = L⁻¹ H (R = L Lᵀ, Cholesky), which have unit,
//! uncorrelated noise: in pairs through the filters' two-component update (a last single one
//! padded as a range is, "Ranges"), each pair fed back before the next is linearised again at
//! the corrected state (a sequential EKF; for a linear model the pairs' updates equal the batch
//! update). Records are [`Aid::DvlBeams`] with ν and the first two innovations (m/s); the
//! diagnostic truth linearisation ([`Linearisation`]) does not apply to beams. A water-track
//! ping with too few beams ([`Navigator::dvl_water_beams`]) is the same update at the velocity
//! through the water, with H's current columns −H\[δV_E, δV_N\] (crate::aiding::beams, "Water
//! track") and the water track's σ per beam; ν is then formed with the full covariance (the
//! current block included).
//! With the blocks `dvl_misalignment` and `time_offset` the prediction carries m̂ and δt̂ and H
//! their columns (crate::aiding::beams, "Calibration states"); the rate ā is that of the
//! whole-velocity update, over the interval since the last ping of either kind.
//!
//! ## Depth
//! The 13-state model has no vertical states: depth readings drive the second-order vertical
//! damping loop of crate::strapdown (time constant `depth_sensor.loop_time_constant`) over the
//! interval since the previous reading (capped at ten nominal intervals).

use crate::aiding::beams::{beam_innovation, water_beam_innovation, BeamClock, MAX_BEAMS};
use crate::aiding::{dvl::{body_velocity_rate, dvl_head_velocity, dvl_innovation, time_offset_h, water_innovation}, fix::fix_innovation, heading::heading_innovation, range::{range_innovation, Beacon}};
use super::config::{EarthChoice, GateOptions, NavConfig};
use super::model::{exact_discretisation, feedback, fej_transition, oc_transition, AccelStates, Corrections, FilterModel, Jacobians};
use crate::math::discretize::transition_series;
use crate::aiding::depth::DepthModel;
use crate::earth::{local::LocalFrame, EarthModel, SphericalEarth, Wgs84};
use crate::ins::error_model::{idx, system_matrix, StateVector};
use crate::filters::{make_filter_tuned, Gate, GateOutcome, KalmanFilter, RejectReason};
use crate::ins::{euler_from_dcm, specific_force_n, NavState};
use crate::math::discretize::Discretisation;
use crate::ins::strapdown::Strapdown;
use nalgebra::{DMatrix, Matrix2, Matrix3, SMatrix, SVector, Vector2, Vector3};
use super::layout::{misalignment_h, BlockModel, CalibrationEstimate, StateLayout};
use super::smoothing::{EpochStore, SmoothedEpoch, SmoothedTrack, SmoothingConfig, SmoothingStats};
use std::collections::VecDeque;

/// Times closer than this are the same instant, s.
const TIME_TOL: f64 = 1e-9;

/// The velocity a DVL ping's attitude columns (φ_E, φ_N, φ_U) are linearised at, in a named
/// layout (module docs, "DVL linearisation points"): the INS velocity `ins_vel` (through the
/// water for water track) while the INS velocity is tied to the DVL, the ping's own velocity
/// resolved in the navigation frame `ping_vel` while it is not, i.e. when the larger σ of P's
/// horizontal velocity block `p_vel` (E, N; m²/s²) before the update exceeds 0.1 m/s (the first
/// ping after an outage).
pub fn attitude_linearisation_velocity(p_vel: &Matrix2<f64>, ins_vel: &Vector3<f64>, ping_vel: &Vector3<f64>) -> Vector3<f64> {
    let (a, b, d) = (p_vel[(0, 0)], p_vel[(0, 1)], p_vel[(1, 1)]);
    let sigma_v = (0.5 * (a + d) + (0.25 * (a - d) * (a - d) + b * b).sqrt()).sqrt();
    if sigma_v <= RETIE_VEL_SIGMA {
        *ins_vel
    } else {
        *ping_vel
    }
}

/// The largest horizontal velocity correction, m/s, fed back since the last propagation for
/// which that propagation applies the FEJ or OC modification of Φ (a DVL update corrects mm/s;
/// the first pings after an outage metres a second): beyond it the plain Φ is used
/// (docs/simulation.md, "FEJ and OC after an outage").
pub const MAX_CONSTRAINED_JUMP: f64 = 0.1;
/// Aiding events waiting for the IMU to reach their time.
const QUEUE_CAP: usize = 256;
/// Named layouts with `time_offset`: a DVL ping more than this many seconds after the last one
/// takes the instantaneous body-velocity rate instead of the mean over the interval
/// (crate::aiding::dvl, "Clock offset"; docs/calibration.md, "The DVL–IMU clock offset").
const MECH_GAP: f64 = 30.0;
/// Named layouts: the horizontal INS velocity σ, m/s (the larger axis of P's velocity block
/// before the update), up to which a DVL ping's attitude H columns are evaluated at the INS
/// velocity; above it (the first pings, and after an outage, where the INS velocity is off by
/// metres a second) at the ping's own velocity. The same bound as [`MAX_CONSTRAINED_JUMP`]:
/// the velocity error beyond which a linearisation at the INS velocity gives the filter
/// heading information the pings do not hold (docs/calibration.md, "The DVL–IMU clock offset").
const RETIE_VEL_SIGMA: f64 = MAX_CONSTRAINED_JUMP;
/// Update records kept until the caller takes them (older ones are dropped and counted).
const RECORDS_CAP: usize = 4096;

/// Why an event was refused. The navigator's state is unchanged after an error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NavError {
    /// The event is earlier than one already processed.
    #[error("{what} at t = {t} s is earlier than the navigator's time {now} s: events must come in time order")]
    TimeOrder {
        /// The kind of event.
        what: &'static str,
        /// Its time, s.
        t: f64,
        /// The time it had to follow, s.
        now: f64,
    },
    /// No IMU data for longer than the configured maximum.
    #[error("IMU gap of {gap} s before the sample at t = {t} s exceeds the maximum {max} s: the strapdown cannot bridge it")]
    Gap {
        /// Time of the sample after the gap, s.
        t: f64,
        /// Length of the gap, s.
        gap: f64,
        /// The configured maximum, s.
        max: f64,
    },
    /// A value is NaN or infinite.
    #[error("{what} at t = {t} s: `{field}` is not finite")]
    NonFinite {
        /// The kind of event.
        what: &'static str,
        /// Its time, s (NaN if the time itself is not finite).
        t: f64,
        /// The offending field.
        field: &'static str,
    },
    /// A value that must be positive is not.
    #[error("{what} at t = {t} s: `{field}` must be positive, got {value}")]
    NotPositive {
        /// The kind of event.
        what: &'static str,
        /// Its time, s.
        t: f64,
        /// The offending field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A value is outside its physical range.
    #[error("{what} at t = {t} s: `{field}` = {value} is out of range ({range})")]
    OutOfRange {
        /// The kind of event.
        what: &'static str,
        /// Its time, s.
        t: f64,
        /// The offending field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        range: &'static str,
    },
    /// A value that must not be negative is.
    #[error("{what} at t = {t} s: `{field}` must not be negative, got {value}")]
    Negative {
        /// The kind of event.
        what: &'static str,
        /// Its time, s.
        t: f64,
        /// The offending field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A covariance is not symmetric positive definite.
    #[error("{what} at t = {t} s: the covariance is not symmetric positive definite")]
    Covariance {
        /// The kind of event.
        what: &'static str,
        /// Its time, s.
        t: f64,
    },
    /// Too many measurements are waiting for the IMU to reach their time.
    #[error("{what} at t = {t} s: {QUEUE_CAP} measurements already wait for IMU data to reach their time (the IMU stream is behind)")]
    QueueFull {
        /// The kind of event.
        what: &'static str,
        /// Its time, s.
        t: f64,
    },
    /// The stationary alignment could not be made.
    #[error("alignment: {0}")]
    Alignment(String),
    /// The configuration is invalid.
    #[error("configuration: {0}")]
    Config(String),
}

/// One IMU sample: the increments over the interval ending at `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuEvent {
    /// End of the sample's interval, s.
    pub t: f64,
    /// The sample's own interval, s.
    pub dt: f64,
    /// Angle increment Δθ, body frame (right, forward, up), rad.
    pub dtheta: Vector3<f64>,
    /// Velocity increment Δv (specific force integrated), body frame, m/s.
    pub dv: Vector3<f64>,
}

impl ImuEvent {
    /// A sample from mean angular rate (rad/s) and specific force (m/s²) over `dt`.
    pub fn from_rates(t: f64, dt: f64, rate: &Vector3<f64>, force: &Vector3<f64>) -> ImuEvent {
        ImuEvent { t, dt, dtheta: rate * dt, dv: force * dt }
    }
}

/// A DVL bottom-track velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DvlEvent {
    /// Time of the measurement, s.
    pub t: f64,
    /// Velocity over the bottom in the body frame (right, forward, up), m/s; None: no bottom
    /// lock (the filter coasts; the epoch's covariance is propagated).
    pub velocity: Option<Vector3<f64>>,
    /// Its covariance in the body frame, (m/s)²; None: the configured `dvl.noise_sigma`.
    pub covariance: Option<Matrix3<f64>>,
}

/// A DVL ping with too few beams of bottom lock for a velocity: the beams' own velocities
/// (crate::aiding::beams: along each beam's pointing direction, RDI's sign), for a
/// configuration with `[dvl.beams]`. With the vertical eliminated (the default) a single beam
/// carries no information: such a ping is recorded rejected (singular).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamsEvent {
    /// Time of the measurement, s.
    pub t: f64,
    /// Beam i's velocity, m/s (None: no lock on that beam), beam 1 first.
    pub beams: [Option<f64>; MAX_BEAMS],
}

/// A depth reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthEvent {
    /// Time, s.
    pub t: f64,
    /// Depth, positive down, m.
    pub depth: f64,
    /// Its 1σ, m.
    pub sigma: f64,
}

/// A position fix of an antenna or transponder (USBL, surfacing GPS).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixEvent {
    /// Time the fix describes, s.
    pub t: f64,
    /// Latitude, rad.
    pub lat: f64,
    /// Longitude, rad.
    pub lon: f64,
    /// Covariance of (north, east), m².
    pub covariance: Matrix2<f64>,
    /// The antenna's position in the body frame (right, forward, up), m.
    pub lever_arm: Vector3<f64>,
}

/// A range from the vehicle's transducer to an acoustic beacon at a known position
/// (one-way travel time × sound speed; crate::aiding::range).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeEvent {
    /// Time the range describes (the ping's time of arrival at the vehicle), s.
    pub t: f64,
    /// The beacon's surveyed position.
    pub beacon: Beacon,
    /// The slant range, m.
    pub range: f64,
    /// Its 1σ, m.
    pub sigma: f64,
    /// The transducer's position in the body frame (right, forward, up), m.
    pub lever_arm: Vector3<f64>,
}

/// A heading measurement (magnetic compass, AHRS, gyrocompass; crate::aiding::heading).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingEvent {
    /// Time of the measurement, s.
    pub t: f64,
    /// The true heading (clockwise from north; a magnetic heading plus the declination), rad.
    pub heading: f64,
    /// Its 1σ, rad.
    pub sigma: f64,
}

/// An event for [`Navigator::push`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// An IMU sample.
    Imu(ImuEvent),
    /// A DVL ping.
    Dvl(DvlEvent),
    /// A depth reading.
    Depth(DepthEvent),
    /// A position fix.
    Fix(FixEvent),
    /// A range to a beacon.
    Range(RangeEvent),
    /// A heading.
    Heading(HeadingEvent),
    /// A filter epoch without a measurement at this time, s.
    Tick(f64),
    /// A DVL ping used beam by beam.
    Beams(BeamsEvent),
    /// A water-track DVL ping: the velocity through the water ([`Navigator::dvl_water`]).
    DvlWater(DvlEvent),
    /// A water-track DVL ping used beam by beam ([`Navigator::dvl_water_beams`]).
    WaterBeams(BeamsEvent),
}

/// How the navigation starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// The full state is known at time `t`.
    Given {
        /// Start time, s: the first IMU sample's interval begins here.
        t: f64,
        /// Position, velocity, attitude.
        nav: NavState,
    },
    /// Levelling over the IMU samples of the first `window` seconds with the heading given
    /// (crate::ins::alignment, "Levelling"): the tilt from the accelerometers, the vehicle at
    /// rest or moving steadily with `velocity` (body frame: right, forward, up, m/s); the
    /// window is judged for stationarity (unaccelerated, not turning) against the declared
    /// IMU noise. Navigation starts at the end of the window, the horizontal position moved on
    /// by the velocity over it (the depth is kept).
    Level {
        /// Latitude at the window's start, rad.
        lat: f64,
        /// Longitude at the window's start, rad.
        lon: f64,
        /// Depth, positive down, m.
        depth: f64,
        /// Length of the window, s.
        window: f64,
        /// Heading (clockwise from North), rad.
        heading: f64,
        /// Velocity in the body frame (right, forward, up) during the window, m/s.
        velocity: Vector3<f64>,
    },
    /// Coarse alignment (levelling and gyrocompassing, crate::ins::alignment) over the
    /// IMU samples of the first `window` seconds, the vehicle at rest at the given position;
    /// the window is judged for stationarity against the declared IMU noise, and refused
    /// when the declared gyro cannot gyrocompass (then use [`Start::Level`]). Navigation
    /// starts at the end of the window.
    Align {
        /// Latitude, rad.
        lat: f64,
        /// Longitude, rad.
        lon: f64,
        /// Depth, positive down, m.
        depth: f64,
        /// Length of the stationary window, s.
        window: f64,
    },
    /// In-motion DVL-aided alignment (crate::ins::oba) over the IMU samples and DVL pings of
    /// the first `window` seconds, the vehicle under way (any heading; turns and speed changes
    /// allowed), starting at the given position. The heading comes from the Earth rate, so the
    /// declared gyro must be good enough: the start is refused when the predicted heading σ
    /// exceeds crate::ins::oba::MAX_IN_MOTION_HEADING_SIGMA (then give the heading). Navigation
    /// starts at the end of the window with the alignment's attitude, the last ping's velocity,
    /// the position dead-reckoned over the window, and P₀'s heading and tilt σ from the
    /// alignment ([`Navigator::in_motion_alignment`]).
    InMotion {
        /// Latitude at the window's start, rad.
        lat: f64,
        /// Longitude at the window's start, rad.
        lon: f64,
        /// Depth at the window's start, positive down, m.
        depth: f64,
        /// Length of the window, s.
        window: f64,
    },
}

/// Which aid an update record is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Aid {
    /// DVL bottom track.
    Dvl,
    /// Depth sensor.
    Depth,
    /// Position fix.
    Fix,
    /// Range to a beacon.
    Range,
    /// Heading (compass, AHRS).
    Heading,
    /// A tick (no measurement).
    Tick,
    /// A DVL ping used beam by beam (too few beams for a velocity).
    DvlBeams,
}

/// What happened to one aiding event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum UpdateStatus {
    /// Used by the filter (or, for depth, by the damping loop).
    Updated,
    /// Used although its NIS exceeded the gate, after the lock-out guard's maximum run of
    /// rejections.
    Forced,
    /// Not used, with the gate's reason.
    Rejected(RejectReason),
    /// The DVL had no bottom lock; the covariance was propagated.
    NoBottomLock,
    /// The filter's update failed (numerically); not used.
    Failed,
    /// Not used: a free-inertial (diagnostic) run, or during the alignment window.
    Unused,
    /// A tick: the covariance was propagated.
    Propagated,
}

impl UpdateStatus {
    /// Short name for outputs.
    pub fn name(self) -> &'static str {
        match self {
            UpdateStatus::Updated => "updated",
            UpdateStatus::Forced => "forced",
            UpdateStatus::Rejected(RejectReason::Chi2) => "rejected",
            UpdateStatus::Rejected(RejectReason::NonFinite) => "rejected-non-finite",
            UpdateStatus::Rejected(RejectReason::Singular) => "rejected-singular",
            UpdateStatus::Rejected(RejectReason::FilterError) | UpdateStatus::Failed => "failed",
            UpdateStatus::NoBottomLock => "no-bottom-lock",
            UpdateStatus::Unused => "unused",
            UpdateStatus::Propagated => "propagated",
        }
    }
}

/// The outcome of one aiding event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateRecord {
    /// The aid.
    pub aid: Aid,
    /// The measurement's time, s.
    pub t: f64,
    /// The time of the state it was applied to, s.
    pub t_state: f64,
    /// t_state − t, s (0 to rounding when applied at its own time).
    pub lag: f64,
    /// What happened.
    pub status: UpdateStatus,
    /// Normalised innovation squared (NaN where none was formed).
    pub nis: f64,
    /// The innovation: DVL (east, north) m/s; fix (north, east) m; range (computed − measured
    /// range, NaN) m; depth (computed − measured depth, NaN) m; NaN where none was formed.
    pub innovation: [f64; 2],
    /// The diagonal of the innovation covariance S = H P⁻ Hᵀ + R the innovation was judged
    /// against, in the innovation's axes and units squared (NaN where no innovation was
    /// formed, and for an axis the aid does not have).
    pub innovation_variance: [f64; 2],
    /// The diagonal of the measurement noise R of that update (same axes; NaN likewise).
    /// S − R is the prior's share; crate::analysis::noise_check compares what the
    /// innovations show with R.
    pub noise_variance: [f64; 2],
}

/// Counts of aiding events by aid and outcome.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct AidCounts {
    /// IMU samples mechanized.
    pub imu_samples: u64,
    /// IMU samples whose interval differed from their own `dt` (rates held over it).
    pub imu_resampled: u64,
    /// IMU samples consumed by the alignment.
    pub imu_alignment: u64,
    /// DVL pings consumed by the in-motion alignment ([`Start::InMotion`]).
    pub dvl_alignment: u64,
    /// DVL pings used.
    pub dvl_updated: u64,
    /// DVL pings forced in by the lock-out guard.
    pub dvl_forced: u64,
    /// DVL pings rejected by the χ² gate.
    pub dvl_rejected: u64,
    /// DVL pings rejected for another reason (non-finite, singular, failed update).
    pub dvl_failed: u64,
    /// DVL pings without bottom lock.
    pub dvl_no_lock: u64,
    /// DVL pings not used (free-inertial run, alignment).
    pub dvl_unused: u64,
    /// Of the DVL pings used (updated or forced), the water-track ones.
    pub dvl_water_updated: u64,
    /// Depth readings used.
    pub depth_updated: u64,
    /// Depth readings not used (alignment).
    pub depth_unused: u64,
    /// Fixes used.
    pub fix_updated: u64,
    /// Fixes forced in.
    pub fix_forced: u64,
    /// Fixes rejected by the gate.
    pub fix_rejected: u64,
    /// Fixes rejected for another reason.
    pub fix_failed: u64,
    /// Fixes not used.
    pub fix_unused: u64,
    /// Beacon ranges used.
    pub range_updated: u64,
    /// Beacon ranges forced in.
    pub range_forced: u64,
    /// Beacon ranges rejected by the gate.
    pub range_rejected: u64,
    /// Beacon ranges rejected for another reason (no line of sight, non-finite, failed update).
    pub range_failed: u64,
    /// Beacon ranges not used.
    pub range_unused: u64,
    /// Headings used.
    pub heading_updated: u64,
    /// Headings forced in.
    pub heading_forced: u64,
    /// Headings rejected by the gate.
    pub heading_rejected: u64,
    /// Headings rejected for another reason (undefined yaw, failed update).
    pub heading_failed: u64,
    /// Headings not used.
    pub heading_unused: u64,
    /// Pings with too few beams used beam by beam.
    pub dvl_beam_updated: u64,
    /// Such pings forced in by the lock-out guard.
    pub dvl_beam_forced: u64,
    /// Such pings rejected by the χ² gate.
    pub dvl_beam_rejected: u64,
    /// Such pings rejected for another reason (singular, failed update).
    pub dvl_beam_failed: u64,
    /// Such pings not used (free-inertial run, alignment).
    pub dvl_beam_unused: u64,
    /// Of the per-beam pings used (updated or forced), the water-track ones
    /// ([`Navigator::dvl_water_beams`]).
    pub dvl_water_beam_updated: u64,
    /// Of the DVL pings not used, the water-track ones inside the in-motion alignment's window
    /// ([`Start::InMotion`]): the alignment integrates the velocity over ground, which a
    /// water-track ping does not give (the current is not estimated yet).
    pub dvl_water_alignment_unused: u64,
    /// Ticks.
    pub ticks: u64,
    /// Update records dropped because the caller did not take them.
    pub records_dropped: u64,
}

/// Estimated sensor errors (output − true).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SensorErrors {
    /// Gyro drift, body axes, rad/s (with `gyro_bias_constant`: the constant and the Markov
    /// part together).
    pub gyro_drift: [f64; 3],
    /// Accelerometer bias, body axes, m/s² (16-state filter only; both parts with
    /// `accel_bias_constant`).
    pub accel_bias: Option<[f64; 3]>,
    /// DVL velocity offset, m/s.
    pub dvl_offset: f64,
    /// DVL drift angle, rad.
    pub drift_angle: f64,
    /// DVL scale factor error.
    pub scale_factor: f64,
}

/// The navigation solution at the mechanization's time.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Time, s.
    pub t: f64,
    /// Position, velocity (ENU) and attitude C_b^n.
    pub nav: NavState,
    /// Heading (clockwise from north), pitch, roll, rad.
    pub heading: f64,
    /// Pitch, rad.
    pub pitch: f64,
    /// Roll, rad.
    pub roll: f64,
    /// 1σ north and east position error, m.
    pub sigma_north: f64,
    /// 1σ east position error, m.
    pub sigma_east: f64,
    /// 1σ east and north velocity error, m/s.
    pub sigma_velocity: [f64; 2],
    /// 1σ tilt about east and north, rad.
    pub sigma_tilt: [f64; 2],
    /// 1σ heading error, rad.
    pub sigma_heading: f64,
    /// The error-state covariance, in the order of [`Solution::state_names`].
    pub covariance: DMatrix<f64>,
    /// Names (with units) of the error states.
    pub state_names: Vec<&'static str>,
    /// Estimated sensor errors.
    pub sensors: SensorErrors,
}

/// An `N`-state diagonal (P₀ with `p0`, else Q_c or Q_k): the 13 of `d13`, `accel` on the
/// accelerometer-bias states, the calibration blocks' and the padding's (crate::nav::layout).
fn embed_diag<const N: usize>(b: &BlockModel, d13: &StateVector, accel: f64, p0: bool) -> SVector<f64, N> {
    let mut d = SVector::<f64, N>::zeros();
    d.fixed_rows_mut::<13>(0).copy_from(d13);
    if p0 {
        b.p0(&mut d);
    } else {
        b.q(&mut d);
    }
    if let Some(a) = b.layout.accel_bias {
        for k in 0..3 {
            d[a + k] = accel;
        }
    }
    d
}

/// A diagnostic linearisation supplied from outside (the simulation's truth): A at `nav` with
/// specific force `force`, H at velocity `vel_h`, and no FEJ/OC modification.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linearisation {
    /// State A is evaluated at.
    pub nav: NavState,
    /// Specific force (navigation frame) A is evaluated with.
    pub force: Vector3<f64>,
    /// Velocity H is evaluated at.
    pub vel_h: Vector3<f64>,
}

#[derive(Debug, Clone, Copy)]
struct Seg {
    dth: Vector3<f64>,
    dv: Vector3<f64>,
    /// Length of the interval, s.
    t: f64,
    /// Its end, s.
    end: f64,
}

impl Seg {
    /// Split at fraction `a` of the interval (rates constant over it).
    fn split(&self, a: f64) -> (Seg, Seg) {
        let first = Seg { dth: self.dth * a, dv: self.dv * a, t: self.t * a, end: self.end - self.t * (1.0 - a) };
        let rest = Seg { dth: self.dth - first.dth, dv: self.dv - first.dv, t: self.t - first.t, end: self.end };
        (first, rest)
    }
}

#[derive(Debug, Clone, Copy)]
enum Pending {
    Dvl(DvlEvent),
    Depth(DepthEvent),
    Fix(FixEvent),
    Range(RangeEvent),
    Heading(HeadingEvent),
    Tick(f64),
    Beams(BeamsEvent),
    /// A water-track ping (crate::aiding::dvl, "Water track").
    Water(DvlEvent),
    /// A water-track ping used beam by beam (crate::aiding::beams, "Water track").
    WaterBeams(BeamsEvent),
}

impl Pending {
    fn t(&self) -> f64 {
        match self {
            Pending::Dvl(e) => e.t,
            Pending::Depth(e) => e.t,
            Pending::Fix(e) => e.t,
            Pending::Range(e) => e.t,
            Pending::Heading(e) => e.t,
            Pending::Tick(t) => *t,
            Pending::Beams(e) => e.t,
            Pending::Water(e) => e.t,
            Pending::WaterBeams(e) => e.t,
        }
    }
    fn what(&self) -> &'static str {
        match self {
            Pending::Dvl(_) => "DVL ping",
            Pending::Depth(_) => "depth reading",
            Pending::Fix(_) => "position fix",
            Pending::Range(_) => "beacon range",
            Pending::Heading(_) => "heading",
            Pending::Tick(_) => "tick",
            Pending::Beams(_) => "DVL beams",
            Pending::Water(_) => "DVL water-track ping",
            Pending::WaterBeams(_) => "DVL water-track beams",
        }
    }
}

/// The gate of an aid with `dof` (1 or 2) components, tested on the two-component padded
/// measurement (module docs, "Ranges").
fn make_gate(g: &GateOptions, dof: usize) -> Result<Option<Gate>, NavError> {
    match g.probability {
        None => Ok(None),
        Some(p) => {
            // χ²₂(p′) = −2 ln(1 − p′) = χ²₁(p).
            let p = if dof == 1 { -(-0.5 * crate::filters::chi2_quantile(p, 1)).exp_m1() } else { p };
            let gate = Gate::new(p, 2).map_err(|e| NavError::Config(e.to_string()))?;
            Ok(Some(match g.max_rejections {
                Some(n) => gate.with_max_consecutive(n),
                None => gate,
            }))
        }
    }
}

/// The per-beam update's geometry and gate (module docs, "Beams").
#[derive(Debug, Clone)]
struct BeamCore {
    /// Beam pointing directions in the vehicle frame.
    dirs: Vec<Vector3<f64>>,
    sigma: f64,
    vertical: crate::aiding::beams::Vertical,
    /// Acceptance probability of the χ²_k test (None: no gate).
    probability: Option<f64>,
    max_rejections: Option<u32>,
    rejected_in_a_row: u32,
}

/// The engine for one Earth model and state size.
struct Core<E: EarthModel + Copy, const N: usize> {
    earth: E,
    discretisation: Discretisation,
    jacobians: Jacobians,
    max_step: f64,
    depth_model: DepthModel,
    max_imu_gap: f64,
    max_lag: f64,
    free_inertial: bool,
    fm: FilterModel,
    ext: AccelStates,
    /// The blocks of the state vector (crate::nav::layout) and their model.
    blocks: BlockModel,
    /// ω_ib^b at the linearisation point (the scale-factor blocks' A).
    lin_w: Vector3<f64>,
    /// The velocity the last DVL ping's attitude columns were taken at (named layouts;
    /// [`Navigator::attitude_linearisation`]).
    att_lin: Option<Vector3<f64>>,
    /// The DVL misalignment's H columns of the update being formed.
    h_mis: Option<SMatrix<f64, 2, 3>>,
    /// The update being formed is a water-track ping's: the current columns are −I.
    h_cur: bool,
    /// The estimated ocean current ĉ (east, north), m/s (crate::nav::layout, "Ocean current").
    current: Vector2<f64>,
    /// The estimated DVL–IMU clock offset δt̂, s (crate::aiding::dvl, "Clock offset").
    time_offset: f64,
    /// The time-offset H column of the update being formed.
    h_tau: Option<Vector2<f64>>,
    /// The last whole-velocity DVL ping's time-offset linearisation: ā (body, m/s²), H_δτ
    /// (E, N) and the δt̂ its prediction carried ([`Navigator::time_offset_linearisation`]).
    tau_lin: Option<(Vector3<f64>, Vector2<f64>, f64)>,
    /// A whole-velocity ping held while δt̂ < 0 (a DVL stamping early): re-timed to t − δt̂
    /// and applied when the IMU reaches that time, with the δt̂ it was re-timed by
    /// (crate::aiding::dvl, "Clock offset").
    deferred: Option<(Pending, f64)>,
    /// The re-timing shift of the deferred ping being applied, s (0 for any other).
    deferred_shift: Option<f64>,
    /// The corrected body specific force of the last mechanized samples, m/s² (the
    /// time-offset block's body-frame acceleration).
    last_force: Vector3<f64>,
    /// σ of a water-track ping's velocity noise, m/s (`[dvl.water_track]`).
    water_noise: Option<f64>,
    /// Named layouts: the held body-frame DVL velocity at which H's DVL-error columns are
    /// evaluated, and its 30 s running mean (docs/calibration.md, "The DVL scale bias"), of
    /// whole-velocity and per-beam pings alike (`held_dvl_velocity`).
    /// The flag is the track mode (water) they were taken in: a switch between bottom and
    /// water track starts them again (the water-relative velocity differs by the current).
    dvl_lin: Option<(Vector3<f64>, Vector3<f64>, bool)>,
    /// Named layouts: the INS's head velocity in body axes (C_n^b V + ω_eb^b × l) at the last
    /// DVL ping, moved by every feedback jump since, and that ping's time: the velocity the
    /// mechanization alone carried from there (module docs of crate::aiding::dvl, "Clock
    /// offset"; docs/calibration.md, "The DVL–IMU clock offset").
    dvl_mech: Option<(Vector3<f64>, f64)>,
    qc_n: SVector<f64, N>,
    sd: Strapdown<E>,
    filter: Box<dyn KalmanFilter<f64, N, 2>>,
    gate_dvl: Option<Gate>,
    gate_fix: Option<Gate>,
    gate_range: Option<Gate>,
    gate_heading: Option<Gate>,
    beams: Option<BeamCore>,
    corr: Corrections,
    lever: Vector3<f64>,
    k1: f64,
    k2: f64,
    /// Time of the mechanized state.
    t_mech: f64,
    /// A received sample waiting for its pair (not yet mechanized).
    half: Option<Seg>,
    /// End of the last IMU sample received.
    t_imu: f64,
    last_rate: Vector3<f64>,
    /// Time of the covariance.
    t_filter: f64,
    /// The step of the epoch propagated last, until the state moves on (then its
    /// linearisation point is taken and the Markov corrections decay).
    open_step: Option<f64>,
    lin_nav: NavState,
    lin_f: Vector3<f64>,
    /// The predicted state at the last propagation (where the last H was evaluated).
    nav_lin: NavState,
    jump_vel: Vector2<f64>,
    jump_lat: f64,
    jump_lon: f64,
    origin: (f64, f64),
    last_depth_t: Option<f64>,
    last_aid_t: f64,
    queue: VecDeque<Pending>,
    records: VecDeque<UpdateRecord>,
    /// diag S and diag R of the last update, for the record that follows it.
    last_sr: Option<([f64; 2], [f64; 2])>,
    counts: AidCounts,
    oracle: Option<Linearisation>,
    /// The epoch store of the smoother, when smoothing is on (super::smoothing).
    smoother: Option<EpochStore<N>>,
}

impl<E: EarthModel + Copy, const N: usize> Core<E, N> {
    fn new(earth: E, cfg: &NavConfig, layout: StateLayout, t0: f64, nav0: &NavState, first_rate: Vector3<f64>) -> Result<Self, NavError> {
        let mut fm = FilterModel::from_models(&cfg.imu, &cfg.dvl, &cfg.initial, &earth, cfg.p0_latitude.unwrap_or(nav0.lat));
        for i in 0..3 {
            if layout.pinned(i) {
                fm.pin_dvl(i);
            }
        }
        if layout.gyro_bias_constant.is_some() {
            // The constant part is its own block (crate::nav::layout, "Two-state IMU bias").
            fm.gyro_markov_only(&cfg.imu);
        }
        let ext = if layout.accel_bias_constant.is_some() { AccelStates::markov_part(&cfg.imu, cfg.dvl.interval) } else { AccelStates::new(&cfg.imu, cfg.dvl.interval) };
        let blocks = BlockModel::new(layout, &cfg.imu, cfg.filter.misalignment_sigma).with_current(cfg.filter.current).with_time_offset(cfg.filter.time_offset_sigma);
        let p0 = SMatrix::from_diagonal(&embed_diag::<N>(&blocks, &fm.p0, ext.p0, true));
        let f = &cfg.filter;
        let filter = make_filter_tuned::<f64, N, 2>(f.kind, SVector::zeros(), p0, &f.tuning);
        let tc = cfg.depth.loop_time_constant;
        let sd = Strapdown::new(earth, nav0, 0.0);
        // The state as the mechanization holds it (its attitude through the quaternion).
        let nav_sd = sd.nav_state();
        Ok(Core {
            earth,
            discretisation: f.discretisation,
            jacobians: f.jacobians,
            max_step: f.max_step,
            depth_model: cfg.depth,
            max_imu_gap: cfg.max_imu_gap,
            max_lag: cfg.max_lag,
            free_inertial: cfg.free_inertial,
            qc_n: {
                let mut q = embed_diag(&blocks, &fm.qc, ext.qc, false);
                blocks.current_q(&mut q, None);
                q
            },
            fm,
            ext,
            blocks,
            lin_w: first_rate,
            att_lin: None,
            h_mis: None,
            h_cur: false,
            current: Vector2::zeros(),
            time_offset: 0.0,
            h_tau: None,
            tau_lin: None,
            deferred: None,
            deferred_shift: None,
            last_force: Vector3::new(0.0, 0.0, earth.gravity(nav0.lat, nav0.h)),
            water_noise: cfg.water_track.map(|w| w.noise_sigma),
            dvl_lin: None,
            dvl_mech: None,
            sd,
            filter,
            gate_dvl: make_gate(&f.gate, 2)?,
            gate_fix: make_gate(&f.gate, 2)?,
            gate_range: make_gate(&f.gate, 1)?,
            gate_heading: make_gate(&f.gate, 1)?,
            beams: cfg.beams.as_ref().map(|b| BeamCore {
                dirs: b.directions_d().iter().map(|u| cfg.mounting.dvl.map(|c| c * u).unwrap_or(*u)).collect(),
                sigma: b.sigma,
                vertical: b.vertical_treatment(b.vertical_sigma_for(&cfg.depth, &cfg.imu)),
                probability: f.gate.probability,
                max_rejections: f.gate.max_rejections,
                rejected_in_a_row: 0,
            }),
            corr: Corrections::default(),
            lever: Vector3::from(cfg.dvl.lever_arm),
            k1: 2.0 / tc,
            k2: 1.0 / (tc * tc),
            t_mech: t0,
            half: None,
            t_imu: t0,
            last_rate: first_rate,
            t_filter: t0,
            open_step: None,
            lin_nav: nav_sd,
            lin_f: Vector3::new(0.0, 0.0, earth.gravity(nav0.lat, nav0.h)),
            nav_lin: nav_sd,
            jump_vel: Vector2::zeros(),
            jump_lat: 0.0,
            jump_lon: 0.0,
            origin: (nav0.lat, nav0.lon),
            last_depth_t: None,
            last_aid_t: t0,
            queue: VecDeque::new(),
            records: VecDeque::new(),
            last_sr: None,
            counts: AidCounts::default(),
            oracle: None,
            smoother: None,
        })
    }

    // ---- IMU ----

    #[inline(always)]
    fn imu(&mut self, e: &ImuEvent) -> Result<(), NavError> {
        if e.t <= self.t_imu + TIME_TOL * 1e-3 {
            return Err(NavError::TimeOrder { what: "IMU sample", t: e.t, now: self.t_imu });
        }
        let span = e.t - self.t_imu;
        if span > self.max_imu_gap {
            return Err(NavError::Gap { t: e.t, gap: span, max: self.max_imu_gap });
        }
        let seg = if (span - e.dt).abs() <= 1e-6 * e.dt {
            Seg { dth: e.dtheta, dv: e.dv, t: e.dt, end: e.t }
        } else {
            self.counts.imu_resampled += 1;
            let s = span / e.dt;
            Seg { dth: e.dtheta * s, dv: e.dv * s, t: span, end: e.t }
        };
        self.counts.imu_samples += 1;
        self.t_imu = e.t;
        if self.queue.is_empty() && self.deferred.is_none() {
            // The usual case: no measurement waits for this sample.
            self.feed(seg);
            if self.half.is_none() && self.t_mech - self.t_filter > self.max_step + TIME_TOL {
                let t = self.t_mech;
                self.propagate_to(t);
            }
            return Ok(());
        }
        // The part of the sample not yet fed (None once a measurement at its end consumed it:
        // every further measurement of that same time is due as well).
        let end = seg.end;
        let mut left = Some(seg);
        loop {
            // The earlier of the queue's front and a deferred ping (module docs of
            // crate::aiding::dvl, "Clock offset": a DVL stamping early).
            let tq = self.queue.front().map(Pending::t);
            let td = self.deferred.as_ref().map(|(p, _)| p.t());
            let (tm, from_deferred) = match (tq, td) {
                (Some(a), Some(b)) if b < a => (b, true),
                (Some(a), _) => (a, false),
                (None, Some(b)) => (b, true),
                (None, None) => break,
            };
            if tm > end + TIME_TOL {
                break;
            }
            if let Some(seg) = left {
                let start = seg.end - seg.t;
                if tm >= seg.end - TIME_TOL {
                    self.feed(seg);
                    left = None;
                } else if tm > start + TIME_TOL {
                    let (first, rest) = seg.split(((tm - start) / seg.t).clamp(0.0, 1.0));
                    self.feed(first);
                    left = Some(rest);
                }
            }
            self.flush_half();
            let p = if from_deferred {
                let (p, shift) = self.deferred.take().expect("deferred exists");
                self.deferred_shift = Some(shift);
                p
            } else {
                self.queue.pop_front().expect("front exists")
            };
            self.apply(p);
            self.deferred_shift = None;
        }
        if let Some(seg) = left {
            self.feed(seg);
        }
        // A long stretch without aiding: propagate the covariance on the way.
        if self.half.is_none() && self.t_mech - self.t_filter > self.max_step + TIME_TOL && self.queue.is_empty() && self.deferred.is_none() {
            let t = self.t_mech;
            self.propagate_to(t);
        }
        Ok(())
    }

    /// Take a sample: pair it with a waiting one, or keep it waiting.
    #[inline]
    fn feed(&mut self, s: Seg) {
        match self.half.take() {
            Some(h) => self.mechanize(&h, Some(&s)),
            None => self.half = Some(s),
        }
    }

    /// Mechanize a waiting sample alone (a measurement follows it).
    fn flush_half(&mut self) {
        if let Some(h) = self.half.take() {
            self.mechanize(&h, None);
        }
    }

    #[inline]
    fn mechanize(&mut self, a: &Seg, b: Option<&Seg>) {
        self.close_epoch();
        let c = &self.corr;
        let scaled = self.blocks.layout.has_imu_scale();
        // The fed-back scale factors (crate::nav::layout): ω = (ω̃ − ε̂) / (1 + ŝ_g).
        let unscale = |x: Vector3<f64>, s: &Vector3<f64>| if scaled { x.component_div(&s.add_scalar(1.0)) } else { x };
        let l = &self.blocks.layout;
        let (gyro, accel) = (c.gyro_total(l.gyro_bias_constant.is_some()), c.accel_total(l.accel_bias_constant.is_some()));
        let dth1 = unscale(a.dth - gyro * a.t, &c.gyro_scale);
        let dv1 = unscale(a.dv - accel * a.t, &c.accel_scale);
        match b {
            Some(b) => {
                let dth2 = unscale(b.dth - gyro * b.t, &c.gyro_scale);
                let dv2 = unscale(b.dv - accel * b.t, &c.accel_scale);
                self.sd.update_interval(&dth1, &dv1, &dth2, &dv2, a.t + b.t);
                self.last_force = (dv1 + dv2) / (a.t + b.t);
                // ω_ib^b at the end of the pair, extrapolated from the two sample means (each
                // the rate at its sample's midpoint), for the lever-arm term.
                self.last_rate = if a.t == b.t { (1.5 * dth2 - 0.5 * dth1) / a.t } else { dth2 / b.t + (dth2 / b.t - dth1 / a.t) * (0.5 * b.t / (0.5 * (a.t + b.t))) };
                self.t_mech = b.end;
            }
            None => {
                self.sd.update_interval(&dth1, &dv1, &Vector3::zeros(), &Vector3::zeros(), a.t);
                self.last_force = dv1 / a.t;
                self.last_rate = dth1 / a.t;
                self.t_mech = a.end;
            }
        }
    }

    /// The state moves on from the last epoch: take its linearisation point and let the
    /// Markov corrections decay over its step.
    fn close_epoch(&mut self) {
        if let Some(step) = self.open_step.take() {
            let decay = |tau: f64| (-step / tau).exp();
            self.corr.gyro *= decay(self.fm.tau.gyro[0]);
            self.corr.dvl_offset *= decay(self.fm.tau.dvl_offset);
            self.corr.drift_angle *= decay(self.fm.tau.drift_angle);
            self.corr.accel *= decay(self.ext.tau);
            if let Some(m) = self.blocks.current {
                self.current *= m.phi(step);
            }
            self.lin_f = self.sd.take_specific_force().unwrap_or(self.lin_f);
            self.lin_nav = self.sd.nav_state();
            self.lin_w = self.last_rate;
        }
    }

    // ---- filter epochs ----

    /// Φ and Q_k over `step` of A at `nav` with specific force `f`, by the configured
    /// discretisation (no FEJ/OC modification).
    fn discretise(&self, nav: &NavState, f: &Vector3<f64>, step: f64) -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
        let a = system_matrix(&self.earth, nav, f, &self.fm.tau);
        let mut a_n = self.ext.embed_a::<N>(&a, &nav.c_bn);
        let l = &self.blocks.layout;
        if N == 16 && l.accel_bias != Some(13) {
            // A named 16-state layout whose states 13–15 are not the accelerometer biases.
            for j in 0..3 {
                a_n[(idx::VE, 13 + j)] = 0.0;
                a_n[(idx::VN, 13 + j)] = 0.0;
                a_n[(13 + j, 13 + j)] = 0.0;
            }
        }
        if let Some(ab) = l.accel_bias.filter(|&ab| ab != 13 || N != 16) {
            // The accelerometer biases elsewhere than 13–15 (embed_a placed them there for N = 16).
            for j in 0..3 {
                a_n[(idx::VE, ab + j)] = nav.c_bn[(0, j)];
                a_n[(idx::VN, ab + j)] = nav.c_bn[(1, j)];
                a_n[(ab + j, ab + j)] = -1.0 / self.ext.tau;
            }
        }
        if l.has_imu_scale() {
            self.blocks.embed_a(&mut a_n, &nav.c_bn, &self.lin_w, &(nav.c_bn.transpose() * f));
        }
        self.blocks.embed_current_a(&mut a_n);
        self.blocks.embed_bias_constant_a(&mut a_n, &nav.c_bn);
        match self.discretisation {
            Discretisation::Seed => {
                let mut qk = embed_diag::<N>(&self.blocks, &self.fm.qk_for(step), self.ext.qk_for(step), false);
                self.blocks.current_q(&mut qk, Some(step));
                (transition_series(&a_n, step).phi, SMatrix::from_diagonal(&qk))
            }
            Discretisation::VanLoan => exact_discretisation(&a_n, &self.qc_n, step),
        }
    }

    /// Propagate the covariance to `t` (the state is there).
    fn propagate_to(&mut self, t: f64) {
        let step = t - self.t_filter;
        if step <= TIME_TOL {
            return;
        }
        self.close_epoch();
        let (lin_nav, lin_f, oracle) = match self.oracle {
            Some(o) => (o.nav, o.force, true),
            None => (self.lin_nav, self.lin_f, false),
        };
        let (mut phi, q) = self.discretise(&lin_nav, &lin_f, step);
        // A correction far beyond one update's (the first pings after an outage move the
        // velocity by metres a second) leaves FEJ's and OC's first-order argument: their φ_U
        // column terms would then be of the size of the jump and give the filter heading
        // information the measurements do not hold (crate::nav::model::fej_transition). Such
        // a step takes the plain Φ.
        let small_jump = self.jump_vel.norm() <= MAX_CONSTRAINED_JUMP;
        if self.jacobians == Jacobians::Fej && !oracle && small_jump {
            fej_transition(&mut phi, &self.earth, &lin_nav, &self.jump_vel, self.jump_lat, self.jump_lon);
        }
        self.jump_vel = Vector2::zeros();
        (self.jump_lat, self.jump_lon) = (0.0, 0.0);
        let nav_pred = self.sd.nav_state();
        if self.jacobians == Jacobians::Oc && !oracle && small_jump {
            oc_transition(&mut phi, &self.earth, &self.nav_lin, &nav_pred, self.origin.0, self.origin.1);
        }
        self.filter.predict(&phi, &q);
        if let Some(s) = &mut self.smoother {
            s.begin(t, nav_pred, phi, self.filter.covariance());
        }
        self.nav_lin = nav_pred;
        self.t_filter = t;
        self.open_step = Some(step);
    }

    // ---- aiding ----

    /// Validate an aiding event, then apply it now or queue it for the IMU to reach it.
    fn aid(&mut self, p: Pending) -> Result<(), NavError> {
        let t = p.t();
        if !t.is_finite() {
            return Err(NavError::NonFinite { what: p.what(), t, field: "t" });
        }
        if t < self.last_aid_t - TIME_TOL {
            return Err(NavError::TimeOrder { what: p.what(), t, now: self.last_aid_t });
        }
        if t < self.t_mech - TIME_TOL && self.t_mech - t > self.max_lag {
            return Err(NavError::TimeOrder { what: p.what(), t, now: self.t_mech });
        }
        if t > self.t_imu + TIME_TOL || !self.queue.is_empty() {
            if self.queue.len() >= QUEUE_CAP {
                return Err(NavError::QueueFull { what: p.what(), t });
            }
            self.last_aid_t = t;
            self.queue.push_back(p);
            return Ok(());
        }
        self.last_aid_t = t;
        // Inside the waiting sample's interval: mechanize its part up to t.
        if let Some(h) = self.half {
            let start = h.end - h.t;
            if t < h.end - TIME_TOL && t > start + TIME_TOL {
                let (first, rest) = h.split((t - start) / h.t);
                self.half = None;
                self.mechanize(&first, None);
                self.half = Some(rest);
            } else if t >= h.end - TIME_TOL {
                self.flush_half();
            }
        }
        self.apply(p);
        Ok(())
    }

    fn push_record(&mut self, mut r: UpdateRecord) {
        // The S and R of the update that formed this record's innovation (set by `update`).
        // (Not for a per-beam ping: its updates are of whitened pairs, its record's innovation
        // the raw beam residuals.)
        if let Some((s, rv)) = self.last_sr.take().filter(|_| r.aid != Aid::DvlBeams) {
            for i in 0..2 {
                if r.innovation[i].is_finite() {
                    r.innovation_variance[i] = s[i];
                    r.noise_variance[i] = rv[i];
                }
            }
        }
        if self.records.len() >= RECORDS_CAP {
            self.records.pop_front();
            self.counts.records_dropped += 1;
        }
        self.records.push_back(r);
    }

    /// Apply an aiding event to the current state (at or just after its time).
    fn apply(&mut self, p: Pending) {
        // Named layouts with `time_offset`, δt̂ < 0 (the DVL stamps early: the ping stamped t
        // reports the velocity of t − δt, later than t): a whole-velocity ping is held and
        // applied at t − δt̂, when the mechanization has reached the instant it reports, and
        // extrapolated by the residual δt̂ − shift only; one ping is held at a time (above)
        // (crate::aiding::dvl, "Clock offset"; docs/calibration.md, "The DVL–IMU clock offset").
        // A ping arriving while one is held (|δt̂| near a ping interval or more): the held one
        // is applied first, at this ping's time t_a, extrapolated from its stamp t_s by
        // δt̂ + t_a − t_s (the applied times stay in order).
        if self.deferred_shift.is_none() && matches!(p, Pending::Dvl(_) | Pending::Water(_)) {
            if let Some((held, shift)) = self.deferred.take() {
                let ta = p.t();
                let stamp = held.t() + shift;
                let now = match held {
                    Pending::Dvl(e) => Pending::Dvl(DvlEvent { t: ta, ..e }),
                    Pending::Water(e) => Pending::Water(DvlEvent { t: ta, ..e }),
                    other => other,
                };
                self.deferred_shift = Some(stamp - ta);
                self.apply(now);
                self.deferred_shift = None;
            }
        }
        if self.deferred_shift.is_none() && self.deferred.is_none() && self.blocks.layout.time_offset.is_some() && self.time_offset < -TIME_TOL && !self.free_inertial {
            let shift = self.time_offset;
            match p {
                Pending::Dvl(e) if e.velocity.is_some() => {
                    self.deferred = Some((Pending::Dvl(DvlEvent { t: e.t - shift, ..e }), shift));
                    return;
                }
                Pending::Water(e) if e.velocity.is_some() => {
                    self.deferred = Some((Pending::Water(DvlEvent { t: e.t - shift, ..e }), shift));
                    return;
                }
                _ => {}
            }
        }
        let tm = p.t();
        let water = matches!(p, Pending::Water(_));
        let t_state = self.t_mech;
        // The covariance goes to the measurement's own time when the state is there.
        let t_prop = if (tm - t_state).abs() <= TIME_TOL { tm } else { t_state };
        let lag = t_state - tm;
        let nan2 = [f64::NAN; 2];
        let nan_var = [f64::NAN; 2];
        let rec = |aid, status, nis, innovation| UpdateRecord {
            aid,
            t: tm,
            t_state,
            lag,
            status,
            nis,
            innovation,
            innovation_variance: nan_var,
            noise_variance: nan_var,
        };
        match p {
            Pending::Tick(_) => {
                self.propagate_to(t_prop);
                self.counts.ticks += 1;
                let r = rec(Aid::Tick, UpdateStatus::Propagated, f64::NAN, nan2);
                self.push_record(r);
            }
            Pending::Depth(e) => {
                let nominal = self.depth_model.interval;
                let interval = self.last_depth_t.map(|t0| tm - t0).unwrap_or(nominal).clamp(0.0, 10.0 * nominal);
                let resid = -self.sd.h - e.depth;
                self.sd.damp_vertical(-e.depth, self.k1, self.k2, interval);
                self.last_depth_t = Some(tm);
                self.counts.depth_updated += 1;
                let r = rec(Aid::Depth, UpdateStatus::Updated, f64::NAN, [resid, f64::NAN]);
                self.push_record(r);
            }
            Pending::Dvl(e) | Pending::Water(e) => {
                self.propagate_to(t_prop);
                let r = match e.velocity {
                    None => {
                        self.counts.dvl_no_lock += 1;
                        rec(Aid::Dvl, UpdateStatus::NoBottomLock, f64::NAN, nan2)
                    }
                    Some(_) if self.free_inertial => {
                        self.counts.dvl_unused += 1;
                        rec(Aid::Dvl, UpdateStatus::Unused, f64::NAN, nan2)
                    }
                    Some(v) => {
                        let nav = self.sd.nav_state();
                        let mech = self.mech_since_last_ping(tm);
                        let v = if self.blocks.layout.time_offset.is_some() {
                            // The ping extrapolated to its stamp by the estimated offset, and the
                            // offset's H column (crate::aiding::dvl, "Clock offset").
                            let a_b = self.ping_rate(&nav, mech, water);
                            self.h_tau = Some(time_offset_h(&nav.c_bn, &a_b));
                            self.tau_lin = Some((a_b, time_offset_h(&nav.c_bn, &a_b), self.time_offset));
                            v + (self.time_offset - self.deferred_shift.unwrap_or(0.0)) * a_b
                        } else {
                            v
                        };
                        let (z, mut h13) = if water {
                            self.h_cur = true;
                            water_innovation(&self.earth, &nav, &v, &self.corr, &self.current, &self.last_rate, &self.lever)
                        } else {
                            dvl_innovation(&self.earth, &nav, &v, &self.corr, &self.last_rate, &self.lever)
                        };
                        if let Some(o) = self.oracle {
                            h13 = crate::ins::error_model::measurement_matrix(&o.vel_h);
                        }
                        if self.blocks.layout.dvl_misalignment.is_some() {
                            self.h_mis = Some(misalignment_h(&nav.c_bn, &dvl_head_velocity(&v, &self.corr)));
                        }
                        if self.blocks.layout.named && self.oracle.is_none() {
                            // H's δK, δΔ columns at a held body-frame velocity (re-taken when
                            // the 30-ping running mean moves by 2 cm/s), not at the INS velocity
                            // whose ping-to-ping noise correlates with z (docs/calibration.md,
                            // "The DVL scale bias"); the 13/16-state count layouts keep the seed's H.
                            let vb = dvl_head_velocity(&v, &self.corr);
                            let held = self.held_dvl_velocity(vb, water);
                            let post = NavState { vel: nav.c_bn * held, ..nav };
                            // The attitude columns at the INS velocity (through the water for
                            // water track, V − ĉ: what C_b^n v_b resolves) while it is tied to the
                            // DVL, at this ping's own velocity while it is not (σ_V above
                            // RETIE_VEL_SIGMA: the first ping after an outage, where the INS
                            // velocity is off by metres a second). Module docs, "DVL
                            // linearisation points"; docs/calibration.md, "The DVL–IMU clock
                            // offset".
                            let p = self.filter.covariance();
                            let p_vel = Matrix2::new(p[(idx::VE, idx::VE)], p[(idx::VE, idx::VN)], p[(idx::VN, idx::VE)], p[(idx::VN, idx::VN)]);
                            let c = if water { self.current } else { Vector2::zeros() };
                            let v_att = attitude_linearisation_velocity(&p_vel, &(nav.vel - Vector3::new(c.x, c.y, 0.0)), &(nav.c_bn * vb));
                            self.att_lin = Some(v_att);
                            let at_att = dvl_innovation(&self.earth, &NavState { vel: v_att, ..nav }, &v, &self.corr, &self.last_rate, &self.lever).1;
                            h13 = dvl_innovation(&self.earth, &post, &v, &self.corr, &self.last_rate, &self.lever).1;
                            for c in [idx::PHI_E, idx::PHI_N, idx::PHI_U] {
                                h13.set_column(c, &at_att.column(c));
                            }
                        }
                        let r = match e.covariance {
                            Some(c) => {
                                let cn = nav.c_bn * c * nav.c_bn.transpose();
                                Matrix2::new(cn[(0, 0)], cn[(0, 1)], cn[(1, 0)], cn[(1, 1)])
                            }
                            None if water => Matrix2::identity() * self.water_noise.unwrap_or(f64::NAN).powi(2),
                            None => Matrix2::identity() * self.fm.r,
                        };
                        let (status, nis) = self.update(Aid::Dvl, &z, &h13, &r);
                        if water && matches!(status, UpdateStatus::Updated | UpdateStatus::Forced) {
                            self.counts.dvl_water_updated += 1;
                        }
                        match status {
                            UpdateStatus::Updated => self.counts.dvl_updated += 1,
                            UpdateStatus::Forced => self.counts.dvl_forced += 1,
                            UpdateStatus::Rejected(RejectReason::Chi2) => self.counts.dvl_rejected += 1,
                            _ => self.counts.dvl_failed += 1,
                        }
                        rec(Aid::Dvl, status, nis, [z.x, z.y])
                    }
                };
                self.push_record(r);
            }
            Pending::Fix(e) => {
                self.propagate_to(t_prop);
                let r = if self.free_inertial {
                    self.counts.fix_unused += 1;
                    rec(Aid::Fix, UpdateStatus::Unused, f64::NAN, nan2)
                } else {
                    let nav = self.sd.nav_state();
                    let (z, h13, r, m) = fix_innovation(&self.earth, &nav, e.lat, e.lon, &e.covariance, &e.lever_arm);
                    let (status, nis) = self.update(Aid::Fix, &z, &h13, &r);
                    // The record's innovation is in metres (north, east): so are its S and R
                    // (the update's are in rad² of latitude and longitude).
                    if let Some((s, rv)) = self.last_sr.as_mut() {
                        for i in 0..2 {
                            s[i] *= m[i] * m[i];
                            rv[i] *= m[i] * m[i];
                        }
                    }
                    match status {
                        UpdateStatus::Updated => self.counts.fix_updated += 1,
                        UpdateStatus::Forced => self.counts.fix_forced += 1,
                        UpdateStatus::Rejected(RejectReason::Chi2) => self.counts.fix_rejected += 1,
                        _ => self.counts.fix_failed += 1,
                    }
                    rec(Aid::Fix, status, nis, [z.x * m.x, z.y * m.y])
                };
                self.push_record(r);
            }
            Pending::Heading(e) => self.apply_heading(&e, t_prop, rec),
            Pending::Beams(e) | Pending::WaterBeams(e) => {
                self.propagate_to(t_prop);
                let water = matches!(p, Pending::WaterBeams(_));
                let r = if self.free_inertial {
                    self.counts.dvl_beam_unused += 1;
                    rec(Aid::DvlBeams, UpdateStatus::Unused, f64::NAN, nan2)
                } else {
                    let (status, nis, inn) = self.apply_beams(&e, water);
                    if water && matches!(status, UpdateStatus::Updated | UpdateStatus::Forced) {
                        self.counts.dvl_water_beam_updated += 1;
                    }
                    match status {
                        UpdateStatus::Updated => self.counts.dvl_beam_updated += 1,
                        UpdateStatus::Forced => self.counts.dvl_beam_forced += 1,
                        UpdateStatus::Rejected(RejectReason::Chi2) => self.counts.dvl_beam_rejected += 1,
                        _ => self.counts.dvl_beam_failed += 1,
                    }
                    rec(Aid::DvlBeams, status, nis, inn)
                };
                self.push_record(r);
            }
            Pending::Range(e) => {
                self.propagate_to(t_prop);
                let r = if self.free_inertial {
                    self.counts.range_unused += 1;
                    rec(Aid::Range, UpdateStatus::Unused, f64::NAN, nan2)
                } else {
                    let nav = self.sd.nav_state();
                    match range_innovation(&self.earth, &nav, &e.beacon, e.range, e.sigma, &e.lever_arm) {
                        None => {
                            self.counts.range_failed += 1;
                            rec(Aid::Range, UpdateStatus::Rejected(RejectReason::Singular), f64::NAN, nan2)
                        }
                        Some((z, h1, r1)) => {
                            let mut h13 = SMatrix::<f64, 2, 13>::zeros();
                            h13.set_row(0, &h1);
                            let (status, nis) = self.update(Aid::Range, &Vector2::new(z, 0.0), &h13, &Matrix2::new(r1, 0.0, 0.0, 1.0));
                            match status {
                                UpdateStatus::Updated => self.counts.range_updated += 1,
                                UpdateStatus::Forced => self.counts.range_forced += 1,
                                UpdateStatus::Rejected(RejectReason::Chi2) => self.counts.range_rejected += 1,
                                _ => self.counts.range_failed += 1,
                            }
                            rec(Aid::Range, status, nis, [z, f64::NAN])
                        }
                    }
                };
                self.push_record(r);
            }
        }
    }

    /// A heading (module docs, "Headings").
    fn apply_heading(&mut self, e: &HeadingEvent, t_prop: f64, rec: impl Fn(Aid, UpdateStatus, f64, [f64; 2]) -> UpdateRecord) {
        self.propagate_to(t_prop);
        let nan2 = [f64::NAN; 2];
        let r = if self.free_inertial {
            self.counts.heading_unused += 1;
            rec(Aid::Heading, UpdateStatus::Unused, f64::NAN, nan2)
        } else {
            let nav = self.sd.nav_state();
            match heading_innovation(&nav, e.heading, e.sigma) {
                None => {
                    self.counts.heading_failed += 1;
                    rec(Aid::Heading, UpdateStatus::Rejected(RejectReason::Singular), f64::NAN, nan2)
                }
                Some((z, h1, r1)) => {
                    let mut h13 = SMatrix::<f64, 2, 13>::zeros();
                    h13.set_row(0, &h1);
                    let (status, nis) = self.update(Aid::Heading, &Vector2::new(z, 0.0), &h13, &Matrix2::new(r1, 0.0, 0.0, 1.0));
                    match status {
                        UpdateStatus::Updated => self.counts.heading_updated += 1,
                        UpdateStatus::Forced => self.counts.heading_forced += 1,
                        UpdateStatus::Rejected(RejectReason::Chi2) => self.counts.heading_rejected += 1,
                        _ => self.counts.heading_failed += 1,
                    }
                    rec(Aid::Heading, status, nis, [z, f64::NAN])
                }
            }
        };
        self.push_record(r);
    }

    /// A ping's locked beams, one per-beam update (module docs, "Beams"); `water`: a
    /// water-track ping (the current columns, the water track's σ).
    fn apply_beams(&mut self, e: &BeamsEvent, water: bool) -> (UpdateStatus, f64, [f64; 2]) {
        let nan2 = [f64::NAN; 2];
        let Some(bc) = self.beams.as_ref() else { return (UpdateStatus::Failed, f64::NAN, nan2) };
        let locked: Vec<(Vector3<f64>, f64)> = e.beams.iter().zip(&bc.dirs).filter_map(|(m, u)| m.map(|m| (*u, m))).collect();
        let (mut sigma, vertical, probability, max_rej) = (bc.sigma, bc.vertical, bc.probability, bc.max_rejections);
        let cur_col = if water { self.blocks.layout.current } else { None };
        if water {
            match (cur_col, self.water_noise) {
                (Some(_), Some(w)) => sigma = w,
                _ => return (UpdateStatus::Failed, f64::NAN, nan2),
            }
        }
        // The time-offset block: the head velocity's rate over the last ping interval, fixed for
        // the ping (crate::aiding::beams, "Calibration states"); δt̂ is re-read at each pair.
        let rate = if self.blocks.layout.time_offset.is_some() {
            let nav = self.sd.nav_state();
            let mech = self.mech_since_last_ping(e.t);
            Some(self.ping_rate(&nav, mech, water))
        } else {
            None
        };
        // Named layouts: the columns δV_d, δΔ, δK at the held velocity, fed by the INS's head
        // velocity (through the water for water track), fixed for the ping (crate::aiding::beams,
        // "The held velocity").
        let held = if self.blocks.layout.named && self.oracle.is_none() {
            let nav = self.sd.nav_state();
            let c = if water { self.current } else { Vector2::zeros() };
            let vb = self.ins_head_velocity() - nav.c_bn.transpose() * Vector3::new(c.x, c.y, 0.0);
            Some(self.held_dvl_velocity(vb, water))
        } else {
            None
        };
        let measure = |c: &Self| {
            let nav = c.sd.nav_state();
            let clock = rate.map(|rate| BeamClock { offset: c.time_offset, rate });
            if water {
                water_beam_innovation(&c.earth, &nav, &locked, &c.corr, &c.current, &c.last_rate, &c.lever, sigma, vertical, clock, held)
            } else {
                beam_innovation(&c.earth, &nav, &locked, &c.corr, &c.last_rate, &c.lever, sigma, vertical, clock, held)
            }
        };
        // H over the engine's N states: the 13 seed columns, in water track the current's, and
        // the misalignment's and the time offset's when the layout has them.
        let (mis_col, tau_col) = (self.blocks.layout.dvl_misalignment, self.blocks.layout.time_offset);
        let full = |m: &crate::aiding::beams::BeamMeasurement| {
            let mut h = DMatrix::zeros(m.z.len(), N);
            h.view_mut((0, 0), (m.z.len(), 13)).copy_from(&m.h);
            if let Some(c) = cur_col {
                h.view_mut((0, c), (m.z.len(), 2)).copy_from(&crate::aiding::beams::current_columns(m));
            }
            if let Some(c) = mis_col {
                h.view_mut((0, c), (m.z.len(), 3)).copy_from(&m.h_mis);
            }
            if let Some(c) = tau_col {
                h.view_mut((0, c), (m.z.len(), 1)).copy_from(&m.h_tau);
            }
            h
        };
        let Some(m) = measure(self) else { return (UpdateStatus::Rejected(RejectReason::Singular), f64::NAN, nan2) };
        let k = m.z.len();
        let innovation = [m.z[0], if k > 1 { m.z[1] } else { f64::NAN }];
        let p = self.filter.covariance();
        let pn = DMatrix::from_fn(N, N, |i, j| p[(i, j)]);
        let hf = full(&m);
        let s = &hf * pn * hf.transpose() + &m.r;
        let (Some(si), Some(l)) = (s.clone().try_inverse(), m.r.clone().cholesky()) else {
            return (UpdateStatus::Rejected(RejectReason::Singular), f64::NAN, innovation);
        };
        let nis = (m.z.transpose() * si * &m.z)[0];
        if !nis.is_finite() {
            return (UpdateStatus::Rejected(RejectReason::NonFinite), nis, innovation);
        }
        let bc = self.beams.as_mut().expect("checked above");
        let mut status = UpdateStatus::Updated;
        if let Some(pr) = probability {
            if nis > crate::filters::chi2_quantile(pr, k) {
                bc.rejected_in_a_row += 1;
                if max_rej.is_some_and(|n| bc.rejected_in_a_row > n) {
                    status = UpdateStatus::Forced;
                } else {
                    return (UpdateStatus::Rejected(RejectReason::Chi2), nis, innovation);
                }
            }
        }
        bc.rejected_in_a_row = 0;
        let l_inv = match l.l().try_inverse() {
            Some(x) => x,
            None => return (UpdateStatus::Rejected(RejectReason::Singular), nis, innovation),
        };
        let r2 = Matrix2::new(1.0, 0.0, 0.0, 1.0);
        let mut m = m;
        for i in (0..k).step_by(2) {
            if i > 0 {
                match measure(self) {
                    Some(again) => m = again,
                    None => return (UpdateStatus::Failed, nis, innovation),
                }
            }
            let (w, g) = (&l_inv * &m.z, &l_inv * full(&m));
            // Rows i, i + 1 of the whitened measurement (a last single one padded with a zero
            // row, module docs "Ranges").
            let mut zp = Vector2::zeros();
            let mut h = SMatrix::<f64, 2, N>::zeros();
            for r in 0..2 {
                if i + r < k {
                    zp[r] = w[i + r];
                    for c in 0..N {
                        h[(r, c)] = g[(i + r, c)];
                    }
                }
            }
            if self.filter.update(&zp, &h, &r2).is_err() {
                return (UpdateStatus::Failed, nis, innovation);
            }
            self.feed_back();
        }
        (status, nis, innovation)
    }

    /// Named layouts: the held body-frame DVL velocity at which H's DVL-error columns are
    /// evaluated (module docs, "DVL linearisation points"), after this ping's head velocity
    /// `vb` (body axes; through the water for `water`) has moved its 30-ping running mean: the
    /// mean when it has moved 2 cm/s from the held velocity, else the held one. Shared by the
    /// whole-velocity pings (`vb` the measured velocity) and the per-beam ones (the INS's,
    /// crate::aiding::beams, "The held velocity").
    fn held_dvl_velocity(&mut self, vb: Vector3<f64>, water: bool) -> Vector3<f64> {
        let (held, mean) = match self.dvl_lin {
            Some((h, m, w)) if w == water => {
                let m = m + (vb - m) / 30.0;
                (if (m - h).norm() > 0.02 { m } else { h }, m)
            }
            _ => (vb, vb),
        };
        self.dvl_lin = Some((held, mean, water));
        held
    }

    /// Named layouts: the INS head velocity's change since the last DVL ping (whole or per-beam)
    /// made by the mechanization alone (feedback jumps taken out) and that interval, none after
    /// a gap of more than MECH_GAP s (or at the first ping); the reference moves to this ping.
    fn mech_since_last_ping(&mut self, tm: f64) -> Option<(Vector3<f64>, f64)> {
        self.blocks.layout.named.then(|| {
            let head = self.ins_head_velocity();
            let d = self.dvl_mech.filter(|&(_, t0)| tm - t0 > TIME_TOL && tm - t0 <= MECH_GAP).map(|(h0, t0)| (head - h0, tm - t0));
            self.dvl_mech = Some((head, tm));
            d
        }).flatten()
    }

    /// The body-frame head velocity rate ā of the time-offset block (crate::aiding::dvl, "Clock
    /// offset"): the mean rate over the last ping interval `mech` from the mechanization (not
    /// the last IMU pair's, whose noise correlates H with z), the instantaneous rate without
    /// one; `water`: of the velocity through the water.
    fn ping_rate(&self, nav: &NavState, mech: Option<(Vector3<f64>, f64)>, water: bool) -> Vector3<f64> {
        let c = if water { self.current } else { Vector2::zeros() };
        match mech {
            Some((d, dt)) => {
                // The water-relative velocity C_n^b (V − c) turns by ω_nb × C_n^b c more.
                let turn = if water { body_velocity_rate(&self.earth, nav, &self.last_force, &self.last_rate, &c) - body_velocity_rate(&self.earth, nav, &self.last_force, &self.last_rate, &Vector2::zeros()) } else { Vector3::zeros() };
                d / dt + turn
            }
            None => body_velocity_rate(&self.earth, nav, &self.last_force, &self.last_rate, &c),
        }
    }

    /// The INS velocity of the DVL head in body axes, C_n^b V + ω_eb^b × l (ω_eb^b = ω_ib^b −
    /// C_n^b ω_ie^n, the last mechanized body rate): what the DVL measures, from the INS.
    fn ins_head_velocity(&self) -> Vector3<f64> {
        let nav = self.sd.nav_state();
        let c_nb = nav.c_bn.transpose();
        let w_eb = self.last_rate - c_nb * crate::ins::earth_rate_n(&self.earth, nav.lat);
        c_nb * nav.vel + w_eb.cross(&self.lever)
    }

    /// Feed the filter's estimate back into the mechanization and the corrections, and reset
    /// it to zero.
    fn feed_back(&mut self) {
        let xn = self.filter.state();
        let x: StateVector = xn.fixed_rows::<13>(0).into_owned();
        let before = self.dvl_mech.map(|_| self.ins_head_velocity());
        feedback(&mut self.sd, &mut self.corr, &x);
        if let Some(b) = before {
            // The jump is not the mechanization's: carried into the reference.
            let jump = self.ins_head_velocity() - b;
            if let Some((h, _)) = self.dvl_mech.as_mut() {
                *h += jump;
            }
        }
        // Several updates of one epoch (a DVL ping and a fix) add their jumps.
        self.jump_vel -= Vector2::new(x[idx::VE], x[idx::VN]);
        self.jump_lat -= x[idx::LAT];
        self.jump_lon -= x[idx::LON];
        let l = self.blocks.layout;
        let v3 = |a: usize| Vector3::new(xn[a], xn[a + 1], xn[a + 2]);
        if let Some(a) = l.accel_bias {
            self.corr.accel += v3(a);
        }
        if let Some(a) = l.dvl_misalignment {
            self.corr.dvl_misalignment += v3(a);
        }
        if let Some(a) = l.gyro_scale {
            self.corr.gyro_scale += v3(a);
        }
        if let Some(a) = l.accel_scale {
            self.corr.accel_scale += v3(a);
        }
        if let Some(a) = l.gyro_bias_constant {
            self.corr.gyro_constant += v3(a);
        }
        if let Some(a) = l.accel_bias_constant {
            self.corr.accel_constant += v3(a);
        }
        if let Some(a) = l.current {
            // The state is ĉ − c: the estimate moves against it.
            self.current -= Vector2::new(xn[a], xn[a + 1]);
        }
        if let Some(a) = l.time_offset {
            // The state is δt − δt̂: the estimate moves with it.
            self.time_offset += xn[a];
        }
        if let Some(s) = &mut self.smoother {
            s.updated(&xn, self.sd.nav_state(), self.filter.covariance());
        }
        self.filter.set_state(&SVector::zeros());
    }

    /// Gate, update, feed back and reset.
    fn update(&mut self, aid: Aid, z: &Vector2<f64>, h13: &SMatrix<f64, 2, 13>, r: &Matrix2<f64>) -> (UpdateStatus, f64) {
        let mut h = SMatrix::<f64, 2, N>::zeros();
        h.fixed_view_mut::<2, 13>(0, 0).copy_from(h13);
        if let (Some(hm), Some(m)) = (self.h_mis.take(), self.blocks.layout.dvl_misalignment) {
            h.fixed_view_mut::<2, 3>(0, m).copy_from(&hm);
        }
        if let (Some(ht), Some(a)) = (self.h_tau.take(), self.blocks.layout.time_offset) {
            h.fixed_view_mut::<2, 1>(0, a).copy_from(&ht);
        }
        if std::mem::take(&mut self.h_cur) {
            if let Some(c) = self.blocks.layout.current {
                h.fixed_view_mut::<2, 2>(0, c).copy_from(&crate::aiding::dvl::CURRENT_H);
            }
        }
        // The NIS reported is the measurement's against the filter's prediction (adaptive
        // filters form their own S in the update).
        let p = self.filter.covariance();
        let s = h * p * h.transpose() + r;
        self.last_sr = Some(([s[(0, 0)], s[(1, 1)]], [r[(0, 0)], r[(1, 1)]]));
        let nis_prior = s.try_inverse().map(|si| (z.transpose() * si * z)[0]).unwrap_or(f64::INFINITY);
        let gate = match aid {
            Aid::Fix => self.gate_fix.as_mut(),
            Aid::Range => self.gate_range.as_mut(),
            Aid::Heading => self.gate_heading.as_mut(),
            _ => self.gate_dvl.as_mut(),
        };
        let (status, _) = match gate {
            Some(g) => match g.update(self.filter.as_mut(), z, &h, r) {
                GateOutcome::Accepted(inn) => (UpdateStatus::Updated, inn.nis),
                GateOutcome::Forced(inn) => (UpdateStatus::Forced, inn.nis),
                GateOutcome::Rejected { reason: RejectReason::FilterError, nis } => (UpdateStatus::Failed, nis),
                GateOutcome::Rejected { reason, nis } => (UpdateStatus::Rejected(reason), nis),
            },
            None => match self.filter.update(z, &h, r) {
                Ok(inn) => (UpdateStatus::Updated, inn.nis),
                Err(_) => (UpdateStatus::Failed, f64::NAN),
            },
        };
        if matches!(status, UpdateStatus::Updated | UpdateStatus::Forced) {
            self.feed_back();
        }
        (status, nis_prior)
    }

    // ---- outputs ----

    fn covariance_now(&self) -> SMatrix<f64, N, N> {
        let p = self.filter.covariance();
        let step = self.t_mech - self.t_filter;
        if step <= TIME_TOL {
            return p;
        }
        // Preview the propagation to the state's time (the configured discretisation, no
        // FEJ/OC modification — they only move the unobservable heading direction —, nothing
        // committed).
        let (phi, q) = self.discretise(&self.lin_nav, &self.lin_f, step);
        phi * p * phi.transpose() + q
    }

    fn solution(&self) -> Solution {
        let nav = self.sd.nav_state();
        let p = self.covariance_now();
        let rm = self.earth.meridian_radius(nav.lat) + nav.h;
        let rn = (self.earth.transverse_radius(nav.lat) + nav.h) * nav.lat.cos();
        let sd = |i: usize| p[(i, i)].max(0.0).sqrt();
        let (heading, pitch, roll) = euler_from_dcm(&nav.c_bn);
        let c = &self.corr;
        let mut names: Vec<&'static str> = crate::ins::error_model::idx::NAMES.to_vec();
        names.extend(self.blocks.layout.extra_names(N));
        Solution {
            t: self.t_mech,
            nav,
            heading,
            pitch,
            roll,
            sigma_north: sd(idx::LAT) * rm,
            sigma_east: sd(idx::LON) * rn,
            sigma_velocity: [sd(idx::VE), sd(idx::VN)],
            sigma_tilt: [sd(idx::PHI_E), sd(idx::PHI_N)],
            sigma_heading: sd(idx::PHI_U),
            covariance: DMatrix::from_fn(N, N, |i, j| p[(i, j)]),
            state_names: names,
            sensors: SensorErrors {
                gyro_drift: c.gyro_total(self.blocks.layout.gyro_bias_constant.is_some()).into(),
                accel_bias: self.blocks.layout.accel_bias.is_some().then_some(c.accel_total(self.blocks.layout.accel_bias_constant.is_some()).into()),
                dvl_offset: c.dvl_offset,
                drift_angle: c.drift_angle,
                scale_factor: c.scale,
            },
        }
    }

    /// Start the epoch store (its first epoch: the present state and covariance).
    fn enable_smoothing(&mut self, cfg: SmoothingConfig) {
        let mut st = EpochStore::new(cfg);
        st.begin(self.t_filter, self.sd.nav_state(), SMatrix::identity(), self.filter.covariance());
        self.smoother = Some(st);
    }

    fn smooth(&mut self, out_bytes: usize) -> crate::error::Result<(SmoothedTrack, SmoothingStats)> {
        let earth = self.earth;
        let st = self.smoother.as_mut().ok_or_else(|| crate::error::Error::invalid("smoothing", "smoothing was not enabled before the run"))?;
        let out = st.smooth(|nav| (earth.meridian_radius(nav.lat) + nav.h, (earth.transverse_radius(nav.lat) + nav.h) * nav.lat.cos()), out_bytes)?;
        let stats = SmoothingStats { epochs: out.len(), spilled: st.spilled(), peak_in_memory: st.peak_in_memory(), record_bytes: st.record_len() * 8 };
        Ok((out, stats))
    }

    fn position_covariance(&self) -> Matrix2<f64> {
        let p = self.filter.covariance();
        Matrix2::new(p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)])
    }

    fn heading_variance(&self) -> f64 {
        self.filter.covariance()[(idx::PHI_U, idx::PHI_U)]
    }

    /// Each estimated calibration of a named layout, in user units (crate::nav::layout).
    fn calibration(&self) -> Vec<CalibrationEstimate> {
        let l = self.blocks.layout;
        let p = self.covariance_now();
        let sd = |i: usize| p[(i, i)].max(0.0).sqrt();
        let c = &self.corr;
        let mut v = Vec::new();
        let mut put = |name: &'static str, unit: &'static str, k: f64, value: f64, i: usize| v.push(CalibrationEstimate { name, unit, value: value * k, sigma: sd(i) * k });
        let deg = 180.0 / std::f64::consts::PI;
        for (j, ax) in ["gyro_bias_x", "gyro_bias_y", "gyro_bias_z"].into_iter().enumerate() {
            put(ax, "deg/h", deg * 3600.0, c.gyro[j], idx::EPS_X + j);
        }
        if l.seed_dvl[0] {
            put("dvl_offset", "m/s", 1.0, c.dvl_offset, idx::DVL_OFFSET);
        }
        if l.seed_dvl[1] {
            put("dvl_drift_angle", "deg", deg, c.drift_angle, idx::DRIFT_ANGLE);
        }
        if l.seed_dvl[2] {
            put("dvl_scale", "%", 100.0, c.scale, idx::SCALE);
        }
        let triads: [(Option<usize>, [&'static str; 3], &'static str, f64, Vector3<f64>); 6] = [
            (l.accel_bias, ["accel_bias_x", "accel_bias_y", "accel_bias_z"], "ug", 1.0 / 9.80665e-6, c.accel),
            (l.dvl_misalignment, ["dvl_misalignment_x", "dvl_misalignment_y", "dvl_misalignment_z"], "deg", deg, c.dvl_misalignment),
            (l.gyro_scale, ["gyro_scale_x", "gyro_scale_y", "gyro_scale_z"], "ppm", 1e6, c.gyro_scale),
            (l.accel_scale, ["accel_scale_x", "accel_scale_y", "accel_scale_z"], "ppm", 1e6, c.accel_scale),
            (l.gyro_bias_constant, ["gyro_bias_constant_x", "gyro_bias_constant_y", "gyro_bias_constant_z"], "deg/h", deg * 3600.0, c.gyro_constant),
            (l.accel_bias_constant, ["accel_bias_constant_x", "accel_bias_constant_y", "accel_bias_constant_z"], "ug", 1.0 / 9.80665e-6, c.accel_constant),
        ];
        for (at, names, unit, k, val) in triads {
            if let Some(a) = at {
                for j in 0..3 {
                    put(names[j], unit, k, val[j], a + j);
                }
            }
        }
        if let Some(a) = l.time_offset {
            put("time_offset", "s", 1.0, self.time_offset, a);
        }
        v
    }
}

/// State of an alignment in progress.
#[derive(Debug, Clone)]
struct Aligning {
    lat: f64,
    lon: f64,
    depth: f64,
    window: f64,
    t_begin: Option<f64>,
    t_last: f64,
    sum_f: Vector3<f64>,
    sum_w: Vector3<f64>,
    time: f64,
    samples: u64,
    /// Spread of the samples (the stationarity test).
    moments: crate::ins::alignment::WindowMoments,
    /// Given heading (levelling only), rad; None: gyrocompassing.
    heading: Option<f64>,
    /// Body-frame velocity during the window, m/s.
    velocity_b: Vector3<f64>,
    counts: AidCounts,
    /// Aiding events later than the window's end, waiting for the navigation to start.
    early: Vec<Pending>,
    /// The in-motion alignment's accumulator ([`Start::InMotion`]); None: at rest.
    oba: Option<Box<crate::ins::oba::InMotionAligner>>,
    /// The position the in-motion start hands over at instead of the dead-reckoned one
    /// ([`Navigator::set_in_motion_position`]): latitude, longitude (rad), height (m).
    hand_over: Option<(f64, f64, f64)>,
}

enum Inner {
    Aligning(Box<Aligning>),
    S13(Box<Core<SphericalEarth, 13>>),
    S16(Box<Core<SphericalEarth, 16>>),
    S20(Box<Core<SphericalEarth, 20>>),
    S28(Box<Core<SphericalEarth, 28>>),
    W13(Box<Core<Wgs84, 13>>),
    W16(Box<Core<Wgs84, 16>>),
    W20(Box<Core<Wgs84, 20>>),
    W28(Box<Core<Wgs84, 28>>),
}

macro_rules! with_core {
    ($inner:expr, $c:ident => $body:expr, $aligning:ident => $alt:expr) => {
        match $inner {
            Inner::S13($c) => $body,
            Inner::S16($c) => $body,
            Inner::S20($c) => $body,
            Inner::S28($c) => $body,
            Inner::W13($c) => $body,
            Inner::W16($c) => $body,
            Inner::W20($c) => $body,
            Inner::W28($c) => $body,
            Inner::Aligning($aligning) => $alt,
        }
    };
}

/// The streaming SINS/DVL navigator (module docs).
pub struct Navigator {
    cfg: NavConfig,
    inner: Inner,
    /// Start latitude, longitude (rad): the origin of the run's local tangent plane.
    origin: (f64, f64),
    /// Smoothing asked for (applied to the engine once it starts).
    smoothing: Option<SmoothingConfig>,
    /// What the in-motion alignment found, once it has finished.
    in_motion: Option<crate::ins::oba::InMotionSolution>,
}

impl std::fmt::Debug for Navigator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Navigator").field("time", &self.time()).field("aligned", &self.is_aligned()).finish()
    }
}

/// Which field of an IMU sample is bad (the sample failed the hot path's one test).
#[cold]
fn imu_field_error(e: &ImuEvent) -> NavError {
    let what = "IMU sample";
    for (field, v) in [("t", &[e.t][..]), ("dt", &[e.dt][..]), ("dtheta", e.dtheta.as_slice()), ("dv", e.dv.as_slice())] {
        if let Err(err) = check_vec(what, e.t, field, v) {
            return err;
        }
    }
    if e.dt <= 0.0 {
        return NavError::NotPositive { what, t: e.t, field: "dt", value: e.dt };
    }
    // Every field finite but their sum overflowed: values beyond any IMU's range.
    NavError::NonFinite { what, t: e.t, field: "dtheta/dv (out of range)" }
}

fn check_vec(what: &'static str, t: f64, field: &'static str, v: &[f64]) -> Result<(), NavError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(NavError::NonFinite { what, t, field })
    }
}

impl Navigator {
    /// A navigator from a configuration and a start.
    pub fn new(cfg: &NavConfig, start: Start) -> Result<Navigator, NavError> {
        cfg.validate().map_err(|e| NavError::Config(format!("{e:#}")))?;
        let origin = match start {
            Start::Given { nav, .. } => (nav.lat, nav.lon),
            Start::Align { lat, lon, .. } | Start::Level { lat, lon, .. } | Start::InMotion { lat, lon, .. } => (lat, lon),
        };
        let inner = match start {
            Start::Given { t, nav } => {
                let ok = [t, nav.lat, nav.lon, nav.h].iter().all(|v| v.is_finite()) && nav.vel.iter().chain(nav.c_bn.iter()).all(|v| v.is_finite());
                if !ok {
                    return Err(NavError::NonFinite { what: "start", t, field: "nav" });
                }
                if nav.lat.abs() > std::f64::consts::FRAC_PI_2 {
                    return Err(NavError::Config(format!("start latitude {} rad is beyond a pole", nav.lat)));
                }
                Self::core(cfg, t, &nav, Vector3::zeros(), AidCounts::default())?
            }
            Start::Align { lat, lon, depth, window } => Self::aligning(lat, lon, depth, window, None, Vector3::zeros())?,
            Start::Level { lat, lon, depth, window, heading, velocity } => {
                if !(heading.is_finite() && velocity.iter().all(|v| v.is_finite())) {
                    return Err(NavError::NonFinite { what: "start", t: 0.0, field: "heading/velocity" });
                }
                Self::aligning(lat, lon, depth, window, Some(heading), velocity)?
            }
            Start::InMotion { lat, lon, depth, window } => {
                let mut inner = Self::aligning(lat, lon, depth, window, None, Vector3::zeros())?;
                if let Inner::Aligning(a) = &mut inner {
                    a.oba = Some(Box::new(crate::ins::oba::InMotionAligner::new(lat, lon, -depth, Vector3::from(cfg.dvl.lever_arm))));
                }
                inner
            }
        };
        Ok(Navigator { cfg: cfg.clone(), inner, origin, smoothing: None, in_motion: None })
    }

    fn aligning(lat: f64, lon: f64, depth: f64, window: f64, heading: Option<f64>, velocity_b: Vector3<f64>) -> Result<Inner, NavError> {
        if !(window > 0.0 && window.is_finite()) {
            return Err(NavError::Alignment(format!("the alignment window must be a positive time, got {window} s")));
        }
        if !(lat.abs() <= std::f64::consts::FRAC_PI_2 && lon.is_finite() && depth.is_finite()) {
            return Err(NavError::Alignment("the alignment position is not a valid latitude/longitude/depth".into()));
        }
        Ok(Inner::Aligning(Box::new(Aligning {
            lat,
            lon,
            depth,
            window,
            t_begin: None,
            t_last: f64::NEG_INFINITY,
            sum_f: Vector3::zeros(),
            sum_w: Vector3::zeros(),
            time: 0.0,
            samples: 0,
            moments: Default::default(),
            heading,
            velocity_b,
            counts: AidCounts::default(),
            early: Vec::new(),
            oba: None,
            hand_over: None,
        })))
    }

    fn core(cfg: &NavConfig, t: f64, nav: &NavState, rate: Vector3<f64>, counts: AidCounts) -> Result<Inner, NavError> {
        let layout = match (cfg.filter.layout.named, cfg.filter.states) {
            (true, _) => cfg.filter.layout,
            (false, 13) => StateLayout::SEED,
            (false, 16) => StateLayout::EXTENDED,
            (_, n) => return Err(NavError::Config(format!("`filter.states` must be 13 or 16, got {n}"))),
        };
        Self::core_sized(cfg, layout, layout.engine_size().max(cfg.filter.engine_size.unwrap_or(0)), t, nav, rate, counts)
    }

    /// [`Navigator::core`] in an engine of `n` states (13, 16, 20 or 28, ≥ the layout's).
    fn core_sized(cfg: &NavConfig, layout: StateLayout, n: usize, t: f64, nav: &NavState, rate: Vector3<f64>, counts: AidCounts) -> Result<Inner, NavError> {
        let (s, w) = (SphericalEarth::SEED, Wgs84);
        let inner = match (cfg.earth, n) {
            (EarthChoice::Seed, 13) => Inner::S13(Box::new(Core::new(s, cfg, layout, t, nav, rate)?)),
            (EarthChoice::Seed, 16) => Inner::S16(Box::new(Core::new(s, cfg, layout, t, nav, rate)?)),
            (EarthChoice::Seed, 20) => Inner::S20(Box::new(Core::new(s, cfg, layout, t, nav, rate)?)),
            (EarthChoice::Seed, 28) => Inner::S28(Box::new(Core::new(s, cfg, layout, t, nav, rate)?)),
            (EarthChoice::Wgs84, 13) => Inner::W13(Box::new(Core::new(w, cfg, layout, t, nav, rate)?)),
            (EarthChoice::Wgs84, 16) => Inner::W16(Box::new(Core::new(w, cfg, layout, t, nav, rate)?)),
            (EarthChoice::Wgs84, 20) => Inner::W20(Box::new(Core::new(w, cfg, layout, t, nav, rate)?)),
            (EarthChoice::Wgs84, 28) => Inner::W28(Box::new(Core::new(w, cfg, layout, t, nav, rate)?)),
            (_, n) => return Err(NavError::Config(format!("`filter.engine_size` must be 13, 16, 20 or 28 and hold the layout's {} states, got {n}", layout.size))),
        };
        let mut inner = inner;
        with_core!(&mut inner, c => c.counts = counts, _a => {});
        Ok(inner)
    }

    /// Record every filter epoch for the RTS smoother (docs of [`super::smoothing`]); call
    /// before the run (epochs before the call are not smoothed). Off by default.
    pub fn enable_smoothing(&mut self, cfg: SmoothingConfig) {
        self.smoothing = Some(cfg);
        with_core!(&mut self.inner, c => c.enable_smoothing(cfg), _a => {});
    }

    /// The RTS backward pass over the stored epochs: the smoothed epochs in time order, and
    /// what the store held. An error if smoothing was not enabled or the store's temporary
    /// file failed. The store is consumed: smoothing again gives only epochs since.
    pub fn smooth(&mut self) -> crate::error::Result<(Vec<SmoothedEpoch>, SmoothingStats)> {
        let (mut track, st) = self.smooth_track(usize::MAX)?;
        Ok((track.to_vec()?, st))
    }

    /// [`Navigator::smooth`] with the smoothed epochs held in memory up to `out_bytes`
    /// ([`crate::nav::smoothing::DEFAULT_TRACK_BYTES`] for a bounded run), the rest in a
    /// temporary file: [`SmoothedTrack::for_each`] walks them in time order.
    pub fn smooth_track(&mut self, out_bytes: usize) -> crate::error::Result<(SmoothedTrack, SmoothingStats)> {
        let cfg = self.smoothing;
        let r = with_core!(&mut self.inner, c => c.smooth(out_bytes), _a => Err(crate::error::Error::invalid("smoothing", "the navigation has not started (alignment in progress)")));
        if let Some(cfg) = cfg {
            with_core!(&mut self.inner, c => c.enable_smoothing(cfg), _a => {});
        }
        r
    }

    /// True once the navigation has started (after the alignment window, if any).
    pub fn is_aligned(&self) -> bool {
        !matches!(self.inner, Inner::Aligning(_))
    }

    /// The time of the mechanized state, s (during alignment: of the last IMU sample).
    pub fn time(&self) -> f64 {
        with_core!(&self.inner, c => c.t_mech, a => a.t_last)
    }

    /// Feed one event.
    pub fn push(&mut self, ev: &Event) -> Result<(), NavError> {
        match ev {
            Event::Imu(e) => self.imu(e),
            Event::Dvl(e) => self.dvl(e),
            Event::Depth(e) => self.depth(e),
            Event::Fix(e) => self.fix(e),
            Event::Range(e) => self.range(e),
            Event::Heading(e) => self.heading(e),
            Event::Tick(t) => self.tick(*t),
            Event::Beams(e) => self.dvl_beams(e),
            Event::DvlWater(e) => self.dvl_water(e),
            Event::WaterBeams(e) => self.dvl_water_beams(e),
        }
    }

    /// An IMU sample.
    #[inline]
    pub fn imu(&mut self, e: &ImuEvent) -> Result<(), NavError> {
        // One test on the hot path (a NaN or an infinity anywhere makes the sum non-finite);
        // the cold path says which field.
        let sum = e.t + e.dt + e.dtheta.x + e.dtheta.y + e.dtheta.z + e.dv.x + e.dv.y + e.dv.z;
        if !sum.is_finite() || e.dt <= 0.0 {
            return Err(imu_field_error(e));
        }
        // The IMU's axes into the vehicle's (config::Mounting): Δθ^v = C_s^v Δθ^s, Δv alike.
        let rotated;
        let e = match &self.cfg.mounting.imu {
            None => e,
            Some(c) => {
                rotated = ImuEvent { dtheta: c * e.dtheta, dv: c * e.dv, ..*e };
                &rotated
            }
        };
        if let Inner::Aligning(a) = &mut self.inner {
            if e.t <= a.t_last {
                return Err(NavError::TimeOrder { what: "IMU sample", t: e.t, now: a.t_last });
            }
            if a.t_last.is_finite() && e.t - a.t_last > self.cfg.max_imu_gap {
                return Err(NavError::Gap { t: e.t, gap: e.t - a.t_last, max: self.cfg.max_imu_gap });
            }
            let begin = *a.t_begin.get_or_insert(e.t - e.dt);
            // Samples that end within the window (to half a sample) are the alignment's.
            if e.t <= begin + a.window + 0.5 * e.dt {
                a.sum_f += e.dv;
                a.sum_w += e.dtheta;
                a.moments.push(&(e.dv / e.dt), &(e.dtheta / e.dt));
                a.time += e.dt;
                a.samples += 1;
                a.t_last = e.t;
                a.counts.imu_alignment += 1;
                if let Some(o) = &mut a.oba {
                    o.imu(e.t, e.dt, &e.dtheta, &e.dv);
                }
                return Ok(());
            }
            // The window is over: align, start at its end, then take this sample.
            let start = if matches!(&self.inner, Inner::Aligning(a) if a.oba.is_some()) { self.finish_in_motion()? } else { self.finish_alignment()? };
            self.inner = start;
            if let Some(s) = self.smoothing {
                with_core!(&mut self.inner, c => c.enable_smoothing(s), _a => {});
            }
        }
        with_core!(&mut self.inner, c => c.imu(e), _a => unreachable!("aligned above"))
    }

    fn finish_alignment(&self) -> Result<Inner, NavError> {
        let Inner::Aligning(a) = &self.inner else { unreachable!() };
        if a.samples < 2 {
            return Err(NavError::Alignment(format!("the window of {} s holds {} IMU samples; at least 2 are needed", a.window, a.samples)));
        }
        let f = a.sum_f / a.time;
        let w = a.sum_w / a.time;
        let earth = self.cfg.earth.model();
        let g = earth.gravity(a.lat, -a.depth);
        let dt = a.time / a.samples as f64;
        crate::ins::alignment::check_window(&a.moments, &f, &w, dt, &self.cfg.imu, g, earth.rate(), a.lat, a.heading.is_none())
            .map_err(|m| NavError::Alignment(format!("over the first {} s: {m}", a.window)))?;
        let (c_bn, vel, lat, lon) = match a.heading {
            None => {
                let c = crate::ins::alignment::triad(&f, &w, a.lat).ok_or_else(|| NavError::Alignment("specific force and rate are parallel".into()))?;
                (c, Vector3::zeros(), a.lat, a.lon)
            }
            Some(h) => {
                let c = crate::ins::alignment::level(&f, h).ok_or_else(|| NavError::Alignment("no specific force to level with".into()))?;
                // The position at the window's end: moved on by the (steady) velocity.
                let vel = c * a.velocity_b;
                let h_geo = -a.depth;
                let lat = a.lat + vel.y * a.time / (earth.meridian_radius(a.lat) + h_geo);
                let lon = a.lon + vel.x * a.time / ((earth.transverse_radius(a.lat) + h_geo) * a.lat.cos());
                (c, vel, lat, lon)
            }
        };
        let nav = NavState { lat, lon, h: -a.depth, vel, c_bn };
        let mut inner = Self::core(&self.cfg, a.t_last, &nav, w, a.counts)?;
        // Aids after the window's end wait for the IMU to reach them, as any later aid does.
        with_core!(&mut inner, c => {
            for p in &a.early {
                c.last_aid_t = c.last_aid_t.max(p.t());
                c.queue.push_back(*p);
            }
        }, _a => {});
        Ok(inner)
    }

    /// The end of an in-motion alignment (crate::ins::oba): the solution, refused when it
    /// cannot be formed or its heading σ is beyond the limit; the engine starts with P₀'s
    /// heading and tilt σ from it.
    fn finish_in_motion(&mut self) -> Result<Inner, NavError> {
        let Inner::Aligning(a) = &self.inner else { unreachable!() };
        let Some(o) = &a.oba else { unreachable!() };
        let earth = self.cfg.earth.model();
        let d = &self.cfg.dvl;
        let mis = if self.cfg.filter.layout.dvl_misalignment.is_some() { self.cfg.filter.misalignment_sigma } else { 0.0 };
        let errors = crate::ins::oba::AlignmentErrors::white(&self.cfg.imu, d.noise_sigma).with_dvl(d.scale_sigma, d.offset_sigma, d.offset_time, d.drift_sigma, d.drift_time).with_misalignment(mis);
        let sol = o.solve(earth.as_ref(), &errors).ok_or_else(|| {
            NavError::Alignment(format!(
                "in-motion alignment over the first {} s: {} DVL pings with bottom lock and {} IMU samples; at least 3 pings and a vehicle that is not in free fall are needed",
                a.window,
                o.pings(),
                a.samples
            ))
        })?;
        if !(sol.sigma_heading <= crate::ins::oba::MAX_IN_MOTION_HEADING_SIGMA) {
            return Err(NavError::Alignment(format!(
                "in-motion alignment over the first {} s: with the declared gyro the heading would be {:.1}° (1σ) wrong (the heading comes from the Earth rate, crate::ins::oba): give the heading (`start.heading`)",
                a.window,
                sol.sigma_heading.to_degrees()
            )));
        }
        let mut cfg = self.cfg.clone();
        cfg.initial.heading = sol.sigma_heading;
        cfg.initial.tilt = sol.sigma_tilt;
        let (lat, lon, h) = a.hand_over.unwrap_or((sol.lat, sol.lon, sol.h));
        let nav = NavState { lat, lon, h, vel: sol.vel, c_bn: sol.c_bn };
        let mut inner = Self::core(&cfg, a.t_last, &nav, o.last_rate(), a.counts)?;
        with_core!(&mut inner, c => {
            for p in &a.early {
                c.last_aid_t = c.last_aid_t.max(p.t());
                c.queue.push_back(*p);
            }
        }, _a => {});
        self.in_motion = Some(sol);
        Ok(inner)
    }

    /// During an in-motion alignment ([`Start::InMotion`]): start the navigation at the
    /// window's end from this position (latitude, longitude in rad, height in m) instead of
    /// the one the alignment dead-reckons over the window; attitude, velocity and their σ stay
    /// the alignment's. For a simulation, which knows the truth at the window's end
    /// (`auvnav simulate` starts from it plus the drawn `[initial] position` error). An error
    /// for another start, once the navigation has started, or for a position that is not
    /// finite or beyond a pole.
    pub fn set_in_motion_position(&mut self, lat: f64, lon: f64, h: f64) -> Result<(), NavError> {
        let Inner::Aligning(a) = &mut self.inner else {
            return Err(NavError::Alignment("set_in_motion_position: the navigation has already started".into()));
        };
        if a.oba.is_none() {
            return Err(NavError::Alignment("set_in_motion_position: only for an in-motion start (Start::InMotion)".into()));
        }
        if !(lat.abs() <= std::f64::consts::FRAC_PI_2 && lon.is_finite() && h.is_finite()) {
            return Err(NavError::NonFinite { what: "in-motion hand-over position", t: a.t_last, field: "lat/lon/h" });
        }
        a.hand_over = Some((lat, lon, h));
        Ok(())
    }

    /// What the in-motion alignment found ([`Start::InMotion`]), once the navigation has
    /// started; None for the other starts.
    pub fn in_motion_alignment(&self) -> Option<&crate::ins::oba::InMotionSolution> {
        self.in_motion.as_ref()
    }

    /// During the alignment: an aid inside the window is not used (counted); one after the
    /// window's end waits for the navigation to start. Returns whether the event was taken.
    fn aiding_during_alignment(&mut self, p: Pending) -> Result<bool, NavError> {
        let Inner::Aligning(a) = &mut self.inner else { return Ok(false) };
        let t = p.t();
        if !t.is_finite() {
            return Err(NavError::NonFinite { what: p.what(), t, field: "t" });
        }
        if let Some(last) = a.early.last().map(Pending::t) {
            if t < last - TIME_TOL {
                return Err(NavError::TimeOrder { what: p.what(), t, now: last });
            }
        }
        match a.t_begin {
            Some(b) if t > b + a.window + TIME_TOL => {
                if a.early.len() >= QUEUE_CAP {
                    return Err(NavError::QueueFull { what: p.what(), t });
                }
                a.early.push(p);
            }
            _ => match p {
                Pending::Dvl(d) => match (&mut a.oba, d.velocity) {
                    (Some(o), Some(v)) => {
                        if o.dvl(t, &v) {
                            a.counts.dvl_alignment += 1;
                        } else {
                            a.counts.dvl_unused += 1;
                        }
                    }
                    (Some(_), None) => a.counts.dvl_no_lock += 1,
                    _ => a.counts.dvl_unused += 1,
                },
                Pending::Depth(_) => a.counts.depth_unused += 1,
                Pending::Fix(_) => a.counts.fix_unused += 1,
                Pending::Range(_) => a.counts.range_unused += 1,
                Pending::Heading(_) => a.counts.heading_unused += 1,
                Pending::Tick(_) => a.counts.ticks += 1,
                Pending::Beams(_) => a.counts.dvl_beam_unused += 1,
                Pending::Water(_) => {
                    a.counts.dvl_unused += 1;
                    if a.oba.is_some() {
                        a.counts.dvl_water_alignment_unused += 1;
                    }
                }
                Pending::WaterBeams(_) => {
                    a.counts.dvl_beam_unused += 1;
                    if a.oba.is_some() {
                        a.counts.dvl_water_alignment_unused += 1;
                    }
                }
            },
        }
        Ok(true)
    }

    /// A DVL ping.
    pub fn dvl(&mut self, e: &DvlEvent) -> Result<(), NavError> {
        self.dvl_ping(e, "DVL ping", Pending::Dvl)
    }

    /// A DVL water-track ping (crate::aiding::dvl, "Water track"): the velocity through the
    /// water in the DVL frame. Refused (a configuration error) unless the configuration has
    /// `[dvl.water_track]` and the state block `current` (crate::nav::layout).
    pub fn dvl_water(&mut self, e: &DvlEvent) -> Result<(), NavError> {
        self.water_track_ready()?;
        self.dvl_ping(e, "DVL water-track ping", Pending::Water)
    }

    /// A bottom- or water-track ping (`pending` says which): the DVL's axes into the
    /// vehicle's, v^v = C_d^v v^d, R^v = C_d^v R^d C_d^vᵀ; values and covariance checked.
    fn dvl_ping(&mut self, e: &DvlEvent, what: &'static str, pending: fn(DvlEvent) -> Pending) -> Result<(), NavError> {
        let rotated;
        let e = match &self.cfg.mounting.dvl {
            None => e,
            Some(c) => {
                rotated = DvlEvent { velocity: e.velocity.map(|v| c * v), covariance: e.covariance.map(|r| c * r * c.transpose()), ..*e };
                &rotated
            }
        };
        if let Some(v) = &e.velocity {
            check_vec(what, e.t, "velocity", v.as_slice())?;
        }
        if let Some(c) = &e.covariance {
            check_vec(what, e.t, "covariance", c.as_slice())?;
            let sym = (c - c.transpose()).abs().max() <= 1e-9 * c.abs().max();
            if !sym || c.cholesky().is_none() {
                return Err(NavError::Covariance { what, t: e.t });
            }
        }
        if self.aiding_during_alignment(pending(*e))? {
            return Ok(());
        }
        with_core!(&mut self.inner, c => c.aid(pending(*e)), _a => unreachable!())
    }

    /// Whether this configuration takes water-track pings ([`Navigator::dvl_water`]): the
    /// configuration error it refuses them with, naming what to add, else Ok.
    pub fn water_track_ready(&self) -> Result<(), NavError> {
        if self.cfg.water_track.is_none() || self.cfg.filter.layout.current.is_none() {
            return Err(NavError::Config("a water-track DVL ping needs `[dvl.water_track]` and the state block \"current\" in `filter.states` (add \"current\" and `[filter.current]`)".into()));
        }
        Ok(())
    }

    /// The estimated ocean current ĉ (east, north, m/s) and its covariance (the current
    /// block's, crate::nav::layout); None without the block or before the engine starts.
    pub fn current(&self) -> Option<(Vector2<f64>, Matrix2<f64>)> {
        let at = self.cfg.filter.layout.current?;
        with_core!(&self.inner, c => {
            let p = c.covariance_now();
            Some((c.current, Matrix2::new(p[(at, at)], p[(at, at + 1)], p[(at + 1, at)], p[(at + 1, at + 1)])))
        }, _a => None)
    }

    /// A DVL ping used beam by beam (module docs, "Beams"): refused without `[dvl.beams]` in
    /// the configuration, with a non-finite beam velocity, or without any beam.
    pub fn dvl_beams(&mut self, e: &BeamsEvent) -> Result<(), NavError> {
        self.beams_ping(e, "DVL beams", Pending::Beams)
    }

    /// A water-track ping used beam by beam (crate::aiding::beams, "Water track"): refused as
    /// [`Navigator::dvl_beams`] is, and unless the configuration takes water track
    /// ([`Navigator::water_track_ready`]).
    pub fn dvl_water_beams(&mut self, e: &BeamsEvent) -> Result<(), NavError> {
        self.water_track_ready()?;
        self.beams_ping(e, "DVL water-track beams", Pending::WaterBeams)
    }

    /// A bottom- or water-track (`pending`) ping used beam by beam: its beams checked.
    fn beams_ping(&mut self, e: &BeamsEvent, what: &'static str, pending: fn(BeamsEvent) -> Pending) -> Result<(), NavError> {
        let Some(b) = &self.cfg.beams else {
            return Err(NavError::Config("beam velocities need the beam geometry: give `[dvl.beams]`".into()));
        };
        let n = b.directions.len();
        for (i, v) in e.beams.iter().enumerate() {
            match v {
                Some(v) if !v.is_finite() => return Err(NavError::NonFinite { what, t: e.t, field: "beams" }),
                Some(_) if i >= n => return Err(NavError::OutOfRange { what, t: e.t, field: "beams", value: (i + 1) as f64, range: "beam number ≤ `dvl.beams.count`" }),
                _ => {}
            }
        }
        if e.beams.iter().all(Option::is_none) {
            return Err(NavError::OutOfRange { what, t: e.t, field: "beams", value: 0.0, range: "at least one beam with lock" });
        }
        if self.aiding_during_alignment(pending(*e))? {
            return Ok(());
        }
        with_core!(&mut self.inner, c => c.aid(pending(*e)), _a => unreachable!())
    }

    /// A depth reading.
    pub fn depth(&mut self, e: &DepthEvent) -> Result<(), NavError> {
        check_vec("depth reading", e.t, "depth", &[e.depth])?;
        check_vec("depth reading", e.t, "sigma", &[e.sigma])?;
        if e.sigma < 0.0 {
            return Err(NavError::Negative { what: "depth reading", t: e.t, field: "sigma", value: e.sigma });
        }
        if self.aiding_during_alignment(Pending::Depth(*e))? {
            return Ok(());
        }
        with_core!(&mut self.inner, c => c.aid(Pending::Depth(*e)), _a => unreachable!())
    }

    /// A position fix.
    pub fn fix(&mut self, e: &FixEvent) -> Result<(), NavError> {
        check_vec("position fix", e.t, "lat/lon", &[e.lat, e.lon])?;
        check_vec("position fix", e.t, "covariance", e.covariance.as_slice())?;
        check_vec("position fix", e.t, "lever_arm", e.lever_arm.as_slice())?;
        let c = &e.covariance;
        if (c[(0, 1)] - c[(1, 0)]).abs() > 1e-9 * c.abs().max() || c.cholesky().is_none() {
            return Err(NavError::Covariance { what: "position fix", t: e.t });
        }
        if e.lat.abs() > std::f64::consts::FRAC_PI_2 {
            return Err(NavError::OutOfRange { what: "position fix", t: e.t, field: "lat", value: e.lat, range: "±π/2 rad" });
        }
        if self.aiding_during_alignment(Pending::Fix(*e))? {
            return Ok(());
        }
        with_core!(&mut self.inner, c => c.aid(Pending::Fix(*e)), _a => unreachable!())
    }

    /// A range to a beacon.
    pub fn range(&mut self, e: &RangeEvent) -> Result<(), NavError> {
        let what = "beacon range";
        check_vec(what, e.t, "range", &[e.range])?;
        check_vec(what, e.t, "sigma", &[e.sigma])?;
        check_vec(what, e.t, "beacon", &[e.beacon.lat, e.beacon.lon, e.beacon.depth])?;
        check_vec(what, e.t, "lever_arm", e.lever_arm.as_slice())?;
        if e.range < 0.0 {
            return Err(NavError::Negative { what, t: e.t, field: "range", value: e.range });
        }
        if e.sigma <= 0.0 {
            return Err(NavError::NotPositive { what, t: e.t, field: "sigma", value: e.sigma });
        }
        if e.beacon.lat.abs() > std::f64::consts::FRAC_PI_2 {
            return Err(NavError::OutOfRange { what, t: e.t, field: "beacon.lat", value: e.beacon.lat, range: "±π/2 rad" });
        }
        if self.aiding_during_alignment(Pending::Range(*e))? {
            return Ok(());
        }
        with_core!(&mut self.inner, c => c.aid(Pending::Range(*e)), _a => unreachable!())
    }

    /// A heading (compass, AHRS; module docs, "Headings").
    pub fn heading(&mut self, e: &HeadingEvent) -> Result<(), NavError> {
        let what = "heading";
        check_vec(what, e.t, "heading", &[e.heading])?;
        check_vec(what, e.t, "sigma", &[e.sigma])?;
        if e.sigma <= 0.0 {
            return Err(NavError::NotPositive { what, t: e.t, field: "sigma", value: e.sigma });
        }
        if self.aiding_during_alignment(Pending::Heading(*e))? {
            return Ok(());
        }
        with_core!(&mut self.inner, c => c.aid(Pending::Heading(*e)), _a => unreachable!())
    }

    /// A filter epoch without a measurement at time `t` (outages, dropouts).
    pub fn tick(&mut self, t: f64) -> Result<(), NavError> {
        if self.aiding_during_alignment(Pending::Tick(t))? {
            return Ok(());
        }
        with_core!(&mut self.inner, c => c.aid(Pending::Tick(t)), _a => unreachable!())
    }

    /// Mechanize an IMU sample still waiting for its pair (a single-sample update), so that
    /// the state reaches the last sample's time; for the end of a log.
    pub fn flush(&mut self) {
        with_core!(&mut self.inner, c => c.flush_half(), _a => {})
    }

    /// Take the update records produced since the last call (oldest first).
    pub fn take_records(&mut self) -> impl Iterator<Item = UpdateRecord> + '_ {
        let empty: &mut VecDeque<UpdateRecord> = match &mut self.inner {
            Inner::Aligning(_) => return None.into_iter().flatten(),
            Inner::S13(c) => &mut c.records,
            Inner::S16(c) => &mut c.records,
            Inner::S20(c) => &mut c.records,
            Inner::S28(c) => &mut c.records,
            Inner::W13(c) => &mut c.records,
            Inner::W16(c) => &mut c.records,
            Inner::W20(c) => &mut c.records,
            Inner::W28(c) => &mut c.records,
        };
        Some(empty.drain(..)).into_iter().flatten()
    }

    /// The local East/North tangent plane at the start position (the frame of the track's
    /// `east_m`/`north_m`).
    pub fn local_frame(&self) -> LocalFrame {
        LocalFrame::new(self.origin.0.to_degrees(), self.origin.1.to_degrees())
    }

    /// The most recent update record, if any is waiting.
    pub fn last_record(&self) -> Option<&UpdateRecord> {
        with_core!(&self.inner, c => c.records.back(), _a => None)
    }

    /// Counts of events by aid and outcome.
    pub fn counts(&self) -> AidCounts {
        with_core!(&self.inner, c => c.counts, a => a.counts)
    }

    /// Measurements waiting for the IMU to reach their time.
    pub fn pending(&self) -> usize {
        with_core!(&self.inner, c => c.queue.len() + usize::from(c.deferred.is_some()), _a => 0)
    }

    /// The solution at the mechanization's time (None during alignment).
    pub fn solution(&self) -> Option<Solution> {
        with_core!(&self.inner, c => Some(c.solution()), _a => None)
    }

    /// The navigation state alone (None during alignment).
    pub fn nav_state(&self) -> Option<NavState> {
        with_core!(&self.inner, c => Some(c.sd.nav_state()), _a => None)
    }

    /// The filter's covariance of (δL, δλ) at the last filter epoch, rad².
    pub fn position_covariance(&self) -> Option<Matrix2<f64>> {
        with_core!(&self.inner, c => Some(c.position_covariance()), _a => None)
    }

    /// The filter's covariance of (δL, δλ) (rad²) and variance of the heading error (rad²) at
    /// the last filter epoch, from one assembly of the covariance.
    pub fn position_heading_covariance(&self) -> Option<(Matrix2<f64>, f64)> {
        with_core!(&self.inner, c => {
            let p = c.filter.covariance();
            Some((Matrix2::new(p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]), p[(idx::PHI_U, idx::PHI_U)]))
        }, _a => None)
    }

    /// The filter's variance of the heading error at the last filter epoch, rad².
    pub fn heading_variance(&self) -> Option<f64> {
        with_core!(&self.inner, c => Some(c.heading_variance()), _a => None)
    }

    /// Each estimated calibration of a named `filter.states` layout with its 1σ, in user
    /// units (crate::nav::layout); None before the start and for a 13/16-state count.
    pub fn calibration(&self) -> Option<Vec<CalibrationEstimate>> {
        if !self.cfg.filter.layout.named {
            return None;
        }
        with_core!(&self.inner, c => Some(c.calibration()), _a => None)
    }

    /// The true-minus-nothing sensor corrections fed back so far (gyro drift, accelerometer
    /// bias, DVL errors).
    pub fn corrections(&self) -> Option<Corrections> {
        with_core!(&self.inner, c => Some(c.corr), _a => None)
    }

    /// The configuration.
    pub fn config(&self) -> &NavConfig {
        &self.cfg
    }

    /// Diagnostic (simulation only): linearise the next epoch's A and H at a supplied state
    /// (the truth) instead of the estimate, as the linear covariance analysis does.
    #[doc(hidden)]
    pub fn set_linearisation(&mut self, l: Option<Linearisation>) {
        with_core!(&mut self.inner, c => c.oracle = l, _a => {})
    }

    /// Diagnostic: the velocity the last DVL ping's attitude columns were linearised at (a
    /// named layout: [`attitude_linearisation_velocity`]); None before any such ping, for the
    /// count layouts, and during an alignment.
    #[doc(hidden)]
    pub fn attitude_linearisation(&self) -> Option<Vector3<f64>> {
        with_core!(&self.inner, c => c.att_lin, _a => None)
    }

    /// Diagnostic: the time-offset block's linearisation at the last whole-velocity DVL ping
    /// (bottom or water track; crate::aiding::dvl, "Clock offset"): the body-frame rate ā,
    /// m/s² (the interval-mean head-velocity rate, or the instantaneous one at the first ping
    /// and after a gap), the H column H_δτ = (C_b^n ā)_{E,N}, and the estimate δt̂, s, the
    /// prediction carried (v_used = ṽ_b + δt̂ ā, before this ping's update). None without the
    /// block, before such a ping, and during an alignment.
    #[doc(hidden)]
    pub fn time_offset_linearisation(&self) -> Option<(Vector3<f64>, Vector2<f64>, f64)> {
        with_core!(&self.inner, c => c.tau_lin, _a => None)
    }

    /// Diagnostic: the specific force in the navigation frame the truth implies at `nav`.
    #[doc(hidden)]
    pub fn truth_force(&self, nav: &NavState) -> Vector3<f64> {
        specific_force_n(self.cfg.earth.model().as_ref(), nav, &Vector3::zeros())
    }
}
