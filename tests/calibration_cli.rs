//! `process logs` with a named `filter.states` layout (crate::nav::layout): `summary.json`
//! reports each estimated calibration with its σ; bad lists and σ keys exit 2 naming the key.

use std::path::{Path, PathBuf};
use std::process::Command;

fn config_with(dir: &Path, name: &str, filter: &str) -> PathBuf {
    let ex = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/logs");
    let text = std::fs::read_to_string(ex.join("config.toml"))
        .unwrap()
        .replace("\"imu.csv\"", &format!("{:?}", ex.join("imu.csv")))
        .replace("\"dvl.csv\"", &format!("{:?}", ex.join("dvl.csv")))
        .replace("\"depth.csv\"", &format!("{:?}", ex.join("depth.csv")))
        .replace("[filter]", &format!("[filter]\n{filter}"));
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn process(cfg: &Path, out: &Path) -> std::process::Output {
    // A fresh folder: a previous test run's outputs would send this run to out-2.
    let _ = std::fs::remove_dir_all(out);
    Command::new(env!("CARGO_BIN_EXE_auvnav")).arg("process").arg(cfg).arg("--out").arg(out).output().unwrap()
}

#[test]
fn summary_reports_each_calibration_with_its_sigma() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("calibration-cli");
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = config_with(&dir, "named", "states = [\"nav\", \"gyro_bias\", \"dvl_offset\", \"dvl_drift_angle\", \"dvl_scale\", \"dvl_misalignment\"]\ncalibration = { dvl_misalignment = \"1 deg\" }");
    let out = dir.join("out-named");
    let o = process(&cfg, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["filter"]["states"], 16);
    let cal = s["calibration"].as_array().expect("calibration");
    let get = |n: &str| cal.iter().find(|c| c["name"] == n).unwrap_or_else(|| panic!("{n} in {cal:?}"));
    for n in ["dvl_scale", "dvl_misalignment_x", "dvl_misalignment_y", "dvl_misalignment_z", "gyro_bias_z", "dvl_drift_angle", "dvl_offset"] {
        let c = get(n);
        assert!(c["value"].as_f64().unwrap().is_finite() && c["sigma"].as_f64().unwrap() > 0.0, "{c}");
    }
    assert_eq!(get("dvl_misalignment_z")["unit"], "deg");
    assert_eq!(get("dvl_scale")["unit"], "%");
    // The data shrink the yaw misalignment's σ below its 1° prior (the example logs turn).
    assert!(get("dvl_misalignment_z")["sigma"].as_f64().unwrap() < 1.0);
    // A count layout writes no calibration (golden summaries unchanged).
    let cfg = config_with(&dir, "count", "states = 13");
    let o = process(&cfg, &dir.join("out-count"));
    assert!(o.status.success());
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("out-count/summary.json")).unwrap()).unwrap();
    assert!(s.get("calibration").is_none());
}

#[test]
fn bad_layouts_exit_2_naming_the_key() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("calibration-cli-bad");
    std::fs::create_dir_all(&dir).unwrap();
    for (i, (filter, key)) in [
        ("states = [\"nav\", \"gyro_bias\", \"dvl_scael\"]", "filter.states"),
        ("states = [\"nav\", \"dvl_scale\"]", "filter.states"),
        ("states = [\"nav\", \"gyro_bias\", \"time_offset\"]", "needs `[filter.time_offset]`"),
        ("states = [\"nav\", \"gyro_bias\", \"dvl_misalignment\"]", "filter.calibration.dvl_misalignment"),
        ("calibration = { dvl_misalignment = \"1 deg\" }", "filter.calibration.dvl_misalignment"),
        ("calibration = { dvl_misalignment = \"1 deg\", scale = \"1 %\" }", "scale"),
        ("states = [\"nav\", \"gyro_bias\", \"dvl_scale\"]", "dvl.scale_factor_sigma"),
    ]
    .into_iter()
    .enumerate()
    {
        let cfg = config_with(&dir, &format!("bad{i}"), filter);
        // The last case: a listed block whose prior σ is 0.
        let text = std::fs::read_to_string(&cfg).unwrap().replace("scale_factor_sigma = \"0.002\"", "scale_factor_sigma = \"0\"");
        std::fs::write(&cfg, text).unwrap();
        let o = process(&cfg, &dir.join(format!("out{i}")));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{filter}: {err}");
        assert!(err.contains(key), "{filter}: {err}");
    }
}
