//! The PD0 reader against an independent decode (dolfyn 1.3.0, `*.dolfyn-bt.csv` beside the
//! real recordings in ../shared/data/pd0, see that folder's README) and the README's
//! checksum-valid ensemble counts.

use auvnav::formats::pd0::{self, Pd0};
use std::path::PathBuf;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pd0").join(name)
}

fn load(name: &str) -> Pd0 {
    let bytes = std::fs::read(data(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    pd0::decode(&bytes)
}

struct RefRow {
    time: String,
    hpr: [f64; 3],
    btv: [f64; 4],
    btr: [f64; 4],
    gps: Option<(String, f64, f64)>,
}

fn reference(name: &str) -> Vec<RefRow> {
    let text = std::fs::read_to_string(data(name)).unwrap();
    let mut rdr = csv::ReaderBuilder::new().flexible(true).comment(Some(b'#')).from_reader(text.as_bytes());
    let hdr = rdr.headers().unwrap().clone();
    let col = |n: &str| hdr.iter().position(|h| h == n);
    let f = |r: &csv::StringRecord, i: usize| r[i].parse::<f64>().unwrap_or(f64::NAN);
    rdr.records()
        .map(|r| {
            let r = r.unwrap();
            let gps = col("gps_time_utc").and_then(|g| {
                let t = r.get(g)?.to_string();
                (!t.is_empty()).then(|| (t, f(&r, col("lat_deg").unwrap()), f(&r, col("lon_deg").unwrap())))
            });
            RefRow {
                time: r[0].to_string(),
                hpr: [f(&r, 1), f(&r, 2), f(&r, 3)],
                btv: [f(&r, 4), f(&r, 5), f(&r, 6), f(&r, 7)],
                btr: [f(&r, 8), f(&r, 9), f(&r, 10), f(&r, 11)],
                gps,
            }
        })
        .collect()
}

/// Every reference row must match the k-th decoded ensemble; dolfyn may drop the last one or
/// two ensembles (README caveat 1), so the decode may be up to two longer, never shorter.
fn check(file: &str, csv: &str, heading_offset: f64, expect_ensembles: usize) {
    let p = load(file);
    assert_eq!(p.stats.ensembles, expect_ensembles, "{file}: {:?}", p.stats.rejected);
    let refs = reference(csv);
    assert!(refs.len() <= p.ensembles.len() && refs.len() + 2 >= p.ensembles.len(), "{file}: {} vs {}", refs.len(), p.ensembles.len());
    for (k, (r, e)) in refs.iter().zip(&p.ensembles).enumerate() {
        let v = &e.variable;
        // dolfyn prints milliseconds (rounded down from a float), the instrument hundredths.
        let ours = v.time.iso();
        assert_eq!(ours[..19], r.time[..19], "{file} ensemble {k} time");
        let frac = |s: &str| s[19..].parse::<f64>().unwrap();
        assert!((frac(&ours) - frac(&r.time)).abs() < 1.5e-3, "{file} ensemble {k}: {ours} vs {}", r.time);
        let heading = (v.heading_deg + heading_offset).rem_euclid(360.0);
        for (got, want, what) in [(heading, r.hpr[0], "heading"), (v.pitch_deg, r.hpr[1], "pitch"), (v.roll_deg, r.hpr[2], "roll")] {
            assert!((got - want).abs() <= 0.01, "{file} ensemble {k} {what}: {got} vs {want}");
        }
        let bt = e.bottom_track.as_ref().unwrap_or_else(|| panic!("{file} ensemble {k}: no bottom track"));
        for i in 0..4 {
            let got = bt.velocity_mps(i).unwrap_or(-32.768);
            assert!((got - r.btv[i]).abs() <= 0.001, "{file} ensemble {k} bt v{}: {got} vs {}", i + 1, r.btv[i]);
            assert!((bt.range_m[i] - r.btr[i]).abs() <= 0.01, "{file} ensemble {k} bt r{}: {} vs {}", i + 1, bt.range_m[i], r.btr[i]);
        }
    }
    // GPS: each fix dolfyn kept (its time axis, UTC date from the instrument clock) must be
    // one of ours, same time of day and position to 1e-5° (dolfyn keeps them as float32: half
    // an ulp is 3.8e-6° at 149°).
    let ours: Vec<_> = p.ensembles.iter().flat_map(|e| e.gga.iter()).collect();
    let mut n_gps = 0;
    for r in &refs {
        if let Some((t, lat, lon)) = &r.gps {
            n_gps += 1;
            let tod: f64 = {
                let hms = &t[11..];
                hms[0..2].parse::<f64>().unwrap() * 3600.0 + hms[3..5].parse::<f64>().unwrap() * 60.0 + hms[6..].parse::<f64>().unwrap()
            };
            let hit = ours.iter().any(|f| {
                (f.utc_seconds_of_day - tod).abs() < 2e-3 && (f.lat_deg - lat).abs() < 1e-5 && (f.lon_deg - lon).abs() < 1e-5
            });
            assert!(hit, "{file}: reference fix {t} {lat} {lon} not decoded");
        }
    }
    if csv.starts_with("winriver") || csv.starts_with("RiverPro") {
        assert!(n_gps > 0, "{file}: the reference has GPS");
    }
}

#[test]
fn winriver01_matches_dolfyn() {
    // README caveat 2: dolfyn added a declination of +8.28° to this file's heading.
    check("winriver01.PD0", "winriver01.dolfyn-bt.csv", 8.28, 262);
}

#[test]
fn winriver02_matches_dolfyn() {
    check("winriver02.PD0", "winriver02.dolfyn-bt.csv", 0.0, 75);
}

#[test]
fn riverpro_matches_dolfyn() {
    check("RiverPro_test01.PD0", "RiverPro_test01.dolfyn-bt.csv", 0.0, 273);
    let p = load("RiverPro_test01.PD0");
    assert_eq!(p.ensembles[0].fixed.frame, pd0::Frame::Beam);
    // The RiverPro writes IDs this reader skips; they are counted, not fatal.
    for id in [0x3200u16, 0x4100, 0x4400, 0x4401] {
        assert_eq!(p.stats.unknown_types.get(&id), Some(&273), "{id:#06x}");
    }
}

#[test]
fn rdi_with_bt_matches_dolfyn() {
    check("RDI_withBT.000", "RDI_withBT.dolfyn-bt.csv", 0.0, 1721);
    let p = load("RDI_withBT.000");
    assert_eq!(p.ensembles[0].fixed.frame, pd0::Frame::Earth);
    // Cut at 1 000 000 bytes: the last ensemble is incomplete and reported.
    assert!(p.stats.truncated.is_some(), "{:?}", p.stats);
}

#[test]
fn files_without_bottom_track_give_the_checksum_valid_counts() {
    for (file, n, frame) in [
        ("RDI_7f79.000", 60, pd0::Frame::Beam),
        ("RDI_7f79_2.000", 2, pd0::Frame::Earth),
        ("RDI_test01.000", 22, pd0::Frame::Beam),
    ] {
        let p = load(file);
        assert_eq!(p.stats.ensembles, n, "{file}: {:?}", p.stats);
        assert!(p.ensembles.iter().all(|e| e.bottom_track.is_none() && e.fixed.frame == frame), "{file}");
        // Ensemble numbers increase by one through the junk: nothing valid was lost.
        let nums: Vec<u32> = p.ensembles.iter().map(|e| e.variable.ensemble_number).collect();
        assert!(nums.windows(2).all(|w| w[1] > w[0]), "{file}: {nums:?}");
        // Every byte is either in a decoded ensemble or counted as skipped.
        let sizes: usize = p.ensembles.iter().map(|e| e.size).sum();
        assert_eq!(sizes + p.stats.bytes_skipped, p.stats.bytes_total, "{file}");
        assert!(p.ensembles.windows(2).all(|w| w[0].offset + w[0].size <= w[1].offset), "{file}: overlap");
    }
    let p = load("RDI_7f79.000");
    assert!(p.stats.bytes_skipped >= 9768, "{:?}", p.stats.bytes_skipped);
}
