//! Simulated IMU: one run's gyro and accelerometer triads with the errors of
//! [`crate::ins::imu_model`] (bias, Gauss–Markov drift, white noise, scale factor), as
//!   Δθ̃ = (1 + s) Δθ + (b + m_k) Δt + N √Δt · n_k,   m_{k+1} = e^{−Δt/τ} m_k + σ_m √(1 − e^{−2Δt/τ}) · n'_k.

use crate::ins::imu_model::{ImuModel, Triad};
use crate::ins::ImuSample;
use nalgebra::Vector3;
use rand::Rng;
use rand_distr::StandardNormal;

/// Per-axis state of one triad in one run.
#[derive(Debug, Clone)]
struct TriadState {
    bias: Vector3<f64>,
    scale: Vector3<f64>,
    markov: Vector3<f64>,
    /// e^{−Δt/τ} and σ√(1 − e^{−2Δt/τ}).
    phi: f64,
    drive: f64,
    /// N √Δt · (1/Δt) — the white-noise σ of a rate/force sample times Δt = N √Δt.
    white: f64,
    has_markov: bool,
    has_white: bool,
    has_scale: bool,
}

impl TriadState {
    fn new<R: Rng>(t: &Triad, dt: f64, rng: &mut R) -> Self {
        let mut n3 = |s: f64| -> Vector3<f64> {
            if s == 0.0 {
                Vector3::zeros()
            } else {
                Vector3::from_fn(|_, _| s * rng.sample::<f64, _>(StandardNormal))
            }
        };
        let bias = n3(t.bias);
        let scale = n3(t.scale_factor);
        // The Markov drift starts from its stationary distribution.
        let markov = n3(t.markov_sigma);
        let phi = (-dt / t.markov_time).exp();
        TriadState {
            bias,
            scale,
            markov,
            phi,
            drive: t.markov_sigma * (1.0 - phi * phi).sqrt(),
            white: t.white * dt.sqrt(),
            has_markov: t.markov_sigma > 0.0,
            has_white: t.white > 0.0,
            has_scale: t.scale_factor > 0.0,
        }
    }

    #[inline(always)]
    fn corrupt<R: Rng>(&mut self, x: &Vector3<f64>, dt: f64, rng: &mut R) -> Vector3<f64> {
        let mut y = *x + (self.bias + self.markov) * dt;
        if self.has_scale {
            y += self.scale.component_mul(x);
        }
        if self.has_white {
            for i in 0..3 {
                y[i] += self.white * rng.sample::<f64, _>(StandardNormal);
            }
        }
        if self.has_markov {
            for i in 0..3 {
                self.markov[i] = self.phi * self.markov[i] + self.drive * rng.sample::<f64, _>(StandardNormal);
            }
        }
        y
    }
}

/// One run's IMU: the drawn constants and the evolving Markov states.
#[derive(Debug, Clone)]
pub struct ImuSim {
    gyro: TriadState,
    accel: TriadState,
    dt: f64,
}

impl ImuSim {
    /// One run's IMU, its run-to-run errors drawn from `rng`.
    pub fn new<R: Rng>(model: &ImuModel, dt: f64, rng: &mut R) -> Self {
        ImuSim { gyro: TriadState::new(&model.gyro, dt, rng), accel: TriadState::new(&model.accel, dt, rng), dt }
    }

    /// The measured increments for the true increments `s`.
    #[inline]
    pub fn measure<R: Rng>(&mut self, s: &ImuSample, rng: &mut R) -> ImuSample {
        ImuSample { dtheta: self.gyro.corrupt(&s.dtheta, self.dt, rng), dv: self.accel.corrupt(&s.dv, self.dt, rng) }
    }

    /// Impose a gyro bias (replacing the drawn one) and remove the Markov part: for tests
    /// that need a known error.
    pub fn set_gyro_bias(&mut self, b: &Vector3<f64>) {
        self.gyro.bias = *b;
        self.gyro.markov = Vector3::zeros();
    }

    /// Impose an accelerometer bias (replacing the drawn one), without Markov part.
    pub fn set_accel_bias(&mut self, b: &Vector3<f64>) {
        self.accel.bias = *b;
        self.accel.markov = Vector3::zeros();
    }

    /// The current total gyro drift b + m (output − true rate, excluding scale factor and noise).
    pub fn gyro_drift(&self) -> Vector3<f64> {
        self.gyro.bias + self.gyro.markov
    }
    /// The accelerometer bias (constant + Markov) now, m/s².
    pub fn accel_bias(&self) -> Vector3<f64> {
        self.accel.bias + self.accel.markov
    }
    /// The gyro drift's two parts, (random constant b, Markov part m now), rad/s.
    pub fn gyro_drift_parts(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.gyro.bias, self.gyro.markov)
    }
    /// The scale-factor errors drawn for this run, (gyro, accelerometer): a measured increment
    /// is (1 + s) times the true one (module docs).
    pub fn scale_factors(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.gyro.scale, self.accel.scale)
    }
    /// The accelerometer bias's two parts, (random constant, Markov part now), m/s².
    pub fn accel_bias_parts(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.accel.bias, self.accel.markov)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Statistics of the simulated errors against their model: Markov variance and lag-1
    /// correlation, white-noise variance of the increments.
    #[test]
    fn simulated_errors_have_the_modelled_statistics() {
        let model = ImuModel {
            gyro: Triad { bias: 0.0, markov_sigma: 1e-5, markov_time: 20.0, white: 0.0, scale_factor: 0.0 },
            accel: Triad { bias: 0.0, markov_sigma: 0.0, markov_time: 3600.0, white: 2e-4, scale_factor: 0.0 },
        };
        let dt = 0.01;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut sim = ImuSim::new(&model, dt, &mut rng);
        let zero = ImuSample { dtheta: Vector3::zeros(), dv: Vector3::zeros() };
        let n = 400_000;
        let (mut s2, mut c1, mut w2) = (0.0, 0.0, 0.0);
        let mut prev = sim.gyro_drift().x;
        for _ in 0..n {
            let y = sim.measure(&zero, &mut rng);
            let m = sim.gyro_drift().x;
            s2 += m * m;
            c1 += m * prev;
            prev = m;
            w2 += y.dv.x * y.dv.x;
        }
        let var = s2 / n as f64;
        // 4000 s of a 20 s process: ~100 independent correlation times → ~15 % σ on the variance.
        assert!((var / 1e-10 - 1.0).abs() < 0.45, "{var}");
        assert!((c1 / s2 - (-dt / 20.0f64).exp()).abs() < 1e-3);
        // Increment variance N²Δt, 400 000 samples → 0.2 % σ.
        assert!((w2 / n as f64 / (4e-8 * dt) - 1.0).abs() < 0.01);
    }
}
