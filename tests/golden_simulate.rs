//! Golden outputs of `auvnav simulate` (recorded by `scripts/golden.sh` before the engine was
//! rebuilt around `Navigator`): every scenario × every filter kind, 2 runs, seed 1. They prove
//! that a refactoring changed nothing; correctness is tested elsewhere against independent
//! oracles. Numbers in summary.json must agree to 1e-12 relative (the engine computes its
//! intervals as differences of event times where the old loop used the configured constant, a
//! last-bit change), nav.csv (thinned by the script) to one unit of its last printed digit.
//! The `--conventional` folders were re-recorded once (same commands) when the conventional
//! update became P − K (H P) instead of (I − K H) P: an arithmetic change, not a refactoring
//! (summary numbers moved by ≤ 3.1e-12 relative on seed-straight's 15 000 s, ≤ 1e-13 on the
//! others; nav.csv unchanged in its printed digits). tests/structured_kernels.rs checks the
//! new grouping against the old to rounding at every step.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

const KINDS: [&str; 6] = ["conventional", "joseph", "sage-husa", "vb", "ud", "sqrt"];

fn close(a: f64, b: f64, abs: f64) -> bool {
    a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs()) + abs
}

fn cmp_json(path: &str, a: &Value, b: &Value, diffs: &mut Vec<String>) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let (kx, ky): (Vec<_>, Vec<_>) = (x.keys().collect(), y.keys().collect());
            if kx != ky {
                diffs.push(format!("{path}: keys {kx:?} vs {ky:?}"));
                return;
            }
            for k in x.keys() {
                cmp_json(&format!("{path}.{k}"), &x[k], &y[k], diffs);
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                cmp_json(&format!("{path}[{i}]"), p, q, diffs);
            }
        }
        (Value::Number(x), Value::Number(y)) => {
            let (p, q) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            if !close(p, q, 0.0) {
                diffs.push(format!("{path}: {p} vs {q}"));
            }
        }
        _ if a == b => {}
        _ => diffs.push(format!("{path}: {a} vs {b}")),
    }
}

/// One unit of the last printed digit of a CSV field (`1.2345` → 1e-4, `-9.39e-3` → 1e-9).
fn last_digit(s: &str) -> f64 {
    let (mant, exp) = match s.find(['e', 'E']) {
        Some(i) => (&s[..i], s[i + 1..].parse::<i32>().unwrap_or(0)),
        None => (s, 0),
    };
    let decimals = mant.find('.').map(|i| mant.len() - i - 1).unwrap_or(0) as i32;
    10f64.powi(exp - decimals)
}

fn thin(rows: &[String], stride: usize) -> Vec<String> {
    let n = rows.len();
    rows.iter().enumerate().filter(|(i, _)| i % stride == 0 || *i + 1 == n).map(|(_, r)| r.clone()).collect()
}

fn check(scenario: &Path, kind: &str, golden: &Path) -> Vec<String> {
    let out = std::env::temp_dir().join(format!("auvnav-golden-{}-{kind}-{}", scenario.file_stem().unwrap().to_string_lossy(), std::process::id()));
    let st = Command::new(env!("CARGO_BIN_EXE_auvnav"))
        .args(["simulate", scenario.to_str().unwrap(), "--runs", "2", "--seed", "1", "--filter", kind, "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let mut diffs = Vec::new();
    let a: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let b: Value = serde_json::from_str(&std::fs::read_to_string(golden.join("summary.json")).unwrap()).unwrap();
    cmp_json("summary", &a, &b, &mut diffs);
    let new = std::fs::read_to_string(out.join("nav.csv")).unwrap();
    let old = std::fs::read_to_string(golden.join("nav.csv")).unwrap();
    let mut new_lines = new.lines();
    let mut old_lines = old.lines();
    if new_lines.next() != old_lines.next() {
        diffs.push("nav.csv header differs".into());
    }
    let rows: Vec<String> = new_lines.map(str::to_string).collect();
    let stride = rows.len().div_ceil(200).max(1);
    let rows = thin(&rows, stride);
    let old_rows: Vec<&str> = old_lines.collect();
    if rows.len() != old_rows.len() {
        diffs.push(format!("nav.csv: {} rows vs {}", rows.len(), old_rows.len()));
    }
    for (i, (r, o)) in rows.iter().zip(&old_rows).enumerate() {
        for (j, (x, y)) in r.split(',').zip(o.split(',')).enumerate() {
            let y: &str = y;
            if x == y {
                continue;
            }
            match (x.parse::<f64>(), y.parse::<f64>()) {
                (Ok(p), Ok(q)) if close(p, q, 1.01 * last_digit(y).max(last_digit(x))) => {}
                _ => diffs.push(format!("nav.csv row {i} col {j}: {x} vs {y}")),
            }
        }
    }
    let _ = std::fs::remove_dir_all(&out);
    diffs.into_iter().map(|d| format!("{} {kind}: {d}", scenario.display())).collect()
}

#[test]
fn simulate_reproduces_the_golden_outputs_for_every_scenario_and_filter() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut scenarios: Vec<PathBuf> = std::fs::read_dir(root.join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    scenarios.sort();
    let mut jobs = Vec::new();
    for s in &scenarios {
        let name = s.file_stem().unwrap().to_string_lossy().to_string();
        for k in KINDS {
            let g = root.join("tests/golden/simulate").join(format!("{name}--{k}"));
            if g.exists() {
                jobs.push((s.clone(), k, g));
            }
        }
    }
    assert!(jobs.len() >= 30, "golden files missing: {}", jobs.len());
    let diffs: Vec<String> = std::thread::scope(|sc| {
        let handles: Vec<_> = jobs.chunks(jobs.len().div_ceil(2)).map(|c| sc.spawn(move || c.iter().flat_map(|(s, k, g)| check(s, k, g)).collect::<Vec<_>>())).collect();
        handles.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    assert!(diffs.is_empty(), "{} differences:\n{}", diffs.len(), diffs.iter().take(120).cloned().collect::<Vec<_>>().join("\n"));
}
