//! Physical ranges of every key (issue 9, item 4), through the binary.
//!
//! The test holds complete files — scenarios that use every table and key of a scenario
//! (segments and each preset, the in-motion start, `[dvl.beams]`, `[usbl]`, `[gps]`, `[beacons]`, `[mounting]`, both
//! adaptive filters' tuning) and process configurations that use every key of `process logs`
//! (both start modes, every `[aiding]` key) — each checked to run (exit 0 or 3: navigated, its
//! verdict aside). It then walks every numeric leaf of each file, every element of every array
//! included, and writes the file again with that one leaf made absurd: 1e30 and −1e30 in the
//! leaf's own unit, `nan` and `inf`; a bare number as 1e30, −1e30, nan, inf. Each must exit 2
//! with the key and the file named on stderr. The oracle is physics, not the code's table: no
//! quantity of a vehicle, a sensor or a clock is ±10³⁰ of its SI unit, and none is NaN. The
//! specific cases of the issue (a speed of 1e6 m/s, a σ of 1e30 m, a rate of 0 Hz, a latitude
//! of 95°, negative durations) are listed on their own.

use std::path::{Path, PathBuf};
use std::process::Output;
use toml::Value;

mod hostile_common;
use hostile_common::{auvnav, with_tables};

fn tmp(name: &str) -> PathBuf {
    hostile_common::tmp("hostile-keys", name)
}



/// A 100 s scenario that uses every key of the segment trajectory and the sensors.
const SEGMENTS_T: &str = r#"
description = "every key"
earth = "wgs84"
[trajectory]
latitude = "30 deg"
longitude = "120 deg"
depth = "50 m"
heading = "10 deg"
speed = "1.5 m/s"
coordinated_turns = true
ramp = "5 s"
[[trajectory.segment]]
type = "straight"
duration = "20 s"
[[trajectory.segment]]
type = "turn"
angle = "90 deg"
rate = "3 deg/s"
[[trajectory.segment]]
type = "speed"
to = "2 m/s"
duration = "10 s"
[[trajectory.segment]]
type = "depth"
to = "60 m"
duration = "20 s"
[[trajectory.segment]]
type = "hold"
duration = "10 s"
[imu]
grade = "navigation-grade"
rate = "20 Hz"
{TRIADS}
{DVL}
misalignment = ["0.1 deg", "0.1 deg", "0.1 deg"]
max_altitude = "200 m"
seabed_depth = "150 m"
outages = [["30 s", "35 s"]]
dropout_probability = "1 %"
outlier_probability = "1 %"
outlier_sigma = "0.5 m/s"
[dvl.beams]
angle = "30 deg"
count = 4
layout = "rdi"
azimuth = "45 deg"
convex = true
min_beams_for_3d = 3
sigma = "0.01 m/s"
vertical = "inflate"
vertical_sigma = "0.01 m/s"
per_beam = true
loss_probability = "1 %"
[[dvl.beams.outage]]
beams = [1]
start = "40 s"
end = "45 s"
[depth_sensor]
bias = "0.05 m"
noise = "0.02 m"
interval = "1 s"
loop_time_constant = "20 s"
[initial]
position = "1 m"
velocity = "0.05 m/s"
attitude = "0.005 deg"
heading = "0.05 deg"
[filter]
kind = "sage-husa"
discretisation = "van-loan"
gate_probability = 0.9999
gate_max_rejections = 10
states = 16
jacobians = "oc"
max_step = "10 s"
[filter.sage_husa]
fading = 0.98
floor = 0.1
ceiling = 10.0
[mounting.imu]
yaw = "1 deg"
pitch = "0.5 deg"
roll = "0.2 deg"
lever_arm = ["0 m", "0 m", "0 m"]
[mounting.dvl]
matrix = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
lever_arm = ["0 m", "1 m", "-0.5 m"]
[usbl]
interval = "10 s"
start = "10 s"
sigma_fraction = "0.5 %"
sigma_floor = "0.5 m"
ship_offset = ["100 m", "200 m"]
ship_follows = false
transducer_depth = "5 m"
latency = "1 s"
apply = "ping-time"
lever_arm = ["0 m", "-0.5 m", "0.3 m"]
outlier_probability = "5 %"
outlier_sigma = "50 m"
[beacons]
interval = "5 s"
sigma = "1 m"
max_range = "5 km"
lever_arm = ["0 m", "0 m", "0.5 m"]
[[beacons.beacon]]
east = "300 m"
north = "200 m"
depth = "100 m"
"#;

/// The seed preset with GPS surfacings and the VB filter with a NIS gate.
const SEED_GPS_T: &str = r#"
earth = "seed"
[trajectory]
latitude = "25 deg"
longitude = "120 deg"
depth = "20 m"
heading = "0 deg"
speed = "8 kn"
preset = { name = "seed-straight", duration = "400 s" }
[imu]
grade = "navigation-grade"
rate = "10 Hz"
{DVL}
lever_arm = ["0 m", "1 m", "0 m"]
[initial]
position = "1 m"
velocity = "0.05 m/s"
attitude = "0.005 deg"
[filter]
kind = "vb"
gate = 18.4
[filter.vb]
tau = 3.0
rho = 0.99
iterations = 3
[gps]
surface_at = ["60 s"]
surface_duration = "30 s"
vertical_speed = "0.5 m/s"
interval = "1 s"
sigma = "3 m"
max_depth = "0.5 m"
dvl_min_depth = "5 m"
lever_arm = ["0 m", "0 m", "1 m"]
"#;

fn segments() -> String {
    with_tables(SEGMENTS_T)
}

fn seed_gps() -> String {
    with_tables(SEED_GPS_T)
}

fn config_level() -> String {
    with_tables(CONFIG_LEVEL_T)
}

/// The two survey presets (their own keys; the rest as in SEED_GPS without GPS).
fn presets() -> Vec<(&'static str, String)> {
    let sg = seed_gps();
    let tail = sg.split("[imu]").nth(1).unwrap().split("[gps]").next().unwrap();
    let head = "[trajectory]\nlatitude = \"25 deg\"\nlongitude = \"120 deg\"\ndepth = \"20 m\"\nheading = \"0 deg\"\nspeed = \"1.5 m/s\"\n";
    vec![
        ("lawnmower", format!("{head}preset = {{ name = \"lawnmower\", lines = 2, line_length = \"100 m\", spacing = \"100 m\", turn_rate = \"3 deg/s\" }}\n[imu]{tail}")),
        (
            "dive",
            format!("{head}preset = {{ name = \"dive-transit-survey\", dive_depth = \"40 m\", vertical_speed = \"0.5 m/s\", transit_length = \"100 m\", lines = 2, line_length = \"100 m\", spacing = \"100 m\", turn_rate = \"3 deg/s\" }}\n[imu]{tail}"),
        ),
    ]
}

/// A leaf of a TOML document: the keys and array indices that lead to it.
#[derive(Clone, Debug)]
enum Step {
    Key(String),
    Index(usize),
}

fn leaves(v: &Value, at: &mut Vec<Step>, out: &mut Vec<(Vec<Step>, Value)>) {
    match v {
        Value::Table(t) => {
            for (k, x) in t {
                at.push(Step::Key(k.clone()));
                leaves(x, at, out);
                at.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                at.push(Step::Index(i));
                leaves(x, at, out);
                at.pop();
            }
        }
        _ => out.push((at.clone(), v.clone())),
    }
}

fn set(v: &mut Value, at: &[Step], new: Value) {
    match at.split_first() {
        None => *v = new,
        Some((Step::Key(k), rest)) => set(v.get_mut(k.as_str()).unwrap(), rest, new),
        Some((Step::Index(i), rest)) => set(v.get_mut(*i).unwrap(), rest, new),
    }
}

/// The dotted key, array indices left out (`dvl.lever_arm`, `trajectory.segment.duration`).
fn dotted(at: &[Step]) -> String {
    at.iter().filter_map(|s| if let Step::Key(k) = s { Some(k.as_str()) } else { None }).collect::<Vec<_>>().join(".")
}

/// `"1.5 m/s"` → the unit `m/s`, if the string is a number and a unit.
fn unit_of(s: &str) -> Option<String> {
    let t = s.trim();
    let split = (0..=t.len()).filter(|&i| t.is_char_boundary(i) && t[..i].trim().parse::<f64>().is_ok()).last()?;
    Some(t[split..].trim().to_string())
}

/// The absurd versions of one leaf (none for names and booleans).
fn absurd(v: &Value) -> Vec<Value> {
    match v {
        Value::String(s) => match unit_of(s) {
            Some(u) => ["1e30", "-1e30", "nan", "inf"].iter().map(|n| Value::String(format!("{n} {u}").trim().to_string())).collect(),
            None => vec![],
        },
        Value::Integer(_) | Value::Float(_) => vec![Value::Float(1e30), Value::Float(-1e30), Value::Float(f64::NAN), Value::Float(f64::INFINITY)],
        _ => vec![],
    }
}

/// Every absurd version of every leaf of `doc`, run by `run(path)`: exit 2 naming the key
/// (its last component at least: the parser's own messages show the line) and the file.
fn every_leaf_refused(name: &str, doc: &str, dir: &Path, run: &dyn Fn(&Path) -> Output) -> usize {
    let base: Value = toml::from_str(doc).unwrap();
    let mut all = Vec::new();
    leaves(&base, &mut Vec::new(), &mut all);
    let mut n = 0;
    let mut failures = Vec::new();
    for (at, v) in &all {
        for bad in absurd(v) {
            let mut d = base.clone();
            set(&mut d, at, bad.clone());
            let path = dir.join(format!("{name}-{n}.toml"));
            std::fs::write(&path, toml::to_string(&d).unwrap()).unwrap();
            let o = run(&path);
            let err = String::from_utf8_lossy(&o.stderr);
            let key = dotted(at);
            let leaf = key.rsplit('.').next().unwrap();
            let file = path.file_name().unwrap().to_str().unwrap();
            if o.status.code() != Some(2) || !err.contains(leaf) || !err.contains(file) {
                failures.push(format!("{key} = {bad}: exit {:?}: {}", o.status.code(), err.lines().take(4).collect::<Vec<_>>().join(" / ")));
            }
            n += 1;
        }
    }
    assert!(failures.is_empty(), "{name}: {} of {n} absurd values not refused by key:\n{}", failures.len(), failures.join("\n"));
    n
}

fn simulate(dir: &Path) -> impl Fn(&Path) -> Output + '_ {
    // A folder of each file's own: the runs accepted never write over one another.
    move |p: &Path| auvnav(&["simulate", p.to_str().unwrap(), "--runs", "1", "--out", dir.join(format!("out-{}", p.file_stem().unwrap().to_str().unwrap())).to_str().unwrap()])
}

#[test]
fn every_scenario_key_refuses_absurd_values_by_name() {
    let dir = tmp("scenario");
    let mut docs = vec![("segments", segments()), ("seed-gps", seed_gps())];
    docs.extend(presets().into_iter().map(|(n, d)| (n, d)));
    // The in-motion start's keys (`[initial] alignment`, `alignment_mode`).
    let in_motion = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/in-motion.toml")).unwrap().replacen("rate = \"100 Hz\"", "rate = \"20 Hz\"", 1);
    assert!(in_motion.contains("alignment_mode = \"in-motion\"") && in_motion.contains("rate = \"20 Hz\""));
    docs.push(("in-motion", in_motion));
    let run = simulate(&dir);
    let mut total = 0;
    for (name, doc) in &docs {
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, doc).unwrap();
        let o = run(&path);
        assert!(matches!(o.status.code(), Some(0) | Some(3)), "{name} as written: {}", String::from_utf8_lossy(&o.stderr));
        total += every_leaf_refused(name, doc, &dir, &run);
    }
    assert!(total > 300, "only {total} cases");
}

/// Tiny logs for the configurations: 40 s at rest, IMU 10 Hz, DVL and depth 1 Hz, a few fixes,
/// ranges and headings.
fn write_logs(dir: &Path) {
    let g = 9.79;
    let mut imu = String::from("# frame = rfu\n# angular_rate_unit = rad/s\n# specific_force_unit = m/s^2\ntime_s,wx,wy,wz,fx,fy,fz\n");
    for k in 0..400 {
        imu += &format!("{:.1},0,0,0,0,0,{g}\n", k as f64 * 0.1);
    }
    let mut dvl = String::from("# frame = rfu\n# velocity_unit = m/s\ntime_s,vx,vy,vz,valid\n");
    let mut depth = String::from("# depth_unit = m\ntime_s,depth\n");
    let mut fix = String::from("# angle_unit = deg\n# length_unit = m\ntime_s,lat,lon,sigma_north,sigma_east\n");
    let mut ranges = String::from("# angle_unit = deg\n# length_unit = m\ntime_s,beacon_lat,beacon_lon,beacon_depth,range,sigma\n");
    let mut heading = String::from("time_s,heading_deg,magnetic\n");
    for k in 1..40 {
        dvl += &format!("{k}.0,0,0,0,1\n");
        depth += &format!("{k}.0,50\n");
        if k % 10 == 5 {
            fix += &format!("{k}.0,30.0,120.0,2,2\n");
            ranges += &format!("{k}.0,30.001,120.001,100,160,1\n");
            heading += &format!("{k}.0,60,1\n");
        }
    }
    for (f, t) in [("imu.csv", imu), ("dvl.csv", dvl), ("depth.csv", depth), ("usbl.csv", fix.clone()), ("gps.csv", fix), ("ranges.csv", ranges), ("heading.csv", heading)] {
        std::fs::write(dir.join(f), t).unwrap();
    }
}

/// A process configuration with every key, aligned (`start.alignment`, `start.heading`).
const CONFIG_LEVEL_T: &str = r#"
description = "every key"
earth = "wgs84"
[logs]
imu = "imu.csv"
dvl = "dvl.csv"
depth = "depth.csv"
usbl = "usbl.csv"
gps = "gps.csv"
ranges = "ranges.csv"
heading = "heading.csv"
[start]
latitude = "30 deg"
longitude = "120 deg"
depth = "50 m"
alignment = "10 s"
heading = "60 deg"
[imu]
grade = "navigation-grade"
rate = "10 Hz"
max_gap = "0.5 s"
time_offset = "0 s"
{TRIADS}
{DVL}
lever_arm = ["0 m", "1 m", "0 m"]
time_offset = "0.1 s"
[dvl.beams]
angle = "30 deg"
count = 4
azimuth = "45 deg"
min_beams_for_3d = 3
sigma = "0.01 m/s"
vertical = "inflate"
vertical_sigma = "0.01 m/s"
[depth_sensor]
noise = "0.02 m"
interval = "1 s"
loop_time_constant = "20 s"
time_offset = "0 s"
[initial]
position = "1 m"
velocity = "0.05 m/s"
attitude = "0.01 deg"
heading = "0.2 deg"
[filter]
kind = "joseph"
gate_probability = 0.9999
gate_max_rejections = 10
max_step = "10 s"
[mounting.imu]
yaw = "1 deg"
pitch = "0.5 deg"
roll = "0.2 deg"
[mounting.dvl]
yaw = "45 deg"
[aiding]
usbl_lever_arm = ["0 m", "0 m", "0.3 m"]
usbl_latency = "1 s"
gps_lever_arm = ["0 m", "0 m", "1 m"]
range_lever_arm = ["0 m", "0 m", "0.5 m"]
heading_sigma = "1 deg"
heading_declination = "-3.5 deg"
"#;

#[test]
fn every_configuration_key_refuses_absurd_values_by_name() {
    let dir = tmp("config");
    write_logs(&dir);
    let run = |p: &Path| auvnav(&["process", "logs", p.to_str().unwrap(), "--out", dir.join(format!("out-{}", p.file_stem().unwrap().to_str().unwrap())).to_str().unwrap()]);
    // The given attitude and a start under way, with the mounting levers instead of the DVL's.
    let given = config_level()
        .replace("alignment = \"10 s\"\nheading = \"60 deg\"", "heading = \"60 deg\"\npitch = \"1 deg\"\nroll = \"-1 deg\"\nvelocity = [\"0 m/s\", \"0.1 m/s\", \"0 m/s\"]")
        .replace("lever_arm = [\"0 m\", \"1 m\", \"0 m\"]\n", "")
        .replace("[mounting.dvl]\nyaw = \"45 deg\"", "[mounting.dvl]\nmatrix = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\nlever_arm = [\"0 m\", \"1 m\", \"0 m\"]\n[mounting.imu.lever_arm]")
        .replace("[mounting.imu.lever_arm]", "")
        .replace("kind = \"joseph\"\ngate_probability = 0.9999", "kind = \"sage-husa\"\ngate = 18.4")
        .replace("max_step = \"10 s\"", "max_step = \"10 s\"\n[filter.sage_husa]\nfading = 0.98\nfloor = 0.1\nceiling = 10.0");
    let mut total = 0;
    for (name, doc) in [("level", config_level()), ("given", given)] {
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, &doc).unwrap();
        let o = run(&path);
        assert!(matches!(o.status.code(), Some(0) | Some(3)), "{name} as written: {}", String::from_utf8_lossy(&o.stderr));
        total += every_leaf_refused(name, &doc, &dir, &run);
    }
    assert!(total > 200, "only {total} cases");
}

/// The issue's own cases, and the edges of the documented ranges: each exits 2 with the
/// dotted key and its range in the message.
#[test]
fn the_issues_absurd_values_are_refused_with_the_key_and_its_range() {
    let dir = tmp("named");
    let run = simulate(&dir);
    let cases: &[(&str, &str, &str, &str)] = &[
        // (key written, as written in SEGMENTS, replaced by, the key named in the message)
        ("trajectory.speed", "speed = \"1.5 m/s\"", "speed = \"1e6 m/s\"", "0 … 30 m/s"),
        ("initial.position", "position = \"1 m\"", "position = \"1e30 m\"", "0 … 100000 m"),
        ("imu.rate", "rate = \"20 Hz\"", "rate = \"0 Hz\"", "1 … 10000 Hz"),
        ("trajectory.latitude", "latitude = \"30 deg\"", "latitude = \"95 deg\"", "-85 … 85 deg"),
        ("trajectory.segment.duration", "duration = \"20 s\"", "duration = \"-20 s\"", "> 0 … 2592000 s"),
        ("dvl.interval", "interval = \"1 s\"\noffset", "interval = \"-1 s\"\noffset", "> 0 … 3600 s"),
        ("depth_sensor.interval", "interval = \"1 s\"\nloop", "interval = \"0 s\"\nloop", "> 0 … 3600 s"),
        ("dvl.dropout_probability", "dropout_probability = \"1 %\"", "dropout_probability = \"150 %\"", "0 … 1"),
        ("mounting.dvl.lever_arm", "lever_arm = [\"0 m\", \"1 m\", \"-0.5 m\"]", "lever_arm = [\"0 m\", \"1 km\", \"-0.5 m\"]", "-100 … 100 m"),
        ("usbl.latency", "latency = \"1 s\"", "latency = \"-1 s\"", "0 … 60 s"),
        ("imu.gyro.markov_time", "markov_time = \"1 h\"", "markov_time = \"0 h\"", "> 0 …"),
        ("trajectory.segment.to", "to = \"60 m\"", "to = \"20 km\"", "-100 … 12000 m"),
        ("dvl.beams.outage.beams", "beams = [1]", "beams = [7]", "1 … 4"),
        ("filter.sage_husa.fading", "fading = 0.98", "fading = 1.5", "> 0 … 1"),
    ];
    for (key, from, to, range) in cases {
        assert!(segments().contains(from), "{from}");
        let text = segments().replacen(from, to, 1);
        let path = dir.join(format!("{}.toml", key.replace('.', "-")));
        std::fs::write(&path, text).unwrap();
        let o = run(&path);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{key}: {err}");
        assert!(err.contains(&format!("`{key}`")), "{key} not named: {err}");
        assert!(err.contains(range), "{key}: range {range} not in {err}");
        assert!(err.contains(path.to_str().unwrap()), "{key}: file not named: {err}");
    }
}

/// Durations and rates each in range whose product is out of reach (item 3): 30 days at
/// 10 kHz is 2.6·10¹⁰ IMU samples, ≈ 1.2 TB of truth. Refused at load with what it would need,
/// before anything is allocated: exit 2 well within a second's work, not an abort.
#[test]
fn a_duration_whose_memory_is_out_of_reach_is_refused_with_what_it_needs() {
    let dir = tmp("limits");
    let text = segments().replace("rate = \"20 Hz\"", "rate = \"10000 Hz\"").replacen("type = \"straight\"\nduration = \"20 s\"", "type = \"straight\"\nduration = \"2592000 s\"", 1);
    assert_ne!(text, segments());
    let path = dir.join("month.toml");
    std::fs::write(&path, text).unwrap();
    let t0 = std::time::Instant::now();
    let o = simulate(&dir)(&path);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("`imu.rate`") || err.contains("imu.rate"), "{err}");
    // (2 592 000 s + the other segments' < 100 s) × 10 000 Hz × 48 bytes a sample.
    let gb: f64 = err.split("would need ").nth(1).and_then(|r| r.split(" GB").next()).and_then(|x| x.parse().ok()).unwrap_or_else(|| panic!("no need in {err}"));
    let (lo, hi) = (2_592_000.0 * 1e4 * 48.0 / 1e9, 2_592_100.0 * 1e4 * 48.0 / 1e9);
    assert!(gb >= lo - 0.05 && gb <= hi + 0.05, "{gb} GB, expected {lo:.1} … {hi:.1}");
    assert!(t0.elapsed().as_secs_f64() < 20.0, "took {:?}", t0.elapsed());
}
