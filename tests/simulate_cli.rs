//! `auvnav simulate` end to end: outputs, and bad scenario files → message naming key and file,
//! exit code 2.

use std::process::Command;

fn auvnav(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_auvnav")).args(args).output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn bad(name: &str, from: &str, to: &str, expect: &[&str]) {
    let text = std::fs::read_to_string("scenarios/seed-straight.toml").unwrap();
    assert!(text.contains(from), "{from}");
    let dir = std::env::temp_dir().join(format!("auvnav-bad-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    let (code, _, err) = auvnav(&["simulate", path.to_str().unwrap(), "--runs", "1", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 2, "{name}: {err}");
    assert!(err.contains(&format!("{name}.toml")), "{name}: file not named: {err}");
    for e in expect {
        assert!(err.contains(e), "{name}: `{e}` not in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_scenarios_name_the_key_and_the_file_and_exit_2() {
    bad("unknown-key", "noise_sigma = \"0.005 m/s\"", "noise_sigma = \"0.005 m/s\"\nnoise_sigmaa = \"1 m/s\"", &["unknown field `noise_sigmaa`"]);
    bad("missing-unit", "speed = \"8 kn\"", "speed = 8", &["speed", "no unit"]);
    bad("wrong-unit", "speed = \"8 kn\"", "speed = \"8 deg\"", &["speed", "velocity"]);
    bad("negative-rate", "rate = \"100 Hz\"", "rate = \"-100 Hz\"", &["imu.rate", "out of range: 1 … 10000 Hz"]);
    bad("negative-sigma", "noise_sigma = \"0.005 m/s\"", "noise_sigma = \"-0.005 m/s\"", &["dvl.noise_sigma"]);
    bad(
        "both-preset-and-segments",
        "[imu]",
        "[[trajectory.segment]]\ntype = \"straight\"\nduration = \"10 s\"\n\n[imu]",
        &["not both"],
    );
    bad("fractional-interval", "interval = \"10 s\"", "interval = \"10.005 s\"", &["dvl.interval", "whole number"]);
    bad("bad-filter", "kind = \"conventional\"", "kind = \"kalman-bucy\"", &["unknown filter `kalman-bucy`"]);
    bad("bad-grade", "grade = \"seed-printed\"", "grade = \"ring-laser\"", &["imu.grade", "ring-laser"]);
    let (code, _, err) = auvnav(&["simulate", "no/such/file.toml"]);
    assert_eq!(code, 2);
    assert!(err.contains("no/such/file.toml"), "{err}");
}

#[test]
fn simulate_writes_summary_nav_and_plots() {
    let dir = std::env::temp_dir().join(format!("auvnav-sim-{}", std::process::id()));
    let (code, out, err) =
        auvnav(&["simulate", "scenarios/dvl-outage.toml", "--runs", "2", "--seed", "3", "--filter", "joseph", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("DVL pings"), "{out}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for k in [
        "distance_m", "duration_s", "runs", "final_horizontal_error_m", "rms_horizontal_error_m", "final_sigma_horizontal_m",
        "percent_dt_final", "nees_horizontal_mean", "dvl_updates", "dvl_rejected",
    ] {
        assert!(!s[k].is_null(), "{k} missing");
    }
    assert_eq!(s["runs"], 2);
    assert_eq!(s["filter"], "joseph");
    // 3 kn for 7200 s: 11 112 m.
    assert!((s["distance_m"].as_f64().unwrap() - 3.0 * 1852.0 / 3600.0 * 7200.0).abs() < 0.01);
    let pings = s["dvl_pings"].as_u64().unwrap();
    let parts: u64 = ["dvl_updates", "dvl_rejected", "dvl_no_bottom_lock", "dvl_dropouts"].iter().map(|k| s[k].as_u64().unwrap()).sum();
    assert_eq!(pings, parts);
    assert_eq!(s["dvl_no_bottom_lock"], 2 * 600);
    let pct = s["percent_dt_final"].as_f64().unwrap();
    let expect = s["final_horizontal_error_m"].as_f64().unwrap() / s["distance_m"].as_f64().unwrap() * 100.0;
    assert!((pct - expect).abs() < 1e-12);
    let nav = std::fs::read_to_string(dir.join("nav.csv")).unwrap();
    assert_eq!(nav.lines().count(), 7200 + 1);
    assert!(nav.lines().next().unwrap().starts_with("time_s,lat_est_deg"));
    for f in ["position_error.svg", "track.svg", "statistics.csv"] {
        assert!(std::fs::metadata(dir.join(f)).unwrap().len() > 1000, "{f}");
    }
}

/// A DVL interval of an odd number of IMU samples runs (the engine mechanizes the sample that
/// ends an odd run alone before the ping), and its accuracy is that of the even neighbour:
/// the seed's straight run (printed parameters) at 10.01 s (1001 samples) and 10.02 s.
#[test]
fn an_odd_number_of_imu_samples_per_ping_runs_and_matches_the_even_neighbour() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/seed-straight-nominal.toml")).unwrap();
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("odd-interval");
    std::fs::create_dir_all(&dir).unwrap();
    let mut sigma = Vec::new();
    for iv in ["10.01 s", "10.02 s"] {
        let p = dir.join(format!("{}.toml", iv.replace(' ', "")));
        std::fs::write(&p, text.replace("interval = \"10 s\"", &format!("interval = \"{iv}\""))).unwrap();
        let out = dir.join(format!("out-{}", iv.replace(' ', "")));
        // A fresh folder: a previous test run's outputs would send this run to out-…-2.
        let _ = std::fs::remove_dir_all(&out);
        let (code, _, err) = auvnav(&["simulate", p.to_str().unwrap(), "--runs", "4", "--out", out.to_str().unwrap()]);
        assert_eq!(code, 0, "{iv}: {err}");
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["dvl_updates"].as_u64().unwrap() + s["dvl_rejected"].as_u64().unwrap(), s["dvl_pings"].as_u64().unwrap());
        sigma.push(s["final_sigma_horizontal_m"].as_f64().unwrap());
    }
    // The filter's σ depends on the interval smoothly: 1 ‰ apart, so within 1 %.
    assert!((sigma[0] - sigma[1]).abs() < 0.01 * sigma[1], "{sigma:?}");
}

/// A Monte Carlo too large for memory is refused before anything is allocated, with exit 2 and
/// a message saying what it would need and what fits (issue: `--runs 1000000000000` aborted).
#[test]
fn an_impossible_run_count_is_refused_with_what_it_needs() {
    for args in [
        vec!["paper", "--runs", "1000000000000"],
        vec!["simulate", "scenarios/seed-straight.toml", "--runs", "1000000000000"],
        vec!["compare", "--runs", "1000000000000"],
        vec!["compare", "--scenario", "scenarios/lawnmower.toml", "--runs", "1000000000000"],
    ] {
        let (code, _, err) = auvnav(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains("--runs 1000000000000") && err.contains("GB") && err.contains("at most"), "{args:?}: {err}");
        assert!(!err.contains("panicked") && !err.contains("memory allocation"), "{err}");
    }
}
