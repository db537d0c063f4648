//! Navigate the example CSV logs through the library, not the CLI: read the three logs with
//! `auvnav::formats::logs`, feed their rows to an `auvnav::nav::Navigator` in time order, and
//! print the solution once a minute and the accounting at the end.
//!
//! ```sh
//! cargo run --release --example navigate [examples/logs]
//! ```

use auvnav::aiding::depth::DepthModel;
use auvnav::aiding::dvl::DvlModel;
use auvnav::earth::EarthChoice;
use auvnav::formats::logs::{read_depth, read_dvl, read_imu};
use auvnav::ins::imu_model::grade;
use auvnav::nav::{DepthEvent, DvlEvent, ImuEvent, Initial, NavConfig, Navigator, Start};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args().nth(1).map(PathBuf::from).unwrap_or_else(|| PathBuf::from("examples/logs"));
    let (imu, _) = read_imu(&dir.join("imu.csv"))?;
    let (dvl, _) = read_dvl(&dir.join("dvl.csv"))?;
    let (depth, _) = read_depth(&dir.join("depth.csv"))?;

    // The sensors as the filter should assume them (what examples/logs/config.toml says).
    let dvl_model = DvlModel {
        interval: 1.0,
        offset_sigma: 0.003,
        offset_time: 300.0,
        drift_sigma: 0.05f64.to_radians(),
        drift_time: 300.0,
        scale_sigma: 0.002,
        noise_sigma: 0.01,
        lever_arm: [0.0, 1.0, 0.0],
        // The simulation's truth-only errors: none on recorded data.
        misalignment: [0.0; 3],
        max_altitude: None,
        seabed_depth: None,
        outages: Vec::new(),
        dropout_probability: 0.0,
        outlier_probability: 0.0,
        outlier_sigma: 0.0,
    };
    let depth_model = DepthModel { noise_sigma: 0.02, ..DepthModel::DEFAULT };
    let initial = Initial { position: 1.0, velocity: 0.05, tilt: 0.01f64.to_radians(), heading: 0.2f64.to_radians() };
    let cfg = NavConfig::new(EarthChoice::Wgs84, grade("navigation-grade")?, dvl_model, depth_model, initial);
    // Stationary for the first 110 s: coarse alignment at the start position.
    let start = Start::Align { lat: 30f64.to_radians(), lon: 120f64.to_radians(), depth: 50.0, window: 110.0 };
    let mut nav = Navigator::new(&cfg, start)?;

    // Merge the three time-ordered logs: IMU first at equal times, then depth, then DVL.
    let (mut i, mut j, mut k) = (0, 0, 0);
    let mut t_prev = imu[0].t - 0.1;
    let mut next_print = 0.0;
    loop {
        let ti = imu.get(i).map_or(f64::INFINITY, |r| r.t);
        let tk = depth.get(k).map_or(f64::INFINITY, |r| r.t);
        let tj = dvl.get(j).map_or(f64::INFINITY, |r| r.t);
        if ti.is_infinite() && tj.is_infinite() && tk.is_infinite() {
            break;
        }
        if ti <= tj && ti <= tk {
            let r = &imu[i];
            nav.imu(&ImuEvent::from_rates(r.t, r.t - t_prev, &r.w, &r.f))?;
            t_prev = r.t;
            i += 1;
        } else if tk <= tj {
            let r = &depth[k];
            k += 1;
            if nav.is_aligned() && r.t <= imu.last().unwrap().t {
                nav.depth(&DepthEvent { t: r.t, depth: r.depth, sigma: 0.02 })?;
            }
        } else {
            let r = &dvl[j];
            j += 1;
            if nav.is_aligned() && r.t <= imu.last().unwrap().t {
                nav.dvl(&DvlEvent { t: r.t, velocity: r.v, covariance: None })?;
            }
        }
        // Records: one per aiding event (status, NIS, innovation, lag). Take them to keep the
        // navigator's buffer small.
        for _rec in nav.take_records() {}
        if let Some(sol) = nav.solution().filter(|s| s.t >= next_print) {
            println!(
                "t {:7.1} s  lat {:.7}°  lon {:.7}°  heading {:6.2}°  σ N/E {:.2}/{:.2} m",
                sol.t,
                sol.nav.lat.to_degrees(),
                sol.nav.lon.to_degrees(),
                sol.heading.to_degrees().rem_euclid(360.0),
                sol.sigma_north,
                sol.sigma_east
            );
            next_print = sol.t + 60.0;
        }
    }
    println!("{:#?}", nav.counts());
    Ok(())
}
