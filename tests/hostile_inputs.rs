//! Hostile inputs (issue 9): endless and binary inputs end with a clear message in bounded
//! memory and time, and a run that navigated nothing is never reported as a success.
//!
//! Every input is made here. The binary runs as a child process; its peak resident memory
//! comes from the kernel's accounting of that child (`wait4`'s `ru_maxrss`), its time from a
//! deadline after which the test kills it and fails. Oracles: the exit code (2 bad input,
//! 3 failed verdict), the message naming the file/offset, the kernel's peak RSS against the
//! 200 MB target, and the summary's `verdict` against what the input is known to hold.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const PEAK_LIMIT_KB: i64 = 200 * 1024;

mod hostile_common;
use hostile_common::{run_measured, Measured as Outcome};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auvnav-hostile-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run `auvnav args…`, killed after `limit`; its exit code, stderr and peak RSS
/// (hostile_common::run_measured).
fn run(args: &[&str], limit: Duration) -> Outcome {
    run_measured(args, None, limit)
}

fn expect(o: &Outcome, code: i32, words: &[&str]) {
    assert_eq!(o.code, code, "stderr: {}", o.stderr);
    for w in words {
        assert!(o.stderr.contains(w), "`{w}` not in: {}", o.stderr);
    }
    assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
    assert!(o.peak_kb > 0 && o.peak_kb < PEAK_LIMIT_KB, "peak RSS {} kB", o.peak_kb);
}

const SECS: Duration = Duration::from_secs(60);

#[test]
fn endless_devices_end_with_a_message_in_bounded_memory() {
    let out = tmp("dev");
    let out = out.to_str().unwrap();
    for dev in ["/dev/zero", "/dev/urandom"] {
        let o = run(&["process", "pd0", dev, "--out", out], SECS);
        expect(&o, 2, &[dev, "no checksum-valid PD0 ensemble in the first 16777216 bytes"]);
        let o = run(&["pd0", dev], SECS);
        expect(&o, 2, &[dev, "not a PD0 stream"]);
        let o = run(&["process", "waterlinked", "--file", dev, "--out", out], SECS);
        expect(&o, 2, &[dev, "no Water Linked report from byte 0 to byte", "not a Water Linked DVL stream"]);
    }
}

#[test]
fn a_log_configuration_pointing_at_dev_zero_is_refused_at_its_first_byte() {
    let d = tmp("logs-zero");
    let cfg = std::fs::read_to_string("examples/logs/config.toml").unwrap().replace("imu = \"imu.csv\"", "imu = \"/dev/zero\"");
    std::fs::write(d.join("config.toml"), cfg).unwrap();
    for f in ["dvl.csv", "depth.csv"] {
        std::fs::copy(Path::new("examples/logs").join(f), d.join(f)).unwrap();
    }
    let o = run(&["process", "logs", d.join("config.toml").to_str().unwrap(), "--out", d.join("out").to_str().unwrap()], SECS);
    expect(&o, 2, &["/dev/zero line 1 (byte 0)", "not a text log"]);
    // The configuration itself on /dev/zero, and a scenario file.
    let o = run(&["process", "logs", "/dev/zero", "--out", d.join("out").to_str().unwrap()], SECS);
    expect(&o, 2, &["/dev/zero"]);
    let o = run(&["simulate", "/dev/zero", "--out", d.join("out").to_str().unwrap()], SECS);
    expect(&o, 2, &["/dev/zero"]);
}

/// A deterministic stream of junk bytes (xorshift), with newlines now and then when `lines`.
fn junk(n: usize, seed: u64, lines: bool) -> Vec<u8> {
    let mut x = seed | 1;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let b = (x >> 24) as u8;
            if lines && b < 4 {
                b'\n'
            } else {
                b
            }
        })
        .collect()
}

#[test]
fn a_fifo_of_junk_ends_with_a_message() {
    let d = tmp("fifo");
    let fifo = d.join("dvl.fifo");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a valid C path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let path = fifo.clone();
    let writer = std::thread::spawn(move || {
        let mut f = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
        let block = junk(1 << 16, 7, true);
        // Until the reader goes away (broken pipe).
        while f.write_all(&block).is_ok() {}
    });
    let o = run(&["process", "waterlinked", "--file", fifo.to_str().unwrap(), "--out", d.join("out").to_str().unwrap()], SECS);
    expect(&o, 2, &["no Water Linked report from byte 0"]);
    writer.join().unwrap();
}

#[test]
fn a_tcp_peer_that_streams_one_endless_line_ends_in_bounded_memory() {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap().to_string();
    let server = std::thread::spawn(move || {
        let (mut s, _) = l.accept().unwrap();
        let block = vec![b'x'; 1 << 16];
        let t0 = Instant::now();
        // The "500 MB line" of issue 9, without an end; bounded by time for the test.
        while t0.elapsed() < Duration::from_secs(50) && s.write_all(&block).is_ok() {}
    });
    let d = tmp("tcp");
    let o = run(&["process", "waterlinked", "--tcp", &addr, "--out", d.to_str().unwrap()], SECS);
    expect(&o, 2, &["no Water Linked report from byte 0", "not a Water Linked DVL stream"]);
    server.join().unwrap();
}

#[test]
fn an_unresolvable_host_says_so() {
    let d = tmp("host");
    let o = run(&["process", "waterlinked", "--tcp", "no-such-host.invalid:16171", "--out", d.to_str().unwrap()], SECS);
    expect(&o, 2, &["cannot resolve the host name"]);
    let o = run(&["process", "waterlinked", "--tcp", "16171", "--out", d.to_str().unwrap()], SECS);
    expect(&o, 2, &["not a HOST:PORT address"]);
}

fn verdict(dir: &Path) -> (String, Vec<String>) {
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let reasons = s["verdict_reasons"].as_array().unwrap().iter().map(|r| r.as_str().unwrap().to_string()).collect();
    (s["verdict"].as_str().unwrap().to_string(), reasons)
}

#[test]
fn nothing_navigated_is_a_failed_run_with_exit_3_and_its_outputs() {
    // A Water Linked file of random bytes (short enough to end before the scan limit).
    let d = tmp("wl-random");
    std::fs::write(d.join("r.jsonl"), junk(200_000, 3, true)).unwrap();
    let o = run(&["process", "waterlinked", "--file", d.join("r.jsonl").to_str().unwrap(), "--out", d.to_str().unwrap()], SECS);
    expect(&o, 3, &["warning: none of the", "the run failed"]);
    assert_eq!(verdict(&d).0, "failed");
    assert!(d.join("track.csv").exists() && d.join("track.geojson").exists());

    // Velocity reports with no attitude report: nothing can be placed in the earth frame.
    let d = tmp("wl-noatt");
    let text = std::fs::read_to_string("examples/waterlinked/dvl.jsonl").unwrap();
    let vel: Vec<&str> = text.lines().filter(|l| l.contains("\"velocity\"") || l.contains("\"vx\"")).collect();
    assert!(vel.len() > 10);
    std::fs::write(d.join("v.jsonl"), vel.join("\n")).unwrap();
    let o = run(&["process", "waterlinked", "--file", d.join("v.jsonl").to_str().unwrap(), "--out", d.to_str().unwrap()], SECS);
    expect(&o, 3, &[&format!("none of the {} velocity lines read was used", vel.len())]);

    // The example recording itself is a good run.
    let d = tmp("wl-good");
    let o = run(&["process", "waterlinked", "--file", "examples/waterlinked/dvl.jsonl", "--out", d.to_str().unwrap()], SECS);
    expect(&o, 0, &[]);
    assert_eq!(verdict(&d), ("ok".to_string(), vec![]));
}

#[test]
fn a_csv_dvl_log_with_every_ping_invalid_fails() {
    let d = tmp("logs-invalid");
    for f in ["config.toml", "imu.csv", "depth.csv"] {
        std::fs::copy(Path::new("examples/logs").join(f), d.join(f)).unwrap();
    }
    let dvl = std::fs::read_to_string("examples/logs/dvl.csv").unwrap();
    let mut out = String::new();
    for l in dvl.lines() {
        let f: Vec<&str> = l.split(',').collect();
        if l.starts_with('#') || l.starts_with("time_s") || f.len() < 5 {
            out += l;
        } else {
            // valid = 0 and no beams: no bottom lock.
            out += &format!("{},{},{},{},0", f[0], f[1], f[2], f[3]);
        }
        out += "\n";
    }
    std::fs::write(d.join("dvl.csv"), out).unwrap();
    let o = run(&["process", "logs", d.join("config.toml").to_str().unwrap(), "--out", d.join("out").to_str().unwrap()], SECS);
    expect(&o, 3, &["warning: none of the", "DVL rows"]);
    let (v, reasons) = verdict(&d.join("out"));
    assert_eq!(v, "failed");
    assert!(reasons[0].contains("DVL rows"), "{reasons:?}");
}

/// A run's summary.json.
fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// `--scan-limit` (issue 9: "a reader that finds no valid record in the first N MB
/// (configurable) stops with exit 2"). The inputs: 2 MiB of junk before (and between) copies
/// of a real recording. Oracles: the junk's length against the limit decides the exit code
/// (2 when the junk is longer, with the limit and the junk's byte range named), and the
/// recording's own decode (its ensemble count, CSV row count, velocity report count) is what
/// a run past the junk finds; the summary records the limit that took effect.
#[test]
fn the_scan_limit_is_configurable() {
    const JUNK: usize = 2 << 20;
    const REAL: &str = "../shared/data/pd0/RDI_withBT.000";
    let d = tmp("scan-limit");
    let real = std::fs::read(REAL).unwrap();
    let late = d.join("late.000");
    std::fs::write(&late, [junk(JUNK, 11, false), real.clone()].concat()).unwrap();
    let between = d.join("between.000");
    std::fs::write(&between, [real.clone(), junk(JUNK, 12, false), real.clone()].concat()).unwrap();
    // `auvnav pd0 FILE EXTRA…`: its exit code, CSV row count and stderr.
    let rows = |f: &Path, extra: &[&str]| -> (i32, usize, String) {
        let csv = d.join("rows.csv");
        let args: Vec<&str> = ["pd0", f.to_str().unwrap()].into_iter().chain(extra.iter().copied()).collect();
        let o = run_measured(&args, Some(&csv), SECS);
        assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
        (o.code, std::fs::read_to_string(&csv).unwrap().lines().count().saturating_sub(1), o.stderr)
    };
    // `auvnav process INPUT… EXTRA… --out OUT`.
    let process = |input: &[&str], extra: &[&str], out: &Path| -> Outcome {
        let args: Vec<&str> = ["process"].into_iter().chain(input.iter().copied()).chain(extra.iter().copied()).chain(["--out", out.to_str().unwrap()]).collect();
        run(&args, SECS)
    };
    let (code, n_real, _) = rows(Path::new(REAL), &[]);
    assert_eq!(code, 0);
    assert!(n_real > 10);
    // Junk first: the default 16 MiB reads through 2 MiB of it; 1 MiB does not.
    assert_eq!(rows(&late, &[]).0, 0);
    assert_eq!(rows(&late, &[]).1, n_real);
    let (code, n, err) = rows(&late, &["--scan-limit", "1 MiB"]);
    assert_eq!((code, n), (2, 0), "{err}");
    assert!(err.contains("no checksum-valid PD0 ensemble in the first 1048576 bytes (the scan limit") && err.contains("not a PD0 stream"), "{err}");
    assert_eq!(rows(&late, &["--scan-limit=3MB"]).1, n_real);
    assert_eq!(rows(&late, &["--scan-limit", "none"]).1, n_real);
    // Junk between two copies: the rows before it are written, then exit 2 naming where the
    // junk-only stretch began — the end of the first copy's last valid ensemble (the copy
    // ends in a truncated one: within one ensemble, 64 KiB, before the junk) — and where
    // reading stopped, more than the limit later and before the junk's end.
    let (code, n, err) = rows(&between, &["--scan-limit", "1 MiB"]);
    assert_eq!((code, n), (2, n_real), "{err}");
    let num = |after: &str| -> usize { err.split(after).nth(1).unwrap().split(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap() };
    let (from, to) = (num("(the scan limit) from byte "), num("(after the last valid one) to byte "));
    assert!(from <= real.len() && from + 65_537 > real.len(), "{err}");
    assert!(to > from + (1 << 20) && to <= real.len() + JUNK, "{err}");
    assert_eq!(rows(&between, &[]).1, 2 * n_real);

    // process pd0: the same limit, and the summary says which one took effect.
    let used = |dir: &Path| summary(dir)["records_used"].clone();
    let limit = |dir: &Path| summary(dir)["filter"]["scan_limit_bytes"].clone();
    let late_pd0 = ["pd0", late.to_str().unwrap()];
    let o = process(&["pd0", REAL], &[], &d.join("p-real"));
    assert!(o.code == 0 || o.code == 3, "{}", o.stderr);
    let real_used = used(&d.join("p-real"));
    expect(&process(&late_pd0, &["--scan-limit", "1 MiB"], &d.join("p-1")), 2, &["in the first 1048576 bytes (the scan limit"]);
    let o = process(&late_pd0, &["--scan-limit", "none"], &d.join("p-none"));
    assert!(o.code == 0 || o.code == 3, "{}", o.stderr);
    assert_eq!(used(&d.join("p-none")), real_used);
    assert!(limit(&d.join("p-none")).is_null());
    process(&late_pd0, &[], &d.join("p-default"));
    assert_eq!(limit(&d.join("p-default")), 16 << 20);

    // process waterlinked --file: junk lines first, then the example recording.
    let wl = std::fs::read("examples/waterlinked/dvl.jsonl").unwrap();
    let wl_late = d.join("late.jsonl");
    std::fs::write(&wl_late, [junk(JUNK, 13, true), b"\n".to_vec(), wl].concat()).unwrap();
    let late_wl = ["waterlinked", "--file", wl_late.to_str().unwrap()];
    expect(&process(&late_wl, &["--scan-limit", "1 MiB"], &d.join("w-1")), 2, &["no Water Linked report from byte 0 to byte", "(more than the scan limit)"]);
    let o = process(&late_wl, &["--scan-limit", "4 MiB"], &d.join("w-4"));
    assert!(o.code == 0 || o.code == 3, "{}", o.stderr);
    assert_eq!(limit(&d.join("w-4")), 4 << 20);
    process(&["waterlinked", "--file", "examples/waterlinked/dvl.jsonl"], &[], &d.join("w-real"));
    let vel = |dir: &Path| summary(dir)["velocity_reports"].clone();
    assert_eq!(vel(&d.join("w-4")), vel(&d.join("w-real")));
    assert!(vel(&d.join("w-4")).as_u64().unwrap() > 10, "{}", summary(&d.join("w-4")));

    // Refused values, on every command that takes the option: exit 2 naming it.
    for bad in ["0 B", "-1 MiB", "16", "16 m", "2 TiB", "1 KiB"] {
        expect(&run(&["pd0", late.to_str().unwrap(), "--scan-limit", bad], SECS), 2, &["--scan-limit"]);
        for input in [&late_pd0[..], &late_wl[..]] {
            expect(&process(input, &["--scan-limit", bad], &d.join("bad")), 2, &["--scan-limit"]);
        }
    }
}
