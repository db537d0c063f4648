//! The "σ_V > 0.1 m/s retie rule" of the DVL linearisation points (crate::nav::navigator,
//! module docs "DVL linearisation points"): a named layout's attitude columns are taken at the
//! INS velocity while P's horizontal velocity σ is at most 0.1 m/s, at the ping's own velocity
//! while it is larger (the first ping after an outage).
//! - the switch in isolation ([`attitude_linearisation_velocity`]), against the closed-form
//!   largest eigenvalue of the 2 × 2 block (an anisotropic, correlated block whose diagonal is
//!   below 0.1² while its major axis is above);
//! - the engine: a water-track navigator (scenarios/long-transit.toml's configuration, a
//!   named layout with the current block) on exact IMU increments, a first water ping while
//!   σ_V is the initial 0.05 m/s (taken at the INS velocity through the water), then an outage
//!   of ticks until σ_V has grown past 0.1 m/s, and a water ping 1.6 m/s off the INS velocity:
//!   taken at the ping's own velocity (Navigator::attitude_linearisation).

use auvnav::filters::FilterKind;
use auvnav::nav::navigator::{attitude_linearisation_velocity, DvlEvent, ImuEvent, Navigator, Start};
use auvnav::ins::NavState;
use auvnav::sim::scenario::Scenario;
use nalgebra::{Matrix2, Matrix3, Vector3};

fn largest_sigma(p: &Matrix2<f64>) -> f64 {
    p.symmetric_eigen().eigenvalues.max().sqrt()
}

#[test]
fn the_switch_takes_the_ping_velocity_exactly_when_the_largest_velocity_sigma_exceeds_a_decimetre_a_second() {
    let ins = Vector3::new(0.1, 2.0, 0.0);
    let ping = Vector3::new(0.4, 2.6, 0.01);
    let rot = |deg: f64| {
        let (s, c) = deg.to_radians().sin_cos();
        Matrix2::new(c, -s, s, c)
    };
    let mut cases = Vec::new();
    for (major, minor) in [(0.099, 0.099), (0.101, 0.099), (0.0999, 0.001), (0.1001, 0.001), (0.12, 0.01), (0.5, 0.4), (0.01, 0.01)] {
        for deg in [0.0, 30.0, 45.0, 90.0, 135.0] {
            let r = rot(deg);
            let p = r * Matrix2::new(major * major, 0.0, 0.0, minor * minor) * r.transpose();
            cases.push(p);
        }
    }
    let mut ping_taken = 0;
    for p in &cases {
        let want = if largest_sigma(p) > 0.1 { ping } else { ins };
        let got = attitude_linearisation_velocity(p, &ins, &ping);
        assert_eq!(got, want, "P {p:?}: largest σ {}", largest_sigma(p));
        ping_taken += usize::from(got == ping);
    }
    assert_eq!(ping_taken, 4 * 5, "the cases above 0.1 m/s");
    // The 0.12 × 0.01 block at 45°: each diagonal σ is 0.085 m/s, its major axis 0.12 m/s.
    let p45 = rot(45.0) * Matrix2::new(0.12f64.powi(2), 0.0, 0.0, 0.01f64.powi(2)) * rot(45.0).transpose();
    assert!(p45[(0, 0)].sqrt() < 0.1 && p45[(1, 1)].sqrt() < 0.1);
    assert_eq!(attitude_linearisation_velocity(&p45, &ins, &ping), ping);
}

/// Exact IMU increments of a vehicle at constant velocity `nav.vel` with attitude `nav.c_bn`
/// (the Earth and transport rates, the specific force the truth implies), one sample of `dt`.
fn sample(nav: &Navigator, state: &NavState, t: f64, dt: f64) -> ImuEvent {
    let earth = auvnav::earth::Wgs84;
    let w_in = auvnav::ins::earth_rate_n(&earth, state.lat) + auvnav::ins::transport_rate_n(&earth, state.lat, state.h, &state.vel);
    let f_n = nav.truth_force(state);
    ImuEvent::from_rates(t, dt, &(state.c_bn.transpose() * w_in), &(state.c_bn.transpose() * f_n))
}

#[test]
fn water_track_after_an_outage_takes_the_ping_velocity() {
    let sc = Scenario::from_file(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/long-transit.toml"))).unwrap();
    assert!(sc.water_track.is_some() && sc.filter.layout.current.is_some(), "a water-track scenario with the current block");
    let mut cfg = auvnav::sim::closed_loop::nav_config(&sc, FilterKind::Joseph, false);
    cfg.p0_latitude = Some(0.5);
    let start = NavState { lat: 0.5, lon: 2.0, h: -100.0, vel: Vector3::new(0.0, 2.0, 0.0), c_bn: Matrix3::identity() };
    let mut nav = Navigator::new(&cfg, Start::Given { t: 0.0, nav: start }).unwrap();
    let dt = sc.dt;
    let per_second = (1.0 / dt).round() as usize;
    let mut j = 0usize;
    let second = |nav: &mut Navigator, j: &mut usize| {
        for _ in 0..per_second {
            *j += 1;
            let s = nav.solution().unwrap().nav;
            let e = sample(nav, &NavState { vel: start.vel, c_bn: start.c_bn, ..s }, *j as f64 * dt, dt);
            nav.imu(&e).unwrap();
        }
        *j as f64 * dt
    };
    let sigma_v = |nav: &Navigator| {
        let s = nav.solution().unwrap();
        s.sigma_velocity[0].max(s.sigma_velocity[1])
    };
    // A first water ping, σ_V at its initial 0.05 m/s: at the INS velocity (through the water).
    let t = second(&mut nav, &mut j);
    let s0 = sigma_v(&nav);
    assert!(s0 < 0.1, "σ_V {s0}");
    let before = nav.solution().unwrap().nav;
    // The current estimate before the ping (the update moves it).
    let current = nav.current().unwrap().0;
    let v_ping = Vector3::new(0.0, 2.2, 0.0);
    nav.dvl_water(&DvlEvent { t, velocity: Some(v_ping), covariance: None }).unwrap();
    let att = nav.attitude_linearisation().expect("a named layout's ping");
    let ins_through_water = before.vel - Vector3::new(current.x, current.y, 0.0);
    println!("first ping: σ_V {s0:.3} m/s, attitude columns at {att:?}, INS through the water {ins_through_water:?}");
    assert!((att - ins_through_water).norm() < 1e-6, "{att:?} vs INS {ins_through_water:?}");
    // An outage: ticks until σ_V has grown past 0.1 m/s.
    let mut t_out = t;
    while sigma_v(&nav) <= 0.1 {
        t_out = second(&mut nav, &mut j);
        nav.tick(t_out).unwrap();
        assert!(t_out < 7200.0, "σ_V still {} after two hours", sigma_v(&nav));
    }
    let t = second(&mut nav, &mut j);
    let s_before = sigma_v(&nav);
    let before = nav.solution().unwrap().nav;
    let current = nav.current().unwrap().0;
    let v_ping = before.c_bn.transpose() * (before.vel + Vector3::new(0.5, 1.5, 0.0));
    nav.dvl_water(&DvlEvent { t, velocity: Some(v_ping), covariance: None }).unwrap();
    let att = nav.attitude_linearisation().unwrap();
    let ping_n = before.c_bn * v_ping;
    println!("after {:.0} s of outage: σ_V {s_before:.3} m/s, attitude columns at {att:?}, ping {ping_n:?}, INS {:?}", t_out - 1.0, before.vel);
    // The ping's own velocity (the head velocity with the DVL-error estimates applied: within
    // a few mm/s of the raw one), not the INS velocity 1.6 m/s away.
    assert!((att - ping_n).norm() < 0.02, "{att:?} vs the ping {ping_n:?}");
    assert!((att - (before.vel - Vector3::new(current.x, current.y, 0.0))).norm() > 1.0);
}
