//! Navigation state and the continuous navigation equations in the local-level ENU frame.
//!
//! Frames (as in the seed and its reference \[3\], Qin 1998):
//! - navigation frame n: local level, x East, y North, z Up;
//! - body frame b: x to the right (starboard), y forward, z up (RFU);
//! - heading ψ is measured clockwise from North, pitch θ nose-up positive, roll γ
//!   starboard-down positive, and C_b^n = R_z(−ψ) R_x(θ) R_y(γ).
//!
//! The equations (Titterton & Weston 2004 §3.5; Qin 1998 ch. 7), for latitude L, longitude λ,
//! height h (up; a depth is −h) and ENU velocity v:
//!   L̇ = v_N/(R_M+h),  λ̇ = v_E/((R_N+h) cos L),  ḣ = v_U,
//!   v̇ = C_b^n f^b − (2ω_ie^n + ω_en^n) × v + g^n,
//!   Ċ_b^n = C_b^n [ω_ib^b×] − [ω_in^n×] C_b^n,
//! with ω_ie^n = ω_ie [0, cos L, sin L] and ω_en^n = [−v_N/(R_M+h), v_E/(R_N+h), v_E tan L/(R_N+h)].

use crate::earth::EarthModel;
use nalgebra::{Matrix3, Vector3};

/// Skew-symmetric matrix [v×], so that [v×] w = v × w.
#[inline]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// exp([φ×]): the rotation matrix of rotation vector φ (Rodrigues' formula).
pub fn rot_exp(phi: &Vector3<f64>) -> Matrix3<f64> {
    let a = phi.norm();
    let k = skew(phi);
    if a < 1e-8 {
        // Series to second order keeps full precision for tiny angles.
        return Matrix3::identity() + k + 0.5 * k * k;
    }
    Matrix3::identity() + (a.sin() / a) * k + ((1.0 - a.cos()) / (a * a)) * k * k
}

/// C_b^n from heading ψ (clockwise from North), pitch θ and roll γ, all in radians.
pub fn dcm_from_euler(heading: f64, pitch: f64, roll: f64) -> Matrix3<f64> {
    let (sp, cp) = (-heading).sin_cos();
    let rz = Matrix3::new(cp, -sp, 0.0, sp, cp, 0.0, 0.0, 0.0, 1.0);
    let (st, ct) = pitch.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, ct, -st, 0.0, st, ct);
    let (sg, cg) = roll.sin_cos();
    let ry = Matrix3::new(cg, 0.0, sg, 0.0, 1.0, 0.0, -sg, 0.0, cg);
    rz * rx * ry
}

/// (heading, pitch, roll) of C_b^n, the inverse of [`dcm_from_euler`]; heading in [0, 2π).
pub fn euler_from_dcm(c: &Matrix3<f64>) -> (f64, f64, f64) {
    // Forward axis in n is the second column: [sinψ cosθ, cosψ cosθ, sinθ].
    let pitch = c[(2, 1)].clamp(-1.0, 1.0).asin();
    let heading = c[(0, 1)].atan2(c[(1, 1)]).rem_euclid(2.0 * std::f64::consts::PI);
    // Third row: [−sinγ cosθ, sinθ, cosγ cosθ].
    let roll = (-c[(2, 0)]).atan2(c[(2, 2)]);
    (heading, pitch, roll)
}

/// The navigation solution: position, ENU velocity and attitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavState {
    /// Latitude, rad.
    pub lat: f64,
    /// Longitude, rad.
    pub lon: f64,
    /// Height above the reference surface, m (up positive; depth = −h).
    pub h: f64,
    /// Velocity in n (E, N, U), m/s.
    pub vel: Vector3<f64>,
    /// Attitude matrix C_b^n.
    pub c_bn: Matrix3<f64>,
}

/// Earth rate resolved in n: ω_ie^n = ω_ie [0, cos L, sin L].
#[inline]
pub fn earth_rate_n(earth: &dyn EarthModel, lat: f64) -> Vector3<f64> {
    let w = earth.rate();
    Vector3::new(0.0, w * lat.cos(), w * lat.sin())
}

/// Transport rate ω_en^n = [−v_N/(R_M+h), v_E/(R_N+h), v_E tan L/(R_N+h)].
#[inline]
pub fn transport_rate_n(earth: &dyn EarthModel, lat: f64, h: f64, v: &Vector3<f64>) -> Vector3<f64> {
    let rm = earth.meridian_radius(lat) + h;
    let rn = earth.transverse_radius(lat) + h;
    Vector3::new(-v.y / rm, v.x / rn, v.x * lat.tan() / rn)
}

/// Time derivatives of the navigation state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavRates {
    /// Latitude L, rad.
    pub lat: f64,
    /// Longitude λ, rad.
    pub lon: f64,
    /// Height h, m (negative below the surface).
    pub h: f64,
    /// Velocity in ENU, m/s.
    pub vel: Vector3<f64>,
    /// Attitude: the body-to-navigation direction cosine matrix C_b^n.
    pub c_bn: Matrix3<f64>,
}

/// The navigation equations (module docs) for specific force `f_b` and angular rate `w_ib_b`,
/// both in the body frame.
pub fn rates(earth: &dyn EarthModel, s: &NavState, f_b: &Vector3<f64>, w_ib_b: &Vector3<f64>) -> NavRates {
    let rm = earth.meridian_radius(s.lat) + s.h;
    let rn = earth.transverse_radius(s.lat) + s.h;
    let w_ie = earth_rate_n(earth, s.lat);
    let w_en = transport_rate_n(earth, s.lat, s.h, &s.vel);
    let g_n = Vector3::new(0.0, 0.0, -earth.gravity(s.lat, s.h));
    let vel = s.c_bn * f_b - (2.0 * w_ie + w_en).cross(&s.vel) + g_n;
    let c_bn = s.c_bn * skew(w_ib_b) - skew(&(w_ie + w_en)) * s.c_bn;
    NavRates { lat: s.vel.y / rm, lon: s.vel.x / (rn * s.lat.cos()), h: s.vel.z, vel, c_bn }
}

/// Specific force in n that keeps velocity rate `v_dot` at state `s`:
/// f^n = v̇ + (2ω_ie^n + ω_en^n) × v − g^n.
pub fn specific_force_n(earth: &dyn EarthModel, s: &NavState, v_dot: &Vector3<f64>) -> Vector3<f64> {
    let w_ie = earth_rate_n(earth, s.lat);
    let w_en = transport_rate_n(earth, s.lat, s.h, &s.vel);
    let g_n = Vector3::new(0.0, 0.0, -earth.gravity(s.lat, s.h));
    v_dot + (2.0 * w_ie + w_en).cross(&s.vel) - g_n
}

/// One IMU sample: the increments over its interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Angle increment Δθ over the sample, rad.
    pub dtheta: Vector3<f64>,
    /// Velocity increment Δv over the sample, m/s.
    pub dv: Vector3<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_round_trip_and_axes() {
        for &(h, p, r) in &[(0.3, 0.1, -0.2), (3.0, -0.4, 0.5), (5.9, 0.0, 0.0)] {
            let c = dcm_from_euler(h, p, r);
            assert!((c.transpose() * c - Matrix3::identity()).norm() < 1e-14);
            let (h2, p2, r2) = euler_from_dcm(&c);
            assert!((h - h2).abs() < 1e-12 && (p - p2).abs() < 1e-12 && (r - r2).abs() < 1e-12);
        }
        // Heading 90°: forward points East, right points South.
        let c = dcm_from_euler(std::f64::consts::FRAC_PI_2, 0.0, 0.0);
        assert!((c * Vector3::y() - Vector3::x()).norm() < 1e-15);
        assert!((c * Vector3::x() + Vector3::y()).norm() < 1e-15);
        // Positive roll lowers the starboard side.
        let c = dcm_from_euler(0.0, 0.0, 0.1);
        assert!((c * Vector3::x()).z < 0.0);
    }

    #[test]
    fn rodrigues_matches_series_exponential() {
        let phi = Vector3::new(0.3, -0.5, 0.2);
        let k = skew(&phi);
        let mut term = Matrix3::identity();
        let mut sum = Matrix3::identity();
        for n in 1..30 {
            term = term * k / n as f64;
            sum += term;
        }
        assert!((rot_exp(&phi) - sum).norm() < 1e-14);
    }
}
