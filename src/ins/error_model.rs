//! The seed's 13-state SINS/DVL error model: X = [δL, δλ, δV_E, δV_N, φ_E, φ_N, φ_U, ε_x, ε_y,
//! ε_z, δV_d, δΔ, δK] (seed §2, eqs. 1–10; see docs/model.md for every deviation from the print).
//!
//! Conventions (Qin 1998, the seed's reference \[3\]):
//! - φ is the misalignment of the computed frame p relative to the true n frame, with
//!   C_n^p = I − [φ×]. A vector resolved through the computed attitude reads v − φ × v, so the
//!   computed heading is ψ + φ_U (φ_U positive up, counter-clockwise; heading clockwise).
//! - Errors are computed minus true: δL = L_c − L, δV = V_c − V, ε = gyro output − true rate.
//! - The DVL states: δV_d is added to the measured ground speed, δΔ to the measured drift
//!   angle, and δK scales the ground speed by (1 + δK).
//! - The measurement is Z = V_SINS − V_DVL in (East, North).
//!
//! The error equations (A) are the first-order expansion of [`crate::ins::rates`]; the
//! measurement matrix (H) is the Jacobian of [`dvl_measurement`]. Both are checked against
//! finite differences of those nonlinear functions in the tests.

use crate::earth::EarthModel;
use crate::ins::{rot_exp, skew, NavState};
use nalgebra::{SMatrix, SVector, Vector2, Vector3};

/// Number of error states.
pub const N: usize = 13;
/// Number of measurement components (East and North velocity difference).
pub const M: usize = 2;

/// A 13-state error vector.
pub type StateVector = SVector<f64, N>;
/// A 13 × 13 matrix (A, Φ, P, Q).
pub type StateMatrix = SMatrix<f64, N, N>;
/// The 2 × 13 measurement matrix H.
pub type MeasMatrix = SMatrix<f64, M, N>;
/// A 2-component measurement.
pub type MeasVector = SVector<f64, M>;

/// Indices of the error states, in the seed's order.
pub mod idx {
    /// Index of δL, the latitude error.
    pub const LAT: usize = 0;
    /// Index of δλ, the longitude error.
    pub const LON: usize = 1;
    /// Index of δV_E.
    pub const VE: usize = 2;
    /// Index of δV_N.
    pub const VN: usize = 3;
    /// Index of φ_E.
    pub const PHI_E: usize = 4;
    /// Index of φ_N.
    pub const PHI_N: usize = 5;
    /// Index of φ_U.
    pub const PHI_U: usize = 6;
    /// Index of the gyro drift ε_x.
    pub const EPS_X: usize = 7;
    /// Index of the gyro drift ε_y.
    pub const EPS_Y: usize = 8;
    /// Index of the gyro drift ε_z.
    pub const EPS_Z: usize = 9;
    /// Index of the DVL velocity offset δV_d.
    pub const DVL_OFFSET: usize = 10;
    /// Index of the DVL drift angle δΔ.
    pub const DRIFT_ANGLE: usize = 11;
    /// Index of the DVL scale-factor error δC.
    pub const SCALE: usize = 12;
    /// Human names, with units, for outputs.
    pub const NAMES: [&str; super::N] = [
        "dLat_rad",
        "dLon_rad",
        "dVE_mps",
        "dVN_mps",
        "phiE_rad",
        "phiN_rad",
        "phiU_rad",
        "eps_x_radps",
        "eps_y_radps",
        "eps_z_radps",
        "dVd_mps",
        "dDelta_rad",
        "dK",
    ];
}

/// Correlation times of the first-order Markov states (seed eqs. 5–6); β = 1/τ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrelationTimes {
    /// Gyro drift correlation times (x, y, z), s.
    pub gyro: [f64; 3],
    /// DVL velocity offset correlation time, s.
    pub dvl_offset: f64,
    /// DVL drift angle correlation time, s.
    pub drift_angle: f64,
}

/// Continuous-time system matrix A(t) of Ẋ = A X + W (seed eqs. 1–8), built from the current
/// navigation state `nav` (latitude, height, velocity, C_b^n) and the specific force in n.
///
/// The vertical channel is outside the model (the seed's), so terms in v_U, δh and δV_U are
/// dropped; with v_U = 0 and h = 0 on a sphere this is exactly the seed's (corrected) form.
pub fn system_matrix(
    earth: &dyn EarthModel,
    nav: &NavState,
    f_n: &Vector3<f64>,
    tau: &CorrelationTimes,
) -> StateMatrix {
    use idx::*;
    let l = nav.lat;
    let (s, c) = l.sin_cos();
    let t = s / c;
    let sec2 = 1.0 / (c * c);
    let rm = earth.meridian_radius(l) + nav.h;
    let rn = earth.transverse_radius(l) + nav.h;
    let w = earth.rate();
    let (ve, vn) = (nav.vel.x, nav.vel.y);
    let mut a = StateMatrix::zeros();

    // Position (seed eq. 1).
    a[(LAT, VN)] = 1.0 / rm;
    a[(LON, VE)] = 1.0 / (rn * c);
    a[(LON, LAT)] = ve * t / (rn * c);

    // Velocity (seed eq. 2, with the up specific force; seed-notes §4). From
    // v̇_E = f_E + (2ω sinL + v_E tanL/R_N) v_N and v̇_N = f_N − (2ω sinL + v_E tanL/R_N) v_E.
    a[(VE, LAT)] = 2.0 * w * c * vn + ve * vn * sec2 / rn;
    a[(VE, VE)] = vn * t / rn;
    a[(VE, VN)] = 2.0 * w * s + ve * t / rn;
    a[(VN, LAT)] = -(2.0 * w * c * ve + ve * ve * sec2 / rn);
    a[(VN, VE)] = -2.0 * (w * s + ve * t / rn);
    // f^n × φ: the computed frame resolves f as f − φ × f = f + f × φ.
    a[(VE, PHI_N)] = -f_n.z;
    a[(VE, PHI_U)] = f_n.y;
    a[(VN, PHI_E)] = f_n.z;
    a[(VN, PHI_U)] = -f_n.x;

    // Attitude (seed eq. 3): φ̇ = −ω_in × φ + δω_in − C_b^n ε.
    let w_in = Vector3::new(-vn / rm, w * c + ve / rn, w * s + ve * t / rn);
    let wx = -skew(&w_in);
    for i in 0..3 {
        for j in 0..3 {
            a[(PHI_E + i, PHI_E + j)] = wx[(i, j)];
            a[(PHI_E + i, EPS_X + j)] = -nav.c_bn[(i, j)];
        }
    }
    a[(PHI_E, VN)] = -1.0 / rm;
    a[(PHI_N, VE)] = 1.0 / rn;
    a[(PHI_N, LAT)] = -w * s;
    a[(PHI_U, VE)] = t / rn;
    a[(PHI_U, LAT)] = w * c + ve * sec2 / rn;

    // Sensor error states (seed eqs. 5–6): first-order Markov, and a random constant δK.
    for k in 0..3 {
        a[(EPS_X + k, EPS_X + k)] = -1.0 / tau.gyro[k];
    }
    a[(DVL_OFFSET, DVL_OFFSET)] = -1.0 / tau.dvl_offset;
    a[(DRIFT_ANGLE, DRIFT_ANGLE)] = -1.0 / tau.drift_angle;
    a
}

/// Track angle of a horizontal velocity: atan2(v_E, v_N), clockwise from North.
#[inline]
pub fn track_angle(vel: &Vector3<f64>) -> f64 {
    vel.x.atan2(vel.y)
}

/// The nonlinear DVL measurement (seed §2.2, Fig. 1): Z = V_SINS − V_DVL in (E, N).
///
/// The DVL measures ground speed V and drift angle Δ relative to the hull; the navigation
/// resolves them through the computed attitude along the computed track angle ψ_p + Δ:
///   V_DVL = C_n^p ((1 + δK) V + δV_d) [sin(ψ_v + δΔ), cos(ψ_v + δΔ), 0]ᵀ, C_n^p = exp(−[φ×]),
///   V_SINS = V + δV,
/// where V, ψ_v are the true ground speed and track. `vel` is the true velocity; `x` the error
/// state. Noise-free and error-free, Z = 0.
pub fn dvl_measurement(vel: &Vector3<f64>, x: &StateVector) -> MeasVector {
    use idx::*;
    let speed = (vel.x * vel.x + vel.y * vel.y).sqrt();
    let track = track_angle(vel);
    let ground = (1.0 + x[SCALE]) * speed + x[DVL_OFFSET];
    let dir = track + x[DRIFT_ANGLE];
    let v_dvl_n = Vector3::new(ground * dir.sin(), ground * dir.cos(), 0.0);
    let phi = Vector3::new(x[PHI_E], x[PHI_N], x[PHI_U]);
    let v_dvl_p = rot_exp(&(-phi)) * v_dvl_n;
    Vector2::new(vel.x + x[VE] - v_dvl_p.x, vel.y + x[VN] - v_dvl_p.y)
}

/// Measurement matrix H = ∂Z/∂X at X = 0 of [`dvl_measurement`]:
///   Z_E =  δV_E − v_N φ_U − v_N δΔ − v_E δK − sin ψ_v δV_d
///   Z_N =  δV_N + v_E φ_U + v_E δΔ − v_N δK − cos ψ_v δV_d
/// (the seed's eq. 9 north row exactly; its east row with the overall sign corrected).
pub fn measurement_matrix(vel: &Vector3<f64>) -> MeasMatrix {
    use idx::*;
    let (ve, vn) = (vel.x, vel.y);
    let (st, ct) = track_angle(vel).sin_cos();
    let mut h = MeasMatrix::zeros();
    h[(0, VE)] = 1.0;
    h[(0, PHI_U)] = -vn;
    h[(0, DRIFT_ANGLE)] = -vn;
    h[(0, SCALE)] = -ve;
    h[(0, DVL_OFFSET)] = -st;
    h[(1, VN)] = 1.0;
    h[(1, PHI_U)] = ve;
    h[(1, DRIFT_ANGLE)] = ve;
    h[(1, SCALE)] = -vn;
    h[(1, DVL_OFFSET)] = -ct;
    h
}

/// Horizontal position error in metres (north, east) of an error state at latitude `lat`.
pub fn position_error_ne(earth: &dyn EarthModel, lat: f64, h: f64, d_lat: f64, d_lon: f64) -> (f64, f64) {
    ((earth.meridian_radius(lat) + h) * d_lat, (earth.transverse_radius(lat) + h) * lat.cos() * d_lon)
}

/// Where the filter's Jacobians are evaluated (scenario key `filter.jacobians`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Jacobians {
    /// Plain EKF: A at the corrected state of t_{k−1}, H at the predicted state of t_k.
    #[default]
    Estimate,
    /// First-estimates Jacobian (Huang, Mourikis & Roumeliotis 2010): Φ_k additionally
    /// carries the feedback jump of t_{k−1} (see [`crate::nav::model::fej_transition`]), so that Φ_k maps the
    /// heading-rotation direction at the *predicted* state of t_{k−1} (where H_{k−1} was
    /// evaluated) to the one at the predicted state of t_k (where H_k is evaluated).
    Fej,
    /// Observability-constrained (Huang et al. 2010; Hesch et al. 2014): the δV and δp rows of
    /// Φ_k's φ_U column are set so that Φ_k maps the heading-rotation direction at the predicted
    /// state of t_{k−1} exactly onto the one at the predicted state of t_k ([`crate::nav::model::oc_transition`]).
    Oc,
}

impl Jacobians {
    /// Parse `estimate`, `fej` or `oc`.
    pub fn parse(s: &str) -> crate::error::Result<Jacobians> {
        match s {
            "estimate" => Ok(Jacobians::Estimate),
            "fej" => Ok(Jacobians::Fej),
            "oc" => Ok(Jacobians::Oc),
            other => Err(crate::error::Error::invalid(
                "jacobians",
                format!("jacobians must be `estimate`, `fej` or `oc`, got `{other}`"),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::earth::SphericalEarth;
    use crate::ins::{dcm_from_euler, rates, specific_force_n};

    fn fd_h(vel: &Vector3<f64>) -> MeasMatrix {
        let mut h = MeasMatrix::zeros();
        for j in 0..N {
            // Step scaled to the state's typical size so the difference is well conditioned.
            let step = match j {
                idx::LAT | idx::LON => 1e-7,
                idx::VE | idx::VN | idx::DVL_OFFSET => 1e-4,
                idx::SCALE => 1e-6,
                _ => 1e-6,
            };
            let mut xp = StateVector::zeros();
            xp[j] = step;
            let zp = dvl_measurement(vel, &xp);
            let zm = dvl_measurement(vel, &(-xp));
            h.set_column(j, &((zp - zm) / (2.0 * step)));
        }
        h
    }

    #[test]
    fn h_is_the_jacobian_of_the_nonlinear_dvl_measurement() {
        for &speed in &[0.5, 4.115_555, 12.0] {
            for k in 0..12 {
                let psi = k as f64 * 30.0_f64.to_radians() + 0.1;
                let vel = Vector3::new(speed * psi.sin(), speed * psi.cos(), 0.0);
                let h = measurement_matrix(&vel);
                let h_fd = fd_h(&vel);
                for i in 0..M {
                    for j in 0..N {
                        let scale = h[(i, j)].abs().max(1.0);
                        assert!(
                            (h[(i, j)] - h_fd[(i, j)]).abs() <= 1e-6 * scale,
                            "H[{i},{j}] = {} but FD gives {} (speed {speed}, psi {psi})",
                            h[(i, j)],
                            h_fd[(i, j)]
                        );
                    }
                }
                assert!(dvl_measurement(&vel, &StateVector::zeros()).norm() < 1e-12);
            }
        }
    }

    /// Error rate of the nonlinear navigation equations: computed minus true, for the error
    /// state `x` applied to the true state `s` driven by the exact sensor outputs f_b, ω_b.
    fn nonlinear_error_rate(
        earth: &SphericalEarth,
        s: &NavState,
        f_b: &Vector3<f64>,
        w_b: &Vector3<f64>,
        x: &StateVector,
    ) -> StateVector {
        use idx::*;
        let phi = Vector3::new(x[PHI_E], x[PHI_N], x[PHI_U]);
        let c_np = rot_exp(&(-phi));
        let sc = NavState {
            lat: s.lat + x[LAT],
            lon: s.lon + x[LON],
            h: s.h,
            vel: s.vel + Vector3::new(x[VE], x[VN], 0.0),
            c_bn: c_np * s.c_bn,
        };
        let eps = Vector3::new(x[EPS_X], x[EPS_Y], x[EPS_Z]);
        let rt = rates(earth, s, f_b, w_b);
        let rc = rates(earth, &sc, f_b, &(w_b + eps));
        // Ċ_n^p = Ċ_b^p C_n^b + C_b^p Ċ_n^b; to first order Ċ_n^p = −[φ̇×].
        let c_dot = rc.c_bn * s.c_bn.transpose() + sc.c_bn * rt.c_bn.transpose();
        let anti = 0.5 * (c_dot - c_dot.transpose());
        let mut d = StateVector::zeros();
        d[LAT] = rc.lat - rt.lat;
        d[LON] = rc.lon - rt.lon;
        d[VE] = rc.vel.x - rt.vel.x;
        d[VN] = rc.vel.y - rt.vel.y;
        d[PHI_E] = anti[(2, 1)] * -1.0;
        d[PHI_N] = anti[(0, 2)] * -1.0;
        d[PHI_U] = anti[(1, 0)] * -1.0;
        d
    }

    #[test]
    fn a_is_the_jacobian_of_the_nonlinear_navigation_equations() {
        let earth = SphericalEarth::SEED;
        let tau = CorrelationTimes { gyro: [3600.0; 3], dvl_offset: 300.0, drift_angle: 300.0 };
        for &(lat_deg, heading_deg, speed, pitch, roll) in &[
            (25.0, 0.0, 4.115_555, 0.0, 0.0),
            (25.0, 37.0, 4.115_555, 0.0, 0.0),
            (60.0, 200.0, 10.0, 0.05, -0.08),
            (-40.0, 95.0, 2.0, -0.02, 0.1),
        ] {
            let psi: f64 = (heading_deg as f64).to_radians();
            let vel = Vector3::new(speed * psi.sin(), speed * psi.cos(), 0.0);
            let c_bn = dcm_from_euler(psi, pitch, roll);
            let s = NavState { lat: (lat_deg as f64).to_radians(), lon: 2.0, h: 0.0, vel, c_bn };
            // A manoeuvring vehicle: an arbitrary horizontal acceleration and body rate.
            let v_dot = Vector3::new(0.03, -0.02, 0.0);
            let f_n = specific_force_n(&earth, &s, &v_dot);
            let f_b = c_bn.transpose() * f_n;
            let w_b = Vector3::new(1e-3, -2e-3, 5e-3);
            let a = system_matrix(&earth, &s, &f_n, &tau);
            for j in 0..7 {
                let step = if j < 2 { 1e-7 } else if j < 4 { 1e-3 } else { 1e-5 };
                let mut dx = StateVector::zeros();
                dx[j] = step;
                let col = (nonlinear_error_rate(&earth, &s, &f_b, &w_b, &dx)
                    - nonlinear_error_rate(&earth, &s, &f_b, &w_b, &(-dx)))
                    / (2.0 * step);
                for i in 0..7 {
                    let tol = 1e-6 * a[(i, j)].abs() + 1e-12 / step.min(1.0) * 1e-3;
                    assert!(
                        (a[(i, j)] - col[i]).abs() <= tol.max(1e-13),
                        "A[{i},{j}] = {:e} but FD gives {:e} at lat {lat_deg}, heading {heading_deg}",
                        a[(i, j)],
                        col[i]
                    );
                }
            }
            // Gyro drift columns: −C_b^n.
            for j in 7..10 {
                let step = 1e-7;
                let mut dx = StateVector::zeros();
                dx[j] = step;
                let col = (nonlinear_error_rate(&earth, &s, &f_b, &w_b, &dx)
                    - nonlinear_error_rate(&earth, &s, &f_b, &w_b, &(-dx)))
                    / (2.0 * step);
                for i in 0..7 {
                    assert!((a[(i, j)] - col[i]).abs() < 1e-7, "A[{i},{j}] {} vs {}", a[(i, j)], col[i]);
                }
            }
        }
    }
}
