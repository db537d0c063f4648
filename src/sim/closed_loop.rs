//! The closed-loop SINS/DVL navigation of one simulated run, and its Monte Carlo.
//!
//! Per filter epoch k (one DVL ping interval T):
//! 1. time update with Φ_k = Σ (A T)ⁿ/n! (seed eq. 13) of the 13-state A (crate::ins::error_model)
//!    frozen at the mechanization's state at t_{k−1}, with the mean specific force of the
//!    previous interval, and Q_k from the IMU and DVL models (seed-style diagonal or Van Loan);
//!    with `Jacobians::Fej` / `Jacobians::Oc` Φ_k's φ_U column is modified so that the
//!    heading-rotation direction stays unobserved ([`fej_transition`], [`oc_transition`]; the
//!    plain EKF gains spurious heading information with a 1°/h gyro, docs/simulation.md);
//! 2. the IMU samples of (t_{k−1}, t_k], corrected by the estimated gyro drift, through the
//!    strapdown mechanization (crate::ins::strapdown), with the depth sensor damping the vertical;
//! 3. the DVL ping at t_k: its body-frame velocity is turned into the seed's ground speed V and
//!    drift angle Δ, corrected by the estimated DVL errors (V_c = (V − δV̂_d)/(1 + δK̂),
//!    Δ_c = Δ − δΔ̂), rebuilt as a body vector, compensated for the lever arm and resolved
//!    through the computed attitude: z = V_SINS − C_b^p v_DVL (E, N), z ≈ H x + v with H the
//!    Jacobian of the nonlinear DVL function (error_model::measurement_matrix, plus the φ_E,
//!    φ_N terms of a non-zero v_U);
//! 4. a χ² gate on the NIS, the measurement update, and feedback: δL, δλ, δV, φ go into the
//!    mechanization (C_b^n = exp([φ̂×]) C_b^p since C_n^p = I − [φ×]), ε̂, δV̂_d, δΔ̂, δK̂ are
//!    added to the sensor corrections, and the filter state is reset to zero. Between updates
//!    the Markov corrections decay as e^{−T/τ}, exactly as the filter's prediction of those
//!    states would, so the reset filter is equivalent to the open-loop one to first order.
//!
//! Monte Carlo: run r draws its sensor errors from ChaCha8 seeded with `seed`, streams 4r … 4r+3
//! (initial errors, IMU, DVL, depth); runs are grouped in fixed chunks whose per-epoch sums are
//! merged in chunk order, so results are bit-identical for any number of threads.

use crate::math::discretize::{markov_q, transition_series, van_loan};

use crate::sim::sensors::{DepthSim, DvlSim, Ping};
use crate::earth::{EarthModel, SphericalEarth, Wgs84};
use crate::ins::error_model::{idx, measurement_matrix, system_matrix, CorrelationTimes, MeasVector, StateMatrix, StateVector};
use crate::filters::{make_filter, FilterKind};
use crate::ins::error_model::Jacobians;
use crate::sim::imu::ImuSim;
use crate::ins::{earth_rate_n, euler_from_dcm, rot_exp, NavState};
use crate::sim::scenario::{EarthChoice, Scenario};
use crate::math::discretize::Discretisation;
use crate::ins::strapdown::Strapdown;
use crate::ins::ImuSample;
use crate::sim::trajectory::Truth;
use anyhow::Result;
use nalgebra::{Matrix2, SMatrix, SVector, Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// Runs per chunk of the deterministic reduction.
const CHUNK: usize = 4;

/// What happened to the DVL ping of an epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Updated,
    Rejected,
    NoBottomLock,
    Dropout,
    /// A valid ping that a free-inertial (diagnostic) run does not use.
    Unused,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Updated => "updated",
            Status::Rejected => "rejected",
            Status::NoBottomLock => "no-bottom-lock",
            Status::Dropout => "dropout",
            Status::Unused => "unused",
        }
    }
}

/// One epoch of one run, after the update.
#[derive(Debug, Clone, Copy)]
pub struct EpochOut {
    pub t: f64,
    /// Position error (computed − true), north and east, m.
    pub err_n: f64,
    pub err_e: f64,
    /// Filter variance of the north and east position error, m².
    pub var_n: f64,
    pub var_e: f64,
    /// Horizontal position NEES (2 d.o.f.).
    pub nees: f64,
    /// NIS of the ping (NaN without a ping).
    pub nis: f64,
    pub status: Status,
}

/// A row of nav.csv.
#[derive(Debug, Clone, Copy)]
pub struct NavRow {
    pub out: EpochOut,
    pub est: NavState,
    pub truth: NavState,
    pub est_euler: (f64, f64, f64),
    pub true_euler: (f64, f64, f64),
    pub var_heading: f64,
}

/// Counts of one run or summed over runs. Every ping is counted once:
/// pings = updates + rejected + no_bottom_lock + dropouts + unused (failed updates are counted
/// among the rejected).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counts {
    pub pings: u64,
    pub updates: u64,
    pub rejected: u64,
    pub no_bottom_lock: u64,
    pub dropouts: u64,
    pub outliers_injected: u64,
    pub outliers_rejected: u64,
    pub depth_updates: u64,
    pub failed_updates: u64,
    /// Valid pings a free-inertial run ignores.
    pub unused: u64,
}

impl Counts {
    fn add(&mut self, o: &Counts) {
        self.pings += o.pings;
        self.updates += o.updates;
        self.rejected += o.rejected;
        self.no_bottom_lock += o.no_bottom_lock;
        self.dropouts += o.dropouts;
        self.outliers_injected += o.outliers_injected;
        self.outliers_rejected += o.outliers_rejected;
        self.depth_updates += o.depth_updates;
        self.failed_updates += o.failed_updates;
        self.unused += o.unused;
    }
}

/// The sensor corrections the loop has fed back.
#[derive(Debug, Clone, Copy, Default)]
pub struct Corrections {
    pub gyro: Vector3<f64>,
    /// Accelerometer bias (extended 16-state model only).
    pub accel: Vector3<f64>,
    pub dvl_offset: f64,
    pub drift_angle: f64,
    pub scale: f64,
}

/// The direction of the 13-state error space that rotates the whole navigation solution by a
/// small angle about the vertical (φ_U = 1): velocity δV = v × ẑ = (v_N, −v_E) and position
/// δp = (p − p₀) × ẑ about the reference point p₀ (here given as lat/lon differences). H
/// annihilates it exactly at the velocity where H is evaluated ((φ × v) cancels δV), and without
/// Earth rate it would be an exact symmetry of the nonlinear system on a sphere, so it is
/// observable only through gyrocompassing (ω_ie). Returned as a 13-vector.
pub fn heading_direction(earth: &dyn EarthModel, nav: &NavState, lat0: f64, lon0: f64) -> StateVector {
    let rm = earth.meridian_radius(nav.lat) + nav.h;
    let rnc = (earth.transverse_radius(nav.lat) + nav.h) * nav.lat.cos();
    let (pe, pn) = ((nav.lon - lon0) * rnc, (nav.lat - lat0) * rm);
    let mut n = StateVector::zeros();
    n[idx::PHI_U] = 1.0;
    n[idx::VE] = nav.vel.y;
    n[idx::VN] = -nav.vel.x;
    n[idx::LAT] = -pe / rm;
    n[idx::LON] = pn / rnc;
    n
}

/// FEJ transition: add to Φ_k's φ_U column the feedback jump J = x̂⁺_{k−1} − x̂⁻_{k−1} of
/// velocity and position, rotated like [`heading_direction`]:
///   Φ[δV_E, φ_U] += J_vN, Φ[δV_N, φ_U] −= J_vE, Φ[δL, φ_U] −= J_pE/R_M, Φ[δλ, φ_U] += J_pN/(R_N cos L).
/// The plain Φ_k (frozen at x̂⁺_{k−1}) maps the direction at x̂⁺_{k−1} to the one at x̂⁻_k; the
/// direction H_{k−1} left unobserved is the one at x̂⁻_{k−1}, which differs by J. Without the
/// term, each update's velocity correction (with a 1°/h gyro the heading error is degrees and
/// the corrections keep turning the estimated velocity) tilts the unobserved direction a little,
/// and the filter gains heading information that the measurements do not contain. This is the
/// discrete analogue of Huang et al.'s Φ evaluated at the propagated estimates
/// (Φ = [I, J(p̂_{k+1|k} − p̂_{k|k−1})]); the change is of the order of one update's correction
/// (mm/s), so the transition stays first-order correct.
pub fn fej_transition<const N: usize>(
    phi: &mut SMatrix<f64, N, N>,
    earth: &dyn EarthModel,
    nav: &NavState,
    jump_vel: &Vector2<f64>,
    jump_lat: f64,
    jump_lon: f64,
) {
    let rm = earth.meridian_radius(nav.lat) + nav.h;
    let rnc = (earth.transverse_radius(nav.lat) + nav.h) * nav.lat.cos();
    phi[(idx::VE, idx::PHI_U)] += jump_vel.y;
    phi[(idx::VN, idx::PHI_U)] -= jump_vel.x;
    phi[(idx::LAT, idx::PHI_U)] -= jump_lon * rnc / rm;
    phi[(idx::LON, idx::PHI_U)] += jump_lat * rm / rnc;
}

/// Observability-constrained transition: with N_{k−1}, N_k the heading-rotation directions
/// ([`heading_direction`]) at the predicted states where H_{k−1} and H_k are evaluated (so
/// H_{k−1}N_{k−1} = 0 = H_k N_k), change only the δV_E, δV_N, δL, δλ entries of Φ_k's φ_U
/// column (N[φ_U] = 1) so that those rows of Φ_k N_{k−1} equal N_k — the minimal change of
/// Hesch et al. (2014, eq. 33) for a one-column constraint. The attitude and sensor rows are
/// left alone: there the Earth rate (gyrocompassing) really does make heading observable,
/// which is the information the linear analysis has and the filter must keep.
pub fn oc_transition<const N: usize>(
    phi: &mut SMatrix<f64, N, N>,
    earth: &dyn EarthModel,
    prev: &NavState,
    next: &NavState,
    lat0: f64,
    lon0: f64,
) {
    let n0 = heading_direction(earth, prev, lat0, lon0);
    let n1 = heading_direction(earth, next, lat0, lon0);
    let u = phi.fixed_view::<13, 13>(0, 0) * n0;
    for r in [idx::LAT, idx::LON, idx::VE, idx::VN] {
        phi[(r, idx::PHI_U)] += n1[r] - u[r];
    }
}

/// Errors to impose instead of drawing them (for tests of sign and observability).
#[derive(Debug, Clone, Copy, Default)]
pub struct Injection {
    pub phi: Option<Vector3<f64>>,
    pub gyro_bias: Option<Vector3<f64>>,
    pub accel_bias: Option<Vector3<f64>>,
}

/// Options of one run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub keep_rows: bool,
    pub inject: Injection,
    /// Run the INS without the filter (no DVL updates, no feedback).
    pub free_inertial: bool,
    /// Keep each epoch's A and H (for checks against the linear model).
    pub trace: bool,
    /// Diagnostic: linearise A and H at the truth instead of the estimate (what the linear
    /// covariance analysis of `auvnav paper` does); not available to a real vehicle.
    pub oracle_linearization: bool,
    /// Simulate the sensors with these models instead of the scenario's (the filter keeps
    /// the scenario's): for tests with known errors.
    pub truth_imu: Option<crate::ins::imu_model::ImuModel>,
    pub truth_dvl: Option<crate::aiding::dvl::DvlModel>,
}

#[derive(Debug, Clone)]
pub struct RunResult {
    pub epochs: Vec<EpochOut>,
    pub rows: Vec<NavRow>,
    pub counts: Counts,
    pub corrections: Corrections,
    /// The run's true gyro drift at the end (b + m), and true DVL errors.
    pub true_gyro_drift: Vector3<f64>,
    pub true_dvl: (f64, f64, f64),
    /// The first update's state estimate (before feedback), if any.
    pub first_estimate: Option<StateVector>,
    /// Per epoch (A at t_{k−1}, H at t_k) when traced.
    pub trace: Vec<(StateMatrix, SMatrix<f64, 2, 13>)>,
}

/// Correlation times and noise of the filter's model, derived from the sensor models.
#[derive(Debug, Clone, Copy)]
pub struct FilterModel {
    pub tau: CorrelationTimes,
    pub p0: StateVector,
    /// Continuous noise density (for Van Loan) and the seed-style discrete Q_k diagonal.
    pub qc: StateVector,
    pub qk: StateVector,
    pub r: f64,
    pub step: f64,
}

impl FilterModel {
    /// The 13-state model matched to the scenario's sensors. The gyro drift state is one
    /// Markov process per axis with σ² = σ_bias² + σ_markov² and the Markov correlation time
    /// (a constant bias alone: τ = 10⁹ s, a random constant); accelerometer biases and scale
    /// factors are not states of the seed's model and are left unmodelled.
    pub fn new(sc: &Scenario, earth: &dyn EarthModel, lat0: f64) -> FilterModel {
        Self::from_models(&sc.imu, &sc.dvl, &sc.initial, earth, lat0)
    }

    /// The same from the sensor models and initial uncertainty alone (for recorded data,
    /// which has no scenario).
    pub fn from_models(
        imu: &crate::ins::imu_model::ImuModel,
        d: &crate::aiding::dvl::DvlModel,
        i: &crate::sim::scenario::Initial,
        earth: &dyn EarthModel,
        lat0: f64,
    ) -> FilterModel {
        let g = &imu.gyro;
        let t = d.interval;
        let eps_sigma = (g.bias * g.bias + g.markov_sigma * g.markov_sigma).sqrt();
        let eps_tau = if g.markov_sigma > 0.0 { g.markov_time } else { 1e9 };
        let tau = CorrelationTimes { gyro: [eps_tau; 3], dvl_offset: d.offset_time, drift_angle: d.drift_time };
        let rm = earth.meridian_radius(lat0);
        let rn = earth.transverse_radius(lat0) * lat0.cos();
        let mut p0 = StateVector::zeros();
        p0[idx::LAT] = (i.position / rm).powi(2);
        p0[idx::LON] = (i.position / rn).powi(2);
        p0[idx::VE] = i.velocity.powi(2);
        p0[idx::VN] = i.velocity.powi(2);
        p0[idx::PHI_E] = i.tilt.powi(2);
        p0[idx::PHI_N] = i.tilt.powi(2);
        p0[idx::PHI_U] = i.heading.powi(2);
        for k in 0..3 {
            p0[idx::EPS_X + k] = eps_sigma.powi(2);
        }
        p0[idx::DVL_OFFSET] = d.offset_sigma.powi(2);
        p0[idx::DRIFT_ANGLE] = d.drift_sigma.powi(2);
        p0[idx::SCALE] = d.scale_sigma.powi(2);
        let mut qc = StateVector::zeros();
        let mut qk = StateVector::zeros();
        let va = imu.accel.white.powi(2);
        let ga = imu.gyro.white.powi(2);
        for (s, v) in [(idx::VE, va), (idx::VN, va), (idx::PHI_E, ga), (idx::PHI_N, ga), (idx::PHI_U, ga)] {
            qc[s] = v;
            qk[s] = v * t;
        }
        let markov_eps = if g.markov_sigma > 0.0 { eps_sigma } else { 0.0 };
        for k in 0..3 {
            qc[idx::EPS_X + k] = 2.0 * markov_eps.powi(2) / eps_tau;
            qk[idx::EPS_X + k] = markov_q(markov_eps, eps_tau, t);
        }
        qc[idx::DVL_OFFSET] = 2.0 * d.offset_sigma.powi(2) / d.offset_time;
        qk[idx::DVL_OFFSET] = markov_q(d.offset_sigma, d.offset_time, t);
        qc[idx::DRIFT_ANGLE] = 2.0 * d.drift_sigma.powi(2) / d.drift_time;
        qk[idx::DRIFT_ANGLE] = markov_q(d.drift_sigma, d.drift_time, t);
        FilterModel { tau, p0, qc, qk, r: d.noise_sigma.powi(2), step: t }
    }

    pub fn discretise(&self, a: &StateMatrix, how: Discretisation) -> (StateMatrix, StateMatrix) {
        match how {
            Discretisation::Seed => (transition_series(a, self.step).phi, StateMatrix::from_diagonal(&self.qk)),
            Discretisation::VanLoan => van_loan(a, &StateMatrix::from_diagonal(&self.qc), self.step),
        }
    }
}

/// Generate the truth of a scenario.
pub fn truth(sc: &Scenario) -> Truth {
    let earth = sc.earth.model();
    let t = &sc.trajectory;
    crate::sim::trajectory::generate(
        earth.as_ref(),
        &sc.profile,
        t.latitude.si,
        t.longitude.si,
        t.depth.si,
        sc.dt,
        sc.samples(),
        sc.record_every,
    )
}

fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// One closed-loop run.
pub fn run_once(sc: &Scenario, truth: &Truth, kind: FilterKind, seed: u64, run: u64, opt: &RunOptions) -> Result<RunResult> {
    match (sc.earth, sc.states) {
        (EarthChoice::Seed, 13) => run_in::<_, 13>(SphericalEarth::SEED, sc, truth, kind, seed, run, opt),
        (EarthChoice::Wgs84, 13) => run_in::<_, 13>(Wgs84, sc, truth, kind, seed, run, opt),
        (EarthChoice::Seed, _) => run_in::<_, 16>(SphericalEarth::SEED, sc, truth, kind, seed, run, opt),
        (EarthChoice::Wgs84, _) => run_in::<_, 16>(Wgs84, sc, truth, kind, seed, run, opt),
    }
}

fn run_in<E: EarthModel + Copy, const N: usize>(
    earth: E,
    sc: &Scenario,
    truth: &Truth,
    kind: FilterKind,
    seed: u64,
    run: u64,
    opt: &RunOptions,
) -> Result<RunResult> {
    let mut rng_init = rng(seed, 4 * run);
    let mut rng_imu = rng(seed, 4 * run + 1);
    let mut rng_dvl = rng(seed, 4 * run + 2);
    let mut rng_depth = rng(seed, 4 * run + 3);
    let dt = sc.dt;
    let r0 = &truth.records[0];
    let fm = FilterModel::new(sc, &earth, r0.nav.lat);
    let ext = AccelStates::new(sc);

    // Initial errors, drawn from the filter's own P₀ (a matched filter).
    let mut n = || -> f64 { StandardNormal.sample(&mut rng_init) };
    let i = &sc.initial;
    let (dn, de) = (i.position * n(), i.position * n());
    let dvel = Vector3::new(i.velocity * n(), i.velocity * n(), 0.0);
    let mut phi0 = Vector3::new(i.tilt * n(), i.tilt * n(), i.heading * n());
    if let Some(p) = opt.inject.phi {
        phi0 = p;
    }
    let rm = earth.meridian_radius(r0.nav.lat) + r0.nav.h;
    let rn = (earth.transverse_radius(r0.nav.lat) + r0.nav.h) * r0.nav.lat.cos();
    let nav0 = NavState {
        lat: r0.nav.lat + dn / rm,
        lon: r0.nav.lon + de / rn,
        h: r0.nav.h,
        vel: r0.nav.vel + dvel,
        c_bn: rot_exp(&(-phi0)) * r0.nav.c_bn,
    };
    let imu_model = opt.truth_imu.unwrap_or(sc.imu);
    let dvl_model = opt.truth_dvl.clone().unwrap_or_else(|| sc.dvl.clone());
    let mut imu = ImuSim::new(&imu_model, dt, &mut rng_imu);
    if let Some(b) = opt.inject.gyro_bias {
        imu.set_gyro_bias(&b);
    }
    if let Some(b) = opt.inject.accel_bias {
        imu.set_accel_bias(&b);
    }
    let mut dvl = DvlSim::new(&dvl_model, &mut rng_dvl);
    let depth = DepthSim::new(&sc.depth, &mut rng_depth);
    let mut sd = Strapdown::new(earth, &nav0, dt);
    let mut filter = make_filter::<f64, N, 2>(kind, SVector::zeros(), SMatrix::from_diagonal(&ext.embed_diag(&fm.p0, ext.p0)));
    let qk_n = ext.embed_diag(&fm.qk, ext.qk);
    let qc_n = ext.embed_diag(&fm.qc, ext.qc);
    let r_mat = Matrix2::identity() * fm.r;
    let lever = dvl.lever_arm();
    let (k1, k2) = {
        // Critically damped second-order loop with time constant τ: k₁ = 2/τ, k₂ = 1/τ².
        let tc = sc.depth.loop_time_constant;
        (2.0 / tc, 1.0 / (tc * tc))
    };
    let decay = |tau: f64| (-fm.step / tau).exp();
    let (dec_eps, dec_d, dec_a) = (decay(fm.tau.gyro[0]), decay(fm.tau.dvl_offset), decay(fm.tau.drift_angle));
    let dec_acc = decay(ext.tau);

    let mut corr = Corrections::default();
    let mut counts = Counts::default();
    let mut epochs = Vec::with_capacity(sc.epochs);
    let mut rows = Vec::with_capacity(if opt.keep_rows { sc.epochs } else { 0 });
    let mut first_estimate = None;
    let mut nav_prev = sd.nav_state();
    let mut f_prev = Vector3::new(0.0, 0.0, earth.gravity(nav_prev.lat, nav_prev.h));
    let mut last_rate = r0.w_ib_b;
    let zero = SVector::<f64, N>::zeros();
    let mut trace = Vec::new();
    // The last feedback's jump of the state (x̂⁺ − x̂⁻ = −x̂), for the FEJ transition.
    let mut jump_vel = Vector2::zeros();
    let (mut jump_lat, mut jump_lon) = (0.0, 0.0);
    // The predicted state at the last ping (where H was evaluated), for the OC transition.
    let mut nav_lin = sd.nav_state();
    let mut pending = None;

    for k in 1..=sc.epochs {
        // 1. Time update from the state at t_{k−1}.
        if !opt.free_inertial {
            let a = if opt.oracle_linearization {
                let rp = &truth.records[(k - 1) * sc.epoch_samples / truth.record_every];
                let f = crate::ins::specific_force_n(&earth, &rp.nav, &Vector3::zeros());
                system_matrix(&earth, &rp.nav, &f, &fm.tau)
            } else {
                system_matrix(&earth, &nav_prev, &f_prev, &fm.tau)
            };
            let a_n = ext.embed_a::<N>(&a, &nav_prev.c_bn);
            let (mut phi, q) = match sc.discretisation {
                Discretisation::Seed => (transition_series(&a_n, fm.step).phi, SMatrix::from_diagonal(&qk_n)),
                Discretisation::VanLoan => exact_discretisation(&a_n, &qc_n, fm.step),
            };
            if sc.jacobians == Jacobians::Fej && !opt.oracle_linearization {
                fej_transition(&mut phi, &earth, &nav_prev, &jump_vel, jump_lat, jump_lon);
            }
            jump_vel = Vector2::zeros();
            (jump_lat, jump_lon) = (0.0, 0.0);
            if opt.trace {
                trace.push((a, SMatrix::zeros()));
            }
            // Applied after the mechanization (nothing in it depends on the filter), so that
            // the observability-constrained Φ can see the predicted state of t_k.
            pending = Some((phi, q));
        }
        // 2. Mechanization over the epoch's samples.
        let s0 = (k - 1) * sc.epoch_samples;
        let mut j = s0;
        while j < s0 + sc.epoch_samples {
            let m1 = correct(imu.measure(&truth.imu[j], &mut rng_imu), &corr, dt);
            let m2 = correct(imu.measure(&truth.imu[j + 1], &mut rng_imu), &corr, dt);
            sd.update(&m1.dtheta, &m1.dv, &m2.dtheta, &m2.dv);
            // ω_ib^b at the end of the pair, extrapolated from the two sample means (each is
            // the rate at its sample's midpoint), for the lever-arm term at the ping time.
            last_rate = (1.5 * m2.dtheta - 0.5 * m1.dtheta) / dt;
            j += 2;
            if j % sc.depth_samples == 0 {
                let rec = &truth.records[j / truth.record_every];
                let d = depth.measure(-rec.nav.h, &mut rng_depth);
                sd.damp_vertical(-d, k1, k2, sc.depth.interval);
                counts.depth_updates += 1;
            }
        }
        let nav_pred = sd.nav_state();
        if let Some((mut phi, q)) = pending.take() {
            if sc.jacobians == Jacobians::Oc && !opt.oracle_linearization {
                oc_transition(&mut phi, &earth, &nav_lin, &nav_pred, nav0.lat, nav0.lon);
            }
            filter.predict(&phi, &q);
        }
        nav_lin = nav_pred;
        let rec = &truth.records[k * sc.epoch_samples / truth.record_every];
        // 3. The DVL ping.
        counts.pings += 1;
        let ping = dvl.ping(&dvl_model, &earth, rec, &mut rng_dvl);
        let mut nis = f64::NAN;
        let status = match ping {
            Ping::NoBottomLock => {
                counts.no_bottom_lock += 1;
                Status::NoBottomLock
            }
            Ping::Dropout => {
                counts.dropouts += 1;
                Status::Dropout
            }
            Ping::Velocity { v, outlier } if !opt.free_inertial => {
                if outlier {
                    counts.outliers_injected += 1;
                }
                let nav = sd.nav_state();
                let (z, mut h13) = dvl_innovation(&earth, &nav, &v, &corr, &last_rate, &lever);
                if opt.oracle_linearization {
                    h13 = measurement_matrix(&rec.nav.vel);
                }
                let mut h = SMatrix::<f64, 2, N>::zeros();
                h.fixed_view_mut::<2, 13>(0, 0).copy_from(&h13);
                if let Some(t) = trace.last_mut() {
                    t.1 = h13;
                }
                let p = filter.covariance();
                let s = h * p * h.transpose() + r_mat;
                let ni = s.try_inverse().map(|si| (z.transpose() * si * z)[0]).unwrap_or(f64::INFINITY);
                nis = ni;
                if sc.gate.is_some_and(|g| ni > g) {
                    counts.rejected += 1;
                    if outlier {
                        counts.outliers_rejected += 1;
                    }
                    Status::Rejected
                } else {
                    match filter.update(&z, &h, &r_mat) {
                        Ok(_) => {
                            let xn = filter.state();
                            let x: StateVector = xn.fixed_rows::<13>(0).into_owned();
                            if first_estimate.is_none() {
                                first_estimate = Some(x);
                            }
                            feedback(&mut sd, &mut corr, &x);
                            jump_vel = -Vector2::new(x[idx::VE], x[idx::VN]);
                            (jump_lat, jump_lon) = (-x[idx::LAT], -x[idx::LON]);
                            if N == 16 {
                                corr.accel += Vector3::new(xn[13], xn[14], xn[15]);
                            }
                            filter.set_state(&zero);
                            counts.updates += 1;
                            Status::Updated
                        }
                        Err(_) => {
                            counts.failed_updates += 1;
                            counts.rejected += 1;
                            Status::Rejected
                        }
                    }
                }
            }
            Ping::Velocity { outlier, .. } => {
                if outlier {
                    counts.outliers_injected += 1;
                }
                counts.unused += 1;
                Status::Unused
            }
        };
        // The filter's prediction of the Markov sensor errors decays; so do their corrections.
        corr.gyro *= dec_eps;
        corr.dvl_offset *= dec_d;
        corr.drift_angle *= dec_a;
        corr.accel *= dec_acc;
        f_prev = sd.take_specific_force().unwrap_or(f_prev);
        nav_prev = sd.nav_state();

        // Errors against the truth.
        let t = rec.t;
        let rm = earth.meridian_radius(rec.nav.lat) + rec.nav.h;
        let rn = (earth.transverse_radius(rec.nav.lat) + rec.nav.h) * rec.nav.lat.cos();
        let d_lat = nav_prev.lat - rec.nav.lat;
        let d_lon = nav_prev.lon - rec.nav.lon;
        let p = filter.covariance();
        let pp = Matrix2::new(p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]);
        let e = Vector2::new(d_lat, d_lon);
        let nees = pp.cholesky().map(|c| (e.transpose() * c.inverse() * e)[0]).unwrap_or(f64::NAN);
        let out = EpochOut {
            t,
            err_n: d_lat * rm,
            err_e: d_lon * rn,
            var_n: p[(0, 0)] * rm * rm,
            var_e: p[(1, 1)] * rn * rn,
            nees: if opt.free_inertial { f64::NAN } else { nees },
            nis,
            status,
        };
        epochs.push(out);
        if opt.keep_rows {
            rows.push(NavRow {
                out,
                est: nav_prev,
                truth: rec.nav,
                est_euler: euler_from_dcm(&nav_prev.c_bn),
                true_euler: (rec.heading, rec.pitch, rec.roll),
                var_heading: p[(idx::PHI_U, idx::PHI_U)],
            });
        }
    }
    Ok(RunResult {
        epochs,
        rows,
        counts,
        corrections: corr,
        true_gyro_drift: imu.gyro_drift(),
        true_dvl: (dvl.offset, dvl.drift, dvl.scale),
        first_estimate,
        trace,
    })
}

/// Φ = e^{AT} and Q_k = ∫₀ᵀ e^{As} Q_c e^{Aᵀs} ds for diagonal Q_c, by their power series
/// (the same quantities as Van Loan's block exponential, crate::math::discretize::van_loan, without
/// its dynamic 2N×2N matrix): Q_k = Σ_{n≥1} Tⁿ/n! M_n with M₁ = Q_c, M_{n+1} = A M_n + M_n Aᵀ,
/// which follows from differentiating the integral n times at T = 0. Summed until a term adds
/// nothing to Q_k in f64 (‖AT‖ ≪ 1 for filter steps of seconds).
pub fn exact_discretisation<const N: usize>(
    a: &SMatrix<f64, N, N>,
    qc: &SVector<f64, N>,
    t: f64,
) -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
    let phi = transition_series(a, t).phi;
    let mut m = SMatrix::<f64, N, N>::from_diagonal(qc);
    let mut coef = t;
    let mut q = m * coef;
    for n in 2..=60 {
        m = a * m + m * a.transpose();
        coef *= t / n as f64;
        let before = q;
        q += m * coef;
        if q == before {
            break;
        }
    }
    (phi, 0.5 * (q + q.transpose()))
}

/// Remove the estimated gyro drift and accelerometer bias (both output − true) from a sample.
#[inline]
fn correct(mut m: ImuSample, c: &Corrections, dt: f64) -> ImuSample {
    m.dtheta -= c.gyro * dt;
    m.dv -= c.accel * dt;
    m
}

/// The extended model's accelerometer-bias states ∇ (body axes, output − true), states 13–15:
/// δV̇ gains C_b^n ∇ (E, N rows), ∇ is one Markov process per axis with σ² = σ_bias² + σ_markov²
/// and the Markov correlation time (a bias alone: a random constant, τ = 10⁹ s) — the same
/// construction as the gyro-drift states.
#[derive(Debug, Clone, Copy)]
pub struct AccelStates {
    pub tau: f64,
    pub p0: f64,
    pub qc: f64,
    pub qk: f64,
}

impl AccelStates {
    pub fn new(sc: &Scenario) -> AccelStates {
        let a = &sc.imu.accel;
        let sigma = (a.bias * a.bias + a.markov_sigma * a.markov_sigma).sqrt();
        let tau = if a.markov_sigma > 0.0 { a.markov_time } else { 1e9 };
        let m = if a.markov_sigma > 0.0 { sigma } else { 0.0 };
        AccelStates { tau, p0: sigma * sigma, qc: 2.0 * m * m / tau, qk: markov_q(m, tau, sc.dvl.interval) }
    }

    /// A (13 states) embedded in N: the 13-state block, and for N = 16 the bias columns.
    pub fn embed_a<const N: usize>(&self, a13: &StateMatrix, c_bn: &nalgebra::Matrix3<f64>) -> SMatrix<f64, N, N> {
        let mut a = SMatrix::<f64, N, N>::zeros();
        a.fixed_view_mut::<13, 13>(0, 0).copy_from(a13);
        if N == 16 {
            for j in 0..3 {
                a[(idx::VE, 13 + j)] = c_bn[(0, j)];
                a[(idx::VN, 13 + j)] = c_bn[(1, j)];
                a[(13 + j, 13 + j)] = -1.0 / self.tau;
            }
        }
        a
    }

    pub fn embed_diag<const N: usize>(&self, d13: &StateVector, v: f64) -> SVector<f64, N> {
        let mut d = SVector::<f64, N>::zeros();
        d.fixed_rows_mut::<13>(0).copy_from(d13);
        for i in 13..N {
            d[i] = v;
        }
        d
    }
}

/// z = V_SINS − C_b^p v_DVL (E, N) and its Jacobian H (module docs, step 3).
pub fn dvl_innovation(
    earth: &dyn EarthModel,
    nav: &NavState,
    v_d: &Vector3<f64>,
    corr: &Corrections,
    w_ib_b: &Vector3<f64>,
    lever: &Vector3<f64>,
) -> (MeasVector, SMatrix<f64, 2, 13>) {
    let speed = v_d.x.hypot(v_d.y);
    let delta = v_d.x.atan2(v_d.y);
    let vc = (speed - corr.dvl_offset) / (1.0 + corr.scale);
    let dc = delta - corr.drift_angle;
    let v_c = Vector3::new(vc * dc.sin(), vc * dc.cos(), v_d.z / (1.0 + corr.scale));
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

/// Feed the estimate `x` back into the mechanization and the sensor corrections.
pub fn feedback<E: EarthModel>(sd: &mut Strapdown<E>, corr: &mut Corrections, x: &StateVector) {
    sd.correct(
        x[idx::LAT],
        x[idx::LON],
        &Vector3::new(x[idx::VE], x[idx::VN], 0.0),
        &Vector3::new(x[idx::PHI_E], x[idx::PHI_N], x[idx::PHI_U]),
    );
    corr.gyro += Vector3::new(x[idx::EPS_X], x[idx::EPS_Y], x[idx::EPS_Z]);
    corr.dvl_offset += x[idx::DVL_OFFSET];
    corr.drift_angle += x[idx::DRIFT_ANGLE];
    corr.scale += x[idx::SCALE];
}

/// Mergeable per-epoch statistics over runs: sums and sums of squares.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EpochStats {
    pub n: u64,
    pub sum_en: f64,
    pub sum_en2: f64,
    pub sum_ee: f64,
    pub sum_ee2: f64,
    pub sum_var_n: f64,
    pub sum_var_e: f64,
    pub sum_nees: f64,
    pub n_nees: u64,
    pub sum_nis: f64,
    pub n_nis: u64,
    pub updates: u64,
    pub no_lock: u64,
}

impl EpochStats {
    pub fn add(&mut self, e: &EpochOut) {
        self.n += 1;
        self.sum_en += e.err_n;
        self.sum_en2 += e.err_n * e.err_n;
        self.sum_ee += e.err_e;
        self.sum_ee2 += e.err_e * e.err_e;
        self.sum_var_n += e.var_n;
        self.sum_var_e += e.var_e;
        if e.nees.is_finite() {
            self.sum_nees += e.nees;
            self.n_nees += 1;
        }
        if e.nis.is_finite() {
            self.sum_nis += e.nis;
            self.n_nis += 1;
        }
        if e.status == Status::Updated {
            self.updates += 1;
        }
        if e.status == Status::NoBottomLock {
            self.no_lock += 1;
        }
    }
    pub fn merge(&mut self, o: &EpochStats) {
        self.n += o.n;
        self.sum_en += o.sum_en;
        self.sum_en2 += o.sum_en2;
        self.sum_ee += o.sum_ee;
        self.sum_ee2 += o.sum_ee2;
        self.sum_var_n += o.sum_var_n;
        self.sum_var_e += o.sum_var_e;
        self.sum_nees += o.sum_nees;
        self.n_nees += o.n_nees;
        self.sum_nis += o.sum_nis;
        self.n_nis += o.n_nis;
        self.updates += o.updates;
        self.no_lock += o.no_lock;
    }
    fn nf(&self) -> f64 {
        self.n.max(1) as f64
    }
    /// RMS over runs of the horizontal position error, m.
    pub fn rms_h(&self) -> f64 {
        ((self.sum_en2 + self.sum_ee2) / self.nf()).sqrt()
    }
    pub fn rms_n(&self) -> f64 {
        (self.sum_en2 / self.nf()).sqrt()
    }
    pub fn rms_e(&self) -> f64 {
        (self.sum_ee2 / self.nf()).sqrt()
    }
    /// Filter σ of the horizontal position error (root of the mean variance), m.
    pub fn sigma_h(&self) -> f64 {
        ((self.sum_var_n + self.sum_var_e) / self.nf()).sqrt()
    }
    pub fn sigma_n(&self) -> f64 {
        (self.sum_var_n / self.nf()).sqrt()
    }
    pub fn sigma_e(&self) -> f64 {
        (self.sum_var_e / self.nf()).sqrt()
    }
    pub fn nees(&self) -> f64 {
        if self.n_nees == 0 {
            f64::NAN
        } else {
            self.sum_nees / self.n_nees as f64
        }
    }
    pub fn nis(&self) -> f64 {
        if self.n_nis == 0 {
            f64::NAN
        } else {
            self.sum_nis / self.n_nis as f64
        }
    }
}

/// The Monte Carlo of a scenario.
#[derive(Debug, Clone)]
pub struct McResult {
    pub times: Vec<f64>,
    pub stats: Vec<EpochStats>,
    /// Run 0's nav rows and its epochs.
    pub run0: RunResult,
    pub counts: Counts,
    pub runs: usize,
    /// Each run's (time, NIS) of its accepted DVL updates, in run order, for the consistency
    /// monitor.
    pub nis_runs: Vec<Vec<(f64, f64)>>,
}

/// The (time, NIS) of a run's DVL updates (epochs without an update have no NIS).
fn update_nis(epochs: &[EpochOut]) -> Vec<(f64, f64)> {
    epochs.iter().filter(|e| e.nis.is_finite()).map(|e| (e.t, e.nis)).collect()
}

/// N runs in parallel, reproducible for any thread count.
pub fn monte_carlo(
    sc: &Scenario,
    truth: &Truth,
    kind: FilterKind,
    runs: usize,
    seed: u64,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<McResult> {
    let chunks = runs.div_ceil(CHUNK);
    type Part = (Vec<EpochStats>, Counts, Option<RunResult>, Vec<Vec<(f64, f64)>>);
    let parts: Vec<Result<Part>> = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut stats = vec![EpochStats::default(); sc.epochs];
            let mut counts = Counts::default();
            let mut first = None;
            let mut nis = Vec::new();
            for r in c * CHUNK..((c + 1) * CHUNK).min(runs) {
                let opt = RunOptions { keep_rows: r == 0, ..Default::default() };
                let res = run_once(sc, truth, kind, seed, r as u64, &opt)?;
                for (s, e) in stats.iter_mut().zip(&res.epochs) {
                    s.add(e);
                }
                counts.add(&res.counts);
                nis.push(update_nis(&res.epochs));
                if r == 0 {
                    first = Some(res);
                }
                progress(1);
            }
            Ok((stats, counts, first, nis))
        })
        .collect();
    let mut stats = vec![EpochStats::default(); sc.epochs];
    let mut counts = Counts::default();
    let mut run0 = None;
    let mut nis_runs = Vec::with_capacity(runs);
    for p in parts {
        let (s, c, f, nis) = p?;
        nis_runs.extend(nis);
        for (a, b) in stats.iter_mut().zip(&s) {
            a.merge(b);
        }
        counts.add(&c);
        if f.is_some() {
            run0 = f;
        }
    }
    let run0 = run0.expect("at least one run");
    let times = run0.epochs.iter().map(|e| e.t).collect();
    Ok(McResult { times, stats, run0, counts, runs, nis_runs })
}


#[cfg(test)]
mod tests {
    use super::*;

    fn nav_at(lat: f64, lon: f64, ve: f64, vn: f64, psi: f64) -> NavState {
        NavState { lat, lon, h: -50.0, vel: Vector3::new(ve, vn, 0.02), c_bn: crate::ins::dcm_from_euler(psi, 0.01, -0.02) }
    }

    fn transition(earth: &SphericalEarth, nav: &NavState) -> StateMatrix {
        let tau = CorrelationTimes { gyro: [3600.0; 3], dvl_offset: 300.0, drift_angle: 300.0 };
        let f = Vector3::new(2e-3, -1e-3, 9.79);
        transition_series(&system_matrix(earth, nav, &f, &tau), 10.0).phi
    }

    /// H (as the closed loop builds it, lever arm and v_U terms included) annihilates the
    /// heading-rotation direction at the state where it is evaluated, whatever the velocity.
    #[test]
    fn h_annihilates_the_heading_direction() {
        let earth = SphericalEarth::SEED;
        for (ve, vn) in [(0.0, 4.1), (0.07, 4.1), (-3.0, 1.2), (2.0, -2.0)] {
            let nav = nav_at(0.44, 2.1, ve, vn, 0.3);
            let corr = Corrections { dvl_offset: 0.01, drift_angle: 1e-3, scale: 1e-3, ..Default::default() };
            let (_, h) = dvl_innovation(&earth, &nav, &Vector3::new(0.1, 4.0, 0.0), &corr, &Vector3::new(0.0, 0.0, 0.01), &Vector3::new(0.1, 0.5, -0.2));
            let n = heading_direction(&earth, &nav, 0.43, 2.09);
            assert!((h * n).norm() < 1e-12, "{:?}", h * n);
        }
    }

    /// The OC transition maps N(prev) exactly onto N(next) in the velocity and position rows,
    /// and changes nothing but those four entries of the φ_U column.
    #[test]
    fn oc_transition_maps_the_heading_direction_between_linearisation_points() {
        let earth = SphericalEarth::SEED;
        let (lat0, lon0) = (0.43, 2.09);
        let prev = nav_at(0.44, 2.1, 0.05, 4.1, 0.01);
        let next = nav_at(0.44 + 6e-6, 2.1 + 1e-7, 0.062, 4.097, 0.012);
        let phi0 = transition(&earth, &prev);
        let mut phi = phi0;
        oc_transition(&mut phi, &earth, &prev, &next, lat0, lon0);
        let (n0, n1) = (heading_direction(&earth, &prev, lat0, lon0), heading_direction(&earth, &next, lat0, lon0));
        let u = phi * n0;
        for r in [idx::LAT, idx::LON, idx::VE, idx::VN] {
            assert!((u[r] - n1[r]).abs() <= 1e-12 * n1[r].abs().max(1e-6), "row {r}: {} vs {}", u[r], n1[r]);
        }
        let mut d = phi - phi0;
        for r in [idx::LAT, idx::LON, idx::VE, idx::VN] {
            d[(r, idx::PHI_U)] = 0.0;
        }
        assert_eq!(d, StateMatrix::zeros());
        // The plain Φ misses N(next) by the velocity change it does not know of (here 12 mm/s).
        assert!(((phi0 * n0)[idx::VN] - n1[idx::VN]).abs() > 1e-2);
    }

    /// The FEJ transition at x̂⁺ applied to N(x̂⁻) gives what the plain one gives for N(x̂⁺):
    /// it carries the feedback jump x̂⁺ − x̂⁻ (to first order in the jump, through R_N cos L).
    #[test]
    fn fej_transition_carries_the_feedback_jump() {
        let earth = SphericalEarth::SEED;
        let (lat0, lon0) = (0.43, 2.09);
        let post = nav_at(0.44, 2.1, 0.05, 4.1, 0.01);
        let (jv, jlat, jlon) = (Vector2::new(-3e-3, 2e-3), 4e-7, -2e-7);
        let pre = NavState { lat: post.lat - jlat, lon: post.lon - jlon, vel: post.vel - Vector3::new(jv.x, jv.y, 0.0), ..post };
        let phi0 = transition(&earth, &post);
        let mut phi = phi0;
        fej_transition(&mut phi, &earth, &post, &jv, jlat, jlon);
        let (n_pre, n_post) = (heading_direction(&earth, &pre, lat0, lon0), heading_direction(&earth, &post, lat0, lon0));
        // The jump is carried through the identity part of Φ; what (Φ − I) does to the jump over
        // one step (Coriolis, Schuler: ~1e-6 here) is second order and stays.
        let a = phi * n_pre + (phi0 - StateMatrix::identity()) * (n_post - n_pre);
        let b = phi0 * n_post;
        // N's position rows carry the metric R_N cos L, which the latitude jump changes by the
        // relative amount jlat·tan L ≈ 2e-7: the residual allowed is 50× that.
        let tol = 50.0 * jlat * post.lat.tan();
        for r in 0..13 {
            assert!((a[r] - b[r]).abs() <= tol * b[r].abs() + 1e-15, "row {r}: {} vs {}", a[r], b[r]);
        }
        // Without the term the velocity rows miss by the jump itself.
        assert!(((phi0 * n_pre)[idx::VN] - b[idx::VN]).abs() > 0.5 * jv.x.abs());
    }

    /// The series discretisation equals Van Loan's block exponential (Padé, a second method)
    /// on the 16-state model along the seed's path.
    #[test]
    fn series_discretisation_equals_van_loan() {
        let earth = SphericalEarth::SEED;
        let nav = NavState {
            lat: 0.44,
            lon: 2.1,
            h: -100.0,
            vel: Vector3::new(1.0, 4.0, 0.01),
            c_bn: crate::ins::dcm_from_euler(0.3, 0.01, -0.02),
        };
        let tau = CorrelationTimes { gyro: [3600.0; 3], dvl_offset: 300.0, drift_angle: 300.0 };
        let f = Vector3::new(0.01, -0.02, 9.8);
        let a13 = system_matrix(&earth, &nav, &f, &tau);
        let ext = AccelStates { tau: 600.0, p0: 1e-8, qc: 2e-10, qk: 0.0 };
        let a = ext.embed_a::<16>(&a13, &nav.c_bn);
        let mut qc = SVector::<f64, 16>::zeros();
        for (i, v) in [(2, 1e-9), (3, 1e-9), (4, 1e-12), (5, 1e-12), (6, 1e-12), (7, 1e-14), (10, 1e-5), (11, 1e-8), (14, 2e-10)] {
            qc[i] = v;
        }
        for t in [1.0, 10.0] {
            let (phi, q) = exact_discretisation(&a, &qc, t);
            let (phi_v, q_v) = van_loan(&a, &SMatrix::from_diagonal(&qc), t);
            assert!((phi - phi_v).norm() < 1e-12 * phi_v.norm());
            for i in 0..16 {
                for j in 0..16 {
                    // Relative to the entry's correlation scale, with a floor at Van Loan's own
                    // rounding (it leaves ~1e-33 where the exact value is 0).
                    let scale = (q_v[(i, i)] * q_v[(j, j)]).sqrt();
                    assert!((q[(i, j)] - q_v[(i, j)]).abs() <= 1e-9 * scale + 1e-14 * q_v.amax(), "Q[{i},{j}] {} vs {}", q[(i, j)], q_v[(i, j)]);
                }
            }
        }
    }
}
