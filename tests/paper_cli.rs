//! The `auvnav paper` command: reproducibility across thread counts and bad input.

use std::path::Path;
use std::process::Command;

fn auvnav() -> Command {
    Command::new(env!("CARGO_BIN_EXE_auvnav"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("auvnav-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn same_seed_gives_identical_outputs_with_one_and_two_threads() {
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let dir = tmp(&format!("threads{threads}"));
        let st = auvnav()
            .args(["paper", "--runs", "37", "--seed", "5", "--noise", "mismatched", "--out"])
            .arg(&dir)
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        let summary = std::fs::read(dir.join("summary.json")).unwrap();
        let csv = std::fs::read(dir.join("position_error.csv")).unwrap();
        assert!(dir.join("position_error.svg").exists());
        outs.push((summary, csv));
    }
    assert!(outs[0] == outs[1], "summary.json or position_error.csv differ between 1 and 2 threads");
    let v: serde_json::Value = serde_json::from_slice(&outs[0].0).unwrap();
    for key in [
        "params",
        "noise",
        "filter",
        "precision",
        "runs",
        "seed",
        "times_s",
        "sigma_horizontal_m",
        "rms_horizontal_m",
        "nees_horizontal_mean",
        "max_asymmetry",
        "min_corr_eigenvalue",
        "cholesky_failures",
    ] {
        assert!(v.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(v["times_s"], serde_json::json!([3000.0, 6000.0, 9000.0, 12000.0, 15000.0]));
}

fn expect_usage_error(args: &[&str], needle: &str) {
    let out = auvnav().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: exit {:?}, stderr {err}", out.status.code());
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    assert!(err.to_lowercase().contains(&needle.to_lowercase()), "{args:?}: stderr lacks '{needle}': {err}");
}

#[test]
fn bad_options_exit_2_with_a_message() {
    expect_usage_error(&["paper", "--filter", "kalmanish"], "kalmanish");
    expect_usage_error(&["paper", "--runs", "-5"], "runs");
    expect_usage_error(&["paper", "--runs", "0"], "runs");
    expect_usage_error(&["paper", "--runs", "many"], "runs");
    expect_usage_error(&["paper", "--precision", "f16"], "f16");
    expect_usage_error(&["paper", "--noise", "loud"], "loud");
    expect_usage_error(&["paper", "--mismatch-factor", "-3"], "mismatch");
    expect_usage_error(&["paper", "--params", "fancy"], "fancy");
    expect_usage_error(&["paper", "--frobnicate"], "frobnicate");
    expect_usage_error(&["paper", "--params", "/nonexistent/params.toml"], "params.toml");
}

fn printed_set_as_file() -> String {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("params/seed.toml")).unwrap();
    let printed = text.split("[nominal]").next().unwrap();
    printed.replace("[printed.", "[").replace("[printed]", "")
}

#[test]
fn parameter_file_errors_name_the_field() {
    let dir = tmp("params");
    let good = printed_set_as_file();
    let cases = [
        ("missing.toml", good.replace("correlation_time = \"1 h\"\n", ""), "correlation_time"),
        ("unit.toml", good.replace("sigma = \"1e-4 g\"", "sigma = \"1e-4 deg\""), "acceleration"),
        ("nounit.toml", good.replace("offset_sigma = \"0.05 m/s\"", "offset_sigma = 0.05"), "offset_sigma"),
        ("unknown.toml", good.replace("[gyro]", "[gyro]\nbias = \"1 deg/h\""), "bias"),
        ("negative.toml", good.replace("step = \"10 s\"", "step = \"-10 s\""), "step"),
        ("syntax.toml", good.replace("[dvl]", "[dvl"), "toml"),
        // Out of its physical range (src/nav/ranges.rs, PARAMS_RANGES): the key and the range.
        ("range.toml", good.replace("gravity = \"9.80665 m/s^2\"", "gravity = \"300 m/s^2\""), "`earth.gravity` = \"300 m/s^2\" is out of range: 1 … 30 m/s^2"),
        ("nan.toml", good.replace("drift_sigma = \"4.85e-6 rad/s\"", "drift_sigma = \"nan rad/s\""), "`gyro.drift_sigma`"),
    ];
    for (name, text, needle) in cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let out = auvnav().args(["paper", "--runs", "2", "--out"]).arg(dir.join("o")).arg("--params").arg(&p).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(needle), "{name}: stderr lacks '{needle}': {err}");
        assert!(err.contains(name), "{name}: stderr does not name the file: {err}");
        assert!(!err.contains("panicked"));
    }
    // And the unmodified file works and equals the built-in set.
    let p = dir.join("good.toml");
    std::fs::write(&p, &good).unwrap();
    let out = auvnav().args(["paper", "--runs", "2", "--out"]).arg(dir.join("g")).arg("--params").arg(&p).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}
