//! The experiments' settings shared by `paper`, `compare`, `identify` and `simulate`: which
//! case and noise, the checkpoints, the adaptive filters' tuning and the consistency monitor's
//! options as a user gives them (validated here), the memory bound of a Monte Carlo, and the
//! monitor's verdict over a closed-loop Monte Carlo.
//!
//! The ill-conditioned case (docs/filters-numerics.md) is the seed's model with an almost
//! unknown initial velocity, σ_v = 100 m/s, observed by the seed's DVL (σ = 0.005 m/s): the
//! ratio of the variances, 10⁴ / 2.5·10⁻⁵ = 4·10⁸, exceeds 1/ε of f32 (1.7·10⁷), so the first
//! update cancels all but the last bits of P⁻_vv in single precision.

use crate::analysis::consistency::{MonitorConfig, Tail};
use crate::error::{Error, Result};
use crate::filters::{SageHusaTuning, Tuning, VbTuning};
use crate::paper::params::ParamSet;
use crate::sim::closed_loop::McResult;
use serde::Deserialize;

/// Which scenario `auvnav paper` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Case {
    /// The seed's simulation as published.
    Seed,
    /// The seed's model with an almost unknown initial velocity (σ = 100 m/s) observed by the
    /// seed's precise DVL (σ = 0.005 m/s): docs/filters-numerics.md.
    IllConditioned,
}

/// The truth's noise against the filter's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum NoiseCase {
    /// The filter's noise model is the truth's (seed Fig. 2).
    Matched,
    /// The truth's system noise is larger than modelled (seed Fig. 3).
    Mismatched,
}

impl NoiseCase {
    /// The name in outputs.
    pub fn name(self) -> &'static str {
        match self {
            NoiseCase::Matched => "matched",
            NoiseCase::Mismatched => "mismatched",
        }
    }
}

/// The filters' arithmetic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Precision {
    /// Double precision.
    F64,
    /// Single precision.
    F32,
}

impl Precision {
    /// The name in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        }
    }
}

/// Initial velocity-error σ of the ill-conditioned case, m/s.
pub const ILL_CONDITIONED_VELOCITY_SIGMA: f64 = 100.0;

/// The ill-conditioned variant of a parameter set: only the initial velocity σ changes.
pub fn ill_conditioned(mut p: ParamSet) -> ParamSet {
    p.initial.velocity = crate::math::units::Qty::new(ILL_CONDITIONED_VELOCITY_SIGMA);
    p.description = format!("{} — ill-conditioned: initial velocity σ {ILL_CONDITIONED_VELOCITY_SIGMA} m/s", p.description);
    p
}

/// The parameter set whose nominal noise is the mis-modelled truth's: gyro drift, DVL offset
/// and drift angle σ times `factor` (the optimal filter of the mis-modelled case is the one
/// given these).
pub(crate) fn truth_params(mut p: ParamSet, factor: f64) -> ParamSet {
    p.gyro.drift_sigma = crate::math::units::Qty::new(factor * p.gyro.drift_sigma.si);
    p.dvl.offset_sigma = crate::math::units::Qty::new(factor * p.dvl.offset_sigma.si);
    p.dvl.drift_angle_sigma = crate::math::units::Qty::new(factor * p.dvl.drift_angle_sigma.si);
    p
}

/// The name of a parameter set in outputs: a file's stem, or the built-in name.
pub(crate) fn params_name(spec: &str) -> String {
    if spec.ends_with(".toml") {
        std::path::Path::new(spec).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
    } else {
        spec.to_string()
    }
}

/// Refuse a mismatch factor that is not a positive number.
pub(crate) fn check_mismatch(factor: f64) -> Result<()> {
    if !(factor.is_finite() && factor > 0.0) {
        return Err(Error::invalid("mismatch_factor", format!("--mismatch-factor must be a positive number, got {factor}")));
    }
    Ok(())
}

/// Refuse zero runs.
pub(crate) fn check_runs_positive(runs: usize) -> Result<()> {
    if runs == 0 {
        return Err(Error::invalid("runs", "--runs must be at least 1"));
    }
    Ok(())
}

/// The checkpoint times of the seed's summaries, s.
pub const CHECKPOINTS: [f64; 5] = [3000.0, 6000.0, 9000.0, 12000.0, 15000.0];

/// Memory a Monte Carlo may use for what it keeps per run, bytes (8 GiB of this machine's 24).
pub const MC_MEMORY_LIMIT: f64 = 8.0 * 1024.0 * 1024.0 * 1024.0;

/// Refuse a number of runs whose per-run records cannot fit: a Monte Carlo keeps each run's
/// NIS at every filter epoch (for the consistency monitor; 16 bytes an epoch with its time)
/// and a few values per run. The message says what the request needs and the largest that
/// fits.
pub fn check_runs(runs: usize, epochs: usize) -> Result<()> {
    let per_run = 16.0 * epochs as f64 + 64.0;
    let need = runs as f64 * per_run;
    if need > MC_MEMORY_LIMIT {
        let max = (MC_MEMORY_LIMIT / per_run).floor();
        return Err(Error::invalid(
            "runs",
            format!(
                "--runs {runs}: the Monte Carlo keeps each run's NIS at its {epochs} filter epochs, {:.3} GB in all, above the {:.0} GiB limit; at most {max:.0} runs fit",
                need / 1e9,
                MC_MEMORY_LIMIT / (1024.0 * 1024.0 * 1024.0)
            ),
        ));
    }
    Ok(())
}

/// Tuning of the adaptive filters as a user gives it (the others ignore it).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TuningOptions {
    /// Sage–Husa fading factor b (memory ≈ 1/(1 − b) filter steps).
    pub sh_fading: f64,
    /// Sage–Husa floor of each adapted Q_ii, as a multiple of the nominal Q_ii.
    pub sh_floor: f64,
    /// Sage–Husa ceiling of each adapted Q_ii, as a multiple of the nominal Q_ii.
    pub sh_ceiling: f64,
    /// Sage–Husa: the state indices that may be adapted (None: every state with a driving
    /// noise).
    pub sh_states: Option<Vec<usize>>,
    /// VB tuning parameter τ.
    pub vb_tau: f64,
    /// VB forgetting factor ρ.
    pub vb_rho: f64,
    /// VB fixed-point iterations N.
    pub vb_iterations: usize,
}

impl Default for TuningOptions {
    fn default() -> Self {
        let (s, v) = (SageHusaTuning::default(), VbTuning::default());
        TuningOptions {
            sh_fading: s.fading,
            sh_floor: s.floor,
            sh_ceiling: s.ceiling,
            sh_states: None,
            vb_tau: v.tau,
            vb_rho: v.rho,
            vb_iterations: v.iterations,
        }
    }
}

impl TuningOptions {
    /// The adaptive filters' tuning, validated.
    pub fn tuning(&self) -> Result<Tuning> {
        let states = match &self.sh_states {
            None => u64::MAX,
            Some(v) => {
                let mut m = 0u64;
                for &i in v {
                    if i >= 64 {
                        return Err(Error::invalid("sh_states", format!("--sh-states: state index {i} out of range (0–63)")));
                    }
                    m |= 1 << i;
                }
                m
            }
        };
        let t = Tuning {
            sage_husa: SageHusaTuning { fading: self.sh_fading, floor: self.sh_floor, ceiling: self.sh_ceiling, states },
            vb: VbTuning { tau: self.vb_tau, rho: self.vb_rho, iterations: self.vb_iterations },
        };
        t.validate().map_err(|e| Error::invalid("tuning", e))?;
        Ok(t)
    }
}

/// The NIS consistency monitor's options as a user gives them.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MonitorOptions {
    /// Window, in filter epochs (the NIS sum over it is tested against χ²).
    pub window: usize,
    /// Probability that a consistent filter alarms anywhere in one run.
    pub false_alarm: f64,
    /// Which χ² tails alarm (`"upper"`, `"two-sided"`).
    #[serde(deserialize_with = "de::tail")]
    pub tail: Tail,
}

impl Default for MonitorOptions {
    fn default() -> Self {
        let c = MonitorConfig::default();
        MonitorOptions { window: c.window, false_alarm: c.false_alarm, tail: c.tail }
    }
}

impl MonitorOptions {
    /// The monitor's configuration, validated.
    pub fn config(&self) -> Result<MonitorConfig> {
        let c = MonitorConfig { window: self.window, false_alarm: self.false_alarm, tail: self.tail };
        c.validate().map_err(|e| Error::invalid("monitor", e))?;
        Ok(c)
    }
}

/// The consistency monitor's verdict over a Monte Carlo of the closed loop.
pub struct MonitorOutcome {
    /// Whether the monitor alarmed in most runs.
    pub alarm: bool,
    /// Runs in which the monitor alarmed.
    pub alarmed_runs: usize,
    /// Median over alarmed runs of the first alarm time, s.
    pub first_alarm_s: Option<f64>,
    /// The earliest first alarm over the alarmed runs, s.
    pub earliest_alarm_s: Option<f64>,
}

/// The consistency monitor over each run's sequence of DVL-update NIS values (windows of
/// `window` updates), from the Monte Carlo's tally (computed with [`window_test`] of the same
/// configuration; [`crate::sim::closed_loop::NisTally`]).
pub fn monitor_of(mc: &McResult) -> MonitorOutcome {
    let m = &mc.monitor;
    let n = m.alarmed_runs();
    MonitorOutcome { alarm: 2 * n > m.runs, alarmed_runs: n as usize, first_alarm_s: m.median_first_alarm_s(), earliest_alarm_s: m.earliest_alarm_s() }
}

/// The monitor's test of one closed-loop run from its window sums, for
/// [`crate::sim::closed_loop::WindowTest`] (2 components per DVL update).
pub fn window_test(cfg: MonitorConfig) -> impl Fn(usize, &[f64]) -> Option<usize> + Sync {
    move |n, sums| crate::analysis::consistency::first_alarm_of_sums(cfg, 2, n, sums)
}

/// Deserialisers of the library's enumerations by their command-line names.
pub(crate) mod de {
    use serde::{Deserialize, Deserializer};

    pub use crate::nav::dr_options::de_filter_kind as filter_kind;

    /// A [`crate::math::discretize::Discretisation`] by name (`"seed"`, `"van-loan"`).
    pub fn discretisation<'de, D: Deserializer<'de>>(d: D) -> Result<crate::math::discretize::Discretisation, D::Error> {
        use crate::math::discretize::Discretisation;
        match String::deserialize(d)?.as_str() {
            "seed" => Ok(Discretisation::Seed),
            "van-loan" => Ok(Discretisation::VanLoan),
            other => Err(serde::de::Error::custom(format!("unknown discretisation `{other}`; known: seed, van-loan"))),
        }
    }

    /// A [`crate::analysis::consistency::Tail`] by name (`"upper"`, `"two-sided"`).
    pub fn tail<'de, D: Deserializer<'de>>(d: D) -> Result<crate::analysis::consistency::Tail, D::Error> {
        use crate::analysis::consistency::Tail;
        match String::deserialize(d)?.as_str() {
            "upper" => Ok(Tail::Upper),
            "two-sided" => Ok(Tail::TwoSided),
            other => Err(serde::de::Error::custom(format!("unknown monitor tail `{other}`; known: upper, two-sided"))),
        }
    }
}

