//! Consistency monitor: a windowed χ² test of the normalised innovation squared (NIS).
//!
//! For a consistent filter the innovations are white with covariance S_k, so
//! NIS_k = ν_kᵀ S_k⁻¹ ν_k ~ χ²_M independently over k (Bar-Shalom, Li, Kirubarajan 2001,
//! §5.4). The monitor cuts a run's NIS sequence into consecutive non-overlapping windows of W
//! epochs (the last one may be shorter, with its own degrees of freedom) and tests each sum
//! Σ NIS ~ χ²_{W·M} against its quantiles.
//!
//! False-alarm probability: `false_alarm` (default 1 %) is the probability that a consistent
//! filter raises at least one alarm anywhere in the run, not per window — with 150 windows at
//! 1 % each, 78 % of consistent runs would alarm somewhere. The windows are independent under
//! the null hypothesis, so the per-window level is Šidák's α_w = 1 − (1 − α)^{1/n_w}, exact.
//! `two-sided` puts α_w/2 in each tail (catches both too-optimistic and too-pessimistic noise
//! models); `upper` puts α_w in the upper tail (only an optimistic filter — the dangerous
//! case — alarms).
//!
//! A window containing a non-finite NIS (an update that failed) counts as an alarm.
//!
//! Over many Monte Carlo runs the summary reports `consistency_alarm` = the test fired in more
//! than half of the runs, and `first_alarm_s` = the median over the alarmed runs of the time
//! at which the first alarming window ends (None when no run alarmed). The earliest first
//! alarm over runs is reported too.

use statrs::distribution::{ChiSquared, ContinuousCDF};

/// Which tails of the χ² distribution alarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Tail {
    /// Alarm only when the windowed NIS sum is too large (the filter is overconfident).
    Upper,
    /// Alarm when the sum is too large or too small (overconfident or too pessimistic).
    TwoSided,
}

impl Tail {
    /// The name in outputs and on the command line (`upper`, `two-sided`).
    pub fn name(self) -> &'static str {
        match self {
            Tail::Upper => "upper",
            Tail::TwoSided => "two-sided",
        }
    }
}

/// Monitor settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MonitorConfig {
    /// Window length W in epochs.
    pub window: usize,
    /// Probability that a consistent filter alarms anywhere in a run.
    pub false_alarm: f64,
    /// Which tails alarm.
    pub tail: Tail,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        MonitorConfig { window: 30, false_alarm: 0.01, tail: Tail::TwoSided }
    }
}

impl MonitorConfig {
    /// Check the window length and the false-alarm probability.
    pub fn validate(&self) -> Result<(), String> {
        if self.window == 0 {
            return Err("monitor window must be at least 1 epoch".into());
        }
        if !(self.false_alarm > 0.0 && self.false_alarm < 1.0) {
            return Err(format!("monitor false-alarm probability must lie in (0, 1), got {}", self.false_alarm));
        }
        Ok(())
    }
}

/// χ² quantile: the x with P(χ²_dof ≤ x) = p.
pub fn chi2_quantile(dof: f64, p: f64) -> f64 {
    ChiSquared::new(dof).expect("positive degrees of freedom").inverse_cdf(p)
}

/// The acceptance interval of one window sum with `dof` degrees of freedom at per-window
/// level `alpha_w`.
pub fn window_bounds(dof: f64, alpha_w: f64, tail: Tail) -> (f64, f64) {
    match tail {
        Tail::Upper => (0.0, chi2_quantile(dof, 1.0 - alpha_w)),
        Tail::TwoSided => (chi2_quantile(dof, 0.5 * alpha_w), chi2_quantile(dof, 1.0 - 0.5 * alpha_w)),
    }
}

/// Šidák's per-window level α_w = 1 − (1 − α)^{1/n_w} for runs of `epochs` epochs cut into
/// n_w = ⌈epochs / W⌉ windows.
fn alpha_window(config: MonitorConfig, epochs: usize) -> f64 {
    let n_w = epochs.div_ceil(config.window.max(1)).max(1);
    // Šidák: 1 − (1 − α_w)^{n_w} = α.
    -((-config.false_alarm).ln_1p() / n_w as f64).exp_m1()
}

/// [`Monitor::first_alarm`] from a run's window sums instead of its NIS sequence: the index
/// of the first alarming window of a run of `epochs` epochs of `m` components whose
/// consecutive windows (of `config.window` epochs, the last one possibly shorter) sum to
/// `sums`, summed as `[f64]::iter().sum()` sums each window. The bounds are computed as
/// [`Monitor::new`] computes them (two χ² quantile pairs instead of one per window), so the
/// verdict is the same bit for bit; what a run keeps is one number per window, not per epoch.
pub fn first_alarm_of_sums(config: MonitorConfig, m: usize, epochs: usize, sums: &[f64]) -> Option<usize> {
    let w = config.window.max(1);
    let alpha = alpha_window(config, epochs);
    let mut full: Option<(f64, f64)> = None;
    for (i, &sum) in sums.iter().enumerate().take(epochs.div_ceil(w)) {
        let len = w.min(epochs - i * w);
        let (lo, hi) = if len == w {
            *full.get_or_insert_with(|| window_bounds((len * m) as f64, alpha, config.tail))
        } else {
            window_bounds((len * m) as f64, alpha, config.tail)
        };
        if !sum.is_finite() || sum < lo || sum > hi {
            return Some(i);
        }
    }
    None
}

/// The monitor prepared for runs of a given length.
#[derive(Debug, Clone)]
pub struct Monitor {
    /// The settings.
    pub config: MonitorConfig,
    /// Measurement components per epoch (χ² dof of one NIS).
    pub m: usize,
    /// Epochs per run.
    pub epochs: usize,
    /// Per-window level α_w.
    pub alpha_window: f64,
    /// (first epoch, epochs, lower, upper) of each window.
    pub windows: Vec<(usize, usize, f64, f64)>,
}

impl Monitor {
    /// The windows and their χ² bounds for runs of `epochs` epochs of `m` components each.
    pub fn new(config: MonitorConfig, m: usize, epochs: usize) -> Monitor {
        let w = config.window.max(1);
        let alpha_window = alpha_window(config, epochs);
        let windows = (0..epochs.div_ceil(w))
            .map(|i| {
                let len = w.min(epochs - i * w);
                let (lo, hi) = window_bounds((len * m) as f64, alpha_window, config.tail);
                (i * w, len, lo, hi)
            })
            .collect();
        Monitor { config, m, epochs, alpha_window, windows }
    }

    /// Index of the first epoch-window that alarms, with its last epoch index.
    pub fn first_alarm(&self, nis: &[f64]) -> Option<usize> {
        for &(start, len, lo, hi) in &self.windows {
            if start + len > nis.len() {
                break;
            }
            let sum: f64 = nis[start..start + len].iter().sum();
            if !sum.is_finite() || sum < lo || sum > hi {
                return Some(start + len - 1);
            }
        }
        None
    }

    /// Number of windows that alarm.
    pub fn alarms(&self, nis: &[f64]) -> usize {
        self.windows
            .iter()
            .filter(|&&(start, len, lo, hi)| {
                start + len <= nis.len() && {
                    let s: f64 = nis[start..start + len].iter().sum();
                    !s.is_finite() || s < lo || s > hi
                }
            })
            .count()
    }

    /// Summary over runs; `times[k]` is the time of epoch k.
    pub fn summarise(&self, runs: &[Vec<f64>], times: &[f64]) -> MonitorSummary {
        let outcomes: Vec<RunOutcome> = runs.iter().map(|r| self.outcome(r)).collect();
        self.summarise_outcomes(&outcomes, times)
    }

    /// What the summary needs of one run: its first alarming epoch and its number of
    /// alarming windows. A Monte Carlo keeps these instead of the run's NIS sequence.
    pub fn outcome(&self, nis: &[f64]) -> RunOutcome {
        RunOutcome { first_alarm: self.first_alarm(nis), alarms: self.alarms(nis) }
    }

    /// [`Monitor::summarise`] from each run's [`RunOutcome`], in run order.
    pub fn summarise_outcomes(&self, runs: &[RunOutcome], times: &[f64]) -> MonitorSummary {
        let mut firsts: Vec<f64> = runs.iter().filter_map(|r| r.first_alarm).map(|k| times[k]).collect();
        firsts.sort_by(|a, b| a.total_cmp(b));
        let alarmed = firsts.len();
        let median = if firsts.is_empty() {
            None
        } else if alarmed % 2 == 1 {
            Some(firsts[alarmed / 2])
        } else {
            Some(0.5 * (firsts[alarmed / 2 - 1] + firsts[alarmed / 2]))
        };
        let windows_alarmed: usize = runs.iter().map(|r| r.alarms).sum();
        MonitorSummary {
            consistency_alarm: 2 * alarmed > runs.len(),
            alarmed_runs: alarmed,
            runs: runs.len(),
            first_alarm_s: median,
            earliest_alarm_s: firsts.first().copied(),
            alarmed_window_fraction: windows_alarmed as f64 / (runs.len() * self.windows.len()).max(1) as f64,
        }
    }
}

/// One run's result of the monitor ([`Monitor::outcome`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunOutcome {
    /// Last epoch index of the first alarming window, if any.
    pub first_alarm: Option<usize>,
    /// Windows that alarmed.
    pub alarms: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
/// The monitor's verdict over many runs.
pub struct MonitorSummary {
    /// The test fired in more than half of the runs.
    pub consistency_alarm: bool,
    /// Runs in which some window alarmed.
    pub alarmed_runs: usize,
    /// Runs monitored.
    pub runs: usize,
    /// Median over alarmed runs of the first alarm time (end of the first alarming window), s.
    pub first_alarm_s: Option<f64>,
    /// Earliest first alarm over runs, s.
    pub earliest_alarm_s: Option<f64>,
    /// Fraction of all (run, window) pairs that alarmed.
    pub alarmed_window_fraction: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{ChiSquared as Chi2Dist, Distribution};

    /// Tabulated quantiles (Abramowitz & Stegun Table 26.8; NIST/SEMATECH handbook 1.3.6.7.4).
    #[test]
    fn chi2_quantiles_match_tables() {
        for (dof, p, x) in [
            (2.0, 0.95, 5.991),
            (10.0, 0.99, 23.209),
            (10.0, 0.01, 2.558),
            (60.0, 0.995, 91.952),
            (60.0, 0.005, 35.534),
            (100.0, 0.975, 129.561),
        ] {
            let q = chi2_quantile(dof, p);
            assert!((q - x).abs() < 1.5e-3, "χ²({dof}) at {p}: {q} vs {x}");
        }
    }

    /// Under the null hypothesis the run-level false-alarm rate is the requested α (Monte
    /// Carlo with 4000 runs: binomial sd of the count ≈ √(4000·0.01) ≈ 6.3).
    #[test]
    fn false_alarm_rate_is_per_run() {
        let mon = Monitor::new(MonitorConfig { window: 10, false_alarm: 0.01, tail: Tail::TwoSided }, 2, 1500);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let d = Chi2Dist::new(2.0).unwrap();
        let runs: Vec<Vec<f64>> = (0..4000).map(|_| (0..1500).map(|_| d.sample(&mut rng)).collect()).collect();
        let s = mon.summarise(&runs, &(0..1500).map(|k| k as f64).collect::<Vec<_>>());
        assert!((s.alarmed_runs as f64 - 40.0).abs() < 4.0 * 6.3, "{}", s.alarmed_runs);
        assert!(!s.consistency_alarm);
        // An NIS twice too large (noise σ 41 % too small) fires almost surely: the window sum
        // has mean 40 and sd 12.6 against an upper bound of χ²₂₀ at 1 − 3.3e-5, about 50.
        let big: Vec<Vec<f64>> = runs.iter().take(100).map(|r| r.iter().map(|v| 2.0 * v).collect()).collect();
        let s = mon.summarise(&big, &(0..1500).map(|k| k as f64).collect::<Vec<_>>());
        assert!(s.consistency_alarm && s.alarmed_runs > 90);
        assert!(s.first_alarm_s.unwrap() >= 9.0);
    }

    /// The window-sum verdict equals the one over the whole sequence (oracle:
    /// [`Monitor::first_alarm`] on the NIS values), for runs of every length around the
    /// window's multiples, consistent and not, both tails.
    #[test]
    fn first_alarm_from_window_sums_equals_the_sequences() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let d = Chi2Dist::new(2.0).unwrap();
        let mut alarms = 0;
        for tail in [Tail::Upper, Tail::TwoSided] {
            let cfg = MonitorConfig { window: 7, false_alarm: 0.2, tail };
            for n in [0usize, 1, 6, 7, 8, 13, 14, 15, 50, 71] {
                for scale in [0.3, 1.0, 1.6] {
                    let nis: Vec<f64> = (0..n).map(|_| scale * d.sample(&mut rng)).collect();
                    let want = Monitor::new(cfg, 2, n).first_alarm(&nis);
                    let sums: Vec<f64> = nis.chunks(7).map(|c| c.iter().sum()).collect();
                    let got = first_alarm_of_sums(cfg, 2, n, &sums).map(|i| (i * 7 + 6).min(n - 1));
                    assert_eq!(got, want, "{tail:?} n = {n} scale {scale}");
                    alarms += want.is_some() as usize;
                }
            }
        }
        assert!(alarms > 10, "the cases must include alarms: {alarms}");
    }

    #[test]
    fn short_last_window_and_failed_updates() {
        let mon = Monitor::new(MonitorConfig { window: 4, false_alarm: 0.05, tail: Tail::Upper }, 1, 10);
        assert_eq!(mon.windows.len(), 3);
        assert_eq!(mon.windows[2].1, 2);
        let mut nis = vec![1.0; 10];
        assert_eq!(mon.first_alarm(&nis), None);
        nis[9] = f64::NAN;
        assert_eq!(mon.first_alarm(&nis), Some(9));
    }
}
