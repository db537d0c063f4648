//! The filter's state vector composed from named blocks (`[filter] states = [...]`,
//! docs/calibration.md, "Calibration states").
//!
//! The seed's 13 states always come first, in the seed's order (crate::ins::error_model::idx):
//! `nav` (δL, δλ, δV_E, δV_N, φ_E, φ_N, φ_U), `gyro_bias` (ε_x,y,z), then the seed's DVL block,
//! one slot per error: `dvl_offset` δV_d (index 10), `dvl_drift_angle` δΔ (11), `dvl_scale` δC
//! (12). A seed DVL block that the list leaves out keeps its slot but is *pinned* (P₀ = 0,
//! Q = 0: the filter treats that error as known to be zero), so the 13-state algebra is the
//! seed's whatever the list. Every other block is appended, in the order of the list:
//!
//! | block | states | model | P₀ from |
//! |---|---|---|---|
//! | `accel_bias` | ∇_x,y,z (body, m/s²) | Markov as the gyro drift | `imu.accel` bias, Markov σ |
//! | `dvl_misalignment` | δm_x,y,z (DVL mounting, rad) | random constant | `filter.calibration.dvl_misalignment` |
//! | `gyro_scale` | δs_g,x,y,z | random constant | `imu.gyro.scale_factor` |
//! | `accel_scale` | δs_a,x,y,z | random constant | `imu.accel.scale_factor` |
//! | `current` | δc_E, δc_N (ocean current, m/s) | first-order Gauss–Markov | `[filter.current] sigma` |
//! | `time_offset` | δτ (DVL–IMU clock offset, s) | random constant | `[filter.time_offset] sigma` |
//! | `gyro_bias_constant` | ε_c,x,y,z (body, rad/s) | random constant | `imu.gyro.bias` |
//! | `accel_bias_constant` | ∇_c,x,y,z (body, m/s²) | random constant | `imu.accel.bias` (needs `accel_bias`) |
//!
//! Two-state IMU bias (`gyro_bias_constant`, `accel_bias_constant`; docs/calibration.md,
//! "The two-state bias model"). The IMU models give each bias a random constant b (the
//! run-to-run, turn-on bias) plus a first-order Gauss–Markov part σ_m, τ (the in-run bias
//! instability): ε = ε_c + ε_m. Without the block the filter's one bias state per axis is a
//! Markov process with σ² = b² + σ_m² and the Markov τ (crate::nav::model): it lets the
//! constant decorrelate in τ, which is optimistic on the heading a constant ε_z drifts
//! (variance b²t², not 2σ²τt) and forgets in τ what an outage's free-inertial drift needs.
//! With the block the constant is its own state, a random constant (P₀ = b², Q = 0,
//! ε̇_c = 0), and the Markov state (slots 7–9, or `accel_bias`) keeps σ_m and τ only
//! (ε̇_m = −ε_m/τ + w, P₀ = σ_m², Q_c = 2σ_m²/τ). The constant enters the error dynamics
//! exactly as the Markov part does, since the sensor sees their sum:
//!   φ̇ ⊇ −C_b^n ε_c,      δV̇_{E,N} ⊇ [C_b^n ∇_c]_{E,N}.
//! Feedback: ε̂_c is added to a correction of its own (crate::ins::corrections), which does
//! not decay (the Markov correction decays as e^{−Δt/τ}); the mechanization subtracts the sum.
//!
//! DVL–IMU clock offset (`time_offset`, crate::aiding::dvl, "Clock offset"). A DVL velocity
//! stamped t describes the vehicle at t − δt (δt > 0: the DVL stamps late; δt is what remains
//! after any configured `dvl.time_offset`). The engine carries an estimate δt̂ and uses each
//! ping extrapolated to its stamp, ṽ + δt̂ a_b (a_b the body-frame velocity rate from the
//! mechanization); the state is the residual δτ = δt − δt̂, a random constant (P₀ = σ²,
//! Q = 0), fed back as δt̂ += δτ̂. Its H column (E, N rows) is +(C_b^n a_b)_{E,N}. It is
//! coupled to nothing in A.
//!
//! Ocean current (water track, crate::aiding::dvl, "Water track"). The engine carries an
//! estimate ĉ = (ĉ_E, ĉ_N) of the horizontal current of the water layer the DVL tracks; the
//! state is its error δc = ĉ − c, each axis a first-order Gauss–Markov process with the
//! configured σ and correlation time τ (`[filter.current]`):
//!   δċ = −δc/τ + w,  E[w wᵀ] = 2σ²/τ δ(t),  so over a step Δt
//!   Φ_cc = e^{−Δt/τ},  Q_cc = σ²(1 − e^{−2Δt/τ}),  P₀ = σ²,
//! the estimate itself decaying as ĉ e^{−Δt/τ} (the mean of the model). The block is coupled
//! to nothing in A: the current does not enter the inertial error dynamics. It enters only a
//! water-track ping: the DVL then measures the velocity through the water, v − c, so
//! z = V_SINS − C_b^n v_b − ĉ gains H_δc = −I (E, N rows). A bottom-track ping has zero
//! columns there: the current states are observed only while water-tracking, and between
//! water-track stretches their σ grows towards the steady state σ. A random walk is not
//! offered: it is the τ → ∞ limit with σ²/τ fixed, which a long τ (e.g. `"24 h"`) approaches.
//!
//! Continuous error dynamics of the appended blocks (output − true, like ε and ∇; the sensors
//! read ω̃ = (1 + s_g)∘ω + ε, f̃ = (1 + s_a)∘f + ∇, and the mechanization divides by the fed-back
//! 1 + ŝ):
//!   φ̇ ⊇ −C_b^n diag(ω_ib^b) δs_g,      δV̇_{E,N} ⊇ [C_b^n diag(f^b) δs_a]_{E,N},
//!   δV̇_{E,N} ⊇ [C_b^n ∇]_{E,N},  ∇̇ = −∇/τ_a + w,    δṁ = δṡ_g = δṡ_a = 0.
//! The DVL mounting: the head reads v^d = exp(−[m×]) v_head^b (crate::aiding::dvl); the
//! engine undoes the seed's errors, then rotates by exp([m̂×]), so the velocity it resolves is
//! v_head − δm × v_head and the measurement z = V_SINS − C_b^n v gains
//!   H_δm = −(C_b^n [v_head×])_{E,N}
//! (δm_z is the yaw misalignment; on a level run δm_x, δm_y act only through the vertical
//! velocity v_z^b, so they are observable in climbs and dives only).
//!
//! Padding: a layout of n states runs in an engine of N ≥ n states (N of a few fixed sizes);
//! the N − n padding states are decoupled (P = 1, Φ = I, Q = 0, H = 0) and never move.

use crate::error::{invalid, Result};
use crate::ins::error_model::idx;
use crate::ins::imu_model::ImuModel;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Largest state count a layout may have (the largest engine size).
pub const MAX_STATES: usize = 28;

/// One named block of the state vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Block {
    /// Position, velocity and attitude errors (7 states, always present).
    Nav,
    /// Gyro drift ε (3, always present).
    GyroBias,
    /// DVL velocity offset δV_d (the seed's slot 10).
    DvlOffset,
    /// DVL drift angle δΔ (the seed's slot 11).
    DvlDriftAngle,
    /// DVL scale factor δC (the seed's slot 12).
    DvlScale,
    /// Accelerometer bias ∇ (3).
    AccelBias,
    /// DVL mounting misalignment δm (3).
    DvlMisalignment,
    /// Gyro scale factors δs_g (3).
    GyroScale,
    /// Accelerometer scale factors δs_a (3).
    AccelScale,
    /// Ocean current of the water-tracked layer, east and north (2).
    Current,
    /// DVL–IMU clock offset δτ (1).
    TimeOffset,
    /// Random-constant part of the gyro drift ε_c (3; the Markov part stays in slots 7–9).
    GyroBiasConstant,
    /// Random-constant part of the accelerometer bias ∇_c (3; with `accel_bias`, its Markov part).
    AccelBiasConstant,
}

impl Block {
    /// The block of a configuration name.
    pub fn parse(name: &str) -> Result<Block> {
        Ok(match name {
            "nav" => Block::Nav,
            "gyro_bias" => Block::GyroBias,
            "dvl_offset" => Block::DvlOffset,
            "dvl_drift_angle" => Block::DvlDriftAngle,
            "dvl_scale" => Block::DvlScale,
            "accel_bias" => Block::AccelBias,
            "dvl_misalignment" => Block::DvlMisalignment,
            "gyro_scale" => Block::GyroScale,
            "accel_scale" => Block::AccelScale,
            "current" => Block::Current,
            "time_offset" => Block::TimeOffset,
            "gyro_bias_constant" => Block::GyroBiasConstant,
            "accel_bias_constant" => Block::AccelBiasConstant,
            other => invalid!(
                "filter.states",
                "`filter.states`: unknown block `{other}` (known: nav, gyro_bias, dvl_offset, dvl_drift_angle, dvl_scale, accel_bias, dvl_misalignment, gyro_scale, accel_scale, current, time_offset, gyro_bias_constant, accel_bias_constant)"
            ),
        })
    }

    /// The configuration name.
    pub fn name(self) -> &'static str {
        match self {
            Block::Nav => "nav",
            Block::GyroBias => "gyro_bias",
            Block::DvlOffset => "dvl_offset",
            Block::DvlDriftAngle => "dvl_drift_angle",
            Block::DvlScale => "dvl_scale",
            Block::AccelBias => "accel_bias",
            Block::DvlMisalignment => "dvl_misalignment",
            Block::GyroScale => "gyro_scale",
            Block::AccelScale => "accel_scale",
            Block::Current => "current",
            Block::TimeOffset => "time_offset",
            Block::GyroBiasConstant => "gyro_bias_constant",
            Block::AccelBiasConstant => "accel_bias_constant",
        }
    }
}

/// Where each block sits in the state vector (module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StateLayout {
    /// Number of states.
    pub size: usize,
    /// Whether the layout was given as a list of blocks (then `summary.json` reports the
    /// calibrations), not as a count.
    pub named: bool,
    /// Seed DVL slots estimated (offset, drift angle, scale); false: pinned.
    pub seed_dvl: [bool; 3],
    /// First index of the accelerometer biases.
    pub accel_bias: Option<usize>,
    /// First index of the DVL misalignment.
    pub dvl_misalignment: Option<usize>,
    /// First index of the gyro scale factors.
    pub gyro_scale: Option<usize>,
    /// First index of the accelerometer scale factors.
    pub accel_scale: Option<usize>,
    /// First index of the ocean current (east, north).
    pub current: Option<usize>,
    /// Index of the DVL–IMU clock offset δτ.
    pub time_offset: Option<usize>,
    /// First index of the gyro drift's random-constant part ε_c.
    pub gyro_bias_constant: Option<usize>,
    /// First index of the accelerometer bias's random-constant part ∇_c.
    pub accel_bias_constant: Option<usize>,
}

impl StateLayout {
    /// The seed's 13 states.
    pub const SEED: StateLayout = StateLayout { size: 13, named: false, seed_dvl: [true; 3], accel_bias: None, dvl_misalignment: None, gyro_scale: None, accel_scale: None, current: None, time_offset: None, gyro_bias_constant: None, accel_bias_constant: None };
    /// The 13 seed states and the accelerometer biases (13–15).
    pub const EXTENDED: StateLayout = StateLayout { size: 16, accel_bias: Some(13), ..StateLayout::SEED };

    /// The layout of a list of block names (`nav` and `gyro_bias` must be in it; a name at most
    /// once).
    pub fn from_names<S: AsRef<str>>(names: &[S]) -> Result<StateLayout> {
        let mut l = StateLayout { size: 13, named: true, seed_dvl: [false; 3], ..StateLayout::SEED };
        let mut seen: Vec<Block> = Vec::new();
        for n in names {
            let b = Block::parse(n.as_ref())?;
            if seen.contains(&b) {
                invalid!("filter.states", "`filter.states`: the block `{}` is listed twice", b.name());
            }
            seen.push(b);
            let mut take = |k: usize| {
                let at = l.size;
                l.size += k;
                Some(at)
            };
            match b {
                Block::Nav | Block::GyroBias => {}
                Block::DvlOffset => l.seed_dvl[0] = true,
                Block::DvlDriftAngle => l.seed_dvl[1] = true,
                Block::DvlScale => l.seed_dvl[2] = true,
                Block::AccelBias => l.accel_bias = take(3),
                Block::DvlMisalignment => l.dvl_misalignment = take(3),
                Block::GyroScale => l.gyro_scale = take(3),
                Block::AccelScale => l.accel_scale = take(3),
                Block::Current => l.current = take(2),
                Block::TimeOffset => l.time_offset = take(1),
                Block::GyroBiasConstant => l.gyro_bias_constant = take(3),
                Block::AccelBiasConstant => l.accel_bias_constant = take(3),
            }
        }
        if l.accel_bias_constant.is_some() && l.accel_bias.is_none() {
            invalid!("filter.states", "`filter.states`: the block `accel_bias_constant` is the constant part of the accelerometer bias: list `accel_bias` (its Markov part) too");
        }
        for must in [Block::Nav, Block::GyroBias] {
            if !seen.contains(&must) {
                invalid!("filter.states", "`filter.states` must list `{}` (the seed's navigation and gyro states are always estimated)", must.name());
            }
        }
        Ok(l)
    }

    /// The engine size this layout runs in: the smallest of 13, 16, 20, 28 that holds it.
    pub fn engine_size(&self) -> usize {
        [13, 16, 20, MAX_STATES].into_iter().find(|&n| n >= self.size).unwrap_or(MAX_STATES)
    }

    /// Whether the seed DVL slot `i` (0 offset, 1 drift angle, 2 scale) is pinned.
    pub fn pinned(&self, i: usize) -> bool {
        !self.seed_dvl[i]
    }

    /// Whether the mechanization divides by IMU scale factors.
    pub fn has_imu_scale(&self) -> bool {
        self.gyro_scale.is_some() || self.accel_scale.is_some()
    }

    /// Names (with units) of states 13 … size − 1, then of the padding up to `n`.
    pub fn extra_names(&self, n: usize) -> Vec<&'static str> {
        let mut v = vec!["pad"; n.saturating_sub(13)];
        let mut put = |at: Option<usize>, names: [&'static str; 3]| {
            if let Some(a) = at {
                for k in 0..3 {
                    if a + k - 13 < v.len() {
                        v[a + k - 13] = names[k];
                    }
                }
            }
        };
        put(self.accel_bias, ["accel_bias_x_mps2", "accel_bias_y_mps2", "accel_bias_z_mps2"]);
        put(self.dvl_misalignment, ["dvl_misalignment_x_rad", "dvl_misalignment_y_rad", "dvl_misalignment_z_rad"]);
        put(self.gyro_scale, ["gyro_scale_x", "gyro_scale_y", "gyro_scale_z"]);
        put(self.accel_scale, ["accel_scale_x", "accel_scale_y", "accel_scale_z"]);
        put(self.gyro_bias_constant, ["gyro_bias_constant_x_radps", "gyro_bias_constant_y_radps", "gyro_bias_constant_z_radps"]);
        put(self.accel_bias_constant, ["accel_bias_constant_x_mps2", "accel_bias_constant_y_mps2", "accel_bias_constant_z_mps2"]);
        if let Some(a) = self.current {
            for (k, name) in ["current_east_mps", "current_north_mps"].into_iter().enumerate() {
                if a + k - 13 < v.len() {
                    v[a + k - 13] = name;
                }
            }
        }
        if let Some(a) = self.time_offset.filter(|&a| a - 13 < v.len()) {
            v[a - 13] = "time_offset_s";
        }
        v
    }
}

/// The σ and correlation times of the appended blocks (module docs), from the IMU model and
/// the `[filter.calibration]` σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockModel {
    /// The layout.
    pub layout: StateLayout,
    /// Prior σ of each DVL misalignment angle, rad.
    pub misalignment_sigma: f64,
    /// Prior σ of the gyro scale factors.
    pub gyro_scale_sigma: f64,
    /// Prior σ of the accelerometer scale factors.
    pub accel_scale_sigma: f64,
    /// The current block's Gauss–Markov model (`[filter.current]`; None without the block).
    pub current: Option<CurrentModel>,
    /// Prior σ of the DVL–IMU clock offset (`[filter.time_offset] sigma`), s; 0 without the
    /// block.
    pub time_offset_sigma: f64,
    /// Prior σ of the gyro drift's random-constant part (`imu.gyro.bias`), rad/s.
    pub gyro_bias_sigma: f64,
    /// Prior σ of the accelerometer bias's random-constant part (`imu.accel.bias`), m/s².
    pub accel_bias_sigma: f64,
}

/// The ocean-current states' first-order Gauss–Markov model (module docs, "Ocean current").
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CurrentModel {
    /// Steady-state σ of each axis (also P₀'s), m/s.
    pub sigma: f64,
    /// Correlation time τ, s.
    pub tau: f64,
}

impl CurrentModel {
    /// Φ_cc over a step `dt`: e^{−Δt/τ}.
    pub fn phi(&self, dt: f64) -> f64 {
        (-dt / self.tau).exp()
    }

    /// The continuous driving-noise density 2σ²/τ, (m/s)²/s.
    pub fn qc(&self) -> f64 {
        2.0 * self.sigma * self.sigma / self.tau
    }

    /// The exact discrete variance over a step `dt`: σ²(1 − e^{−2Δt/τ}).
    pub fn qk(&self, dt: f64) -> f64 {
        crate::math::discretize::markov_q(self.sigma, self.tau, dt)
    }
}

impl BlockModel {
    /// The model of `layout` with the IMU's scale-factor σ and the misalignment σ.
    pub fn new(layout: StateLayout, imu: &ImuModel, misalignment_sigma: f64) -> BlockModel {
        BlockModel { layout, misalignment_sigma, gyro_scale_sigma: imu.gyro.scale_factor, accel_scale_sigma: imu.accel.scale_factor, current: None, time_offset_sigma: 0.0, gyro_bias_sigma: imu.gyro.bias, accel_bias_sigma: imu.accel.bias }
    }

    /// With the current block's model (module docs, "Ocean current").
    pub fn with_current(mut self, current: Option<CurrentModel>) -> BlockModel {
        self.current = current;
        self
    }

    /// With the time-offset block's prior σ, s (module docs, "DVL–IMU clock offset").
    pub fn with_time_offset(mut self, sigma: f64) -> BlockModel {
        self.time_offset_sigma = sigma;
        self
    }

    /// The current block's A entries (−1/τ on its diagonal; nothing else couples to it).
    pub fn embed_current_a<const N: usize>(&self, a: &mut SMatrix<f64, N, N>) {
        if let (Some(c), Some(m)) = (self.layout.current, self.current) {
            for k in 0..2 {
                a[(c + k, c + k)] = -1.0 / m.tau;
            }
        }
    }

    /// Write the current block's Q_c (`step` None) or Q_k over `step` into a Q diagonal.
    pub fn current_q<const N: usize>(&self, v: &mut SVector<f64, N>, step: Option<f64>) {
        if let (Some(c), Some(m)) = (self.layout.current, self.current) {
            for k in 0..2 {
                v[c + k] = step.map(|dt| m.qk(dt)).unwrap_or(m.qc());
            }
        }
    }

    /// Diagonal entries `d` of the calibration states (random constants: P₀ = σ², Q = 0 when
    /// `p0`, else 0) and of the padding (`pad`), written into `v` from index 13 on.
    fn fill<const N: usize>(&self, v: &mut SVector<f64, N>, p0: bool, pad: f64) {
        for i in self.layout.size..N {
            v[i] = pad;
        }
        let l = &self.layout;
        for (at, s) in [
            (l.dvl_misalignment, self.misalignment_sigma),
            (l.gyro_scale, self.gyro_scale_sigma),
            (l.accel_scale, self.accel_scale_sigma),
            (l.gyro_bias_constant, self.gyro_bias_sigma),
            (l.accel_bias_constant, self.accel_bias_sigma),
        ] {
            if let Some(a) = at {
                for k in 0..3 {
                    v[a + k] = if p0 { s * s } else { 0.0 };
                }
            }
        }
        if let (Some(a), Some(m)) = (l.current, self.current) {
            for k in 0..2 {
                v[a + k] = if p0 { m.sigma * m.sigma } else { 0.0 };
            }
        }
        if let Some(a) = l.time_offset {
            v[a] = if p0 { self.time_offset_sigma * self.time_offset_sigma } else { 0.0 };
        }
    }

    /// P₀'s diagonal: calibration σ², padding 1.
    pub fn p0<const N: usize>(&self, v: &mut SVector<f64, N>) {
        self.fill(v, true, 1.0);
    }

    /// Q's diagonal of the calibration and padding states: 0.
    pub fn q<const N: usize>(&self, v: &mut SVector<f64, N>) {
        self.fill(v, false, 0.0);
    }

    /// The A columns of the random-constant bias blocks at attitude `c_bn` (module docs,
    /// "Two-state IMU bias"): the Markov bias's, φ̇ ⊇ −C_b^n ε_c and δV̇_{E,N} ⊇ [C_b^n ∇_c]_{E,N};
    /// nothing without the blocks.
    pub fn embed_bias_constant_a<const N: usize>(&self, a: &mut SMatrix<f64, N, N>, c_bn: &Matrix3<f64>) {
        if let Some(g) = self.layout.gyro_bias_constant {
            for i in 0..3 {
                for j in 0..3 {
                    a[(idx::PHI_E + i, g + j)] = -c_bn[(i, j)];
                }
            }
        }
        if let Some(s) = self.layout.accel_bias_constant {
            for j in 0..3 {
                a[(idx::VE, s + j)] = c_bn[(0, j)];
                a[(idx::VN, s + j)] = c_bn[(1, j)];
            }
        }
    }

    /// The A entries of the scale-factor blocks at attitude `c_bn`, body rate ω_ib^b `w_b`
    /// and body specific force `f_b` (module docs); the other blocks' columns are zero.
    pub fn embed_a<const N: usize>(&self, a: &mut SMatrix<f64, N, N>, c_bn: &Matrix3<f64>, w_b: &Vector3<f64>, f_b: &Vector3<f64>) {
        if let Some(g) = self.layout.gyro_scale {
            for i in 0..3 {
                for j in 0..3 {
                    a[(idx::PHI_E + i, g + j)] = -c_bn[(i, j)] * w_b[j];
                }
            }
        }
        if let Some(s) = self.layout.accel_scale {
            for j in 0..3 {
                a[(idx::VE, s + j)] = c_bn[(0, j)] * f_b[j];
                a[(idx::VN, s + j)] = c_bn[(1, j)] * f_b[j];
            }
        }
    }
}

/// One estimated calibration in user units (`summary.json`'s `calibration`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CalibrationEstimate {
    /// The state (`dvl_scale`, `dvl_misalignment_z`, `gyro_scale_x`, …).
    pub name: &'static str,
    /// The unit of `value` and `sigma` (`%`, `deg`, `ppm`, `ug`, `deg/h`, `m/s`, `s`).
    pub unit: &'static str,
    /// The estimate (output − true, what the engine corrects for).
    pub value: f64,
    /// Its 1σ.
    pub sigma: f64,
}

/// The DVL misalignment's H columns (E, N rows; module docs): −(C_b^n [v×])_{E,N} for the
/// head velocity `v_head` (body axes) the engine resolved.
pub fn misalignment_h(c_bn: &Matrix3<f64>, v_head: &Vector3<f64>) -> SMatrix<f64, 2, 3> {
    let m = -(c_bn * crate::ins::skew(v_head));
    m.fixed_view::<2, 3>(0, 0).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_are_composed_in_list_order_and_names_are_checked() {
        let l = StateLayout::from_names(&["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "dvl_scale", "accel_bias"]).unwrap();
        assert_eq!(StateLayout { named: false, ..l }, StateLayout::EXTENDED);
        let l = StateLayout::from_names(&["nav", "gyro_bias", "gyro_scale", "dvl_misalignment", "dvl_scale"]).unwrap();
        assert_eq!((l.size, l.gyro_scale, l.dvl_misalignment, l.seed_dvl), (19, Some(13), Some(16), [false, false, true]));
        assert_eq!(l.engine_size(), 20);
        let all = ["nav", "gyro_bias", "dvl_offset", "dvl_drift_angle", "dvl_scale", "accel_bias", "dvl_misalignment", "gyro_scale", "accel_scale"];
        assert_eq!(StateLayout::from_names(&all).unwrap().size, 25);
        assert_eq!(StateLayout::from_names(&all).unwrap().engine_size(), 28);
        let l = StateLayout::from_names(&["nav", "gyro_bias", "dvl_scale", "time_offset", "dvl_misalignment"]).unwrap();
        assert_eq!((l.size, l.time_offset, l.dvl_misalignment, l.engine_size()), (17, Some(13), Some(14), 20));
        assert_eq!(l.extra_names(20)[..2], ["time_offset_s", "dvl_misalignment_x_rad"]);
        for (bad, word) in [(&["nav", "gyro_bias", "dvl_scael"][..], "dvl_scael"), (&["nav"][..], "gyro_bias"), (&["nav", "gyro_bias", "gyro_scale", "gyro_scale"][..], "twice")] {
            let e = StateLayout::from_names(bad).unwrap_err().to_string();
            assert!(e.contains("filter.states") && e.contains(word), "{e}");
        }
    }

    /// The scale-factor blocks' A columns against finite differences of the nonlinear
    /// navigation equations (crate::ins::rates): a scale error δs makes the mechanization see
    /// ω + δs∘ω (or f + δs∘f); the rate of φ (from Ċ_n^p = −[φ̇×]) and of δV is differenced.
    #[test]
    fn scale_factor_columns_are_the_jacobian_of_the_navigation_equations() {
        use crate::earth::SphericalEarth;
        use crate::ins::{dcm_from_euler, rates, specific_force_n, NavState};
        let earth = SphericalEarth::SEED;
        let l = StateLayout::from_names(&["nav", "gyro_bias", "gyro_scale", "accel_scale"]).unwrap();
        let imu = ImuModel { gyro: crate::ins::imu_model::Triad { scale_factor: 3e-4, ..ImuModel::PERFECT.gyro }, accel: crate::ins::imu_model::Triad { scale_factor: 5e-4, ..ImuModel::PERFECT.accel } };
        let b = BlockModel::new(l, &imu, 0.0);
        for (psi, pitch, roll, w_b) in [(0.3, 0.02, -0.05, Vector3::new(1e-3, -2e-3, 0.05)), (2.5, -0.1, 0.2, Vector3::new(0.02, 0.01, -0.03))] {
            let c_bn = dcm_from_euler(psi, pitch, roll);
            let s = NavState { lat: 0.5, lon: 2.0, h: -30.0, vel: Vector3::new(1.0 * psi.sin(), 1.0 * psi.cos(), 0.1), c_bn };
            let f_n = specific_force_n(&earth, &s, &Vector3::new(0.05, -0.02, 0.01));
            let f_b = c_bn.transpose() * f_n;
            let mut a = SMatrix::<f64, 19, 19>::zeros();
            b.embed_a(&mut a, &c_bn, &w_b, &f_b);
            let rt = rates(&earth, &s, &f_b, &w_b);
            let err_rate = |f: &Vector3<f64>, w: &Vector3<f64>| -> [f64; 5] {
                let rc = rates(&earth, &s, f, w);
                let c_dot = rc.c_bn * s.c_bn.transpose() - rt.c_bn * s.c_bn.transpose();
                let anti = 0.5 * (c_dot - c_dot.transpose());
                [rc.vel.x - rt.vel.x, rc.vel.y - rt.vel.y, -anti[(2, 1)], -anti[(0, 2)], -anti[(1, 0)]]
            };
            let d = 1e-6;
            for j in 0..3 {
                let mut e = Vector3::zeros();
                e[j] = d;
                let gp = err_rate(&f_b, &(w_b + e.component_mul(&w_b)));
                let gm = err_rate(&f_b, &(w_b - e.component_mul(&w_b)));
                let ap = err_rate(&(f_b + e.component_mul(&f_b)), &w_b);
                let am = err_rate(&(f_b - e.component_mul(&f_b)), &w_b);
                for (r, row) in [idx::VE, idx::VN, idx::PHI_E, idx::PHI_N, idx::PHI_U].into_iter().enumerate() {
                    let (g, acc) = ((gp[r] - gm[r]) / (2.0 * d), (ap[r] - am[r]) / (2.0 * d));
                    assert!((a[(row, 13 + j)] - g).abs() < 1e-9 * (1.0 + g.abs()), "gyro scale A[{row},{}] {} vs {g}", 13 + j, a[(row, 13 + j)]);
                    assert!((a[(row, 16 + j)] - acc).abs() < 1e-7 * (1.0 + acc.abs()), "accel scale A[{row},{}] {} vs {acc}", 16 + j, a[(row, 16 + j)]);
                }
            }
        }
    }

    /// The two-state bias blocks: composed in list order, `accel_bias_constant` refused
    /// without `accel_bias`, P₀ = b² and Q = 0 (random constants) from the IMU's `bias`.
    #[test]
    fn bias_constant_blocks_are_composed_and_take_the_constant_sigma() {
        let l = StateLayout::from_names(&["nav", "gyro_bias", "dvl_scale", "accel_bias", "dvl_misalignment", "gyro_bias_constant", "accel_bias_constant"]).unwrap();
        assert_eq!((l.size, l.accel_bias, l.dvl_misalignment, l.gyro_bias_constant, l.accel_bias_constant, l.engine_size()), (25, Some(13), Some(16), Some(19), Some(22), 28));
        assert_eq!(l.extra_names(28)[6..12], ["gyro_bias_constant_x_radps", "gyro_bias_constant_y_radps", "gyro_bias_constant_z_radps", "accel_bias_constant_x_mps2", "accel_bias_constant_y_mps2", "accel_bias_constant_z_mps2"]);
        let e = StateLayout::from_names(&["nav", "gyro_bias", "accel_bias_constant"]).unwrap_err().to_string();
        assert!(e.contains("filter.states") && e.contains("accel_bias"), "{e}");
        let imu = crate::ins::imu_model::model_from(Some("tactical-mems"), None, None).unwrap();
        let b = BlockModel::new(l, &imu, 0.0);
        let (mut p0, mut q) = (SVector::<f64, 28>::zeros(), SVector::<f64, 28>::repeat(7.0));
        b.p0(&mut p0);
        b.q(&mut q);
        for k in 0..3 {
            assert_eq!((p0[19 + k], q[19 + k]), (imu.gyro.bias.powi(2), 0.0));
            assert_eq!((p0[22 + k], q[22 + k]), (imu.accel.bias.powi(2), 0.0));
        }
        assert!(imu.gyro.bias > 0.0 && imu.accel.bias > 0.0);
    }

    /// The random-constant bias blocks' A columns against finite differences of the nonlinear
    /// navigation equations (crate::ins::rates): a bias the mechanization does not correct
    /// makes it see ω + ε_c (or f + ∇_c); the rate of φ (from Ċ_n^p = −[φ̇×]) and of δV is
    /// differenced. They must also equal the Markov bias's columns (crate::ins::error_model's
    /// ε columns, the `accel_bias` block's), since the sensor sees the sum of the two parts.
    #[test]
    fn bias_constant_columns_are_the_jacobian_of_the_navigation_equations() {
        use crate::earth::SphericalEarth;
        use crate::ins::error_model::{system_matrix, CorrelationTimes};
        use crate::ins::{dcm_from_euler, rates, specific_force_n, NavState};
        let earth = SphericalEarth::SEED;
        let l = StateLayout::from_names(&["nav", "gyro_bias", "accel_bias", "gyro_bias_constant", "accel_bias_constant"]).unwrap();
        let b = BlockModel::new(l, &ImuModel::PERFECT, 0.0);
        let (g, ac) = (l.gyro_bias_constant.unwrap(), l.accel_bias_constant.unwrap());
        for (psi, pitch, roll, w_b) in [(0.3, 0.02, -0.05, Vector3::new(1e-3, -2e-3, 0.05)), (2.5, -0.1, 0.2, Vector3::new(0.02, 0.01, -0.03))] {
            let c_bn = dcm_from_euler(psi, pitch, roll);
            let s = NavState { lat: 0.5, lon: 2.0, h: -30.0, vel: Vector3::new(1.0 * psi.sin(), 1.0 * psi.cos(), 0.1), c_bn };
            let f_n = specific_force_n(&earth, &s, &Vector3::new(0.05, -0.02, 0.01));
            let f_b = c_bn.transpose() * f_n;
            let mut a = SMatrix::<f64, 28, 28>::zeros();
            b.embed_bias_constant_a(&mut a, &c_bn);
            let rt = rates(&earth, &s, &f_b, &w_b);
            let err_rate = |f: &Vector3<f64>, w: &Vector3<f64>| -> [f64; 5] {
                let rc = rates(&earth, &s, f, w);
                let c_dot = rc.c_bn * s.c_bn.transpose() - rt.c_bn * s.c_bn.transpose();
                let anti = 0.5 * (c_dot - c_dot.transpose());
                [rc.vel.x - rt.vel.x, rc.vel.y - rt.vel.y, -anti[(2, 1)], -anti[(0, 2)], -anti[(1, 0)]]
            };
            let tau = CorrelationTimes { gyro: [600.0; 3], dvl_offset: 300.0, drift_angle: 300.0 };
            let a13 = system_matrix(&earth, &s, &f_n, &tau);
            let (dw, df) = (1e-7, 1e-5);
            for j in 0..3 {
                let e = Vector3::ith(j, 1.0);
                let (gp, gm) = (err_rate(&f_b, &(w_b + e * dw)), err_rate(&f_b, &(w_b - e * dw)));
                let (ap, am) = (err_rate(&(f_b + e * df), &w_b), err_rate(&(f_b - e * df), &w_b));
                for (r, row) in [idx::VE, idx::VN, idx::PHI_E, idx::PHI_N, idx::PHI_U].into_iter().enumerate() {
                    let (gd, ad) = ((gp[r] - gm[r]) / (2.0 * dw), (ap[r] - am[r]) / (2.0 * df));
                    assert!((a[(row, g + j)] - gd).abs() < 1e-7 * (1.0 + gd.abs()), "gyro constant A[{row},{}] {} vs {gd}", g + j, a[(row, g + j)]);
                    assert!((a[(row, ac + j)] - ad).abs() < 1e-7 * (1.0 + ad.abs()), "accel constant A[{row},{}] {} vs {ad}", ac + j, a[(row, ac + j)]);
                    assert_eq!(a[(row, g + j)], a13[(row, idx::EPS_X + j)], "gyro constant column = the Markov drift's");
                }
                assert_eq!((a[(idx::VE, ac + j)], a[(idx::VN, ac + j)]), (c_bn[(0, j)], c_bn[(1, j)]));
            }
            // Nothing else: the constants do not move (ε̇_c = ∇̇_c = 0), no other row sees them.
            for row in 0..28 {
                if ![idx::VE, idx::VN, idx::PHI_E, idx::PHI_N, idx::PHI_U].contains(&row) {
                    for j in 0..3 {
                        assert_eq!((a[(row, g + j)], a[(row, ac + j)]), (0.0, 0.0));
                    }
                }
            }
        }
    }

    /// H_δm against finite differences of the engine's own DVL measurement
    /// (crate::aiding::dvl::dvl_innovation, with the seed's errors and a lever arm): the truth
    /// has no misalignment, the engine believes m̂ (about 0), so δm = −m̂ and H_δm = −∂z/∂m̂.
    #[test]
    fn misalignment_h_is_the_jacobian_of_the_engine_dvl_measurement() {
        use crate::aiding::dvl::{dvl_head_velocity, dvl_innovation};
        use crate::earth::SphericalEarth;
        use crate::ins::corrections::Corrections;
        use crate::ins::{dcm_from_euler, NavState};
        let earth = SphericalEarth::SEED;
        let c_bn = dcm_from_euler(0.9, 0.08, -0.04);
        let nav = NavState { lat: 0.5, lon: 2.0, h: -30.0, vel: c_bn * Vector3::new(0.05, 1.8, -0.3), c_bn };
        let corr = Corrections { dvl_offset: 0.002, drift_angle: 1e-3, scale: 2e-3, ..Default::default() };
        let (w, lever) = (Vector3::new(0.01, -0.02, 0.03), Vector3::new(0.1, 1.2, -0.4));
        let v_d = Vector3::new(0.1, 1.7, -0.25);
        let h = misalignment_h(&c_bn, &dvl_head_velocity(&v_d, &corr));
        for j in 0..3 {
            let d = 1e-6;
            let mut cp = corr;
            let mut cm = corr;
            cp.dvl_misalignment[j] += d;
            cm.dvl_misalignment[j] -= d;
            let zp = dvl_innovation(&earth, &nav, &v_d, &cp, &w, &lever).0;
            let zm = dvl_innovation(&earth, &nav, &v_d, &cm, &w, &lever).0;
            let col = -(zp - zm) / (2.0 * d);
            for i in 0..2 {
                assert!((h[(i, j)] - col[i]).abs() < 1e-6, "H[{i},{j}] {} vs {}", h[(i, j)], col[i]);
            }
        }
    }

    /// H_δm against finite differences of the resolved velocity: rotate the head velocity by
    /// exp(−[δm×]) (a misalignment the engine has not corrected) and difference z = −C v.
    #[test]
    fn misalignment_h_is_the_jacobian_of_the_resolved_velocity() {
        let c = crate::ins::dcm_from_euler(0.7, 0.05, -0.1);
        for v in [Vector3::new(0.1, 2.0, 0.0), Vector3::new(-0.3, 1.5, 0.4), Vector3::new(0.0, 0.0, -0.5)] {
            let h = misalignment_h(&c, &v);
            for j in 0..3 {
                let d = 1e-6;
                let mut m = Vector3::zeros();
                m[j] = d;
                let z = |m: &Vector3<f64>| -(c * crate::ins::rot_exp(&(-m)) * v);
                let col = (z(&m) - z(&(-m))) / (2.0 * d);
                for i in 0..2 {
                    assert!((h[(i, j)] - col[i]).abs() < 1e-9, "H[{i},{j}] {} vs {}", h[(i, j)], col[i]);
                }
            }
        }
    }
}
