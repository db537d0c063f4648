//! The streaming engine `auvnav::nav::Navigator` against independent oracles: typed errors
//! leave the state untouched (a run with bad events interleaved ends bit-identical to a clean
//! one), measurements between IMU samples are applied at their own time, an irregular IMU clock
//! navigates as well as a regular one, a position fix with a lever arm gives the NIS computed
//! here from P, and a Monte Carlo of fixes is χ²-consistent.
//!
//! Truth: exact IMU increments of a known trajectory integrated here (3-point Gauss–Legendre
//! over each sample's own interval, from `Profile::kinematics` and the navigation equations),
//! so that any sample clock can be generated.

use auvnav::aiding::depth::DepthModel;
use auvnav::aiding::dvl::DvlModel;
use auvnav::earth::{EarthModel, Wgs84};
use auvnav::ins::error_model::idx;
use auvnav::ins::imu_model::{grade, ImuModel};
use auvnav::ins::{dcm_from_euler, earth_rate_n, rot_exp, skew, specific_force_n, transport_rate_n, ImuSample, NavState};
use auvnav::nav::{
    Aid, DepthEvent, DvlEvent, EarthChoice, FixEvent, ImuEvent, Initial, Jacobians, NavConfig, NavError, Navigator, Start,
    UpdateRecord, UpdateStatus,
};
use auvnav::sim::imu::ImuSim;
use auvnav::sim::sensors::{DvlSim, Ping};
use auvnav::sim::trajectory::{Profile, TrajectorySpec, TruthRecord};
use nalgebra::{Matrix2, SMatrix, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use statrs::distribution::{ChiSquared, ContinuousCDF};

const LAT0_DEG: f64 = 25.0;
const LON0_DEG: f64 = 120.0;
const DEPTH0: f64 = 100.0;

// ---------------------------------------------------------------- helpers

fn dvl_model(lever: [f64; 3]) -> DvlModel {
    DvlModel {
        interval: 1.0,
        offset_sigma: 0.003,
        offset_time: 300.0,
        drift_sigma: 0.05f64.to_radians(),
        drift_time: 300.0,
        scale_sigma: 0.002,
        noise_sigma: 0.01,
        lever_arm: lever,
        misalignment: [0.0; 3],
        max_altitude: None,
        seabed_depth: None,
        outages: vec![],
        dropout_probability: 0.0,
        outlier_probability: 0.0,
        outlier_sigma: 0.0,
    }
}

fn initial() -> Initial {
    Initial { position: 1.0, velocity: 0.05, tilt: 0.005f64.to_radians(), heading: 0.05f64.to_radians() }
}

fn nav_grade() -> ImuModel {
    grade("navigation-grade").expect("built-in grade")
}

fn config(imu: ImuModel, lever: [f64; 3], init: Initial) -> NavConfig {
    NavConfig::new(EarthChoice::Wgs84, imu, dvl_model(lever), DepthModel::DEFAULT, init)
}

fn profile(segments: &str, heading_deg: f64, speed: f64) -> Profile {
    let text = format!(
        "latitude = \"{LAT0_DEG} deg\"\nlongitude = \"{LON0_DEG} deg\"\ndepth = \"{DEPTH0} m\"\nheading = \"{heading_deg} deg\"\nspeed = \"{speed} m/s\"\n{segments}"
    );
    let spec: TrajectorySpec = toml::from_str(&text).expect("trajectory spec");
    spec.profile(&Wgs84).expect("profile")
}

/// ω_ib^b and f^b of the profile at time t and position (lat, h).
fn sensed(p: &Profile, t: f64, lat: f64, h: f64) -> (Vector3<f64>, Vector3<f64>, NavState) {
    let e = Wgs84;
    let k = p.kinematics(t);
    let s = NavState { lat, lon: 0.0, h, vel: k.vel, c_bn: k.c_bn };
    let c_nb = k.c_bn.transpose();
    let w_in = earth_rate_n(&e, lat) + transport_rate_n(&e, lat, h, &k.vel);
    (k.w_nb_b + c_nb * w_in, c_nb * specific_force_n(&e, &s, &k.vel_dot), s)
}

/// Exact increments of the profile over the intervals of `times` (times[0] = 0 is the start),
/// and the true state at every time.
struct Truth {
    times: Vec<f64>,
    imu: Vec<ImuEvent>,
    states: Vec<NavState>,
}

fn generate(p: &Profile, times: &[f64]) -> Truth {
    let e = Wgs84;
    let r = 0.6f64.sqrt();
    let nodes = [0.5 * (1.0 - r), 0.5, 0.5 * (1.0 + r)];
    let weights = [5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0];
    let (mut lat, mut lon, mut h) = (LAT0_DEG.to_radians(), LON0_DEG.to_radians(), -DEPTH0);
    let state = |t: f64, lat: f64, lon: f64, h: f64| {
        let k = p.kinematics(t);
        NavState { lat, lon, h, vel: k.vel, c_bn: k.c_bn }
    };
    let mut states = vec![state(times[0], lat, lon, h)];
    let mut imu = Vec::with_capacity(times.len());
    for w in times.windows(2) {
        let (t0, dt) = (w[0], w[1] - w[0]);
        let (mut dth, mut dv, mut dpos) = (Vector3::zeros(), Vector3::zeros(), Vector3::<f64>::zeros());
        for (x, wt) in nodes.iter().zip(weights) {
            let tau = x * dt;
            let k = p.kinematics(t0 + tau);
            let pr = |lat: f64, h: f64| {
                let rm = e.meridian_radius(lat) + h;
                let rn = e.transverse_radius(lat) + h;
                Vector3::new(k.vel.y / rm, k.vel.x / (rn * lat.cos()), k.vel.z)
            };
            let p0 = pr(lat, h);
            let (ln, hn) = (lat + p0.x * tau, h + p0.z * tau);
            let (w_ib, f_b, _) = sensed(p, t0 + tau, ln, hn);
            dth += wt * dt * w_ib;
            dv += wt * dt * f_b;
            dpos += wt * dt * pr(ln, hn);
        }
        imu.push(ImuEvent { t: w[1], dt, dtheta: dth, dv });
        lat += dpos.x;
        lon += dpos.y;
        h += dpos.z;
        states.push(state(w[1], lat, lon, h));
    }
    Truth { times: times.to_vec(), imu, states }
}

fn regular_times(dt: f64, duration: f64) -> Vec<f64> {
    let n = (duration / dt).round() as usize;
    (0..=n).map(|j| j as f64 * dt).collect()
}

/// True DVL reading (body frame, lever arm compensated the other way: the head's velocity).
fn true_dvl(p: &Profile, t: f64, lat: f64, h: f64, lever: &Vector3<f64>) -> Vector3<f64> {
    let (w_ib, _, s) = sensed(p, t, lat, h);
    let c_nb = s.c_bn.transpose();
    let w_eb = w_ib - c_nb * earth_rate_n(&Wgs84, lat);
    c_nb * s.vel + w_eb.cross(lever)
}

/// (north, east) position error of `est` against `truth`, m.
fn pos_err(est: &NavState, truth: &NavState) -> Vector2<f64> {
    let e = Wgs84;
    let rm = e.meridian_radius(truth.lat) + truth.h;
    let rn = (e.transverse_radius(truth.lat) + truth.h) * truth.lat.cos();
    Vector2::new((est.lat - truth.lat) * rm, (est.lon - truth.lon) * rn)
}

/// Position NEES of the navigator's solution against the truth.
fn nees(nav: &Navigator, truth: &NavState) -> f64 {
    let s = nav.solution().expect("started");
    let p = s.covariance.fixed_view::<2, 2>(0, 0).into_owned();
    let e = Vector2::new(s.nav.lat - truth.lat, s.nav.lon - truth.lon);
    (e.transpose() * p.try_inverse().expect("P_pos invertible") * e)[0]
}

fn normal3(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal))
}

/// A start perturbed by (north, east) m, ENU velocity and misalignment φ (C_b^p = exp(−[φ×]) C_b^n).
fn perturbed(truth: &NavState, dn: f64, de: f64, dvel: Vector3<f64>, phi: Vector3<f64>) -> NavState {
    let e = Wgs84;
    let rm = e.meridian_radius(truth.lat) + truth.h;
    let rn = (e.transverse_radius(truth.lat) + truth.h) * truth.lat.cos();
    NavState { lat: truth.lat + dn / rm, lon: truth.lon + de / rn, h: truth.h, vel: truth.vel + dvel, c_bn: rot_exp(&(-phi)) * truth.c_bn }
}

// ---------------------------------------------------------------- 1. errors and recovery

/// Everything observable of a navigator, to compare before and after a refused event.
#[derive(Debug, PartialEq)]
struct Snapshot {
    sol: auvnav::nav::Solution,
    counts: auvnav::nav::AidCounts,
    pending: usize,
    time: f64,
    last: Option<UpdateRecord>,
}

fn snapshot(nav: &Navigator) -> Snapshot {
    Snapshot { sol: nav.solution().expect("started"), counts: nav.counts(), pending: nav.pending(), time: nav.time(), last: nav.last_record().copied() }
}

struct Stationary {
    truth: NavState,
    rate: Vector3<f64>,
    force: Vector3<f64>,
}

fn stationary(heading_deg: f64, pitch_deg: f64, roll_deg: f64) -> Stationary {
    let e = Wgs84;
    let lat = LAT0_DEG.to_radians();
    let h = -DEPTH0;
    let c_bn = dcm_from_euler(heading_deg.to_radians(), pitch_deg.to_radians(), roll_deg.to_radians());
    let truth = NavState { lat, lon: LON0_DEG.to_radians(), h, vel: Vector3::zeros(), c_bn };
    let c_nb = c_bn.transpose();
    Stationary { truth, rate: c_nb * earth_rate_n(&e, lat), force: c_nb * Vector3::new(0.0, 0.0, e.gravity(lat, h)) }
}

/// Call `f`, which must be refused with an error `ok` accepts and leave `nav` unchanged.
fn refused(nav: &mut Navigator, f: &mut dyn FnMut(&mut Navigator) -> Result<(), NavError>, ok: &dyn Fn(&NavError) -> bool) {
    let before = snapshot(nav);
    let err = f(nav).expect_err("the event must be refused");
    assert!(ok(&err), "unexpected error {err:?}");
    assert!(!err.to_string().is_empty());
    assert_eq!(snapshot(nav), before, "state changed by the refused event ({err:?})");
}

/// A stationary run, 100 Hz IMU, 1 Hz depth and zero-velocity DVL; with `bad`, refused events
/// are interleaved at t = 20 s and each is checked to leave the navigator unchanged.
fn stationary_run(bad: bool) -> Navigator {
    let s = stationary(30.0, 1.0, -2.0);
    let dt = 0.01;
    let cfg = config(nav_grade(), [0.0, 1.2, -0.4], initial());
    let start = perturbed(&s.truth, 0.0, 0.0, Vector3::new(0.04, -0.03, 0.0), Vector3::zeros());
    let mut nav = Navigator::new(&cfg, Start::Given { t: 0.0, nav: start }).expect("navigator");
    let imu = |t: f64| ImuEvent::from_rates(t, dt, &s.rate, &s.force);
    let truth = s.truth;
    let fix_at = |t: f64, cov: Matrix2<f64>| FixEvent { t, lat: truth.lat, lon: truth.lon, covariance: cov, lever_arm: Vector3::zeros() };
    for j in 1..=12_000usize {
        let t = j as f64 * dt;
        nav.imu(&imu(t)).expect("valid IMU sample");
        if j % 100 == 0 {
            nav.depth(&DepthEvent { t, depth: DEPTH0, sigma: 0.01 }).expect("valid depth");
            nav.dvl(&DvlEvent { t, velocity: Some(Vector3::zeros()), covariance: None }).expect("valid DVL");
        }
        if bad && j == 2000 {
            let mut check = |f: &mut dyn FnMut(&mut Navigator) -> Result<(), NavError>, ok: &dyn Fn(&NavError) -> bool| refused(&mut nav, f, ok);
            check(&mut |n| n.imu(&imu(19.5)), &|e| matches!(e, NavError::TimeOrder { what: "IMU sample", .. }));
            check(&mut |n| n.imu(&imu(t)), &|e| matches!(e, NavError::TimeOrder { .. }));
            let mut nan = imu(t + dt);
            nan.dtheta.y = f64::NAN;
            check(&mut |n| n.imu(&nan), &|e| matches!(e, NavError::NonFinite { field: "dtheta", .. }));
            let mut inf = imu(t + dt);
            inf.dv.z = f64::INFINITY;
            check(&mut |n| n.imu(&inf), &|e| matches!(e, NavError::NonFinite { field: "dv", .. }));
            let mut zero_dt = imu(t + dt);
            zero_dt.dt = 0.0;
            check(&mut |n| n.imu(&zero_dt), &|e| matches!(e, NavError::NotPositive { field: "dt", .. }));
            check(&mut |n| n.imu(&imu(f64::NAN)), &|e| matches!(e, NavError::NonFinite { field: "t", .. }));
            check(&mut |n| n.imu(&imu(t + 600.0)), &|e| matches!(e, NavError::Gap { gap, .. } if (gap - 600.0).abs() < 1e-6));
            check(&mut |n| n.fix(&fix_at(t, -Matrix2::identity())), &|e| matches!(e, NavError::Covariance { what: "position fix", .. }));
            check(&mut |n| n.fix(&fix_at(t, Matrix2::new(1.0, 0.5, 0.0, 1.0))), &|e| matches!(e, NavError::Covariance { .. }));
            check(&mut |n| n.fix(&fix_at(t, Matrix2::new(1.0, 2.0, 2.0, 1.0))), &|e| matches!(e, NavError::Covariance { .. }));
            check(&mut |n| n.fix(&fix_at(t, Matrix2::zeros())), &|e| matches!(e, NavError::Covariance { .. }));
            let mut fix_nan = fix_at(t, Matrix2::identity());
            fix_nan.lat = f64::NAN;
            check(&mut |n| n.fix(&fix_nan), &|e| matches!(e, NavError::NonFinite { .. }));
            check(&mut |n| n.fix(&fix_at(t - 5.0, Matrix2::identity())), &|e| matches!(e, NavError::TimeOrder { .. }));
            let v_nan = DvlEvent { t, velocity: Some(Vector3::new(0.0, f64::NAN, 0.0)), covariance: None };
            check(&mut |n| n.dvl(&v_nan), &|e| matches!(e, NavError::NonFinite { what: "DVL ping", field: "velocity", .. }));
            let c_bad = DvlEvent { t, velocity: Some(Vector3::zeros()), covariance: Some(-nalgebra::Matrix3::identity()) };
            check(&mut |n| n.dvl(&c_bad), &|e| matches!(e, NavError::Covariance { what: "DVL ping", .. }));
            let t_nan = DvlEvent { t: f64::NAN, velocity: Some(Vector3::zeros()), covariance: None };
            check(&mut |n| n.dvl(&t_nan), &|e| matches!(e, NavError::NonFinite { field: "t", .. }));
            let old = DvlEvent { t: t - 1.0, velocity: Some(Vector3::zeros()), covariance: None };
            check(&mut |n| n.dvl(&old), &|e| matches!(e, NavError::TimeOrder { what: "DVL ping", .. }));
            check(&mut |n| n.depth(&DepthEvent { t, depth: f64::NAN, sigma: 0.01 }), &|e| matches!(e, NavError::NonFinite { .. }));
            check(&mut |n| n.depth(&DepthEvent { t, depth: DEPTH0, sigma: -1.0 }), &|e| matches!(e, NavError::Negative { .. }));
            check(&mut |n| n.tick(f64::INFINITY), &|e| matches!(e, NavError::NonFinite { .. }));
        }
    }
    nav
}

#[test]
fn refused_events_leave_the_state_bit_identical_and_the_run_recovers() {
    let clean = stationary_run(false);
    let bad = stationary_run(true);
    // Oracle 1: refused events have no effect at all — the run with them interleaved ends
    // bit-identical to the run without them.
    assert_eq!(snapshot(&bad), snapshot(&clean));
    // Oracle 2: the run is right. Exact stationary increments, zero-velocity DVL: the initial
    // 5 cm/s velocity error is removed by the first updates (R = (1 cm/s)², P₀ = (5 cm/s)²:
    // ≤ 1/26 of it remains), so position moves by well under 10 cm and the velocity ends at
    // zero to the DVL's resolution.
    let s = stationary(30.0, 1.0, -2.0);
    let sol = bad.solution().unwrap();
    let e = pos_err(&sol.nav, &s.truth);
    assert!(e.norm() < 0.1, "position error {e:?} m");
    assert!(sol.nav.vel.xy().norm() < 1e-3, "velocity {:?}", sol.nav.vel);
    let c = bad.counts();
    assert_eq!((c.imu_samples, c.dvl_updated + c.dvl_forced, c.depth_updated, c.fix_updated), (12_000, 120, 120, 0));
    assert_eq!(bad.pending(), 0);
}

#[test]
fn a_full_queue_refuses_without_change_and_drains_when_the_imu_arrives() {
    let s = stationary(0.0, 0.0, 0.0);
    let dt = 0.01;
    let cfg = config(nav_grade(), [0.0; 3], initial());
    let mut nav = Navigator::new(&cfg, Start::Given { t: 0.0, nav: s.truth }).unwrap();
    let imu = |t: f64| ImuEvent::from_rates(t, dt, &s.rate, &s.force);
    for j in 1..=500 {
        nav.imu(&imu(j as f64 * dt)).unwrap();
    }
    let t0 = 500.0 * dt;
    let ping = |i: usize| DvlEvent { t: t0 + 1e-5 * i as f64, velocity: Some(Vector3::zeros()), covariance: None };
    let mut n = 0;
    let err = loop {
        n += 1;
        match nav.dvl(&ping(n)) {
            Ok(()) => assert_eq!(nav.pending(), n),
            Err(e) => break e,
        }
        assert!(n < 10_000, "the queue is not bounded");
    };
    let cap = n - 1;
    assert!(matches!(err, NavError::QueueFull { .. }), "{err:?}");
    let before = snapshot(&nav);
    assert!(matches!(nav.dvl(&ping(n)), Err(NavError::QueueFull { .. })));
    assert_eq!(snapshot(&nav), before);
    // The IMU reaches them: all are applied, each at its own time.
    nav.imu(&imu(t0 + dt)).unwrap();
    assert_eq!(nav.pending(), 0);
    let recs: Vec<_> = nav.take_records().collect();
    assert_eq!(recs.len(), cap);
    for (i, r) in recs.iter().enumerate() {
        assert_eq!(r.status, UpdateStatus::Updated);
        assert!((r.t - ping(i + 1).t).abs() < 1e-12 && r.lag.abs() < 1e-9, "{r:?}");
    }
    // And the run goes on.
    nav.dvl(&DvlEvent { t: t0 + dt, velocity: Some(Vector3::zeros()), covariance: None }).unwrap();
    for j in 502..=1000 {
        nav.imu(&imu(j as f64 * dt)).unwrap();
    }
    assert!(pos_err(&nav.nav_state().unwrap(), &s.truth).norm() < 1e-3);
}

// ---------------------------------------------------------------- 2. measurements between samples

#[derive(Debug, Clone, Copy, PartialEq)]
enum Push {
    /// The ping is pushed before the IMU sample that reaches its time (it waits in the queue).
    Before,
    /// The ping is pushed right after the IMU sample whose interval holds its time.
    After,
}

struct StraightResult {
    err: f64,
    nees: f64,
    sigma: f64,
    records: Vec<UpdateRecord>,
}

/// A straight constant-velocity run with navigation-grade IMU noise (the same random numbers
/// for every call), DVL pings at k + offset·Δt with 1 cm/s noise, pushed as `push` says.
fn straight_run(truth: &Truth, p: &Profile, offset: f64, push: Push) -> StraightResult {
    let dt = 0.01;
    let lever = Vector3::new(0.0, 1.2, -0.4);
    let imu_model = nav_grade();
    let cfg = config(imu_model, lever.into(), initial());
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut rng_imu = ChaCha8Rng::seed_from_u64(12);
    let mut sim = ImuSim::new(&imu_model, dt, &mut rng_imu);
    let start = perturbed(&truth.states[0], 0.3, -0.2, Vector3::new(0.01, -0.01, 0.0), Vector3::new(0.0, 0.0, 0.05f64.to_radians()));
    let mut nav = Navigator::new(&cfg, Start::Given { t: 0.0, nav: start }).unwrap();
    let mut records = Vec::new();
    let n = truth.imu.len();
    let mut k = 1usize;
    let ping_t = |k: usize| k as f64 + offset * dt;
    let mut make_ping = |k: usize, j: usize| {
        let t = ping_t(k);
        let s = &truth.states[j];
        let v = true_dvl(p, t, s.lat, s.h, &lever) + 0.01 * normal3(&mut rng);
        DvlEvent { t, velocity: Some(v), covariance: None }
    };
    for (j, ev) in truth.imu.iter().enumerate() {
        let t_prev = truth.times[j];
        let next = ping_t(k);
        // Pings k = 1 … 299 in every variant, so that all end 1 s after their last ping.
        let due = k < 300 && next > t_prev + 1e-9 && next <= ev.t + 1e-9;
        if push == Push::Before && due {
            nav.dvl(&make_ping(k, j)).unwrap();
            assert_eq!(nav.pending(), 1, "a ping later than the last IMU sample waits");
        }
        let m = sim.measure(&ImuSample { dtheta: ev.dtheta, dv: ev.dv }, &mut rng_imu);
        nav.imu(&ImuEvent { dtheta: m.dtheta, dv: m.dv, ..*ev }).unwrap();
        if j % 100 == 99 {
            let d = -truth.states[j + 1].h;
            nav.depth(&DepthEvent { t: ev.t, depth: d, sigma: 0.01 }).unwrap();
        }
        if push == Push::After && due {
            nav.dvl(&make_ping(k, j)).unwrap();
        }
        if due {
            assert_eq!(nav.pending(), 0, "the IMU has reached the ping at {next}");
            k += 1;
        }
        records.extend(nav.take_records().filter(|r| r.aid == Aid::Dvl));
    }
    let sol = nav.solution().unwrap();
    StraightResult {
        err: pos_err(&sol.nav, &truth.states[n]).norm(),
        nees: nees(&nav, &truth.states[n]),
        sigma: sol.sigma_north.hypot(sol.sigma_east),
        records,
    }
}

#[test]
fn measurements_between_imu_samples_are_applied_at_their_own_time() {
    let p = profile("[[segment]]\ntype = \"straight\"\nduration = \"300 s\"\n", 40.0, 1.5);
    let truth = generate(&p, &regular_times(0.01, 300.0));
    let on = straight_run(&truth, &p, 0.0, Push::After);
    let mut runs = vec![("on-sample, queued", straight_run(&truth, &p, 0.0, Push::Before))];
    for off in [0.3, 0.7] {
        runs.push((if off == 0.3 { "0.3 queued" } else { "0.7 queued" }, straight_run(&truth, &p, off, Push::Before)));
        runs.push((if off == 0.3 { "0.3 in half sample" } else { "0.7 in half sample" }, straight_run(&truth, &p, off, Push::After)));
    }
    // 1.3 Δt: inside the second sample of a pair (the first one waits for it when the ping
    // arrives), queued.
    runs.push(("1.3 queued", straight_run(&truth, &p, 1.3, Push::Before)));
    assert_eq!(on.records.len(), 299);
    assert!(on.err > 0.05, "the reference run should carry a visible error ({} m)", on.err);
    for (name, r) in &runs {
        eprintln!("{name}: error {:.4} m (on samples {:.4}), NEES {:.3} ({:.3}), σ {:.4} m", r.err, on.err, r.nees, on.nees, r.sigma);
        assert_eq!(r.records.len(), 299, "{name}");
        for rec in &r.records {
            assert_eq!(rec.status, UpdateStatus::Updated, "{name}: {rec:?}");
            assert!(rec.lag.abs() <= 1e-9, "{name}: lag {} s", rec.lag);
            assert!((rec.t_state - rec.t).abs() <= 1e-9, "{name}: {rec:?}");
        }
        // The same random numbers, pings a fraction of an IMU interval apart on a
        // constant-velocity track: the same navigation to well within 10 % (measured: 0.3 %;
        // one ping more or less already changes the final error by 6 %).
        assert!((r.err - on.err).abs() <= 0.1 * on.err, "{name}: error {} m vs {} m on the samples", r.err, on.err);
        assert!((r.sigma / on.sigma - 1.0).abs() < 0.01, "{name}: σ {} vs {}", r.sigma, on.sigma);
        assert!(r.nees <= 1.1 * on.nees + 0.1, "{name}: NEES {} vs {}", r.nees, on.nees);
    }
    for rec in &on.records {
        assert!(rec.lag.abs() <= 1e-9);
    }
}

/// Two measurements of one time, both ahead of the IMU: both wait, and both are applied when
/// the IMU sample of that time arrives (not one sample later).
#[test]
fn simultaneous_queued_measurements_are_all_applied_when_the_imu_reaches_them() {
    let s = stationary(45.0, 0.0, 0.0);
    let dt = 0.01;
    let cfg = config(nav_grade(), [0.0; 3], initial());
    let mut nav = Navigator::new(&cfg, Start::Given { t: 0.0, nav: s.truth }).unwrap();
    let imu = |j: usize| ImuEvent::from_rates(j as f64 * dt, dt, &s.rate, &s.force);
    for j in 1..=100 {
        nav.imu(&imu(j)).unwrap();
    }
    // Sample 102 completes a pair (101 waits for it), 103 is the first of one.
    for (samples, t) in [(vec![101usize, 102], 1.02), (vec![103], 1.03)] {
        nav.depth(&DepthEvent { t, depth: DEPTH0, sigma: 0.01 }).unwrap();
        nav.dvl(&DvlEvent { t, velocity: Some(Vector3::zeros()), covariance: None }).unwrap();
        for &j in &samples[..samples.len() - 1] {
            nav.imu(&imu(j)).unwrap();
        }
        assert_eq!(nav.pending(), 2);
        nav.imu(&imu(*samples.last().unwrap())).unwrap();
        assert_eq!(nav.pending(), 0, "both measurements at {t} s are due once the IMU reached {t} s");
        let recs: Vec<_> = nav.take_records().collect();
        assert_eq!(recs.len(), 2);
        assert!(recs.iter().all(|r| (r.t - t).abs() < 1e-12 && r.lag.abs() < 1e-9), "{recs:?}");
        assert_eq!(recs[1].aid, Aid::Dvl);
        assert_eq!(recs[1].status, UpdateStatus::Updated);
    }
}

// ---------------------------------------------------------------- 3. irregular clock

struct ClockResult {
    max_err: f64,
    max_vel_err: f64,
    updates: usize,
    max_lag: f64,
    resampled: u64,
}

/// Exact IMU increments on `times`, exact DVL at every whole second (lever arm), depth at 1 Hz.
fn clock_run(p: &Profile, times: &[f64]) -> ClockResult {
    let truth = generate(p, times);
    let lever = Vector3::new(0.0, 1.2, -0.4);
    let cfg = config(nav_grade(), lever.into(), initial());
    let mut nav = Navigator::new(&cfg, Start::Given { t: 0.0, nav: truth.states[0] }).unwrap();
    let (mut k, mut updates, mut max_lag, mut max_err, mut max_vel_err) = (1usize, 0usize, 0f64, 0f64, 0f64);
    for (j, ev) in truth.imu.iter().enumerate() {
        let tk = k as f64;
        if tk > truth.times[j] + 1e-9 && tk <= ev.t + 1e-9 {
            let s = &truth.states[j];
            nav.depth(&DepthEvent { t: tk, depth: -s.h, sigma: 0.01 }).unwrap();
            let v = true_dvl(p, tk, s.lat, s.h, &lever);
            nav.dvl(&DvlEvent { t: tk, velocity: Some(v), covariance: None }).unwrap();
            k += 1;
        }
        nav.imu(ev).unwrap();
        for r in nav.take_records() {
            max_lag = max_lag.max(r.lag.abs());
            if r.aid == Aid::Dvl {
                assert_eq!(r.status, UpdateStatus::Updated, "{r:?}");
                updates += 1;
            }
        }
        // Compare at the mechanized time (a sample may wait for its pair).
        if (nav.time() - ev.t).abs() < 1e-9 {
            let est = nav.nav_state().unwrap();
            max_err = max_err.max(pos_err(&est, &truth.states[j + 1]).norm());
            max_vel_err = max_vel_err.max((est.vel - truth.states[j + 1].vel).xy().norm());
        }
    }
    ClockResult { max_err, max_vel_err, updates, max_lag, resampled: nav.counts().imu_resampled }
}

#[test]
fn an_irregular_imu_clock_navigates_as_well_as_a_regular_one() {
    // Straight, a coordinated 90° turn at 3°/s, speeding up from 1.5 to 2.5 m/s, straight: 140 s.
    let p = profile(
        "[[segment]]\ntype = \"straight\"\nduration = \"30 s\"\n[[segment]]\ntype = \"turn\"\nangle = \"90 deg\"\nrate = \"3 deg/s\"\n[[segment]]\ntype = \"speed\"\nto = \"2.5 m/s\"\nduration = \"20 s\"\n[[segment]]\ntype = \"straight\"\nduration = \"40 s\"\n",
        20.0,
        1.5,
    );
    let duration = p.duration;
    let regular = clock_run(&p, &regular_times(0.01, duration));
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut times = vec![0.0];
    while *times.last().unwrap() < duration {
        let t = times.last().unwrap() + rng.gen_range(0.005..0.015);
        times.push(t);
    }
    let irregular = clock_run(&p, &times);
    eprintln!("regular: {:.5} m {:.2e} m/s; irregular: {:.5} m {:.2e} m/s", regular.max_err, regular.max_vel_err, irregular.max_err, irregular.max_vel_err);
    let pings = (duration + 1e-9).floor() as usize;
    assert_eq!(regular.updates, pings);
    assert_eq!(irregular.updates, pings);
    assert_eq!((regular.resampled, irregular.resampled), (0, 0), "every sample carries its own interval");
    assert!(irregular.max_lag < 1e-9, "lag {} s", irregular.max_lag);
    // Exact sensors and start: both errors are the algorithms' alone. The sensors' noise of a
    // real run (DVL 1 cm/s per ping, navigation-grade gyros) makes errors of decimetres over
    // this track, so the irregular clock (unequal pairs, a sample split at every ping) is at
    // the regular level if its algorithmic error stays at millimetres: 3 mm and 0.1 mm/s.
    // (Applying each ping at the start of its sample instead of its own time — a lag of up to
    // 15 ms — gives 8 mm and 0.3 mm/s here.)
    assert!(regular.max_err < 1e-3 && regular.max_vel_err < 1e-5, "regular clock: {} m, {} m/s", regular.max_err, regular.max_vel_err);
    assert!(irregular.max_err < 3e-3, "irregular {} m vs regular {} m", irregular.max_err, regular.max_err);
    assert!(irregular.max_vel_err < 1e-4, "irregular {} m/s vs regular {} m/s", irregular.max_vel_err, regular.max_vel_err);
}

/// A jittery clock whose samples carry the nominal dt: the rates are held over the actual
/// interval, which for a stationary IMU is exact.
#[test]
fn jittered_sample_times_with_nominal_dt_hold_the_rates() {
    let s = stationary(120.0, -1.0, 2.0);
    let cfg = config(nav_grade(), [0.0; 3], initial());
    let mut nav = Navigator::new(&cfg, Start::Given { t: 0.0, nav: s.truth }).unwrap();
    let mut t = 0.0;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let n = 6000;
    for j in 0..n {
        t += rng.gen_range(0.008..0.012);
        // Increments of the nominal 10 ms, stamped at the jittered time.
        nav.imu(&ImuEvent::from_rates(t, 0.01, &s.rate, &s.force)).unwrap();
        if j % 100 == 99 {
            nav.depth(&DepthEvent { t, depth: DEPTH0, sigma: 0.01 }).unwrap();
        }
    }
    assert!(nav.counts().imu_resampled > (n as u64) * 9 / 10);
    let est = nav.nav_state().unwrap();
    // 60 s of a free INS: without the scaling, a 20 % rate error on g would be 2 m/s² of
    // vertical acceleration and a 20 % error of the Earth rate a horizontal drift.
    assert!(pos_err(&est, &s.truth).norm() < 1e-3, "{:?}", pos_err(&est, &s.truth));
    assert!(est.vel.norm() < 1e-4, "{:?}", est.vel);
}

// ---------------------------------------------------------------- 4. position fixes

/// The fix's innovation (m, north/east) and its Jacobian in metres, derived here:
/// the antenna is at p + C_b^n l; the computed C_b^p = (I − [φ×]) C_b^n puts it at
/// p̂ + C_b^n l − φ × (C_b^n l), so δp_ant = δp + (C l) × φ = δp + [C l×] φ.
fn fix_model(est: &NavState, fix_lat: f64, fix_lon: f64, lever: &Vector3<f64>) -> (Vector2<f64>, SMatrix<f64, 2, 13>) {
    let e = Wgs84;
    let rm = e.meridian_radius(est.lat) + est.h;
    let rn = (e.transverse_radius(est.lat) + est.h) * est.lat.cos();
    let off = est.c_bn * lever;
    let z = Vector2::new((est.lat - fix_lat) * rm + off.y, (est.lon - fix_lon) * rn + off.x);
    let k = skew(&off);
    let mut h = SMatrix::<f64, 2, 13>::zeros();
    h[(0, idx::LAT)] = rm;
    h[(1, idx::LON)] = rn;
    for j in 0..3 {
        h[(0, idx::PHI_E + j)] = k[(1, j)]; // north row of [C l ×]
        h[(1, idx::PHI_E + j)] = k[(0, j)]; // east row
    }
    (z, h)
}

fn antenna_fix(truth: &NavState, lever: &Vector3<f64>, noise_ne: Vector2<f64>) -> (f64, f64) {
    let e = Wgs84;
    let rm = e.meridian_radius(truth.lat) + truth.h;
    let rn = (e.transverse_radius(truth.lat) + truth.h) * truth.lat.cos();
    let off = truth.c_bn * lever;
    (truth.lat + (off.y + noise_ne.x) / rm, truth.lon + (off.x + noise_ne.y) / rn)
}

#[test]
fn a_fix_with_a_lever_arm_removes_a_100_m_error_with_the_predicted_nis() {
    let s = stationary(60.0, 2.0, -3.0);
    let dt = 0.01;
    let lever = Vector3::new(0.0, 2.0, 1.0);
    let mut cfg = config(nav_grade(), [0.0; 3], Initial { position: 100.0, ..initial() });
    // The plain EKF with the exact discretisation: the P the solution reports before the fix
    // is then the one the update uses (no OC change of Φ).
    cfg.filter.jacobians = Jacobians::Estimate;
    let start = perturbed(&s.truth, 60.0, -80.0, Vector3::zeros(), Vector3::new(1e-5, -1e-5, 5e-4));
    let mut nav = Navigator::new(&cfg, Start::Given { t: 0.0, nav: start }).unwrap();
    for j in 1..=1000 {
        nav.imu(&ImuEvent::from_rates(j as f64 * dt, dt, &s.rate, &s.force)).unwrap();
    }
    let t = 10.0;
    assert!((nav.time() - t).abs() < 1e-9);
    let before = nav.solution().unwrap();
    assert!((pos_err(&before.nav, &s.truth).norm() - 100.0).abs() < 0.5);
    let (lat_f, lon_f) = antenna_fix(&s.truth, &lever, Vector2::zeros());
    let (z, h) = fix_model(&before.nav, lat_f, lon_f, &lever);
    // The antenna offset is not negligible: ignoring it would misplace the fix by |C l| = √5 m.
    assert!((z.norm() - 100.0).abs() < 3.0);
    let p = SMatrix::<f64, 13, 13>::from_fn(|i, j| before.covariance[(i, j)]);
    let s_mat = h * p * h.transpose() + Matrix2::identity();
    let nis_oracle = (z.transpose() * s_mat.try_inverse().unwrap() * z)[0];
    nav.fix(&FixEvent { t, lat: lat_f, lon: lon_f, covariance: Matrix2::identity(), lever_arm: lever }).unwrap();
    let rec = nav.take_records().last().unwrap();
    assert_eq!((rec.aid, rec.status), (Aid::Fix, UpdateStatus::Updated));
    eprintln!("fix NIS {} oracle {nis_oracle}", rec.nis);
    assert!((rec.nis / nis_oracle - 1.0).abs() < 1e-6, "NIS {} vs {nis_oracle}", rec.nis);
    assert!((rec.innovation[0] - z.x).abs() < 1e-6 && (rec.innovation[1] - z.y).abs() < 1e-6, "{:?} vs {z:?}", rec.innovation);
    // An exact fix, σ 1 m against a 100 m prior: the error left is ≈ 100 m · 1/(1 + 100²).
    let after = nav.solution().unwrap();
    let e = pos_err(&after.nav, &s.truth);
    assert!(e.norm() < 0.05, "error after the fix {e:?} m");
    for sig in [after.sigma_north, after.sigma_east] {
        assert!(sig > 0.95 && sig < 1.0, "posterior σ {sig} m");
    }
}

/// A Monte Carlo of a matched model: navigation-grade gyros (Markov drift and white noise,
/// which the filter models exactly), white accelerometer noise, the DVL's modelled errors, and
/// a USBL fix (σ 2 m, lever arm (0, 2, 1) m) every 60 s; initial errors drawn from P₀. The
/// position NEES after each fix, averaged, lies within the χ²(2N)/N bounds of N runs.
#[test]
fn fixes_every_minute_are_nees_consistent() {
    let runs = 32;
    let dt = 0.02;
    let p = profile("[[segment]]\ntype = \"straight\"\nduration = \"600 s\"\n", 30.0, 1.5);
    let truth = generate(&p, &regular_times(dt, 600.0));
    let mut imu_model = nav_grade();
    imu_model.gyro.bias = 0.0;
    imu_model.gyro.scale_factor = 0.0;
    imu_model.accel.bias = 0.0;
    imu_model.accel.scale_factor = 0.0;
    let init = Initial { position: 5.0, ..initial() };
    let dvl = dvl_model([0.0, 1.2, -0.4]);
    let mut cfg = config(imu_model, dvl.lever_arm, init);
    cfg.p0_latitude = Some(truth.states[0].lat);
    let fix_lever = Vector3::new(0.0, 2.0, 1.0);
    let fix_sigma = 2.0;
    let (mut sum_nees, mut sum_nis, mut n_nees, mut n_nis) = (0.0, 0.0, 0usize, 0usize);
    let per_sample = (1.0 / dt).round() as usize;
    for run in 0..runs {
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + run);
        let mut rng_imu = ChaCha8Rng::seed_from_u64(2000 + run);
        let r0 = &truth.states[0];
        let phi = Vector3::new(init.tilt * rng.sample::<f64, _>(StandardNormal), init.tilt * rng.sample::<f64, _>(StandardNormal), init.heading * rng.sample::<f64, _>(StandardNormal));
        let dvel = Vector3::new(init.velocity * rng.sample::<f64, _>(StandardNormal), init.velocity * rng.sample::<f64, _>(StandardNormal), 0.0);
        let (dn, de) = (init.position * rng.sample::<f64, _>(StandardNormal), init.position * rng.sample::<f64, _>(StandardNormal));
        let start = perturbed(r0, dn, de, dvel, phi);
        let mut nav = Navigator::new(&cfg, Start::Given { t: 0.0, nav: start }).unwrap();
        let mut sim = ImuSim::new(&imu_model, dt, &mut rng_imu);
        let mut dvl_sim = DvlSim::new(&dvl, &mut rng);
        for (j, ev) in truth.imu.iter().enumerate() {
            let m = sim.measure(&ImuSample { dtheta: ev.dtheta, dv: ev.dv }, &mut rng_imu);
            nav.imu(&ImuEvent { dtheta: m.dtheta, dv: m.dv, ..*ev }).unwrap();
            if (j + 1) % per_sample != 0 {
                continue;
            }
            let st = truth.states[j + 1];
            let t = ev.t;
            nav.depth(&DepthEvent { t, depth: -st.h + 0.01 * rng.sample::<f64, _>(StandardNormal), sigma: 0.01 }).unwrap();
            let (w_ib, _, _) = sensed(&p, t, st.lat, st.h);
            let k = p.kinematics(t);
            let rec = TruthRecord { t, nav: st, heading: k.heading, pitch: k.pitch, roll: k.roll, w_ib_b: w_ib, distance: 0.0 };
            let Ping::Velocity { v, .. } = dvl_sim.ping(&dvl, &Wgs84, &rec, &mut rng) else { panic!("no dropouts configured") };
            nav.dvl(&DvlEvent { t, velocity: Some(v), covariance: None }).unwrap();
            let second = (j + 1) / per_sample;
            if second % 60 == 0 {
                let noise = fix_sigma * Vector2::new(rng.sample::<f64, _>(StandardNormal), rng.sample::<f64, _>(StandardNormal));
                let (lat, lon) = antenna_fix(&st, &fix_lever, noise);
                let cov = Matrix2::identity() * fix_sigma * fix_sigma;
                nav.fix(&FixEvent { t, lat, lon, covariance: cov, lever_arm: fix_lever }).unwrap();
                let r = nav.last_record().copied().unwrap();
                assert_eq!(r.aid, Aid::Fix);
                assert!(matches!(r.status, UpdateStatus::Updated), "{r:?}");
                sum_nis += r.nis;
                n_nis += 1;
                sum_nees += nees(&nav, &st);
                n_nees += 1;
            }
            let _ = nav.take_records().count();
        }
    }
    assert_eq!(n_nees, runs as usize * 10);
    // Each epoch's mean over N runs is χ²(2N)/N; the mean over epochs varies less than one
    // epoch's, so the single-epoch 99 % bounds are conservative.
    let chi = ChiSquared::new(2.0 * runs as f64).unwrap();
    let (lo, hi) = (chi.inverse_cdf(0.005) / runs as f64, chi.inverse_cdf(0.995) / runs as f64);
    let mean_nees = sum_nees / n_nees as f64;
    let mean_nis = sum_nis / n_nis as f64;
    eprintln!("mean NEES {mean_nees:.3}, mean NIS {mean_nis:.3}, bounds [{lo:.3}, {hi:.3}]");
    assert!(mean_nees > lo && mean_nees < hi, "mean position NEES {mean_nees:.3} outside [{lo:.3}, {hi:.3}]");
    assert!(mean_nis > lo && mean_nis < hi, "mean fix NIS {mean_nis:.3} outside [{lo:.3}, {hi:.3}]");
}

// ---------------------------------------------------------------- 5. crate-level properties

fn assert_send<T: Send>() {}

#[test]
fn navigator_is_send() {
    assert_send::<Navigator>();
    assert_send::<NavError>();
}
