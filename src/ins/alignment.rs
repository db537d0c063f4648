//! Coarse alignment of a stationary IMU (Titterton & Weston 2004, §10.2; Britting 1971):
//! at rest f^b = C_n^b g^n with g^n = (0, 0, g) in ENU (specific force points up), and
//! ω_ib^b = C_n^b ω_ie^n with ω_ie^n = (0, Ω cos L, Ω sin L). The two non-parallel
//! vectors fix C_b^n (TRIAD): with u = f/|f|, e = ω × f /|ω × f| (East, since
//! ω_ie^n × up = Ω cos L · East) and n = u × e, C_b^n = [e n u]^n [e n u]^bᵀ.
//!
//! Accuracy limits (small-angle): tilt errors ≈ b_a/g (an accelerometer bias b_a of
//! 100 µg gives 0.1 mrad, 0.006°); heading error ≈ ε_E/(Ω cos L) + b_a tan L/g (a gyro
//! bias ε of 0.01 °/h gives 0.04° at 30°; a 1 °/h MEMS gyro gives 4.4°, and near the poles
//! the heading is unobservable). Motion during the window (waves, a vehicle settling)
//! adds to both: the window must be truly stationary.
use nalgebra::{Matrix3, Vector3};

/// C_b^n from mean specific force and angular rate at rest (ENU, rfu body frame).
pub fn triad(f_b: &Vector3<f64>, w_b: &Vector3<f64>, lat: f64) -> Option<Matrix3<f64>> {
    let frame = |f: &Vector3<f64>, w: &Vector3<f64>| -> Option<Matrix3<f64>> {
        let u = f.try_normalize(1e-12)?;
        let e = w.cross(f).try_normalize(1e-18)?;
        let n = u.cross(&e);
        Some(Matrix3::from_columns(&[e, n, u]))
    };
    let mb = frame(f_b, w_b)?;
    let mn = frame(&Vector3::new(0.0, 0.0, 1.0), &Vector3::new(0.0, lat.cos(), lat.sin()))?;
    Some(mn * mb.transpose())
}

#[cfg(test)]
mod tests {
    use super::triad;
    use crate::earth::{EarthModel, Wgs84};
    const OMEGA_IE: f64 = Wgs84::OMEGA;
    use crate::ins::{dcm_from_euler, earth_rate_n, euler_from_dcm};
    use nalgebra::Vector3;

    #[test]
    fn triad_recovers_a_known_attitude_and_its_heading_error_matches_the_bias_formula() {
        // Oracle 1: noiseless stationary readings made from a known attitude (f^b = C_n^b g^n,
        // ω^b = C_n^b ω_ie^n) give that attitude back.
        let lat = 35f64.to_radians();
        for (h, p, r) in [(0.3, 0.02, -0.05), (4.0, -0.1, 0.2), (2.0, 0.0, 0.0)] {
            let c = dcm_from_euler(h, p, r);
            let f = c.transpose() * Vector3::new(0.0, 0.0, Wgs84.gravity(lat, 0.0));
            let w = c.transpose() * earth_rate_n(&Wgs84, lat);
            let est = triad(&f, &w, lat).unwrap();
            assert!((est - c).abs().max() < 1e-12, "{est} vs {c}");
        }
        // Oracle 2: the gyrocompassing error of an East gyro bias ε is ε/(Ω cos L) (small
        // angle; sign: an East rate error turns the computed North towards it).
        let c = dcm_from_euler(1.0, 0.0, 0.0);
        let eps = 0.01f64.to_radians() / 3600.0;
        let f = c.transpose() * Vector3::new(0.0, 0.0, 9.8);
        let w = c.transpose() * (earth_rate_n(&Wgs84, lat) + Vector3::new(eps, 0.0, 0.0));
        let (h, _, _) = euler_from_dcm(&triad(&f, &w, lat).unwrap());
        let expect = eps / (OMEGA_IE * lat.cos());
        assert!(((h - 1.0).abs() - expect).abs() < 0.02 * expect, "{} vs {expect}", (h - 1.0).abs());
    }
}
