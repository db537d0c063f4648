//! The error-state filter's model: P₀, Q (continuous and discrete) and correlation times
//! derived from the sensor models, the extended model's accelerometer-bias states, where the
//! Jacobians are evaluated (plain EKF, FEJ, observability-constrained), the discretisation of
//! the actual filter interval, and the closed-loop feedback of an estimate into the
//! mechanization.

use crate::math::discretize::{markov_q, transition_series};
use crate::earth::EarthModel;
use crate::ins::error_model::{idx, CorrelationTimes, StateMatrix, StateVector};
use crate::ins::imu_model::ImuModel;
use crate::ins::NavState;
use crate::ins::strapdown::Strapdown;
use super::config::Initial;
pub use crate::ins::corrections::Corrections;
pub use crate::ins::error_model::Jacobians;
use nalgebra::{SMatrix, SVector, Vector2, Vector3};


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
/// column (N\[φ_U\] = 1) so that those rows of Φ_k N_{k−1} equal N_k — the minimal change of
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

/// Correlation times and noise of the filter's model, derived from the sensor models.
#[derive(Debug, Clone, Copy)]
pub struct FilterModel {
    /// Correlation times of the Markov states.
    pub tau: CorrelationTimes,
    /// Initial variances (the diagonal of P₀).
    pub p0: StateVector,
    /// Continuous noise density (for Van Loan) and the seed-style discrete Q_k diagonal.
    pub qc: StateVector,
    /// The seed-style discrete Q_k diagonal at the nominal step.
    pub qk: StateVector,
    /// Variance of one DVL velocity component, (m/s)².
    pub r: f64,
    /// The nominal filter step (the DVL interval), s.
    pub step: f64,
    white_accel: f64,
    white_gyro: f64,
    markov_eps: f64,
    offset_sigma: f64,
    drift_sigma: f64,
}

impl FilterModel {
    /// The 13-state model matched to the scenario's sensors. The gyro drift state is one
    /// Markov process per axis with σ² = σ_bias² + σ_markov² and the Markov correlation time
    /// (a constant bias alone: τ = 10⁹ s, a random constant); accelerometer biases and scale
    /// factors are not states of the seed's model and are left unmodelled.
    pub fn from_models(
        imu: &crate::ins::imu_model::ImuModel,
        d: &crate::aiding::dvl::DvlModel,
        i: &Initial,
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
        FilterModel { tau, p0, qc, qk, r: d.noise_sigma.powi(2), step: t, white_accel: va, white_gyro: ga, markov_eps, offset_sigma: d.offset_sigma, drift_sigma: d.drift_sigma }
    }

    /// Pin the seed DVL slot `i` (0 offset δV_d, 1 drift angle δΔ, 2 scale δC): P₀ = 0 and
    /// Q = 0, so the filter holds that error at zero (a named layout that leaves the block
    /// out, crate::nav::layout).
    pub fn pin_dvl(&mut self, i: usize) {
        let s = [idx::DVL_OFFSET, idx::DRIFT_ANGLE, idx::SCALE][i];
        self.p0[s] = 0.0;
        self.qc[s] = 0.0;
        self.qk[s] = 0.0;
        match i {
            0 => self.offset_sigma = 0.0,
            1 => self.drift_sigma = 0.0,
            _ => {}
        }
    }

    /// The gyro-drift slots 7–9 as the Markov part of the bias only (σ_m and τ, not
    /// √(b² + σ_m²)), for a layout with the `gyro_bias_constant` block, which carries the random
    /// constant b (crate::nav::layout, "Two-state IMU bias"): P₀ = σ_m², Q_c = 2σ_m²/τ, A's
    /// −1/τ. Without a Markov part (σ_m = 0) the slots are held at zero (P₀ = 0, Q = 0).
    pub fn gyro_markov_only(&mut self, imu: &ImuModel) {
        let g = &imu.gyro;
        let tau = if g.markov_sigma > 0.0 { g.markov_time } else { 1e9 };
        self.tau.gyro = [tau; 3];
        self.markov_eps = g.markov_sigma;
        for k in 0..3 {
            self.p0[idx::EPS_X + k] = g.markov_sigma.powi(2);
            self.qc[idx::EPS_X + k] = 2.0 * g.markov_sigma.powi(2) / tau;
            self.qk[idx::EPS_X + k] = markov_q(g.markov_sigma, tau, self.step);
        }
    }

    /// The seed-style diagonal Q_k over a filter step of `step` s (white noise integrated, the
    /// exact discrete variance of each Markov state); `qk` is this at the nominal `step`.
    pub fn qk_for(&self, step: f64) -> StateVector {
        if step == self.step {
            return self.qk;
        }
        let mut qk = StateVector::zeros();
        for (s, v) in [(idx::VE, self.white_accel), (idx::VN, self.white_accel), (idx::PHI_E, self.white_gyro), (idx::PHI_N, self.white_gyro), (idx::PHI_U, self.white_gyro)] {
            qk[s] = v * step;
        }
        for k in 0..3 {
            qk[idx::EPS_X + k] = markov_q(self.markov_eps, self.tau.gyro[k], step);
        }
        qk[idx::DVL_OFFSET] = markov_q(self.offset_sigma, self.tau.dvl_offset, step);
        qk[idx::DRIFT_ANGLE] = markov_q(self.drift_sigma, self.tau.drift_angle, step);
        qk
    }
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

/// The extended model's accelerometer-bias states ∇ (body axes, output − true), states 13–15:
/// δV̇ gains C_b^n ∇ (E, N rows), ∇ is one Markov process per axis with σ² = σ_bias² + σ_markov²
/// and the Markov correlation time (a bias alone: a random constant, τ = 10⁹ s) — the same
/// construction as the gyro-drift states.
#[derive(Debug, Clone, Copy)]
pub struct AccelStates {
    /// Correlation time, s (10⁹ s: a random constant).
    pub tau: f64,
    /// Initial variance, (m/s²)².
    pub p0: f64,
    /// Continuous driving noise density.
    pub qc: f64,
    /// Q_k over the nominal step.
    pub qk: f64,
    /// σ of the Markov part (0 for a constant bias).
    pub markov_sigma: f64,
    /// The nominal step of `qk`, s.
    pub step: f64,
}

impl AccelStates {
    /// The states of the IMU model's accelerometer triad, Q_k for a filter step `step`.
    pub fn new(imu: &ImuModel, step: f64) -> AccelStates {
        let a = &imu.accel;
        let sigma = (a.bias * a.bias + a.markov_sigma * a.markov_sigma).sqrt();
        let tau = if a.markov_sigma > 0.0 { a.markov_time } else { 1e9 };
        let m = if a.markov_sigma > 0.0 { sigma } else { 0.0 };
        AccelStates { tau, p0: sigma * sigma, qc: 2.0 * m * m / tau, qk: markov_q(m, tau, step), markov_sigma: m, step }
    }

    /// The Markov part of the accelerometer bias only (σ_m, τ; P₀ = σ_m²), for a layout with
    /// the `accel_bias_constant` block, which carries the random constant b (crate::nav::layout,
    /// "Two-state IMU bias"). σ_m = 0: the states are held at zero.
    pub fn markov_part(imu: &ImuModel, step: f64) -> AccelStates {
        let a = &imu.accel;
        let m = a.markov_sigma;
        let tau = if m > 0.0 { a.markov_time } else { 1e9 };
        AccelStates { tau, p0: m * m, qc: 2.0 * m * m / tau, qk: markov_q(m, tau, step), markov_sigma: m, step }
    }

    /// Q_k of a bias state over a step of `step` s.
    pub fn qk_for(&self, step: f64) -> f64 {
        if step == self.step {
            self.qk
        } else {
            markov_q(self.markov_sigma, self.tau, step)
        }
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

    /// An `N`-state diagonal: the 13 of `d13`, then `v` for each extra (accelerometer-bias) state.
    pub fn embed_diag<const N: usize>(&self, d13: &StateVector, v: f64) -> SVector<f64, N> {
        let mut d = SVector::<f64, N>::zeros();
        d.fixed_rows_mut::<13>(0).copy_from(d13);
        for i in 13..N {
            d[i] = v;
        }
        d
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::aiding::dvl::dvl_innovation;
    use crate::earth::SphericalEarth;
    use crate::ins::error_model::system_matrix;
    use crate::math::discretize::van_loan;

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
        let ext = AccelStates { tau: 600.0, p0: 1e-8, qc: 2e-10, qk: 0.0, markov_sigma: 0.0, step: 10.0 };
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
