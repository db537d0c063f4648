//! In-motion DVL-aided alignment (crate::ins::oba): the exact-data closed form for several
//! headings up to 180° and beyond, and a Monte Carlo per IMU grade from a random heading in
//! [0°, 360°): the final heading error against the reported σ, and the convergence time.
//!
//! Re-measure the table of docs/calibration.md ("Alignment"):
//! `cargo test --release --test alignment_motion -- --nocapture monte_carlo`
use auvnav::aiding::dvl::{DvlModel, DvlSpec};
use auvnav::earth::{EarthModel, Wgs84};
use auvnav::ins::imu_model::{grade, ImuModel};
use auvnav::ins::oba::{AlignmentErrors, InMotionAligner, InMotionSolution};
use auvnav::sim::imu::ImuSim;
use auvnav::sim::sensors::{DvlSim, Ping};
use auvnav::sim::trajectory::{generate, Truth, TrajectorySpec};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DT: f64 = 0.01;

/// A run under way: 2 m/s, speeding up to 2.5 m/s, a 60° turn and a depth change, from
/// `heading` (deg), latitude `lat` (deg), for `seconds`.
fn truth(heading: f64, lat: f64, seconds: f64, manoeuvres: bool, every: usize) -> Truth {
    let segs = if manoeuvres {
        "[[segment]]\ntype = \"speed\"\nto = \"2.5 m/s\"\nduration = \"20 s\"\n\
         [[segment]]\ntype = \"turn\"\nangle = \"60 deg\"\nrate = \"3 deg/s\"\n\
         [[segment]]\ntype = \"depth\"\nto = \"60 m\"\nduration = \"40 s\"\n\
         [[segment]]\ntype = \"straight\"\nduration = \"600 s\"\n"
    } else {
        "[[segment]]\ntype = \"straight\"\nduration = \"900 s\"\n"
    };
    let text = format!("latitude = \"{lat} deg\"\nlongitude = \"10 deg\"\nheading = \"{heading} deg\"\nspeed = \"2 m/s\"\ndepth = \"50 m\"\n{segs}");
    let spec: TrajectorySpec = toml::from_str(&text).unwrap();
    let p = spec.profile(&Wgs84).unwrap();
    let n = (seconds / DT).round() as usize;
    generate(&Wgs84, &p, lat.to_radians(), 10f64.to_radians(), 50.0, DT, n, every)
}

fn perfect_errors() -> AlignmentErrors {
    AlignmentErrors::white(&ImuModel::PERFECT, 0.0)
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

#[test]
fn exact_readings_give_the_heading_back_from_any_start() {
    // Oracle: the trajectory generator's exact IMU increments and the true body-frame
    // velocity C_n^b v^n at every 0.1 s: the true attitude at the window's end, whatever the
    // heading (no initial guess enters the solution), with and without manoeuvres.
    for (heading, manoeuvres) in [(0.0, true), (45.0, true), (45.0, false), (179.0, true), (180.0, false), (270.0, true), (359.5, false)] {
        let tr = truth(heading, 30.0, 120.0, manoeuvres, 10);
        let r0 = &tr.records[0];
        let mut a = InMotionAligner::new(r0.nav.lat, r0.nav.lon, r0.nav.h, Vector3::zeros());
        for (j, s) in tr.imu.iter().enumerate() {
            a.imu((j + 1) as f64 * DT, DT, &s.dtheta, &s.dv);
            if (j + 1) % tr.record_every == 0 {
                let r = &tr.records[(j + 1) / tr.record_every];
                a.dvl(r.t, &(r.nav.c_bn.transpose() * r.nav.vel));
            }
        }
        let sol = a.solve(&Wgs84, &perfect_errors()).unwrap();
        let last = tr.records.last().unwrap();
        let err = wrap(sol.heading - last.heading);
        let att = auvnav::ins::oba::rotation_angle(&(sol.c_bn * last.nav.c_bn.transpose()));
        println!("exact, heading {heading}° (manoeuvres {manoeuvres}): heading error {err:.1e} rad, attitude {att:.1e} rad, velocity {:.1e} m/s", (sol.vel - last.nav.vel).norm());
        assert!(err.abs() < 1e-5 && att < 1e-5, "heading {heading}°: error {err:e} rad, attitude {att:e} rad");
        // 2.5 m/s × the attitude error.
        assert!((sol.vel - last.nav.vel).norm() < 1e-5, "heading {heading}°: {} vs {}", sol.vel, last.nav.vel);
        // The window's track (dead-reckoned from the DVL with the found attitude).
        let rm = Wgs84.meridian_radius(last.nav.lat);
        let rn = Wgs84.transverse_radius(last.nav.lat) * last.nav.lat.cos();
        let (dn, de, dh) = ((sol.lat - last.nav.lat) * rm, (sol.lon - last.nav.lon) * rn, sol.h - last.nav.h);
        println!("  track error north {dn:.1e} m, east {de:.1e} m, up {dh:.1e} m");
        // ≈ 5 mm over the ≈ 270 m of the window (2e-5 of the distance; 2.5e-4 m would follow
        // from the attitude error, the rest is not identified): far inside the filter's P₀.
        assert!(dn.abs() < 1e-2 && de.abs() < 1e-2 && dh.abs() < 1e-3, "heading {heading}°: {dn} {de} {dh} m");
        assert!(sol.residual_rms < 1e-6, "{}", sol.residual_rms);
    }
}

#[test]
fn the_dvl_lever_arm_and_pings_between_imu_samples_are_handled() {
    // Oracle as above, the DVL 0.8 m ahead and 0.3 m below the IMU (it sees v + ω × l), its
    // pings at 0.37 s after each whole second (between IMU samples; the true velocity there
    // from the truth records every sample).
    let tr = truth(200.0, -40.0, 100.0, true, 1);
    let lever = Vector3::new(0.0, 0.8, -0.3);
    let r0 = &tr.records[0];
    let mut a = InMotionAligner::new(r0.nav.lat, r0.nav.lon, r0.nav.h, lever);
    let ping_at = |k: usize| -> (f64, Vector3<f64>) {
        let t = k as f64 + 0.37;
        let j = (t / DT).floor() as usize;
        let s = t / DT - j as f64;
        let (ra, rb) = (&tr.records[j], &tr.records[j + 1]);
        let v = |r: &auvnav::sim::trajectory::TruthRecord| r.nav.c_bn.transpose() * r.nav.vel + r.w_ib_b.cross(&lever);
        (t, v(ra) * (1.0 - s) + v(rb) * s)
    };
    let mut next = 0usize;
    for (j, s) in tr.imu.iter().enumerate() {
        let t = (j + 1) as f64 * DT;
        a.imu(t, DT, &s.dtheta, &s.dv);
        while ping_at(next).0 <= t && ping_at(next).0 < 99.0 {
            let (tp, v) = ping_at(next);
            a.dvl(tp, &v);
            next += 1;
        }
    }
    let sol = a.solve(&Wgs84, &perfect_errors()).unwrap();
    let last = tr.records.last().unwrap();
    // Linear interpolation of the velocity within 10 ms and of ω for the lever arm: 1e-5.
    assert!(wrap(sol.heading - last.heading).abs() < 1e-5, "{:e}", wrap(sol.heading - last.heading));
}

/// An exact run (the generator's increments and velocities) with imposed IMU errors — gyro
/// bias `bg` (rad/s), accelerometer bias `ba` (m/s²), scale factors `sg`, `sa` per axis — and
/// the DVL's velocity changed by `dvl(v)`: the heading error at 120 s and the solution's σ
/// with `errors`.
fn imposed(manoeuvres: bool, bg: Vector3<f64>, ba: Vector3<f64>, sg: Vector3<f64>, sa: Vector3<f64>, dvl: &dyn Fn(&Vector3<f64>) -> Vector3<f64>, errors: &AlignmentErrors) -> (f64, f64) {
    let tr = truth(40.0, 30.0, 120.0, manoeuvres, 100);
    let r0 = &tr.records[0];
    let mut a = InMotionAligner::new(r0.nav.lat, r0.nav.lon, r0.nav.h, Vector3::zeros());
    for (j, s) in tr.imu.iter().enumerate() {
        let dth = (s.dtheta + bg * DT).component_mul(&(Vector3::repeat(1.0) + sg));
        let dv = (s.dv + ba * DT).component_mul(&(Vector3::repeat(1.0) + sa));
        a.imu((j + 1) as f64 * DT, DT, &dth, &dv);
        if (j + 1) % tr.record_every == 0 {
            let r = &tr.records[(j + 1) / tr.record_every];
            let v = r.nav.c_bn.transpose() * r.nav.vel;
            a.dvl(r.t, &(v + dvl(&v)));
        }
    }
    let sol = a.solve(&Wgs84, errors).unwrap();
    (wrap(sol.heading - tr.records.last().unwrap().heading), sol.sigma_heading)
}

#[test]
fn body_fixed_errors_move_the_heading_as_the_sigma_says() {
    // Oracle: the fit itself on exact data with one error imposed at a time (no linearisation,
    // no shadow integrator): for each error source declared alone with σ, imposing +σ on each
    // of its axes in turn gives heading errors e_i (less the exact run's own model error), and
    // Σ e_i² must equal the σ² the solution reports (the axes are independent there), to 2 %
    // (the linearisation) and 2e-5 rad = 0.001° (what the σ leaves out: the SVD's rounding in
    // the heading, ≈ 1e-6 rad, and a DVL error's path through β's transport rate, δv/(R Ω cos L)
    // ≈ 2.5e-3 rad per m/s: 1.1e-5 rad for the 0.2° misalignment at 2 m/s on the straight run).
    // With manoeuvres (a 60° turn in the window) and on a straight run.
    let zero = Vector3::zeros();
    let none = |_: &Vector3<f64>| Vector3::zeros();
    for manoeuvres in [true, false] {
        let (e0, _) = imposed(manoeuvres, zero, zero, zero, zero, &none, &perfect_errors());
        let perfect = ImuModel::PERFECT;
        let with = |f: &dyn Fn(&mut ImuModel)| {
            let mut m = perfect;
            f(&mut m);
            AlignmentErrors::white(&m, 0.0)
        };
        let (gb, ab, gs, as_) = (0.01f64.to_radians() / 3600.0, 1e-4, 1e-4, 1e-4);
        let axes = [Vector3::x(), Vector3::y(), Vector3::z()];
        let cases: Vec<(&str, AlignmentErrors, Vec<(Vector3<f64>, Vector3<f64>, Vector3<f64>, Vector3<f64>)>)> = vec![
            ("gyro bias 0.01 deg/h", with(&|m| m.gyro.bias = gb), axes.iter().map(|a| (a * gb, zero, zero, zero)).collect()),
            ("accel bias 10 ug", with(&|m| m.accel.bias = ab), axes.iter().map(|a| (zero, a * ab, zero, zero)).collect()),
            ("gyro scale 100 ppm", with(&|m| m.gyro.scale_factor = gs), axes.iter().map(|a| (zero, zero, a * gs, zero)).collect()),
            ("accel scale 100 ppm", with(&|m| m.accel.scale_factor = as_), axes.iter().map(|a| (zero, zero, zero, a * as_)).collect()),
        ];
        for (name, errors, imposed_axes) in cases {
            let e2: f64 = imposed_axes.iter().map(|(bg, ba, sg, sa)| (imposed(manoeuvres, *bg, *ba, *sg, *sa, &none, &errors).0 - e0).powi(2)).sum();
            let (_, sigma) = imposed(manoeuvres, zero, zero, zero, zero, &none, &errors);
            println!("manoeuvres {manoeuvres}, {name}: imposed √Σe² {:.5}°, σ {:.5}°", e2.sqrt().to_degrees(), sigma.to_degrees());
            assert!((e2.sqrt() - sigma).abs() <= 0.02 * sigma + 2e-5, "{name}: {} vs σ {}", e2.sqrt(), sigma);
        }
        // The DVL's errors, each alone (constant: the correlation times infinite).
        let (s, o, d, mis) = (0.002, 0.003, 0.1f64.to_radians(), 0.2f64.to_radians());
        let base = AlignmentErrors::white(&perfect, 0.0);
        let horiz = |v: &Vector3<f64>| Vector3::new(v.x, v.y, 0.0) / v.x.hypot(v.y);
        let dvl_cases: Vec<(&str, AlignmentErrors, Vec<Box<dyn Fn(&Vector3<f64>) -> Vector3<f64>>>)> = vec![
            ("DVL scale 0.2 %", base.with_dvl(s, 0.0, f64::INFINITY, 0.0, f64::INFINITY), vec![Box::new(move |v| s * v)]),
            ("DVL offset 3 mm/s", base.with_dvl(0.0, o, f64::INFINITY, 0.0, f64::INFINITY), vec![Box::new(move |v| o * horiz(v))]),
            ("DVL drift angle 0.1 deg", base.with_dvl(0.0, 0.0, f64::INFINITY, d, f64::INFINITY), vec![Box::new(move |v| d * Vector3::new(v.y, -v.x, 0.0))]),
            ("DVL misalignment 0.2 deg", base.with_misalignment(mis), axes.iter().map(|a| { let a = *a; Box::new(move |v: &Vector3<f64>| mis * a.cross(v)) as Box<dyn Fn(&Vector3<f64>) -> Vector3<f64>> }).collect()),
        ];
        for (name, errors, fs) in dvl_cases {
            let e2: f64 = fs.iter().map(|f| (imposed(manoeuvres, zero, zero, zero, zero, f.as_ref(), &errors).0 - e0).powi(2)).sum();
            let (_, sigma) = imposed(manoeuvres, zero, zero, zero, zero, &none, &errors);
            println!("manoeuvres {manoeuvres}, {name}: imposed √Σe² {:.5}°, σ {:.5}°", e2.sqrt().to_degrees(), sigma.to_degrees());
            assert!((e2.sqrt() - sigma).abs() <= 0.02 * sigma + 2e-5, "{name}: {} vs σ {}", e2.sqrt(), sigma);
        }
    }
}

#[test]
fn dvl_white_noise_moves_the_heading_as_the_sigma_says() {
    // Oracle: a Monte Carlo of the DVL's white noise alone on one exact trajectory (200
    // draws): the RMS heading error against the RMS of the σ (5 % Monte Carlo precision; the
    // bound is 3 of it), straight and with a 60° turn in the window.
    use rand_distr::StandardNormal;
    let sig = 0.01;
    let errors = AlignmentErrors::white(&ImuModel::PERFECT, sig);
    for manoeuvres in [false, true] {
        let tr = truth(40.0, 30.0, 120.0, manoeuvres, 100);
        let r0 = &tr.records[0];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut e2, mut s2) = (0.0, 0.0);
        const DRAWS: usize = 200;
        for _ in 0..DRAWS {
            let mut a = InMotionAligner::new(r0.nav.lat, r0.nav.lon, r0.nav.h, Vector3::zeros());
            for (j, s) in tr.imu.iter().enumerate() {
                a.imu((j + 1) as f64 * DT, DT, &s.dtheta, &s.dv);
                if (j + 1) % tr.record_every == 0 {
                    let r = &tr.records[(j + 1) / tr.record_every];
                    let n = Vector3::from_fn(|_, _| sig * rng.sample::<f64, _>(StandardNormal));
                    a.dvl(r.t, &(r.nav.c_bn.transpose() * r.nav.vel + n));
                }
            }
            let sol = a.solve(&Wgs84, &errors).unwrap();
            e2 += wrap(sol.heading - tr.records.last().unwrap().heading).powi(2);
            s2 += sol.sigma_heading.powi(2);
        }
        let ratio = (e2 / s2).sqrt();
        println!("DVL white noise, manoeuvres {manoeuvres}: RMS error / RMS σ {ratio:.3} ({DRAWS} draws, σ {:.4}°)", (s2 / DRAWS as f64).sqrt().to_degrees());
        assert!((ratio - 1.0).abs() < 0.15, "manoeuvres {manoeuvres}: RMS error / RMS σ {ratio}");
    }
}

/// One noisy run of `grade` from a random heading; the solutions at the `checks` window
/// lengths (s).
fn noisy_run(imu: &ImuModel, dvl: &DvlModel, seed: u64, checks: &[f64], manoeuvres: bool) -> (f64, Vec<(InMotionSolution, f64)>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let heading: f64 = rng.gen_range(0.0..360.0);
    let seconds = checks.iter().copied().fold(0.0, f64::max);
    let every = (dvl.interval / DT).round() as usize;
    let tr = truth(heading, 30.0, seconds, manoeuvres, every);
    let mut sim = ImuSim::new(imu, DT, &mut rng);
    let mut dsim = DvlSim::new(dvl, &mut rng);
    let r0 = &tr.records[0];
    let mut a = InMotionAligner::new(r0.nav.lat, r0.nav.lon, r0.nav.h, Vector3::from(dvl.lever_arm));
    let errors = AlignmentErrors::white(imu, dvl.noise_sigma).with_dvl(dvl.scale_sigma, dvl.offset_sigma, dvl.offset_time, dvl.drift_sigma, dvl.drift_time);
    let mut out = Vec::new();
    let mut ci = 0;
    for (j, s) in tr.imu.iter().enumerate() {
        let m = sim.measure(s, &mut rng);
        let t = (j + 1) as f64 * DT;
        a.imu(t, DT, &m.dtheta, &m.dv);
        if (j + 1) % every == 0 {
            let r = &tr.records[(j + 1) / every];
            if let Ping::Velocity { v, .. } = dsim.ping(dvl, &Wgs84, r, &mut rng) {
                a.dvl(r.t, &v);
            }
            if ci < checks.len() && t >= checks[ci] - 1e-9 {
                let sol = a.solve(&Wgs84, &errors).unwrap();
                out.push((sol, wrap(sol.heading - r.heading)));
                ci += 1;
            }
        }
    }
    (heading, out)
}

fn dvl_model() -> DvlModel {
    let text = "interval = \"1 s\"\noffset_sigma = \"0.003 m/s\"\noffset_correlation_time = \"5 min\"\ndrift_angle_sigma = \"0.05 deg\"\n\
                drift_angle_correlation_time = \"5 min\"\nscale_factor_sigma = \"0.002\"\nnoise_sigma = \"0.01 m/s\"\nlever_arm = [\"0 m\", \"0.8 m\", \"-0.3 m\"]\n";
    toml::from_str::<DvlSpec>(text).unwrap().model().unwrap()
}

#[test]
fn monte_carlo_heading_error_against_its_sigma_per_grade() {
    // Oracle: the true heading of the simulation. Per grade, 32 runs from a random heading in
    // [0°, 360°), the IMU's errors drawn from the declared model; at each window length the
    // heading error against the σ the alignment reports: ≈ 95 % within 2σ (≥ 28 of 32; a
    // σ too small fails this), and the RMS of error/σ not below 0.35 (a σ far too large fails
    // that). Convergence time: the shortest window from which every later window's error is
    // within 2σ of its own σ and that σ is below 10° (the navigator's limit) — and below 1°.
    let dvl = dvl_model();
    let checks = [30.0, 60.0, 120.0, 300.0];
    println!("grade | window s | RMS heading error deg | mean σ deg | within 2σ | RMS err/σ | median convergence s (σ < 10°) | (σ < 1°)");
    for (name, runs) in [("navigation-grade", 32u64), ("tactical-mems", 32), ("industrial-mems", 32)] {
        let imu = grade(name).unwrap();
        let results: Vec<_> = (0..runs).map(|k| noisy_run(&imu, &dvl, 1000 + k, &checks, false)).collect();
        let converged = |limit_deg: f64| -> f64 {
        let mut conv: Vec<f64> = results
            .iter()
            .map(|(_, sols)| {
                let ok = |(s, e): &(InMotionSolution, f64)| e.abs() <= 2.0 * s.sigma_heading && s.sigma_heading < limit_deg.to_radians();
                let mut first = f64::INFINITY;
                for (i, c) in checks.iter().enumerate().rev() {
                    if ok(&sols[i]) {
                        first = *c;
                    } else {
                        break;
                    }
                }
                first
            })
            .collect();
        conv.sort_by(|a, b| a.total_cmp(b));
        conv[conv.len() / 2]
        };
        let (median, median1) = (converged(10.0), converged(1.0));
        for (i, w) in checks.iter().enumerate() {
            let errs: Vec<(f64, f64)> = results.iter().map(|(_, s)| (s[i].1, s[i].0.sigma_heading)).collect();
            let within = errs.iter().filter(|(e, s)| e.abs() <= 2.0 * s).count();
            let rms = (errs.iter().map(|(e, _)| e * e).sum::<f64>() / runs as f64).sqrt();
            let sig = errs.iter().map(|(_, s)| s).sum::<f64>() / runs as f64;
            let z = (errs.iter().map(|(e, s)| (e / s).powi(2)).sum::<f64>() / runs as f64).sqrt();
            let show = |m: f64| if m.is_finite() { format!("{m:.0}") } else { "none".into() };
            let m = format!("{} | {}", show(median), show(median1));
            println!("{name} | {w:.0} | {:.3} | {:.3} | {within}/{runs} | {z:.2} | {m}", rms.to_degrees(), sig.to_degrees());
            // A σ beyond 60° means "no heading": its coverage is not asked (the error wraps).
            if sig < 60f64.to_radians() {
                assert!(within >= 28, "{name} {w} s: {within}/{runs} within 2σ");
                assert!(z > 0.35, "{name} {w} s: RMS error/σ {z}: the σ is far too large");
            }
        }
        if name == "navigation-grade" {
            assert!(median <= 60.0 && median1 <= 120.0, "{name}: median convergence {median} s, {median1} s");
        }
    }
    // With manoeuvres in the window (a speed change, a 60° turn from 20 s, a depth change): the
    // turn swings the body-fixed errors round (accelerometer bias, the DVL's scale factor,
    // offset and drift angle), and the σ propagates them through the fit; the same checks.
    let imu = grade("navigation-grade").unwrap();
    let checks = [60.0, 120.0, 300.0];
    let results: Vec<_> = (0..32u64).map(|k| noisy_run(&imu, &dvl, 2000 + k, &checks, true)).collect();
    for (i, w) in checks.iter().enumerate() {
        let errs: Vec<(f64, f64)> = results.iter().map(|(_, s)| (s[i].1, s[i].0.sigma_heading)).collect();
        let within = errs.iter().filter(|(e, s)| e.abs() <= 2.0 * s).count();
        let z2 = errs.iter().map(|(e, s)| (e / s).powi(2)).sum::<f64>() / 32.0;
        let rms = (errs.iter().map(|(e, _)| e * e).sum::<f64>() / 32.0).sqrt();
        let sig = errs.iter().map(|(_, s)| s).sum::<f64>() / 32.0;
        println!("navigation-grade, manoeuvres | {w:.0} | {:.3} | {:.3} | {within}/32 | {:.2} |", rms.to_degrees(), sig.to_degrees(), z2.sqrt());
        assert!(within >= 28, "manoeuvres {w} s: {within}/32 within 2σ");
        let (lo, hi) = (auvnav::filters::chi2_quantile(0.005, 32) / 32.0, auvnav::filters::chi2_quantile(0.995, 32) / 32.0);
        assert!((lo..=hi).contains(&z2), "manoeuvres {w} s: mean (error/σ)² {z2} outside {lo} … {hi}");
    }
}

/// The navigator started in motion on a noisy run of `imu` from heading `heading` (deg), the
/// window `window` s: the result of the start and, when it started, (solution, heading at the
/// hand-over, P₀ heading σ, true heading then).
fn navigator_start(imu: ImuModel, heading: f64, window: f64) -> Result<(InMotionSolution, f64, f64), auvnav::nav::NavError> {
    use auvnav::nav::{DvlEvent, ImuEvent, Initial, NavConfig, Navigator, Start};
    let dvl = dvl_model();
    let every = (dvl.interval / DT).round() as usize;
    let tr = truth(heading, 30.0, window + 20.0, true, every);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut sim = ImuSim::new(&imu, DT, &mut rng);
    let mut dsim = DvlSim::new(&dvl, &mut rng);
    let initial = Initial { position: 1.0, velocity: 0.05, tilt: 1e-3, heading: 1e-2 };
    let mut cfg = NavConfig::new(auvnav::nav::EarthChoice::Wgs84, imu, dvl.clone(), auvnav::aiding::depth::DepthModel::DEFAULT, initial);
    cfg.max_lag = 0.0;
    cfg.max_imu_gap = 1.5 * DT;
    let r0 = &tr.records[0];
    let mut nav = Navigator::new(&cfg, Start::InMotion { lat: r0.nav.lat, lon: r0.nav.lon, depth: -r0.nav.h, window })?;
    let mut started = None;
    for (j, s) in tr.imu.iter().enumerate() {
        let m = sim.measure(s, &mut rng);
        let t = (j + 1) as f64 * DT;
        nav.imu(&ImuEvent { t, dt: DT, dtheta: m.dtheta, dv: m.dv })?;
        if started.is_none() && nav.is_aligned() {
            let a = *nav.in_motion_alignment().expect("an in-motion start reports its alignment");
            // The truth at the hand-over (the sample before this one).
            let r = &tr.records[j / every];
            assert!((r.t - a.t).abs() < 1e-9, "{} vs {}", r.t, a.t);
            started = Some((a, nav.heading_variance().unwrap().sqrt(), r.heading));
        }
        if (j + 1) % every == 0 {
            let r = &tr.records[(j + 1) / every];
            if let Ping::Velocity { v, .. } = dsim.ping(&dvl, &Wgs84, r, &mut rng) {
                nav.dvl(&DvlEvent { t: r.t, velocity: Some(v), covariance: None })?;
            }
        }
    }
    let (a, p0, truth_heading) = started.expect("the navigation started");
    assert!(nav.counts().dvl_alignment >= (window as u64) - 2, "{:?}", nav.counts());
    Ok((a, p0, wrap(a.heading - truth_heading)))
}

#[test]
fn the_navigator_starts_in_motion_with_the_alignment_and_its_sigma() {
    // Oracle: the simulation's true heading at the hand-over; P₀'s heading σ is the one the
    // alignment reported (not the configuration's 0.57°).
    let (a, p0, err) = navigator_start(grade("navigation-grade").unwrap(), 233.0, 120.0).unwrap();
    assert!((p0 - a.sigma_heading).abs() < 1e-12 * a.sigma_heading.max(1.0), "{p0} vs {}", a.sigma_heading);
    assert!(err.abs() < 3.0 * a.sigma_heading, "error {:.3}° vs σ {:.3}°", err.to_degrees(), a.sigma_heading.to_degrees());
    assert!(a.sigma_heading.to_degrees() < 1.0, "{}", a.sigma_heading.to_degrees());
    // A tactical MEMS gyro (3 °/h bias against Ω cos L ≈ 13 °/h) cannot find North: refused,
    // with the σ it would have and the key to give instead.
    let e = navigator_start(grade("tactical-mems").unwrap(), 233.0, 120.0).unwrap_err().to_string();
    assert!(e.contains("start.heading") && e.contains("1σ"), "{e}");
}

mod common;

#[test]
fn process_logs_aligns_in_motion_over_a_window_that_holds_motion() {
    // The example logs (navigation grade, 10 Hz IMU): at rest 120 s at heading 60°, then under
    // way. A 200 s window holds 80 s of motion, which the at-rest alignment refuses
    // (tests/alignment_start.rs); in motion it is used. Oracle: examples/logs/truth.csv.
    use common::{f, root, table};
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("start-in-motion");
    std::fs::create_dir_all(&dir).unwrap();
    let ex = root().join("examples/logs");
    let text = std::fs::read_to_string(ex.join("config.toml")).unwrap();
    let text = text
        .replace("\"dvl.csv\"", &format!("{:?}", ex.join("dvl.csv")))
        .replace("\"depth.csv\"", &format!("{:?}", ex.join("depth.csv")))
        .replace("\"imu.csv\"", &format!("{:?}", ex.join("imu.csv")));
    let run = |name: &str, start: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text.replace("alignment = \"110 s\"", start)).unwrap();
        let out = dir.join(name.replace(".toml", ""));
        let _ = std::fs::remove_dir_all(&out);
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_auvnav")).args(["process", "logs"]).arg(&p).arg("--out").arg(&out).output().unwrap();
        (o, out)
    };
    let (o, out) = run("in-motion.toml", "alignment = \"200 s\"\nalignment_mode = \"in-motion\"");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let a = &s["initial_attitude"];
    assert!(a["source"].as_str().unwrap().starts_with("in-motion"), "{a}");
    let m = &a["in_motion_alignment"];
    let truth = table(&ex.join("truth.csv"));
    let track = table(&out.join("track.csv"));
    let t0 = f(&track[0], "time_s");
    let tr = truth.iter().min_by(|x, y| (f(x, "time_s") - t0).abs().total_cmp(&(f(y, "time_s") - t0).abs())).unwrap();
    let err = (m["heading_deg"].as_f64().unwrap() - f(tr, "heading_deg") + 180.0).rem_euclid(360.0) - 180.0;
    let sigma = m["sigma_heading_deg"].as_f64().unwrap();
    println!("process logs, in motion over 200 s: heading error {err:.4}° (σ {sigma:.4}°) at {t0} s, {} pings", m["dvl_pings"]);
    assert!(err.abs() < 3.0 * sigma && sigma < 0.5, "{m} vs truth {:?}", tr);
    assert!(m["dvl_pings"].as_u64().unwrap() >= 180, "{m}");
    // Every DVL row accounted for: used or not, with a reason.
    let d = &s["logs"]["dvl"];
    let rejected: u64 = d["rejected"].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum();
    assert_eq!(d["records_read"].as_u64().unwrap(), d["records_used"].as_u64().unwrap() + rejected, "{d}");
    assert!(d["rejected"].get("during the alignment window").is_none(), "{d}");
    // A bad spelling, and a heading with it, are refused by key (exit 2).
    for (start, key) in [
        ("alignment = \"200 s\"\nalignment_mode = \"moving\"", "start.alignment_mode"),
        ("alignment = \"200 s\"\nalignment_mode = \"in-motion\"\nheading = \"60 deg\"", "start.heading"),
        ("alignment_mode = \"in-motion\"\nheading = \"60 deg\"\npitch = \"0 deg\"\nroll = \"0 deg\"", "start.alignment_mode"),
    ] {
        let (o, _) = run("bad.toml", start);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{start}: {e}");
        assert!(e.contains(key), "{start}: {e}");
    }
}
