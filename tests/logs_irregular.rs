//! No fixed-rate assumption: the example mission's IMU made at 200 Hz and thinned to an
//! irregular clock (each row 5, 10 or 15 ms after the previous one, at random), written as a
//! CSV log without `imu.rate`, navigates through `process logs` as well as the regular 10 Hz
//! example does: error against the truth (examples/logs/truth.csv, the oracle) below the same
//! 2 m bound over ≈ 500 m.

use auvnav::sim::closed_loop::truth;
use auvnav::sim::imu::ImuSim;
use auvnav::sim::scenario::Scenario;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::io::Write;
use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn table(p: &std::path::Path) -> Vec<HashMap<String, String>> {
    let mut r = csv::Reader::from_path(p).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records().map(|x| h.iter().cloned().zip(x.unwrap().iter().map(String::from)).collect()).collect()
}

#[test]
fn an_irregular_imu_clock_still_navigates() {
    let ex = root().join("examples/logs");
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("logs-irregular");
    std::fs::create_dir_all(&dir).unwrap();
    let sc = Scenario::from_file(&ex.join("scenario.toml")).unwrap().with_imu_rate(200.0).unwrap();
    let tr = truth(&sc);
    let mut rng_imu = ChaCha8Rng::seed_from_u64(7);
    let mut imu = ImuSim::new(&sc.imu, sc.dt, &mut rng_imu);
    let mut pick = ChaCha8Rng::seed_from_u64(11);
    let mut f = std::io::BufWriter::new(std::fs::File::create(dir.join("imu.csv")).unwrap());
    writeln!(f, "# irregular clock\n# frame = rfu\n# angular_rate_unit = rad/s\n# specific_force_unit = m/s^2\ntime_s,wx,wy,wz,fx,fy,fz").unwrap();
    let mut next = 1usize;
    let (mut rows, mut steps) = (0usize, [0usize; 3]);
    for (k, s) in tr.imu.iter().enumerate() {
        let m = imu.measure(s, &mut rng_imu);
        if k + 1 == next {
            let (w, a) = (m.dtheta / sc.dt, m.dv / sc.dt);
            writeln!(f, "{:.4},{:.12},{:.12},{:.12},{:.9},{:.9},{:.9}", (k + 1) as f64 * sc.dt, w.x, w.y, w.z, a.x, a.y, a.z).unwrap();
            let step = pick.gen_range(1..=3);
            steps[step - 1] += 1;
            next += step;
            rows += 1;
        }
    }
    drop(f);
    assert!(steps.iter().all(|&n| n > rows / 4), "steps of 5/10/15 ms all present: {steps:?}");
    let text = std::fs::read_to_string(ex.join("config.toml"))
        .unwrap()
        .replace("rate = \"10 Hz\"\n", "")
        .replace("\"imu.csv\"", &format!("{:?}", dir.join("imu.csv")))
        .replace("\"dvl.csv\"", &format!("{:?}", ex.join("dvl.csv")))
        .replace("\"depth.csv\"", &format!("{:?}", ex.join("depth.csv")));
    assert!(!text.contains("rate ="));
    std::fs::write(dir.join("config.toml"), text).unwrap();
    let out = dir.join("out");
    // A fresh folder: a previous test run's outputs would send this run to out-2.
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(env!("CARGO_BIN_EXE_auvnav")).args(["process"]).arg(dir.join("config.toml")).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["imu_clock"], "the rows' own times");
    assert_eq!(s["logs"]["imu"]["records_used"], s["logs"]["imu"]["records_read"], "{}", s["logs"]["imu"]);
    let truth: HashMap<i64, HashMap<String, String>> =
        table(&ex.join("truth.csv")).into_iter().map(|r| ((r["time_s"].parse::<f64>().unwrap() * 100.0).round() as i64, r)).collect();
    let (mut max_err, mut n) = (0.0f64, 0);
    for r in table(&out.join("track.csv")) {
        let g = |m: &HashMap<String, String>, k: &str| m[k].parse::<f64>().unwrap();
        let Some(t) = truth.get(&((g(&r, "time_s") * 100.0).round() as i64)) else { continue };
        let dn = (g(&r, "lat_deg") - g(t, "lat_deg")).to_radians() * 6_351_000.0 * 1.0023;
        let de = (g(&r, "lon_deg") - g(t, "lon_deg")).to_radians() * 6_383_000.0 * g(t, "lat_deg").to_radians().cos();
        max_err = max_err.max(dn.hypot(de));
        n += 1;
    }
    assert!(n > 300, "{n} epochs compared (track times on the DVL's)");
    assert!(max_err < 2.0, "max horizontal error {max_err:.2} m");
}
