//! `process` on a configuration carrying a key that does not apply to recorded data exits 2
//! naming the key; every `[filter]` key of the shared schema takes effect (a changed value
//! changes the run or is reported in summary.json).

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn config_with(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let ex = root().join("examples/logs");
    let text = std::fs::read_to_string(ex.join("config.toml"))
        .unwrap()
        .replace("\"imu.csv\"", &format!("{:?}", ex.join("imu.csv")))
        .replace("\"dvl.csv\"", &format!("{:?}", ex.join("dvl.csv")))
        .replace("\"depth.csv\"", &format!("{:?}", ex.join("depth.csv")));
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, edit(text)).unwrap();
    p
}

fn process(cfg: &Path, out: &Path) -> std::process::Output {
    // A fresh folder: a previous test run's outputs would send this run to out-2.
    let _ = std::fs::remove_dir_all(out);
    Command::new(env!("CARGO_BIN_EXE_auvnav")).arg("process").arg(cfg).arg("--out").arg(out).output().unwrap()
}

#[test]
fn simulation_only_keys_are_refused_by_name() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("logs-keys");
    std::fs::create_dir_all(&dir).unwrap();
    for (table, line, key) in [
        ("[dvl]", "misalignment = [\"0 deg\", \"0 deg\", \"0.5 deg\"]", "dvl.misalignment"),
        ("[dvl]", "outages = [[\"10 s\", \"20 s\"]]", "dvl.outages"),
        ("[dvl]", "dropout_probability = \"3 %\"", "dvl.dropout_probability"),
        ("[dvl]", "outlier_probability = \"1 %\"", "dvl.outlier_probability"),
        ("[dvl]", "outlier_sigma = \"0.5 m/s\"", "dvl.outlier_sigma"),
        ("[dvl]", "max_altitude = \"200 m\"", "dvl.max_altitude"),
        ("[dvl]", "seabed_depth = \"300 m\"", "dvl.seabed_depth"),
        ("[depth_sensor]", "bias = \"0.05 m\"", "depth_sensor.bias"),
        ("[filter]", "no_such_key = 1", "no_such_key"),
        ("[filter]", "states = 14", "filter.states"),
        ("[filter]", "jacobians = \"first\"", "filter.jacobians"),
        ("[filter]", "discretisation = \"exact\"", "filter.discretisation"),
        ("[filter]", "gate_probability = 1.5", "filter.gate_probability"),
        ("[filter]", "gate = \"18\"\ngate_probability = 0.99", "filter.gate"),
        ("[filter]", "[filter.vb]\ntau = 3", "filter.vb"),
    ] {
        let name = key.replace('.', "-");
        let cfg = config_with(&dir, &name, |t| t.replace(table, &format!("{table}\n{line}")));
        let o = process(&cfg, &dir.join("out"));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{key}: {err}");
        assert!(err.contains(key.rsplit('.').next().unwrap()) && err.contains(&format!("{name}.toml")), "{key}: {err}");
    }
}

#[test]
fn filter_keys_take_effect_on_recorded_data() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("logs-filter-keys");
    std::fs::create_dir_all(&dir).unwrap();
    let summary = |name: &str, from: &str, to: &str| -> serde_json::Value {
        let cfg = config_with(&dir, name, |t| t.replace(from, to));
        let out = dir.join(format!("out-{name}"));
        let o = process(&cfg, &out);
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
    };
    let base = summary("base", "", "");
    assert_eq!(base["filter"]["jacobians"], "oc");
    assert_eq!(base["filter"]["states"], 13);
    let lat = |s: &serde_json::Value| s["final"]["lat_deg"].as_f64().unwrap();
    for (name, line, field, value) in [
        ("states16", "states = 16", "states", serde_json::json!(16)),
        ("estimate", "jacobians = \"estimate\"", "jacobians", serde_json::json!("estimate")),
        ("seed", "discretisation = \"seed\"", "discretisation", serde_json::json!("seed")),
        ("gate", "gate_probability = 0.5", "gate_probability", serde_json::json!(0.5)),
    ] {
        let s = summary(name, "[filter]", &format!("[filter]\n{line}"));
        assert_eq!(s["filter"][field], value, "{name}");
        // The estimate itself changes (a key that only changed the report would not).
        assert_ne!(lat(&s), lat(&base), "{name} did not change the run");
    }
    let s = summary("ud", "kind = \"joseph\"", "kind = \"ud\"");
    assert_eq!(s["filter"]["kind"], "ud");
    // U-D and Joseph are algebraically equal: the same track to rounding.
    assert!((lat(&s) - lat(&base)).abs() < 1e-9);
    let s16 = summary("states16b", "[filter]", "[filter]\nstates = 16");
    assert!(s16["estimated_sensor_errors"]["accel_bias_ug"].is_array(), "{}", s16["estimated_sensor_errors"]);
}
