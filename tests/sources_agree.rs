//! The two sources of the one engine agree: the example CSV logs (made by
//! examples/make_logs.rs from examples/logs/scenario.toml with seed 1, run 0's random streams)
//! through the CSV source (`formats::log_source`), and the same truth and sensor errors
//! through the simulation source (`sim::closed_loop::run_once`), started at the truth with the
//! same filter model, give the same track to within what the CSV's printed precision
//! (IMU rates to 1e-9 °/s and 1e-6 m/s², DVL 1e-5 m/s, depth 1 mm) and the mechanization's own
//! error allow — an oracle that both sources are the same events into the same engine.

use auvnav::filters::FilterKind;
use auvnav::formats::log_source::{run_logs, LogsConfig};
use auvnav::sim::closed_loop::{run_once, truth, RunOptions};
use auvnav::sim::scenario::Scenario;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn csv_source_and_simulation_source_give_the_same_track() {
    let ex = root().join("examples/logs");
    // The process configuration of the example, started at the truth (the scenario's start
    // attitude: heading 60°, level) with the scenario's initial σ.
    let text = std::fs::read_to_string(ex.join("config.toml"))
        .unwrap()
        .replace("alignment = \"110 s\"", "heading = \"60 deg\"\npitch = \"0 deg\"\nroll = \"0 deg\"")
        .replace("heading = \"0.2 deg\"", "heading = \"0.1 deg\"");
    let cfg = LogsConfig::from_str(&text, "test").unwrap();
    let setup = cfg.resolve(&ex).unwrap();
    let mut csv_track: Vec<(f64, f64, f64, f64)> = Vec::new();
    let run = run_logs(&setup, |rec, nav, _| {
        if let (Some(_), Some(s)) = (rec, nav.solution()) {
            csv_track.push((s.t, s.nav.lat, s.nav.lon, s.sigma_north));
        }
    })
    .unwrap();
    assert!(run.max_abs_lag < 1e-9, "lag {}", run.max_abs_lag);

    let sc = Scenario::from_file(&ex.join("scenario.toml")).unwrap();
    let tr = truth(&sc);
    let opt = RunOptions { keep_rows: true, start_at_truth: true, ..Default::default() };
    let sim = run_once(&sc, &tr, FilterKind::Joseph, 1, 0, &opt).unwrap();
    assert_eq!(sim.rows.len(), csv_track.len(), "one row per DVL epoch in both");
    let (mut max_d, mut max_sig) = (0.0f64, 0.0f64);
    let rm = 6.37e6;
    for (row, c) in sim.rows.iter().zip(&csv_track) {
        assert!((row.out.t - c.0).abs() < 1e-6, "times {} vs {}", row.out.t, c.0);
        let d = ((row.est.lat - c.1) * rm).hypot((row.est.lon - c.2) * rm * row.est.lat.cos());
        max_d = max_d.max(d);
        max_sig = max_sig.max((row.out.var_n.sqrt() - c.3).abs() / c.3);
    }
    // The vehicle travels ≈ 500 m with a filter σ of ≈ 1.1 m; the sources must agree to a
    // millimetre (the CSV rounding of the accelerations alone, 5e-7 m/s² uniform, integrates
    // to far less) and their σ to 1e-4 relative (measured: 4e-6; the covariance depends on the
    // state and specific force it is linearised at, which carry the CSV's rounding).
    eprintln!("tracks differ by up to {max_d:.2e} m, σ by up to {max_sig:.2e} relative");
    assert!(max_d < 1e-3, "tracks differ by up to {max_d} m");
    assert!(max_sig < 1e-4, "σ differ by up to {max_sig} relative");
}
