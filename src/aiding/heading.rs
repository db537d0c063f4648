//! Heading from a magnetic compass, an AHRS or a gyrocompass: a scalar measurement of the yaw.
//!
//! The heading ψ is the Euler yaw of C_b^n (crate::ins::equations: clockwise from north, the
//! direction of the body's forward axis in the horizontal plane). With f = C_b^n e_y the forward
//! axis resolved in ENU, f = (sin ψ cos θ, cos ψ cos θ, sin θ),
//!
//! ```text
//! ψ = atan2(f_E, f_N).
//! ```
//!
//! A magnetic compass measures the magnetic heading ψ_m; the true heading is ψ_m + D with D the
//! declination (crate::earth::magnetic, east positive). An AHRS or a gyrocompass that gives the
//! true heading has D = 0.
//!
//! # Innovation and Jacobian
//!
//! As every aid of the crate (crate::ins::error_model: Z = computed − measured), the innovation
//! is the computed heading minus the measured one, wrapped to (−π, π\]:
//!
//! ```text
//! z = wrap(ψ̂ − (ψ_m + D)),   R = σ_ψ².
//! ```
//!
//! (the same as z′ = wrap(ψ_m + D − ψ̂) with H′ = −H.) The computed attitude is
//! Ĉ_b^n = (I − \[φ×\]) C_b^n (Qin 1998), so the computed forward axis is f̂ = f − φ × f = f + f × φ:
//!
//! ```text
//! δf_E = f_N φ_U − f_U φ_N,   δf_N = f_U φ_E − f_E φ_U,
//! δψ = (f_N δf_E − f_E δf_N) / (f_E² + f_N²)
//!    = φ_U − f_U (f_E φ_E + f_N φ_N) / (f_E² + f_N²)
//!    = φ_U − tan θ (sin ψ φ_E + cos ψ φ_N).
//! ```
//!
//! So H has three non-zero entries, H\[φ_U\] = 1 (level: the computed heading is ψ + φ_U, as
//! error_model's conventions say) and the roll/pitch coupling of the Euler yaw
//! H\[φ_E\] = −tan θ sin ψ, H\[φ_N\] = −tan θ cos ψ: a pitched vehicle's yaw also moves when the
//! frame tilts about a horizontal axis. The roll does not enter (the forward axis does not move
//! with it). The tests check H against finite differences of ψ(exp(−\[φ×\]) C_b^n).
//!
//! Near θ = ±90° the yaw is undefined (f_E² + f_N² → 0) and no update is formed.
//!
//! # A simulated heading sensor
//! A scenario's `[heading_sensor]` table ([`HeadingSensorSpec`]) adds a compass or AHRS to the
//! simulation (crate::sim::sensors::HeadingSim): every `interval` (a whole number of DVL
//! intervals) it reports ψ_m = wrap(ψ + b + σ n), n ~ N(0, 1), with ψ the vehicle's true heading
//! and b a constant `bias` the filter is not told (default 0: an uncompensated deviation, for
//! robustness studies); the filter is given σ.

use crate::error::Result;
use crate::ins::error_model::idx;
use crate::ins::NavState;
use crate::math::units::{Angle, Qty, Time};
use nalgebra::{Matrix3, SMatrix};
use serde::Deserialize;
use std::f64::consts::PI;

/// The `[heading_sensor]` scenario table (module docs, "A simulated heading sensor").
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadingSensorSpec {
    /// Time between headings (a whole number of `dvl.interval`s).
    pub interval: Qty<Time>,
    /// 1σ heading noise, also the σ the filter is given.
    pub sigma: Qty<Angle>,
    /// A constant heading error the filter is not told (default 0).
    pub bias: Option<Qty<Angle>>,
}

/// The validated `[heading_sensor]` table, SI.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct HeadingSensorModel {
    /// Time between headings, s.
    pub interval: f64,
    /// 1σ noise, rad.
    pub sigma: f64,
    /// Constant error not modelled by the filter, rad.
    pub bias: f64,
}

impl HeadingSensorSpec {
    /// Validate, naming the key.
    pub fn model(&self) -> Result<HeadingSensorModel> {
        use crate::aiding::fix::check_si;
        let bias = self.bias.map(|q| q.si).unwrap_or(0.0);
        if !(bias.abs() <= PI) {
            crate::error::invalid!("heading_sensor.bias", "`heading_sensor.bias` must be an angle between -180° and 180°, got {bias} rad");
        }
        Ok(HeadingSensorModel {
            interval: check_si("heading_sensor.interval", self.interval.si, false)?,
            sigma: check_si("heading_sensor.sigma", self.sigma.si, false)?,
            bias,
        })
    }
}

/// No heading update when the forward axis is within this angle (rad) of the vertical: the yaw
/// is undefined there (|θ| > 89.4°).
pub const MIN_HORIZONTAL: f64 = 0.01;

/// The heading (Euler yaw, clockwise from north, rad in (−π, π\]) of C_b^n.
pub fn heading_of(c_bn: &Matrix3<f64>) -> f64 {
    c_bn[(0, 1)].atan2(c_bn[(1, 1)])
}

/// `a` wrapped to (−π, π\].
pub fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w == -PI {
        PI
    } else {
        w
    }
}

/// The Jacobian of the computed heading with respect to the 13-state error vector (module docs),
/// or None where the yaw is undefined.
pub fn heading_jacobian(c_bn: &Matrix3<f64>) -> Option<SMatrix<f64, 1, 13>> {
    let f = c_bn.column(1);
    let h2 = f.x * f.x + f.y * f.y;
    if !(h2 > MIN_HORIZONTAL * MIN_HORIZONTAL) {
        return None;
    }
    let mut h = SMatrix::<f64, 1, 13>::zeros();
    h[idx::PHI_E] = -f.z * f.x / h2;
    h[idx::PHI_N] = -f.z * f.y / h2;
    h[idx::PHI_U] = 1.0;
    Some(h)
}

/// A heading measurement's innovation z = wrap(ψ̂ − ψ) (rad), its Jacobian and variance σ²
/// (rad²), for the true heading `heading` (rad, the magnetic one plus the declination) with 1σ
/// `sigma` (rad). None where the yaw is undefined (a vertical forward axis).
pub fn heading_innovation(nav: &NavState, heading: f64, sigma: f64) -> Option<(f64, SMatrix<f64, 1, 13>, f64)> {
    let h = heading_jacobian(&nav.c_bn)?;
    let z = wrap(heading_of(&nav.c_bn) - heading);
    z.is_finite().then_some((z, h, sigma * sigma))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ins::{dcm_from_euler, rot_exp};
    use nalgebra::Vector3;

    /// H against central differences of the nonlinear yaw of the perturbed attitude
    /// exp(−\[φ×\]) C_b^n, over headings in every quadrant (and across ±180°), pitches up to
    /// ±70° and rolls up to ±40°.
    #[test]
    fn jacobian_matches_finite_differences_of_the_yaw() {
        let eps = 1e-6;
        for &psi in &[0.1, 1.3, 2.9, 3.1, -2.0, -0.7] {
            for &theta in &[0.0f64, 0.3, -0.5, 1.2] {
                for &gamma in &[0.0f64, 0.6, -0.7] {
                    let c = dcm_from_euler(psi, theta, gamma);
                    let h = heading_jacobian(&c).unwrap();
                    for (j, col) in [idx::PHI_E, idx::PHI_N, idx::PHI_U].into_iter().enumerate() {
                        let mut d = Vector3::zeros();
                        d[j] = eps;
                        let up = heading_of(&(rot_exp(&-d) * c));
                        let dn = heading_of(&(rot_exp(&d) * c));
                        let fd = wrap(up - dn) / (2.0 * eps);
                        assert!((fd - h[col]).abs() < 1e-7 * (1.0 + h[col].abs()), "ψ {psi} θ {theta} γ {gamma} φ[{j}]: H {} vs FD {fd}", h[col]);
                    }
                    // The closed form of the module docs.
                    let (s, co) = psi.sin_cos();
                    assert!((h[idx::PHI_E] + theta.tan() * s).abs() < 1e-12 && (h[idx::PHI_N] + theta.tan() * co).abs() < 1e-12);
                    // No other state enters.
                    let others: f64 = (0..13).filter(|&i| ![idx::PHI_E, idx::PHI_N, idx::PHI_U].contains(&i)).map(|i| h[i].abs()).sum();
                    assert_eq!(others, 0.0);
                }
            }
        }
    }

    /// The innovation wraps: a computed 179° against a measured −179° is −2°, not 358°; the
    /// computed heading is the Euler yaw of euler_from_dcm.
    #[test]
    fn innovation_wraps_and_uses_the_euler_yaw() {
        let nav = |psi: f64| NavState { lat: 0.5, lon: 0.1, h: -10.0, vel: Vector3::zeros(), c_bn: dcm_from_euler(psi, 0.2, -0.3) };
        let (z, _, r) = heading_innovation(&nav(179f64.to_radians()), (-179f64).to_radians(), 0.01).unwrap();
        assert!((z.to_degrees() + 2.0).abs() < 1e-9, "{}", z.to_degrees());
        assert!((r - 1e-4).abs() < 1e-18);
        let (z, _, _) = heading_innovation(&nav(-179f64.to_radians()), 179f64.to_radians(), 0.01).unwrap();
        assert!((z.to_degrees() - 2.0).abs() < 1e-9);
        let c = dcm_from_euler(4.0, 0.2, -0.3);
        let (e, _, _) = crate::ins::euler_from_dcm(&c);
        assert!(wrap(heading_of(&c) - e).abs() < 1e-12);
        assert_eq!(wrap(-PI), PI);
        // A vertical forward axis has no yaw.
        assert!(heading_jacobian(&dcm_from_euler(0.3, std::f64::consts::FRAC_PI_2, 0.0)).is_none());
    }
}
