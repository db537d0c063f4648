//! The RTS smoother over the nonlinear engine (`auvnav simulate --smooth`): Monte Carlo of the
//! shipped `dvl-outage` scenario (a 10-minute bottom-lock loss), the smoothed error against the
//! truth. Oracles: the χ² interval of the NEES (2 dof, runs × 2 dof in the per-epoch mean) and
//! the forward filter's own RMS (the smoothed estimate uses every measurement, so it cannot be
//! worse beyond Monte Carlo noise).

use auvnav::filters::FilterKind;
use auvnav::nav::SmoothingConfig;
use auvnav::sim::closed_loop::{self, RunOptions};
use auvnav::sim::scenario::Scenario;

#[test]
fn smoothed_monte_carlo_is_consistent_and_no_worse_than_the_forward_filter() {
    let sc = Scenario::from_file(std::path::Path::new("scenarios/dvl-outage.toml")).unwrap();
    let truth = closed_loop::truth(&sc);
    let runs = 32;
    let mc = closed_loop::monte_carlo_with(&sc, &truth, FilterKind::Conventional, runs, 5, Some(SmoothingConfig::default()), &|_| {}).unwrap();
    let sm = mc.smoothed.as_ref().unwrap();
    assert_eq!(sm.len(), mc.stats.len());
    let mean = |v: &mut dyn Iterator<Item = f64>| {
        let (s, n) = v.filter(|x| x.is_finite()).fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
        s / n as f64
    };
    let nees_f = mean(&mut mc.stats.iter().map(|s| s.nees()));
    let nees_s = mean(&mut sm.iter().map(|s| s.nees()));
    // Each epoch's mean NEES over 32 runs is χ²(64)/32: 95 % interval [1.43, 2.69].
    println!("NEES_H mean: forward {nees_f:.3}, smoothed {nees_s:.3}");
    assert!((1.43..=2.69).contains(&nees_f), "forward NEES {nees_f}");
    assert!((1.43..=2.69).contains(&nees_s), "smoothed NEES {nees_s}");
    // RMS over 32 runs: relative sd ≈ 1/√64 = 12.5 %; smoothed ≤ forward within 3 of those.
    let tol = 1.0 + 3.0 / (2.0 * runs as f64).sqrt();
    let mut worst: f64 = 0.0;
    let mut in_outage = Vec::new();
    for (k, (f, s)) in mc.stats.iter().zip(sm).enumerate() {
        let r = s.rms_h() / f.rms_h();
        worst = worst.max(r);
        assert!(r <= tol, "t {}: smoothed RMS {} > forward {}", mc.times[k], s.rms_h(), f.rms_h());
        if (3300.0..3600.0).contains(&mc.times[k]) {
            in_outage.push(r);
        }
    }
    let outage_ratio = in_outage.iter().sum::<f64>() / in_outage.len() as f64;
    println!("worst smoothed/forward RMS ratio {worst:.3}; mean in the last 300 s of the outage {outage_ratio:.3}");
    // Late in the outage the forward error has grown freely; the smoother ties it to the
    // bottom lock regained at 3600 s.
    assert!(outage_ratio < 0.8, "{outage_ratio}");
    let last = mc.stats.len() - 1;
    assert!((sm[last].rms_h() - mc.stats[last].rms_h()).abs() <= 1e-9 * mc.stats[last].rms_h());
}

/// The store spills to its temporary file when the budget is small, and the smoothed run is
/// the same bit for bit.
#[test]
fn a_spilling_store_gives_the_same_smoothed_run() {
    let mut sc = Scenario::from_file(std::path::Path::new("scenarios/dvl-outage.toml")).unwrap();
    sc.epochs = 600;
    let truth = closed_loop::truth(&sc);
    let run = |bytes| {
        let opt = RunOptions { smooth: Some(SmoothingConfig { memory_bytes: bytes }), ..Default::default() };
        closed_loop::run_once(&sc, &truth, FilterKind::Conventional, 3, 0, &opt).unwrap()
    };
    let a = run(usize::MAX);
    let sa = a.smoothing.unwrap();
    let b = run(100 * sa.record_bytes);
    let sb = b.smoothing.unwrap();
    println!("{sa:?} {sb:?}");
    assert_eq!(sa.spilled, 0);
    assert!(sb.spilled > 0 && sb.peak_in_memory <= 100);
    assert_eq!(sa.epochs, sb.epochs);
    for (x, y) in a.smoothed.iter().zip(&b.smoothed) {
        assert_eq!(x.err_n.to_bits(), y.err_n.to_bits());
        assert_eq!(x.var_e.to_bits(), y.var_e.to_bits());
    }
}

fn table(p: &std::path::Path) -> Vec<std::collections::HashMap<String, String>> {
    let mut r = csv::Reader::from_path(p).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records().map(|x| h.iter().cloned().zip(x.unwrap().iter().map(String::from)).collect()).collect()
}

/// `auvnav simulate --smooth` writes run 0's smoothed track: `track_smoothed.csv` (one row per
/// nav.csv row), the smoothed line in `track.geojson` and `track.svg`; without `--smooth`
/// only the truth and the estimate are in the GeoJSON. Oracles: nav.csv of the same run — the
/// smoothed position minus the true one, converted to metres independently (a sphere of
/// radius 6 371 km: within 1 % of the ellipsoid's radii), is the printed smoothed error; and at the last epoch,
/// which has no later data, the smoothed position is the forward estimate (RTS).
#[test]
fn simulate_smooth_writes_the_smoothed_track_in_every_output() {
    let base = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("simulate-smooth-outputs");
    let _ = std::fs::remove_dir_all(&base);
    let run = |smooth: bool| {
        let out = base.join(if smooth { "on" } else { "off" });
        let mut args = vec!["simulate", "scenarios/dvl-outage.toml", "--runs", "2", "--out", out.to_str().unwrap()];
        if smooth {
            args.push("--smooth");
        }
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_auvnav")).args(&args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        out
    };
    let on = run(true);
    let nav = table(&on.join("nav.csv"));
    let sm = table(&on.join("track_smoothed.csv"));
    assert_eq!(nav.len(), sm.len());
    let f = |r: &std::collections::HashMap<String, String>, k: &str| r[k].parse::<f64>().unwrap();
    let r_earth = 6_371_000.0f64;
    let mut checked = 0;
    for (n, s) in nav.iter().zip(&sm) {
        assert_eq!(n["time_s"], s["time_s"]);
        if s["lat_smoothed_deg"].is_empty() {
            continue;
        }
        let lat = f(n, "lat_true_deg").to_radians();
        let dn = (f(s, "lat_smoothed_deg") - f(n, "lat_true_deg")).to_radians() * r_earth;
        let de = (f(s, "lon_smoothed_deg") - f(n, "lon_true_deg")).to_radians() * r_earth * lat.cos();
        // Degrees printed to 1e-9 (0.1 mm); the sphere within 1 % of the ellipsoid.
        assert!((dn - f(s, "err_north_m")).abs() < 0.01 * f(s, "err_north_m").abs() + 2e-4, "{dn} vs {}", s["err_north_m"]);
        assert!((de - f(s, "err_east_m")).abs() < 0.01 * f(s, "err_east_m").abs() + 2e-4, "{de} vs {}", s["err_east_m"]);
        checked += 1;
    }
    assert!(checked > nav.len() / 2, "{checked} of {}", nav.len());
    let (ln, ls) = (nav.last().unwrap(), sm.last().unwrap());
    assert!((f(ln, "lat_est_deg") - f(ls, "lat_smoothed_deg")).abs() < 2e-9 && (f(ln, "lon_est_deg") - f(ls, "lon_smoothed_deg")).abs() < 2e-9, "{ln:?} {ls:?}");
    let names = |dir: &std::path::Path| -> Vec<String> {
        let g: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("track.geojson")).unwrap()).unwrap();
        g["features"].as_array().unwrap().iter().map(|x| x["properties"]["name"].as_str().unwrap().to_string()).collect()
    };
    assert_eq!(names(&on), ["truth", "SINS/DVL estimate", "SINS/DVL smoothed (RTS)"]);
    assert!(std::fs::read_to_string(on.join("track.svg")).unwrap().contains("RTS smoothed"));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(on.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["smoothed"]["track_file"], "track_smoothed.csv");
    let off = run(false);
    assert_eq!(names(&off), ["truth", "SINS/DVL estimate"]);
    assert!(!off.join("track_smoothed.csv").exists());
    assert!(!std::fs::read_to_string(off.join("track.svg")).unwrap().contains("RTS smoothed"));
}
