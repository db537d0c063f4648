//! The time-offset block as the Navigator forms it (crate::aiding::dvl, "Clock offset";
//! docs/calibration.md, "The DVL–IMU clock offset"), engine level: scenarios/time-offset.toml's
//! navigator on the trajectory's exact IMU increments, started at the truth, with noise-free
//! whole-velocity pings of a DVL stamping δt = 0.3 s late (each ping stamped t reports the
//! truth head velocity of t − δt). At every ping the engine's rate ā, its H column and the
//! δt̂ its prediction carried (Navigator::time_offset_linearisation) are checked against an
//! independent oracle from the profile alone:
//! - ā against the closed form of the interval-mean head-velocity rate, (v_h(t) − v_h(t − T))/T
//!   with v_h = C_n^b v^n + ω_eb^b × l of the truth (T = 1 s), and H against (C_b^n ā)_{E,N};
//!   the same pings also show that the instantaneous rate (the central difference of v_h at t)
//!   would be told apart, so the check is not vacuous;
//! - the prediction's δt̂ ā term: the estimate converges to +δt (not −δt, the wrong sign), and
//!   once it has, the innovations at the accelerating pings are a small fraction of δt |ā|,
//!   the size of the term (which an omitted or sign-flipped term would leave or double).

mod common;

use auvnav::earth::Wgs84;
use auvnav::filters::FilterKind;
use auvnav::nav::navigator::{Aid, DvlEvent, ImuEvent, Navigator, Start};
use auvnav::sim::closed_loop::{nav_config, truth};
use auvnav::sim::scenario::Scenario;
use nalgebra::{Vector2, Vector3};
use std::path::PathBuf;

#[test]
fn the_engines_time_offset_column_is_the_interval_mean_rate_of_the_truth() {
    drive(0.3);
}

/// The same for a DVL stamping early (δt = −0.3 s): the engine holds each ping until the IMU
/// reaches t − δt̂ (crate::aiding::dvl, "Clock offset"); before that (the ping extrapolated by
/// δt̂ ā, with ā lagging T/2 behind t while the ping reports t + 0.3 s) the noise-free
/// estimate was 0.014 s off, and ā here off by 1.3e-3 m/s².
#[test]
fn a_dvl_stamping_early_is_estimated_without_bias() {
    drive(-0.3);
}

fn drive(dt_true: f64) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let sc = Scenario::from_file(&root.join("scenarios/time-offset.toml")).expect("scenario");
    let earth = Wgs84;
    let tr = truth(&sc);
    let cfg = nav_config(&sc, FilterKind::Joseph, false);
    let r0 = tr.records[0];
    assert!(r0.t.abs() < 1e-12);
    let mut nav = Navigator::new(&cfg, Start::Given { t: 0.0, nav: r0.nav }).expect("navigator");
    let p = &sc.profile;
    let (lat, h) = (r0.nav.lat, r0.nav.h);
    // The scenario's lever arm (dvl.lever_arm), vehicle axes.
    let l = Vector3::new(0.0, 1.2, -0.4);
    let head = |t: f64| common::head_velocity(p, &earth, lat, h, &l, t);
    let period = sc.dvl.interval;
    let dt = tr.dt;
    let per_ping = (period / dt).round() as usize;
    let (mut checked, mut told_apart, mut accelerating_late) = (0, 0, 0);
    let (mut worst_ratio, mut z2, mut term2): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let mut worst: f64 = 0.0;
    // The time the last ping was applied at (its record's t: the stamp, or for δt̂ < 0 the
    // stamp − δt̂ the engine held it to).
    let mut last_applied: Option<f64> = None;
    for (j, s) in tr.imu.iter().enumerate() {
        let ti = (j + 1) as f64 * dt;
        nav.imu(&ImuEvent { t: ti, dt, dtheta: s.dtheta, dv: s.dv }).expect("imu");
        if (j + 1) % per_ping == 0 && ti <= p.duration - 1e-9 {
            nav.dvl(&DvlEvent { t: ti, velocity: Some(head(ti - dt_true)), covariance: None }).expect("dvl");
        }
        let Some(rec) = nav.take_records().filter(|r| matches!(r.aid, Aid::Dvl)).last() else { continue };
        let t = rec.t;
        let (a_eng, h_eng, dt_hat) = nav.time_offset_linearisation().expect("time-offset linearisation");
        let Some(t0) = last_applied.replace(t) else {
            continue; // the first ping: the instantaneous rate (no interval yet)
        };
        let interval = t - t0;
        let c_bn = p.kinematics(t).c_bn;
        let a_mean = (head(t) - head(t0)) / interval;
        let h_mean = c_bn * a_mean;
        let eps = 1e-3;
        let a_inst = (head(t + eps) - head(t - eps)) / (2.0 * eps);
        let h_inst = c_bn * a_inst;
        // The INS (exact increments, started at the truth, noise-free pings) follows the truth
        // to mm/s and tens of µrad; its own error rate (g φ, the tilt the first pings' update
        // leaves while δt̂ is still 0) is below 1e-3 m/s²: ā to that and 1 %. The
        // instantaneous rate differs from the interval mean by up to 0.03 m/s² here.
        let tol = 1e-3 + 0.01 * a_mean.norm();
        let d = (a_eng - a_mean).norm();
        worst = worst.max(d);
        assert!(d <= tol, "t = {t}: engine ā {a_eng:?} vs interval mean {a_mean:?} (instantaneous {a_inst:?})");
        let dh = (h_eng - Vector2::new(h_mean.x, h_mean.y)).norm();
        assert!(dh <= tol, "t = {t}: engine H {h_eng:?} vs (C_b^n ā)_EN {h_mean:?}");
        checked += 1;
        if (Vector2::new(h_inst.x, h_inst.y) - Vector2::new(h_mean.x, h_mean.y)).norm() > 10.0 * tol {
            told_apart += 1;
        }
        // The prediction: after a few speed changes δt̂ ≈ δt and the ping's innovation is a
        // small part of the δt̂ ā the prediction carries.
        if t > 300.0 && a_mean.norm() > 0.05 {
            accelerating_late += 1;
            let z = Vector2::new(rec.innovation[0], rec.innovation[1]).norm();
            // The size of the effect the prediction accounts for, δt |ā| (for δt̂ > 0 the term
            // δt̂ ā itself; for δt̂ < 0 the ping's re-timing by −δt̂).
            let term = dt_true.abs() * a_mean.norm();
            assert!(dt_hat.abs() > 0.25, "t = {t}: δt̂ = {dt_hat}");
            worst_ratio = worst_ratio.max(z / term);
            z2 += z * z;
            term2 += term * term;
        }
    }
    let est = nav.calibration().unwrap().into_iter().find(|c| c.name == "time_offset").unwrap();
    eprintln!(
        "engine ā vs interval-mean truth at {checked} pings: worst {worst:.2e} m/s²; instantaneous told apart at {told_apart}; δt̂ = {:.5} s (σ {:.5}); at {accelerating_late} accelerating pings after 300 s |z| / δt̂|ā| at most {worst_ratio:.3}, RMS ratio {:.3}",
        est.value, est.sigma, (z2 / term2).sqrt()
    );
    assert!(checked > 500, "{checked}");
    assert!(told_apart >= 10, "only {told_apart} pings where the instantaneous rate differs from the interval mean");
    assert!((est.value - dt_true).abs() < 0.004, "δt̂ = {} (σ {}) against {dt_true}", est.value, est.sigma);
    // Without the term z would be ≈ δt |ā| (ratio ≈ 1), with its sign flipped ≈ 2; what is left
    // is the model's own ½δt(δt − T) ȧ (ā's lag of T/2) at the ramps' ends.
    assert!(accelerating_late >= 10, "{accelerating_late}");
    assert!(worst_ratio < 0.5 && (z2 / term2).sqrt() < 0.25, "|z| / δt̂|ā|: worst {worst_ratio}, RMS {}", (z2 / term2).sqrt());
}
