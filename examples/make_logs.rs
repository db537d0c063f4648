//! Make the example logs of docs/formats.md from a scenario's truth and sensor models:
//! `cargo run --release --example make_logs [SCENARIO [DIR [SEED]]]`
//! (default examples/logs/scenario.toml, examples/logs, seed 1). Writes imu.csv (FRD axes,
//! deg/s, m/s²: to exercise the conversions), dvl.csv (rfu, m/s, with Janus beam velocities),
//! depth.csv and truth.csv (1 Hz: time, latitude, longitude, depth, heading, pitch, roll).
use auvnav::sim::closed_loop::truth;
use auvnav::sim::sensors::{DepthSim, DvlSim, Ping};
use auvnav::sim::imu::ImuSim;
use auvnav::sim::scenario::Scenario;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::io::Write;
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let sc_path = PathBuf::from(args.get(1).map(String::as_str).unwrap_or("examples/logs/scenario.toml"));
    let dir = PathBuf::from(args.get(2).map(String::as_str).unwrap_or("examples/logs"));
    let seed: u64 = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(1);
    let sc = Scenario::from_file(&sc_path)?;
    let tr = truth(&sc);
    let earth = sc.earth.model();
    let rng = |s: u64| {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(s);
        r
    };
    let (mut ri, mut rd, mut rz) = (rng(1), rng(2), rng(3));
    let mut imu = ImuSim::new(&sc.imu, sc.dt, &mut ri);
    let mut dvl = DvlSim::new(&sc.dvl, &mut rd);
    let depth = DepthSim::new(&sc.depth, &mut rz);
    std::fs::create_dir_all(&dir)?;
    let mut f = std::io::BufWriter::new(std::fs::File::create(dir.join("imu.csv"))?);
    writeln!(f, "# auvnav IMU log, made by examples/make_logs.rs from {} (seed {seed})", sc_path.display())?;
    writeln!(f, "# frame = frd\n# angular_rate_unit = deg/s\n# specific_force_unit = m/s^2\ntime_s,wx,wy,wz,fx,fy,fz")?;
    let frd = |v: Vector3<f64>| [v.y, v.x, -v.z];
    for (k, s) in tr.imu.iter().enumerate() {
        let m = imu.measure(s, &mut ri);
        let w = frd(m.dtheta / sc.dt).map(f64::to_degrees);
        let a = frd(m.dv / sc.dt);
        writeln!(f, "{:.2},{:.9},{:.9},{:.9},{:.6},{:.6},{:.6}", (k + 1) as f64 * sc.dt, w[0], w[1], w[2], a[0], a[1], a[2])?;
    }
    // Janus beams at 30° from vertical, at 45°, 135°, 225°, 315° around it (rfu, pointing down).
    let beams: Vec<Vector3<f64>> = [45f64, 135.0, 225.0, 315.0]
        .iter()
        .map(|az| {
            let (s, c) = az.to_radians().sin_cos();
            let b = 30f64.to_radians();
            Vector3::new(b.sin() * s, b.sin() * c, -b.cos())
        })
        .collect();
    let mut d = std::io::BufWriter::new(std::fs::File::create(dir.join("dvl.csv"))?);
    writeln!(d, "# auvnav DVL log (bottom track of the transducer head, body frame), made by examples/make_logs.rs (seed {seed})")?;
    writeln!(d, "# frame = rfu\n# velocity_unit = m/s\ntime_s,vx,vy,vz,valid,beam1,beam2,beam3,beam4")?;
    let mut z = std::io::BufWriter::new(std::fs::File::create(dir.join("depth.csv"))?);
    writeln!(z, "# auvnav depth log, made by examples/make_logs.rs (seed {seed})\n# depth_unit = m\ntime_s,depth")?;
    let mut t = std::io::BufWriter::new(std::fs::File::create(dir.join("truth.csv"))?);
    writeln!(t, "time_s,lat_deg,lon_deg,depth_m,heading_deg,pitch_deg,roll_deg,distance_m")?;
    for k in 1..=sc.epochs {
        let rec = &tr.records[k * sc.epoch_samples / tr.record_every];
        match dvl.ping(&sc.dvl, earth.as_ref(), rec, &mut rd) {
            Ping::Velocity { v, .. } => {
                let b: Vec<String> = beams.iter().map(|u| format!("{:.4}", u.dot(&v))).collect();
                writeln!(d, "{:.2},{:.5},{:.5},{:.5},1,{}", rec.t, v.x, v.y, v.z, b.join(","))?;
            }
            _ => writeln!(d, "{:.2},,,,0,,,,", rec.t)?,
        }
        writeln!(z, "{:.2},{:.3}", rec.t, depth.measure(-rec.nav.h, &mut rz))?;
        writeln!(
            t,
            "{:.2},{:.9},{:.9},{:.3},{:.4},{:.4},{:.4},{:.3}",
            rec.t,
            rec.nav.lat.to_degrees(),
            rec.nav.lon.to_degrees(),
            -rec.nav.h,
            rec.heading.to_degrees(),
            rec.pitch.to_degrees(),
            rec.roll.to_degrees(),
            rec.distance
        )?;
    }
    eprintln!("wrote {}/{{imu,dvl,depth,truth}}.csv: {} IMU rows, {} DVL pings", dir.display(), tr.imu.len(), sc.epochs);
    Ok(())
}
