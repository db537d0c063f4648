//! What the hostile_* tests share: the DVL and IMU error tables of their scenario and
//! configuration files, a fresh temporary folder, the binary.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// `[imu.gyro]` and `[imu.accel]` with every key.
pub const TRIADS: &str = r#"[imu.gyro]
bias = "0.01 deg/h"
markov_sigma = "0.005 deg/h"
markov_time = "1 h"
white = "0.002 deg/sqrt(h)"
scale_factor = "10 ppm"
[imu.accel]
bias = "50 ug"
markov_sigma = "20 ug"
markov_time = "1 h"
white = "20 ug/sqrt(Hz)"
scale_factor = "50 ppm"
"#;

/// `[dvl]`: the filter's error model (the keys every file has).
pub const DVL: &str = r#"[dvl]
interval = "1 s"
offset_sigma = "0.003 m/s"
offset_correlation_time = "5 min"
drift_angle_sigma = "0.05 deg"
drift_angle_correlation_time = "5 min"
scale_factor_sigma = "0.002"
noise_sigma = "0.01 m/s"
"#;

/// `{TEXT}` placeholders of a file replaced by the tables above.
pub fn with_tables(text: &str) -> String {
    text.replace("{TRIADS}\n", TRIADS).replace("{DVL}\n", DVL)
}

/// An empty folder `<tmp>/auvnav-<prefix>-<pid>-<name>`.
pub fn tmp(prefix: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auvnav-{prefix}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `auvnav args…`, stdin closed.
pub fn auvnav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_auvnav")).args(args).stdin(std::process::Stdio::null()).output().unwrap()
}

/// A child run of the binary as [`run_measured`] saw it.
pub struct Measured {
    /// The exit code (128 + the signal's number when a signal ended it).
    pub code: i32,
    /// Its standard error.
    pub stderr: String,
    /// Peak resident memory, kB: the kernel's `ru_maxrss` of the child, from wait4.
    pub peak_kb: i64,
}

/// Run `auvnav args…` (stdin closed, stdout into the file `stdout` or discarded, stderr
/// captured), waited for with wait4 so that its peak resident memory is the kernel's count of
/// that child alone; killed, and the test failed, if still running after `limit`. The one
/// peak-memory helper of the tests (hostile_inputs, stream_logs, stream_memory).
pub fn run_measured(args: &[&str], stdout: Option<&std::path::Path>, limit: std::time::Duration) -> Measured {
    use std::process::Stdio;
    let out = match stdout {
        Some(p) => Stdio::from(std::fs::File::create(p).unwrap()),
        None => Stdio::null(),
    };
    let mut child = Command::new(env!("CARGO_BIN_EXE_auvnav")).args(args).stdin(Stdio::null()).stdout(out).stderr(Stdio::piped()).spawn().unwrap();
    let mut err = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut err, &mut s);
        s
    });
    let pid = child.id() as libc::pid_t;
    let start = std::time::Instant::now();
    let (status, ru) = loop {
        let mut status = 0;
        // SAFETY: a zeroed rusage is a valid out-parameter; wait4 on our own child's pid.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut ru) };
        if r == pid {
            break (status, ru);
        }
        assert!(r == 0, "wait4 on auvnav {args:?}: {}", std::io::Error::last_os_error());
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("auvnav {args:?} still running after {limit:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let code = if libc::WIFEXITED(status) { libc::WEXITSTATUS(status) } else { 128 + libc::WTERMSIG(status) };
    Measured { code, stderr: reader.join().unwrap(), peak_kb: ru.ru_maxrss }
}

/// Peak resident memory (kB) of `auvnav simulate DIR/NAME.toml --runs 1` on the scenario `text`
/// ([`run_measured`]); the run must succeed (stream_memory, speed).
pub fn simulate_peak_rss_kb(text: &str, dir: &std::path::Path, name: &str) -> i64 {
    simulate_peak_rss_kb_with(text, dir, name, &[])
}

/// [`simulate_peak_rss_kb`] with more arguments (e.g. `--report`).
pub fn simulate_peak_rss_kb_with(text: &str, dir: &std::path::Path, name: &str, extra: &[&str]) -> i64 {
    let scenario = dir.join(format!("{name}.toml"));
    std::fs::write(&scenario, text).unwrap();
    let out = dir.join(name);
    let mut args = vec!["simulate", scenario.to_str().unwrap(), "--runs", "1", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let m = run_measured(&args, None, std::time::Duration::from_secs(900));
    assert_eq!(m.code, 0, "auvnav simulate {name}: {}", m.stderr);
    m.peak_kb
}
