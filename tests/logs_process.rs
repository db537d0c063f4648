//! `auvnav process CONFIG.toml` on the shipped example logs, checked against the truth they
//! were generated from (examples/logs/truth.csv, written by examples/make_logs.rs from the
//! scenario's trajectory — an oracle independent of the reader and the filter).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn run(config: &Path, out: &Path) -> std::process::Output {
    let _ = std::fs::remove_dir_all(out);
    Command::new(env!("CARGO_BIN_EXE_auvnav")).arg("process").arg(config).arg("--out").arg(out).output().unwrap()
}

fn table(p: &Path) -> Vec<HashMap<String, String>> {
    let mut r = csv::Reader::from_path(p).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records().map(|x| h.iter().cloned().zip(x.unwrap().iter().map(String::from)).collect()).collect()
}

fn f(m: &HashMap<String, String>, k: &str) -> f64 {
    m[k].parse().unwrap()
}

#[test]
fn example_logs_navigate_to_the_truth() {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("logs-example");
    let o = run(&root().join("examples/logs/config.toml"), &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let truth: HashMap<i64, HashMap<String, String>> =
        table(&root().join("examples/logs/truth.csv")).into_iter().map(|r| ((f(&r, "time_s") * 100.0).round() as i64, r)).collect();
    let track = table(&out.join("track.csv"));
    let (mut max_err, mut n) = (0.0f64, 0);
    let mut last = None;
    for r in &track {
        let Some(t) = truth.get(&((f(r, "time_s") * 100.0).round() as i64)) else { continue };
        let lat = f(t, "lat_deg").to_radians();
        // Local radii on WGS-84 at 30°: metres per radian of latitude and of longitude.
        let dn = (f(r, "lat_deg") - f(t, "lat_deg")).to_radians() * 6_351_000.0 * 1.0023;
        let de = (f(r, "lon_deg") - f(t, "lon_deg")).to_radians() * 6_383_000.0 * lat.cos();
        let err = dn.hypot(de);
        max_err = max_err.max(err);
        n += 1;
        last = Some((err, f(r, "sigma_east_m").hypot(f(r, "sigma_north_m"))));
    }
    assert!(n > 300, "{n} epochs compared");
    // The filter's horizontal σ stays near 1.2 m (mostly the 1 m initial position σ); the
    // vehicle travels ≈ 500 m; with a navigation-grade IMU and a 0.2 % DVL scale error the
    // error must stay well inside that.
    let (fin, sig) = last.unwrap();
    assert!(max_err < 2.0, "max horizontal error {max_err:.2} m");
    assert!(fin < 3.0 * sig, "final error {fin:.2} m vs σ {sig:.2} m");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    // Coarse alignment: heading within 0.25° of the true 60° (1σ ≈ 0.07° from the gyro bias
    // and noise, ε/(Ω cos L)), tilts within 0.005° (b_a/g = 10 µg → 0.0006°).
    let a = &s["initial_attitude"];
    assert!((a["heading_deg"].as_f64().unwrap() - 60.0).abs() < 0.25, "{a}");
    assert!(a["pitch_deg"].as_f64().unwrap().abs() < 0.005 && a["roll_deg"].as_f64().unwrap().abs() < 0.005, "{a}");
    // Accounting: every row of every file used or rejected, once.
    let rejected: u64 = s["rejected"].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum();
    assert_eq!(s["records_used"].as_u64().unwrap() + rejected, s["records_read"].as_u64().unwrap());
    let lines = |p: &str| std::fs::read_to_string(root().join("examples/logs").join(p)).unwrap().lines().filter(|l| !l.starts_with('#')).count() as u64 - 1;
    assert_eq!(s["records_read"].as_u64().unwrap(), lines("imu.csv") + lines("dvl.csv") + lines("depth.csv"));
    assert_eq!(s["gps_fixes"], 0);
    let d = s["distance_m"].as_f64().unwrap();
    let true_d = f(&table(&root().join("examples/logs/truth.csv")).last().unwrap().clone(), "distance_m");
    assert!((d - true_d).abs() < 0.02 * true_d, "distance {d} vs {true_d}");
    for p in ["track.geojson", "track.svg"] {
        assert!(out.join(p).exists());
    }
}

#[test]
fn given_attitude_instead_of_alignment_also_navigates() {
    // The same logs with the true start attitude given (heading 60°, level) and navigation
    // from the first IMU row: the stationary part is navigated too (zero DVL velocity).
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("logs-given");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root().join("examples/logs/config.toml")).unwrap();
    let ex = root().join("examples/logs");
    let text = text
        .replace("alignment = \"110 s\"", "heading = \"60 deg\"\npitch = \"0 deg\"\nroll = \"0 deg\"")
        .replace("\"imu.csv\"", &format!("{:?}", ex.join("imu.csv")))
        .replace("\"dvl.csv\"", &format!("{:?}", ex.join("dvl.csv")))
        .replace("\"depth.csv\"", &format!("{:?}", ex.join("depth.csv")));
    let cfg = dir.join("given.toml");
    std::fs::write(&cfg, text).unwrap();
    let o = run(&cfg, &dir.join("out"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap()).unwrap();
    assert_eq!(s["initial_attitude"]["source"], "given in [start]");
    assert!(s["rejected"].get("dvl: during the alignment window").is_none(), "{}", s["rejected"]);
}

#[test]
fn the_ins_runs_on_after_the_last_ping_and_every_imu_row_is_used() {
    // DVL log cut 60 s before the IMU log ends: the last 60 s are inertial only (the filter
    // predicts), the track ends at the last IMU row, and no IMU row is left unaccounted.
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("logs-dvl-short");
    std::fs::create_dir_all(&dir).unwrap();
    let ex = root().join("examples/logs");
    for f in ["imu.csv", "depth.csv", "config.toml"] {
        std::fs::copy(ex.join(f), dir.join(f)).unwrap();
    }
    let dvl = std::fs::read_to_string(ex.join("dvl.csv")).unwrap();
    let keep: Vec<&str> = dvl.lines().collect();
    std::fs::write(dir.join("dvl.csv"), keep[..keep.len() - 60].join("\n") + "\n").unwrap();
    let o = run(&dir.join("config.toml"), &dir.join("out"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let track = table(&dir.join("out/track.csv"));
    let last = track.last().unwrap();
    assert_eq!(last["status"], "end-of-imu-log");
    assert!((f(last, "time_s") - 470.0).abs() < 1e-6);
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap()).unwrap();
    assert_eq!(s["logs"]["imu"]["records_used"], s["logs"]["imu"]["records_read"], "{}", s["logs"]["imu"]);
    // 60 s of navigation-grade free inertial after DVL aiding: the filter's σ grows, and
    // the error against the truth stays within it (3σ).
    let truth = table(&ex.join("truth.csv"));
    let t = truth.last().unwrap();
    let lat = f(t, "lat_deg").to_radians();
    let dn = (f(last, "lat_deg") - f(t, "lat_deg")).to_radians() * 6_351_000.0 * 1.0023;
    let de = (f(last, "lon_deg") - f(t, "lon_deg")).to_radians() * 6_383_000.0 * lat.cos();
    let sig = f(last, "sigma_east_m").hypot(f(last, "sigma_north_m"));
    assert!(dn.hypot(de) < 3.0 * sig, "error {} m vs σ {sig} m", dn.hypot(de));
}
