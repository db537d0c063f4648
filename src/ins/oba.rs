//! In-motion, DVL-aided alignment by optimisation (optimisation-based alignment, OBA): the
//! attitude of a vehicle under way, from any initial heading in [0°, 360°), out of the IMU
//! and the DVL's body-frame velocity over a window of the first minutes.
//!
//! ## The attitude split (Wu & Pan 2013; Silson 2011)
//! With r the body frame at the window's start and n0 the navigation frame (ENU) at the
//! window's start, both frozen in inertial space,
//!
//! C_b^n(t) = C_n0^n(t) · C_r^n0 · C_b^r(t),
//!
//! where C_b^r(t) comes from the gyros alone (Ċ_b^r = C_b^r [ω_ib^b ×], started at I),
//! C_n0^n(t) from the rotation of the navigation frame, ω_in^n = ω_ie^n + ω_en^n (Earth rate
//! and transport rate), and the constant C_r^n0 is the unknown: a single rotation, found
//! globally (no small-angle step, no initial guess), so any starting heading converges.
//!
//! ## The velocity equation in the body frame (needs no heading)
//! With v^n = C_b^n v^b and the ENU velocity equation
//! v̇^n = C_b^n f^b − (2ω_ie^n + ω_en^n) × v^n + g^n, the body-frame velocity obeys
//! v̇^b + ω_ib^b × v^b + ω_ie^b × v^b = f^b + g^b. Multiplied by C_b^r
//! (d/dt(C_b^r v^b) = C_b^r (v̇^b + ω_ib^b × v^b)), integrated from the window's start, and
//! with C_b^r g^b = C_n0^r C_n^n0 g^n:
//!
//! α(t) ≡ C_b^r(t) v^b(t) − ∫₀ᵗ C_b^r f^b dτ = C_n0^r β(t) + (α(0) − C_n0^r β(0)),
//! β(t) ≡ ∫₀ᵗ C_n^n0 (g^n − ω_ie^n × v^n) dτ.
//!
//! α is measured in the body frame: the DVL's velocity v^b (its lever arm l removed,
//! v^b = v^b_DVL − ω_ib^b × l) and the integrated specific force, Σ C_b^r(t_{k−1})
//! (Δv_k + ½ Δθ_k × Δv_k) (rotation compensation of the increments; Savage 1998). β is
//! computed in the navigation frame: it needs the heading only through the small terms
//! ω_ie^n × v^n (Coriolis, ≈ 1.5e-4 m/s² at 2 m/s) and ω_en^n (≈ 3e-7 rad/s), which are
//! taken from the previous iterate (three passes; the first with v^n = 0), so the data are
//! used at full precision (the unit tests recover a known heading to ≈ 1e-9 rad).
//!
//! ## Wahba's problem with an unknown offset
//! At every DVL ping t_k (the nodes), α_k = M β_k + a with M = C_n0^r and a constant a
//! (it holds the first ping's velocity, so one noisy ping does not bias the solution).
//! Centring both sets removes a: with α̃_k = α_k − ᾱ, β̃_k = β_k − β̄, M minimises
//! Σ |α̃_k − M β̃_k|², the orthogonal Procrustes / Wahba problem (Wahba 1965), solved by the
//! SVD of B = Σ α̃_k β̃_kᵀ = U S Vᵀ: M = U diag(1, 1, det U det V) Vᵀ (Markley 1988). The
//! residual RMS √(Σ |α̃_k − M β̃_k|² / K) is reported.
//!
//! ## Observability, and what the heading σ is
//! β(t) is dominated by g t (vertical: the tilt); the heading is in its horizontal part, the
//! turn of the vertical by the Earth's rotation in inertial space, ≈ g Ω cos L t²/2 towards
//! the East. So the heading is observable through the Earth rate only, exactly as in
//! gyrocompassing — being under way does not change that: rotate the whole run about the
//! vertical and the body-frame IMU and DVL readings stay the same but for the Earth-rate
//! terms. Manoeuvres add no heading information with IMU and DVL alone; what turns do is
//! swing every body-fixed error round in the navigation frame: a horizontal gyro bias partly
//! averages out, while an accelerometer bias and the DVL's scale, offset, drift-angle and
//! misalignment errors — which on a straight leg look like the tilt and the offset the fit
//! removes — bend α, and the fit takes part of the bend as the heading signal (a 60° turn
//! inside a 120 s window: 10 µg of accelerometer bias on each axis in turn moves the heading
//! 0.096° root-sum-square, against 0.0003° on a straight leg; tests/alignment_motion.rs,
//! `body_fixed_errors_move_the_heading_as_the_sigma_says`). So the solution's σ is computed from the window's own motion. A MEMS
//! gyro whose bias is not small against Ω cos L (≈ 13 °/h at 30°) cannot find North this way:
//! its σ says so, and the navigator refuses to start with it ([`MAX_IN_MOTION_HEADING_SIGMA`]);
//! give a heading (a compass, `start.heading`) instead.
//!
//! ## The σ of the errors through the fit
//! The solution's heading σ ([`InMotionAligner::solve`]) is the small-error propagation of the
//! declared IMU and DVL errors through the fit, not a residual statistic (the errors are
//! time-correlated and the residuals hide the part of them that looks like a heading):
//! - **the fit's gradient**: with M = M₀ exp([θ×]) about the solution M₀ = C_n0^r and
//!   F = M₀ᵀ B (symmetric at the optimum), a change δB of B = Σ α̃_k β̃_kᵀ moves the optimum to
//!   θ = −(tr F · I − F)⁻¹ w(M₀ᵀ δB), w(X) = (X₂₃ − X₃₂, X₃₁ − X₁₃, X₁₂ − X₂₁) (the second-order
//!   expansion of tr(Mᵀ B)); the hand-over heading of C_n^n0ᵀ exp(−[θ×]) M₀ᵀ C_b^r is
//!   differentiated in θ. This gives G = ∂ψ/∂B in closed form, and the gradient in each α_k,
//!   g_k = G β̃_k (Σ β̃_k = 0). (Finite differences of the SVD solution would not do: its
//!   heading is reproducible only to ≈ 1e-6 rad.)
//! - **IMU body-fixed errors** (bias and Markov σ, treated as constant over the window; scale
//!   factors), per axis: twelve shadow integrators run beside the real one, each with one of
//!   them perturbed by a small step; the change of α and of the gyro attitude at the end,
//!   through G and the hand-over, is the sensitivity; × σ, in quadrature.
//! - **DVL errors**, as the simulation draws them (crate::sim::sensors): a change δv_k of the
//!   ping's velocity moves α_k by C_b^r δv_k, so δψ = Σ_k a_k e(t_k) with a_k = g_k · C_b^r u_k
//!   for an error e(t) along u_k: white noise σ_v² Σ_k |g_k|²; the scale factor (u = v, on
//!   all three axes) and a misalignment (u = e_i × v) constant, σ² (Σ a_k)²; the offset along
//!   the horizontal velocity and the drift angle (u = (v_y, −v_x, 0)), first-order
//!   Gauss–Markov, σ² Σ_jk a_j a_k exp(−|t_j − t_k|/τ) (a recursion over the nodes).
//! - **IMU white noises**, invariant under turns (isotropic), in closed form over the nodes:
//!   - angle random walk N_g: the heading is the coefficient of t²/2 in the horizontal
//!     residual once a constant (the offset) and a term in t (the tilt, g t) are fitted too;
//!     with d̃_k the part of t_k²/2 orthogonal to {1, t_k} over the nodes, the integrated
//!     Wiener process y(t) = ∫₀ᵗ W has Cov(y(s), y(t)) = s²(3t − s)/6 (s ≤ t), and the
//!     equivalent rate error is σ² = N_g² Σ_jk d̃_j d̃_k Cov(y_j, y_k) / (Σ d̃_k²)²; plus the
//!     heading's own walk over the window, N_g² T;
//!   - accelerometer velocity random walk N_a (a Wiener process in α, Cov = min(s, t)):
//!     N_a √(Σ_jk d̃_j d̃_k min(t_j, t_k)) / Σ d̃_k² / (g Ω cos L).
//!
//! What it leaves out: a DVL error's path through β (the transport rate computed from the
//! DVL's velocity, δv/(R Ω cos L) ≈ 2.5e-3 rad per m/s: 1e-5 rad for a few mm/s), and the
//! Markov parts of the IMU errors varying within the window (treated as constant; their
//! correlation times are ≥ 10 min for the shipped grades).
//!
//! [`heading_sigma`] is the same σ predicted before any data, for a straight leg (it decides
//! whether a configuration can align at all): the white terms above, the DVL white noise as
//! σ_v / √(Σ d̃_k²) / (g Ω cos L), and the body-fixed errors in their straight-leg forms —
//! a horizontal gyro error ε (bias b_g, Markov σ m_g, per axis) adds g ε t²/2 to α, the
//! same shape as the signal: δψ = ε/(Ω cos L); the vertical gyro error turns the heading
//! handed over at the window's end, ε T; an accelerometer bias b_a, b_a tan L / g (as
//! gyrocompassing; conservative: through the fit it is ≈ 0 on a straight leg).
//!
//! These add in quadrature. tests/alignment_motion.rs checks each body-fixed term against
//! the fit on exact data with that error imposed, the DVL white noise against a Monte Carlo of
//! it, and the whole σ by a Monte Carlo per grade (≈ 95 % within 2σ), straight and with
//! manoeuvres; tests/in_motion_start.rs with a 90° turn inside the window (docs/calibration.md).
//!
//! References: Y. Wu, X. Pan, "Velocity/position integration formula part I: application to
//! in-flight coarse alignment", IEEE Trans. AES 49(2), 2013; P. M. G. Silson, "Coarse
//! alignment of a ship's strapdown inertial attitude reference system using velocity
//! loci", IEEE Trans. IM 60(6), 2011; G. Wahba, "A least squares estimate of satellite
//! attitude", SIAM Review 7(3), 1965; F. L. Markley, "Attitude determination using vector
//! observations and the singular value decomposition", J. Astronaut. Sci. 36(3), 1988;
//! P. G. Savage, "Strapdown inertial navigation integration algorithm design part 2:
//! velocity and position algorithms", JGCD 21(2), 1998.
use nalgebra::{Matrix3, Vector3};

use crate::earth::EarthModel;
use crate::ins::imu_model::ImuModel;
use crate::ins::{earth_rate_n, euler_from_dcm, rot_exp, transport_rate_n};

/// The largest heading σ at which the navigator starts from an in-motion alignment, rad (10°):
/// beyond it the filter's small-angle error model would not hold.
pub const MAX_IN_MOTION_HEADING_SIGMA: f64 = 10.0 * std::f64::consts::PI / 180.0;

/// Passes of the solution (the first with v^n = 0; module docs).
const PASSES: usize = 3;

/// Perturbed copies of the integrator, for the σ of the IMU's body-fixed errors (module docs,
/// "The σ of body-fixed errors"): gyro bias x, y, z; accelerometer bias x, y, z; gyro scale
/// factor x, y, z; accelerometer scale factor x, y, z.
const SHADOWS: usize = 12;

/// The perturbation of each shadow: gyro bias rad/s, accelerometer bias m/s², scale factors
/// (dimensionless). Small enough for the fit to respond linearly (a heading change ≤ 2e-4
/// rad), large against its rounding (≈ 1e-15 rad).
const SHADOW_STEP: [f64; 4] = [1e-8, 1e-5, 1e-6, 1e-6];

/// One DVL ping in the window: its time, the gyro attitude C_b^r and the integrated
/// specific force there, the body-frame velocity (lever arm removed) and the DVL's own.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Node {
    t: f64,
    c: Matrix3<f64>,
    i_f: Vector3<f64>,
    v: Vector3<f64>,
    v_dvl: Vector3<f64>,
}

/// The integrator state at an IMU sample's end.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Mark {
    t: f64,
    c: Matrix3<f64>,
    i_f: Vector3<f64>,
    /// The sample's rate ω_ib^b (for the lever arm), rad/s.
    w: Vector3<f64>,
}

/// The declared sensor errors the heading σ is made of (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignmentErrors {
    /// The IMU model.
    pub imu: ImuModel,
    /// DVL white noise per ping and axis, m/s.
    pub dvl_noise: f64,
    /// σ of the DVL's scale-factor error (dimensionless; on all three axes).
    pub dvl_scale: f64,
    /// σ of the DVL's velocity offset along the horizontal velocity, m/s.
    pub dvl_offset: f64,
    /// Correlation time of the offset (a first-order Gauss–Markov process), s.
    pub dvl_offset_time: f64,
    /// σ of the DVL's drift angle (a turn of the horizontal velocity about the body z), rad.
    pub dvl_drift: f64,
    /// Correlation time of the drift angle, s.
    pub dvl_drift_time: f64,
    /// σ per axis of an unknown DVL misalignment, rad (0 when it is not declared).
    pub dvl_misalignment: f64,
}

impl AlignmentErrors {
    /// The same with the DVL's body-fixed errors: σ of its scale factor, of its offset along
    /// the horizontal velocity (m/s, Gauss–Markov with correlation time `offset_time` s) and
    /// of its drift angle (rad, correlation time `drift_time` s).
    pub fn with_dvl(self, scale: f64, offset: f64, offset_time: f64, drift: f64, drift_time: f64) -> AlignmentErrors {
        AlignmentErrors { dvl_scale: scale, dvl_offset: offset, dvl_offset_time: offset_time, dvl_drift: drift, dvl_drift_time: drift_time, ..self }
    }

    /// Errors of an IMU and a DVL with white noise only.
    pub fn white(imu: &ImuModel, dvl_noise: f64) -> AlignmentErrors {
        AlignmentErrors { imu: *imu, dvl_noise, dvl_scale: 0.0, dvl_offset: 0.0, dvl_offset_time: f64::INFINITY, dvl_drift: 0.0, dvl_drift_time: f64::INFINITY, dvl_misalignment: 0.0 }
    }

    /// The same with an unknown DVL misalignment of σ `sigma` per axis, rad.
    pub fn with_misalignment(self, sigma: f64) -> AlignmentErrors {
        AlignmentErrors { dvl_misalignment: sigma, ..self }
    }
}

/// The accumulator of an in-motion alignment (module docs): feed IMU samples
/// ([`InMotionAligner::imu`]) and DVL velocities ([`InMotionAligner::dvl`]) in time order,
/// then [`InMotionAligner::solve`].
#[derive(Debug, Clone)]
pub struct InMotionAligner {
    lat: f64,
    lon: f64,
    h: f64,
    lever: Vector3<f64>,
    t_start: Option<f64>,
    prev: Option<Mark>,
    cur: Option<Mark>,
    /// Pings later than the last IMU sample, waiting for it.
    waiting: Vec<(f64, Vector3<f64>)>,
    nodes: Vec<Node>,
    /// The shadows' (previous, current) marks (empty before the first sample).
    shadows: Vec<[Mark; 2]>,
    /// The shadows' C_b^r and integrated specific force at every node.
    shadow_nodes: Vec<[(Matrix3<f64>, Vector3<f64>); SHADOWS]>,
}

/// One sample's step of the integrator from `last` (module docs).
fn advance(last: &Mark, t: f64, dt: f64, dtheta: &Vector3<f64>, dv: &Vector3<f64>) -> Mark {
    let c = last.c * rot_exp(dtheta);
    let i_f = last.i_f + last.c * (dv + 0.5 * dtheta.cross(dv));
    Mark { t, c, i_f, w: dtheta / dt }
}

/// C_b^r and the integrated specific force at the fraction `s` of the sample from `p` to `c`.
fn interpolate(p: &Mark, c: &Mark, s: f64) -> (Matrix3<f64>, Vector3<f64>) {
    // Within one sample the rate is constant (C = C_p exp(s Δθ)) and the force nearly so.
    let dtheta = c.w * (c.t - p.t);
    (p.c * rot_exp(&(s * dtheta)), p.i_f + s * (c.i_f - p.i_f))
}

/// Shadow `j`'s increments (see [`SHADOWS`]).
fn perturbed(j: usize, dt: f64, dtheta: &Vector3<f64>, dv: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let (mut a, mut b) = (*dtheta, *dv);
    let (kind, axis) = (j / 3, j % 3);
    let step = SHADOW_STEP[kind];
    match kind {
        0 => a[axis] += step * dt,
        1 => b[axis] += step * dt,
        2 => a[axis] *= 1.0 + step,
        _ => b[axis] *= 1.0 + step,
    }
    (a, b)
}

/// An angle difference wrapped to [−π, π).
fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

/// An in-motion alignment's result, at the time of the last IMU sample fed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InMotionSolution {
    /// Time of the solution (the last IMU sample's end), s.
    pub t: f64,
    /// C_b^n at `t`.
    pub c_bn: Matrix3<f64>,
    /// Heading at `t` (clockwise from North, [0, 2π)), rad.
    pub heading: f64,
    /// Velocity at `t`, ENU, m/s (the last ping's, rotated).
    pub vel: Vector3<f64>,
    /// Latitude at `t` (dead-reckoned over the window from the start position), rad.
    pub lat: f64,
    /// Longitude at `t`, rad.
    pub lon: f64,
    /// Height at `t`, m.
    pub h: f64,
    /// Predicted 1σ heading error ([`heading_sigma`]), rad.
    pub sigma_heading: f64,
    /// Predicted 1σ tilt error (accelerometer bias over g), rad.
    pub sigma_tilt: f64,
    /// RMS of the fit's residuals |α̃_k − M β̃_k|, m/s.
    pub residual_rms: f64,
    /// DVL pings used (nodes).
    pub pings: usize,
    /// Time from the first IMU sample's start to `t`, s.
    pub window: f64,
}

impl InMotionAligner {
    /// An alignment starting at the given position (rad, rad, m up), the DVL's lever arm from
    /// the IMU `lever` (body frame, m).
    pub fn new(lat: f64, lon: f64, h: f64, lever: Vector3<f64>) -> InMotionAligner {
        InMotionAligner { lat, lon, h, lever, t_start: None, prev: None, cur: None, waiting: Vec::new(), nodes: Vec::new(), shadows: Vec::new(), shadow_nodes: Vec::new() }
    }

    /// One IMU sample ending at `t`, of interval `dt`, increments Δθ (rad), Δv (m/s). The
    /// caller keeps time order.
    pub fn imu(&mut self, t: f64, dt: f64, dtheta: &Vector3<f64>, dv: &Vector3<f64>) {
        let start = |w: Vector3<f64>| Mark { t: t - dt, c: Matrix3::identity(), i_f: Vector3::zeros(), w };
        let last = match self.cur {
            Some(m) => m,
            None => {
                self.t_start = Some(t - dt);
                self.shadows = (0..SHADOWS).map(|j| [start(perturbed(j, dt, dtheta, dv).0 / dt); 2]).collect();
                start(dtheta / dt)
            }
        };
        let mark = advance(&last, t, dt, dtheta, dv);
        self.prev = Some(Mark { w: mark.w, ..last });
        self.cur = Some(mark);
        for (j, sh) in self.shadows.iter_mut().enumerate() {
            let (a, b) = perturbed(j, dt, dtheta, dv);
            let m = advance(&sh[1], t, dt, &a, &b);
            *sh = [Mark { w: m.w, ..sh[1] }, m];
        }
        // Pings within this sample: interpolate between its two ends.
        let mut k = 0;
        while k < self.waiting.len() {
            let (tp, v) = self.waiting[k];
            if tp <= t {
                self.waiting.remove(k);
                self.node_at(tp, v);
            } else {
                k += 1;
            }
        }
    }

    /// A DVL velocity at `t` (body frame, m/s, as the DVL measures it: the lever arm is
    /// removed here). Returns false for a ping that cannot be used: before the first IMU
    /// sample, or older than the last sample's start (the integrator has moved past it).
    pub fn dvl(&mut self, t: f64, v_dvl: &Vector3<f64>) -> bool {
        match (self.prev, self.cur) {
            (Some(p), Some(cur)) if t >= p.t => {
                if t <= cur.t {
                    self.node_at(t, *v_dvl);
                } else {
                    self.waiting.push((t, *v_dvl));
                }
                true
            }
            _ => false,
        }
    }

    /// The last IMU sample's rate ω_ib^b, rad/s (zero before any).
    pub fn last_rate(&self) -> Vector3<f64> {
        self.cur.map(|m| m.w).unwrap_or_else(Vector3::zeros)
    }

    /// Pings used so far.
    pub fn pings(&self) -> usize {
        self.nodes.len()
    }

    fn node_at(&mut self, t: f64, v_dvl: Vector3<f64>) {
        let (Some(p), Some(c)) = (self.prev, self.cur) else { return };
        let span = c.t - p.t;
        let s = if span > 0.0 { ((t - p.t) / span).clamp(0.0, 1.0) } else { 1.0 };
        let (cm, i_f) = interpolate(&p, &c, s);
        let v = v_dvl - c.w.cross(&self.lever);
        self.nodes.push(Node { t, c: cm, i_f, v, v_dvl });
        let mut sh = [(Matrix3::zeros(), Vector3::zeros()); SHADOWS];
        for (o, m) in sh.iter_mut().zip(&self.shadows) {
            *o = interpolate(&m[0], &m[1], s);
        }
        self.shadow_nodes.push(sh);
    }

    /// Solve with the pings so far (module docs); `errors` for the σ. None with fewer than 3
    /// pings or no IMU sample, or when the pings do not fix an attitude (all β̃ parallel).
    pub fn solve(&self, earth: &dyn EarthModel, errors: &AlignmentErrors) -> Option<InMotionSolution> {
        let cur = self.cur?;
        let t0 = self.t_start?;
        let k = self.nodes.len();
        if k < 3 {
            return None;
        }
        let nodes = &self.nodes;
        // The gyro-frame velocity C_b^r v^b at each node, and α_k.
        let cv: Vec<Vector3<f64>> = nodes.iter().map(|n| n.c * n.v).collect();
        let alpha: Vec<Vector3<f64>> = nodes.iter().zip(&cv).map(|(n, cv)| cv - n.i_f).collect();
        let mut m = Matrix3::identity(); // C_n0^r
        let mut track = Track::at_rest(self, nodes, earth);
        let mut resid = 0.0;
        for pass in 0..PASSES {
            if pass > 0 {
                track = Track::from(self, nodes, &cv, &m, earth, t0);
            }
            let (mm, r) = wahba(&alpha, &track.beta)?;
            m = mm;
            resid = r;
        }
        // Hand over at the last IMU sample: C_n^n0 and the position carried on from the last
        // node with its rate.
        let last = nodes.last()?;
        let tail = cur.t - last.t;
        let (lat, lon, h) = track.pos.last().copied()?;
        let c_nn0_last = *track.c_nn0.last()?;
        let c_bn_node = c_nn0_last.transpose() * m.transpose() * last.c;
        let v_n_node = c_bn_node * last.v;
        let w_in = earth_rate_n(earth, lat) + transport_rate_n(earth, lat, h, &v_n_node);
        let c_nn0 = c_nn0_last * rot_exp(&(w_in * tail));
        let c_bn = c_nn0.transpose() * m.transpose() * cur.c;
        let vel = c_bn * last.v;
        let rm = earth.meridian_radius(lat) + h;
        let rn = (earth.transverse_radius(lat) + h) * lat.cos();
        let (lat, lon, h) = (lat + vel.y * tail / rm, lon + vel.x * tail / rn, h + vel.z * tail);
        let times: Vec<f64> = nodes.iter().map(|n| n.t - t0).collect();
        let g = earth.gravity(self.lat, self.h);
        let window = cur.t - t0;
        let heading = euler_from_dcm(&c_bn).0;
        let fixed = self.fit_variance(&alpha, &track.beta, &m, &c_nn0, heading, errors);
        let sigma_heading = (white_variance(&times, window, self.lat, g, earth.rate(), errors).0 + fixed).sqrt();
        let a = &errors.imu.accel;
        let sigma_tilt = (a.bias.powi(2) + a.markov_sigma.powi(2)).sqrt() / g;
        Some(InMotionSolution {
            t: cur.t,
            c_bn,
            heading,
            vel,
            lat,
            lon,
            h,
            sigma_heading,
            sigma_tilt,
            residual_rms: resid,
            pings: k,
            window,
        })
    }
}

impl InMotionAligner {
    /// The heading variance from the IMU's body-fixed errors and from every DVL error
    /// (module docs, "The σ of the errors through the fit"), about the solution's C_n0^r =
    /// `m0`, β, hand-over rotation `c_nn0` and heading `psi0`; rad². Infinite when the fit's gradient
    /// cannot be formed.
    fn fit_variance(&self, alpha: &[Vector3<f64>], beta: &[Vector3<f64>], m0: &Matrix3<f64>, c_nn0: &Matrix3<f64>, psi0: f64, e: &AlignmentErrors) -> f64 {
        let Some(cur) = self.cur else { return f64::INFINITY };
        // The heading at the hand-over from C_n0^r and the gyro attitude at the end.
        let head = |m: &Matrix3<f64>, c_end: &Matrix3<f64>| euler_from_dcm(&(c_nn0.transpose() * m.transpose() * c_end)).0;
        let b0 = fit_matrix(alpha, beta);
        let Some(g) = heading_gradient(&b0, m0, c_nn0, &cur.c) else { return f64::INFINITY };
        // δψ from a change δα of α (and of the end attitude): G : δB, δB = Σ δα̃_k β̃_kᵀ, and
        // the end attitude's turn of the hand-over heading ψ₀ = head(M₀, C_b^r).
        // IMU: each shadow's α and end attitude.
        let (gy, ac) = (&e.imu.gyro, &e.imu.accel);
        let (gb, ab) = ((gy.bias.powi(2) + gy.markov_sigma.powi(2)).sqrt(), (ac.bias.powi(2) + ac.markov_sigma.powi(2)).sqrt());
        let mut var = 0.0;
        for (j, sh) in self.shadows.iter().enumerate() {
            let sigma = [gb, ab, gy.scale_factor, ac.scale_factor][j / 3];
            if sigma == 0.0 {
                continue;
            }
            let da: Vec<Vector3<f64>> = self.nodes.iter().zip(&self.shadow_nodes).zip(alpha).map(|((n, s), a)| (s[j].0 * n.v - s[j].1) - a).collect();
            let d = g.component_mul(&fit_matrix(&da, beta)).sum() + wrap(head(m0, &sh[1].c) - psi0);
            var += (d / SHADOW_STEP[j / 3] * sigma).powi(2);
        }
        // DVL: the heading's gradient in each α_k, g_k = G β̃_k (ψ depends on α only
        // through B, and Σ_k β̃_k = 0).
        let n = beta.len() as f64;
        let bm = beta.iter().sum::<Vector3<f64>>() / n;
        let grad: Vec<Vector3<f64>> = beta.iter().map(|b| g * (b - bm)).collect();
        let times: Vec<f64> = self.nodes.iter().map(|n| n.t).collect();
        // White noise, isotropic: σ_v² Σ |g_k|².
        var += e.dvl_noise.powi(2) * grad.iter().map(|g| g.norm_squared()).sum::<f64>();
        // The errors as the simulation draws them (crate::sim::sensors): a scale factor on
        // every axis, an offset along the horizontal velocity and a drift angle turning it
        // about z (Gauss–Markov, correlated over the window), a misalignment about each axis.
        let horizontal = |v: &Vector3<f64>| {
            let n = v.x.hypot(v.y);
            if n > 0.0 { Vector3::new(v.x / n, v.y / n, 0.0) } else { Vector3::zeros() }
        };
        let dvl: [(f64, f64, &dyn Fn(&Vector3<f64>) -> Vector3<f64>); 6] = [
            (e.dvl_scale, f64::INFINITY, &|v| *v),
            (e.dvl_offset, e.dvl_offset_time, &horizontal),
            (e.dvl_drift, e.dvl_drift_time, &|v| Vector3::new(v.y, -v.x, 0.0)),
            (e.dvl_misalignment, f64::INFINITY, &|v| Vector3::x().cross(v)),
            (e.dvl_misalignment, f64::INFINITY, &|v| Vector3::y().cross(v)),
            (e.dvl_misalignment, f64::INFINITY, &|v| Vector3::z().cross(v)),
        ];
        for (sigma, tau, f) in dvl {
            if sigma == 0.0 {
                continue;
            }
            let a: Vec<f64> = self.nodes.iter().zip(&grad).map(|(n, g)| g.dot(&(n.c * f(&n.v_dvl)))).collect();
            var += sigma * sigma * correlated_sum(&a, &times, tau);
        }
        var
    }
}

/// The navigation-frame side of one pass: β_k, C_n^n0 and the position at every node.
struct Track {
    beta: Vec<Vector3<f64>>,
    c_nn0: Vec<Matrix3<f64>>,
    pos: Vec<(f64, f64, f64)>,
}

impl Track {
    /// First pass: v^n = 0 (no Coriolis, no transport rate), the start position throughout.
    fn at_rest(a: &InMotionAligner, nodes: &[Node], earth: &dyn EarthModel) -> Track {
        let zeros = vec![Vector3::zeros(); nodes.len()];
        Track::integrate(a, nodes, &zeros, earth, a.t_start.unwrap_or(0.0))
    }

    /// Later passes: v^n from the previous iterate, C_b^n = C_n0^n M^T C_b^r; the
    /// navigation-frame rotation C_n^n0 from the start is applied inside `integrate`.
    fn from(a: &InMotionAligner, nodes: &[Node], cv: &[Vector3<f64>], m: &Matrix3<f64>, earth: &dyn EarthModel, t0: f64) -> Track {
        // v^n0 = C_r^n0 C_b^r v^b, turned into v^n by C_n0^n inside the integration.
        let v_n0: Vec<Vector3<f64>> = cv.iter().map(|v| m.transpose() * v).collect();
        Track::integrate(a, nodes, &v_n0, earth, t0)
    }

    /// β(t) = ∫ C_n^n0 (g^n − ω_ie^n × v^n) dτ from the first IMU sample's start, by Simpson's
    /// rule on each interval between nodes (C_n^n0 turned by ω_in^n over each half), with
    /// the velocity `v_n0` (in n0) interpolated linearly; the position by the trapezoid rule.
    fn integrate(a: &InMotionAligner, nodes: &[Node], v_n0: &[Vector3<f64>], earth: &dyn EarthModel, t0: f64) -> Track {
        let mut beta = Vec::with_capacity(nodes.len());
        let mut c_nn0s = Vec::with_capacity(nodes.len());
        let mut pos = Vec::with_capacity(nodes.len());
        let (mut lat, mut lon, mut h) = (a.lat, a.lon, a.h);
        let mut c_nn0 = Matrix3::identity();
        let mut b = Vector3::zeros();
        let mut t = t0;
        // The integrand at (C_n^n0, position, v^n0).
        let integrand = |c: &Matrix3<f64>, lat: f64, h: f64, vn0: &Vector3<f64>| -> Vector3<f64> {
            let vn = c.transpose() * vn0;
            let g_n = Vector3::new(0.0, 0.0, -earth.gravity(lat, h));
            c * (g_n - earth_rate_n(earth, lat).cross(&vn))
        };
        // Before the first ping the velocity is the first ping's.
        let mut v_prev = v_n0.first().copied().unwrap_or_else(Vector3::zeros);
        for (k, node) in nodes.iter().enumerate() {
            let dt = node.t - t;
            let v_next = v_n0[k];
            let v_mid = 0.5 * (v_prev + v_next);
            let rate = |c: &Matrix3<f64>, lat: f64, h: f64, vn0: &Vector3<f64>| -> Vector3<f64> {
                let vn = c.transpose() * vn0;
                earth_rate_n(earth, lat) + transport_rate_n(earth, lat, h, &vn)
            };
            let f0 = integrand(&c_nn0, lat, h, &v_prev);
            let c_mid = c_nn0 * rot_exp(&(rate(&c_nn0, lat, h, &v_prev) * (0.5 * dt)));
            let vn_prev = c_nn0.transpose() * v_prev;
            let rm = earth.meridian_radius(lat) + h;
            let rn = (earth.transverse_radius(lat) + h) * lat.cos();
            let (lat_m, h_m) = (lat + vn_prev.y * 0.5 * dt / rm, h + vn_prev.z * 0.5 * dt);
            let f_mid = integrand(&c_mid, lat_m, h_m, &v_mid);
            let c_end = c_mid * rot_exp(&(rate(&c_mid, lat_m, h_m, &v_mid) * (0.5 * dt)));
            let vn_end = c_end.transpose() * v_next;
            let (lat_e, lon_e, h_e) = (lat + 0.5 * (vn_prev.y + vn_end.y) * dt / rm, lon + 0.5 * (vn_prev.x + vn_end.x) * dt / rn, h + 0.5 * (vn_prev.z + vn_end.z) * dt);
            let f1 = integrand(&c_end, lat_e, h_e, &v_next);
            b += dt / 6.0 * (f0 + 4.0 * f_mid + f1);
            c_nn0 = c_end;
            (lat, lon, h) = (lat_e, lon_e, h_e);
            t = node.t;
            v_prev = v_next;
            beta.push(b);
            c_nn0s.push(c_nn0);
            pos.push((lat, lon, h));
        }
        Track { beta, c_nn0: c_nn0s, pos }
    }
}

/// The rotation M minimising Σ |α̃_k − M β̃_k|² over the centred sets (module docs), and the
/// residual RMS; None when B is too close to rank one to fix a rotation.
pub fn wahba(alpha: &[Vector3<f64>], beta: &[Vector3<f64>]) -> Option<(Matrix3<f64>, f64)> {
    let k = alpha.len().min(beta.len());
    if k < 2 {
        return None;
    }
    let n = k as f64;
    let am = alpha[..k].iter().sum::<Vector3<f64>>() / n;
    let bm = beta[..k].iter().sum::<Vector3<f64>>() / n;
    let b = fit_matrix(&alpha[..k], &beta[..k]);
    let m = rotation_of(&b)?;
    let ss: f64 = alpha.iter().zip(beta).map(|(a, be)| ((a - am) - m * (be - bm)).norm_squared()).sum();
    Some((m, (ss / n).sqrt()))
}

/// B = Σ α̃_k β̃_kᵀ over the centred sets (module docs, "Wahba's problem").
fn fit_matrix(alpha: &[Vector3<f64>], beta: &[Vector3<f64>]) -> Matrix3<f64> {
    let n = alpha.len().min(beta.len()) as f64;
    let am = alpha.iter().sum::<Vector3<f64>>() / n;
    let bm = beta.iter().sum::<Vector3<f64>>() / n;
    let mut b = Matrix3::zeros();
    for (a, be) in alpha.iter().zip(beta) {
        b += (a - am) * (be - bm).transpose();
    }
    b
}

/// The rotation M = U diag(1, 1, det U det V) Vᵀ of B = U S Vᵀ (module docs, "Wahba's
/// problem"); None when B is too close to rank one to fix a rotation.
fn rotation_of(b: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let svd = b.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut s = svd.singular_values;
    s.as_mut_slice().sort_by(|x, y| y.total_cmp(x));
    if !(s[1] > 1e-12 * s[0]) {
        return None;
    }
    let d = (u.determinant() * vt.determinant()).signum();
    Some(u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * vt)
}

/// ∂ψ/∂B: the first-order change of the hand-over heading with the fit matrix B about its
/// solution M₀ = C_n0^r (module docs, "The σ of the errors through the fit"). With M =
/// M₀ exp([θ×]) and F = M₀ᵀ B (symmetric at the optimum), tr(Mᵀ (B + δB)) is largest at
/// θ = −(tr F · I − F)⁻¹ w(M₀ᵀ δB), w(X) = (X₂₃ − X₃₂, X₃₁ − X₁₃, X₁₂ − X₂₁); the heading of
/// C_b^n = C_n^n0ᵀ exp(−[θ×]) M₀ᵀ C_b^r is differentiated in θ by central differences (a
/// smooth function: no SVD inside). None when tr F · I − F is singular.
fn heading_gradient(b: &Matrix3<f64>, m0: &Matrix3<f64>, c_nn0: &Matrix3<f64>, c_end: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let f = m0.transpose() * b;
    let f = 0.5 * (f + f.transpose());
    let a_inv = (Matrix3::identity() * f.trace() - f).try_inverse()?;
    let head = |th: &Vector3<f64>| euler_from_dcm(&(c_nn0.transpose() * rot_exp(&(-th)) * m0.transpose() * c_end)).0;
    const STEP: f64 = 1e-6;
    let dpsi = Vector3::from_fn(|i, _| {
        let mut d = Vector3::zeros();
        d[i] = STEP;
        wrap(head(&d) - head(&-d)) / (2.0 * STEP)
    });
    let w = |x: &Matrix3<f64>| Vector3::new(x[(1, 2)] - x[(2, 1)], x[(2, 0)] - x[(0, 2)], x[(0, 1)] - x[(1, 0)]);
    Some(Matrix3::from_fn(|i, j| {
        let mut e = Matrix3::zeros();
        e[(i, j)] = 1.0;
        -dpsi.dot(&(a_inv * w(&(m0.transpose() * e))))
    }))
}

/// Σ_jk a_j a_k exp(−|t_j − t_k| / τ) over nodes in time order (τ = ∞: (Σ a)²), by the
/// recursion L_k = a_k + e^{−(t_k − t_{k−1})/τ} L_{k−1}, Σ = Σ_k a_k (2 L_k − a_k).
fn correlated_sum(a: &[f64], t: &[f64], tau: f64) -> f64 {
    let (mut l, mut sum) = (0.0, 0.0);
    for k in 0..a.len() {
        let rho = if k == 0 { 0.0 } else if tau.is_finite() { (-(t[k] - t[k - 1]) / tau).exp() } else { 1.0 };
        l = a[k] + rho * l;
        sum += a[k] * (2.0 * l - a[k]);
    }
    sum
}

/// The 1σ heading error an in-motion alignment with pings at `times` (s from the window's
/// start), over a window of `window` s at latitude `lat`, is predicted to have on a straight
/// leg, before any data (module docs, "Observability"): the white-noise terms and, for the
/// body-fixed errors, their straight-leg forms (ε/(Ω cos L) for a horizontal gyro error, ε T
/// for the vertical one, b_a tan L / g for an accelerometer bias; the DVL's scale, offset and
/// drift add nothing there). The solution's σ ([`InMotionAligner::solve`]) propagates the
/// body-fixed errors through the window's actual motion instead.
pub fn heading_sigma(times: &[f64], window: f64, lat: f64, g: f64, omega: f64, e: &AlignmentErrors) -> f64 {
    let gy = &e.imu.gyro;
    let bias2 = gy.bias.powi(2) + gy.markov_sigma.powi(2);
    let w_h = omega * lat.cos();
    let a = &e.imu.accel;
    let acc = (a.bias.powi(2) + a.markov_sigma.powi(2)).sqrt() * lat.tan().abs() / g;
    let vertical = bias2.sqrt() * window;
    let (imu, dvl) = white_variance(times, window, lat, g, omega, e);
    (imu + dvl + bias2 / (w_h * w_h) + acc * acc + vertical * vertical).sqrt()
}

/// The heading variances from the white noises (module docs, "The σ of the errors through the
/// fit"), rad²: (the IMU's — the gyro's angle random walk through the fit and over the window,
/// N_g² T, the heading handed over, and the accelerometer's velocity random walk through the
/// fit — , the DVL's white noise on a straight leg, σ_v / √(Σ d̃_k²) / (g Ω cos L)).
fn white_variance(times: &[f64], window: f64, lat: f64, g: f64, omega: f64, e: &AlignmentErrors) -> (f64, f64) {
    // d̃: t²/2 made orthogonal to {1, t} over the nodes (least squares).
    let n = times.len();
    if n < 3 {
        return (f64::INFINITY, f64::INFINITY);
    }
    let tm = times.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = times.iter().map(|t| 0.5 * t * t).collect();
    let dm = d.iter().sum::<f64>() / n as f64;
    let stt: f64 = times.iter().map(|t| (t - tm).powi(2)).sum();
    let std: f64 = times.iter().zip(&d).map(|(t, d)| (t - tm) * (d - dm)).sum();
    let slope = if stt > 0.0 { std / stt } else { 0.0 };
    let dt: Vec<f64> = times.iter().zip(&d).map(|(t, d)| (d - dm) - slope * (t - tm)).collect();
    let sdd: f64 = dt.iter().map(|x| x * x).sum();
    if !(sdd > 0.0) {
        return (f64::INFINITY, f64::INFINITY);
    }
    // Σ_jk d̃_j d̃_k Cov(y_j, y_k), the nodes thinned to ≤ 1000 (the sum is smooth in them).
    let step = n.div_ceil(1000);
    let idx: Vec<usize> = (0..n).step_by(step).collect();
    let dts: Vec<f64> = idx.iter().map(|&i| dt[i]).collect();
    let ts: Vec<f64> = idx.iter().map(|&i| times[i]).collect();
    let sdd_thin: f64 = dts.iter().map(|x| x * x).sum();
    // Integrated Wiener process (gyro ARW, through g × ∫δθ) and Wiener process (accelerometer
    // VRW, through ∫δf): Cov = s²(3t − s)/6 and s for s ≤ t.
    let cov = |s: f64, t: f64| s * s * (3.0 * t - s) / 6.0;
    let (mut q, mut q1) = (0.0, 0.0);
    for (i, (&ti, &di)) in ts.iter().zip(&dts).enumerate() {
        q += di * di * cov(ti, ti);
        q1 += di * di * ti;
        for (&tj, &dj) in ts[..i].iter().zip(&dts[..i]) {
            q += 2.0 * di * dj * cov(tj.min(ti), tj.max(ti));
            q1 += 2.0 * di * dj * tj.min(ti);
        }
    }
    let gy = &e.imu.gyro;
    let rate_white2 = gy.white.powi(2) * q.max(0.0) / (sdd_thin * sdd_thin);
    let w_h = omega * lat.cos();
    let dvl = e.dvl_noise / sdd.sqrt() / (g * w_h);
    let vrw = e.imu.accel.white * q1.max(0.0).sqrt() / sdd_thin / (g * w_h);
    (rate_white2 / (w_h * w_h) + vrw * vrw + gy.white.powi(2) * window, dvl * dvl)
}

/// The rotation vector of C (log map), rad: for the heading errors of the tests.
pub fn rotation_angle(c: &Matrix3<f64>) -> f64 {
    ((c.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
}

