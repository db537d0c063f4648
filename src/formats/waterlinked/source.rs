//! A Water Linked DVL's JSON stream as a navigation source: line → report ([`super::parse_line`])
//! → attitude pairing → earth-frame velocity [`Measurement`] → [`DrDriver`] → track row, with
//! every line counted once in an [`Accounting`] (used, or rejected with its reason and a
//! message naming the source and line).
//!
//! Each valid velocity report's DVL-frame velocity is resolved to East/North through the
//! attitude in the report itself if the firmware sends one, else through the roll, pitch and
//! yaw of the latest `position_local` report (no older than `max_attitude_age`), with the
//! declination added to the yaw. A `position_local` report is used as the attitude (counted
//! used); before the first usable velocity there is no track (nothing to coast from).

use super::{frd_to_en, parse_line, Report};
use crate::formats::accounting::{Accounting, At};
use crate::formats::bounded::read_line_bounded;
use crate::nav::dr_driver::{DrDriver, Measurement, Outcome, Velocity};
use crate::nav::track::TrackRow;
use nalgebra::Vector2;
use std::collections::BTreeMap;
use std::io::{BufRead, ErrorKind};
use std::time::{Duration, Instant};

/// The Water Linked mode's extra track.csv columns: the report's figure of merit (m/s), its
/// altitude (m) and the yaw of the attitude used (degrees, before declination; empty without).
pub const EXTRAS: [&str; 3] = ["fom_mps", "altitude_m", "yaw_deg"];

/// With attitude and velocity on different clocks, an attitude serves at most this many
/// velocity reports (the DVL sends position_local at 5 Hz, velocity at 2–15 Hz).
pub const ATT_MAX_REPORTS: usize = 8;

/// A line longer than this is not a report (the documented ones are < 2 kB).
pub const MAX_LINE: usize = 1 << 20;

/// The source's state between lines.
#[derive(Debug, Clone)]
pub struct WlSource {
    declination: f64,
    max_attitude_age: f64,
    /// Latest attitude (roll, pitch, yaw in rad) and its time.
    attitude: Option<(f64, f64, f64, f64)>,
    /// Time from the sum of `time` fields, for reports without `time_of_validity`.
    t_from_intervals: Option<f64>,
    /// Velocity reports since the latest attitude (for attitudes on another clock).
    vel_since_att: usize,
    /// What became of the lines.
    pub accounting: Accounting,
    /// Reports by their `format` field.
    pub formats: BTreeMap<String, usize>,
    /// `position_local` reports decoded.
    pub position_reports: usize,
    /// `velocity` reports decoded.
    pub velocity_reports: usize,
    /// The DVL's own dead-reckoned position (x, y, z) of its last position_local report.
    pub dvl_position: Option<(f64, f64, f64)>,
    /// Set when position_local `ts` and `time_of_validity` are evidently on different clocks.
    pub clocks_differ: bool,
    /// Bytes without a decodable report after which [`drive`] gives up ([`End::NoReports`]);
    /// `None`: never. Default [`DEFAULT_SCAN_LIMIT`].
    pub scan_limit: Option<u64>,
}

impl WlSource {
    /// A source named `source` in the messages; `declination` in rad, `max_attitude_age` in s.
    pub fn new(source: &str, declination: f64, max_attitude_age: f64) -> WlSource {
        WlSource {
            declination,
            max_attitude_age,
            attitude: None,
            t_from_intervals: None,
            vel_since_att: 0,
            accounting: Accounting::new(source),
            formats: BTreeMap::new(),
            position_reports: 0,
            velocity_reports: 0,
            dvl_position: None,
            clocks_differ: false,
            scan_limit: Some(DEFAULT_SCAN_LIMIT),
        }
    }

    /// The driver this source needs: one that starts at the first measured velocity.
    pub fn driver(cfg: crate::nav::dead_reckoning::DrConfig, frame: crate::earth::local::LocalFrame) -> DrDriver {
        DrDriver::new(cfg, frame).wait_for_velocity(true)
    }

    /// Take one line (bytes without the newline). Returns the new track row when the line
    /// advanced the filter.
    pub fn push(&mut self, line_no: u64, bytes: &[u8], dr: &mut DrDriver) -> Option<TrackRow> {
        let at = At::Line(line_no);
        self.accounting.read();
        let Ok(line) = std::str::from_utf8(bytes) else {
            self.accounting.reject(at, "not UTF-8", "line is not valid UTF-8 text");
            return None;
        };
        let rep = match parse_line(line) {
            Ok(r) => r,
            Err(e) => {
                self.accounting.reject(at, e.reason, &e.detail);
                return None;
            }
        };
        match rep {
            Report::Response => {
                self.accounting.reject(at, "command response (no navigation data)", "a command response");
                None
            }
            Report::Position(p) => {
                *self.formats.entry(p.format.clone()).or_default() += 1;
                self.position_reports += 1;
                if let Some((.., t0)) = self.attitude {
                    if p.ts <= t0 {
                        self.accounting.reject(at, "time not increasing", format!("position_local ts {} not after {}", p.ts, t0));
                        return None;
                    }
                }
                self.attitude = Some((p.roll_deg.to_radians(), p.pitch_deg.to_radians(), p.yaw_deg.to_radians(), p.ts));
                self.dvl_position = Some((p.x, p.y, p.z));
                self.vel_since_att = 0;
                self.accounting.used();
                None
            }
            Report::Velocity(v) => {
                *self.formats.entry(v.format.clone()).or_default() += 1;
                self.velocity_reports += 1;
                self.vel_since_att += 1;
                // Time: the centre of the ping where the report has it; else (json_v2) the
                // running sum of `time`, anchored to the latest attitude report.
                let t = match v.time_of_validity_us {
                    Some(us) => us as f64 * 1e-6,
                    None => match (self.t_from_intervals, self.attitude) {
                        (Some(t0), _) => t0 + v.time_ms * 1e-3,
                        (None, Some((.., ta))) => ta,
                        (None, None) => 0.0,
                    },
                };
                let att = self.attitude_at(&v.attitude_deg, t);
                let (heading, pitch, roll, yaw) = match &att {
                    Ok((r, p, y)) => ((y + self.declination).to_degrees(), p.to_degrees(), r.to_degrees(), y.to_degrees()),
                    Err(_) => (f64::NAN, f64::NAN, f64::NAN, f64::NAN),
                };
                let (velocity, why) = if !v.velocity_valid {
                    (Velocity::NoBottomLock, Some(("velocity_valid false (no bottom lock)", "velocity_valid is false".to_string())))
                } else {
                    match att {
                        Ok((r, p, y)) => {
                            let (e, n) = frd_to_en(v.v, r, p, y + self.declination);
                            (Velocity::Measured(Vector2::new(e, n)), None)
                        }
                        Err((reason, detail)) => (Velocity::Rejected, Some((reason, detail))),
                    }
                };
                let m = Measurement {
                    t,
                    velocity,
                    heading_deg: heading,
                    pitch_deg: pitch,
                    roll_deg: roll,
                    depth_m: f64::NAN,
                    extras: vec![v.fom, v.altitude, yaw],
                };
                match dr.step(m) {
                    Outcome::TimeNotIncreasing { last } => {
                        self.accounting.reject(at, "time not increasing", format!("velocity report time {t:.6} s not after {last:.6} s"));
                        None
                    }
                    // Without attitude the report cannot be placed in the earth frame, and
                    // before the first usable one the filter has no start.
                    Outcome::NotStarted => {
                        let (reason, detail) = why.expect("a measured velocity starts the track");
                        self.accounting.reject(at, reason, detail);
                        None
                    }
                    Outcome::Row(row) => {
                        self.t_from_intervals = Some(t);
                        match why {
                            Some((reason, detail)) => self.accounting.reject(at, reason, detail),
                            None if crate::nav::dr_driver::velocity_used(&row.status) => self.accounting.used(),
                            None => self.accounting.reject(at, "filter update failed", "the Kalman update failed"),
                        }
                        Some(row)
                    }
                }
            }
        }
    }

    /// The attitude (roll, pitch, yaw, rad) for a velocity report at time t, or why none.
    fn attitude_at(&mut self, own: &Option<[f64; 3]>, t: f64) -> Result<(f64, f64, f64), (&'static str, String)> {
        match own {
            Some([r, p, y]) => Ok((r.to_radians(), p.to_radians(), y.to_radians())),
            None => match self.attitude {
                None => Err(("no attitude yet", "velocity report before any position_local attitude".to_string())),
                Some((r, p, y, ta)) if (t - ta).abs() <= self.max_attitude_age => Ok((r, p, y)),
                // The protocol documents `ts` as Unix seconds, but its own example (ts
                // 49056.809) is a time since power-up: with the clocks a day or more apart,
                // the age is judged by arrival instead — at most ATT_MAX_REPORTS velocity
                // reports since the attitude.
                Some((r, p, y, ta)) if (t - ta).abs() > 86_400.0 => {
                    self.clocks_differ = true;
                    if self.vel_since_att <= ATT_MAX_REPORTS {
                        Ok((r, p, y))
                    } else {
                        Err(("attitude too old", format!("{} velocity reports since the latest position_local", self.vel_since_att)))
                    }
                }
                Some((.., ta)) => {
                    Err(("attitude too old", format!("latest position_local attitude is {:.1} s from the report", (t - ta).abs())))
                }
            },
        }
    }
}

/// How a stream ended.
#[derive(Debug, Clone, PartialEq)]
pub enum End {
    /// The stream ended (EOF) after a whole line: the end of a file, or a live peer that
    /// closed the connection.
    EndOfStream,
    /// The stream ended in the middle of a line (a file cut short, a peer that died while
    /// sending): the partial line is decoded (and usually rejected).
    EndMidLine,
    /// The connection dropped, with the error.
    Dropped(String),
    /// The `--duration` elapsed.
    Duration,
    /// No data for `--idle-timeout`.
    Idle,
    /// The stop flag was raised (SIGINT / SIGTERM in the command).
    Interrupted,
    /// [`WlSource::scan_limit`] bytes, from byte `from` to `to`, without a decodable report:
    /// not (or no longer) a Water Linked DVL's stream.
    NoReports {
        /// Byte offset after the last decodable report (0: none at all).
        from: u64,
        /// Byte offset where reading stopped.
        to: u64,
    },
}

impl End {
    /// The reason as a short keyword for the summary's `end`: `end of file` or `peer closed`,
    /// `peer closed mid-line`, `connection dropped`, `duration reached`, `idle timeout`,
    /// `interrupted`, `not a Water Linked stream`.
    pub fn keyword(&self, live: bool) -> &'static str {
        match self {
            End::EndOfStream if live => "peer closed",
            End::EndOfStream => "end of file",
            End::EndMidLine if live => "peer closed mid-line",
            End::EndMidLine => "end of file mid-line",
            End::Dropped(_) => "connection dropped",
            End::Duration => "duration reached",
            End::Idle => "idle timeout",
            End::Interrupted => "interrupted",
            End::NoReports { .. } => "not a Water Linked stream",
        }
    }

    /// The reason as a phrase for a human, e.g. `connection dropped (Connection reset by peer)`.
    pub fn describe(&self) -> String {
        match self {
            End::EndOfStream => "end of stream".into(),
            End::EndMidLine => "end of stream in the middle of a line".into(),
            End::Dropped(e) => format!("connection dropped ({e})"),
            End::Duration => "--duration elapsed".into(),
            End::Idle => "--idle-timeout without data".into(),
            End::Interrupted => "interrupted (SIGINT/SIGTERM)".into(),
            End::NoReports { from, to } => format!("no Water Linked report from byte {from} to byte {to} (more than the scan limit)"),
        }
    }

    /// True when a live stream ended abnormally: the peer went away while sending, or
    /// dropped the connection, or fell silent (a reconnect may continue the run).
    pub fn lost(&self) -> bool {
        matches!(self, End::EndMidLine | End::Dropped(_) | End::Idle | End::EndOfStream)
    }
}

/// When [`drive_with`] stops besides the end of the stream.
#[derive(Debug, Default, Clone, Copy)]
pub struct Control<'a> {
    /// Stop at this instant ([`End::Duration`]).
    pub deadline: Option<Instant>,
    /// Stop after this long without data ([`End::Idle`]).
    pub idle: Option<Duration>,
    /// Stop when this flag is set ([`End::Interrupted`]), checked between reads (a socket
    /// with a read timeout is checked at least that often).
    pub stop: Option<&'a std::sync::atomic::AtomicBool>,
}

/// Default scan limit of [`drive`]: bytes read without a single decodable Water Linked report
/// (velocity or position_local) before the stream is given up as not a Water Linked DVL
/// ([`End::NoReports`]): 16 MiB.
pub const DEFAULT_SCAN_LIMIT: u64 = 16 << 20;

/// Read newline-delimited lines from `src` into `wl` and `dr`, calling `row` for each track
/// row. Read timeouts (a socket with a read timeout) are waited through until `deadline` or
/// `idle` without data; a truncated last line (no newline at end of stream) is still decoded.
/// A line longer than [`MAX_LINE`] is rejected as it is read (never held whole), and a stream
/// with [`WlSource::scan_limit`] bytes without a decodable report ends with
/// [`End::NoReports`].
pub fn drive<R: BufRead, E>(
    src: &mut R,
    wl: &mut WlSource,
    dr: &mut DrDriver,
    deadline: Option<Instant>,
    idle: Option<Duration>,
    row: impl FnMut(&TrackRow) -> Result<(), E>,
) -> Result<End, E> {
    drive_with(src, wl, dr, &Control { deadline, idle, stop: None }, row)
}

/// [`drive`] with a [`Control`]: also stops when `control.stop` is set ([`End::Interrupted`]).
pub fn drive_with<R: BufRead, E>(
    src: &mut R,
    wl: &mut WlSource,
    dr: &mut DrDriver,
    control: &Control,
    mut row: impl FnMut(&TrackRow) -> Result<(), E>,
) -> Result<End, E> {
    let (deadline, idle) = (control.deadline, control.idle);
    let mut buf = Vec::with_capacity(4096);
    let mut over = false;
    let mut line_no = 0u64;
    let mut last_data = Instant::now();
    // Bytes read, and where the last decodable report ended.
    let (mut offset, mut last_report_end) = (0u64, 0u64);
    // One line; true when it held a decodable report.
    let mut take_line = |buf: &mut Vec<u8>, over: &mut bool, wl: &mut WlSource, dr: &mut DrDriver, offset: u64| -> Result<bool, E> {
        line_no += 1;
        let reports = wl.velocity_reports + wl.position_reports;
        if std::mem::take(over) {
            wl.accounting.read();
            wl.accounting.reject(At::Line(line_no), "line too long", format!("more than {MAX_LINE} bytes without a newline (line ends at byte {offset})"));
        } else {
            if buf.last() == Some(&b'\n') {
                buf.pop();
            }
            if let Some(r) = wl.push(line_no, buf, dr) {
                row(&r)?;
            }
        }
        buf.clear();
        Ok(wl.velocity_reports + wl.position_reports > reports)
    };
    loop {
        if control.stop.is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst)) {
            return Ok(End::Interrupted);
        }
        if deadline.is_some_and(|d| Instant::now() >= d) {
            return Ok(End::Duration);
        }
        match read_line_bounded(src, &mut buf, MAX_LINE, &mut over) {
            Ok((0, _)) => {
                if !buf.is_empty() || over {
                    take_line(&mut buf, &mut over, wl, dr, offset)?;
                    return Ok(End::EndMidLine);
                }
                return Ok(End::EndOfStream);
            }
            Ok((n, complete)) => {
                last_data = Instant::now();
                offset += n as u64;
                if complete && take_line(&mut buf, &mut over, wl, dr, offset)? {
                    last_report_end = offset;
                }
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted) => {
                if idle.is_some_and(|i| last_data.elapsed() >= i) {
                    return Ok(End::Idle);
                }
            }
            Err(e) => {
                if !buf.is_empty() || over {
                    take_line(&mut buf, &mut over, wl, dr, offset)?;
                }
                return Ok(End::Dropped(e.to_string()));
            }
        }
        if wl.scan_limit.is_some_and(|lim| offset - last_report_end > lim) {
            return Ok(End::NoReports { from: last_report_end, to: offset });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::earth::local::LocalFrame;
    use crate::filters::FilterKind;
    use crate::nav::dead_reckoning::DrConfig;
    use crate::nav::estimator::Estimator;

    fn cfg() -> DrConfig {
        DrConfig { bt_sigma: 0.01, heading_sigma: 0.0, accel_psd: 0.01, pos0_sigma: 0.0, vel0_sigma: 5.0, filter: FilterKind::Joseph }
    }

    fn vel(t_us: i64) -> String {
        format!(r#"{{"time": 200, "vx": 1.0, "vy": 0, "vz": 0, "fom": 0.01, "altitude": 3, "velocity_valid": true, "status": 0, "format": "json_v3.1", "type": "velocity", "time_of_validity": {t_us}}}"#)
    }
    fn pos(ts: f64, yaw: f64) -> String {
        format!(r#"{{"ts": {ts}, "x": 0, "y": 0, "z": 0, "std": 0, "roll": 0, "pitch": 0, "yaw": {yaw}, "type": "position_local", "status": 0, "format": "json_v3.1"}}"#)
    }

    #[test]
    fn attitude_on_a_power_up_clock_is_used_by_arrival() {
        // position_local ts since power-up (as in the protocol's example), velocity on Unix µs:
        // heading 90° (East) at 1 m/s for 10 reports 0.2 s apart → 1.8 m East (closed form).
        let mut wl = WlSource::new("t", 0.0, 2.0);
        let mut dr = WlSource::driver(cfg(), LocalFrame::new(0.0, 0.0));
        let t0 = 1_638_191_471_563_017i64;
        for k in 0..10u64 {
            wl.push(2 * k + 1, pos(49056.809 + 0.2 * k as f64, 90.0).as_bytes(), &mut dr);
            wl.push(2 * k + 2, vel(t0 + 200_000 * k as i64).as_bytes(), &mut dr);
        }
        assert!(wl.clocks_differ);
        assert_eq!(wl.accounting.records_used, 20, "{:?}", wl.accounting.rejected);
        let e = dr.track_row().unwrap();
        assert!((e.east_m - 1.8).abs() < 1e-3 && e.north_m.abs() < 1e-6, "{e:?}");
        assert_eq!((e.heading_deg, e.extras[2]), (90.0, 90.0));
        // Without new attitudes, only ATT_MAX_REPORTS more velocity reports use the old one.
        for k in 10..30u64 {
            wl.push(100 + k, vel(t0 + 200_000 * k as i64).as_bytes(), &mut dr);
        }
        assert_eq!(wl.accounting.rejected.get("attitude too old"), Some(&(20 - (ATT_MAX_REPORTS - 1))));
        assert_eq!(dr.track_row().unwrap().status, "rejected");
        assert!(wl.accounting.balanced());
        assert!(wl.accounting.messages[0].starts_with("t line "), "{:?}", wl.accounting.messages);
    }
}
