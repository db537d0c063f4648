//! `auvnav process --waterlinked HOST:PORT` (live, from a DVL's TCP port) and
//! `auvnav process --waterlinked-file FILE.jsonl` (a recording of that stream): dead reckoning
//! from a Water Linked DVL (crate::formats::waterlinked) through crate::nav::dead_reckoning.
//!
//! Each valid velocity report's DVL-frame velocity is resolved to East/North through the
//! attitude in the report itself if the firmware sends one, else through the roll, pitch and
//! yaw of the latest `position_local` report (no older than `--max-attitude-age`), with
//! `--declination` added to the yaw. Reports are navigated as they arrive; track.csv is written
//! and flushed row by row, the summary, GeoJSON and SVG when the stream ends (end of file, the
//! DVL closing or dropping the connection, `--duration` elapsed or `--idle-timeout` without
//! data).

use crate::commands::process::ProcessArgs;
use crate::earth::local::LocalFrame;
use crate::nav::dead_reckoning::{DeadReckoning, DrConfig, DrEpoch};
use crate::report::{num, output_dir, write_json};
use crate::math::units::{parse_quantity, Dim};
use crate::formats::waterlinked::{frd_to_en, parse_line, Report};
use anyhow::{bail, Context, Result};
use nalgebra::Vector2;
use serde_json::json;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, ErrorKind};
use std::net::{TcpStream, ToSocketAddrs};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// With attitude and velocity on different clocks, an attitude serves at most this many
/// velocity reports (the DVL sends position_local at 5 Hz, velocity at 2–15 Hz).
const ATT_MAX_REPORTS: usize = 8;
/// Rejection messages kept in the summary (all are counted).
const KEEP_MESSAGES: usize = 200;

/// The navigation state between lines.
pub struct WlNavigator {
    dr: DeadReckoning,
    declination: f64,
    max_attitude_age: f64,
    /// Latest attitude (roll, pitch, yaw in rad) and its Unix time.
    attitude: Option<(f64, f64, f64, f64)>,
    last_t: Option<f64>,
    /// Time from the sum of `time` fields, for reports without `time_of_validity`.
    t_from_intervals: Option<f64>,
    pub records_read: usize,
    pub records_used: usize,
    pub rejected: BTreeMap<String, usize>,
    pub messages: Vec<String>,
    pub track: Vec<DrEpoch>,
    pub formats: BTreeMap<String, usize>,
    pub position_reports: usize,
    pub velocity_reports: usize,
    /// The DVL's own dead-reckoned position (x, y, z) of its last position_local report.
    pub dvl_position: Option<(f64, f64, f64)>,
    /// Velocity reports since the latest attitude (for attitudes on another clock).
    vel_since_att: usize,
    /// Set when position_local `ts` and `time_of_validity` are evidently on different clocks.
    pub clocks_differ: bool,
    source: String,
}

/// One track row beyond the filter epoch: figure of merit, altitude, yaw used (deg).
pub type RowInfo = (f64, f64, f64);

impl WlNavigator {
    pub fn new(cfg: DrConfig, declination: f64, max_attitude_age: f64, source: &str) -> Self {
        WlNavigator {
            dr: DeadReckoning::new(cfg, Vector2::zeros()),
            declination,
            max_attitude_age,
            attitude: None,
            last_t: None,
            t_from_intervals: None,
            records_read: 0,
            records_used: 0,
            rejected: BTreeMap::new(),
            messages: Vec::new(),
            track: Vec::new(),
            formats: BTreeMap::new(),
            position_reports: 0,
            velocity_reports: 0,
            dvl_position: None,
            vel_since_att: 0,
            clocks_differ: false,
            source: source.to_string(),
        }
    }

    fn reject(&mut self, line_no: usize, reason: &str, detail: &str) {
        *self.rejected.entry(reason.to_string()).or_default() += 1;
        if self.messages.len() < KEEP_MESSAGES {
            self.messages.push(format!("{} line {line_no}: {detail}", self.source));
        }
    }

    /// Take one line (bytes without the newline). Returns the new filter epoch and its
    /// extra columns when the line advanced the filter.
    pub fn push(&mut self, line_no: usize, bytes: &[u8]) -> Option<(DrEpoch, RowInfo)> {
        self.records_read += 1;
        let Ok(line) = std::str::from_utf8(bytes) else {
            self.reject(line_no, "not UTF-8", "line is not valid UTF-8 text");
            return None;
        };
        let rep = match parse_line(line) {
            Ok(r) => r,
            Err(e) => {
                self.reject(line_no, e.reason, &e.detail);
                return None;
            }
        };
        match rep {
            Report::Response => {
                self.reject(line_no, "command response (no navigation data)", "a command response");
                None
            }
            Report::Position(p) => {
                *self.formats.entry(p.format.clone()).or_default() += 1;
                self.position_reports += 1;
                if let Some((.., t0)) = self.attitude {
                    if p.ts <= t0 {
                        self.reject(line_no, "time not increasing", &format!("position_local ts {} not after {}", p.ts, t0));
                        return None;
                    }
                }
                self.attitude = Some((p.roll_deg.to_radians(), p.pitch_deg.to_radians(), p.yaw_deg.to_radians(), p.ts));
                self.dvl_position = Some((p.x, p.y, p.z));
                self.vel_since_att = 0;
                self.records_used += 1;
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
                if let Some(t0) = self.last_t {
                    if t <= t0 {
                        self.reject(line_no, "time not increasing", &format!("velocity report time {t:.6} s not after {t0:.6} s"));
                        return None;
                    }
                }
                let att = match v.attitude_deg {
                    Some([r, p, y]) => Ok((r.to_radians(), p.to_radians(), y.to_radians())),
                    None => match self.attitude {
                        None => Err(("no attitude yet", "velocity report before any position_local attitude".to_string())),
                        Some((r, p, y, ta)) if (t - ta).abs() <= self.max_attitude_age => Ok((r, p, y)),
                        // The protocol documents `ts` as Unix seconds, but its own example
                        // (ts 49056.809) is a time since power-up: with the clocks a day or
                        // more apart, the age is judged by arrival instead — at most
                        // ATT_MAX_REPORTS velocity reports since the attitude.
                        Some((r, p, y, ta)) if (t - ta).abs() > 86_400.0 => {
                            self.clocks_differ = true;
                            if self.vel_since_att <= ATT_MAX_REPORTS {
                                Ok((r, p, y))
                            } else {
                                Err(("attitude too old", format!("{} velocity reports since the latest position_local", self.vel_since_att)))
                            }
                        }
                        Some((.., ta)) => Err((
                            "attitude too old",
                            format!("latest position_local attitude is {:.1} s from the report", (t - ta).abs()),
                        )),
                    },
                };
                let yaw = att.as_ref().map(|a| a.2.to_degrees()).unwrap_or(f64::NAN);
                let meas = if !v.velocity_valid {
                    Err(("velocity_valid false (no bottom lock)", "velocity_valid is false".to_string()))
                } else {
                    att.map(|(r, p, y)| {
                        let (e, n) = frd_to_en(v.v, r, p, y + self.declination);
                        Vector2::new(e, n)
                    })
                };
                // Without attitude the report cannot be placed in the earth frame, and before
                // the first usable one the filter has no start: nothing to coast from.
                let z = match meas {
                    Ok(z) => Some(z),
                    Err((reason, detail)) => {
                        self.reject(line_no, reason, &detail);
                        if self.track.is_empty() {
                            return None;
                        }
                        None
                    }
                };
                self.last_t = Some(t);
                self.t_from_intervals = Some(t);
                let ep = self.dr.step(t, z);
                if ep.updated {
                    self.records_used += 1;
                } else if z.is_some() {
                    self.reject(line_no, "filter update failed", "the Kalman update failed");
                }
                self.track.push(ep);
                Some((ep, (v.fom, v.altitude, yaw)))
            }
        }
    }
}

/// How a stream ended.
#[derive(Debug, Clone, PartialEq)]
pub enum End {
    EndOfStream,
    Dropped(String),
    Duration,
    Idle,
}

impl End {
    fn describe(&self) -> String {
        match self {
            End::EndOfStream => "end of stream".into(),
            End::Dropped(e) => format!("connection dropped ({e})"),
            End::Duration => "--duration elapsed".into(),
            End::Idle => "--idle-timeout without data".into(),
        }
    }
}

/// Read newline-delimited lines from `src` into `nav`, calling `row` for each filter epoch.
/// Read timeouts (a socket with a read timeout) are waited through until `deadline` or
/// `idle` without data; a truncated last line (no newline at end of stream) is still decoded.
pub fn drive<R: BufRead>(
    src: &mut R,
    nav: &mut WlNavigator,
    deadline: Option<Instant>,
    idle: Option<Duration>,
    mut row: impl FnMut(&DrEpoch, &RowInfo) -> Result<()>,
) -> Result<End> {
    let mut buf = Vec::with_capacity(4096);
    let mut line_no = 0usize;
    let mut last_data = Instant::now();
    // A line longer than this is not a report (the documented ones are < 2 kB).
    const MAX_LINE: usize = 1 << 20;
    loop {
        if deadline.is_some_and(|d| Instant::now() >= d) {
            return Ok(End::Duration);
        }
        match src.read_until(b'\n', &mut buf) {
            Ok(0) => {
                if !buf.is_empty() {
                    line_no += 1;
                    let b = std::mem::take(&mut buf);
                    if let Some((ep, info)) = nav.push(line_no, &b) {
                        row(&ep, &info)?;
                    }
                }
                return Ok(End::EndOfStream);
            }
            Ok(_) => {
                last_data = Instant::now();
                if buf.last() == Some(&b'\n') {
                    line_no += 1;
                    buf.pop();
                    if let Some((ep, info)) = nav.push(line_no, &buf) {
                        row(&ep, &info)?;
                    }
                    buf.clear();
                } else if buf.len() > MAX_LINE {
                    line_no += 1;
                    nav.records_read += 1;
                    nav.reject(line_no, "line too long", &format!("more than {MAX_LINE} bytes without a newline"));
                    buf.clear();
                }
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted) => {
                if idle.is_some_and(|i| last_data.elapsed() >= i) {
                    return Ok(End::Idle);
                }
            }
            Err(e) => {
                if !buf.is_empty() {
                    line_no += 1;
                    let b = std::mem::take(&mut buf);
                    if let Some((ep, info)) = nav.push(line_no, &b) {
                        row(&ep, &info)?;
                    }
                }
                return Ok(End::Dropped(e.to_string()));
            }
        }
    }
}

fn qty(text: &str, dim: Dim, what: &str) -> Result<f64> {
    let v = parse_quantity(text, dim).map_err(|e| anyhow::anyhow!("--{what}: {e}"))?;
    if !(v >= 0.0) {
        bail!("--{what}: must not be negative (\"{text}\")");
    }
    Ok(v)
}

/// The live or file mode of `process`.
pub fn run(a: &ProcessArgs, live: Option<&str>, file: Option<&Path>) -> Result<()> {
    let cfg = crate::commands::process::dr_config(a)?;
    let lat0 = a.start_lat.unwrap_or(0.0);
    let lon0 = a.start_lon.unwrap_or(0.0);
    if !(lat0.abs() <= 90.0 && lon0.abs() <= 180.0) {
        bail!("--start-lat/--start-lon: must be within ±90 / ±180 degrees");
    }
    let max_att = qty(&a.max_attitude_age, Dim::Time, "max-attitude-age")?;
    let duration = a.duration.as_deref().map(|d| qty(d, Dim::Time, "duration")).transpose()?;
    let idle = qty(&a.idle_timeout, Dim::Time, "idle-timeout")?;
    let frame = LocalFrame::new(lat0, lon0);

    let (source, default_name): (String, String) = match (live, file) {
        (Some(h), None) => (h.to_string(), format!("live-{}", h.replace([':', '.', '[', ']'], "_"))),
        (None, Some(f)) => (
            f.display().to_string(),
            format!("process-{}", f.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| "waterlinked".into())),
        ),
        _ => bail!("give one of --waterlinked HOST:PORT or --waterlinked-file FILE"),
    };
    let mut reader: Box<dyn BufRead> = match (live, file) {
        (Some(h), _) => {
            let addrs: Vec<_> = h
                .to_socket_addrs()
                .with_context(|| format!("--waterlinked {h}: not a HOST:PORT address (the DVL's port is {})", crate::formats::waterlinked::DEFAULT_PORT))?
                .collect();
            let mut last_err = None;
            let mut stream = None;
            for ad in &addrs {
                match TcpStream::connect_timeout(ad, Duration::from_secs(5)) {
                    Ok(s) => {
                        stream = Some(s);
                        break;
                    }
                    Err(e) => last_err = Some(e),
                }
            }
            let Some(s) = stream else {
                bail!("--waterlinked {h}: cannot connect: {}", last_err.map(|e| e.to_string()).unwrap_or_else(|| "no address".into()));
            };
            // A short read timeout lets the loop check --duration and --idle-timeout.
            s.set_read_timeout(Some(Duration::from_millis(200)))?;
            eprintln!("connected to {h}");
            Box::new(BufReader::new(s))
        }
        (_, Some(f)) => {
            let fh = std::fs::File::open(f).with_context(|| format!("cannot open {}", f.display()))?;
            Box::new(BufReader::new(fh))
        }
        _ => unreachable!(),
    };
    let dir: PathBuf = output_dir(a.out.as_deref(), &default_name)?;
    let mut nav = WlNavigator::new(cfg, a.declination.to_radians(), max_att, &source);
    let track_path = dir.join("track.csv");
    let mut w = csv::Writer::from_path(&track_path).with_context(|| format!("cannot write {}", track_path.display()))?;
    w.write_record([
        "time", "t_s", "east_m", "north_m", "lat_deg", "lon_deg", "v_east_mps", "v_north_mps", "sigma_east_m", "sigma_north_m",
        "velocity_used", "fom_mps", "altitude_m", "yaw_deg",
    ])?;
    let started = Instant::now();
    let deadline = duration.map(|d| started + Duration::from_secs_f64(d));
    let mut t_first: Option<f64> = None;
    let end = drive(&mut reader, &mut nav, deadline, live.map(|_| Duration::from_secs_f64(idle)), |e, &(fom, alt, yaw)| {
        let t0 = *t_first.get_or_insert(e.t);
        let (lat, lon) = frame.to_geo(&e.pos);
        w.write_record(&[
            crate::formats::pd0::iso_from_epoch(e.t),
            format!("{:.3}", e.t - t0),
            format!("{:.3}", e.pos.x),
            format!("{:.3}", e.pos.y),
            format!("{lat:.8}"),
            format!("{lon:.8}"),
            format!("{:.4}", e.vel.x),
            format!("{:.4}", e.vel.y),
            format!("{:.3}", e.pos_sigma.x),
            format!("{:.3}", e.pos_sigma.y),
            (e.updated as u8).to_string(),
            format!("{fom:.5}"),
            format!("{alt:.3}"),
            format!("{yaw:.2}"),
        ])?;
        w.flush()?;
        Ok(())
    })?;
    w.flush()?;
    drop(w);
    if nav.records_read == 0 && file.is_some() {
        bail!("{source}: empty file (no lines)");
    }
    let track = &nav.track;
    let dist: f64 = track.windows(2).map(|p| (p[1].pos - p[0].pos).norm()).sum();
    let (t_a, t_b) = (track.first().map(|e| e.t), track.last().map(|e| e.t));
    let coords: Vec<_> = track.iter().map(|e| frame.to_geo(&e.pos)).map(|(la, lo)| json!([lo, la])).collect();
    write_json(
        &dir.join("track.geojson"),
        &json!({"type": "FeatureCollection", "features": [{
            "type": "Feature",
            "properties": {"name": "dead reckoning (Water Linked DVL)", "source": source, "stroke": "#1f77b4"},
            "geometry": {"type": "LineString", "coordinates": coords},
        }]}),
    )?;
    let xy: Vec<(f64, f64)> = track.iter().map(|e| (e.pos.x, e.pos.y)).collect();
    crate::report::plot::track_plot(&dir.join("track.svg"), &format!("{source} — dead reckoning"), &[("dead reckoning (DVL)", &xy, crate::report::plot::PALETTE[0])])?;
    let rejected_total: usize = nav.rejected.values().sum();
    let summary = json!({
        "source": source,
        "mode": if live.is_some() { "live TCP" } else { "file" },
        "protocol": "Water Linked DVL JSON (json_v3.1; json_v3 and later minor versions read alike)",
        "formats_seen": nav.formats,
        "end": end.describe(),
        "records_read": nav.records_read,
        "records_used": nav.records_used,
        "records_rejected": rejected_total,
        "rejected": nav.rejected,
        "rejection_messages": nav.messages,
        "velocity_reports": nav.velocity_reports,
        "position_local_reports": nav.position_reports,
        "attitude_clock": if nav.clocks_differ { "position_local ts on another clock than time_of_validity: attitude age judged by arrival" } else { "common" },
        "gps_fixes": 0,
        "distance_m": num(dist),
        "duration_s": match (t_a, t_b) { (Some(a), Some(b)) => num(b - a), _ => json!(0.0) },
        "start_time": t_a.map(crate::formats::pd0::iso_from_epoch),
        "end_time": t_b.map(crate::formats::pd0::iso_from_epoch),
        "origin": {"lat_deg": lat0, "lon_deg": lon0, "source": if a.start_lat.is_some() || a.start_lon.is_some() { "--start-lat/--start-lon" } else { "none (0°N 0°E)" }},
        "final_position_local_m": track.last().map(|e| json!({"east": e.pos.x, "north": e.pos.y})),
        "dvl_own_dead_reckoning_m": nav.dvl_position.map(|(x, y, z)| json!({"x": x, "y": y, "z": z})),
        "declination_deg": a.declination,
        "filter": {"kind": a.filter.name(), "bt_noise_mps": cfg.bt_sigma, "heading_noise_rad": cfg.heading_sigma, "accel_psd_m2_s3": cfg.accel_psd, "max_attitude_age_s": max_att},
    });
    write_json(&dir.join("summary.json"), &summary)?;
    eprintln!(
        "{source}: {} lines read, {} used, {} rejected; distance {dist:.1} m; stopped on {}",
        nav.records_read,
        nav.records_used,
        rejected_total,
        end.describe()
    );
    for m in nav.messages.iter().take(10) {
        eprintln!("  rejected: {m}");
    }
    eprintln!("outputs in {}", dir.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filters::FilterKind;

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
        let mut nav = WlNavigator::new(cfg(), 0.0, 2.0, "t");
        let t0 = 1_638_191_471_563_017i64;
        for k in 0..10 {
            nav.push(2 * k + 1, pos(49056.809 + 0.2 * k as f64, 90.0).as_bytes());
            nav.push(2 * k + 2, vel(t0 + 200_000 * k as i64).as_bytes());
        }
        assert!(nav.clocks_differ);
        assert_eq!(nav.records_used, 20, "{:?}", nav.rejected);
        let e = nav.track.last().unwrap();
        assert!((e.pos.x - 1.8).abs() < 1e-3 && e.pos.y.abs() < 1e-6, "{:?}", e.pos);
        // Without new attitudes, only ATT_MAX_REPORTS more velocity reports use the old one.
        for k in 10..30 {
            nav.push(100 + k as usize, vel(t0 + 200_000 * k as i64).as_bytes());
        }
        assert_eq!(nav.rejected.get("attitude too old"), Some(&(20 - (ATT_MAX_REPORTS - 1))));
    }
}
