//! A Water Linked velocity report as an event for the engine (crate::nav::Navigator), so that a
//! vehicle streaming an IMU beside a Water Linked DVL runs the full SINS/DVL filter with no
//! loop of its own: the report's DVL-frame velocity (x forward, y right, z down) and, when the
//! firmware sends it, its covariance, turned into the body frame (x right, y forward, z up)
//! — the DVL assumed mounted along the body axes (its lever arm goes in the engine's
//! `dvl.lever_arm`) — with `velocity_valid = false` as a no-bottom-lock ping.
//!
//! With v_rfu = P v_frd, P = [[0, 1, 0], [1, 0, 0], [0, 0, −1]], the covariance is
//! C_rfu = P C_frd Pᵀ.

use super::VelocityReport;
use crate::nav::DvlEvent;
use nalgebra::{Matrix3, Vector3};

/// The frd → rfu permutation.
fn p() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)
}

/// The report at time `t` (s, on the IMU's clock) as a DVL event.
pub fn dvl_event(r: &VelocityReport, t: f64) -> DvlEvent {
    if !r.velocity_valid {
        return DvlEvent { t, velocity: None, covariance: None };
    }
    let p = p();
    let v = p * Vector3::from(r.v);
    let covariance = r.covariance.map(|c| {
        let c = Matrix3::from_fn(|i, j| c[i][j]);
        p * c * p.transpose()
    });
    DvlEvent { t, velocity: Some(v), covariance }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(v: [f64; 3], cov: Option<[[f64; 3]; 3]>, valid: bool) -> VelocityReport {
        VelocityReport {
            time_ms: 100.0,
            v,
            fom: 0.002,
            covariance: cov,
            altitude: 10.0,
            velocity_valid: valid,
            status: 0,
            format: "json_v3.1".into(),
            transducers: Vec::new(),
            time_of_validity_us: None,
            time_of_transmission_us: None,
            attitude_deg: None,
        }
    }

    /// Oracle: a forward 1 m/s, right 0.2 m/s, down 0.1 m/s velocity is (0.2, 1, −0.1) in rfu;
    /// the variance of forward goes to the rfu y axis, the forward–right covariance stays
    /// between x and y, and the down–forward covariance changes sign with z.
    #[test]
    fn frd_report_becomes_an_rfu_event() {
        let c = [[4e-4, 1e-5, 2e-5], [1e-5, 9e-4, 3e-5], [2e-5, 3e-5, 1e-3]];
        let e = dvl_event(&report([1.0, 0.2, 0.1], Some(c), true), 5.0);
        assert_eq!(e.velocity.unwrap(), Vector3::new(0.2, 1.0, -0.1));
        let k = e.covariance.unwrap();
        assert_eq!(k[(1, 1)], 4e-4);
        assert_eq!(k[(0, 0)], 9e-4);
        assert_eq!(k[(2, 2)], 1e-3);
        assert_eq!(k[(0, 1)], 1e-5);
        assert_eq!(k[(1, 2)], -2e-5);
        assert_eq!(k[(0, 2)], -3e-5);
        assert_eq!(k, k.transpose());
        let none = dvl_event(&report([0.0; 3], None, false), 6.0);
        assert!(none.velocity.is_none() && none.t == 6.0);
    }
}
