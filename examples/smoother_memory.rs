//! Peak memory of the RTS smoother's epoch store on a 24 h mission with 1 Hz aiding
//! (docs/smoother.md): a vehicle at rest at 30°N with a navigation-grade IMU at 100 Hz and a
//! DVL at 1 Hz (86 400 filter epochs, 16 error states), smoothing on with the default
//! in-memory budget (auvnav::nav::smoothing::DEFAULT_MEMORY_BYTES, 64 MiB). Prints the store's statistics and the process's peak resident set
//! (VmHWM, Linux) before and after the backward pass.
//!
//! Run: `cargo run --release --example smoother_memory [HOURS] [BUDGET_MIB]`.

use auvnav::aiding::{depth::DepthModel, dvl::DvlModel};
use auvnav::earth::{EarthChoice, EarthModel, Wgs84};
use auvnav::ins::{dcm_from_euler, earth_rate_n, imu_model::grade, NavState};
use auvnav::nav::{DvlEvent, ImuEvent, Initial, NavConfig, Navigator, SmoothingConfig, Start};
use nalgebra::Vector3;

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM")).and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok()))
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let hours: f64 = args.get(1).map_or(Ok(24.0), |s| s.parse())?;
    let budget_mib: usize = args.get(2).map_or(Ok(auvnav::nav::smoothing::DEFAULT_MEMORY_BYTES >> 20), |s| s.parse())?;
    let dvl = DvlModel {
        interval: 1.0, offset_sigma: 0.003, offset_time: 300.0, drift_sigma: 1e-3, drift_time: 300.0,
        scale_sigma: 0.002, noise_sigma: 0.01, lever_arm: [0.0; 3], misalignment: [0.0; 3],
        max_altitude: None, seabed_depth: None, outages: Vec::new(),
        dropout_probability: 0.0, outlier_probability: 0.0, outlier_sigma: 0.0,
    };
    let initial = Initial { position: 1.0, velocity: 0.05, tilt: 1e-4, heading: 1e-3 };
    let mut cfg = NavConfig::new(EarthChoice::Wgs84, grade("navigation-grade")?, dvl, DepthModel::DEFAULT, initial);
    cfg.filter.states = 16;
    let lat = 30f64.to_radians();
    let start = NavState { lat, lon: 0.0, h: -10.0, vel: Vector3::zeros(), c_bn: dcm_from_euler(0.0, 0.0, 0.0) };
    let mut nav = Navigator::new(&cfg, Start::Given { t: 0.0, nav: start })?;
    nav.enable_smoothing(SmoothingConfig { memory_bytes: budget_mib << 20 });
    let (f, w) = (Vector3::new(0.0, 0.0, Wgs84.gravity(lat, -10.0)), earth_rate_n(&Wgs84, lat));
    let dt = 0.01;
    let steps = (hours * 3600.0 / dt).round() as u64;
    let clock = std::time::Instant::now();
    for k in 1..=steps {
        let t = k as f64 * dt;
        nav.imu(&ImuEvent::from_rates(t, dt, &w, &f))?;
        if k % 100 == 0 {
            nav.dvl(&DvlEvent { t, velocity: Some(Vector3::zeros()), covariance: None })?;
            let _ = nav.take_records().count();
        }
    }
    let forward_s = clock.elapsed().as_secs_f64();
    let rss_forward = peak_rss_mib();
    let clock = std::time::Instant::now();
    let (sm, stats) = nav.smooth()?;
    let backward_s = clock.elapsed().as_secs_f64();
    println!("{hours} h, 100 Hz IMU, 1 Hz DVL, 16 states, in-memory budget {budget_mib} MiB");
    println!("store: {stats:?}");
    println!("records: {:.1} MB in all ({} spilled to the temporary file)", (stats.epochs * stats.record_bytes) as f64 / 1e6, stats.spilled);
    println!("smoothed epochs: {} ({:.1} MB)", sm.len(), (sm.len() * std::mem::size_of_val(&sm[0])) as f64 / 1e6);
    println!("forward pass {forward_s:.2} s ({:.2} µs per filter epoch incl. 100 IMU samples), backward pass {backward_s:.2} s ({:.2} µs per epoch)",
        forward_s / stats.epochs as f64 * 1e6, backward_s / stats.epochs as f64 * 1e6);
    println!("peak RSS: {rss_forward:.1} MiB after the forward pass, {:.1} MiB after smoothing", peak_rss_mib());
    Ok(())
}
