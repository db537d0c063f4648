//! A bag as a source of events for the one engine, crate::nav::Navigator: each configured
//! topic's messages decoded, checked, timed and converted to the engine's body frame, merged in
//! time order, and every message accounted for (one [`Accounting`] per topic).
//!
//! Per topic, in record order, a message is rejected, with its reason, when it is of another
//! type than the configured one (an MCAP topic can carry channels of several types), does
//! not deserialise (truncated or malformed CDR), has a zero header stamp while the header time
//! is used, a non-finite or out-of-range value (the CSV logs' limits,
//! crate::formats::logs::MAX_RATE and friends), a time not after the topic's previous
//! accepted message ("time going backwards"), a fix without a fix (`status` −1) or without a
//! covariance and no `sigma`, or a DVL message without a covariance when `covariance =
//! "message"`. Then as for CSV logs (crate::formats::log_source): aids during the alignment
//! window or after the last IMU sample, and what the engine refuses or its gate rejects, are
//! moved from used to rejected with the reason.
//!
//! Time. A message's time is its header stamp or its record time (per topic), in ns since
//! the epoch; engine times are seconds since the *time origin*, the earliest accepted message's
//! time rounded down to a whole second (so that the engine's times keep the stamps' decimals).
//! An IMU message is the mean rate and specific force over the interval that ends at its time,
//! the interval being the time since the previous accepted IMU message (the first one: the
//! median interval), as for CSV logs without `imu.rate`.
//!
//! Merge. At equal times: the IMU sample, then depth, fixes, and the DVL, as for CSV logs.

use crate::formats::log_source::StartAttitude;
use super::config::{BagSetup, CovarianceSource, TimeSource, TopicSetup};
use super::messages::{decode, Message, MessageKind};
use super::storage::{read_bag, Bag};
use crate::error::{invalid, Error, Result};
use crate::formats::logs::{DEPTH_RANGE, MAX_FORCE, MAX_RATE, MAX_SPEED};
use crate::formats::{Accounting, At};
use crate::ins::{dcm_from_euler, NavState};
use crate::nav::{Aid, DepthEvent, DvlEvent, FixEvent, ImuEvent, NavError, Navigator, Start, UpdateRecord, UpdateStatus};
use nalgebra::{Matrix2, Matrix3, Vector3};
use std::collections::VecDeque;
use std::path::Path;

/// An event decoded from a message, in the engine's units and body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Item {
    Imu { w: Vector3<f64>, f: Vector3<f64> },
    Dvl { v: Option<Vector3<f64>>, cov: Option<Matrix3<f64>> },
    Depth(f64),
    Fix { lat: f64, lon: f64, cov: Matrix2<f64> },
}

/// A message ready for the engine: its topic, time (ns since the epoch), where it is, what.
#[derive(Debug, Clone, Copy)]
struct Timed {
    topic: usize,
    ns: i64,
    at: At,
    item: Item,
}

/// What a run of a bag produced.
#[derive(Debug)]
pub struct BagRun {
    /// The navigator at the end.
    pub navigator: Navigator,
    /// The storage (`mcap`, `sqlite3`) and the files read.
    pub storage: &'static str,
    /// Per configured topic (in [`BagSetup::topics`] order): its accounting.
    pub topics: Vec<Accounting>,
    /// Topics of the bag not configured (not read): name, type, messages.
    pub unused_topics: Vec<(String, String, usize)>,
    /// The time origin, ns since the Unix epoch (engine time 0).
    pub time_origin_ns: i64,
    /// Time the navigation started (engine time), s.
    pub t_start: f64,
    /// Largest |lag| of an applied measurement, s.
    pub max_abs_lag: f64,
    /// DVL beams decoded (Water Linked messages), total.
    pub dvl_beams: usize,
}

fn bad_value(v: &[f64], limit: f64) -> bool {
    v.iter().any(|x| !x.is_finite()) || Vector3::new(v[0], v[1], v[2]).norm() > limit
}

/// Decode and check one message of `topic`; `Err` is (reason, detail).
fn convert(t: &TopicSetup, msg: &Message, beams: &mut usize) -> std::result::Result<Item, (&'static str, String)> {
    let body = |v: [f64; 3]| t.to_body * Vector3::from(v);
    let non_finite = |what: &str| ("non-finite or out-of-range value", format!("{what} is not finite or out of range"));
    match msg {
        Message::Imu(m) => {
            let (w, f) = (m.angular_velocity.xyz(), m.linear_acceleration.xyz());
            if bad_value(&w, MAX_RATE) || bad_value(&f, MAX_FORCE) {
                return Err(non_finite("angular_velocity/linear_acceleration"));
            }
            Ok(Item::Imu { w: body(w), f: body(f) })
        }
        Message::TwistStamped(_) | Message::Odometry(_) => {
            let tw = match msg {
                Message::TwistStamped(m) => m.twist,
                Message::Odometry(m) => m.twist,
                _ => unreachable!(),
            };
            let v = tw.twist.linear.xyz();
            if bad_value(&v, MAX_SPEED) {
                return Err(non_finite("twist.linear"));
            }
            let c = &tw.covariance.0;
            let cov = Matrix3::from_fn(|i, j| c[6 * i + j]);
            dvl_item(t, body(v), cov)
        }
        Message::WaterLinkedDvl(m) => {
            *beams += m.beams.len();
            if !m.velocity_valid {
                return Ok(Item::Dvl { v: None, cov: None });
            }
            let v = m.velocity.xyz();
            if bad_value(&v, MAX_SPEED) {
                return Err(non_finite("velocity"));
            }
            let cov = if m.covariance.len() == 9 { Matrix3::from_row_slice(&m.covariance) } else { Matrix3::zeros() };
            dvl_item(t, body(v), cov)
        }
        Message::FluidPressure(m) => {
            let (p0, rho_g) = t.pressure.expect("resolved with the pressure constants");
            let d = (m.fluid_pressure - p0) / rho_g;
            depth_item(d, "fluid_pressure")
        }
        Message::Float64(m) => depth_item(m.data, "data"),
        Message::NavSatFix(m) => {
            if m.status.status < 0 {
                return Err(("no fix", format!("status {}: no fix", m.status.status)));
            }
            let (lat, lon) = (m.latitude, m.longitude);
            if !(lat.is_finite() && lon.is_finite() && lat.abs() <= 90.0 && lon.abs() <= 360.0) {
                return Err(non_finite("latitude/longitude"));
            }
            let c = &m.position_covariance.0;
            // ENU row-major → (north, east).
            let cov = match t.sigma {
                Some(s) => Matrix2::identity() * (s * s),
                None if m.position_covariance_type == 0 => {
                    return Err(("no covariance", "position_covariance_type 0 (unknown) and no `sigma` configured".into()))
                }
                None => Matrix2::new(c[4], c[3], c[1], c[0]),
            };
            if !(cov.iter().all(|x| x.is_finite()) && cov[(0, 0)] > 0.0 && cov[(1, 1)] > 0.0) {
                return Err(non_finite("position_covariance"));
            }
            Ok(Item::Fix { lat: lat.to_radians(), lon: lon.to_radians(), cov })
        }
    }
}

fn dvl_item(t: &TopicSetup, v: Vector3<f64>, cov: Matrix3<f64>) -> std::result::Result<Item, (&'static str, String)> {
    let cov = match t.covariance {
        CovarianceSource::Config => None,
        CovarianceSource::Message => {
            if !(cov.iter().all(|x| x.is_finite()) && (0..3).all(|i| cov[(i, i)] > 0.0)) {
                return Err(("no usable covariance", "the velocity covariance is missing, zero or not finite (`covariance = \"message\"`)".into()));
            }
            Some(t.to_body * cov * t.to_body.transpose())
        }
    };
    Ok(Item::Dvl { v: Some(v), cov })
}

fn depth_item(d: f64, what: &str) -> std::result::Result<Item, (&'static str, String)> {
    if !(d.is_finite() && d >= DEPTH_RANGE.0 && d <= DEPTH_RANGE.1) {
        return Err(("non-finite or out-of-range value", format!("{what}: depth {d} m is not finite or out of range")));
    }
    Ok(Item::Depth(d))
}

/// Decode every message of the configured topics, check it and time it; returns the timed
/// items in time order and the accounting per topic.
fn decode_all(setup: &BagSetup, bag: &Bag, name: &str) -> Result<(Vec<Timed>, Vec<Accounting>, usize)> {
    let mut acc: Vec<Accounting> = setup.topics.iter().map(|t| Accounting::new(format!("{name} {}", t.name))).collect();
    let index: Vec<usize> = setup
        .topics
        .iter()
        .map(|t| bag.topic(&t.name).ok_or_else(|| Error::invalid(format!("bag.topics.\"{}\"", t.name), format!("topic {} is not in the bag {name} (its topics: {})", t.name, bag.topics.iter().map(|t| t.name.as_str()).collect::<Vec<_>>().join(", ")))))
        .collect::<Result<_>>()?;
    for (t, &i) in setup.topics.iter().zip(&index) {
        if bag.topics[i].encoding != "cdr" {
            invalid!(format!("bag.topics.\"{}\"", t.name), "topic {} of {name} is serialised as `{}`; this reader reads CDR (ROS 2) only", t.name, bag.topics[i].encoding);
        }
        let stored = &bag.topics[i].kind;
        if !stored.split(", ").any(|k| MessageKind::parse(k) == Some(t.kind)) {
            invalid!(format!("bag.topics.\"{}\".type", t.name), "topic {} of {name} is of type {stored}, not {} as configured", t.name, t.kind.ros_name());
        }
    }
    let mut beams = 0usize;
    let mut last: Vec<Option<i64>> = vec![None; setup.topics.len()];
    let mut out = Vec::new();
    for m in &bag.messages {
        let Some(k) = index.iter().position(|&i| i == m.topic) else { continue };
        let t = &setup.topics[k];
        let a = &mut acc[k];
        a.read();
        if MessageKind::parse(&m.kind) != Some(t.kind) {
            a.reject(m.at, "wrong message type", format!("a {} message on a {} topic", m.kind, t.kind.ros_name()));
            continue;
        }
        let msg = match decode(t.kind, &m.data) {
            Ok(msg) => msg,
            Err(e) => {
                a.reject(m.at, "truncated or malformed message", e);
                continue;
            }
        };
        let ns = match (t.time, msg.stamp()) {
            (TimeSource::Header, Some(s)) if s.ns() == 0 => {
                a.reject(m.at, "zero header stamp", "header stamp 0 while `time = \"header\"`");
                continue;
            }
            (TimeSource::Header, Some(s)) => s.ns(),
            _ => m.log_time,
        };
        let item = match convert(t, &msg, &mut beams) {
            Ok(item) => item,
            Err((reason, detail)) => {
                a.reject(m.at, reason, detail);
                continue;
            }
        };
        if let Some(prev) = last[k] {
            if ns <= prev {
                a.reject(m.at, "time going backwards", format!("time {} ns is not after the previous message's {} ns", ns, prev));
                continue;
            }
        }
        last[k] = Some(ns);
        a.used();
        out.push(Timed { topic: k, ns, at: m.at, item });
    }
    // In time order; at equal times IMU, depth, fix, DVL (the roles' order).
    out.sort_by_key(|e| (e.ns, setup.topics[e.topic].kind.role()));
    Ok((out, acc, beams))
}

/// Read the bag at `path` and run its configured topics through the engine, calling `epoch`
/// after each DVL or fix update with the record and the navigator (for the track), and at
/// the start and at the end with no record.
pub fn run_bag(setup: &BagSetup, path: &Path, mut epoch: impl FnMut(Option<&UpdateRecord>, &Navigator, &str)) -> Result<BagRun> {
    let name = path.display().to_string();
    let wanted: Vec<&str> = setup.topics.iter().map(|t| t.name.as_str()).collect();
    let bag = read_bag(path, |t| wanted.contains(&t))?;
    let (items, mut acc, dvl_beams) = decode_all(setup, &bag, &name)?;
    let unused_topics = bag.topics.iter().filter(|t| !wanted.contains(&t.name.as_str())).map(|t| (t.name.clone(), t.kind.clone(), t.count)).collect();
    let imu_topic = 0usize; // BagSetup::topics has the IMU first.
    let imu_ns: Vec<i64> = items.iter().filter(|e| e.topic == imu_topic).map(|e| e.ns).collect();
    if imu_ns.len() < 4 {
        return Err(Error::Parse { what: name.clone(), line: None, message: format!("{name}: fewer than 4 usable IMU messages on {}", setup.topics[0].name) });
    }
    let origin = items.iter().map(|e| e.ns).min().expect("IMU messages").div_euclid(1_000_000_000) * 1_000_000_000;
    let secs = |ns: i64| (ns - origin) as f64 / 1e9;
    // The median interval, in whole ns (independent of where the bag starts).
    let mut gaps: Vec<i64> = imu_ns.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_unstable();
    let dt_nominal = gaps[gaps.len() / 2] as f64 / 1e9;
    let s = &setup.logs;
    let max_gap = s.max_gap.unwrap_or(0.5f64.max(5.0 * dt_nominal));
    let mut cfg = s.nav.clone();
    cfg.max_imu_gap = max_gap + dt_nominal * (1.0 + 1e-6);
    let (lat, lon, depth0) = s.position;
    let first_depth = items.iter().find_map(|e| if let Item::Depth(d) = e.item { Some(d) } else { None });
    let depth0 = if depth0.is_finite() { depth0 } else { first_depth.unwrap_or(0.0) };
    let t_first = secs(imu_ns[0]) - dt_nominal;
    let t_imu_end = secs(*imu_ns.last().unwrap());
    if let Some(window) = s.attitude.window() {
        if window >= t_imu_end - t_first {
            invalid!("start.alignment", "`start.alignment` = {window} s needs between 2 IMU messages and the whole bag");
        }
    }
    let velocity = s.velocity;
    let (mut nav, mut t_start, align_end) = match s.attitude {
        StartAttitude::Given(h, p, r) => {
            let c_bn = dcm_from_euler(h, p, r);
            let nav0 = NavState { lat, lon, h: -depth0, vel: c_bn * velocity, c_bn };
            (Navigator::new(&cfg, Start::Given { t: t_first, nav: nav0 })?, t_first, f64::NEG_INFINITY)
        }
        StartAttitude::Level { window, heading } => {
            (Navigator::new(&cfg, Start::Level { lat, lon, depth: depth0, window, heading, velocity })?, f64::NAN, t_first + window + 1e-9)
        }
        StartAttitude::Align(window) => {
            (Navigator::new(&cfg, Start::Align { lat, lon, depth: depth0, window })?, f64::NAN, t_first + window + 1e-9)
        }
        StartAttitude::InMotion(window) => {
            (Navigator::new(&cfg, Start::InMotion { lat, lon, depth: depth0, window })?, f64::NAN, t_first + window + 1e-9)
        }
    };
    // The in-motion alignment takes the window's bottom-track velocities (as `process logs`
    // does, crate::formats::log_source: counted used, no update record of their own).
    let in_motion = matches!(s.attitude, StartAttitude::InMotion(_));
    let mut started = nav.is_aligned();
    if started {
        epoch(None, &nav, "start");
    }
    let mut max_abs_lag: f64 = 0.0;
    let mut prev_imu: Option<f64> = None;
    // Messages waiting in the engine for their update record, per aid, in order.
    let mut waiting: VecDeque<(Aid, usize, At)> = VecDeque::new();
    for e in &items {
        let t = secs(e.ns);
        let topic = &setup.topics[e.topic];
        let a = &mut acc[e.topic];
        let aid = match e.item {
            Item::Imu { w, f } => {
                let dt = prev_imu.map(|p| t - p).unwrap_or(dt_nominal);
                prev_imu = Some(t);
                match nav.imu(&ImuEvent::from_rates(t, dt, &w, &f)) {
                    Ok(()) => {}
                    Err(NavError::Gap { gap, .. }) => {
                        return Err(Error::Parse {
                            what: name.clone(),
                            line: None,
                            message: format!("{name} {} {}: gap of {gap:.3} s before this message exceeds `imu.max_gap` = {max_gap} s: the strapdown cannot bridge it", topic.name, e.at),
                        })
                    }
                    Err(err @ (NavError::Alignment(_) | NavError::Config(_))) => {
                        return Err(Error::Parse { what: name.clone(), line: None, message: format!("{name} {} {}: {err}", topic.name, e.at) })
                    }
                    Err(err) => a.unuse(e.at, "refused by the navigator", err.to_string()),
                }
                if !started && nav.is_aligned() {
                    started = true;
                    t_start = nav.time();
                    epoch(None, &nav, "start");
                }
                None
            }
            _ if t > t_imu_end + 1e-9 => {
                a.unuse(e.at, "after the last IMU message", format!("time {t} s after the last IMU message"));
                None
            }
            Item::Dvl { v: Some(v), cov } if in_motion && t <= align_end => {
                if let Err(err) = nav.dvl(&DvlEvent { t, velocity: Some(v), covariance: cov }) {
                    a.unuse(e.at, "refused by the navigator", err.to_string());
                }
                None
            }
            Item::Dvl { v: None, .. } if in_motion && t <= align_end => {
                a.unuse(e.at, "invalid (no bottom lock)", "velocity_valid false: not used by the in-motion alignment");
                None
            }
            _ if t <= align_end => {
                a.unuse(e.at, "during the alignment window", format!("time {t} s before the navigation start"));
                None
            }
            Item::Dvl { v, cov } => nav.dvl(&DvlEvent { t, velocity: v, covariance: cov }).map(|_| Aid::Dvl).map_err(|err| a.unuse(e.at, "refused by the navigator", err.to_string())).ok(),
            Item::Depth(d) => nav.depth(&DepthEvent { t, depth: d, sigma: cfg.depth.noise_sigma }).map(|_| Aid::Depth).map_err(|err| a.unuse(e.at, "refused by the navigator", err.to_string())).ok(),
            Item::Fix { lat, lon, cov } => nav
                .fix(&FixEvent { t, lat, lon, covariance: cov, lever_arm: topic.lever_arm })
                .map(|_| Aid::Fix)
                .map_err(|err| a.unuse(e.at, "refused by the navigator", err.to_string()))
                .ok(),
        };
        if let Some(aid) = aid {
            waiting.push_back((aid, e.topic, e.at));
        }
        let recs: Vec<UpdateRecord> = nav.take_records().filter(|r| r.aid != Aid::Tick).collect();
        for rec in recs {
            let Some(pos) = waiting.iter().position(|w| w.0 == rec.aid) else { continue };
            let (_, k, at) = waiting.remove(pos).expect("position found");
            max_abs_lag = max_abs_lag.max(rec.lag.abs());
            let a = &mut acc[k];
            match rec.status {
                UpdateStatus::Updated | UpdateStatus::Forced | UpdateStatus::Propagated => {}
                UpdateStatus::NoBottomLock => a.unuse(at, "invalid (no bottom lock)", "velocity_valid false: the filter coasts"),
                UpdateStatus::Rejected(crate::filters::RejectReason::Chi2) => a.unuse(at, "rejected by the χ² gate", format!("NIS {:.1}", rec.nis)),
                UpdateStatus::Rejected(_) | UpdateStatus::Failed => a.unuse(at, "filter update failed", "the Kalman update failed"),
                UpdateStatus::Unused => a.unuse(at, "not used by the filter", "unused"),
            }
            if rec.aid != Aid::Depth {
                epoch(Some(&rec), &nav, rec.status.name());
            }
        }
    }
    for (_, k, at) in waiting {
        acc[k].unuse(at, "after the last IMU message", "no IMU message reached its time");
    }
    if !nav.is_aligned() {
        return Err(Error::Parse { what: name.clone(), line: None, message: format!("{name}: the IMU messages end inside the alignment window") });
    }
    nav.flush();
    epoch(None, &nav, "end-of-imu-messages");
    Ok(BagRun { navigator: nav, storage: bag.storage, topics: acc, unused_topics, time_origin_ns: origin, t_start, max_abs_lag, dvl_beams })
}
