//! Sharded Monte Carlo (`--shard I/N`, `auvnav merge`): the merge of the shards of a study
//! equals the single process's outputs byte for byte (the oracle: the same command run once,
//! with every run in one process), for `paper`, `simulate` and `compare`, with a run count
//! that does not divide into the shards; bad merges are refused with exit 2, naming the folder
//! and the field.

use std::path::{Path, PathBuf};
use std::process::Command;

fn auvnav(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_auvnav")).args(args).output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn ok(args: &[&str]) -> String {
    let (code, out, err) = auvnav(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    out
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auvnav-shard-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every file of `a` equals the one of `b` (and both hold the same files); `mask` rewrites a
/// file's text first (to blank wall-time fields).
fn same_files(a: &Path, b: &Path, mask: &dyn Fn(&str, String) -> String) {
    let names = |d: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    };
    let (na, nb) = (names(a), names(b));
    assert_eq!(na, nb, "{} vs {}", a.display(), b.display());
    assert!(na.iter().any(|n| n == "summary.json"), "{na:?}");
    for n in &na {
        let (x, y) = (std::fs::read(a.join(n)).unwrap(), std::fs::read(b.join(n)).unwrap());
        let (x, y) = (mask(n, String::from_utf8(x).unwrap()), mask(n, String::from_utf8(y).unwrap()));
        assert!(x == y, "{n} differs between the single run {} and the merge {}", a.display(), b.display());
    }
}

fn no_mask(_: &str, t: String) -> String {
    t
}

/// Run `args` once with every run, and as `n` shards merged; compare every output file.
fn shards_merge_to_the_single_run(name: &str, args: &[&str], n: usize, mask: &dyn Fn(&str, String) -> String) -> Vec<PathBuf> {
    let single = tmp(&format!("{name}-single"));
    ok(&[args, &["--out", s(&single)]].concat());
    let dirs: Vec<PathBuf> = (1..=n).map(|i| tmp(&format!("{name}-shard{i}"))).collect();
    // Shards in reverse order, and the merge given them shuffled: neither order matters.
    for (i, d) in dirs.iter().enumerate().rev() {
        let spec = format!("{}/{n}", i + 1);
        let out = ok(&[args, &["--shard", &spec, "--out", s(d)]].concat());
        assert!(out.contains(&format!("wrote shard {spec}")), "{out}");
        assert!(d.join("shard.json").exists() && !d.join("summary.json").exists());
    }
    let merged = tmp(&format!("{name}-merged"));
    let mut m = vec!["merge".to_string()];
    m.extend(dirs.iter().rev().map(|d| s(d).to_string()));
    m.extend(["--out".to_string(), s(&merged).to_string()]);
    ok(&m.iter().map(String::as_str).collect::<Vec<_>>());
    same_files(&single, &merged, mask);
    dirs
}

/// 50 runs = 7 chunks of 8 (the last of 2) over 3 shards of 2, 2 and 3 chunks; with the RTS
/// smoother and fixes (their sums too), and an adaptive filter (run 0's own diagnostics come
/// from shard 1, failed updates and the gate's counts are summed over shards).
#[test]
fn paper_shards_merge_to_the_single_run_bit_for_bit() {
    shards_merge_to_the_single_run("paper", &["paper", "--runs", "50", "--seed", "7", "--smooth", "--fixes", "1800 s,5 m"], 3, &no_mask);
    shards_merge_to_the_single_run(
        "paper-vb",
        &["paper", "--runs", "19", "--filter", "vb", "--noise", "mismatched", "--gate-probability", "0.999", "--precision", "f32"],
        3,
        &no_mask,
    );
}

/// A run count smaller than the chunks × shards: 10 runs = 2 chunks of 8 over 3 shards, so
/// shard 1 holds none; it is still a shard and the merge is still exact.
#[test]
fn an_empty_shard_is_merged() {
    let dirs = shards_merge_to_the_single_run("paper-empty", &["paper", "--runs", "10"], 3, &no_mask);
    assert_eq!(std::fs::metadata(dirs[0].join("partials.bin")).unwrap().len(), 0);
}

/// A short version of the seed's straight run (600 s), 10 runs = 3 chunks of 4 (the last of 2)
/// over 3 shards, with the smoother; run 0's trajectory (nav.csv) is run again by the merge.
#[test]
fn simulate_shards_merge_to_the_single_run_bit_for_bit() {
    let text = std::fs::read_to_string("scenarios/seed-straight.toml").unwrap().replace("duration = \"15000 s\"", "duration = \"600 s\"");
    let dir = tmp("scenario");
    std::fs::create_dir_all(&dir).unwrap();
    let sc = dir.join("short.toml");
    std::fs::write(&sc, text).unwrap();
    shards_merge_to_the_single_run("simulate", &["simulate", s(&sc), "--runs", "10", "--smooth"], 3, &no_mask);
}

/// A scenario file `name.toml` in a fresh folder, from `text`.
fn scenario_file(name: &str, text: &str) -> PathBuf {
    let dir = tmp(&format!("scenario-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// The USBL survey shortened to one 600 m line (about 420 s, 13 fixes a run with 5 %
/// outliers), so that its fix metrics (per-source tallies, rejected-by-reason counts, RMS
/// before and after smoothing, CEP50/95 over every epoch of every run) come from 3 uneven
/// shards: 11 runs = 3 chunks of 4, 4 and 3 runs, one per shard.
fn short_usbl() -> PathBuf {
    let text = std::fs::read_to_string("scenarios/usbl-survey.toml").unwrap().replace("lines = 12, line_length = \"2.5 km\"", "lines = 1, line_length = \"0.6 km\"");
    assert!(text.contains("lines = 1,"), "the survey's preset changed: update the test");
    scenario_file("usbl-short", &text)
}

/// The seed's straight run shortened to 600 s, with a beacon ranged every 10 s and a USBL
/// fix every 60 s.
fn short_beacons() -> PathBuf {
    let text = std::fs::read_to_string("scenarios/seed-straight.toml").unwrap().replace("duration = \"15000 s\"", "duration = \"600 s\"");
    let text = format!(
        "{text}\n[beacons]\ninterval = \"10 s\"\nsigma = \"1 m\"\nlever_arm = [\"0 m\", \"0.5 m\", \"0.4 m\"]\n[[beacons.beacon]]\neast = \"400 m\"\nnorth = \"300 m\"\ndepth = \"400 m\"\n"
    );
    scenario_file("beacons-short", &text)
}

/// Fix and range metrics shard: a USBL scenario (with the smoother: the smoothed fix errors
/// too) and a beacon scenario, 3 uneven shards each; the merge equals the single process byte
/// for byte, summary.json's `fixes` included (checked present, so that the comparison is not
/// vacuous).
#[test]
fn aided_simulate_shards_merge_to_the_single_run_bit_for_bit() {
    let u = short_usbl();
    shards_merge_to_the_single_run("usbl", &["simulate", s(&u), "--runs", "11", "--smooth"], 3, &no_mask);
    let b = short_beacons();
    shards_merge_to_the_single_run("beacons", &["simulate", s(&b), "--runs", "9"], 3, &no_mask);
    for (name, key) in [("usbl", "usbl"), ("beacons", "ranges")] {
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(tmp_kept(&format!("{name}-merged")).join("summary.json")).unwrap()).unwrap();
        let m = &v["fixes"]["metrics"];
        assert!(m[key]["emitted"].as_u64().unwrap() > 20, "{name}: {m}");
        assert!(m["cep95_m"].as_f64().unwrap() >= m["cep50_m"].as_f64().unwrap(), "{name}: {m}");
    }
}

/// `compare --scenario`: every filter's closed-loop Monte Carlo of the short beacon scenario,
/// 6 runs = 2 chunks over 3 shards (one empty per filter); equal except wall time.
#[test]
fn compare_scenario_shards_merge_to_the_single_run_except_wall_time() {
    let b = short_beacons();
    shards_merge_to_the_single_run("compare-scenario", &["compare", "--scenario", s(&b), "--runs", "6"], 3, &mask_us_per_step);
}

/// A folder [`tmp`] named, without clearing it.
fn tmp_kept(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("auvnav-shard-{}-{name}", std::process::id()))
}

/// `us_per_step` is wall time: blanked in summary.json, the CSVs and compare.md.
fn mask_us_per_step(name: &str, text: String) -> String {
    if name.ends_with(".json") {
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        fn strip(v: &mut serde_json::Value) {
            match v {
                serde_json::Value::Object(m) => {
                    m.remove("us_per_step");
                    m.remove("time_per_step_us");
                    m.values_mut().for_each(strip);
                }
                serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
                _ => {}
            }
        }
        strip(&mut v);
        return v.to_string();
    }
    let sep = if name.ends_with(".csv") { ',' } else { '|' };
    let mut col = None;
    text.lines()
        .map(|l| {
            let cells: Vec<&str> = l.split(sep).collect();
            if let Some(i) = cells.iter().position(|c| c.contains("us_per_step") || c.contains("µs") || c.contains("time_per_step")) {
                col = Some(i);
            }
            match col {
                Some(i) if cells.len() > i && !l.is_empty() => cells.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, c)| *c).collect::<Vec<_>>().join(&sep.to_string()),
                _ => l.to_string(),
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Both seed cases, every filter and `kf-true`: 14 Monte Carlos of 20 runs (3 chunks) in 3
/// shards; equal except the wall-time column.
#[test]
fn compare_shards_merge_to_the_single_run_except_wall_time() {
    shards_merge_to_the_single_run("compare", &["compare", "--runs", "20"], 3, &mask_us_per_step);
}

/// Huang et al.'s example (every filter in one Monte Carlo of chunks of 8 runs): 21 runs = 3
/// chunks (the last of 5) over 2 shards; the VB filter's failed-update count, run 0's
/// diagnostics and each run's monitor outcome come back from the shards, and f32.
#[test]
fn compare_huang2018_shards_merge_to_the_single_run_except_wall_time() {
    shards_merge_to_the_single_run("compare-huang", &["compare", "--case", "huang2018", "--runs", "21"], 2, &mask_us_per_step);
    shards_merge_to_the_single_run("compare-huang-f32", &["compare", "--case", "huang2018", "--runs", "9", "--precision", "f32"], 3, &mask_us_per_step);
}

fn refused(args: &[&str], expect: &[&str]) {
    let (code, _, err) = auvnav(args);
    assert_eq!(code, 2, "{args:?}: {err}");
    for e in expect {
        assert!(err.contains(e), "{args:?}: `{e}` not in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_shards_and_bad_merges_are_refused_naming_the_folder_and_the_field() {
    let base = ["paper", "--runs", "20"];
    let shard = |name: &str, spec: &str, extra: &[&str]| {
        let d = tmp(name);
        ok(&[&base[..], extra, &["--shard", spec, "--out", s(&d)]].concat());
        d
    };
    for spec in ["0/3", "4/3", "1/21", "2", "a/3"] {
        refused(&[&base[..], &["--shard", spec]].concat(), &["--shard", spec]);
    }
    let (a1, a2) = (shard("a1", "1/2", &[]), shard("a2", "2/2", &[]));
    let b2 = shard("b2", "2/2", &["--seed", "9"]);
    let c2 = shard("c2", "2/3", &[]);
    let out = tmp("bad-out");
    let o = s(&out);
    // A shard of another study: the option is named, with both folders.
    refused(&["merge", s(&a1), s(&b2), "--out", o], &[s(&b2), "`seed`", "9", s(&a1)]);
    // Another shard count.
    refused(&["merge", s(&a1), s(&c2), "--out", o], &[s(&c2), "`shards`"]);
    // The same shard twice; a missing shard.
    refused(&["merge", s(&a1), s(&a1), "--out", o], &["given twice", s(&a1)]);
    refused(&["merge", s(&a2), "--out", o], &["shard 1/2 missing"]);
    // A folder that is no (complete) shard.
    let empty = tmp("empty");
    std::fs::create_dir_all(&empty).unwrap();
    refused(&["merge", s(&a1), s(&empty), "--out", o], &[s(&empty), "shard.json"]);
    // A damaged partials.bin: the size is checked against the manifest, a record's content
    // against the study (the byte offset is named).
    let bin = a2.join("partials.bin");
    let good = std::fs::read(&bin).unwrap();
    std::fs::write(&bin, &good[..good.len() - 8]).unwrap();
    refused(&["merge", s(&a1), s(&a2), "--out", o], &["partials.bin", "`bytes`"]);
    let mut bad = good.clone();
    bad[8..16].copy_from_slice(&99u64.to_le_bytes());
    std::fs::write(&bin, &bad).unwrap();
    refused(&["merge", s(&a1), s(&a2), "--out", o], &["partials.bin", "byte offset 0", "chunk 99"]);
    std::fs::write(&bin, &good).unwrap();
    ok(&["merge", s(&a1), s(&a2), "--out", o]);
    assert!(out.join("summary.json").exists());
    // A parameter file changed between the shards and the merge (the merge runs the
    // covariance run again from it) is refused by name.
    let text = std::fs::read_to_string("params/seed.toml").unwrap();
    let printed = text.split("[nominal]").next().unwrap().replace("[printed.", "[").replace("[printed]", "");
    let pdir = tmp("params");
    std::fs::create_dir_all(&pdir).unwrap();
    let pfile = pdir.join("set.toml");
    std::fs::write(&pfile, &printed).unwrap();
    let (p1, p2) = (shard("p1", "1/2", &["--params", s(&pfile)]), shard("p2", "2/2", &["--params", s(&pfile)]));
    std::fs::write(&pfile, printed.replacen("step = \"10 s\"", "step = \"5 s\"", 1)).unwrap();
    refused(&["merge", s(&p1), s(&p2), "--out", o], &["`params`", "changed"]);
    // A shard of another case of compare is refused by the option that differs.
    let (h1, h2) = (tmp("h1"), tmp("h2"));
    ok(&["compare", "--case", "huang2018", "--runs", "4", "--shard", "1/2", "--out", s(&h1)]);
    ok(&["compare", "--case", "seed", "--runs", "4", "--shard", "2/2", "--out", s(&h2)]);
    refused(&["merge", s(&h1), s(&h2), "--out", o], &["`case`"]);
}

/// The Monte Carlo's monitor tally (each run's NIS summed into windows as it runs, then only
/// counts per DVL epoch kept) gives the verdict the per-run sequences give (oracle: every run's
/// whole (time, NIS) sequence from `run_once`, tested by `Monitor::first_alarm` as the monitor
/// did before), in a configuration where some runs alarm and some do not.
#[test]
fn the_monitor_tally_equals_the_verdict_over_whole_nis_sequences() {
    use auvnav::analysis::cases::{monitor_of, window_test};
    use auvnav::analysis::consistency::{Monitor, MonitorConfig, Tail};
    use auvnav::filters::FilterKind;
    use auvnav::math::words::ChunkPlan;
    use auvnav::sim::closed_loop::{self, RunOptions, WindowTest};
    use auvnav::sim::scenario::Scenario;
    let text = std::fs::read_to_string("scenarios/seed-straight.toml").unwrap().replace("duration = \"15000 s\"", "duration = \"1500 s\"");
    let sc = Scenario::from_str(&text, "short").unwrap();
    let truth = closed_loop::truth(&sc);
    let cfg = MonitorConfig { window: 7, false_alarm: 0.5, tail: Tail::Upper };
    let (runs, seed) = (10, 3);
    let alarm = window_test(cfg);
    let test = WindowTest { window: cfg.window, first_alarm: &alarm };
    let mc = closed_loop::monte_carlo_planned(&sc, &truth, FilterKind::Joseph, runs, seed, None, Some(&test), &mut ChunkPlan::All, &|_| {}).unwrap().unwrap();
    let mut firsts = Vec::new();
    let mut seqs = Vec::new();
    for r in 0..runs {
        let res = closed_loop::run_once(&sc, &truth, FilterKind::Joseph, seed, r as u64, &RunOptions::default()).unwrap();
        let nis: Vec<f64> = res.update_nis.iter().map(|p| p.1).collect();
        if let Some(k) = Monitor::new(cfg, 2, nis.len()).first_alarm(&nis) {
            firsts.push(res.update_nis[k].0);
        }
        seqs.push(res.update_nis);
    }
    firsts.sort_by(f64::total_cmp);
    let n = firsts.len();
    assert!(n > 0 && n < runs, "the case must have alarmed and quiet runs: {n} of {runs}");
    let median = if n % 2 == 1 { firsts[n / 2] } else { 0.5 * (firsts[n / 2 - 1] + firsts[n / 2]) };
    let m = monitor_of(&mc);
    assert_eq!((m.alarmed_runs, m.alarm), (n, 2 * n > runs));
    assert_eq!(m.first_alarm_s.map(f64::to_bits), Some(median.to_bits()));
    assert_eq!(m.earliest_alarm_s, Some(firsts[0]));
    let t0 = firsts[0];
    let after = seqs.iter().flatten().filter(|(t, _)| *t > t0).count() as u64;
    assert_eq!(mc.monitor.updates_after_earliest_alarm(), after);
    assert_eq!(mc.monitor.updates.iter().sum::<u64>(), seqs.iter().map(Vec::len).sum::<usize>() as u64);
}
