//! IMU error model: per axis, a run-to-run constant bias, a first-order Gauss–Markov drift (the
//! seed's gyro model, eq. 5), white noise (angle / velocity random walk) and a scale-factor
//! error, for the gyro and the accelerometer triads.
//!
//! For a sample interval Δt, the output increment of one axis is
//!   Δθ̃ = (1 + s) Δθ + (b + m_k) Δt + N √Δt · n_k,   n_k ~ N(0, 1),
//! with m_{k+1} = e^{−Δt/τ} m_k + σ_m √(1 − e^{−2Δt/τ}) · n'_k (the exact discrete Markov
//! process, stationary at σ_m), b ~ N(0, σ_b²) and s ~ N(0, σ_s²) drawn once per run, and N the
//! random-walk coefficient (rad/√s or m/s/√s). Accelerometers alike with Δv.
//!
//! Named grades live in `params/imu.toml`, every value with its unit.

use crate::trajectory::ImuSample;
use crate::units::{Acceleration, AngleRandomWalk, AngularRate, Dimensionless, Qty, Time, VelocityRandomWalk};
use anyhow::{bail, Context, Result};
use nalgebra::Vector3;
use rand::Rng;
use rand_distr::StandardNormal;
use serde::Deserialize;
use std::collections::BTreeMap;

/// The built-in grade file.
pub const IMU_TOML: &str = include_str!("../params/imu.toml");

fn hour() -> Qty<Time> {
    Qty::new(3600.0)
}

/// One triad's error parameters, generic in the units of its rate and noise.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroErrors {
    /// σ of the run-to-run constant bias.
    #[serde(default)]
    pub bias: Option<Qty<AngularRate>>,
    /// Stationary σ of the first-order Markov drift.
    #[serde(default)]
    pub markov_sigma: Option<Qty<AngularRate>>,
    #[serde(default = "hour")]
    pub markov_time: Qty<Time>,
    /// Angle random walk.
    #[serde(default)]
    pub white: Option<Qty<AngleRandomWalk>>,
    /// σ of the scale-factor error.
    #[serde(default)]
    pub scale_factor: Option<Qty<Dimensionless>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccelErrors {
    #[serde(default)]
    pub bias: Option<Qty<Acceleration>>,
    #[serde(default)]
    pub markov_sigma: Option<Qty<Acceleration>>,
    #[serde(default = "hour")]
    pub markov_time: Qty<Time>,
    /// Velocity random walk.
    #[serde(default)]
    pub white: Option<Qty<VelocityRandomWalk>>,
    #[serde(default)]
    pub scale_factor: Option<Qty<Dimensionless>>,
}

/// A triad's parameters in SI.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Triad {
    pub bias: f64,
    pub markov_sigma: f64,
    pub markov_time: f64,
    pub white: f64,
    pub scale_factor: f64,
}

impl GyroErrors {
    pub fn si(&self) -> Triad {
        let g = |q: &Option<Qty<AngularRate>>| q.map(|x| x.si).unwrap_or(0.0);
        Triad {
            bias: g(&self.bias),
            markov_sigma: g(&self.markov_sigma),
            markov_time: self.markov_time.si,
            white: self.white.map(|x| x.si).unwrap_or(0.0),
            scale_factor: self.scale_factor.map(|x| x.si).unwrap_or(0.0),
        }
    }
}

impl AccelErrors {
    pub fn si(&self) -> Triad {
        let g = |q: &Option<Qty<Acceleration>>| q.map(|x| x.si).unwrap_or(0.0);
        Triad {
            bias: g(&self.bias),
            markov_sigma: g(&self.markov_sigma),
            markov_time: self.markov_time.si,
            white: self.white.map(|x| x.si).unwrap_or(0.0),
            scale_factor: self.scale_factor.map(|x| x.si).unwrap_or(0.0),
        }
    }
}

/// A named grade of `params/imu.toml`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grade {
    #[serde(default)]
    pub description: String,
    pub gyro: GyroErrors,
    pub accel: AccelErrors,
}

/// The IMU error model in SI.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ImuModel {
    pub gyro: Triad,
    pub accel: Triad,
}

impl ImuModel {
    /// An IMU without errors.
    pub const PERFECT: ImuModel = ImuModel {
        gyro: Triad { bias: 0.0, markov_sigma: 0.0, markov_time: 3600.0, white: 0.0, scale_factor: 0.0 },
        accel: Triad { bias: 0.0, markov_sigma: 0.0, markov_time: 3600.0, white: 0.0, scale_factor: 0.0 },
    };

    pub fn validate(&self, key: &str) -> Result<()> {
        for (name, t) in [("gyro", &self.gyro), ("accel", &self.accel)] {
            for (k, v) in [
                ("bias", t.bias),
                ("markov_sigma", t.markov_sigma),
                ("white", t.white),
                ("scale_factor", t.scale_factor),
            ] {
                if !(v >= 0.0) {
                    bail!("`{key}.{name}.{k}` is a standard deviation and must not be negative, got {v} (SI)");
                }
            }
            if !(t.markov_time > 0.0) {
                bail!("`{key}.{name}.markov_time` must be positive, got {} s", t.markov_time);
            }
        }
        Ok(())
    }
}

/// All grades of the built-in file.
pub fn grades() -> Result<BTreeMap<String, Grade>> {
    toml::from_str(IMU_TOML).context("the built-in params/imu.toml does not parse")
}

/// A built-in grade by name.
pub fn grade(name: &str) -> Result<ImuModel> {
    let g = grades()?;
    let names: Vec<_> = g.keys().cloned().collect();
    let gr = g.get(name).with_context(|| format!("no IMU grade `{name}`; known: {}", names.join(", ")))?;
    let m = ImuModel { gyro: gr.gyro.si(), accel: gr.accel.si() };
    m.validate(&format!("params/imu.toml [{name}]"))?;
    Ok(m)
}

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

    #[inline]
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
    pub fn accel_bias(&self) -> Vector3<f64> {
        self.accel.bias + self.accel.markov
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn grades_parse_and_seed_grade_matches_seed_parameters() {
        let g = grades().unwrap();
        assert!(g.contains_key("seed-printed") && g.contains_key("navigation-grade") && g.contains_key("tactical-mems"));
        let seed = grade("seed-printed").unwrap();
        let p = crate::params::builtin("printed").unwrap();
        assert!((seed.gyro.markov_sigma - p.gyro.drift_sigma.si).abs() < 1e-20);
        assert!((seed.gyro.markov_time - p.gyro.correlation_time.si).abs() < 1e-9);
        // The seed's velocity Q entry (t_a σ_a)² per 10 s step equals VRW²·T.
        let step = p.scenario.step.si;
        let q_seed = (p.accel.q_time.si * p.accel.sigma.si).powi(2);
        assert!((seed.accel.white.powi(2) * step / q_seed - 1.0).abs() < 1e-8);
        let nom = grade("seed-nominal").unwrap();
        assert!((nom.gyro.markov_sigma - 0.1f64.to_radians() / 3600.0).abs() < 1e-20);
        assert!(grade("nope").is_err());
    }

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
