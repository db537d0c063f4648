//! The streaming simulation (issue 10, "Streaming"; docs/simulation.md, "Memory and length").
//!
//! Oracles: the stored truth (crate::sim::trajectory::generate) against the generated-as-consumed
//! one, bit for bit (a second method: the same arithmetic, one kept, one not); the undecimated
//! run against the decimated one (`[output] interval`), bit for bit at every output epoch;
//! and the peak resident memory of `auvnav simulate` (the child's `ru_maxrss` from wait4, the
//! kernel's own count) at two mission lengths six times apart, which must not grow with the
//! length (the stored truth alone grew it by 48 bytes an IMU sample: ≈ 50 MB here).

mod hostile_common;

use auvnav::filters::FilterKind;
use auvnav::sim::closed_loop::{self, RunOptions};
use auvnav::sim::scenario::Scenario;
use std::path::Path;

fn scenario_text(path: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap()
}

/// A scenario at a lower IMU rate, cut to `epochs` DVL epochs (the statistics compared do not
/// depend on either).
fn short(text: &str, hz: f64, epochs: usize) -> Scenario {
    let mut sc = Scenario::from_str(text, "short").unwrap().with_imu_rate(hz).unwrap();
    sc.epochs = epochs;
    sc
}

/// Every epoch, row and update NIS of a run, exactly (Debug prints f64 round-trip exact).
fn fingerprint(r: &closed_loop::RunResult) -> String {
    format!("{:?}\n{:?}\n{:?}\n{:?}\n{}", r.epochs, r.rows, r.update_nis, r.counts, r.truth_distance.to_bits())
}

#[test]
fn streamed_truth_gives_the_stored_truths_runs_bit_for_bit() {
    // Turns, banking and depth changes (dive-transit-survey), a lever arm and turns (lawnmower),
    // dropouts and outages (dvl-outage); the oracle linearisation reads the truth ahead.
    for path in ["scenarios/dive-transit-survey.toml", "scenarios/lawnmower.toml", "scenarios/dvl-outage.toml"] {
        let sc = short(&scenario_text(path), 20.0, 900);
        let stored = closed_loop::truth(&sc);
        let streamed = closed_loop::truth_stream(&sc);
        for opt in [
            RunOptions { keep_rows: true, ..Default::default() },
            RunOptions { keep_rows: true, oracle_linearization: true, ..Default::default() },
        ] {
            let a = closed_loop::run_once(&sc, &stored, FilterKind::Conventional, 3, 1, &opt).unwrap();
            let b = closed_loop::run_once(&sc, &streamed, FilterKind::Conventional, 3, 1, &opt).unwrap();
            assert_eq!(a.epochs.len(), 900);
            assert_eq!(fingerprint(&a), fingerprint(&b), "{path}, oracle {}", opt.oracle_linearization);
        }
        // The distance the run reports is the stored truth's.
        assert_eq!(stored.distance().to_bits(), closed_loop::run_once(&sc, &streamed, FilterKind::Conventional, 3, 0, &RunOptions::default()).unwrap().truth_distance.to_bits());
    }
}

#[test]
fn decimated_outputs_are_the_undecimated_ones_at_every_output_epoch() {
    let text = scenario_text("scenarios/lawnmower.toml");
    let full = short(&text, 20.0, 1200);
    let dec = short(&format!("{text}\n[output]\ninterval = \"10 s\"\n"), 20.0, 1200);
    assert_eq!((full.output_every, dec.output_every, dec.output_epochs()), (1, 10, 120));
    let truth = closed_loop::truth_stream(&full);
    let opt = RunOptions { keep_rows: true, ..Default::default() };
    let a = closed_loop::run_once(&full, &truth, FilterKind::Conventional, 5, 2, &opt).unwrap();
    let b = closed_loop::run_once(&dec, &truth, FilterKind::Conventional, 5, 2, &opt).unwrap();
    assert_eq!(b.epochs.len(), 120);
    for (i, (e, r)) in b.epochs.iter().zip(&b.rows).enumerate() {
        let k = 10 * (i + 1) - 1;
        assert_eq!(format!("{e:?}"), format!("{:?}", a.epochs[k]), "epoch {k}");
        assert_eq!(format!("{r:?}"), format!("{:?}", a.rows[k]), "row {k}");
    }
    // The filter still ran at every ping: the same updates, the same NIS, the same counts.
    assert_eq!(format!("{:?}{:?}", a.update_nis, a.counts), format!("{:?}{:?}", b.update_nis, b.counts));
    assert!(b.update_nis.len() > 1100);
    // Monte Carlo sums over runs (two chunks), per output epoch.
    let mf = closed_loop::monte_carlo(&full, &truth, FilterKind::Conventional, 6, 5, &|_| {}).unwrap();
    let md = closed_loop::monte_carlo(&dec, &truth, FilterKind::Conventional, 6, 5, &|_| {}).unwrap();
    assert_eq!(md.stats.len(), 120);
    for (i, s) in md.stats.iter().enumerate() {
        assert_eq!(*s, mf.stats[10 * (i + 1) - 1], "statistics at output epoch {i}");
        assert_eq!(md.times[i].to_bits(), mf.times[10 * (i + 1) - 1].to_bits());
    }
    assert_eq!(md.monitor, mf.monitor);
}

#[test]
fn absurd_output_intervals_are_refused_naming_the_key() {
    let text = scenario_text("scenarios/lawnmower.toml");
    for (table, want) in [
        ("interval = \"0 s\"", "output.interval"),
        ("interval = \"1.5 s\"", "whole number"),
        ("interval = \"-10 s\"", "output.interval"),
        ("interval = \"1000000 s\"", "longer than the simulation"),
        ("interval = \"10 m\"", "a time is expected"),
        ("rate = \"1 Hz\"", "unknown field `rate`"),
    ] {
        let e = Scenario::from_str(&format!("{text}\n[output]\n{table}\n"), "lawnmower").unwrap_err().to_string();
        // The key by name, or (a unit error from the TOML parse) its line and the text there.
        assert!(e.contains(want) && (e.contains("output") || e.contains(&table[11..])), "{table}: {e}");
    }
}

#[test]
fn the_day_long_scenario_is_24_hours_at_200_hz_with_a_1_hz_dvl() {
    let sc = Scenario::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/day-200hz.toml")).unwrap();
    assert_eq!((sc.epochs, sc.samples(), sc.output_every, sc.output_epochs()), (86_400, 17_280_000, 10, 8640));
    assert_eq!(sc.dvl.interval, 1.0);
    assert!((sc.profile.duration - 86_400.0).abs() < 0.01, "{}", sc.profile.duration);
}

#[test]
fn peak_memory_of_simulate_does_not_grow_with_the_mission() {
    let dir = tempfile::tempdir().unwrap();
    let text = |seconds: u32| {
        format!(
            "earth = \"wgs84\"\n[trajectory]\nlatitude = \"25 deg\"\nlongitude = \"120 deg\"\ndepth = \"50 m\"\nheading = \"0 deg\"\nspeed = \"1.5 m/s\"\n\
             [[trajectory.segment]]\ntype = \"turn\"\nangle = \"90 deg\"\nrate = \"3 deg/s\"\n\
             [[trajectory.segment]]\ntype = \"straight\"\nduration = \"{seconds} s\"\n\
             [imu]\ngrade = \"navigation-grade\"\nrate = \"50 Hz\"\n[dvl]\ninterval = \"1 s\"\noffset_sigma = \"0.003 m/s\"\noffset_correlation_time = \"5 min\"\n\
             drift_angle_sigma = \"0.05 deg\"\ndrift_angle_correlation_time = \"5 min\"\nscale_factor_sigma = \"0.002\"\nnoise_sigma = \"0.01 m/s\"\n\
             [initial]\nposition = \"1 m\"\nvelocity = \"0.05 m/s\"\nattitude = \"0.005 deg\"\n[output]\ninterval = \"60 s\"\n"
        )
    };
    // 1 h and 6 h at 50 Hz: 0.18 M and 1.08 M IMU samples; a stored truth is 48 bytes a sample
    // (52 MB at 6 h), the streamed one nothing.
    let short = hostile_common::simulate_peak_rss_kb(&text(3600), dir.path(), "one-hour");
    let long = hostile_common::simulate_peak_rss_kb(&text(6 * 3600), dir.path(), "six-hours");
    let growth_mb = (long - short) as f64 / 1024.0;
    // What does grow: the update NIS of the consistency monitor (16 bytes a ping: 0.3 MB more)
    // and the 60 s output rows (0.1 MB); 8 MB is allocator slack.
    assert!(growth_mb < 8.0, "peak RSS {short} kB at 1 h, {long} kB at 6 h: grew {growth_mb:.1} MB");
    assert!(short > 1000, "ru_maxrss {short} kB: not measured");
}

#[test]
fn earth_terms_are_the_separate_methods_bit_for_bit() {
    // The truth generator takes sin L, R_M, R_N and g from EarthModel::terms (one sine for
    // WGS-84): they must be the separate methods' numbers exactly, or the truth would move.
    use auvnav::earth::{EarthModel, SphericalEarth, Wgs84};
    for e in [&Wgs84 as &dyn EarthModel, &SphericalEarth::SEED] {
        for i in 0..20_000 {
            let lat = -1.5 + 3.0 * i as f64 / 20_000.0 + 1e-7 * (i % 7) as f64;
            let h = -6000.0 + 0.37 * i as f64;
            let (s, rm, rn, g) = e.terms(lat, h);
            let want = [lat.sin(), e.meridian_radius(lat), e.transverse_radius(lat), e.gravity(lat, h)];
            assert_eq!([s, rm, rn, g].map(f64::to_bits), want.map(f64::to_bits), "{e:?} at {lat}, {h}");
        }
    }
}
