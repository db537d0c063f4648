//! Measurement models of the aids: each turns a measurement and the current navigation
//! solution into the innovation z and its Jacobian H with respect to the 13-state error
//! vector (crate::ins::error_model::idx), so that a new aid touches no filter code.
//!
//! - DVL bottom-track velocity (the seed's model, crate::engine module docs): z = V_SINS −
//!   C_b^p v_DVL (E, N), v_DVL corrected by the estimated offset, drift angle and scale factor
//!   and compensated for the lever arm.
//! - Position fix (USBL, surfacing GPS) of an antenna/transponder at lever arm l (body frame,
//!   right-forward-up, m): the computed antenna position is p̂ + C_b^p l, with
//!   C_b^p = (I − [φ×]) C_b^n, so its error is δp + (C_b^n l) × φ. In the state's units
//!   (radians of latitude and longitude):
//!     z = [L̂_a − L_fix, λ̂_a − λ_fix],  H = [[1, 0, …, ([C l×])_N / (R_M + h)],
//!                                           [0, 1, …, ([C l×])_E / ((R_N + h) cos L)]]
//!   with R = D C_fix D, D = diag(1/(R_M + h), 1/((R_N + h) cos L)) and C_fix the fix's
//!   north/east covariance in m².

use crate::earth::EarthModel;
use crate::ins::error_model::{idx, MeasVector};
use crate::ins::{skew, NavState};
use nalgebra::{Matrix2, SMatrix, Vector2, Vector3};

/// A position fix's innovation (radians of latitude, longitude), its Jacobian, its noise
/// covariance in the same units, and the metres per radian (north, east) to report it in.
pub fn fix_innovation(
    earth: &dyn EarthModel,
    nav: &NavState,
    lat: f64,
    lon: f64,
    cov_ne: &Matrix2<f64>,
    lever: &Vector3<f64>,
) -> (MeasVector, SMatrix<f64, 2, 13>, Matrix2<f64>, Vector2<f64>) {
    let rm = earth.meridian_radius(nav.lat) + nav.h;
    let rn = (earth.transverse_radius(nav.lat) + nav.h) * nav.lat.cos();
    let off = nav.c_bn * lever;
    let z = Vector2::new(nav.lat + off.y / rm - lat, nav.lon + off.x / rn - lon);
    let s = skew(&off);
    let mut h = SMatrix::<f64, 2, 13>::zeros();
    h[(0, idx::LAT)] = 1.0;
    h[(1, idx::LON)] = 1.0;
    for j in 0..3 {
        h[(0, idx::PHI_E + j)] = s[(1, j)] / rm;
        h[(1, idx::PHI_E + j)] = s[(0, j)] / rn;
    }
    let d = Matrix2::new(1.0 / rm, 0.0, 0.0, 1.0 / rn);
    (z, h, d * cov_ne * d, Vector2::new(rm, rn))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::earth::Wgs84;
    use crate::ins::{dcm_from_euler, rot_exp};

    /// H of the fix is the derivative of the nonlinear antenna-position function: perturb the
    /// true state by a small error x (δL, δλ, φ) and compare z(computed) − z(true) with H x.
    #[test]
    fn fix_jacobian_matches_finite_differences() {
        let earth = Wgs84;
        let lever = Vector3::new(0.4, -1.5, 2.0);
        for (lat, psi, pitch, roll) in [(0.5, 0.3, 0.05, -0.1), (-1.1, 2.5, -0.2, 0.3), (0.0, -1.0, 0.0, 0.0)] {
            let truth = NavState { lat, lon: 2.0, h: -30.0, vel: Vector3::new(1.0, 0.5, 0.0), c_bn: dcm_from_euler(psi, pitch, roll) };
            let c = truth.c_bn * lever;
            let rm = earth.meridian_radius(lat) + truth.h;
            let rn = (earth.transverse_radius(lat) + truth.h) * lat.cos();
            let (lat_f, lon_f) = (lat + c.y / rm, truth.lon + c.x / rn);
            for scale in [1e-4, 1e-3] {
                let x_pos = Vector2::new(3e-7, -2e-7) * scale * 1e3;
                let phi = Vector3::new(2.0, -1.0, 3.0) * scale;
                let comp = NavState { lat: lat + x_pos.x, lon: truth.lon + x_pos.y, c_bn: rot_exp(&(-phi)) * truth.c_bn, ..truth };
                let (z, h, _, _) = fix_innovation(&earth, &comp, lat_f, lon_f, &Matrix2::identity(), &lever);
                let mut x = crate::ins::error_model::StateVector::zeros();
                x[idx::LAT] = x_pos.x;
                x[idx::LON] = x_pos.y;
                for j in 0..3 {
                    x[idx::PHI_E + j] = phi[j];
                }
                let lin = h * x;
                // Second-order remainder: (C l) × φ is exact to O(|φ|² |l|); the radii's change
                // with δL adds O(|l| δL / R) relative, far smaller.
                let tol = 2.0 * phi.norm_squared() * lever.norm() / rm + 1e-16;
                let d = z - lin;
                assert!(d.x.abs() <= tol && d.y.abs() <= tol * rm / rn, "lat {lat} scale {scale}: z {z:?} H x {lin:?} diff {d:?} tol {tol:e}");
                // The attitude terms are not negligible: without them the error is first order.
                let mut h0 = h;
                for j in 0..3 {
                    h0[(0, idx::PHI_E + j)] = 0.0;
                    h0[(1, idx::PHI_E + j)] = 0.0;
                }
                assert!((z - h0 * x).norm() > 10.0 * d.norm());
            }
        }
    }
}
