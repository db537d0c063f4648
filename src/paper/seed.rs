//! The seed paper's simulation set-up: a vehicle at constant speed and heading on the
//! spherical Earth, and the 13-state model's matrices along that path.
//!
//! Noise (seed §3.5, docs/model.md "Q_k"):
//! - P₀ = diag[σ_δL², σ_δλ², σ_v², σ_v², σ_φ², σ_φ², σ_φ², σ_ε², σ_ε², σ_ε², σ_d², σ_Δ², σ_K²];
//! - Q_k = diag[0, 0, (t_a σ_a)², (t_a σ_a)², 0, 0, 0, q_ε, q_ε, q_ε, q_d, q_Δ, 0] with
//!   q = σ²(1 − e^{−2T/τ}) and t_a = 0.1 s (the seed's "0.1");
//! - R = diag[σ_η², σ_η²].
//! The continuous density equivalent to Q_k, used by the Van Loan discretisation, is
//! Q_c = diag[0, 0, (t_a σ_a)²/T, (t_a σ_a)²/T, 0, 0, 0, 2σ_ε²/τ_ε, …, 2σ_d²/τ_d, 2σ_Δ²/τ_Δ, 0].

use crate::math::discretize::{markov_q, transition_series, van_loan, Discretisation};
use crate::earth::{EarthModel, SphericalEarth};
use crate::ins::error_model::{
    idx, measurement_matrix, system_matrix, CorrelationTimes, MeasMatrix, StateMatrix, StateVector, M,
};
use crate::ins::{dcm_from_euler, specific_force_n, NavState};
use crate::paper::params::ParamSet;
use nalgebra::{SMatrix, Vector3};

/// Multipliers of the noise σ of each source: 1 for the filter's own model, >1 for a truth
/// whose noise is larger than modelled. A Markov source's scale multiplies both its driving
/// noise and its initial spread, so the process stays stationary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseScale {
    /// Gyro drift scale per axis.
    pub gyro: [f64; 3],
    /// Accelerometer noise scale.
    pub accel: f64,
    /// DVL velocity offset scale.
    pub dvl_offset: f64,
    /// DVL drift angle scale.
    pub drift_angle: f64,
    /// DVL scale-factor error scale.
    pub scale_factor: f64,
    /// DVL white noise scale.
    pub dvl_noise: f64,
}

impl NoiseScale {
    /// Every source as modelled.
    pub const ONE: NoiseScale =
        NoiseScale { gyro: [1.0; 3], accel: 1.0, dvl_offset: 1.0, drift_angle: 1.0, scale_factor: 1.0, dvl_noise: 1.0 };

    /// The seed's Fig. 3 case: gyro drifts, DVL offset and drift angle `k` times larger.
    pub fn mismatched(k: f64) -> NoiseScale {
        NoiseScale { gyro: [k; 3], dvl_offset: k, drift_angle: k, ..NoiseScale::ONE }
    }
}

/// The seed's scenario and its model matrices.
#[derive(Debug, Clone)]
pub struct SeedModel {
    /// The parameter set.
    pub params: ParamSet,
    /// Its spherical Earth.
    pub earth: SphericalEarth,
    /// The Markov correlation times.
    pub tau: CorrelationTimes,
    /// Filter step T, s.
    pub step: f64,
    /// Number of filter steps.
    pub epochs: usize,
}

impl SeedModel {
    /// The model of a parameter set.
    pub fn new(params: ParamSet) -> SeedModel {
        let earth = params.earth_model();
        let tau = CorrelationTimes {
            gyro: [params.gyro.correlation_time.si; 3],
            dvl_offset: params.dvl.offset_correlation_time.si,
            drift_angle: params.dvl.drift_angle_correlation_time.si,
        };
        let step = params.scenario.step.si;
        let epochs = (params.scenario.duration.si / step).round() as usize;
        SeedModel { params, earth, tau, step, epochs }
    }

    /// True navigation state at time t: constant speed and heading, level, on a rhumb line.
    pub fn nav_at(&self, t: f64) -> NavState {
        let s = &self.params.scenario;
        let r = self.earth.radius;
        let (sh, ch) = s.heading.si.sin_cos();
        let vel = Vector3::new(s.speed.si * sh, s.speed.si * ch, 0.0);
        let lat0 = s.latitude.si;
        let lat = lat0 + vel.y * t / r;
        // λ̇ = v_E/(R cos L): integrated exactly along the rhumb line.
        let lon = if vel.y.abs() > 1e-12 {
            let mercator = |l: f64| (std::f64::consts::FRAC_PI_4 + l / 2.0).tan().ln();
            s.longitude.si + vel.x / vel.y * (mercator(lat) - mercator(lat0))
        } else {
            s.longitude.si + vel.x * t / (r * lat0.cos())
        };
        NavState { lat, lon, h: 0.0, vel, c_bn: dcm_from_euler(s.heading.si, 0.0, 0.0) }
    }

    /// A(t) (continuous) at the navigation state of time t.
    pub fn system_matrix(&self, t: f64) -> StateMatrix {
        let nav = self.nav_at(t);
        let f_n = specific_force_n(&self.earth, &nav, &Vector3::zeros());
        system_matrix(&self.earth, &nav, &f_n, &self.tau)
    }

    /// H(t).
    pub fn measurement_matrix(&self, t: f64) -> MeasMatrix {
        measurement_matrix(&self.nav_at(t).vel)
    }

    /// Diagonal of P₀ for noise scale `k`.
    pub fn p0_diag(&self, k: &NoiseScale) -> StateVector {
        let p = &self.params;
        let mut d = StateVector::zeros();
        d[idx::LAT] = p.initial.position.si.powi(2);
        d[idx::LON] = p.initial.position.si.powi(2);
        d[idx::VE] = p.initial.velocity.si.powi(2);
        d[idx::VN] = p.initial.velocity.si.powi(2);
        for i in 0..3 {
            d[idx::PHI_E + i] = p.initial.attitude.si.powi(2);
            d[idx::EPS_X + i] = (k.gyro[i] * p.gyro.drift_sigma.si).powi(2);
        }
        d[idx::DVL_OFFSET] = (k.dvl_offset * p.dvl.offset_sigma.si).powi(2);
        d[idx::DRIFT_ANGLE] = (k.drift_angle * p.dvl.drift_angle_sigma.si).powi(2);
        d[idx::SCALE] = (k.scale_factor * p.dvl.scale_factor_sigma.si).powi(2);
        d
    }

    /// Diagonal of the seed's discrete Q_k for noise scale `k`.
    pub fn qk_diag(&self, k: &NoiseScale) -> StateVector {
        let p = &self.params;
        let t = self.step;
        let mut d = StateVector::zeros();
        let va = (k.accel * p.accel.q_time.si * p.accel.sigma.si).powi(2);
        d[idx::VE] = va;
        d[idx::VN] = va;
        for i in 0..3 {
            d[idx::EPS_X + i] = markov_q(k.gyro[i] * p.gyro.drift_sigma.si, self.tau.gyro[i], t);
        }
        d[idx::DVL_OFFSET] = markov_q(k.dvl_offset * p.dvl.offset_sigma.si, self.tau.dvl_offset, t);
        d[idx::DRIFT_ANGLE] = markov_q(k.drift_angle * p.dvl.drift_angle_sigma.si, self.tau.drift_angle, t);
        d
    }

    /// Diagonal of the continuous noise density Q_c equivalent to [`Self::qk_diag`].
    pub fn qc_diag(&self, k: &NoiseScale) -> StateVector {
        let p = &self.params;
        let mut d = StateVector::zeros();
        let va = (k.accel * p.accel.q_time.si * p.accel.sigma.si).powi(2) / self.step;
        d[idx::VE] = va;
        d[idx::VN] = va;
        for i in 0..3 {
            d[idx::EPS_X + i] = 2.0 * (k.gyro[i] * p.gyro.drift_sigma.si).powi(2) / self.tau.gyro[i];
        }
        d[idx::DVL_OFFSET] = 2.0 * (k.dvl_offset * p.dvl.offset_sigma.si).powi(2) / self.tau.dvl_offset;
        d[idx::DRIFT_ANGLE] = 2.0 * (k.drift_angle * p.dvl.drift_angle_sigma.si).powi(2) / self.tau.drift_angle;
        d
    }

    /// R for noise scale `k`.
    pub fn r(&self, k: &NoiseScale) -> SMatrix<f64, M, M> {
        SMatrix::<f64, M, M>::identity() * (k.dvl_noise * self.params.dvl.noise_sigma.si).powi(2)
    }

    /// (Φ_k, Q_k) of step k (from t_{k−1} to t_k), with A frozen at t_{k−1} (seed eq. 13).
    pub fn discretise(&self, k: usize, scale: &NoiseScale, how: Discretisation) -> (StateMatrix, StateMatrix) {
        let a = self.system_matrix((k - 1) as f64 * self.step);
        match how {
            Discretisation::Seed => {
                (transition_series(&a, self.step).phi, StateMatrix::from_diagonal(&self.qk_diag(scale)))
            }
            Discretisation::VanLoan => van_loan(&a, &StateMatrix::from_diagonal(&self.qc_diag(scale)), self.step),
        }
    }

    /// Latitude at epoch k, for converting δL, δλ to metres.
    pub fn lat_at_epoch(&self, k: usize) -> f64 {
        self.nav_at(k as f64 * self.step).lat
    }

    /// The Earth model as a trait object.
    pub fn earth(&self) -> &dyn EarthModel {
        &self.earth
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::params::builtin;

    #[test]
    fn trajectory_moves_at_the_given_speed() {
        let mut p = builtin("printed").unwrap();
        p.scenario.heading = crate::math::units::Qty::new(0.7);
        let m = SeedModel::new(p);
        let (a, b) = (m.nav_at(1000.0), m.nav_at(1001.0));
        let dn = (b.lat - a.lat) * m.earth.radius;
        let de = (b.lon - a.lon) * m.earth.radius * (0.5 * (a.lat + b.lat)).cos();
        assert!(((dn * dn + de * de).sqrt() - 4.115_555).abs() < 1e-5);
        assert!((de.atan2(dn) - 0.7).abs() < 1e-6);
    }

    #[test]
    fn seed_q_and_van_loan_agree_on_the_markov_blocks() {
        let m = SeedModel::new(builtin("nominal").unwrap());
        let (_, q_seed) = m.discretise(1, &NoiseScale::ONE, Discretisation::Seed);
        let (_, q_vl) = m.discretise(1, &NoiseScale::ONE, Discretisation::VanLoan);
        for i in [idx::EPS_X, idx::EPS_Y, idx::EPS_Z, idx::DVL_OFFSET, idx::DRIFT_ANGLE] {
            assert!((q_seed[(i, i)] / q_vl[(i, i)] - 1.0).abs() < 1e-10, "state {i}");
        }
        // Velocity noise: the seed's entry is T·Q_c; Van Loan adds the gyro driving noise that
        // reaches the velocity within the step through φ and f_U (≈ g²T³q_ε/3·… ≈ 0.65 % here,
        // confirmed by midpoint quadrature of ∫ e^{As} Q_c e^{Aᵀs} ds while developing).
        let ratio = q_seed[(2, 2)] / q_vl[(2, 2)];
        assert!(ratio < 1.0 && (ratio - 1.0).abs() < 1e-2, "{ratio}");
    }
}

#[cfg(test)]
mod model_checks {
    use super::*;
    use crate::paper::params::builtin;
    use crate::math::units::Qty;

    /// Φ by the seed's series equals an independent matrix exponential (nalgebra's Padé
    /// scaling-and-squaring) of the seed's own A(t)·T, and the series is not first order.
    #[test]
    fn series_phi_of_the_seed_model_equals_pade_exponential() {
        let m = SeedModel::new(builtin("printed").unwrap());
        for k in [1, 700, 1500] {
            let a = m.system_matrix(k as f64 * m.step);
            let s = transition_series(&a, m.step);
            let e = (a * m.step).exp();
            for i in 0..13 {
                for j in 0..13 {
                    let tol = 1e-12 * e[(i, j)].abs() + 1e-18;
                    assert!((s.phi[(i, j)] - e[(i, j)]).abs() <= tol, "Φ[{i},{j}] {} vs {}", s.phi[(i, j)], e[(i, j)]);
                }
            }
            // Gyro drift reaches the velocity only through φ: zero in I + AT, not in Φ.
            // (heading North: ε_x drives φ_E, which drives δV_N through f_U; Φ ≈ −g T²/2 = −490 s.)
            assert_eq!(a[(idx::VN, idx::EPS_X)], 0.0);
            assert!((s.phi[(idx::VN, idx::EPS_X)] + 9.80665 * 50.0).abs() < 5.0, "{}", s.phi[(idx::VN, idx::EPS_X)]);
            assert!(s.terms >= 6, "{} terms", s.terms);
        }
    }

    /// Time update alone: the Markov states converge to their stationary variance σ².
    #[test]
    fn markov_states_keep_their_stationary_variance() {
        let m = SeedModel::new(builtin("nominal").unwrap());
        let (phi, q) = m.discretise(1, &NoiseScale::ONE, Discretisation::Seed);
        let p0 = StateMatrix::from_diagonal(&m.p0_diag(&NoiseScale::ONE));
        let mut p = p0;
        for _ in 0..3000 {
            p = phi * p * phi.transpose() + q;
        }
        for i in [idx::EPS_X, idx::EPS_Y, idx::EPS_Z, idx::DVL_OFFSET, idx::DRIFT_ANGLE, idx::SCALE] {
            assert!((p[(i, i)] / p0[(i, i)] - 1.0).abs() < 1e-9, "state {i}: {} vs {}", p[(i, i)], p0[(i, i)]);
        }
    }

    /// A stationary vehicle with an initial north velocity error: the linear model's velocity
    /// error oscillates with the Schuler period 2π√(R/g) = 84.4 min.
    #[test]
    fn linear_model_oscillates_with_the_schuler_period() {
        let mut p = builtin("nominal").unwrap();
        p.scenario.speed = Qty::new(0.0);
        p.scenario.step = Qty::new(1.0);
        let m = SeedModel::new(p);
        let (phi, _) = m.discretise(1, &NoiseScale::ONE, Discretisation::Seed);
        let mut x = StateVector::zeros();
        x[idx::VN] = 0.1;
        let mut crossings = Vec::new();
        let mut prev = x[idx::VN];
        for k in 1..=20_000 {
            x = phi * x;
            if prev > 0.0 && x[idx::VN] <= 0.0 || prev < 0.0 && x[idx::VN] >= 0.0 {
                crossings.push(k as f64 - x[idx::VN] / (x[idx::VN] - prev));
            }
            prev = x[idx::VN];
        }
        // Half-periods between successive zero crossings (Foucault modulation is slow: ω_ie sinL).
        let half: Vec<f64> = crossings.windows(2).map(|w| w[1] - w[0]).collect();
        let period = 2.0 * half.iter().take(4).sum::<f64>() / 4.0;
        let expect = crate::earth::schuler_period(&m.earth, m.nav_at(0.0).lat);
        assert!((period / expect - 1.0).abs() < 5e-3, "period {period} s vs {expect} s");
    }
}
