//! ROS 2 bags through the engine (`process bag`), against the CSV logs they were made from.
//!
//! The fixtures in tests/data/bags/ are written by scripts/make_bags.py with the reference MCAP
//! writer and CDR encoder (PyPI `mcap`, `mcap-ros2-support`) from the window 110–200 s of
//! examples/logs. The oracle of the tracks is `process logs` (crate::formats::log_source) on
//! the same window of the CSV logs, written here: the same samples reach the same engine
//! through an independent reader, so the tracks agree to the rounding of the stored values.

use auvnav::earth::local::LocalFrame;
use auvnav::formats::log_source::{run_logs, LogsConfig};
use auvnav::formats::rosbag::{run_bag, BagConfig};
use auvnav::formats::Accounting;
use auvnav::nav::track::TrackRow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The window of the example logs in the bags, s.
const T_FROM: f64 = 110.0;
const T_TO: f64 = 200.0;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn bags() -> PathBuf {
    root().join("tests/data/bags")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auvnav-rosbag-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The example logs' rows with time in the window (and, if `valid_only`, the DVL rows marked
/// valid), with their directives and header, in `dir`; returns the configuration's path.
fn window_logs(dir: &Path, valid_only: bool) -> PathBuf {
    for name in ["imu.csv", "dvl.csv", "depth.csv"] {
        let text = std::fs::read_to_string(root().join("examples/logs").join(name)).unwrap();
        let mut out = String::new();
        for line in text.lines() {
            let keep = match line.split(',').next().unwrap().parse::<f64>() {
                Ok(t) => t > T_FROM && t <= T_TO && !(valid_only && name == "dvl.csv" && line.split(',').nth(4) == Some("0")),
                Err(_) => true, // directives and header
            };
            if keep {
                out.push_str(line);
                out.push('\n');
            }
        }
        std::fs::write(dir.join(name), out).unwrap();
    }
    // The bag configuration's tables, with [logs] for [bag].
    let bag_cfg = std::fs::read_to_string(bags().join("mission.toml")).unwrap();
    let tables = &bag_cfg[bag_cfg.find("[start]").unwrap()..];
    assert!(bag_cfg.contains("\nearth = \"wgs84\"\n"));
    let cfg = format!("earth = \"wgs84\"\n\n[logs]\nimu = \"imu.csv\"\ndvl = \"dvl.csv\"\ndepth = \"depth.csv\"\n\n{tables}");
    let path = dir.join("config.toml");
    std::fs::write(&path, cfg).unwrap();
    path
}

fn frame() -> LocalFrame {
    LocalFrame::new(30.0, 120.0)
}

fn csv_track(config: &Path) -> Vec<TrackRow> {
    let text = std::fs::read_to_string(config).unwrap();
    let setup = LogsConfig::from_str(&text, "csv").unwrap().resolve(config.parent().unwrap()).unwrap();
    let mut track = Vec::new();
    run_logs(&setup, |rec, nav, status| track.push(TrackRow::from_solution(&nav.solution().unwrap(), rec, status, &frame()))).unwrap();
    track
}

fn bag_run(bag: &Path, config_text: &str) -> (Vec<TrackRow>, Vec<Accounting>, auvnav::formats::rosbag::BagRun) {
    let cfg = BagConfig::from_str(config_text, "bag config").unwrap();
    let setup = cfg.resolve(bag).unwrap();
    let mut track = Vec::new();
    let run = run_bag(&setup, bag, |rec, nav, status| track.push(TrackRow::from_solution(&nav.solution().unwrap(), rec, status, &frame()))).unwrap();
    let acc = run.topics.clone();
    (track, acc, run)
}

/// A track's numbers bit for bit (NaN included) and statuses.
fn bits(track: &[TrackRow]) -> Vec<(Vec<u64>, String)> {
    track
        .iter()
        .map(|r| {
            let v = [
                r.t, r.lat_deg, r.lon_deg, r.east_m, r.north_m, r.depth_m, r.v_east, r.v_north, r.v_up, r.heading_deg, r.pitch_deg, r.roll_deg,
                r.sigma_east_m, r.sigma_north_m, r.sigma_v_east, r.sigma_v_north, r.sigma_heading_deg, r.nis, r.lag_s,
            ];
            (v.iter().map(|x| x.to_bits()).collect(), r.status.clone())
        })
        .collect()
}

fn config(name: &str) -> String {
    std::fs::read_to_string(bags().join(name)).unwrap()
}

/// Largest differences of (position m, heading deg, σ east m) between the bag's rows and the
/// CSV rows at the same time (bag time + `shift`); every bag row but the last must have one.
fn compare(bag: &[TrackRow], csv: &[TrackRow], shift: f64) -> (f64, f64, f64) {
    let (mut dp, mut dh, mut ds) = (0.0f64, 0.0f64, 0.0f64);
    let mut j = 0;
    for (k, b) in bag.iter().enumerate() {
        while j < csv.len() && csv[j].t < b.t + shift - 1e-6 {
            j += 1;
        }
        if k + 1 == bag.len() {
            break; // the end rows are named differently
        }
        let c = &csv[j];
        assert!((c.t - (b.t + shift)).abs() < 1e-6, "bag row at {} s has no CSV row (next is {} s)", b.t, c.t);
        assert_eq!(b.status, c.status, "status at {} s", c.t);
        dp = dp.max(((b.east_m - c.east_m).powi(2) + (b.north_m - c.north_m).powi(2) + (b.depth_m - c.depth_m).powi(2)).sqrt());
        dh = dh.max((b.heading_deg - c.heading_deg).abs());
        ds = ds.max((b.sigma_east_m - c.sigma_east_m).abs());
        j += 1;
    }
    (dp, dh, ds)
}

#[test]
fn mcap_bag_gives_the_track_of_the_csv_logs() {
    let dir = tmp("mission");
    let csv = csv_track(&window_logs(&dir, true));
    let (bag, acc, run) = bag_run(&bags().join("mission.mcap"), &config("mission.toml"));
    assert_eq!(bag.len(), csv.len(), "one row per DVL epoch, the start and the end");
    let (dp, dh, ds) = compare(&bag, &csv, T_FROM);
    eprintln!("mission.mcap vs CSV logs: max |Δposition| {dp:.3e} m, |Δheading| {dh:.3e} deg, |Δσ_east| {ds:.3e} m over {} rows", bag.len());
    // The IMU and DVL values reach the engine bit for bit; depth goes through pressure and
    // back (≈1e-12 relative) and the engine's times are 110 s smaller (their rounding).
    assert!(dp < 1e-9 && dh < 1e-9 && ds < 1e-12, "{dp} {dh} {ds}");
    assert!(bag.last().unwrap().east_m > 50.0, "the vehicle moved");
    for a in &acc {
        assert!(a.balanced(), "{a:?}");
        assert_eq!(a.rejected_total(), 0, "{a:?}");
    }
    // Topics in the engine's order (IMU, depth, fixes, DVL): every CSV row of the window.
    let rows = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap().lines().filter(|l| l.starts_with(char::is_numeric)).count();
    assert_eq!(acc.iter().map(|a| a.records_read).collect::<Vec<_>>(), [rows("imu.csv"), rows("depth.csv"), rows("dvl.csv")]);
    assert_eq!(run.time_origin_ns, 1_700_000_110_000_000_000);
    let unused: Vec<&str> = run.unused_topics.iter().map(|t| t.0.as_str()).collect();
    assert_eq!(unused, ["/dvl/odom", "/gps/fix"]);
}

#[test]
fn upside_down_imu_with_its_mounting_gives_the_same_track_and_bad_messages_are_counted() {
    let dir = tmp("upside");
    // The Water Linked message keeps the invalid rows (velocity_valid false): all CSV rows.
    let csv = csv_track(&window_logs(&dir, false));
    let (bag, acc, run) = bag_run(&bags().join("upside_down.mcap"), &config("upside_down.toml"));
    assert_eq!(bag.len(), csv.len());
    let (dp, dh, ds) = compare(&bag, &csv, T_FROM);
    eprintln!("upside_down.mcap vs CSV logs: max |Δposition| {dp:.3e} m, |Δheading| {dh:.3e} deg, |Δσ_east| {ds:.3e} m");
    assert!(dp < 1e-9 && dh < 1e-9 && ds < 1e-12, "{dp} {dh} {ds}");
    // The bad messages scripts/make_bags.py wrote, each with its reason; the invalid DVL rows
    // of the window as no bottom lock.
    let no_lock = std::fs::read_to_string(dir.join("dvl.csv")).unwrap().lines().filter(|l| l.split(',').nth(4) == Some("0")).count();
    assert!(no_lock > 0);
    let reasons = |a: &Accounting| a.rejected.iter().map(|(k, v)| (k.clone(), *v)).collect::<BTreeMap<_, _>>();
    let want = |v: &[(&str, usize)]| v.iter().map(|(k, n)| (k.to_string(), *n)).collect::<BTreeMap<_, _>>();
    let (imu, depth, dvl) = (&acc[0], &acc[1], &acc[2]);
    assert_eq!(
        reasons(imu),
        want(&[("truncated or malformed message", 1), ("zero header stamp", 1), ("non-finite or out-of-range value", 1), ("wrong message type", 1)])
    );
    assert_eq!(reasons(dvl), want(&[("time going backwards", 1), ("non-finite or out-of-range value", 1), ("invalid (no bottom lock)", no_lock)]));
    assert_eq!(reasons(depth), want(&[("truncated or malformed message", 1)]));
    for a in &acc {
        assert!(a.balanced(), "{a:?}");
    }
    // Each message names the bag, the topic, the byte offset of its chunk and its record there.
    assert!(imu.messages.iter().all(|m| m.contains("upside_down.mcap /imu/data chunk at byte ") && m.contains(", record ")), "{:?}", imu.messages);
    assert_eq!(run.dvl_beams, 4 * (dvl.records_read - 0), "four beams in every DVL message");
}

#[test]
fn upside_down_imu_without_its_mounting_does_not_give_the_track() {
    let text = config("upside_down.toml").replace("mounting = [\"180 deg\", \"0 deg\", \"0 deg\"]", "");
    let dir = tmp("upside-wrong");
    let csv = csv_track(&window_logs(&dir, false));
    let cfg = BagConfig::from_str(&text, "c").unwrap();
    let bag = bags().join("upside_down.mcap");
    let setup = cfg.resolve(&bag).unwrap();
    let mut last = None;
    // Gravity reads downwards: the navigation leaves the track at once (or the engine fails).
    if let Ok(_) = run_bag(&setup, &bag, |rec, nav, status| last = Some(TrackRow::from_solution(&nav.solution().unwrap(), rec, status, &frame()))) {
        let (b, c) = (last.unwrap(), csv.last().unwrap());
        assert!((b.depth_m - c.depth_m).abs() > 100.0 || !b.depth_m.is_finite(), "{} vs {}", b.depth_m, c.depth_m);
    }
}

#[test]
fn record_time_shifts_the_track_by_the_recorder_latency() {
    let (header, _, _) = bag_run(&bags().join("mission.mcap"), &config("mission.toml"));
    let (record, _, run) = bag_run(&bags().join("mission.mcap"), &config("mission.toml").replace("time = \"header\"", "time = \"record\""));
    // scripts/make_bags.py: record time = header stamp + 3 ms for every message.
    assert_eq!(run.time_origin_ns, 1_700_000_110_000_000_000);
    let (dp, dh, _) = compare(&record, &header, -0.003);
    eprintln!("record vs header time: max |Δposition| {dp:.3e} m, |Δheading| {dh:.3e} deg");
    assert!(dp < 1e-9 && dh < 1e-9);
}

#[test]
fn db3_and_mcap_agree() {
    let text = config("mission.toml");
    let (mcap, _, _) = bag_run(&bags().join("mission.mcap"), &text);
    let (folder, acc, run) = bag_run(&bags().join("mission_db3"), &text);
    let (file, _, _) = bag_run(&bags().join("mission_db3/mission_db3_0.db3"), &text);
    assert_eq!(run.storage, "sqlite3");
    assert_eq!(bits(&folder), bits(&file));
    // The SQLite3 bag holds the first 40 s of the MCAP bag: its track is the MCAP track's
    // beginning (the filter is causal), bit for bit.
    let n = folder.len() - 1;
    assert!(n > 30);
    assert_eq!(bits(&folder[..n]), bits(&mcap[..n]));
    assert!(acc.iter().all(|a| a.balanced() && a.rejected_total() == 0));
    assert!(acc[0].messages.is_empty());
}

#[test]
fn odometry_twist_gives_the_same_track_as_the_twist_topic() {
    let text = config("mission.toml");
    let (twist, _, _) = bag_run(&bags().join("mission.mcap"), &text);
    let (odom, _, _) = bag_run(
        &bags().join("mission.mcap"),
        &text.replace("[bag.topics.\"/dvl/twist\"]\ntype = \"geometry_msgs/msg/TwistWithCovarianceStamped\"", "[bag.topics.\"/dvl/odom\"]\ntype = \"nav_msgs/msg/Odometry\""),
    );
    assert_eq!(bits(&twist), bits(&odom));
}

/// Truth at time `t` (examples/logs/truth.csv): (lat, lon) deg.
fn truth_at(t: f64) -> (f64, f64) {
    let text = std::fs::read_to_string(root().join("examples/logs/truth.csv")).unwrap();
    for l in text.lines().skip(1) {
        let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        if (f[0] - t).abs() < 1e-9 {
            return (f[1], f[2]);
        }
    }
    panic!("no truth at {t}");
}

#[test]
fn navsatfix_fixes_reach_the_engine_and_bound_the_error() {
    let text = config("mission.toml").replace("[start]", "[bag.topics.\"/gps/fix\"]\ntype = \"sensor_msgs/msg/NavSatFix\"\nlever_arm = [\"0 m\", \"0 m\", \"0 m\"]\n\n[start]");
    let (track, acc, run) = bag_run(&bags().join("mission.mcap"), &text);
    let fix = &acc[2];
    // scripts/make_bags.py: the truth every 10 s from 120 s to 200 s, 2 m σ, the one at 160 s
    // without a fix.
    assert_eq!(fix.records_read, 9);
    assert_eq!(fix.rejected.get("no fix"), Some(&1));
    assert!(fix.balanced());
    let c = run.navigator.counts();
    assert_eq!(c.fix_updated + c.fix_forced + c.fix_rejected + c.fix_failed, 8, "{c:?}");
    // The last fix (200 s) is the truth at the end: the error there is within 3σ of the
    // fix-aided solution, and the σ is below the fixes' 2 m.
    let end = track.iter().rev().find(|r| (r.t + T_FROM - T_TO).abs() < 1e-6 && r.status != "end-of-imu-messages").unwrap();
    let (lat, lon) = truth_at(T_TO);
    let p = frame().to_local(lat, lon);
    let err = ((end.east_m - p.x).powi(2) + (end.north_m - p.y).powi(2)).sqrt();
    let sigma = (end.sigma_east_m.powi(2) + end.sigma_north_m.powi(2)).sqrt();
    eprintln!("with fixes: error at {T_TO} s {err:.3} m, σ {sigma:.3} m");
    assert!(sigma < 2.0 && err < 3.0 * sigma.max(0.5), "{err} {sigma}");
    assert!(track.iter().any(|r| r.status == "updated" && r.nis.is_finite()));
}

fn auvnav(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_auvnav")).args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn process_bag_writes_the_outputs_and_accounts_for_every_message() {
    let out = tmp("cli");
    let (code, err) = auvnav(&["process", "bag", bags().join("upside_down.mcap").to_str().unwrap(), "--config", bags().join("upside_down.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    for f in ["track.csv", "track.geojson", "track.svg", "summary.json"] {
        assert!(out.join(f).exists(), "{f}");
    }
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let (read, used, rej) = (s["records_read"].as_u64().unwrap(), s["records_used"].as_u64().unwrap(), s["records_rejected"].as_u64().unwrap());
    assert_eq!(read, used + rej);
    assert_eq!(s["storage"], "mcap");
    assert_eq!(s["topics"]["/imu/data"]["accounting"]["records_read"], 904);
    assert_eq!(s["topics"]["/depth"]["time"], "record");
}

#[test]
fn bad_bags_and_configurations_are_exit_2_naming_what() {
    let dir = tmp("bad");
    let full = std::fs::read(bags().join("mission.mcap")).unwrap();
    let cfg = bags().join("mission.toml");
    let run = |bag: &Path, cfg: &Path| auvnav(&["process", "bag", bag.to_str().unwrap(), "--config", cfg.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap()]);
    // Truncated inside the (one) chunk: the offset named is a chunk record's (opcode 0x06).
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &full[..full.len() / 2]).unwrap();
    let (code, err) = run(&cut, &cfg);
    assert_eq!(code, 2, "{err}");
    let at: usize = err.split("byte ").nth(1).unwrap().split(':').next().unwrap().parse().unwrap();
    assert!(err.contains("truncated"), "{err}");
    assert_eq!(full[at], 0x06, "{err}");
    // A corrupted byte in the chunk: its CRC.
    let mut bent = full.clone();
    bent[at + 200] ^= 0x55;
    let bent_path = dir.join("bent.mcap");
    std::fs::write(&bent_path, &bent).unwrap();
    let (code, err) = run(&bent_path, &cfg);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains(&format!("byte {at}")), "{err}");
    // Garbage.
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"this is not a bag at all").unwrap();
    let (code, err) = run(&junk, &cfg);
    assert_eq!(code, 2);
    assert!(err.contains("byte 0") && err.contains("not an MCAP file"), "{err}");
    // A configured topic absent from the bag, a type that is not the bag's, an unknown key, a
    // key that does not apply to the type.
    let variants = [
        ("\"/dvl/twist\"]", "\"/dvl/nothing\"]", "/dvl/nothing"),
        ("type = \"geometry_msgs/msg/TwistWithCovarianceStamped\"", "type = \"nav_msgs/msg/Odometry\"", "is of type geometry_msgs/msg/TwistWithCovarianceStamped"),
        ("time = \"header\"", "time = \"header\"\nclock = \"ptp\"", "clock"),
        ("water_density", "mounting = [\"0 deg\", \"0 deg\", \"0 deg\"]\nwater_density", "mounting"),
        ("[imu]", "[imu]\nrate = \"10 Hz\"", "imu.rate"),
        ("[dvl]", "[dvl]\noutages = []", "dvl.outages"),
    ];
    for (from, to, named) in variants {
        let p = dir.join("variant.toml");
        std::fs::write(&p, std::fs::read_to_string(&cfg).unwrap().replacen(from, to, 1)).unwrap();
        let (code, err) = run(&bags().join("mission.mcap"), &p);
        assert_eq!(code, 2, "{named}: {err}");
        assert!(err.contains(named), "{named}: {err}");
    }
}

#[test]
fn pressure_and_density_units() {
    use auvnav::math::units::{parse_quantity, Dim};
    assert_eq!(parse_quantity("1.5 bar", Dim::Pressure), Ok(1.5e5));
    assert_eq!(parse_quantity("1013.25 hPa", Dim::Pressure), Ok(101325.0));
    assert!((parse_quantity("1.025 g/cm^3", Dim::Density).unwrap() - 1025.0).abs() < 1e-9);
    assert!(parse_quantity("1025 kg", Dim::Density).is_err());
}


/// A DVL mounted the wrong way round (yaw 180° declared on a forward-looking DVL): every ping
/// contradicts the IMU, the gate rejects them, and `process bag` says the run failed — exit 3,
/// verdict "failed" in summary.json with its reason, every output still written — as
/// `process logs` does; the noise self-check is in the summary too.
#[test]
fn a_bag_whose_dvl_is_all_rejected_is_a_failed_run_exit_3() {
    let out = tmp("failed");
    let text = config("mission.toml").replace(
        "type = \"geometry_msgs/msg/TwistWithCovarianceStamped\"",
        "type = \"geometry_msgs/msg/TwistWithCovarianceStamped\"\nmounting = [\"0 deg\", \"0 deg\", \"180 deg\"]",
    );
    assert!(text.contains("180 deg"));
    let cfg = out.join("reversed.toml");
    std::fs::write(&cfg, text).unwrap();
    let (code, err) = auvnav(&["process", "bag", bags().join("mission.mcap").to_str().unwrap(), "--config", cfg.to_str().unwrap(), "--out", out.join("o").to_str().unwrap()]);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("warning:"), "{err}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("o/summary.json")).unwrap()).unwrap();
    assert_eq!(s["verdict"], "failed", "{}", s["verdict_reasons"]);
    assert!(s["noise_check"].is_array(), "{}", s["noise_check"]);
    // Each rejection names its own record: the chunk's offset and the record's number in it.
    let msgs: Vec<&str> = s["topics"]["/dvl/twist"]["accounting"]["messages"].as_array().unwrap().iter().map(|m| m.as_str().unwrap()).collect();
    assert!(msgs.len() > 3 && msgs.iter().all(|m| m.contains("chunk at byte") && m.contains(", record ")), "{msgs:?}");
    let distinct: std::collections::BTreeSet<&str> = msgs.iter().map(|m| m.split(':').next().unwrap()).collect();
    assert_eq!(distinct.len(), msgs.len(), "{msgs:?}");
    for f in ["track.csv", "track.geojson", "track.svg"] {
        assert!(out.join("o").join(f).exists(), "{f}");
    }
    // The right mounting on the same bag is a good run.
    let (code, err) = auvnav(&["process", "bag", bags().join("mission.mcap").to_str().unwrap(), "--config", bags().join("mission.toml").to_str().unwrap(), "--out", out.join("ok").to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("ok/summary.json")).unwrap()).unwrap();
    assert_eq!(s["verdict"], "ok", "{}", s["verdict_reasons"]);
}

/// `text` with its `[start]` table (up to `[imu]`) replaced by `start`.
fn with_start(text: &str, start: &str) -> String {
    let (a, b) = (text.find("[start]").unwrap(), text.find("[imu]").unwrap());
    format!("{}{start}\n{}", &text[..a], &text[b..])
}

/// The in-motion alignment (`start.alignment_mode = "in-motion"`, crate::ins::oba) from a bag:
/// the vehicle is moving at the bag's start. Oracle: `process logs` with the same start on the
/// same window of the CSV logs — the alignment takes the same bottom-track velocities and IMU
/// samples through an independent reader, so it finds the same attitude and the tracks agree
/// to the rounding of the stored values. The window's DVL messages are counted used.
#[test]
fn in_motion_alignment_from_a_bag_gives_the_track_of_the_csv_logs() {
    let start = "[start]\nlatitude = \"30 deg\"\nlongitude = \"120 deg\"\ndepth = \"50 m\"\nalignment = \"60 s\"\nalignment_mode = \"in-motion\"\n";
    let dir = tmp("in-motion");
    let cfg = window_logs(&dir, true);
    std::fs::write(&cfg, with_start(&std::fs::read_to_string(&cfg).unwrap(), start)).unwrap();
    let csv = csv_track(&cfg);
    let (bag, acc, run) = bag_run(&bags().join("mission.mcap"), &with_start(&config("mission.toml"), start));
    assert_eq!(bag.len(), csv.len(), "one row per DVL epoch after the window, the start and the end");
    let (dp, dh, ds) = compare(&bag, &csv, T_FROM);
    let sol = run.navigator.in_motion_alignment().expect("the in-motion alignment's solution");
    eprintln!(
        "in-motion from mission.mcap vs CSV logs: max |Δposition| {dp:.3e} m, |Δheading| {dh:.3e} deg, |Δσ_east| {ds:.3e} m over {} rows; alignment {:?}",
        bag.len(),
        sol
    );
    assert!(dp < 1e-6 && dh < 1e-6 && ds < 1e-9, "{dp} {dh} {ds}");
    // The truth's heading at the bag's start is 60° (mission.toml's given start): the
    // alignment finds it from the motion to within its own σ (3σ).
    let first = &bag[0];
    eprintln!("start heading {:.3}° (σ {:.3}°)", first.heading_deg, first.sigma_heading_deg);
    assert!((first.heading_deg - 60.0).abs() < 3.0 * first.sigma_heading_deg.max(0.05), "{} ± {}", first.heading_deg, first.sigma_heading_deg);
    // Every message accounted for: the window's DVL messages used by the alignment, its depth
    // readings (as in `process logs`) not used, with that reason.
    for a in &acc {
        assert!(a.balanced(), "{a:?}");
        if a.source.ends_with("/dvl/twist") {
            assert_eq!(a.rejected_total(), 0, "{a:?}");
        }
        assert!(a.rejected.keys().all(|k| k == "during the alignment window"), "{a:?}");
    }
}
