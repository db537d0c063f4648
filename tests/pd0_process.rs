//! `auvnav process pd0` and `auvnav pd0` end to end on real recordings, checked against
//! oracles computed here independently of the code under test.

use auvnav::formats::pd0;
use std::path::PathBuf;
use std::process::Command;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pd0").join(name)
}

fn auvnav(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_auvnav")).args(args).output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into(), String::from_utf8_lossy(&o.stderr).into())
}

/// Great-circle distance on a sphere of the mean Earth radius (haversine), m.
fn haversine(lat1: f64, lon1: f64, lat2: f64, lon2: f64) -> f64 {
    let (p1, p2) = (lat1.to_radians(), lat2.to_radians());
    let dp = p2 - p1;
    let dl = (lon2 - lon1).to_radians();
    let a = (dp / 2.0).sin().powi(2) + p1.cos() * p2.cos() * (dl / 2.0).sin().powi(2);
    2.0 * 6_371_008.8 * a.sqrt().asin()
}

#[test]
fn riverpro_track_error_against_gps_is_what_an_independent_distance_says() {
    let dir = std::env::temp_dir().join(format!("auvnav-pd0-process-{}", std::process::id()));
    let (code, _, err) = auvnav(&["process", "pd0", data("RiverPro_test01.PD0").to_str().unwrap(), "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let rejected: u64 = s["rejected"].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum();
    assert_eq!(s["records_read"].as_u64().unwrap(), s["records_used"].as_u64().unwrap() + rejected);
    assert_eq!(s["records_read"], 273);
    for k in ["records_read", "records_used", "rejected", "gps_fixes", "distance_m", "duration_s", "final_error_vs_gps_m", "rms_error_vs_gps_m", "percent_dt_final"] {
        assert!(!s[k].is_null(), "summary lacks {k}");
    }
    // Oracle: the haversine distance from the track's last position to the file's last GPS
    // fix (decoded here). They are < 1 s apart at ≈ 1 m/s, so within 1.5 m of the summary.
    let track = std::fs::read_to_string(dir.join("track.csv")).unwrap();
    let last: Vec<&str> = track.lines().last().unwrap().split(',').collect();
    let (lat, lon): (f64, f64) = (last[1].parse().unwrap(), last[2].parse().unwrap());
    let p = pd0::decode(&std::fs::read(data("RiverPro_test01.PD0")).unwrap());
    let f = p.ensembles.iter().flat_map(|e| &e.gga).last().unwrap();
    let d = haversine(lat, lon, f.lat_deg, f.lon_deg);
    let final_err = s["final_error_vs_gps_m"].as_f64().unwrap();
    assert!((d - final_err).abs() < 1.5, "haversine {d} vs summary {final_err}");
    // Oracle for the beam → instrument → earth chain (this file is beam frame): GPS. The
    // rotation and scale best mapping the estimate onto GPS must be a plausible compass /
    // declination error and a near-unit scale; a mirrored or mis-scaled beam matrix gives
    // ≈ 160–180° or a scale off by several per cent.
    let rot = s["fit_vs_gps"]["heading_correction_deg"].as_f64().unwrap();
    let scale = s["fit_vs_gps"]["scale_factor"].as_f64().unwrap();
    assert!(rot.abs() < 20.0 && (scale - 1.0).abs() < 0.02, "rotation {rot}°, scale {scale}");
    // The start is the first fix: the track's first GPS-time position is on it.
    let first_err: f64 = std::fs::read_to_string(dir.join("gps_error.csv")).unwrap().lines().nth(1).unwrap().rsplit(',').next().unwrap().parse().unwrap();
    assert!(first_err < 1e-6, "{first_err}");
    // Path length of the estimate: the sum of haversine steps of track.csv.
    let pts: Vec<(f64, f64)> = track.lines().skip(1).map(|l| {
        let c: Vec<&str> = l.split(',').collect();
        (c[1].parse().unwrap(), c[2].parse().unwrap())
    }).collect();
    let len: f64 = pts.windows(2).map(|w| haversine(w[0].0, w[0].1, w[1].0, w[1].1)).sum();
    let dist = s["distance_m"].as_f64().unwrap();
    assert!((len - dist).abs() < 0.01 * dist, "{len} vs {dist}");
    // GeoJSON: a FeatureCollection whose first line has one [lon, lat] per track row.
    let g: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("track.geojson")).unwrap()).unwrap();
    assert_eq!(g["type"], "FeatureCollection");
    let c = g["features"][0]["geometry"]["coordinates"].as_array().unwrap();
    assert_eq!(c.len(), pts.len());
    assert!((c[0][0].as_f64().unwrap() - pts[0].1).abs() < 1e-7 && (c[0][1].as_f64().unwrap() - pts[0].0).abs() < 1e-7);
    assert!(std::fs::read_to_string(dir.join("track.svg")).unwrap().contains("<svg"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn pd0_command_prints_one_row_per_valid_ensemble_with_the_documented_columns() {
    let (code, out, err) = auvnav(&["pd0", data("RDI_withBT.000").to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let mut lines = out.lines();
    let hdr: Vec<&str> = lines.next().unwrap().split(',').collect();
    for c in ["ensemble", "time", "heading_deg", "pitch_deg", "roll_deg", "frame", "bt_v1_mps", "bt_v4_mps", "bt_r1_m", "bt_r4_m"] {
        assert!(hdr.contains(&c), "{c} missing");
    }
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 1721);
    // The first ensembles' bottom track is the invalid marker: empty cells.
    let v1 = hdr.iter().position(|&h| h == "bt_v1_mps").unwrap();
    assert_eq!(rows[0][v1], "");
    assert!(rows.iter().all(|r| r[hdr.iter().position(|&h| h == "frame").unwrap()] == "earth"));
    assert!(err.contains("1721 checksum-valid ensembles") && err.contains("0x0600×1721") && err.contains("truncated"), "{err}");
}
