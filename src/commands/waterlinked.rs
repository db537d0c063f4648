//! `auvnav process waterlinked --tcp HOST:PORT` (live, from a DVL's TCP port) and
//! `auvnav process waterlinked --file FILE.jsonl` (a recording of that stream): dead reckoning
//! from a Water Linked DVL through the library's source ([`crate::formats::waterlinked::source`])
//! and drive loop ([`crate::nav::dr_driver`]).
//!
//! A live run loses nothing:
//! - track.csv (the common schema plus [`EXTRAS`]) is written and flushed row by row, so a
//!   killed process leaves a valid CSV up to its last line; the summary, GeoJSON and SVG are
//!   written when the run ends, whatever ends it: the DVL closing (`peer closed`, `peer closed
//!   mid-line`) or dropping the connection (`connection dropped`), `--duration` (`duration
//!   reached`), `--idle-timeout` without data (`idle timeout`), or SIGINT / SIGTERM
//!   (`interrupted`; a second signal exits at once with code 130). The reason is the summary's
//!   `end`;
//! - with `--reconnect` a lost stream is connected again (backoff 0.5 s doubling to 10 s, until
//!   `--reconnect-for` has passed since the last track row), each loss listed in
//!   `connection_losses`, the time without data a gap of cause "connection lost" when longer
//!   than `--max-gap`;
//! - an output folder that holds a previous run's outputs is never overwritten: the run goes
//!   to `<folder>-2`, `-3`, … unless `--force` ([`crate::report::out_dir`]);
//! - a one-line status on stderr about once a second; with `--stream json|gga` each track row
//!   on stdout too (a JSON object or an NMEA GGA sentence per line, flushed).
//!
//! The signal handlers (signal-hook) are installed here, in the binary, for the live run
//! only; the library sees an [`AtomicBool`] it polls between reads.

use crate::commands::process::{finish, StreamFormat, WaterlinkedArgs};
use crate::report::RUN_OUTPUTS;
use crate::formats::waterlinked::source::{End, EXTRAS};
use crate::math::units::{parse_option_quantity, Dim};
use crate::nav::track::TrackRow;
use crate::report::api::WaterlinkedOptions;
use crate::report::process::WlInput;
use crate::report::track_csv::TrackWriter;
use anyhow::{bail, Context, Result};
use std::io::{BufRead, BufReader, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn connect(h: &str, timeout: Duration) -> Result<TcpStream> {
    let port = crate::formats::waterlinked::DEFAULT_PORT;
    if !h.rsplit_once(':').is_some_and(|(host, p)| !host.is_empty() && p.parse::<u16>().is_ok()) {
        bail!("--tcp {h}: not a HOST:PORT address (the DVL's port is {port})");
    }
    let addrs: Vec<_> = h.to_socket_addrs().with_context(|| format!("--tcp {h}: cannot resolve the host name"))?.collect();
    let mut last_err = None;
    for ad in &addrs {
        match TcpStream::connect_timeout(ad, timeout) {
            Ok(s) => {
                // A short read timeout lets the loop check --duration, --idle-timeout and the
                // stop flag.
                s.set_read_timeout(Some(Duration::from_millis(200)))?;
                return Ok(s);
            }
            Err(e) => last_err = Some(e),
        }
    }
    bail!("--tcp {h}: cannot connect: {}", last_err.map(|e| e.to_string()).unwrap_or_else(|| "no address".into()))
}

/// The stop flag, raised by SIGINT and SIGTERM; a second signal exits at once (code 130).
fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&stop)).context("installing the signal handler")?;
        signal_hook::flag::register(sig, Arc::clone(&stop)).context("installing the signal handler")?;
    }
    Ok(stop)
}

/// The NMEA 0183 checksum: XOR of the bytes between `$` and `*`.
pub(crate) fn nmea_checksum(body: &str) -> u8 {
    body.bytes().fold(0, |a, b| a ^ b)
}

/// A track row as an NMEA GGA sentence (with CR LF): fix quality 6 (estimated, dead
/// reckoning), or 0 (invalid) inside a gap; the UTC time of day of the row's Unix time.
pub(crate) fn gga(r: &TrackRow) -> String {
    let tod = r.t.rem_euclid(86_400.0);
    let (h, m, s) = ((tod / 3600.0).floor(), ((tod % 3600.0) / 60.0).floor(), tod % 60.0);
    let angle = |x: f64, width: usize| {
        let a = x.abs();
        let deg = a.floor();
        format!("{:0width$}{:08.5}", deg as u32, (a - deg) * 60.0, width = width)
    };
    let quality = if r.status == "gap" || !r.lat_deg.is_finite() { 0 } else { 6 };
    let body = format!(
        "GPGGA,{:02}{:02}{:05.2},{},{},{},{},{quality},00,,,M,,M,,",
        h as u32,
        m as u32,
        s,
        angle(r.lat_deg, 2),
        if r.lat_deg < 0.0 { 'S' } else { 'N' },
        angle(r.lon_deg, 3),
        if r.lon_deg < 0.0 { 'W' } else { 'E' },
    );
    format!("${body}*{:02X}\r\n", nmea_checksum(&body))
}

/// A track row as one JSON line (non-finite values null).
pub(crate) fn json_line(r: &TrackRow) -> String {
    use crate::report::num;
    let v = serde_json::json!({
        "time_s": num(r.t), "lat_deg": num(r.lat_deg), "lon_deg": num(r.lon_deg),
        "east_m": num(r.east_m), "north_m": num(r.north_m),
        "sigma_east_m": num(r.sigma_east_m), "sigma_north_m": num(r.sigma_north_m),
        "heading_deg": num(r.heading_deg), "status": r.status,
    });
    v.to_string() + "\n"
}

/// `process waterlinked`.
pub(crate) fn run(a: &WaterlinkedArgs) -> Result<()> {
    let opts = WaterlinkedOptions { dr: a.dr.options(), max_attitude_age: a.max_attitude_age.clone(), max_gap: a.max_gap.clone(), scan_limit: a.scan_limit.clone() };
    let Some(h) = &a.tcp else {
        let Some(f) = &a.file else { bail!("give one of --tcp HOST:PORT or --file FILE") };
        a.out.check()?;
        let bar = crate::commands::options::bytes_bar(format!("process waterlinked {}", f.display()));
        let run = crate::report::process::waterlinked_file(f, &opts);
        bar.finish();
        let run = run?;
        let dir = a.out.dir(&run.dir_name, &RUN_OUTPUTS)?;
        return finish(&run, &dir, a.report);
    };
    let duration = a.duration.as_deref().map(|d| parse_option_quantity(d, Dim::Time, "duration")).transpose()?;
    let idle = parse_option_quantity(a.idle_timeout.as_deref().unwrap_or("10 s"), Dim::Time, "idle-timeout")?;
    let reconnect_for = parse_option_quantity(a.reconnect_for.as_deref().unwrap_or("1 min"), Dim::Time, "reconnect-for")?;
    // Checked before connecting, as the run checks them again.
    opts.dr.config()?;
    parse_option_quantity(&opts.max_attitude_age, Dim::Time, "max-attitude-age")?;
    parse_option_quantity(&opts.max_gap, Dim::Time, "max-gap")?;
    let s = connect(h, Duration::from_secs(5))?;
    eprintln!("connected to {h}");
    let stop = stop_flag()?;
    let deadline = duration.map(|d| Instant::now() + Duration::from_secs_f64(d));
    let dir_name = format!("live-{}", h.replace([':', '.', '[', ']'], "_"));
    let dir = a.out.dir(&dir_name, &RUN_OUTPUTS)?;
    // The track is written and flushed row by row while the stream runs.
    let mut w = TrackWriter::create(&dir.join("track.csv"), &EXTRAS, true)?;
    let mut stdout = std::io::stdout().lock();
    let mut stream = a.stream;
    let (mut rows, mut last_status) = (0usize, Instant::now());
    let started = Instant::now();
    // When the last track row came: --reconnect gives up --reconnect-for after it, so that a
    // peer that accepts and stays silent does not keep the run alive forever.
    let last_data = std::cell::Cell::new(Instant::now());
    let mut on_row = |r: &TrackRow| -> crate::error::Result<()> {
        last_data.set(Instant::now());
        w.write(r)?;
        rows += 1;
        if let Some(f) = stream {
            let line = match f {
                StreamFormat::Json => json_line(r),
                StreamFormat::Gga => gga(r),
            };
            if let Err(e) = stdout.write_all(line.as_bytes()).and_then(|_| stdout.flush()) {
                // The reader went away: the run goes on, its files are the record.
                eprintln!("auvnav: warning: --stream stopped: stdout: {e}");
                stream = None;
            }
        }
        if last_status.elapsed() >= Duration::from_secs(1) {
            last_status = Instant::now();
            eprintln!(
                "live {h}: {:.0} s, {rows} rows, E {:.1} N {:.1} m, σ {:.1} m, {}",
                started.elapsed().as_secs_f64(),
                r.east_m + 0.0,
                r.north_m + 0.0,
                r.sigma_east_m.hypot(r.sigma_north_m),
                r.status
            );
        }
        Ok(())
    };
    let stop_r = Arc::clone(&stop);
    let mut again = |end: &End| -> crate::error::Result<Option<Box<dyn BufRead>>> {
        let give_up = last_data.get() + Duration::from_secs_f64(reconnect_for);
        let mut wait = Duration::from_millis(500);
        eprintln!("live {h}: {}; reconnecting (until {reconnect_for} s after the last data)", end.describe());
        loop {
            let until = Instant::now() + wait;
            while Instant::now() < until {
                if stop_r.load(Ordering::SeqCst) || deadline.is_some_and(|d| Instant::now() >= d) || Instant::now() >= give_up {
                    eprintln!("live {h}: not reconnected");
                    return Ok(None);
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            match connect(h, Duration::from_secs(2)) {
                Ok(s) => {
                    eprintln!("live {h}: reconnected");
                    return Ok(Some(Box::new(BufReader::new(s))));
                }
                Err(e) => eprintln!("live {h}: {e}"),
            }
            wait = (wait * 2).min(Duration::from_secs(10));
        }
    };
    let input = WlInput {
        source: h.clone(),
        live: true,
        deadline,
        idle: Some(Duration::from_secs_f64(idle)),
        stop: Some(&stop),
        reconnect: if a.reconnect { Some(&mut again) } else { None },
        dir_name,
        on_row: &mut on_row,
    };
    let run = crate::report::process::waterlinked(&mut BufReader::new(s), input, &opts)?;
    w.finish()?;
    finish(&run, &dir, a.report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nmea_checksum_and_gga_fields_match_the_standards_example() {
        // Oracle: the GGA example of the NMEA 0183 descriptions, checksum 47.
        assert_eq!(nmea_checksum("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"), 0x47);
        let row = TrackRow {
            t: 1_700_000_000.0 + 0.25, // 22:13:20.25 UTC
            lat_deg: -(48.0 + 7.038 / 60.0),
            lon_deg: 11.0 + 31.0 / 60.0,
            east_m: 0.0,
            north_m: 0.0,
            depth_m: f64::NAN,
            v_east: 0.0,
            v_north: 0.0,
            v_up: f64::NAN,
            heading_deg: 0.0,
            pitch_deg: 0.0,
            roll_deg: 0.0,
            sigma_east_m: 1.0,
            sigma_north_m: 1.0,
            sigma_v_east: 0.1,
            sigma_v_north: 0.1,
            sigma_heading_deg: f64::NAN,
            status: "updated".into(),
            nis: 1.0,
            lag_s: 0.0,
            extras: vec![],
        };
        let s = gga(&row);
        let f: Vec<&str> = s.trim_end().split(',').collect();
        assert_eq!((f[1], f[2], f[3], f[4], f[5], f[6]), ("221320.25", "4807.03800", "S", "01131.00000", "E", "6"));
        let (body, cs) = s.trim_end().trim_start_matches('$').split_once('*').unwrap();
        assert_eq!(u8::from_str_radix(cs, 16).unwrap(), nmea_checksum(body));
        let v: serde_json::Value = serde_json::from_str(&json_line(&row)).unwrap();
        assert_eq!((v["time_s"].as_f64().unwrap(), v["status"].as_str().unwrap()), (row.t, "updated"));
    }
}
