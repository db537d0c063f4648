//! Strapdown mechanization in the local-level ENU frame (the seed's navigation frame).
//!
//! Two IMU samples (Δθ₁, Δv₁), (Δθ₂, Δv₂) make one update over T = 2Δt (Savage 1998, Strapdown
//! Analytics §7; Titterton & Weston 2004 §11.2):
//! - attitude, quaternion q = C_b^n: body rotation vector with the two-sample coning correction
//!   φ = Δθ₁ + Δθ₂ + ⅔ Δθ₁ × Δθ₂; navigation-frame rotation ζ = ω_in^n T (Earth rate plus
//!   transport rate at the interval's midpoint);  q ← q(−ζ) ⊗ q ⊗ q(φ);
//! - velocity: Δv_sf^b = Δv + ½ Δθ × Δv + ⅔ (Δθ₁ × Δv₂ + Δv₁ × Δθ₂) (rotation compensation and
//!   two-sample sculling), Δv_sf^n = (I − ½[ζ×]) C_b^n(t_{m−1}) Δv_sf^b,
//!   v ← v + Δv_sf^n + (g^n − (2ω_ie^n + ω_en^n) × v) T, the Coriolis and gravity terms at the
//!   midpoint (velocity extrapolated from the last two updates);
//! - position: trapezoidal in velocity, radii and cos L at the midpoint:
//!   L ← L + T v̄_N/(R_M+h̄), λ ← λ + T v̄_E/((R_N+h̄) cos L̄), h ← h + T v̄_U.
//! Gravity is the Earth model's (the seed's constant g or WGS-84 normal gravity). The type is
//! generic over the Earth model so the hot loop is monomorphised; nothing allocates.
//!
//! Cost. The update is latency-bound (each depends on the last through q, v and L), and its
//! transcendentals dominate: it takes one sin_cos(L_mid) and derives everything else that
//! depends on the latitude from it — R_M, R_N and g through sin L_mid
//! (crate::earth::EarthModel::radii_gravity: one square root on WGS-84, none on the sphere),
//! and cos L̄ of the mean latitude by its Taylor series about L_mid (exact to rounding: the
//! two latitudes differ by ~1e-8 rad).

use crate::earth::EarthModel;
use crate::ins::NavState;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// The mechanization's state.
#[derive(Debug, Clone)]
pub struct Strapdown<E: EarthModel> {
    /// The Earth model.
    pub earth: E,
    /// C_b^n as a unit quaternion.
    pub q: UnitQuaternion<f64>,
    /// Velocity in ENU, m/s.
    pub vel: Vector3<f64>,
    /// Latitude, rad.
    pub lat: f64,
    /// Longitude, rad.
    pub lon: f64,
    /// Height, m.
    pub h: f64,
    /// Velocity one update earlier, for the midpoint extrapolation.
    prev_vel: Vector3<f64>,
    /// Sum of Δv_sf^n since the last [`Strapdown::take_specific_force`], and its time span.
    dv_n_acc: Vector3<f64>,
    t_acc: f64,
    /// IMU sample interval Δt.
    pub dt: f64,
    /// R_M of the last update's midpoint.
    rm_prev: f64,
}

#[inline]
fn quat_from_rotvec(v: &Vector3<f64>) -> UnitQuaternion<f64> {
    let a2 = v.norm_squared();
    // Series for the half-angle functions below 1e-3 rad keep full precision without trig.
    let (c, s) = if a2 < 1e-6 {
        (1.0 - a2 / 8.0 + a2 * a2 / 384.0, 0.5 - a2 / 48.0 + a2 * a2 / 3840.0)
    } else {
        let a = a2.sqrt();
        let (sh, ch) = (0.5 * a).sin_cos();
        (ch, sh / a)
    };
    UnitQuaternion::new_unchecked(Quaternion::new(c, s * v.x, s * v.y, s * v.z))
}

impl<E: EarthModel> Strapdown<E> {
    /// A mechanization at `nav` with IMU sample interval `dt`.
    pub fn new(earth: E, nav: &NavState, dt: f64) -> Self {
        let q = UnitQuaternion::from_matrix(&nav.c_bn);
        let rm_prev = earth.meridian_radius(nav.lat);
        Strapdown {
            earth,
            q,
            vel: nav.vel,
            lat: nav.lat,
            lon: nav.lon,
            h: nav.h,
            prev_vel: nav.vel,
            dv_n_acc: Vector3::zeros(),
            t_acc: 0.0,
            dt,
            rm_prev,
        }
    }

    /// The navigation solution.
    pub fn nav_state(&self) -> NavState {
        NavState { lat: self.lat, lon: self.lon, h: self.h, vel: self.vel, c_bn: self.c_bn() }
    }

    /// The attitude C_b^n.
    pub fn c_bn(&self) -> Matrix3<f64> {
        self.q.to_rotation_matrix().into_inner()
    }

    /// Mean specific force in n since the last call (for the error model's A), and reset.
    pub fn take_specific_force(&mut self) -> Option<Vector3<f64>> {
        if self.t_acc == 0.0 {
            return None;
        }
        let f = self.dv_n_acc / self.t_acc;
        self.dv_n_acc = Vector3::zeros();
        self.t_acc = 0.0;
        Some(f)
    }

    /// One update from two consecutive IMU samples of interval Δt each.
    #[inline]
    pub fn update(&mut self, dth1: &Vector3<f64>, dv1: &Vector3<f64>, dth2: &Vector3<f64>, dv2: &Vector3<f64>) {
        self.update_interval(dth1, dv1, dth2, dv2, 2.0 * self.dt);
    }

    /// One update over `t` seconds from two consecutive IMU samples (their intervals need not
    /// be equal: the coning and sculling terms are then the equal-interval ones, an
    /// approximation of the order of the rate change over the pair), or from one sample with
    /// the second pair of increments zero (no coning/sculling, rotation compensation only).
    #[inline]
    pub fn update_interval(&mut self, dth1: &Vector3<f64>, dv1: &Vector3<f64>, dth2: &Vector3<f64>, dv2: &Vector3<f64>, t: f64) {
        let dth = dth1 + dth2;
        let dv = dv1 + dv2;

        // Midpoint quantities for the navigation-frame terms.
        let v_mid = 1.5 * self.vel - 0.5 * self.prev_vel;
        // The meridian radius of the previous update predicts the midpoint latitude: it
        // changes by ~1e-12 relative per update, far below any effect on the solution.
        let lat_mid = self.lat + 0.5 * t * v_mid.y / (self.rm_prev + self.h);
        let h_mid = self.h + 0.5 * t * v_mid.z;
        let (sl, cl) = lat_mid.sin_cos();
        // R_M, R_N and g from the midpoint's sine (EarthModel::radii_gravity): one sine for
        // the whole update instead of one per Earth quantity.
        let (rm_e, rn_e, g_mid) = self.earth.radii_gravity(sl, h_mid);
        self.rm_prev = rm_e;
        let rm = rm_e + h_mid;
        let rn = rn_e + h_mid;
        let w = self.earth.rate();
        let w_ie = Vector3::new(0.0, w * cl, w * sl);
        let w_en = Vector3::new(-v_mid.y / rm, v_mid.x / rn, v_mid.x * sl / (cl * rn));
        let zeta = (w_ie + w_en) * t;
        let g = Vector3::new(0.0, 0.0, -g_mid);

        // Velocity.
        let dv_sf_b = dv + 0.5 * dth.cross(&dv) + (2.0 / 3.0) * (dth1.cross(dv2) + dv1.cross(dth2));
        let dv_b_in_n = self.q * dv_sf_b;
        let dv_sf_n = dv_b_in_n - 0.5 * zeta.cross(&dv_b_in_n);
        let v_new = self.vel + dv_sf_n + (g - (2.0 * w_ie + w_en).cross(&v_mid)) * t;
        self.dv_n_acc += dv_sf_n;
        self.t_acc += t;

        // Position.
        let v_avg = 0.5 * (self.vel + v_new);
        let lat_new = self.lat + t * v_avg.y / rm;
        let h_new = self.h + t * v_avg.z;
        let lat_avg = 0.5 * (self.lat + lat_new);
        let h_avg = 0.5 * (self.h + h_new);
        // R_N at the midpoint latitude stands for R_N at the interval's mean latitude (they
        // differ by ~1e-12 relative).
        let rn_avg = rn_e + h_avg;
        // cos L̄ of the interval's mean latitude from the midpoint's sin_cos
        // (crate::earth::sin_cos_near: they differ by ~1e-12 rad, the series is exact to rounding).
        let (_, cos_avg) = crate::earth::sin_cos_near(sl, cl, lat_mid, lat_avg);
        self.lon += t * v_avg.x / (rn_avg * cos_avg);
        self.lat = lat_new;
        self.h = h_new;
        self.prev_vel = self.vel;
        self.vel = v_new;

        // Attitude.
        let phi = dth + (2.0 / 3.0) * dth1.cross(dth2);
        let q = quat_from_rotvec(&(-zeta)) * self.q * quat_from_rotvec(&phi);
        self.q = UnitQuaternion::new_normalize(q.into_inner());
    }

    /// Closed-loop reset: remove estimated errors δL, δλ, δV (computed − true) and the
    /// misalignment φ (C_n^p = I − [φ×], so C_b^n = exp([φ×]) C_b^p).
    pub fn correct(&mut self, d_lat: f64, d_lon: f64, d_vel: &Vector3<f64>, phi: &Vector3<f64>) {
        self.lat -= d_lat;
        self.lon -= d_lon;
        self.vel -= d_vel;
        self.prev_vel -= d_vel;
        self.q = UnitQuaternion::new_normalize((quat_from_rotvec(phi) * self.q).into_inner());
    }

    /// Second-order vertical damping from an external depth measurement (the vertical channel
    /// is unstable, time constant √(R/2g) ≈ 9.5 min, so an aided loop holds it):
    /// e = h − h_meas, h ← h − k₁ e Δt, v_U ← v_U − k₂ e Δt.
    pub fn damp_vertical(&mut self, h_meas: f64, k1: f64, k2: f64, interval: f64) {
        let e = self.h - h_meas;
        self.h -= k1 * e * interval;
        self.vel.z -= k2 * e * interval;
        self.prev_vel.z -= k2 * e * interval;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_of_rotation_vector_matches_rodrigues() {
        for v in [Vector3::new(1e-4, -2e-4, 3e-5), Vector3::new(0.3, -0.2, 0.5), Vector3::new(2e-3, 0.0, -1e-3)] {
            let q = quat_from_rotvec(&v);
            let r = crate::ins::rot_exp(&v);
            assert!((q.to_rotation_matrix().into_inner() - r).norm() < 1e-15, "{v:?}");
            assert!((q.norm() - 1.0).abs() < 1e-15);
        }
    }
}
