//! Per-beam DVL updates: when fewer beams than a three-dimensional velocity needs have bottom
//! lock, the beams that do are used one by one, each along its own direction, instead of the
//! ping being dropped.
//!
//! ## Janus geometry (the `[dvl.beams]` table)
//! A Janus DVL has four beams tilted by the beam angle θ from the head's axis. In the
//! transducer frame d (x right, y forward, z up, as the rest of the crate; a down-looking
//! head) beam i points along
//!
//!   u_i = (k sin θ sin α_i, k sin θ cos α_i, −cos θ),
//!
//! with α_i its azimuth, clockwise from the forward axis seen from above, and k = +1 for a
//! convex head, −1 for a concave one (the beams cross in front of a concave head, so each
//! looks to the opposite side: the horizontal component flips, RDI's c = ±1).
//! `layout = "rdi"` (default) is Teledyne RDI's numbering: beams 1, 2, 3, 4 at α = 270°,
//! 90°, 0°, 180° (beam 3 forward, beam 1 to the left for a convex head), so that RDI's
//! beam → instrument matrix (Teledyne RDI, *ADCP Coordinate Transformation*, P/N
//! 951-6079-00, 2010, § 4; with a = 1/(2 sin θ), b = 1/(4 cos θ), c = ±1:
//! x = c a (b₁ − b₂), y = c a (b₄ − b₃), z = b (b₁ + b₂ + b₃ + b₄)) inverts it; the same
//! azimuths are the USGS `bm2xyze` default for the RDI convention ("beams pointed downwards
//! 20 degrees from vertical, at azimuths of [270 90 0 180]"), and crate::formats::pd0::transform
//! uses them. `layout = "sequential"` numbers the beams around the head, beam i at
//! α₁ + (i − 1)·360°/count. `azimuth` turns the whole pattern clockwise (for `sequential` it is
//! α₁). The test `rdi_matrix_is_least_squares_of_the_geometry` (tests/beams.rs) checks the
//! geometry against RDI's matrix.
//!
//! Sign. A beam velocity is positive towards the transducer for the bottom's apparent motion
//! (RDI's sign), i.e. it is the projection of the transducer head's own velocity over the
//! ground on the beam's pointing direction, m_i = u_i · v^d (the CSV log's `beam1 … beam4`,
//! docs/formats.md). RDI's matrix applied to the m_i gives the bottom's velocity relative to
//! the instrument, −v^d.
//!
//! ## The measurement model
//! The DVL errors of the seed (crate::aiding::dvl) act on the horizontal ground speed V and
//! drift angle Δ of the head velocity in the body frame, v′_xy = (1 + δK) V (sin Δ′, cos Δ′)
//! + δV_d (sin Δ′, cos Δ′) with Δ′ = Δ + δΔ, and v′_z = (1 + δK) v_z. A single beam cannot be
//! corrected backwards (V and Δ need the whole vector), so the model runs forwards: from the
//! computed state the predicted head velocity is
//!
//!   v̂^b = Ĉ_n^b v̂^n + ω_eb^b × l,   ω_eb^b = ω_ib^b − Ĉ_n^b ω_ie^n,
//!
//! the estimated DVL errors (the corrections δV̂_d, δΔ̂, δK̂) are applied to it as above, and
//! the predicted beam velocity is m̂_i = u_i^b · v̂′ (u_i^b = C_d^b u_i, the mounting rotation
//! of crate::nav::config::Mounting). The innovation is z_i = m̂_i − m_i, and to first order in
//! the error state (Ĉ_n^b = C_n^b (I + [φ×]), v̂^n = v^n + δv^n):
//!
//!   H_i\[δV_E, δV_N\] = (g_iᵀ C_n^b)_{E,N},  H_i\[φ\] = −g_iᵀ (C_n^b [v^n×] + [l×] C_n^b [ω_ie^n×]),
//!   H_i\[δV_d\] = −u_i · (sin Δ′, cos Δ′, 0),  H_i\[δΔ\] = −u_i · (G cos Δ′, −G sin Δ′, 0),
//!   H_i\[δK\] = −u_i · (V sin Δ′, V cos Δ′, v_z),
//!
//! where g_i = Jᵀ u_i^b is the beam direction pulled back through the Jacobian J of the
//! error function v ↦ v′ at the predicted velocity (J = I when the corrections are zero) and
//! G = (1 + δK̂) V + δV̂_d. The DVL states are the truth's errors minus the estimated ones
//! (crate::nav::model::feedback adds them to the corrections), so they enter with a minus
//! sign: the measurement carries the true errors, the prediction the estimated ones. The test
//! `beam_jacobian_matches_finite_differences` differentiates m̂_i numerically along every
//! error state.
//!
//! ## The vertical channel
//! The seed's error model has no vertical velocity state: the depth sensor's damping loop
//! holds the vertical channel (crate::ins::strapdown::Strapdown::damp_vertical). A beam is
//! tilted only θ from the vertical, so its measurement is dominated by v_U: the vertical
//! velocity error δV_U enters beam i with the weight a_i = u_i^bᵀ C_n^b e_U (≈ −cos θ level),
//! the same δV_U for every beam of a ping. Its size is the damping loop's steady state, a
//! second-order loop ė_h = e_v − k₁(e_h − n), ė_v = b_z − k₂(e_h − n) with k₁ = 2/τ,
//! k₂ = 1/τ² (τ the loop's time constant), driven by the depth noise n (white, density
//! σ_d² T_d for readings every T_d) and the vertical accelerometer error b_z: the steady-state
//! Lyapunov equation A P + P Aᵀ + B q Bᵀ = 0 gives for the depth noise (B = (k₁, k₂))
//! σ_v² = σ_d² T_d k₂²/(2k₁) = σ_d² T_d/(4τ³), for a white accelerometer noise of density σ_a²
//! (B = (0, 1)) σ_v² = σ_a² (k₁ + k₂/k₁)/(2k₂) = 5τσ_a²/4, and a constant b_z leaves
//! e_v = k₁ b_z/k₂ = 2τ b_z, so
//!
//!   σ_U² = σ_d² T_d / (4 τ³) + 5 τ σ_a² / 4 + (2 τ σ_bz)²,
//!
//! with σ_bz² the accelerometer's bias² + Markov σ² + (scale factor · g)² ([`vertical_velocity_sigma`];
//! the test `vertical_sigma_matches_the_damping_loop` runs the loop with each part). The last
//! term dominates: a navigation-grade accelerometer's 50 ppm scale factor on 1 g is 0.5 mg,
//! and 2τ · 0.5 mg = 0.02 m/s at τ = 20 s — twice a beam's noise, and constant over a run.
//!
//! A constant cannot be a white noise: inflating R by σ_U² a aᵀ lets the filter average it
//! down ping after ping, and a 0.02 m/s vertical error read as horizontal velocity through a
//! 30° beam (cot θ = 1.7) is 7 m over a 200 s stretch (the first version of this module did
//! that: NEES 14 instead of 2 on `scenarios/beam-dropouts.toml`). So the default,
//! `vertical = "eliminate"`, removes the vertical direction from the measurement: with
//! n = a/|a| and Q (k × (k − 1)) an orthonormal basis of the complement of n (the first k − 1
//! columns of the Householder reflection taking n to the last axis), the update uses
//! z′ = Qᵀ z, H′ = Qᵀ H, R′ = σ_b² I (Qᵀ a = 0: δV_U drops out exactly, for any attitude).
//! Two beams give one component (their difference), a single beam none (such a ping is
//! dropped, [`BeamsModel::classify`]). `vertical = "inflate"` keeps all k components with
//! R = σ_b² I + σ_U² a aᵀ (σ_U = `vertical_sigma`, or the formula above) for a vertical channel
//! whose error is white at the ping interval.
//!
//! ## Water track
//! A water-tracking DVL (crate::aiding::dvl, "Water track") measures each beam against the
//! water layer: m_i = u_i · v′ with v the head's velocity through the water, C_n^b (v^n − c)
//! + ω_eb^b × l (c = (c_E, c_N, 0) the ocean current). The prediction is the bottom-track one
//! at the velocity through the water, v̂^n − ĉ ([`water_beam_innovation`]): the velocity,
//! attitude and DVL-error rows above are evaluated there (the attitude row's [v^n×] becomes
//! [(v^n − c)×]), and since v^n and c enter only as v^n − c,
//!
//!   H_i\[δc_E, δc_N\] = −H_i\[δV_E, δV_N\] = −(g_iᵀ C_n^b)_{E,N}
//!
//! ([`current_columns`]; the beam direction row times −C on the current states, as the
//! three-dimensional water-track H is −I there), with δc = ĉ − c the current states
//! (crate::nav::layout, "Ocean current"). The vertical is eliminated or inflated as for bottom
//! track (the current is horizontal: a_i is unchanged), and a water-track beam's 1σ is the
//! water track's `noise_sigma` (the same σ_w per beam as per axis of a water-track velocity:
//! a model choice; the simulation draws the beams with it). The test
//! `water_beam_jacobian_matches_finite_differences` (tests/beams.rs) differentiates the
//! prediction along every state, the current's included.
//!
//! ## Calibration states
//! With the blocks `dvl_misalignment` and `time_offset` in `filter.states` (crate::nav::layout)
//! the prediction carries the engine's estimates of the mounting misalignment m̂ and of the
//! DVL–IMU clock offset δt̂, which the whole-velocity update applies to the measured velocity
//! (crate::aiding::dvl, "Clock offset"; crate::nav::layout, "The DVL mounting"), forwards:
//!
//!   ŵ = v̂_h − δt̂ ā,   ŵ^d = exp(−[m̂×]) ŵ,   v̂′ = E(ŵ^d),   m̂_i = u_i^b · v̂′,
//!
//! with v̂_h = Ĉ_n^b v̂^n + ω_eb^b × l the predicted head velocity above, E the seed's errors of
//! "The measurement model" (now at ŵ^d: V, Δ′, G and J are those of ŵ^d), and ā the head
//! velocity's rate in body axes that the whole-velocity update uses — its mean over the last
//! ping interval from the mechanization, the instantaneous rate from the navigation equations at
//! the first ping and after a 30 s gap (crate::aiding::dvl, "Clock offset"), held for the ping
//! ([`BeamClock`]; without the block there is no clock and ŵ = v̂_h). The truth's beams are
//! m_i = u_i^b · E(exp(−[m×]) v_h(t − δt)) + n_i (crate::sim::sensors: the beams are fixed to
//! the head; a late DVL reports the truth of t − δt), and the states are the residuals
//! δm = m − m̂ and δτ = δt − δt̂ (fed back as m̂ += δm̂, δt̂ += δτ̂). To first order, with
//! v_h(t − δt) ≈ v_h(t) − δt a_b and J_l the left Jacobian of SO(3),
//!
//!   exp(−[(m̂ + δm)×]) w = ŵ^d + [ŵ^d×] J_l(−m̂) δm,   v_h(t − δt̂ − δτ) = ŵ − δτ ā,
//!
//!   J_l(θ) = I + (1 − cos|θ|)/|θ|² [θ×] + (|θ| − sin|θ|)/|θ|³ [θ×]²,
//!
//! and since z_i = m̂_i − m_i takes the measured side with a minus,
//!
//!   H_i\[δm\] = −g_iᵀ [ŵ^d×] J_l(−m̂),   H_i\[δτ\] = +g_iᵀ exp(−[m̂×]) ā,
//!
//! g_i = Jᵀ u_i^b (in DVL axes). The seed columns change only by the rotation: g_i is pulled
//! back to the body axes, g_i^b = exp(−[m̂×])ᵀ g_i, in the velocity, attitude and vertical rows
//! (the same rows, bit for bit, while m̂ = 0). These are the whole-velocity rows projected on
//! the beam: there the engine resolves v_head + [v_head×] δm − δτ ā (to first order), and
//! z = V_SINS − C_b^n v gives H_δm = −(C_b^n [v_head×])_{E,N}, H_δτ = +(C_b^n ā)_{E,N}; here
//! the same three-vector Jacobians, [ŵ^d×] and −ā, with the same minus, are projected on the
//! beam direction pulled back through the seed's errors, g_i, instead of resolved by C_b^n. What
//! differs is second order: the whole-velocity H takes J_l = I (its relative error |m̂|/2, 0.4 %
//! at 0.5°) and neglects the seed's errors and the misalignment acting on δt̂ ā, which the
//! forward model carries; both neglect ā's own error (δt̂ times the INS velocity-rate error) and
//! ā's lag of half a ping interval. With the vertical eliminated the columns are projected by
//! Qᵀ with the rest of H (Q depends on the prediction only). The columns are at the predicted
//! velocity, except the seed's DVL-error columns in the named layouts ("The held velocity"
//! below). The misalignment's stay at the prediction, where the whole-velocity update takes
//! them at the measured velocity: their fluctuation with the INS velocity is about
//! perpendicular to what it moves in z (for δm_z, (δv × g_i)_z against g_i · δv, zero for a
//! horizontally isotropic δv), and over the 32 runs of
//! `per_beam_misalignment_against_whole_velocity_on_the_same_runs` (tests/beams_calibration.rs)
//! the per-beam yaw estimate is not biased against the whole-velocity one (Σ(e/σ)² 38.5 vs
//! 48.7; paired mean difference of e/σ +0.17 ± 0.10; both means, −0.52 and −0.69, are the
//! prior's pull of a fixed 0.5° truth, −σ m/σ_p² a run). At the held velocity instead they
//! were worse where the speed changes within the 30-ping mean (scenarios/time-offset.toml's
//! ±1 m/s in 10 s with a yaw misalignment: Σ(e/σ)² 21.8 → 82.1, outside 15.1 … 56.3; the
//! held velocity lags the speed, the columns' gain with it). Observability is that of the
//! whole-velocity update: δm_z through the turns, δm_x, δm_y through the vertical velocity
//! (climbs and dives), δτ through the accelerations. The test
//! `calibration_columns_match_finite_differences_of_the_beam_model` differentiates a nonlinear
//! beam model of the truth (a curved velocity in time, exp(−[m×]), the errors forwards) in m and
//! δt, at m̂ = 0 and m̂ ≈ 0.5°.
//!
//! ## The held velocity
//! In the named layouts the columns δV_d, δΔ and δK (V, Δ′, G and v_z in "The measurement
//! model") are evaluated at the navigator's held body-frame head velocity, turned into the DVL
//! axes by exp(−[m̂×]), not at the prediction ŵ^d; J, g_i and so the velocity, attitude,
//! misalignment and clock columns stay at the prediction. At the prediction the δK column
//! moves with the INS velocity's ping-to-ping fluctuation, which after feedback is the DVL
//! noise of the previous pings, and z is correlated with that same fluctuation: each ping
//! pushed δK̂ the same way (docs/calibration.md, "The DVL scale bias"; over 32 runs in which
//! every ping is a per-beam update Σ(e/σ)² 61.5, mean e/σ −0.73, above the 99 % χ²(32)
//! interval 15.1 … 56.3). The held velocity is the whole-velocity update's
//! (crate::nav::navigator, "DVL linearisation points": re-taken when the 30-ping running mean
//! moves by 2 cm/s; one state for both kinds of ping, restarted at a switch between bottom and
//! water track), fed here by the INS's head velocity v̂_h (through the water, C_n^b (v̂^n − ĉ)
//! + ω_eb^b × l, in water track) since a per-beam ping has no velocity of its own; a
//! whole-velocity ping feeds it its measured velocity. The mean over 30 pings and the 2 cm/s
//! hold take out the fluctuation (the same runs: 43.6, −0.03; the whole-velocity update 45.2,
//! +0.00; tests/beams_calibration.rs, `per_beam_misalignment_is_estimated_within_its_sigma`,
//! which asserts it, and `diagnostic_per_beam_scale`). [`beam_innovation`] takes the held
//! velocity as an argument (None: at the prediction, the count layouts and the oracle's
//! linearisation); the finite-difference tests pass the prediction's own velocity, at which
//! the columns are the derivatives.
//!
//! ## When per-beam updates apply
//! With `min_beams_for_3d` (default 3) or more beams locked the DVL's own velocity (a 3- or
//! 4-beam solution) is used as before; with at least one but fewer, and `per_beam = true`
//! (default), the locked beams make one per-beam update (crate::nav::Navigator::dvl_beams);
//! with `per_beam = false` such a ping is dropped (no bottom lock), the behaviour without
//! this module. Every ping is counted either way (crate::nav::AidCounts). The same holds in
//! water track (crate::nav::Navigator::dvl_water_beams, counted among the per-beam pings and
//! in `dvl_water_beam_updated`).

use crate::aiding::depth::DepthModel;
use crate::earth::EarthModel;
use crate::error::{invalid, Result};
use crate::ins::corrections::Corrections;
use crate::ins::error_model::idx;
use crate::ins::imu_model::ImuModel;
use crate::ins::{earth_rate_n, skew, NavState};
use crate::math::units::{Angle, Dimensionless, Qty, Time, Velocity};
use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, Vector3};
use serde::Deserialize;

/// Most beams a DVL has here (a Janus head).
pub const MAX_BEAMS: usize = 4;

/// One `[[dvl.beams.outage]]` of a simulation: the listed beams (1-based) have no bottom lock
/// over [start, end).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeamOutageSpec {
    /// The beams lost (1 … count).
    pub beams: Vec<usize>,
    /// Start of the outage.
    pub start: Qty<Time>,
    /// Its end.
    pub end: Qty<Time>,
}

/// The `[dvl.beams]` table (module docs).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeamsSpec {
    /// Beam angle from the head's axis.
    pub angle: Qty<Angle>,
    /// Number of beams, 3 or 4 (default 4; `rdi` needs 4).
    pub count: Option<usize>,
    /// `rdi` (default: beams 1–4 at 270°, 90°, 0°, 180°) or `sequential`.
    pub layout: Option<String>,
    /// Rotation of the pattern, clockwise seen from above (for `sequential`: beam 1's azimuth).
    pub azimuth: Option<Qty<Angle>>,
    /// Convex head (default true); false: concave (horizontal components flipped).
    pub convex: Option<bool>,
    /// Fewest beams with lock for a three-dimensional velocity (default 3).
    pub min_beams_for_3d: Option<usize>,
    /// 1σ white noise of one beam velocity (default `dvl.noise_sigma`).
    pub sigma: Option<Qty<Velocity>>,
    /// `eliminate` (default: the vertical direction is removed from the beams) or `inflate`
    /// (R inflated by the vertical velocity error; module docs).
    pub vertical: Option<String>,
    /// With `vertical = "inflate"`: 1σ of the inertial vertical velocity error (default: the
    /// damping loop's, module docs).
    pub vertical_sigma: Option<Qty<Velocity>>,
    /// Use pings with too few beams beam by beam (default true); false drops them.
    pub per_beam: Option<bool>,
    /// Simulation only: probability that a beam has no lock on a ping.
    pub loss_probability: Option<Qty<Dimensionless>>,
    /// Simulation only: intervals in which given beams have no lock.
    #[serde(default, rename = "outage")]
    pub outages: Vec<BeamOutageSpec>,
}

/// The validated `[dvl.beams]` table, SI.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BeamsModel {
    /// Beam angle, rad.
    pub angle: f64,
    /// Beam pointing unit vectors in the transducer frame (right, forward, up), beam 1 first.
    pub directions: Vec<[f64; 3]>,
    /// Fewest locked beams for a three-dimensional velocity.
    pub min_beams_for_3d: usize,
    /// 1σ of one beam velocity, m/s.
    pub sigma: f64,
    /// Remove the vertical direction (true) or inflate R (false; module docs).
    pub eliminate_vertical: bool,
    /// 1σ of the vertical velocity error, m/s, with inflation (None: from the damping loop).
    pub vertical_sigma: Option<f64>,
    /// Per-beam updates on (else such pings are dropped).
    pub per_beam: bool,
    /// Simulation: per-beam, per-ping probability of no lock.
    pub loss_probability: f64,
    /// Simulation: (beam indices from 0, start, end) of the beam outages, s.
    pub outages: Vec<(Vec<usize>, f64, f64)>,
}

/// Beam pointing vectors of a Janus head (module docs): azimuths α_i (rad, clockwise from
/// forward), beam angle θ (rad), convex or concave.
pub fn janus_directions(azimuths: &[f64], theta: f64, convex: bool) -> Vec<Vector3<f64>> {
    let k = if convex { 1.0 } else { -1.0 };
    let (s, c) = theta.sin_cos();
    azimuths.iter().map(|a| Vector3::new(k * s * a.sin(), k * s * a.cos(), -c)).collect()
}

impl BeamsSpec {
    /// Validate, naming the key; `noise_sigma` is `dvl.noise_sigma` (the default beam σ).
    pub fn model(&self, noise_sigma: f64) -> Result<BeamsModel> {
        let theta = self.angle.si;
        if !(theta > 0.0 && theta < 80f64.to_radians()) {
            invalid!("dvl.beams.angle", "`dvl.beams.angle` must be between 0 and 80 deg, got {} deg", theta.to_degrees());
        }
        let count = self.count.unwrap_or(MAX_BEAMS);
        if !(3..=MAX_BEAMS).contains(&count) {
            invalid!("dvl.beams.count", "`dvl.beams.count` must be 3 or 4, got {count}");
        }
        let rot = self.azimuth.map(|q| q.si).unwrap_or(0.0);
        if !rot.is_finite() {
            invalid!("dvl.beams.azimuth", "`dvl.beams.azimuth` must be finite");
        }
        let azimuths: Vec<f64> = match self.layout.as_deref().unwrap_or("rdi") {
            "rdi" => {
                if count != 4 {
                    invalid!("dvl.beams.count", "`dvl.beams.count` = {count} needs `dvl.beams.layout = \"sequential\"` (the `rdi` layout has 4 beams)");
                }
                [270.0f64, 90.0, 0.0, 180.0].iter().map(|a| a.to_radians() + rot).collect()
            }
            "sequential" => (0..count).map(|i| rot + i as f64 * std::f64::consts::TAU / count as f64).collect(),
            other => invalid!("dvl.beams.layout", "`dvl.beams.layout` must be `rdi` or `sequential`, got `{other}`"),
        };
        let min = self.min_beams_for_3d.unwrap_or(3);
        if !(3..=count).contains(&min) {
            invalid!("dvl.beams.min_beams_for_3d", "`dvl.beams.min_beams_for_3d` must be 3 … {count} (a velocity needs three beams), got {min}");
        }
        let sigma = self.sigma.map(|q| q.si).unwrap_or(noise_sigma);
        if !(sigma > 0.0 && sigma.is_finite()) {
            invalid!("dvl.beams.sigma", "`dvl.beams.sigma` must be a positive velocity, got {sigma} m/s");
        }
        let eliminate_vertical = match self.vertical.as_deref().unwrap_or("eliminate") {
            "eliminate" => true,
            "inflate" => false,
            other => invalid!("dvl.beams.vertical", "`dvl.beams.vertical` must be `eliminate` or `inflate`, got `{other}`"),
        };
        if eliminate_vertical && self.vertical_sigma.is_some() {
            invalid!("dvl.beams.vertical_sigma", "`dvl.beams.vertical_sigma` applies only with `dvl.beams.vertical = \"inflate\"`");
        }
        let vertical_sigma = self.vertical_sigma.map(|q| q.si);
        if let Some(v) = vertical_sigma {
            if !(v >= 0.0 && v.is_finite()) {
                invalid!("dvl.beams.vertical_sigma", "`dvl.beams.vertical_sigma` must be a finite, non-negative velocity, got {v} m/s");
            }
        }
        let loss = self.loss_probability.map(|q| q.si).unwrap_or(0.0);
        if !(0.0..=1.0).contains(&loss) {
            invalid!("dvl.beams.loss_probability", "`dvl.beams.loss_probability` is a probability and must be within 0 … 1, got {loss}");
        }
        let mut outages = Vec::new();
        for (i, o) in self.outages.iter().enumerate() {
            if !(o.start.si >= 0.0 && o.end.si > o.start.si) {
                invalid!("dvl.beams.outage", "`[[dvl.beams.outage]]` {}: needs 0 ≤ start < end, got [{} s, {} s]", i + 1, o.start.si, o.end.si);
            }
            if o.beams.is_empty() || o.beams.iter().any(|&b| b == 0 || b > count) {
                invalid!("dvl.beams.outage", "`[[dvl.beams.outage]]` {}: `beams` must list beams 1 … {count}, got {:?}", i + 1, o.beams);
            }
            outages.push((o.beams.iter().map(|b| b - 1).collect(), o.start.si, o.end.si));
        }
        let dirs = janus_directions(&azimuths, theta, self.convex.unwrap_or(true));
        Ok(BeamsModel {
            angle: theta,
            directions: dirs.iter().map(|d| [d.x, d.y, d.z]).collect(),
            min_beams_for_3d: min,
            sigma,
            eliminate_vertical,
            vertical_sigma,
            per_beam: self.per_beam.unwrap_or(true),
            loss_probability: loss,
            outages,
        })
    }

    /// Whether a simulation-only key is given (a process configuration refuses them): its name.
    pub fn simulation_key(&self) -> Option<&'static str> {
        if self.loss_probability.is_some() {
            Some("dvl.beams.loss_probability")
        } else if !self.outages.is_empty() {
            Some("dvl.beams.outage")
        } else {
            None
        }
    }
}

/// What to do with a ping with `locked` beams of bottom lock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PingUse {
    /// Enough beams: the DVL's three-dimensional velocity.
    Velocity,
    /// Too few but enough for a per-beam update (two with the vertical eliminated, else one),
    /// per-beam updates on: the beams one by one.
    PerBeam,
    /// No beam, or too few with per-beam updates off: no bottom lock.
    Drop,
}

impl BeamsModel {
    /// The pointing vectors, transducer frame.
    pub fn directions_d(&self) -> Vec<Vector3<f64>> {
        self.directions.iter().map(|d| Vector3::from(*d)).collect()
    }

    /// How a ping with `locked` beams is used (module docs).
    pub fn classify(&self, locked: usize) -> PingUse {
        if locked >= self.min_beams_for_3d {
            PingUse::Velocity
        } else if locked >= self.min_per_beam() && self.per_beam {
            PingUse::PerBeam
        } else {
            PingUse::Drop
        }
    }

    /// Fewest beams a per-beam update needs: 2 with the vertical eliminated, else 1.
    pub fn min_per_beam(&self) -> usize {
        if self.eliminate_vertical {
            2
        } else {
            1
        }
    }

    /// The treatment of the vertical for [`beam_innovation`], `sigma_u` the σ_U of inflation.
    pub fn vertical_treatment(&self, sigma_u: f64) -> Vertical {
        if self.eliminate_vertical {
            Vertical::Eliminate
        } else {
            Vertical::Inflate(sigma_u)
        }
    }

    /// Whether beam `i` (from 0) is in a scheduled outage at `t`.
    pub fn beam_out(&self, i: usize, t: f64) -> bool {
        self.outages.iter().any(|(b, a, e)| t >= *a && t < *e && b.contains(&i))
    }

    /// σ_U (module docs): `vertical_sigma`, or the damping loop's steady state.
    pub fn vertical_sigma_for(&self, depth: &DepthModel, imu: &ImuModel) -> f64 {
        self.vertical_sigma.unwrap_or_else(|| vertical_velocity_sigma(depth, imu))
    }
}

/// The steady-state 1σ vertical velocity error of the depth damping loop (module docs):
/// σ_U² = σ_d² T_d/(4τ³) + 5τσ_a²/4 + (2τ σ_bz)², σ_a the accelerometer's white noise
/// density, σ_bz² = bias² + Markov σ² + (scale factor · g)² of the accelerometer.
pub fn vertical_velocity_sigma(depth: &DepthModel, imu: &ImuModel) -> f64 {
    let tau = depth.loop_time_constant;
    let white = depth.noise_sigma.powi(2) * depth.interval / (4.0 * tau.powi(3));
    let accel_white = 1.25 * tau * imu.accel.white.powi(2);
    let g = 9.80665;
    let bz2 = imu.accel.bias.powi(2) + imu.accel.markov_sigma.powi(2) + (imu.accel.scale_factor * g).powi(2);
    (white + accel_white + 4.0 * tau * tau * bz2).sqrt()
}

/// The seed's DVL errors applied forwards to a body-frame head velocity (module docs):
/// speed (1 + K) V + V_d, drift angle Δ + δΔ, vertical (1 + K) v_z.
pub fn apply_dvl_errors(v: &Vector3<f64>, offset: f64, drift: f64, scale: f64) -> Vector3<f64> {
    let speed = v.x.hypot(v.y);
    let dir = v.x.atan2(v.y) + drift;
    let ground = (1.0 + scale) * speed + offset;
    Vector3::new(ground * dir.sin(), ground * dir.cos(), (1.0 + scale) * v.z)
}

/// How the vertical velocity error is treated (module docs, "The vertical channel").
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Vertical {
    /// Remove the beams' common vertical direction (k − 1 components).
    Eliminate,
    /// Keep the k components, R inflated by σ_U² a aᵀ with this σ_U (m/s).
    Inflate(f64),
}

/// One ping's per-beam measurement, linearised at the current state.
#[derive(Debug, Clone, PartialEq)]
pub struct BeamMeasurement {
    /// Innovations z_i = m̂_i − m_i, m/s, one per locked beam.
    pub z: DVector<f64>,
    /// Jacobian with respect to the 13 error states (k × 13).
    pub h: DMatrix<f64>,
    /// Noise covariance σ_b² I + σ_U² a aᵀ (k × k), (m/s)².
    pub r: DMatrix<f64>,
    /// The columns of the misalignment block δm = m − m̂ (k × 3; module docs, "Calibration
    /// states"), whether or not the layout has the block.
    pub h_mis: DMatrix<f64>,
    /// The column of the clock-offset block δτ = δt − δt̂ (k; module docs, "Calibration
    /// states"); zero without a [`BeamClock`].
    pub h_tau: DVector<f64>,
}

/// The clock of a per-beam prediction (module docs, "Calibration states"): the estimated
/// DVL–IMU clock offset δt̂ and the head velocity's rate ā in body axes over which the
/// prediction is moved back to the time the ping describes, v̂_h − δt̂ ā.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamClock {
    /// The estimate δt̂, s (crate::aiding::dvl, "Clock offset").
    pub offset: f64,
    /// ā, body axes, m/s² (the engine's interval-mean rate of the head velocity).
    pub rate: Vector3<f64>,
}

/// J_l(θ), the left Jacobian of SO(3): d/dε exp([(θ + ε e)×]) = [(J_l(θ) e)×] exp([θ×])
/// (series below 1e-4 rad).
fn left_jacobian(theta: &Vector3<f64>) -> Matrix3<f64> {
    let a = theta.norm();
    let k = skew(theta);
    let (b, c) = if a < 1e-4 {
        (0.5 - a * a / 24.0, 1.0 / 6.0 - a * a / 120.0)
    } else {
        ((1.0 - a.cos()) / (a * a), (a - a.sin()) / (a * a * a))
    };
    Matrix3::identity() + b * k + c * k * k
}

/// The predicted beam velocities u_i^b · v̂′ of the computed state `nav` for every beam
/// direction `dirs_b` (body frame), with the current corrections `corr` (module docs).
pub fn predicted_beams(
    earth: &dyn EarthModel,
    nav: &NavState,
    dirs_b: &[Vector3<f64>],
    corr: &Corrections,
    w_ib_b: &Vector3<f64>,
    lever: &Vector3<f64>,
) -> Vec<f64> {
    let v = predicted_dvl_velocity(earth, nav, corr, w_ib_b, lever, None).0;
    let vp = apply_dvl_errors(&v, corr.dvl_offset, corr.drift_angle, corr.scale);
    dirs_b.iter().map(|u| u.dot(&vp)).collect()
}

/// The predicted velocity in DVL axes before the seed's errors, ŵ^d = exp(−[m̂×]) (v̂_h − δt̂ ā)
/// (module docs, "Calibration states"), and exp(−[m̂×]) (None while m̂ = 0: then ŵ^d is the
/// body-frame head velocity as it was before the block, to the bit).
fn predicted_dvl_velocity(
    earth: &dyn EarthModel,
    nav: &NavState,
    corr: &Corrections,
    w_ib_b: &Vector3<f64>,
    lever: &Vector3<f64>,
    clock: Option<BeamClock>,
) -> (Vector3<f64>, Option<Matrix3<f64>>) {
    let v = predicted_head_velocity(earth, nav, w_ib_b, lever);
    let v = match clock {
        Some(c) => v - c.offset * c.rate,
        None => v,
    };
    if corr.dvl_misalignment == Vector3::zeros() {
        (v, None)
    } else {
        let r = crate::ins::rot_exp(&(-corr.dvl_misalignment));
        (r * v, Some(r))
    }
}

fn predicted_head_velocity(earth: &dyn EarthModel, nav: &NavState, w_ib_b: &Vector3<f64>, lever: &Vector3<f64>) -> Vector3<f64> {
    let c_nb = nav.c_bn.transpose();
    let w_eb = w_ib_b - c_nb * earth_rate_n(earth, nav.lat);
    c_nb * nav.vel + w_eb.cross(lever)
}

/// The per-beam measurement (module docs) of the locked beams `beams` ((direction in the body
/// frame, measured velocity m/s)), beam σ `sigma`, the vertical treated as `vertical`. `held`:
/// the held body-frame head velocity at which the columns δV_d, δΔ, δK are evaluated (module
/// docs, "The held velocity"; turned into the DVL axes by exp(−[m̂×])), None: at the
/// prediction ŵ^d. None without a component (no beam; one beam with the vertical eliminated).
#[allow(clippy::too_many_arguments)]
pub fn beam_innovation(
    earth: &dyn EarthModel,
    nav: &NavState,
    beams: &[(Vector3<f64>, f64)],
    corr: &Corrections,
    w_ib_b: &Vector3<f64>,
    lever: &Vector3<f64>,
    sigma: f64,
    vertical: Vertical,
    clock: Option<BeamClock>,
    held: Option<Vector3<f64>>,
) -> Option<BeamMeasurement> {
    let k = beams.len();
    if k == 0 || (k == 1 && vertical == Vertical::Eliminate) {
        return None;
    }
    // ŵ^d: the head velocity moved back by δt̂ and turned into the DVL axes by m̂ (module
    // docs, "Calibration states"); the seed's errors act on it.
    let (v, rot) = predicted_dvl_velocity(earth, nav, corr, w_ib_b, lever, clock);
    let (off, drift, scale) = (corr.dvl_offset, corr.drift_angle, corr.scale);
    let vp = apply_dvl_errors(&v, off, drift, scale);
    // The Jacobian J of v ↦ v′ at v: horizontal part in polar form.
    let speed = v.x.hypot(v.y);
    let dir = v.x.atan2(v.y) + drift;
    let (sd, cd) = dir.sin_cos();
    let ground = (1.0 + scale) * speed + off;
    let mut j = Matrix3::zeros();
    if speed > 1e-9 {
        // ∂V/∂v = (v_x, v_y)/V, ∂Δ/∂v = (v_y, −v_x)/V².
        let (dvx, dvy) = (v.x / speed, v.y / speed);
        let (dax, day) = (v.y / (speed * speed), -v.x / (speed * speed));
        // v′_x = G sin Δ′, v′_y = G cos Δ′ with G = (1 + K) V + V_d.
        j[(0, 0)] = (1.0 + scale) * dvx * sd + ground * cd * dax;
        j[(0, 1)] = (1.0 + scale) * dvy * sd + ground * cd * day;
        j[(1, 0)] = (1.0 + scale) * dvx * cd - ground * sd * dax;
        j[(1, 1)] = (1.0 + scale) * dvy * cd - ground * sd * day;
    } else {
        j[(0, 0)] = 1.0 + scale;
        j[(1, 1)] = 1.0 + scale;
    }
    j[(2, 2)] = 1.0 + scale;
    let c_nb = nav.c_bn.transpose();
    // δv^b = C_n^b δv^n − C_n^b [v^n×] φ (the horizontal δv^n only), and the lever-arm term's
    // earth rate ω_eb = ω_ib − C_n^b ω_ie: δω_eb = C_n^b [ω_ie×] φ, δ(ω_eb × l) = −[l×] δω_eb.
    let w_ie = earth_rate_n(earth, nav.lat);
    let dv_dphi = -(c_nb * skew(&nav.vel)) - skew(lever) * c_nb * skew(&w_ie);
    // The DVL states enter as the difference true − estimated: the measurement carries the
    // true errors, the prediction the estimated ones, so ∂z/∂x = −∂v′/∂(error).
    // These three at the held velocity when given (module docs, "The held velocity").
    let (speed, sd, cd, ground, vz) = match held {
        Some(hv) => {
            let hv = match rot {
                Some(r) => r * hv,
                None => hv,
            };
            let s = hv.x.hypot(hv.y);
            let (sd, cd) = (hv.x.atan2(hv.y) + drift).sin_cos();
            (s, sd, cd, (1.0 + scale) * s + off, hv.z)
        }
        None => (speed, sd, cd, ground, v.z),
    };
    let dvp_doff = Vector3::new(sd, cd, 0.0);
    let dvp_ddrift = Vector3::new(ground * cd, -ground * sd, 0.0);
    let dvp_dscale = Vector3::new(speed * sd, speed * cd, vz);
    let up = c_nb * Vector3::z();
    // δm enters exp(−[(m̂ + δm)×]) = (I − [(J_l(−m̂) δm)×]) exp(−[m̂×]) to first order.
    let jl = left_jacobian(&(-corr.dvl_misalignment));
    let mut z = DVector::zeros(k);
    let mut h = DMatrix::zeros(k, 13);
    let mut h_mis = DMatrix::zeros(k, 3);
    let mut h_tau = DVector::zeros(k);
    let mut a = DVector::zeros(k);
    for (i, (u, m)) in beams.iter().enumerate() {
        z[i] = u.dot(&vp) - m;
        // g_i = Jᵀ u_i in DVL axes; pulled back to the body axes through exp(−[m̂×]).
        let g_d = j.transpose() * u;
        // H_i[δm] = −g_iᵀ [ŵ^d×] J_l(−m̂), i.e. the row J_lᵀ (ŵ^d × g_i).
        let row = jl.transpose() * v.cross(&g_d);
        for c in 0..3 {
            h_mis[(i, c)] = row[c];
        }
        let g = match rot {
            Some(r) => r.transpose() * g_d,
            None => g_d,
        };
        // H_i[δτ] = +g_iᵀ exp(−[m̂×]) ā.
        if let Some(c) = clock {
            h_tau[i] = g.dot(&c.rate);
        }
        let gn = c_nb.transpose() * g;
        h[(i, idx::VE)] = gn.x;
        h[(i, idx::VN)] = gn.y;
        let gp = dv_dphi.transpose() * g;
        for c in 0..3 {
            h[(i, idx::PHI_E + c)] = gp[c];
        }
        h[(i, idx::DVL_OFFSET)] = -u.dot(&dvp_doff);
        h[(i, idx::DRIFT_ANGLE)] = -u.dot(&dvp_ddrift);
        h[(i, idx::SCALE)] = -u.dot(&dvp_dscale);
        a[i] = g.dot(&up);
    }
    match vertical {
        Vertical::Inflate(sigma_u) => {
            let r = DMatrix::identity(k, k) * (sigma * sigma) + &a * a.transpose() * (sigma_u * sigma_u);
            Some(BeamMeasurement { z, h, r, h_mis, h_tau })
        }
        Vertical::Eliminate => {
            // Q: the first k − 1 columns of the Householder reflection I − 2wwᵀ/wᵀw,
            // w = n + sign(n_k) e_k, which maps n to ∓e_k: an orthonormal basis of the
            // complement of n that varies smoothly with n (n_k ≈ −cos θ/|a| keeps its sign).
            let n = a.normalize();
            let mut w = n.clone();
            w[k - 1] += n[k - 1].signum();
            let refl = DMatrix::identity(k, k) - &w * w.transpose() * (2.0 / w.norm_squared());
            let q = refl.columns(0, k - 1).into_owned();
            let qt = q.transpose();
            Some(BeamMeasurement { z: &qt * z, h: &qt * h, r: DMatrix::identity(k - 1, k - 1) * (sigma * sigma), h_mis: &qt * h_mis, h_tau: &qt * h_tau })
        }
    }
}

/// The per-beam water-track measurement (module docs, "Water track"): [`beam_innovation`] at
/// the velocity through the water v̂^n − ĉ, `current` the estimated ocean current ĉ (east,
/// north, m/s), `held` the held head velocity through the water. Its H has the 13 seed columns; the current columns are [`current_columns`].
#[allow(clippy::too_many_arguments)]
pub fn water_beam_innovation(
    earth: &dyn EarthModel,
    nav: &NavState,
    beams: &[(Vector3<f64>, f64)],
    corr: &Corrections,
    current: &nalgebra::Vector2<f64>,
    w_ib_b: &Vector3<f64>,
    lever: &Vector3<f64>,
    sigma: f64,
    vertical: Vertical,
    clock: Option<BeamClock>,
    held: Option<Vector3<f64>>,
) -> Option<BeamMeasurement> {
    let through_water = NavState { vel: nav.vel - Vector3::new(current.x, current.y, 0.0), ..*nav };
    beam_innovation(earth, &through_water, beams, corr, w_ib_b, lever, sigma, vertical, clock, held)
}

/// The current columns (δc_E, δc_N) of a per-beam water-track measurement `m` (module docs,
/// "Water track"): −H\[δV_E, δV_N\], k × 2 (whitened or eliminated alike: the columns are
/// linear in H's rows).
pub fn current_columns(m: &BeamMeasurement) -> DMatrix<f64> {
    DMatrix::from_fn(m.h.nrows(), 2, |i, j| -m.h[(i, if j == 0 { idx::VE } else { idx::VN })])
}

/// The 2 × 13 rows `i`, `i + 1` of a whitened measurement (the second zero past the end): the
/// navigator processes the k whitened components in pairs (module docs of crate::nav::navigator,
/// "Beams").
pub fn rows_pair(h: &DMatrix<f64>, z: &DVector<f64>, i: usize) -> (nalgebra::Vector2<f64>, SMatrix<f64, 2, 13>) {
    let mut hp = SMatrix::<f64, 2, 13>::zeros();
    let mut zp = nalgebra::Vector2::zeros();
    for r in 0..2 {
        if i + r < z.len() {
            zp[r] = z[i + r];
            for c in 0..13 {
                hp[(r, c)] = h[(i + r, c)];
            }
        }
    }
    (zp, hp)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::earth::Wgs84;
    use crate::ins::error_model::StateVector;
    use crate::ins::{dcm_from_euler, rot_exp};

    fn spec(text: &str) -> Result<BeamsModel> {
        let s: BeamsSpec = toml::from_str(text).map_err(|e| crate::error::Error::invalid("dvl.beams", e.to_string()))?;
        s.model(0.01)
    }

    /// The computed state for a true state and an error x (the filter's convention:
    /// v̂ = v + δv, Ĉ_b^n = (I − [φ×]) C_b^n).
    fn perturbed(truth: &NavState, x: &StateVector) -> NavState {
        let phi = Vector3::new(x[idx::PHI_E], x[idx::PHI_N], x[idx::PHI_U]);
        let vel = truth.vel + Vector3::new(x[idx::VE], x[idx::VN], 0.0);
        NavState { vel, c_bn: rot_exp(&(-phi)) * truth.c_bn, ..*truth }
    }

    /// H is the derivative of the nonlinear beam prediction: perturb the state along each error
    /// direction (velocity, attitude, and the DVL errors through the corrections: a residual
    /// error x of a DVL state is the truth's minus the estimate's, so the prediction with
    /// corrections c − x is what the state c + … predicts) and difference m̂_i − m_i.
    #[test]
    fn beam_jacobian_matches_finite_differences() {
        let lever = Vector3::new(0.3, 1.2, -0.4);
        let w = Vector3::new(0.01, -0.02, 0.05);
        let dirs = spec("angle = \"30 deg\"\nazimuth = \"10 deg\"").unwrap().directions_d();
        for (psi, pitch, roll, vel, corr) in [
            (0.4, 0.05, -0.1, Vector3::new(0.8, 1.3, 0.05), Corrections { dvl_offset: 0.01, drift_angle: 0.02, scale: 0.003, ..Default::default() }),
            (-2.0, -0.2, 0.3, Vector3::new(-1.5, 0.2, -0.1), Corrections::default()),
        ] {
            let truth = NavState { lat: 0.7, lon: 0.1, h: -50.0, vel, c_bn: dcm_from_euler(psi, pitch, roll) };
            let meas = predicted_beams(&Wgs84, &truth, &dirs, &corr, &w, &lever);
            let beams: Vec<_> = dirs.iter().cloned().zip(meas.iter().cloned()).collect();
            for vertical in [Vertical::Inflate(0.0), Vertical::Eliminate] {
            // The DVL-error columns at a given linearisation point: the prediction's own velocity.
            let held = predicted_head_velocity(&Wgs84, &truth, &w, &lever);
            let m = beam_innovation(&Wgs84, &truth, &beams, &corr, &w, &lever, 0.01, vertical, None, Some(held)).unwrap();
            assert!(m.z.norm() < 1e-12);
            assert_eq!(m.z.len(), if vertical == Vertical::Eliminate { 3 } else { 4 });
            let z = |x: &StateVector| {
                let c = Corrections { dvl_offset: corr.dvl_offset - x[idx::DVL_OFFSET], drift_angle: corr.drift_angle - x[idx::DRIFT_ANGLE], scale: corr.scale - x[idx::SCALE], ..corr };
                beam_innovation(&Wgs84, &perturbed(&truth, x), &beams, &c, &w, &lever, 0.01, vertical, None, None).unwrap().z
            };
            for jx in [idx::VE, idx::VN, idx::PHI_E, idx::PHI_N, idx::PHI_U, idx::DVL_OFFSET, idx::DRIFT_ANGLE, idx::SCALE] {
                let step = 1e-6;
                let mut x = StateVector::zeros();
                x[jx] = step;
                let fd = (z(&x) - z(&-x)) / (2.0 * step);
                for i in 0..m.z.len() {
                    assert!((fd[i] - m.h[(i, jx)]).abs() < 1e-7, "state {jx} beam {i}: FD {} vs H {}", fd[i], m.h[(i, jx)]);
                }
            }
            // Position and gyro states do not enter.
            for jx in [idx::LAT, idx::LON, idx::EPS_X, idx::EPS_Y, idx::EPS_Z] {
                assert!((0..m.z.len()).all(|i| m.h[(i, jx)].abs() < 1e-15));
            }
            }
            // Eliminated, a vertical velocity error leaves the innovation unchanged to first
            // order (it moves every beam by a_i δV_U, which Qᵀ removes; what remains is
            // second order in the tilt and the corrections); inflated, it moves it.
            let mut up = truth;
            up.vel.z += 0.05;
            let zi = |v| beam_innovation(&Wgs84, &up, &beams, &corr, &w, &lever, 0.01, v, None, None).unwrap().z.norm();
            let (e, i) = (zi(Vertical::Eliminate), zi(Vertical::Inflate(0.0)));
            assert!(e < 1e-3 * i && i > 0.01, "eliminated {e}, inflated {i}");
        }
    }

    /// The loop of crate::ins::strapdown::Strapdown::damp_vertical (Euler steps of the readings'
    /// interval), driven by white depth noise and a constant vertical accelerometer bias, has
    /// the vertical velocity spread of the closed form (module docs), each part alone.
    #[test]
    fn vertical_sigma_matches_the_damping_loop() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let depth = DepthModel { bias_sigma: 0.0, noise_sigma: 0.05, interval: 0.1, loop_time_constant: 10.0 };
        let (k1, k2) = (2.0 / depth.loop_time_constant, 1.0 / depth.loop_time_constant.powi(2));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut eh, mut ev) = (0.0f64, 0.0f64);
        let (mut s2, mut n) = (0.0, 0u64);
        let dt = depth.interval;
        for step in 0..2_000_000u64 {
            let noise: f64 = StandardNormal.sample(&mut rng);
            let e = eh - depth.noise_sigma * noise;
            eh += ev * dt - k1 * e * dt;
            ev -= k2 * e * dt;
            if step > 20_000 {
                s2 += ev * ev;
                n += 1;
            }
        }
        let sim = (s2 / n as f64).sqrt();
        let mut imu = ImuModel::PERFECT;
        let closed = vertical_velocity_sigma(&depth, &imu);
        assert!((sim / closed - 1.0).abs() < 0.05, "loop {sim} vs closed form {closed}");
        // White accelerometer noise of density σ_a: a step's velocity increment σ_a √dt.
        let sa = 1e-3;
        let (mut eh, mut ev) = (0.0f64, 0.0f64);
        let (mut s2, mut n) = (0.0, 0u64);
        for step in 0..2_000_000u64 {
            let a: f64 = StandardNormal.sample(&mut rng);
            let e = eh;
            eh += ev * dt - k1 * e * dt;
            ev += sa * dt.sqrt() * a - k2 * e * dt;
            if step > 20_000 {
                s2 += ev * ev;
                n += 1;
            }
        }
        let quiet = DepthModel { noise_sigma: 0.0, ..depth };
        imu.accel.white = sa;
        let sim = (s2 / n as f64).sqrt();
        let closed = vertical_velocity_sigma(&quiet, &imu);
        assert!((sim / closed - 1.0).abs() < 0.05, "accelerometer noise: loop {sim} vs closed form {closed}");
        imu.accel.white = 0.0;
        // A constant bias b: e_v → 2τ b.
        let b = 1e-3;
        let (mut eh, mut ev) = (0.0f64, 0.0f64);
        for _ in 0..100_000 {
            let e = eh;
            eh += ev * dt - k1 * e * dt;
            ev += b * dt - k2 * e * dt;
        }
        imu.accel.bias = b;
        assert!((ev / vertical_velocity_sigma(&quiet, &imu) - 1.0).abs() < 1e-3, "{ev}");
    }

    #[test]
    fn geometry_keys_are_checked_by_name() {
        for (text, key) in [
            ("angle = \"95 deg\"", "dvl.beams.angle"),
            ("angle = \"30 deg\"\ncount = 3", "dvl.beams.count"),
            ("angle = \"30 deg\"\nlayout = \"star\"", "dvl.beams.layout"),
            ("angle = \"30 deg\"\nmin_beams_for_3d = 2", "dvl.beams.min_beams_for_3d"),
            ("angle = \"30 deg\"\nsigma = \"0 m/s\"", "dvl.beams.sigma"),
            ("angle = \"30 deg\"\nloss_probability = 1.5", "dvl.beams.loss_probability"),
            ("angle = \"30 deg\"\n[[outage]]\nbeams = [5]\nstart = \"1 s\"\nend = \"2 s\"", "dvl.beams.outage"),
        ] {
            let e = spec(text).unwrap_err().to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
        let m = spec("angle = \"30 deg\"\ncount = 3\nlayout = \"sequential\"\nazimuth = \"45 deg\"").unwrap();
        assert_eq!(m.directions.len(), 3);
        // Unit vectors at 30° from the vertical, beam 1 at 45°.
        for d in m.directions_d() {
            assert!((d.norm() - 1.0).abs() < 1e-15 && (d.z + 30f64.to_radians().cos()).abs() < 1e-15);
        }
        let d1 = m.directions_d()[0];
        assert!((d1.x - d1.y).abs() < 1e-15 && d1.x > 0.0);
        assert_eq!(m.classify(3), PingUse::Velocity);
        assert_eq!(m.classify(2), PingUse::PerBeam);
        assert_eq!(m.classify(1), PingUse::Drop);
        assert_eq!(m.classify(0), PingUse::Drop);
        let inflate = spec("angle = \"30 deg\"\nvertical = \"inflate\"").unwrap();
        assert_eq!(inflate.classify(1), PingUse::PerBeam);
        assert!(spec("angle = \"30 deg\"\nvertical_sigma = \"0.01 m/s\"").unwrap_err().to_string().contains("dvl.beams.vertical_sigma"));
    }
}
