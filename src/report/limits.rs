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
//! - `compare`: every filter's Monte Carlo on the same case, each at its own unit and cost:
//!   the seed cases (two with `--case seed`) run the six filters and `kf-true` over the seed's
//!   epochs, the adaptive ones (Sage–Husa, VB) at [`PAPER_FULL_FILTER_S`] and the others at
//!   [`PAPER_SHARED_GAIN_S`] (compare runs no gate, so they share their gain as in `paper`);
//!   `--case huang2018` runs its three reference filters and the six over its
//!   [`crate::analysis::huang2018::STEPS`] steps, bounded at [`PAPER_FULL_FILTER_S`] (a 4-state
//!   filter, far cheaper than the 13-state one the bound is for); `--scenario` runs the six
//!   filters' closed loops at [`SIMULATE_SAMPLE_S`] an IMU sample. The refusal names the
//!   units summed over the filters and their mean cost ([`check_compare`]).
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

/// The CPU work of one run of an `auvnav compare` study (module docs): (units summed over
/// every filter's Monte Carlo, their CPU cost summed, s; the unit's name).
pub fn compare_work(o: &crate::report::api::CompareOptions) -> Result<(f64, f64, &'static str)> {
    use crate::filters::FilterKind;
    use crate::report::compare::CompareCase;
    let adaptive = |k: FilterKind| matches!(k, FilterKind::SageHusa | FilterKind::Vb);
    if let Some(path) = &o.scenario {
        let samples = crate::sim::scenario::Scenario::from_file(path)?.samples() as f64;
        let n = FilterKind::ALL.len() as f64;
        return Ok((n * samples, n * samples * SIMULATE_SAMPLE_S, "filter IMU sample"));
    }
    if o.case == CompareCase::Huang2018 {
        // Three reference filters (nominal, true, true varying noise), then every kind.
        let n = (3 + FilterKind::ALL.len()) as f64;
        let steps = crate::analysis::huang2018::STEPS as f64;
        return Ok((n * steps, n * steps * PAPER_FULL_FILTER_S, "filter run-epoch"));
    }
    let epochs = crate::paper::seed::SeedModel::new(crate::paper::params::resolve(&o.params)?).epochs as f64;
    let cases = if o.case == CompareCase::Seed { 2.0 } else { 1.0 };
    // Every kind, then `kf-true` (the Joseph filter: a shared gain).
    let per_case: f64 = FilterKind::ALL.iter().map(|&k| if adaptive(k) { PAPER_FULL_FILTER_S } else { PAPER_SHARED_GAIN_S }).sum::<f64>() + PAPER_SHARED_GAIN_S;
    let filters = (FilterKind::ALL.len() + 1) as f64;
    Ok((cases * filters * epochs, cases * epochs * per_case, "filter run-epoch"))
}

/// [`check_cpu_time`] of an `auvnav compare` study (module docs): `runs` runs of every
/// filter's Monte Carlo ([`compare_work`]), at their mean cost a unit, after the memory
/// limit of the study's `o.runs` (as [`check_paper`]; the comparison checks it again).
pub fn check_compare(o: &crate::report::api::CompareOptions, runs: usize, max_cpu_s: f64) -> Result<()> {
    let epochs = match &o.scenario {
        Some(p) => crate::sim::scenario::Scenario::from_file(p)?.epochs,
        None => 1500,
    };
    crate::analysis::cases::check_runs(o.runs, epochs)?;
    let (units, cost, unit) = compare_work(o)?;
    check_cpu_time(runs, units, unit, cost / units, max_cpu_s)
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

    #[test]
    fn compare_sums_its_filters_work() {
        use crate::filters::FilterKind;
        use crate::report::api::{CompareCase, CompareOptions};
        // Oracle: the sum written out by hand. Seed case: 2 noise cases × (4 shared-gain
        // kinds + kf-true at 1 µs, Sage–Husa and VB at 20 µs) × the seed's epochs.
        let o = CompareOptions::default();
        assert_eq!(o.case, CompareCase::Seed);
        let epochs = crate::paper::seed::SeedModel::new(crate::paper::params::resolve(&o.params).unwrap()).epochs as f64;
        let (units, cost, _) = compare_work(&o).unwrap();
        assert_eq!(FilterKind::ALL.len(), 6);
        assert_eq!(units, 2.0 * 7.0 * epochs);
        assert!((cost - 2.0 * epochs * (5.0 * 1e-6 + 2.0 * 20e-6)).abs() < 1e-12 * cost);
        // The boundary: ⌊limit / cost a run⌋ runs fit, one more is refused naming `runs`.
        let fit = (DEFAULT_MAX_CPU_S / cost).floor() as usize;
        assert!(check_compare(&o, fit, DEFAULT_MAX_CPU_S).is_ok());
        let e = check_compare(&o, fit + 1, DEFAULT_MAX_CPU_S).unwrap_err();
        assert!(matches!(&e, Error::Invalid { key, .. } if key == "runs"), "{e:?}");
        assert!(e.to_string().contains(&format!("at most {fit} runs fit")), "{e}");
        // One noise case is half the work; Huang's 9 filters × 1000 steps at 20 µs.
        let one = CompareOptions { case: CompareCase::Matched, ..o.clone() };
        assert_eq!(compare_work(&one).unwrap().0, units / 2.0);
        let h = CompareOptions { case: CompareCase::Huang2018, ..o.clone() };
        let (hu, hc, _) = compare_work(&h).unwrap();
        assert_eq!(hu, 9.0 * 1000.0);
        assert!((hc - 9.0 * 1000.0 * 20e-6).abs() < 1e-12);
        // A scenario: 6 closed loops of its IMU samples at 3 µs.
        let sc = std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/seed-straight.toml"));
        {
            let samples = crate::sim::scenario::Scenario::from_file(&sc).unwrap().samples() as f64;
            let s = CompareOptions { scenario: Some(sc), ..o.clone() };
            let (su, scost, unit) = compare_work(&s).unwrap();
            assert_eq!((su, unit), (6.0 * samples, "filter IMU sample"));
            assert!((scost - su * 3e-6).abs() < 1e-9 * scost);
        }
        // Raising the limit takes effect.
        assert!(check_compare(&o, fit + 1, 2.0 * DEFAULT_MAX_CPU_S).is_ok());
    }
}
