//! Issue 10, "truth generation and sensor simulation at the mechanization's speed" and
//! "outputs are written as they are produced": what the faster paths must still compute.
//!
//! Oracles:
//! - the truth generator against a reference written out here as the generator was before it
//!   was made fast (libm's sine, cosine and tangent at every quadrature node, the kinematics
//!   evaluated afresh at every node, the Earth's radii and gravity through the one-latitude
//!   methods): the IMU increments and the positions agree to rounding, on the sphere and on
//!   WGS-84, through turns, banking and depth changes;
//! - nav.csv written row by row by the command against the whole table the library returns
//!   (`auvnav::report::api::simulate`), byte for byte, with the `--report` path (rows kept in
//!   memory) as a third copy;
//! - the peak resident memory of `auvnav simulate` (the child's `ru_maxrss` from wait4, the
//!   kernel's own count) of a mission and of one twice as long, every DVL epoch an output row:
//!   the rows kept in memory grew it by ≈ 1 kB an epoch (15 MB between these two), the streamed
//!   ones do not. The wait4 helper is tests/hostile_common's `simulate_peak_rss_kb`.

#[allow(dead_code)]
mod hostile_common;

use auvnav::earth::EarthModel;
use auvnav::ins::ImuSample;
use auvnav::sim::closed_loop;
use auvnav::sim::scenario::Scenario;
use auvnav::sim::trajectory::Profile;
use nalgebra::Vector3;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The truth generator as it was before the fast path (src/sim/trajectory.rs at 2007a61):
/// every node's kinematics evaluated, sin L, cos L, tan L by libm at every node.
struct Reference<'a> {
    earth: &'a dyn EarthModel,
    profile: &'a Profile,
    dt: f64,
    i: usize,
    lat: f64,
    lon: f64,
    h: f64,
}

impl Reference<'_> {
    fn next_sample(&mut self) -> ImuSample {
        let r = (0.6f64).sqrt();
        let nodes = [0.5 * (1.0 - r), 0.5, 0.5 * (1.0 + r)];
        let weights = [5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0];
        let (earth, dt, lat, h) = (self.earth, self.dt, self.lat, self.h);
        let t0 = self.i as f64 * dt;
        let (mut dth, mut dv, mut dpos) = (Vector3::zeros(), Vector3::zeros(), Vector3::<f64>::zeros());
        let rm0 = earth.meridian_radius(lat) + h;
        for (x, w) in nodes.iter().zip(weights) {
            let tau = x * dt;
            let k = self.profile.kinematics(t0 + tau);
            let v = &k.vel;
            let (ln, hn) = (lat + v.y / rm0 * tau, h + v.z * tau);
            let rm = earth.meridian_radius(ln) + hn;
            let rn = earth.transverse_radius(ln) + hn;
            let w_ie = Vector3::new(0.0, earth.rate() * ln.cos(), earth.rate() * ln.sin());
            let w_en = Vector3::new(-v.y / rm, v.x / rn, v.x * ln.tan() / rn);
            let c_nb = k.c_bn.transpose();
            let w_ib = k.w_nb_b + c_nb * (w_ie + w_en);
            let f_b = c_nb * (k.vel_dot + (2.0 * w_ie + w_en).cross(v) + Vector3::new(0.0, 0.0, earth.gravity(ln, hn)));
            dth += w * dt * w_ib;
            dv += w * dt * f_b;
            dpos += w * dt * Vector3::new(v.y / rm, v.x / (rn * ln.cos()), v.z);
        }
        self.lat += dpos.x;
        self.lon += dpos.y;
        self.h += dpos.z;
        self.i += 1;
        ImuSample { dtheta: dth, dv }
    }
}

#[test]
fn fast_truth_is_the_reference_truth_to_rounding() {
    // dive-transit-survey (WGS-84 after the edit below; dives, turns with bank, climbs) and
    // lawnmower (turns), at 20 Hz over their first 4000 s, and the seed's straight run (sphere).
    let text = |p: &str| std::fs::read_to_string(root().join(p)).unwrap();
    let cases = [
        (text("scenarios/dive-transit-survey.toml").replace("earth = \"seed\"", "earth = \"wgs84\""), 20.0),
        (text("scenarios/lawnmower.toml"), 20.0),
        (text("scenarios/seed-straight.toml"), 100.0),
    ];
    for (t, hz) in cases {
        let mut sc = Scenario::from_str(&t, "case").unwrap().with_imu_rate(hz).unwrap();
        sc.epochs = sc.epochs.min((4000.0 / sc.dvl.interval) as usize);
        let truth = closed_loop::truth(&sc);
        let earth = sc.earth.model();
        let tr = &sc.trajectory;
        let mut r = Reference { earth: earth.as_ref(), profile: &sc.profile, dt: sc.dt, i: 0, lat: tr.latitude.si, lon: tr.longitude.si, h: -tr.depth.si };
        let (mut worst_th, mut worst_v) = (0.0f64, 0.0f64);
        for (j, s) in truth.imu.iter().enumerate() {
            let want = r.next_sample();
            // Relative to the increment's size (Earth rate alone is 7e-6 rad/s·dt).
            worst_th = worst_th.max((s.dtheta - want.dtheta).norm() / want.dtheta.norm().max(1e-300));
            worst_v = worst_v.max((s.dv - want.dv).norm() / want.dv.norm());
            if (j + 1) % truth.record_every == 0 {
                let rec = &truth.records[(j + 1) / truth.record_every];
                // Positions: the two integrate the same increments of position to rounding.
                assert!((rec.nav.lat - r.lat).abs() <= 1e-14 * r.lat.abs(), "{}: lat {} vs {} at sample {j}", sc.name, rec.nav.lat, r.lat);
                assert!((rec.nav.lon - r.lon).abs() <= 1e-14 * r.lon.abs(), "{}: lon at sample {j}", sc.name);
                assert!((rec.nav.h - r.h).abs() <= 1e-9, "{}: h {} vs {} at sample {j}", sc.name, rec.nav.h, r.h);
            }
        }
        assert!(truth.imu.len() >= 80_000, "{}: {} samples", sc.name, truth.imu.len());
        // A few ulps of the larger terms each increment sums (C_n^b ω, the gravity in f).
        assert!(worst_th < 1e-12 && worst_v < 1e-13, "{}: worst relative Δθ {worst_th:e}, Δv {worst_v:e}", sc.name);
    }
}

#[test]
fn streamed_nav_csv_is_the_librarys_table_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    // dvl-outage: no-bottom-lock and dropout rows (text statuses, NaN cells); 2 runs.
    let scenario = root().join("scenarios/dvl-outage.toml");
    let run = |extra: &[&str], out: &Path| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_auvnav"))
            .args(["simulate", scenario.to_str().unwrap(), "--runs", "2", "--seed", "4", "--out"])
            .arg(out)
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    // With --report the rows are streamed too (the page gets them thinned): both runs must
    // equal the library's, which keeps every row.
    let (streamed, kept) = (dir.path().join("streamed"), dir.path().join("report"));
    run(&[], &streamed);
    run(&["--report"], &kept);
    assert!(kept.join("report.html").exists());
    let opts = auvnav::report::api::SimulateOptions { runs: 2, seed: 4, ..Default::default() };
    let outcome = auvnav::report::api::simulate(&scenario, &opts).unwrap();
    let lib = dir.path().join("lib");
    outcome.write(&lib).unwrap();
    let nav = std::fs::read(lib.join("nav.csv")).unwrap();
    assert!(nav.iter().filter(|&&b| b == b'\n').count() > 100);
    for name in ["nav.csv", "statistics.csv", "summary.json", "track.svg", "position_error.svg"] {
        let a = std::fs::read(streamed.join(name)).unwrap();
        assert_eq!(a, std::fs::read(kept.join(name)).unwrap(), "{name}: streamed vs kept");
        if name.ends_with(".csv") || name.ends_with(".json") {
            assert_eq!(a, std::fs::read(lib.join(name)).unwrap(), "{name}: command vs library");
        }
    }
}

#[test]
fn streamed_rows_do_not_grow_the_memory_of_a_longer_mission() {
    let dir = tempfile::tempdir().unwrap();
    // Every 1 Hz DVL epoch is an output row (no `[output] interval`); a 10 Hz IMU keeps it quick.
    let text = |seconds: u32| {
        format!(
            "earth = \"wgs84\"\n[trajectory]\nlatitude = \"25 deg\"\nlongitude = \"120 deg\"\ndepth = \"50 m\"\nheading = \"0 deg\"\nspeed = \"1.5 m/s\"\n\
             [[trajectory.segment]]\ntype = \"turn\"\nangle = \"90 deg\"\nrate = \"3 deg/s\"\n\
             [[trajectory.segment]]\ntype = \"straight\"\nduration = \"{seconds} s\"\n\
             [imu]\ngrade = \"navigation-grade\"\nrate = \"10 Hz\"\n[dvl]\ninterval = \"1 s\"\noffset_sigma = \"0.003 m/s\"\noffset_correlation_time = \"5 min\"\n\
             drift_angle_sigma = \"0.05 deg\"\ndrift_angle_correlation_time = \"5 min\"\nscale_factor_sigma = \"0.002\"\nnoise_sigma = \"0.01 m/s\"\n\
             [initial]\nposition = \"1 m\"\nvelocity = \"0.05 m/s\"\nattitude = \"0.005 deg\"\n"
        )
    };
    // 4 h and 8 h: 14 400 more rows. Kept, they cost ≈ 1.05 kB each (NavRow, the table's
    // columns, the text statuses): 15 MB (the binary before the change: 24.9 → 40.1 MB).
    // Streamed, what is left per epoch is the statistics over runs, run 0's epoch errors,
    // its track, the monitor's counts and the noise check's innovations (≈ 0.3 kB: 4.5 MB
    // measured, session 11).
    let short = hostile_common::simulate_peak_rss_kb(&text(14_400), dir.path(), "four-hours");
    let long = hostile_common::simulate_peak_rss_kb(&text(28_800), dir.path(), "eight-hours");
    let growth_mb = (long - short) as f64 / 1024.0;
    assert!(short > 1000, "ru_maxrss {short} kB: not measured");
    assert!(growth_mb < 9.0, "peak RSS {short} kB at 4 h, {long} kB at 8 h: grew {growth_mb:.1} MB");
    let rows = std::fs::read_to_string(dir.path().join("eight-hours/nav.csv")).unwrap().lines().count();
    assert_eq!(rows, 28_840 + 1, "nav.csv rows (the turn adds 40 s) and its header");
    // With the report page: the page draws run 0's rows and epochs thinned to at most 5000
    // (track_csv::Thinned) and counts the rest (html::UpdateTally), and statistics.csv and
    // track.geojson are written a slice at a time, so the page adds nothing that grows
    // (2.9 MB measured with it, session 11; 9.8 MB before); it holds no more rows than that.
    let short = hostile_common::simulate_peak_rss_kb_with(&text(14_400), dir.path(), "four-hours-report", &["--report"]);
    let long = hostile_common::simulate_peak_rss_kb_with(&text(28_800), dir.path(), "eight-hours-report", &["--report"]);
    let growth_mb = (long - short) as f64 / 1024.0;
    assert!(growth_mb < 9.0, "with --report: peak RSS {short} kB at 4 h, {long} kB at 8 h: grew {growth_mb:.1} MB");
    let page = std::fs::read_to_string(dir.path().join("eight-hours-report/report.html")).unwrap();
    assert!(page.len() > 10_000, "report.html of {} bytes", page.len());
    let rows = std::fs::read_to_string(dir.path().join("eight-hours-report/nav.csv")).unwrap().lines().count();
    assert_eq!(rows, 28_840 + 1, "nav.csv with --report: every row");
}
