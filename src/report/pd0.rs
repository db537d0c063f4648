//! `auvnav pd0 FILE`: a decoded PD0 file as the ensemble table (one row per checksum-valid
//! ensemble: time, attitude, beam frame, bottom-track velocities and ranges, depth,
//! temperature, sound speed, GGA fixes, byte offset, serial number) and the decode's human
//! accounting (data types, skipped bytes, rejections with their offsets, truncation).

use crate::formats::pd0::{DecodeStats, Ensemble};
use std::path::Path;

/// The human summary of a decode, one fact per line.
pub(crate) fn describe(path: &Path, s: &DecodeStats) -> String {
    let mut out = format!(
        "{}: {} bytes, {} checksum-valid ensembles, {} bytes skipped, {} false headers\n",
        path.display(),
        s.bytes_total,
        s.ensembles,
        s.bytes_skipped,
        s.false_headers
    );
    let ids: Vec<String> = s
        .data_types
        .iter()
        .map(|(id, n)| format!("{id:#06x}×{n}{}", if s.unknown_types.contains_key(id) { " (skipped)" } else { "" }))
        .collect();
    out += &format!("  data types: {}\n", if ids.is_empty() { "none".into() } else { ids.join(", ") });
    for (reason, n) in &s.rejected {
        let offs: Vec<String> =
            s.rejections.iter().filter(|(_, r)| r == reason).take(5).map(|(o, _)| o.to_string()).collect();
        out += &format!("  rejected: {n} × {reason} (at bytes {}{})\n", offs.join(", "), if *n > 5 { ", …" } else { "" });
    }
    if let Some(t) = s.truncated {
        out += &format!(
            "  truncated: the ensemble at byte {} needs {} bytes, {} remain (not decoded)\n",
            t.offset, t.needed, t.available
        );
    }
    out
}

#[cfg(test)]
fn opt(x: Option<f64>, digits: usize) -> String {
    x.map(|v| format!("{v:.digits$}")).unwrap_or_default()
}

/// The columns of the ensemble table `auvnav pd0` writes.
pub(crate) const COLUMNS: [&str; 20] = [
    "ensemble", "time", "heading_deg", "pitch_deg", "roll_deg", "frame", "bt_v1_mps", "bt_v2_mps", "bt_v3_mps",
    "bt_v4_mps", "bt_r1_m", "bt_r2_m", "bt_r3_m", "bt_r4_m", "depth_m", "temperature_c", "sound_speed_mps",
    "gps_fixes", "byte_offset", "serial",
];

/// The row of [`COLUMNS`] of one ensemble, a `String` a cell: the table as `auvnav pd0` wrote
/// it through `csv::Writer` before [`push_ensemble_row`], kept as that writer's oracle.
#[cfg(test)]
pub(crate) fn ensemble_row(e: &Ensemble) -> Vec<String> {
    let v = &e.variable;
    let bt = e.bottom_track.as_ref();
    let mut row = vec![
        v.ensemble_number.to_string(),
        v.time.iso(),
        format!("{:.2}", v.heading_deg),
        format!("{:.2}", v.pitch_deg),
        format!("{:.2}", v.roll_deg),
        e.fixed.frame.name().to_string(),
    ];
    for i in 0..4 {
        row.push(opt(bt.and_then(|b| b.velocity_mps(i)), 3));
    }
    for i in 0..4 {
        row.push(opt(bt.map(|b| b.range_m[i]), 2));
    }
    row.push(format!("{:.1}", v.depth_m));
    row.push(format!("{:.2}", v.temperature_c));
    row.push(format!("{:.0}", v.speed_of_sound_mps));
    row.push(e.gga.len().to_string());
    row.push(e.offset.to_string());
    row.push(e.fixed.serial_number.map(|s| s.to_string()).unwrap_or_default());
    row
}

/// Append `v` written with `digits` decimals, byte for byte as `format!("{v:.digits$}")`
/// writes it (the exactly rounded decimal of the binary value, ties to even), without the
/// formatting machinery: the `pd0` command's CSV cells.
///
/// With s = 10^digits, y = fl(|v|·s) is within ½ ulp(y) ≤ y·2⁻⁵³ of the exact product, so
/// the exact product rounds to the same integer as y unless a half-integer lies within that
/// distance of y. Those near-ties (and values ≥ 2⁵², NaN, ±∞, more than 9 digits) go to the
/// standard formatter, which rounds the exact binary value; the rest are an integer n = round(y)
/// printed with a decimal point `digits` places from the right. The sign is written for every
/// negative value, zero included (`-0.00`), as the standard formatter does.
pub fn push_fixed(out: &mut Vec<u8>, v: f64, digits: usize) {
    const POW: [f64; 10] = [1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];
    if digits < POW.len() && v.is_finite() {
        let y = v.abs() * POW[digits];
        if y < 4.0e15 {
            let fl = y.floor();
            let frac = y - fl; // exact for y < 2^52
            if (frac - 0.5).abs() > y * 4.0e-16 + 1e-300 {
                let n = if frac > 0.5 { fl as u64 + 1 } else { fl as u64 };
                if v.is_sign_negative() {
                    out.push(b'-');
                }
                let scale = 10u64.pow(digits as u32);
                let mut b = itoa::Buffer::new();
                out.extend_from_slice(b.format(n / scale).as_bytes());
                if digits > 0 {
                    out.push(b'.');
                    let f = b.format(n % scale).as_bytes();
                    out.extend(std::iter::repeat_n(b'0', digits - f.len()));
                    out.extend_from_slice(f);
                }
                return;
            }
        }
    }
    use std::io::Write;
    let _ = write!(out, "{v:.digits$}");
}

fn push_int(out: &mut Vec<u8>, n: impl itoa::Integer) {
    out.extend_from_slice(itoa::Buffer::new().format(n).as_bytes());
}

/// Two decimal digits of `n` (< 100).
fn push_2(out: &mut Vec<u8>, n: u8) {
    out.extend_from_slice(&[b'0' + n / 10 % 10, b'0' + n % 10]);
}

/// Append the row of [`COLUMNS`] of one ensemble as a CSV line (with its `\n`): the bytes
/// `csv::Writer` writes for [`ensemble_row`] (no cell needs quoting: numbers, an ISO time, a
/// frame name), without a `String` per cell.
pub(crate) fn push_ensemble_row(out: &mut Vec<u8>, e: &Ensemble) {
    let v = &e.variable;
    let bt = e.bottom_track.as_ref();
    push_int(out, v.ensemble_number);
    out.push(b',');
    let t = &v.time;
    if (0..=9999).contains(&t.year) && [t.month, t.day, t.hour, t.minute, t.second, t.hundredths].iter().all(|&x| x < 100) {
        push_2(out, (t.year / 100) as u8);
        push_2(out, (t.year % 100) as u8);
        for (sep, x) in [(b'-', t.month), (b'-', t.day), (b'T', t.hour), (b':', t.minute), (b':', t.second), (b'.', t.hundredths)] {
            out.push(sep);
            push_2(out, x);
        }
    } else {
        out.extend_from_slice(t.iso().as_bytes());
    }
    for x in [v.heading_deg, v.pitch_deg, v.roll_deg] {
        out.push(b',');
        push_fixed(out, x, 2);
    }
    out.push(b',');
    out.extend_from_slice(e.fixed.frame.name().as_bytes());
    for i in 0..4 {
        out.push(b',');
        if let Some(x) = bt.and_then(|b| b.velocity_mps(i)) {
            push_fixed(out, x, 3);
        }
    }
    for i in 0..4 {
        out.push(b',');
        if let Some(b) = bt {
            push_fixed(out, b.range_m[i], 2);
        }
    }
    for (x, d) in [(v.depth_m, 1), (v.temperature_c, 2), (v.speed_of_sound_mps, 0)] {
        out.push(b',');
        push_fixed(out, x, d);
    }
    out.push(b',');
    push_int(out, e.gga.len());
    out.push(b',');
    push_int(out, e.offset);
    out.push(b',');
    if let Some(s) = e.fixed.serial_number {
        push_int(out, s);
    }
    out.push(b'\n');
}

/// Why [`write_table`] stopped.
#[derive(Debug)]
pub enum TableError {
    /// The PD0 file: unreadable, not PD0, no checksum-valid ensemble (crate::formats::pd0::read_path's errors).
    Read(crate::error::Error),
    /// Writing the table (a closed pipe is `BrokenPipe`).
    Write(std::io::Error),
}

/// `auvnav pd0 FILE`: decode the file as it is read ([`crate::formats::pd0::Reader`], one
/// ensemble in memory at a time) and write each ensemble's row of [`COLUMNS`] to `out` as it
/// is decoded (a 1 MiB buffer of rows between writes), the header before the first row. The
/// memory does not grow with the file. Returns the decode's accounting; a file without a
/// checksum-valid ensemble is the error [`crate::formats::pd0::read_path`] gives (nothing is
/// written). A stream that turns to junk after valid ensembles stops at `scan_limit` bytes
/// without a valid one ([`crate::formats::pd0::Reader`]; `None`: never) with its error, after
/// the rows before it were written.
pub fn write_table<W: std::io::Write>(path: &Path, mut out: W, scan_limit: Option<u64>) -> Result<DecodeStats, TableError> {
    use crate::error::ResultExt;
    use crate::formats::pd0::Reader;
    const FLUSH: usize = 1 << 20;
    let name = path.display().to_string();
    let f = std::fs::File::open(path).map_err(|e| TableError::Read(crate::error::Error::io("read PD0 file", path, e)))?;
    if f.metadata().is_ok_and(|m| m.is_dir()) {
        return Err(TableError::Read(crate::error::Error::io("read PD0 file", path, std::io::Error::from_raw_os_error(libc::EISDIR))));
    }
    let mut reader = Reader::new(crate::formats::progress::counting(f), scan_limit);
    let mut buf: Vec<u8> = Vec::with_capacity(FLUSH + 4096);
    let mut first = true;
    loop {
        let e = reader.next_ensemble().with_context(|| format!("in PD0 file {name}"));
        let e = match e {
            Ok(Some(e)) => e,
            Ok(None) => break,
            Err(err) => {
                // The rows decoded before the junk are written, then the error.
                out.write_all(&buf).and_then(|_| out.flush()).map_err(TableError::Write)?;
                return Err(TableError::Read(err));
            }
        };
        if first {
            buf.extend_from_slice(COLUMNS.join(",").as_bytes());
            buf.push(b'\n');
            first = false;
        }
        push_ensemble_row(&mut buf, &e);
        if buf.len() >= FLUSH {
            out.write_all(&buf).map_err(TableError::Write)?;
            buf.clear();
        }
    }
    let stats = reader.stats().clone();
    if stats.ensembles == 0 {
        return Err(TableError::Read(crate::formats::pd0::no_ensemble_error(&name, &stats)));
    }
    out.write_all(&buf).and_then(|_| out.flush()).map_err(TableError::Write)?;
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The oracle: the standard formatter, `format!("{v:.d$}")`.
    fn check(v: f64, d: usize) {
        let mut b = Vec::new();
        push_fixed(&mut b, v, d);
        assert_eq!(String::from_utf8(b).unwrap(), format!("{v:.d$}"), "{v:e} ({:#x}) with {d} digits", v.to_bits());
    }

    #[test]
    fn fixed_decimals_are_the_standard_formatters_bytes() {
        // Ties and near-ties in binary (0.125, 2.5, 0.005 ± ulps), signed zeros, values that round
        // to zero, large and non-finite values.
        let mut edge = vec![0.0, -0.0, 0.5, 1.5, 2.5, -2.5, 0.125, 0.375, -0.125, 0.005, 0.015, 0.045, 1.005, 2.675, 1e15, 4.5e15, 1e300, -1e-300];
        edge.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MIN_POSITIVE, 5e-324, -0.001, -0.0049, 359.995, 655.35, -327.68]);
        for &v in &edge.clone() {
            edge.extend([f64::from_bits(v.to_bits().wrapping_add(1)), f64::from_bits(v.to_bits().wrapping_sub(1))]);
        }
        for &v in &edge {
            for d in 0..=10 {
                check(v, d);
            }
        }
        // Every scaled integer a PD0 field can hold (0.01 and 0.001 steps, as the decoder makes
        // them), and random bit patterns and magnitudes.
        for raw in -40000i32..=70000 {
            check(raw as f64 * 0.01, 2);
            check(raw as f64 / 100.0, 2);
            check(raw as f64 * 0.001, 3);
            check(raw as f64 * 0.1, 1);
            check(raw as f64 * 0.005, 2);
        }
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        for _ in 0..300_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let mag = 10f64.powi((x % 24) as i32 - 8);
            let v = (x >> 11) as f64 / (1u64 << 53) as f64 * mag * if x & 1 == 0 { 1.0 } else { -1.0 };
            check(v, (x >> 5) as usize % 5);
            check(f64::from_bits(x), (x >> 9) as usize % 4);
        }
    }

    fn data_files() -> Vec<std::path::PathBuf> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pd0");
        let mut v: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e != "csv")).collect();
        v.sort();
        v
    }

    #[test]
    fn the_fast_rows_are_the_csv_writers_rows_on_every_shared_file() {
        let files = data_files();
        assert!(files.len() >= 4, "{files:?}");
        let mut rows = 0;
        for f in &files {
            let Ok(p) = crate::formats::pd0::read_path(f, None) else { continue };
            // The oracle: csv::Writer of the String cells, as the command wrote them before.
            let mut w = csv::Writer::from_writer(Vec::new());
            w.write_record(COLUMNS).unwrap();
            for e in &p.ensembles {
                w.write_record(ensemble_row(e)).unwrap();
            }
            let want = w.into_inner().unwrap();
            let mut got = Vec::new();
            let stats = write_table(f, &mut got, Some(crate::formats::pd0::DEFAULT_SCAN_LIMIT)).unwrap();
            assert_eq!(stats, p.stats, "{}", f.display());
            assert!(got == want, "{}: the rows differ", f.display());
            rows += p.ensembles.len();
        }
        assert!(rows > 1000, "{rows}");
    }

    #[test]
    fn a_file_without_an_ensemble_writes_nothing_and_names_the_file() {
        let d = std::env::temp_dir().join(format!("auvnav-pd0-table-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let f = d.join("junk.000");
        std::fs::write(&f, vec![0x55u8; 5000]).unwrap();
        let mut got = Vec::new();
        match write_table(&f, &mut got, Some(crate::formats::pd0::DEFAULT_SCAN_LIMIT)) {
            Err(TableError::Read(e)) => assert!(e.to_string().contains("junk.000") && e.to_string().contains("no checksum-valid PD0 ensemble in 5000 bytes"), "{e}"),
            other => panic!("{other:?}"),
        }
        assert!(got.is_empty());
    }
}
