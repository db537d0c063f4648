//! Time limits of the Monte Carlo studies (`paper`, `simulate`): a run count whose CPU time is
//! out of reach is refused before it starts, with what it would need.
//!
//! The estimate is an upper bound, work × a conservative cost per unit of work:
//!
//!   CPU time ≈ runs × units per run × cost per unit,
//!
//! with the unit the study's inner step:
//!
//! - `paper`: a run-epoch of the linear 13-state Monte Carlo (crate::analysis::linear_mc).
//!   With a gain shared by all runs (conventional, Joseph, UD, square-root, no gate) a run only
//!   propagates its estimate and draws its noise: `paper --runs 1000` (1.5·10⁶ run-epochs)
//!   takes 0.43 s of user CPU (docs/performance.md), ≈ 0.3 µs a run-epoch; the bound is
//!   [`PAPER_SHARED_GAIN_S`] = 1 µs. An adaptive filter (Sage–Husa, VB) or a gate runs the whole
//!   filter in every run: predict + update 0.56–1.5 µs, VB's ten fixed-point iterations about
//!   ten updates; the bound is [`PAPER_FULL_FILTER_S`] = 20 µs.
//! - `simulate`: an IMU sample of the closed loop (truth, sensor errors, mechanization, the
//!   filter's share): 16.8 s of user CPU for the 17.3 M samples of a 24 h run at 200 Hz
//!   (docs/simulation.md), ≈ 1 µs a sample; the bound is [`SIMULATE_SAMPLE_S`] = 3 µs.
//!
//! The limit is `--max-cpu-time` (with its unit, default "24 h" of CPU, [`DEFAULT_MAX_CPU_S`]); the
//! runs a shard computes (`--shard I/N`: ⌈runs / N⌉) count, not the study's, so a study beyond
//! one machine's day is split over machines rather than refused.

use crate::error::{Error, Result};

/// Default CPU-time limit of one process's Monte Carlo, s (24 h).
pub const DEFAULT_MAX_CPU_S: f64 = 24.0 * 3600.0;

/// Upper bound of a `paper` run-epoch's CPU time with a gain shared by all runs, s.
pub const PAPER_SHARED_GAIN_S: f64 = 1e-6;

/// Upper bound of a `paper` run-epoch's CPU time when every run runs the whole filter
/// (adaptive filters, a gate), s.
pub const PAPER_FULL_FILTER_S: f64 = 20e-6;

/// Upper bound of a `simulate` IMU sample's CPU time, s.
pub const SIMULATE_SAMPLE_S: f64 = 3e-6;

/// The estimated CPU time, s, of `runs` runs of `units_per_run` units at `seconds_per_unit`.
pub fn cpu_seconds(runs: usize, units_per_run: f64, seconds_per_unit: f64) -> f64 {
    runs as f64 * units_per_run * seconds_per_unit
}

/// Refuse `runs` runs of `units_per_run` `unit`s (`unit` singular: `run-epoch`) at
/// `seconds_per_unit` each when they would need more than `max_cpu_s` seconds of CPU
/// ([`Error::Invalid`] for key `runs`; the message says the time needed, the limit and the most
/// runs that fit). A limit that is not a positive time is refused for key `max-cpu-time`.
pub fn check_cpu_time(runs: usize, units_per_run: f64, unit: &str, seconds_per_unit: f64, max_cpu_s: f64) -> Result<()> {
    if !(max_cpu_s.is_finite() && max_cpu_s > 0.0) {
        return Err(Error::invalid("max-cpu-time", format!("--max-cpu-time must be a positive time, got {max_cpu_s} s")));
    }
    let need = cpu_seconds(runs, units_per_run, seconds_per_unit);
    let limit = max_cpu_s;
    if need > limit {
        let fit = (limit / (units_per_run * seconds_per_unit)).floor();
        return Err(Error::invalid(
            "runs",
            format!(
                "--runs {runs}: {runs} runs × {units_per_run:.0} {unit}s × {:.1} µs (a conservative CPU cost a {unit}) would need about {:.1} h of CPU, above the --max-cpu-time limit of {:.1} h; at most {fit:.0} runs fit: raise --max-cpu-time (e.g. \"48 h\"), or split the runs over machines with --shard I/N",
                seconds_per_unit * 1e6,
                need / 3600.0,
                limit / 3600.0,
            ),
        ));
    }
    Ok(())
}

/// Runs one process computes of a study of `runs`: all of them, or ⌈runs / N⌉ for a shard
/// of N.
pub fn runs_computed(runs: usize, shard_count: Option<usize>) -> usize {
    match shard_count {
        Some(n) if n > 0 => runs.div_ceil(n),
        _ => runs,
    }
}

/// [`check_cpu_time`] of an `auvnav paper` study (module docs): `runs` runs of the parameter
/// set's epochs, at the shared-gain or the whole-filter cost. The memory limit is checked
/// first: it cannot be raised, so its message is the one that helps.
pub fn check_paper(o: &crate::report::api::PaperOptions, runs: usize, max_cpu_s: f64) -> Result<()> {
    use crate::filters::FilterKind;
    let epochs = crate::paper::seed::SeedModel::new(crate::paper::params::resolve(&o.params)?).epochs;
    crate::report::paper::check_runs_streaming(runs, epochs)?;
    let full = o.gate_probability.is_some() || matches!(o.filter, FilterKind::SageHusa | FilterKind::Vb);
    let cost = if full { PAPER_FULL_FILTER_S } else { PAPER_SHARED_GAIN_S };
    check_cpu_time(runs, epochs as f64, "run-epoch", cost, max_cpu_s)
}

/// [`check_cpu_time`] of an `auvnav simulate` study of scenario `sc` (module docs): `runs`
/// runs of its IMU samples, after the memory limit (as [`check_paper`]).
pub fn check_simulate(sc: &crate::sim::scenario::Scenario, runs: usize, max_cpu_s: f64) -> Result<()> {
    crate::analysis::cases::check_runs(runs, sc.epochs)?;
    check_cpu_time(runs, sc.samples() as f64, "IMU sample", SIMULATE_SAMPLE_S, max_cpu_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_limit_falls_where_the_product_crosses_it() {
        // 1 h at 1 s a unit = 3600 units: 36 runs of 100 fit, 37 do not.
        assert!(check_cpu_time(36, 100.0, "unit", 1.0, 3600.0).is_ok());
        let e = check_cpu_time(37, 100.0, "unit", 1.0, 3600.0).unwrap_err();
        let m = e.to_string();
        assert!(matches!(&e, Error::Invalid { key, .. } if key == "runs"), "{e:?}");
        assert!(m.contains("about 1.0 h of CPU") && m.contains("limit of 1.0 h") && m.contains("at most 36 runs fit"), "{m}");
        assert!(check_cpu_time(1, 1.0, "unit", 1.0, 0.0).unwrap_err().to_string().contains("--max-cpu-time"));
        assert!(check_cpu_time(1, 1.0, "unit", 1.0, f64::NAN).is_err());
        assert_eq!((runs_computed(10, Some(3)), runs_computed(10, None)), (4, 10));
    }

    #[test]
    fn paper_and_simulate_use_their_epochs_samples_and_costs() {
        // The boundary in closed form: ⌊limit / (epochs × cost)⌋ runs fit, one more does not;
        // a gate (every run filters in full) moves it by the ratio of the two costs.
        let o = crate::report::api::PaperOptions::default();
        let epochs = crate::paper::seed::SeedModel::new(crate::paper::params::resolve(&o.params).unwrap()).epochs as f64;
        let fit = |cost: f64| (DEFAULT_MAX_CPU_S / (epochs * cost)).floor() as usize;
        let shared = fit(PAPER_SHARED_GAIN_S);
        assert!(check_paper(&o, shared, DEFAULT_MAX_CPU_S).is_ok());
        assert!(check_paper(&o, shared + 1, DEFAULT_MAX_CPU_S).unwrap_err().to_string().contains(&format!("at most {shared} runs fit")));
        let gated = crate::report::api::PaperOptions { gate_probability: Some(0.999), ..o.clone() };
        let full = fit(PAPER_FULL_FILTER_S);
        assert!(full < shared && check_paper(&gated, full, DEFAULT_MAX_CPU_S).is_ok());
        assert!(check_paper(&gated, full + 1, DEFAULT_MAX_CPU_S).is_err());
        // Raising the limit takes effect.
        assert!(check_paper(&gated, full + 1, 2.0 * DEFAULT_MAX_CPU_S).is_ok());
    }
}
