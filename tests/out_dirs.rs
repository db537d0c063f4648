//! Output folders (issue 9): no command overwrites a previous run's outputs unless `--force`
//! (crate::report::out_dir), and a study whose CPU time is out of reach is refused with what it
//! would need (crate::report::limits).
//!
//! Oracles: the bytes of every file of the first run, read before the second run and compared
//! after it; the same command and seed giving the same bytes (so the numbered folder holds a
//! whole run, not a partial one); the file listing of the folders; the closed-form CPU estimate
//! runs × epochs × cost against the limit.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn auvnav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_auvnav")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap()
}

fn ok(args: &[&str]) -> String {
    let o = auvnav(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(0), "{args:?}: {err}");
    err
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every file of `dir` (names and bytes).
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir).unwrap().map(|e| e.unwrap()).filter(|e| e.path().is_file()).map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap())).collect()
}

fn numbered(dir: &Path, k: usize) -> PathBuf {
    dir.with_file_name(format!("{}-{k}", dir.file_name().unwrap().to_string_lossy()))
}

#[test]
fn a_rerun_goes_to_dir_2_and_leaves_the_first_outputs_byte_identical() {
    let base = tempfile::tempdir().unwrap();
    let d = base.path().join("paper");
    let args = |d: &Path| vec!["paper".to_string(), "--runs".into(), "2".into(), "--out".into(), s(d).into()];
    let run = |d: &Path| ok(&args(d).iter().map(String::as_str).collect::<Vec<_>>());
    run(&d);
    let first = files(&d);
    assert!(first.contains_key("summary.json") && first.contains_key("position_error.svg"), "{:?}", first.keys());
    let err = run(&d);
    let d2 = numbered(&d, 2);
    assert!(err.contains(&format!("writing to {}", d2.display())), "{err}");
    assert_eq!(files(&d), first, "the first run's outputs changed");
    // Same command, same seed: the numbered folder holds the whole run, byte for byte.
    assert_eq!(files(&d2), first);
    // A third run: -3, the first two untouched.
    run(&d);
    assert_eq!((files(&d), files(&d2)), (first.clone(), first.clone()));
    assert_eq!(files(&numbered(&d, 3)), first);
}

#[test]
fn force_replaces_the_outputs_of_the_same_names_and_keeps_other_files() {
    let base = tempfile::tempdir().unwrap();
    let (plain, d) = (base.path().join("plain"), base.path().join("forced"));
    ok(&["paper", "--runs", "2", "--out", s(&plain)]);
    // A smoothed run first: it writes position_error_smoothed.csv, which a plain run does not.
    ok(&["paper", "--runs", "2", "--smooth", "--out", s(&d)]);
    assert!(d.join("position_error_smoothed.csv").exists());
    std::fs::write(d.join("notes.txt"), "mine").unwrap();
    let err = ok(&["paper", "--runs", "2", "--force", "--out", s(&d)]);
    assert!(!err.contains("writing to"), "{err}");
    assert!(!numbered(&d, 2).exists());
    let mut now = files(&d);
    assert_eq!(now.remove("notes.txt").as_deref(), Some(&b"mine"[..]), "a foreign file was touched");
    // What is left is exactly a plain run's outputs: the stale smoothed table is gone.
    assert_eq!(now, files(&plain));
}

#[test]
fn an_empty_precreated_folder_is_used_as_it_is() {
    let d = tempfile::tempdir().unwrap();
    let err = ok(&["identify", "--out", s(d.path())]);
    assert!(!err.contains("writing to"), "{err}");
    assert!(d.path().join("summary.json").exists() && d.path().join("identify.csv").exists());
    let parent = d.path().parent().unwrap();
    assert!(!numbered(d.path(), 2).exists(), "{}", parent.display());
}

#[test]
fn a_file_at_out_is_exit_2_naming_it_for_every_command() {
    let base = tempfile::tempdir().unwrap();
    let f = base.path().join("taken");
    std::fs::write(&f, "a file").unwrap();
    let shard = base.path().join("shard");
    ok(&["paper", "--runs", "2", "--shard", "1/1", "--out", s(&shard)]);
    let cmds: Vec<Vec<&str>> = vec![
        vec!["paper", "--runs", "2"],
        vec!["paper", "--runs", "2", "--shard", "1/2"],
        vec!["simulate", "scenarios/seed-straight.toml", "--runs", "1"],
        vec!["compare", "--runs", "2"],
        vec!["identify"],
        vec!["imu-stats", "examples/logs/imu.csv"],
        vec!["process", "logs", "examples/logs/config.toml"],
        vec!["process", "examples/logs/config.toml"],
        vec!["process", "waterlinked", "--file", "examples/waterlinked/dvl.jsonl"],
        vec!["merge", s(&shard)],
    ];
    for c in cmds {
        let args: Vec<&str> = c.iter().copied().chain(["--out", s(&f)]).collect();
        let o = auvnav(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(s(&f)) && err.contains("not a folder") && !err.contains("panicked"), "{args:?}: {err}");
    }
    assert_eq!(std::fs::read(&f).unwrap(), b"a file");
}

#[test]
fn process_logs_imu_stats_shards_and_merge_number_their_folders_too() {
    let base = tempfile::tempdir().unwrap();
    let twice = |args: &[&str], d: &Path| {
        let full: Vec<&str> = args.iter().copied().chain(["--out", s(d)]).collect();
        // process logs exits 3 when its verdict fails; what matters here is where it wrote.
        let code = |o: &Output| o.status.code();
        let o1 = auvnav(&full);
        assert!(matches!(code(&o1), Some(0) | Some(3)), "{full:?}: {}", String::from_utf8_lossy(&o1.stderr));
        let first = files(d);
        let o2 = auvnav(&full);
        assert_eq!(code(&o2), code(&o1));
        let err = String::from_utf8_lossy(&o2.stderr);
        assert!(err.contains(&format!("writing to {}", numbered(d, 2).display())), "{full:?}: {err}");
        assert_eq!(files(d), first, "{full:?}");
        assert_eq!(files(&numbered(d, 2)).keys().collect::<Vec<_>>(), first.keys().collect::<Vec<_>>(), "{full:?}");
    };
    twice(&["process", "logs", "examples/logs/config.toml"], &base.path().join("logs"));
    twice(&["imu-stats", "examples/logs/imu.csv"], &base.path().join("imu"));
    let (a, b) = (base.path().join("s1"), base.path().join("s2"));
    twice(&["paper", "--runs", "16", "--shard", "1/2"], &a);
    ok(&["paper", "--runs", "16", "--shard", "2/2", "--out", s(&b)]);
    // A shard re-run with --force replaces its own folder and records the same study.
    ok(&["paper", "--runs", "16", "--shard", "2/2", "--force", "--out", s(&b)]);
    assert!(!numbered(&b, 2).exists());
    let m = base.path().join("merged");
    twice(&["merge", s(&a), s(&b)], &m);
    // The merge equals the single run (the shards' bit-for-bit rule), in the first folder.
    let single = base.path().join("single");
    ok(&["paper", "--runs", "16", "--out", s(&single)]);
    assert_eq!(files(&m), files(&single));
}

#[test]
fn a_study_beyond_the_cpu_limit_is_refused_with_what_it_would_need() {
    let base = tempfile::tempdir().unwrap();
    let out = base.path().join("o");
    // 10⁸ runs fit in memory (24 bytes a run: 2.4 GB) but not in a day: 10⁸ × 1500 epochs ×
    // 1 µs = 1.5·10⁵ s ≈ 41.7 h.
    let o = auvnav(&["paper", "--runs", "100000000", "--out", s(&out)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--runs 100000000") && err.contains("about 41.7 h of CPU") && err.contains("limit of 24.0 h") && err.contains("at most 57600000 runs fit"), "{err}");
    // The gate makes every run filter in full (20 µs a run-epoch): 100 runs = 3 s.
    let gated = |limit: &str| auvnav(&["paper", "--runs", "100", "--gate-probability", "0.999", "--max-cpu-time", limit, "--out", s(&out), "--force"]);
    let o = gated("1 s");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(2) && err.contains("about 0.0 h") && err.contains("at most 33 runs fit"), "{err}");
    assert_eq!(gated("5 s").status.code(), Some(0), "the raised limit takes effect");
    // simulate: 20 000 runs of the seed's 1.5·10⁶ IMU samples at 3 µs = 9·10⁴ s = 25 h.
    let o = auvnav(&["simulate", "scenarios/seed-straight.toml", "--runs", "20000", "--out", s(&out)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(2) && err.contains("about 25.0 h of CPU") && err.contains("IMU samples"), "{err}");
    // A number without its unit is refused naming the option.
    let o = auvnav(&["paper", "--runs", "2", "--max-cpu-time", "24", "--out", s(&out)]);
    assert!(o.status.code() == Some(2) && String::from_utf8_lossy(&o.stderr).contains("max-cpu-time"));
}
