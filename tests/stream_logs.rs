//! CSV logs in bounded memory (issue 9, "Bounded memory on every input"; issue 10, "Make every
//! long job stream"): `auvnav process CONFIG.toml` reads the IMU log row by row, several times,
//! never all of it (crate::formats::log_source, "Memory"), and `auvnav pd0` writes each
//! ensemble's row as it is decoded.
//!
//! Oracles: the kernel's count of the child's peak resident memory (`ru_maxrss` from wait4) at
//! two log lengths ten times apart, which must not grow with the length (the whole-log reader
//! took 41 MB at 1e5 rows and 347 MB at 1e6); the same run with the IMU log given as a FIFO —
//! which cannot be read twice, so its rows are kept in memory from one reading — against the
//! regular file read six times: the same track and summary, byte for byte; and the PD0 table
//! of a file made of many copies of a recorded one, whose rows must be the copies' rows; a fix
//! log ten times longer (10⁶ fixes) within 6 MB of the shorter one's peak, every fix a row of
//! fixes.csv; and a DVL log of 1239 gaps whose summary lists the first and last 500, compared
//! with the gaps between the rows the test wrote.

mod hostile_common;

use std::io::Write;
use std::path::Path;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_auvnav")
}

/// Peak resident memory (kB) and exit code of `auvnav ARGS`, stdout to `stdout`
/// (hostile_common::run_measured: wait4's ru_maxrss of the child).
fn peak_rss_kb(args: &[&str], stdout: &Path) -> (i64, i32) {
    let m = hostile_common::run_measured(args, Some(stdout), std::time::Duration::from_secs(600));
    assert!(m.code < 128, "auvnav {args:?}: ended by signal {}: {}", m.code - 128, m.stderr);
    (m.peak_kb, m.code)
}

/// An at-rest IMU log of `rows` rows at 100 Hz with a slow oscillation of the forward specific
/// force, a 1 Hz DVL log and their configuration, in `dir`.
fn write_logs(dir: &Path, rows: usize) {
    std::fs::create_dir_all(dir).unwrap();
    let mut imu = std::io::BufWriter::new(std::fs::File::create(dir.join("imu.csv")).unwrap());
    writeln!(imu, "# frame = rfu\n# angular_rate_unit = rad/s\n# specific_force_unit = m/s^2\ntime_s,wx,wy,wz,fx,fy,fz").unwrap();
    for k in 0..rows {
        let t = k as f64 * 0.01;
        writeln!(imu, "{t:.2},{:.6},0,0.0001,{:.5},0,9.7934", 1e-5 * (t * 0.01).sin(), 0.01 * (t * 0.05).sin()).unwrap();
    }
    imu.flush().unwrap();
    let mut dvl = std::io::BufWriter::new(std::fs::File::create(dir.join("dvl.csv")).unwrap());
    writeln!(dvl, "# frame = rfu\n# velocity_unit = m/s\ntime_s,vx,vy,vz,valid").unwrap();
    for k in 1..rows / 100 {
        writeln!(dvl, "{k}.0,0,0.0000,0,1").unwrap();
    }
    dvl.flush().unwrap();
    std::fs::write(
        dir.join("config.toml"),
        hostile_common::with_tables(
            r#"earth = "wgs84"
[logs]
imu = "imu.csv"
dvl = "dvl.csv"
[start]
latitude = "30 deg"
longitude = "120 deg"
depth = "0 m"
heading = "0 deg"
pitch = "0 deg"
roll = "0 deg"
[imu]
grade = "navigation-grade"
rate = "100 Hz"
{DVL}
[initial]
position = "0 m"
velocity = "0 m/s"
attitude = "0.01 deg"
"#,
        ),
    )
    .unwrap();
}

#[test]
fn peak_memory_of_process_logs_does_not_grow_with_the_imu_log() {
    let dir = tempfile::tempdir().unwrap();
    let mut rss = Vec::new();
    for rows in [100_000usize, 1_000_000] {
        let d = dir.path().join(format!("r{rows}"));
        write_logs(&d, rows);
        let out = d.join("out");
        let (kb, code) = peak_rss_kb(&["process", d.join("config.toml").to_str().unwrap(), "--out", out.to_str().unwrap()], &d.join("stdout"));
        // 0, or 3 when the filter rejected pings (a quality outcome): the run went to its end.
        assert!(code == 0 || code == 3, "{rows} rows: exit {code}");
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        assert!(s.to_string().contains(&format!("\"records_read\":{rows}")), "{rows} rows: the summary does not count them all");
        rss.push(kb);
    }
    // The DVL log and the track (one row a second) grow ten times too: a few MB at most.
    assert!(rss[1] < 64 * 1024, "1e6 IMU rows: peak {} kB", rss[1]);
    assert!(rss[1] < rss[0] + 12 * 1024, "peak {} kB at 1e5 rows, {} kB at 1e6", rss[0], rss[1]);
}

/// An at-rest IMU log of `rows` rows at 100 Hz and a DVL log of `dvl_rows` rows at
/// `dvl_rows / rows` × 100 Hz, one row in a hundred with bottom lock (the others coast: the
/// run stays cheap, but each is a DVL epoch — a track row, an update record, a GeoJSON position
/// and a figure point), and their configuration, in `dir`.
fn write_dvl_heavy_logs(dir: &Path, rows: usize, dvl_rows: usize) {
    write_logs(dir, rows);
    let dt = rows as f64 * 0.01 / dvl_rows as f64;
    let mut dvl = std::io::BufWriter::new(std::fs::File::create(dir.join("dvl.csv")).unwrap());
    writeln!(dvl, "# frame = rfu\n# velocity_unit = m/s\ntime_s,vx,vy,vz,valid").unwrap();
    for k in 1..dvl_rows {
        writeln!(dvl, "{:.4},0,0.0000,0,{}", k as f64 * dt, (k % 100 == 0) as u8).unwrap();
    }
    dvl.flush().unwrap();
    let cfg = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    std::fs::write(dir.join("config.toml"), cfg.replace("interval = \"1 s\"", &format!("interval = \"{dt} s\""))).unwrap();
}

#[test]
fn peak_memory_of_process_logs_does_not_grow_with_the_dvl_log() {
    // The same 1e5 IMU rows (1000 s at 100 Hz) with 1e5 and 1e6 DVL rows (100 Hz and 1 kHz):
    // ten times as many track rows, update records, GeoJSON positions and figure points.
    // Before the DVL log and the outputs were streamed each DVL epoch kept ≈ 650 bytes
    // (0.6 GB at 1e6).
    let dir = tempfile::tempdir().unwrap();
    let mut rss = Vec::new();
    for dvl_rows in [100_000usize, 1_000_000] {
        let d = dir.path().join(format!("dvl{dvl_rows}"));
        write_dvl_heavy_logs(&d, 100_000, dvl_rows);
        let out = d.join("out");
        let (kb, code) = peak_rss_kb(&["process", "logs", d.join("config.toml").to_str().unwrap(), "--report", "--out", out.to_str().unwrap()], &d.join("stdout"));
        // 0, or 3 (the verdict of a run that mostly coasted): the run went to its end.
        assert!(code == 0 || code == 3, "{dvl_rows} DVL rows: exit {code}");
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["logs"]["dvl"]["records_read"], dvl_rows - 1);
        // Every DVL epoch is a track row, written: the start row, the epochs, the end row.
        let lines = std::io::BufRead::lines(std::io::BufReader::new(std::fs::File::open(out.join("track.csv")).unwrap())).count();
        assert!(lines + 10 > dvl_rows, "{lines} track.csv lines for {dvl_rows} DVL rows");
        rss.push(kb);
        std::fs::remove_dir_all(&d).unwrap();
    }
    assert!(rss[1] < 64 * 1024, "1e6 DVL rows: peak {} kB", rss[1]);
    assert!(rss[1] < rss[0] + 6 * 1024, "peak {} kB at 1e5 DVL rows, {} kB at 1e6", rss[0], rss[1]);
}

#[test]
fn peak_memory_of_process_logs_smooth_does_not_grow_with_the_dvl_log() {
    // `--smooth` over 6·10⁴ and 1.8·10⁵ DVL epochs with 2·10⁴ and 6·10⁴ USBL fixes: the
    // smoother's epoch store spills past its 64 MiB budget in both (4.4 kB an epoch); the
    // smoothed track (200 bytes an epoch) goes past 8 MiB to its own temporary file, walked in
    // time order into track_smoothed.csv and track.geojson; the fix records (≈ 230 bytes each)
    // wait in a temporary file for their smoothed residuals. Before the track and the records
    // were streamed a run with 1.2·10⁵ more epochs and 2·10⁴ more fixes peaked 31 MB higher
    // (docs/postprocessing.md, "Memory of the smoother").
    let dir = tempfile::tempdir().unwrap();
    let mut rss = Vec::new();
    for dvl_rows in [60_000usize, 180_000] {
        let d = dir.path().join(format!("smooth{dvl_rows}"));
        write_dvl_heavy_logs(&d, 100_000, dvl_rows);
        add_usbl_log(&d, dvl_rows / 3);
        let out = d.join("out");
        let (kb, code) = peak_rss_kb(&["process", "logs", d.join("config.toml").to_str().unwrap(), "--smooth", "--out", out.to_str().unwrap()], &d.join("stdout"));
        assert!(code == 0 || code == 3, "{dvl_rows} DVL rows: exit {code}");
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        let epochs = s["smoothed"]["epochs"].as_u64().unwrap() as usize;
        assert!(epochs + 10 > dvl_rows, "{epochs} smoothed epochs for {dvl_rows} DVL rows");
        // Every smoothed epoch is a row of track_smoothed.csv, in time order.
        let text = std::fs::read_to_string(out.join("track_smoothed.csv")).unwrap();
        let t: Vec<f64> = text.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
        assert_eq!(t.len(), epochs, "track_smoothed.csv rows");
        assert!(t.windows(2).all(|w| w[0] <= w[1]), "track_smoothed.csv out of time order (to the ms it prints)");
        // …and a position of track.geojson's second line.
        let g: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("track.geojson")).unwrap()).unwrap();
        let lines = g["features"].as_array().unwrap();
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[1]["geometry"]["coordinates"].as_array().unwrap().len(), epochs);
        // Every fix is a row of fixes.csv with its smoothed residual, and the smoothed metrics
        // count them.
        let fixes = std::fs::read_to_string(out.join("fixes.csv")).unwrap();
        assert_eq!(fixes.lines().count(), dvl_rows / 3 + 1, "fixes.csv rows");
        assert!(fixes.lines().skip(1).all(|l| !l.ends_with(",,")), "a fix without its smoothed residual");
        // The summary's smoothed RMS is the file's residuals' (printed to the mm).
        let d2: Vec<f64> = fixes
            .lines()
            .skip(1)
            .map(|l| {
                let c: Vec<f64> = l.split(',').skip(8).map(|x| x.parse().unwrap()).collect();
                c[0] * c[0] + c[1] * c[1]
            })
            .collect();
        let rms = (d2.iter().sum::<f64>() / d2.len() as f64).sqrt();
        let summary_rms = s["fixes"]["usbl"]["smoothed_rms_m"].as_f64().unwrap();
        assert!((rms - summary_rms).abs() < 2e-3, "smoothed RMS {summary_rms} m in summary.json, {rms} m from fixes.csv");
        rss.push(kb);
        std::fs::remove_dir_all(&d).unwrap();
    }
    assert!(rss[1] < 160 * 1024, "1.8e5 smoothed epochs: peak {} kB", rss[1]);
    assert!(rss[1] < rss[0] + 6 * 1024, "--smooth: peak {} kB at 6e4 DVL rows, {} kB at 1.8e5", rss[0], rss[1]);
}

/// The logs of [`write_logs`] (10⁵ IMU rows, 1000 s) with a USBL log of `fixes` fixes at the
/// start position (σ 1 m) evenly over 10 … 1000 s, and the configuration naming it.
fn write_fix_heavy_logs(dir: &Path, fixes: usize) {
    write_logs(dir, 100_000);
    add_usbl_log(dir, fixes);
}

/// A USBL log of `fixes` fixes at the start position (σ 1 m) evenly over 10 … 1000 s beside
/// the logs in `dir`, and their configuration naming it.
fn add_usbl_log(dir: &Path, fixes: usize) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(dir.join("usbl.csv")).unwrap());
    writeln!(f, "# angle_unit = deg\n# length_unit = m\ntime_s,lat,lon,sigma_north,sigma_east").unwrap();
    let dt = 990.0 / fixes as f64;
    for k in 0..fixes {
        writeln!(f, "{:.6},30.0000000000,120.0000000000,1,1", 10.0 + k as f64 * dt).unwrap();
    }
    f.flush().unwrap();
    let cfg = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    std::fs::write(dir.join("config.toml"), cfg.replace("dvl = \"dvl.csv\"\n", "dvl = \"dvl.csv\"\nusbl = \"usbl.csv\"\n")).unwrap();
}

#[test]
fn peak_memory_of_process_logs_does_not_grow_with_the_fix_log() {
    // 10⁵ and 10⁶ USBL fixes (100 Hz and 1 kHz) over the same 10⁵ IMU rows: ten times as many
    // fix rows read, filter updates and fix records. Before the fix log was streamed and its
    // records spilled to fixes.csv the 10⁶ run peaked at 377 MB (the rows, their events, the
    // records and the fixes table all in memory).
    let dir = tempfile::tempdir().unwrap();
    let mut rss = Vec::new();
    for fixes in [100_000usize, 1_000_000] {
        let d = dir.path().join(format!("fix{fixes}"));
        write_fix_heavy_logs(&d, fixes);
        let out = d.join("out");
        let (kb, code) = peak_rss_kb(&["process", "logs", d.join("config.toml").to_str().unwrap(), "--out", out.to_str().unwrap()], &d.join("stdout"));
        // 0, or 3 (a verdict on the filter's consistency): the run went to its end.
        assert!(code == 0 || code == 3, "{fixes} fixes: exit {code}");
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        let usbl = &s["logs"]["usbl"];
        assert_eq!(usbl["records_read"], fixes);
        // Every fix the filter saw is a row of fixes.csv (written as it came), and the metrics
        // count them all.
        let lines = std::io::BufRead::lines(std::io::BufReader::new(std::fs::File::open(out.join("fixes.csv")).unwrap())).count();
        let applied = s["fixes"]["usbl"]["fixes"].as_u64().unwrap() as usize;
        assert_eq!(lines, applied + 1, "fixes.csv: {lines} lines for {applied} fixes");
        assert!(applied + 100 > fixes, "{applied} of {fixes} fixes applied");
        rss.push(kb);
        std::fs::remove_dir_all(&d).unwrap();
    }
    assert!(rss[1] < 64 * 1024, "1e6 fixes: peak {} kB", rss[1]);
    assert!(rss[1] < rss[0] + 6 * 1024, "peak {} kB at 1e5 fixes, {} kB at 1e6", rss[0], rss[1]);
}

/// A DVL log alternating valid and invalid stretches with a gap after each (two rows 0.1 s
/// apart, then 0.7 s without a row: 5 nominal intervals are 0.5 s): summary.json lists the
/// first and the last 500 gaps and counts the rest. Oracle: the gaps between the rows written
/// here, counted here.
#[test]
fn a_dvl_log_of_many_gaps_lists_its_ends_and_counts_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_logs(d, 100_000);
    let mut dvl = std::io::BufWriter::new(std::fs::File::create(d.join("dvl.csv")).unwrap());
    writeln!(dvl, "# frame = rfu\n# velocity_unit = m/s\ntime_s,vx,vy,vz,valid").unwrap();
    let mut times = Vec::new();
    for g in 0..1240 {
        for j in 0..2 {
            let t = 0.5 + 0.8 * g as f64 + 0.1 * j as f64;
            writeln!(dvl, "{t:.1},0,0.0000,0,{}", g % 2).unwrap();
            times.push(format!("{t:.1}").parse::<f64>().unwrap());
        }
    }
    dvl.flush().unwrap();
    let gaps: Vec<(f64, f64)> = times.windows(2).filter(|w| w[1] - w[0] > 0.5).map(|w| (w[0], w[1])).collect();
    assert!(gaps.len() > 1200);
    let cfg = std::fs::read_to_string(d.join("config.toml")).unwrap();
    std::fs::write(d.join("config.toml"), cfg.replace("interval = \"1 s\"", "interval = \"0.1 s\"")).unwrap();
    let out = d.join("out");
    let o = std::process::Command::new(bin()).args(["process", d.join("config.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
    let code = o.status.code().unwrap();
    assert!(code == 0 || code == 3, "exit {code}: {}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let listed: Vec<(f64, f64)> = s["gaps"].as_array().unwrap().iter().map(|g| (g["from_s"].as_f64().unwrap(), g["to_s"].as_f64().unwrap())).collect();
    assert_eq!(listed.len(), 1000);
    assert_eq!(&listed[..500], &gaps[..500]);
    assert_eq!(&listed[500..], &gaps[gaps.len() - 500..]);
    let n = &s["gaps_not_listed"];
    assert_eq!((n["count"].as_u64(), n["gaps_in_all"].as_u64()), (Some(gaps.len() as u64 - 1000), Some(gaps.len() as u64)), "{n}");
    let omitted: f64 = gaps[500..gaps.len() - 500].iter().map(|(a, b)| b - a).sum();
    assert!((n["length_s"].as_f64().unwrap() - omitted).abs() < 1e-6, "{n} vs {omitted}");
}

#[test]
fn an_imu_log_read_once_from_a_fifo_gives_the_re_read_files_outputs_byte_for_byte() {
    let ex = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/logs");
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for f in ["imu.csv", "dvl.csv", "depth.csv"] {
        std::fs::copy(ex.join(f), d.join(f)).unwrap();
    }
    let cfg = std::fs::read_to_string(ex.join("config.toml")).unwrap();
    std::fs::write(d.join("file.toml"), &cfg).unwrap();
    std::fs::write(d.join("fifo.toml"), cfg.replace("imu = \"imu.csv\"", "imu = \"imu.fifo\"")).unwrap();
    let fifo = d.join("imu.fifo");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: mkfifo on a NUL-terminated path we own.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let text = std::fs::read(d.join("imu.csv")).unwrap();
    let writer = std::thread::spawn(move || std::fs::write(&fifo, text).unwrap());
    let run = |cfg: &str, out: &str| {
        let o = std::process::Command::new(bin()).args(["process", d.join(cfg).to_str().unwrap(), "--out", d.join(out).to_str().unwrap()]).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{cfg}: {}", String::from_utf8_lossy(&o.stderr));
    };
    run("fifo.toml", "out-fifo");
    writer.join().unwrap();
    run("file.toml", "out-file");
    for f in ["track.csv", "summary.json"] {
        let a = std::fs::read_to_string(d.join("out-file").join(f)).unwrap();
        let b = std::fs::read_to_string(d.join("out-fifo").join(f)).unwrap().replace("imu.fifo", "imu.csv").replace("fifo.toml", "file.toml");
        assert!(a == b, "{f} differs");
    }
}

#[test]
fn the_pd0_table_of_many_copies_is_the_copies_rows_in_bounded_memory() {
    let one = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pd0/RDI_withBT.000");
    let bytes = std::fs::read(&one).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut rss = Vec::new();
    let mut tables = Vec::new();
    for copies in [4usize, 40] {
        let f = dir.path().join(format!("x{copies}.000"));
        let mut w = std::io::BufWriter::new(std::fs::File::create(&f).unwrap());
        for _ in 0..copies {
            w.write_all(&bytes).unwrap();
        }
        w.flush().unwrap();
        drop(w);
        let out = dir.path().join(format!("x{copies}.csv"));
        let (kb, code) = peak_rss_kb(&["pd0", f.to_str().unwrap()], &out);
        assert_eq!(code, 0);
        rss.push(kb);
        tables.push(std::fs::read_to_string(&out).unwrap());
    }
    // Each copy's rows are the single file's, but for the byte offset (the copy's start added).
    let single = {
        let o = std::process::Command::new(bin()).args(["pd0", one.to_str().unwrap()]).output().unwrap();
        String::from_utf8(o.stdout).unwrap()
    };
    let rows: Vec<&str> = single.lines().skip(1).collect();
    let strip = |l: &str| {
        let c: Vec<&str> = l.split(',').collect();
        format!("{}|{}", c[..18].join(","), c[19])
    };
    for t in &tables {
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines[0], single.lines().next().unwrap());
        let body = &lines[1..];
        // A copy's truncated last ensemble swallows nothing: the file ends inside it, and the
        // next copy starts with a valid header, so each copy decodes the same ensembles.
        assert_eq!(body.len() % rows.len(), 0, "{} rows, {} a copy", body.len(), rows.len());
        for (i, l) in body.iter().enumerate() {
            assert_eq!(strip(l), strip(rows[i % rows.len()]), "row {i}");
        }
    }
    assert!(rss[1] < rss[0] + 4 * 1024, "peak {} kB for 4 copies, {} kB for 40", rss[0], rss[1]);
}
