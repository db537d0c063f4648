//! Water track in recorded logs (issue 11, item 2): the DVL log's `track` column. The example
//! logs (examples/logs, made by examples/make_logs.rs from a known trajectory, truth.csv)
//! re-written here with a constant ocean current c: on a leg the DVL rows are `water`, the
//! velocity through the water v^b − C_n^b c (the truth's attitude, plus white noise), then
//! `bottom` again. Oracles: the true current the test put in (the estimate within 3σ of it),
//! the truth track (the final position error small against the distance), and the row counts
//! of the file the test wrote.

#[allow(dead_code)]
mod common;

use auvnav::ins::dcm_from_euler;
use common::{f, root, table};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The current, east and north, m/s.
const CURRENT: [f64; 2] = [0.3, -0.2];
/// The water-track leg (s): after the acceleration, through the turn.
const WATER: (f64, f64) = (150.0, 360.0);
/// σ of the white noise added to a water-track velocity, per axis, m/s.
const NOISE: f64 = 0.02;
/// Prior σ of each current axis in the configuration, m/s.
const PRIOR: f64 = 0.5;

fn run(config: &Path, out: &Path) -> std::process::Output {
    let _ = std::fs::remove_dir_all(out);
    Command::new(env!("CARGO_BIN_EXE_auvnav")).arg("process").arg(config).arg("--out").arg(out).output().unwrap()
}

/// A folder with the example IMU and depth logs and the DVL log with its water-track leg;
/// `bad_track` replaces the `track` value of the first water row after 200 s. Returns the
/// folder, the line of the first water row, the line of the bad row, the water rows written.
fn write_logs(name: &str, bad_track: Option<&str>) -> (PathBuf, u64, u64, u64) {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("logs-water-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let ex = root().join("examples/logs");
    for p in ["imu.csv", "depth.csv"] {
        std::fs::copy(ex.join(p), dir.join(p)).unwrap();
    }
    let key = |t: f64| (t * 100.0).round() as i64;
    let truth: HashMap<i64, HashMap<String, String>> = table(&ex.join("truth.csv")).into_iter().map(|r| (key(f(&r, "time_s")), r)).collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let n = Normal::new(0.0, NOISE).unwrap();
    let c_n = Vector3::new(CURRENT[0], CURRENT[1], 0.0);
    let mut text = String::from("# frame = rfu\n# velocity_unit = m/s\ntime_s,vx,vy,vz,valid,track\n");
    let (mut line, mut first, mut bad_line, mut water_rows) = (3u64, 0u64, 0u64, 0u64);
    for l in std::fs::read_to_string(ex.join("dvl.csv")).unwrap().lines().filter(|l| !l.starts_with('#')).skip(1) {
        line += 1;
        let x: Vec<&str> = l.split(',').collect();
        let t: f64 = x[0].parse().unwrap();
        if !(WATER.0..WATER.1).contains(&t) {
            text += &format!("{},{},{},{},{},bottom\n", x[0], x[1], x[2], x[3], x[4]);
            continue;
        }
        water_rows += 1;
        if first == 0 {
            first = line;
        }
        let mut track = "water";
        if t >= 200.0 && bad_line == 0 {
            if let Some(b) = bad_track {
                (track, bad_line) = (b, line);
            }
        }
        if x[4] != "1" {
            text += &format!("{},,,,0,{track}\n", x[0]);
            continue;
        }
        let tr = &truth[&key(t)];
        let c_bn = dcm_from_euler(f(tr, "heading_deg").to_radians(), f(tr, "pitch_deg").to_radians(), f(tr, "roll_deg").to_radians());
        let v = Vector3::new(x[1].parse().unwrap(), x[2].parse().unwrap(), x[3].parse::<f64>().unwrap());
        let w = v - c_bn.transpose() * c_n + Vector3::from_fn(|_, _| n.sample(&mut rng));
        text += &format!("{},{:.5},{:.5},{:.5},1,{track}\n", x[0], w.x, w.y, w.z);
    }
    std::fs::write(dir.join("dvl.csv"), text).unwrap();
    (dir, first, bad_line, water_rows)
}

/// The example configuration, with water track and the current states when `water`.
fn write_config(dir: &Path, water: bool) -> PathBuf {
    let mut cfg = std::fs::read_to_string(root().join("examples/logs/config.toml")).unwrap();
    if water {
        cfg = cfg.replace("[depth_sensor]", &format!("[dvl.water_track]\nnoise_sigma = \"{} m/s\"\n\n[depth_sensor]", NOISE + 0.005));
        cfg += &format!(
            "states = [\"nav\", \"gyro_bias\", \"dvl_offset\", \"dvl_drift_angle\", \"dvl_scale\", \"current\"]\n\n[filter.current]\nsigma = \"{PRIOR} m/s\"\ncorrelation_time = \"6 h\"\n"
        );
    }
    let p = dir.join("config.toml");
    std::fs::write(&p, cfg).unwrap();
    p
}

#[test]
fn water_track_rows_estimate_the_current_and_keep_the_track() {
    let (dir, _, bad_line, water_rows) = write_logs("ok", Some("sideways"));
    let out = dir.join("out");
    let o = run(&write_config(&dir, true), &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    // The current: within 3σ of the true one on each axis, σ below the prior.
    let c = &s["ocean_current"];
    for (k, truth) in [("east", CURRENT[0]), ("north", CURRENT[1])] {
        let (v, sd) = (c[format!("{k}_mps")].as_f64().unwrap(), c[format!("sigma_{k}_mps")].as_f64().unwrap());
        assert!((v - truth).abs() < 3.0 * sd, "{k}: {v} ± {sd} m/s vs {truth} m/s");
        assert!(sd < 0.5 * PRIOR, "{k}: σ {sd} m/s vs the prior {PRIOR} m/s");
    }
    let cal = s["calibration"].as_array().unwrap();
    assert!(cal.iter().any(|e| e["name"] == "current_east") && cal.iter().any(|e| e["name"] == "current_north"), "{cal:?}");
    // The bad `track` value is rejected, with its reason and line; the water rows are
    // counted, each used or not used with a reason.
    let dvl = &s["logs"]["dvl"];
    assert_eq!(dvl["rejected"]["bad track"], 1, "{dvl}");
    let msg = dvl["messages"].as_array().unwrap().iter().map(|m| m.as_str().unwrap()).find(|m| m.contains("sideways")).unwrap();
    assert!(msg.contains(&format!("line {bad_line}")) && msg.contains("dvl.csv"), "{msg}");
    let w = &s["dvl_water_track"];
    assert_eq!(w["rows"].as_u64().unwrap(), water_rows - 1, "{w}");
    let not_used: u64 = w["rejected"].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum();
    assert_eq!(w["used"].as_u64().unwrap() + not_used, water_rows - 1, "{w}");
    assert!(w["used"].as_u64().unwrap() > 150, "{w}");
    assert_eq!(s["navigator_counts"]["dvl_water_updated"], w["used"], "{w}");
    // The track: at the end within 1 % of the distance travelled of the truth.
    let truth = table(&root().join("examples/logs/truth.csv"));
    let key = |m: &HashMap<String, String>| (f(m, "time_s") * 100.0).round() as i64;
    let track = table(&out.join("track.csv"));
    let (r, t) = track.iter().rev().find_map(|r| truth.iter().find(|t| key(t) == key(r)).map(|t| (r, t))).unwrap();
    let lat = f(t, "lat_deg").to_radians();
    let dn = (f(r, "lat_deg") - f(t, "lat_deg")).to_radians() * 6_351_000.0 * 1.0023;
    let de = (f(r, "lon_deg") - f(t, "lon_deg")).to_radians() * 6_383_000.0 * lat.cos();
    let dist = f(t, "distance_m");
    assert!(dist > 400.0 && dn.hypot(de) < 0.01 * dist, "end error {:.2} m over {dist:.0} m", dn.hypot(de));
}

/// Water rows with a configuration without `[dvl.water_track]` and the current states: exit
/// 2, naming the DVL log, the first water row's line and what to add.
#[test]
fn water_track_rows_without_the_current_states_are_a_configuration_error() {
    let (dir, first, _, _) = write_logs("no-config", None);
    let o = run(&write_config(&dir, false), &dir.join("out"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("dvl.csv") && err.contains(&format!("line {first}")) && err.contains("current") && err.contains("[dvl.water_track]"), "{err}");
    assert!(!dir.join("out").join("summary.json").exists());
}
