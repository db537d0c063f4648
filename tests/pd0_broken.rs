//! A corpus of broken PD0 inputs made from the good recordings (truncations, flipped bytes,
//! bad checksums, junk, false headers, duplicated and reordered ensembles, out-of-range
//! values, empty and missing files). Each has the outcome docs/pd0.md documents: the reader
//! never panics, every candidate ensemble is decoded or rejected with a reason, the CLI exits
//! 0 when at least one ensemble is valid and 2 (with the file named) when none is.

use auvnav::formats::pd0::source::{dead_reckon, Pd0Options, Pd0Run};
use auvnav::nav::dead_reckoning::DrConfig;
use auvnav::filters::FilterKind;
use auvnav::formats::pd0::{self, Pd0};
use std::path::PathBuf;
use std::process::Command;

fn data(name: &str) -> Vec<u8> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pd0").join(name);
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn cfg() -> DrConfig {
    DrConfig { bt_sigma: 0.03, heading_sigma: 0.017, accel_psd: 0.01, pos0_sigma: 0.0, vel0_sigma: 5.0, filter: FilterKind::Joseph }
}

fn run(p: &Pd0) -> Pd0Run {
    dead_reckon(p, "test.PD0", cfg(), &Pd0Options { declination: 0.0, max_speed: 10.0, max_gap: 30.0 })
}

/// Recompute the checksum of the ensemble at `off` (after a deliberate, "valid" edit).
fn rechecksum(buf: &mut [u8], off: usize) {
    let n = u16::from_le_bytes([buf[off + 2], buf[off + 3]]) as usize;
    let s = buf[off..off + n].iter().fold(0u16, |a, &b| a.wrapping_add(b as u16));
    buf[off + n..off + n + 2].copy_from_slice(&s.to_le_bytes());
}

/// Offset of data type `id` inside the ensemble at `off`.
fn block(buf: &[u8], off: usize, id: u16) -> usize {
    let n = buf[off + 5] as usize;
    (0..n)
        .map(|k| off + u16::from_le_bytes([buf[off + 6 + 2 * k], buf[off + 7 + 2 * k]]) as usize)
        .find(|&o| u16::from_le_bytes([buf[o], buf[o + 1]]) == id)
        .unwrap()
}

/// The accounting invariants every decode and every run must satisfy.
fn invariants(name: &str, p: &Pd0) {
    let s = &p.stats;
    let inside: usize = p.ensembles.iter().map(|e| e.size).sum();
    assert_eq!(inside + s.bytes_skipped, s.bytes_total, "{name}: bytes unaccounted");
    assert_eq!(s.ensembles, p.ensembles.len(), "{name}");
    assert_eq!(s.rejections.len(), s.rejected.values().sum::<usize>(), "{name}");
    let run = run(p);
    let acc = &run.accounting;
    assert!(acc.balanced(), "{name}: records unaccounted {acc:?}");
    assert_eq!(acc.records_read, s.candidates(), "{name}");
    for e in &run.track {
        assert!(e.east_m.is_finite() && e.north_m.is_finite(), "{name}: non-finite track");
    }
    // Every rejection the reader made is named by its byte offset.
    for (off, _) in s.rejections.iter().take(10) {
        assert!(acc.messages.iter().any(|m| m.starts_with(&format!("test.PD0 byte {off}:"))), "{name}: {:?}", acc.messages);
    }
}

struct Case {
    name: String,
    bytes: Vec<u8>,
    /// Expected checksum-valid ensembles.
    ensembles: usize,
    /// Expected rejection reasons (decoder or processing), each at least once.
    reasons: Vec<&'static str>,
    truncated: bool,
}

fn corpus() -> Vec<Case> {
    let good = data("winriver02.PD0"); // 75 ensembles, bottom track, GPS
    let p = pd0::decode(&good);
    let n = p.ensembles.len();
    assert_eq!(n, 75);
    let offs: Vec<usize> = p.ensembles.iter().map(|e| e.offset).collect();
    let sizes: Vec<usize> = p.ensembles.iter().map(|e| e.size).collect();
    // Position inside ensemble k: from its start if ≥ 0, else from its end.
    let at = |k: usize, x: i64| if x >= 0 { x as usize } else { (sizes[k] as i64 + x) as usize };
    let mut v = Vec::new();
    let mut case = |name: String, bytes: Vec<u8>, ensembles: usize, reasons: Vec<&'static str>, truncated: bool| {
        v.push(Case { name, bytes, ensembles, reasons, truncated })
    };
    // 1–8: truncations inside the k-th ensemble: k ensembles survive, the tail is reported.
    for (k, cut) in [(0usize, 3i64), (0, 7), (1, 100), (10, 2), (20, 2000), (40, -1), (60, -2), (74, 5)] {
        let end = offs[k] + at(k, cut);
        case(format!("truncated in ensemble {k} at +{cut}"), good[..end].to_vec(), k, vec![], true);
    }
    // 9–16: one flipped byte in the body of ensemble k: that ensemble fails its checksum.
    for (k, x) in [(0usize, 200i64), (3, 500), (17, 1000), (30, -3), (44, 260), (50, 2000), (63, 300), (74, 1500)] {
        let mut b = good.clone();
        b[offs[k] + at(k, x)] ^= 0x5A;
        case(format!("flipped byte in ensemble {k} at {x}"), b, n - 1, vec!["bad checksum"], false);
    }
    // 17–19: the checksum itself damaged.
    for k in [0usize, 37, 74] {
        let mut b = good.clone();
        b[offs[k] + sizes[k] - 1] ^= 0xFF;
        case(format!("bad checksum of ensemble {k}"), b, n - 1, vec!["bad checksum"], false);
    }
    // 20–22: junk without 7F between ensembles: all decoded, junk skipped.
    for (k, len) in [(0usize, 1usize), (10, 977), (74, 5000)] {
        let mut b = good[..offs[k]].to_vec();
        b.extend((0..len).map(|i| (i * 37 % 126) as u8));
        b.extend_from_slice(&good[offs[k]..]);
        case(format!("{len} junk bytes before ensemble {k}"), b, n, vec![], false);
    }
    // 23–25: false headers in junk: 7F 7F with a huge, a tiny and an inconsistent byte count.
    for (k, hdr) in [(5usize, vec![0x7F, 0x7F, 0xFF, 0xFF, 0, 7]), (6, vec![0x7F, 0x7F, 2, 0]), (7, vec![0x7F, 0x7F, 0x40, 0, 0, 200, 1, 2])] {
        let mut b = good[..offs[k]].to_vec();
        b.extend_from_slice(&hdr);
        b.extend_from_slice(&good[offs[k]..]);
        case(format!("false header before ensemble {k}"), b, n, vec![], false);
    }
    // 26: a header announcing more bytes than the file has, then valid ensembles: not a
    // truncation (valid data follows), a false header.
    {
        let mut b = good.clone();
        b[offs[2] + 2..offs[2] + 4].copy_from_slice(&0xFFF0u16.to_le_bytes());
        case("ensemble 2 with a huge byte count".into(), b, n - 1, vec![], false);
    }
    // 27: an ensemble duplicated: decoded twice, the second copy rejected by processing.
    {
        let mut b = good[..offs[9]].to_vec();
        b.extend_from_slice(&good[offs[8]..]);
        case("ensemble 8 duplicated".into(), b, n + 1, vec!["time not increasing"], false);
    }
    // 28: two ensembles swapped: time goes backwards once.
    {
        let mut b = good[..offs[20]].to_vec();
        b.extend_from_slice(&good[offs[21]..offs[22]]);
        b.extend_from_slice(&good[offs[20]..offs[21]]);
        b.extend_from_slice(&good[offs[22]..]);
        case("ensembles 20 and 21 swapped".into(), b, n, vec!["time not increasing"], false);
    }
    // 29: a month of 13 written with a valid checksum: rejected by the reader.
    {
        let mut b = good.clone();
        let vl = block(&b, offs[12], 0x0080);
        b[vl + 5] = 13;
        b[vl + 59] = 13;
        rechecksum(&mut b, offs[12]);
        case("month 13 in ensemble 12".into(), b, n - 1, vec!["invalid clock time"], false);
    }
    // 30: bottom-track velocities of 30 m/s (valid checksum): out of physical range.
    {
        let mut b = good.clone();
        let bt = block(&b, offs[15], 0x0600);
        for i in 0..4 {
            b[bt + 24 + 2 * i..bt + 26 + 2 * i].copy_from_slice(&30000i16.to_le_bytes());
        }
        rechecksum(&mut b, offs[15]);
        case("30 m/s bottom track in ensemble 15".into(), b, n, vec!["velocity out of range"], false);
    }
    // 31: two beams invalid (valid checksum): no solution, coasted.
    {
        let mut b = good.clone();
        let bt = block(&b, offs[16], 0x0600);
        for i in [0usize, 2] {
            b[bt + 24 + 2 * i..bt + 26 + 2 * i].copy_from_slice(&(-32768i16).to_le_bytes());
        }
        rechecksum(&mut b, offs[16]);
        case("two invalid beams in ensemble 16".into(), b, n, vec!["bottom track invalid (fewer than 3 beams)"], false);
    }
    // 32: the fixed leader's ID overwritten (valid checksum): no fixed leader.
    {
        let mut b = good.clone();
        let fl = block(&b, offs[30], 0x0000);
        b[fl..fl + 2].copy_from_slice(&0x0F0Fu16.to_le_bytes());
        rechecksum(&mut b, offs[30]);
        case("no fixed leader in ensemble 30".into(), b, n - 1, vec!["no fixed leader"], false);
    }
    // 32b: a heading of 400° (valid checksum): attitude out of range, ping not used.
    {
        let mut b = good.clone();
        let vl = block(&b, offs[33], 0x0080);
        b[vl + 18..vl + 20].copy_from_slice(&40000u16.to_le_bytes());
        rechecksum(&mut b, offs[33]);
        case("heading 400° in ensemble 33".into(), b, n, vec!["attitude out of range"], false);
    }
    // 33: data-type offsets out of order: a header that is not self-consistent.
    {
        let mut b = good.clone();
        let o = offs[40];
        b.swap(o + 6, o + 8);
        b.swap(o + 7, o + 9);
        case("offsets out of order in ensemble 40".into(), b, n - 1, vec![], false);
    }
    // 34: every 997th byte flipped: many ensembles lost, no panic, accounting holds.
    {
        let mut b = good.clone();
        for i in (0..b.len()).step_by(997) {
            b[i] ^= 0xA5;
        }
        let left = pd0::decode(&b).stats.ensembles; // the count is checked by the invariants
        case("every 997th byte flipped".into(), b, left, vec!["bad checksum"], false);
    }
    // 35: three files concatenated: all their ensembles; RDI_test01's cut tail is followed by
    // valid data, so it is junk in the middle, not a truncated end.
    {
        let mut b = good.clone();
        b.extend_from_slice(&data("RDI_test01.000"));
        b.extend_from_slice(&data("RiverPro_test01.PD0"));
        case("three files concatenated".into(), b, n + 22 + 273, vec![], false);
    }
    v
}

#[test]
fn every_broken_input_gives_its_documented_outcome() {
    let cases = corpus();
    assert!(cases.len() >= 30);
    for c in &cases {
        let p = pd0::decode(&c.bytes);
        assert_eq!(p.stats.ensembles, c.ensembles, "{}: {:?}", c.name, p.stats.rejected);
        assert_eq!(p.stats.truncated.is_some(), c.truncated, "{}: {:?}", c.name, p.stats.truncated);
        invariants(&c.name, &p);
        let rejected = run(&p).accounting.rejected;
        for r in &c.reasons {
            assert!(rejected.get(*r).copied().unwrap_or(0) >= 1, "{}: no '{r}' in {:?}", c.name, rejected);
        }
    }
}

fn auvnav(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_auvnav")).args(args).output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into(), String::from_utf8_lossy(&o.stderr).into())
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auvnav-pd0-broken-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn the_cli_exits_2_naming_the_file_when_nothing_is_valid() {
    let empty = tmp("empty.PD0");
    std::fs::write(&empty, b"").unwrap();
    let junk = tmp("junk.PD0");
    std::fs::write(&junk, vec![0x7Fu8; 4096]).unwrap();
    let only_tail = tmp("tail.PD0");
    std::fs::write(&only_tail, &data("winriver02.PD0")[..3000]).unwrap();
    let missing = tmp("does-not-exist.PD0");
    for f in [&empty, &junk, &only_tail, &missing] {
        for cmd in [vec!["pd0", f.to_str().unwrap()], vec!["process", "pd0", f.to_str().unwrap(), "--out", tmp("o").to_str().unwrap()]] {
            let (code, _, err) = auvnav(&cmd);
            assert_eq!(code, 2, "{cmd:?}: {err}");
            assert!(err.contains(f.file_name().unwrap().to_str().unwrap()), "{cmd:?}: {err}");
            assert!(!err.contains("panicked"), "{err}");
        }
    }
    let (code, _, err) = auvnav(&["pd0", empty.to_str().unwrap()]);
    assert!(code == 2 && err.contains("empty"), "{err}");
    // Bad option values are errors too, with the unit rules spelled out.
    let good = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pd0/winriver02.PD0");
    for bad in [["--bt-noise", "0.03"], ["--bt-noise", "3 deg"], ["--declination", "400"], ["--max-gap", "-1 s"]] {
        let opt = format!("{}={}", bad[0], bad[1]);
        let (code, _, err) = auvnav(&["process", "pd0", good.to_str().unwrap(), &opt, "--out", tmp("o").to_str().unwrap()]);
        assert_eq!(code, 2, "{bad:?}: {err}");
        assert!(err.contains(bad[0].trim_start_matches('-')), "{bad:?}: {err}");
    }
}

#[test]
fn the_cli_decodes_what_survives_and_reports_the_damage() {
    let good = data("winriver02.PD0");
    let p = pd0::decode(&good);
    let mut b = good.clone();
    b[p.ensembles[3].offset + 500] ^= 0x5A;
    b.truncate(p.ensembles[70].offset + 100);
    let f = tmp("damaged.PD0");
    std::fs::write(&f, &b).unwrap();
    let (code, out, err) = auvnav(&["pd0", f.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.lines().count(), 1 + 69, "header + 69 ensembles");
    assert!(err.contains("1 × bad checksum") && err.contains(&format!("at bytes {}", p.ensembles[3].offset)), "{err}");
    assert!(err.contains(&format!("truncated: the ensemble at byte {}", p.ensembles[70].offset)), "{err}");
    let dir = tmp("out-damaged");
    let (code, _, err) = auvnav(&["process", "pd0", f.to_str().unwrap(), "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["records_read"], 71);
    assert_eq!(s["rejected"]["bad checksum"], 1);
    assert_eq!(s["rejected"]["truncated last ensemble"], 1);
    assert_eq!(s["records_used"], 69);
    // Only this test's own output: the folder is shared with the other tests of this file,
    // which may still be writing in it.
    let _ = std::fs::remove_dir_all(&dir);
}
