//! Teledyne RDI PD0: the binary ensemble format of Workhorse, RiverPro, StreamPro, Pathfinder
//! and most other RDI DVLs/ADCPs, as WinRiver II and VmDas also record it.
//!
//! References: Teledyne RD Instruments, *Workhorse Commands and Output Data Format* (P/N
//! 957-6156-00, 2014), ch. "PD0 Output Format"; *ADCP Coordinate Transformation* (P/N
//! 951-6079-00, 2010); *WinRiver II Software User's Guide* (P/N 957-6231-00), appendix "NMEA
//! data in the PD0 file" (data type 0x2022).
//!
//! An ensemble is
//! ```text
//! 7F 7F | nbytes u16 | spare | n_types u8 | n_types × offset u16 | blocks … | checksum u16
//! ```
//! all little-endian, where `nbytes` counts every byte from the first 7F up to (not including)
//! the checksum, and the checksum is the sum of those bytes modulo 65536. Each data type starts
//! with its 16-bit ID at its offset and ends where the next one starts.
//!
//! The reader ([`decode`]) never fails on content: it walks the whole buffer, resynchronises on
//! the next `7F 7F` after junk or a damaged ensemble, and accounts for every byte and every
//! ensemble in [`DecodeStats`]. Only checksum-valid ensembles are decoded.

pub mod source;
pub mod transform;

use std::collections::BTreeMap;

/// Marker RDI writes for a velocity it could not measure.
pub const INVALID_VELOCITY: i16 = -32768;

/// Frame of the velocities, from bits 4–3 of the fixed leader's EX byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Frame {
    /// Beam coordinates: one velocity per beam.
    Beam,
    /// Instrument coordinates (X, Y, Z of the transducer head).
    Instrument,
    /// Ship coordinates (starboard, forward, up), corrected for heading misalignment.
    Ship,
    /// Earth coordinates (East, North, Up).
    Earth,
}

impl Frame {
    /// The frame's name in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Frame::Beam => "beam",
            Frame::Instrument => "instrument",
            Frame::Ship => "ship",
            Frame::Earth => "earth",
        }
    }
}

/// Fixed leader (ID 0x0000): the instrument's configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct FixedLeader {
    /// Firmware version.
    pub firmware_version: u8,
    /// Firmware revision.
    pub firmware_revision: u8,
    /// System configuration word (bytes 4–5).
    pub system_config: u16,
    /// Transmit frequency from the configuration word, kHz.
    pub frequency_khz: u32,
    /// Convex (true, the usual) or concave transducer head.
    pub convex: bool,
    /// Transducer facing up (true) or down.
    pub up_facing: bool,
    /// Beam angle from vertical, degrees: byte 58 where the firmware writes it, else the
    /// configuration word's 15/20/30°.
    pub beam_angle_deg: f64,
    /// Number of beams.
    pub n_beams: u8,
    /// Number of depth cells.
    pub n_cells: u8,
    /// Pings per ensemble.
    pub pings_per_ensemble: u16,
    /// Depth-cell length, m.
    pub cell_size_m: f64,
    /// Blank after transmit, m.
    pub blank_m: f64,
    /// The EX byte as recorded.
    pub coord_transform: u8,
    /// The coordinate frame of the velocities.
    pub frame: Frame,
    /// EX bit 2: pitch and roll were applied to the velocities.
    pub tilts_used: bool,
    /// EX bit 1: three-beam solutions allowed.
    pub three_beam_allowed: bool,
    /// EX bit 0: bin mapping.
    pub bin_mapping: bool,
    /// EA, degrees: rotation of beam 3 from the ship's forward axis.
    pub heading_alignment_deg: f64,
    /// EB, degrees: heading bias (magnetic declination) the instrument adds to its compass.
    pub heading_bias_deg: f64,
    /// Sensor source bits (where heading, pitch, roll, … come from).
    pub sensor_source: u8,
    /// Sensors-available bits.
    pub sensors_available: u8,
    /// Distance to the middle of the first depth cell, m.
    pub bin1_distance_m: f64,
    /// Instrument serial number (firmware ≥ 16.27 writes it).
    pub serial_number: Option<u32>,
}

/// Instrument clock time as recorded (local time of the instrument, no zone).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct ClockTime {
    /// Year (four digits).
    pub year: i32,
    /// Month, 1 … 12.
    pub month: u8,
    /// Day of the month.
    pub day: u8,
    /// Hour.
    pub hour: u8,
    /// Minute.
    pub minute: u8,
    /// Second.
    pub second: u8,
    /// Hundredths of a second.
    pub hundredths: u8,
}

impl ClockTime {
    /// True when every field is in its calendar range.
    pub fn is_valid(&self) -> bool {
        (1..=12).contains(&self.month)
            && self.day >= 1
            && self.day <= days_in_month(self.year, self.month)
            && self.hour < 24
            && self.minute < 60
            && self.second < 61
            && self.hundredths < 100
    }
    /// Seconds since 1970-01-01T00:00:00 of the same clock (no leap seconds).
    pub fn epoch_seconds(&self) -> f64 {
        let days = days_from_civil(self.year, self.month as u32, self.day as u32);
        days as f64 * 86400.0
            + self.hour as f64 * 3600.0
            + self.minute as f64 * 60.0
            + self.second as f64
            + self.hundredths as f64 * 0.01
    }
    /// ISO 8601, `YYYY-MM-DDThh:mm:ss.ss`.
    pub fn iso(&self) -> String {
        format!(
            "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}.{:02}",
            self.year, self.month, self.day, self.hour, self.minute, self.second, self.hundredths
        )
    }
}

fn is_leap(y: i32) -> bool {
    (y % 4 == 0 && y % 100 != 0) || y % 400 == 0
}

fn days_in_month(y: i32, m: u8) -> u8 {
    match m {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 if is_leap(y) => 29,
        2 => 28,
        _ => 0,
    }
}

/// Days from 1970-01-01 to the proleptic Gregorian date y-m-d (H. Hinnant, "chrono-compatible
/// low-level date algorithms", days_from_civil).
pub fn days_from_civil(y: i32, m: u32, d: u32) -> i64 {
    let y = if m <= 2 { y as i64 - 1 } else { y as i64 };
    let era = if y >= 0 { y } else { y - 399 } / 400;
    let yoe = y - era * 400;
    let mp = (m as i64 + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d as i64 - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146097 + doe - 719468
}

/// ISO 8601 text of seconds since 1970 (millisecond resolution), the inverse of
/// [`ClockTime::epoch_seconds`].
pub fn iso_from_epoch(t: f64) -> String {
    let ms_total = (t * 1000.0).round() as i64;
    let days = ms_total.div_euclid(86_400_000);
    let ms = ms_total.rem_euclid(86_400_000);
    // civil_from_days (Hinnant).
    let z = days + 719468;
    let era = if z >= 0 { z } else { z - 146096 } / 146097;
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    format!(
        "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}.{:03}",
        y,
        m,
        d,
        ms / 3_600_000,
        ms / 60_000 % 60,
        ms / 1000 % 60,
        ms % 1000
    )
}

/// Variable leader (ID 0x0080): what changes ping to ping.
#[derive(Debug, Clone, PartialEq)]
pub struct VariableLeader {
    /// Ensemble number including the roll-over byte (byte 11).
    pub ensemble_number: u32,
    /// The ensemble's real-time clock.
    pub time: ClockTime,
    /// Built-in test result (0 = no fault).
    pub bit_result: u16,
    /// Speed of sound, m/s.
    pub speed_of_sound_mps: f64,
    /// Depth of transducer (ED), m.
    pub depth_m: f64,
    /// Heading, degrees.
    pub heading_deg: f64,
    /// Pitch, degrees.
    pub pitch_deg: f64,
    /// Roll, degrees.
    pub roll_deg: f64,
    /// Salinity (ES), parts per thousand.
    pub salinity_ppt: f64,
    /// Water temperature, °C.
    pub temperature_c: f64,
    /// Pressure, Pa (firmware ≥ 8.13 writes it; deca-pascals in the file).
    pub pressure_pa: Option<f64>,
}

/// Bottom track (ID 0x0600): the DVL's velocity over ground, per beam or transformed.
#[derive(Debug, Clone, PartialEq)]
pub struct BottomTrack {
    /// Velocities as recorded (mm/s), in the fixed leader's frame; [`INVALID_VELOCITY`] where
    /// the instrument had no solution. Bottom relative to the instrument: vehicle = −this.
    pub velocity_raw: [i16; 4],
    /// Range to the bottom per beam, m (LSB word + MSB byte where the firmware writes it);
    /// 0 where there was no detection.
    pub range_m: [f64; 4],
    /// Bottom-track correlation per beam (0 … 255).
    pub correlation: [u8; 4],
    /// Bottom-track evaluation amplitude per beam.
    pub amplitude: [u8; 4],
    /// Bottom-track percent good per beam.
    pub percent_good: [u8; 4],
}

impl BottomTrack {
    /// Velocity of beam/axis `i` in m/s, `None` where invalid.
    pub fn velocity_mps(&self, i: usize) -> Option<f64> {
        let v = self.velocity_raw[i];
        (v != INVALID_VELOCITY).then_some(v as f64 * 1e-3)
    }
}

/// One GPS position (GGA) written into the ensemble by WinRiver II (data type 0x2022).
#[derive(Debug, Clone, PartialEq)]
pub struct GpsFix {
    /// UTC time of day of the fix, s.
    pub utc_seconds_of_day: f64,
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// GGA fix quality (0 = invalid, 1 = GPS, 2 = DGPS, 4/5 = RTK).
    pub quality: u8,
    /// Satellites in use.
    pub n_satellites: u8,
    /// Horizontal dilution of precision.
    pub hdop: f64,
    /// Altitude above the geoid, m.
    pub altitude_m: f64,
    /// Seconds from the sentence's arrival to the ensemble's time (positive = before it), as
    /// WinRiver II records it: the fix arrived at instrument time `t_ensemble − delta_s`.
    pub delta_s: f64,
}

/// One GPS velocity (VTG) from a 0x2022 block.
#[derive(Debug, Clone, PartialEq)]
pub struct GpsVelocity {
    /// Course over ground, degrees true.
    pub course_true_deg: f64,
    /// Speed over ground, m/s.
    pub speed_mps: f64,
    /// Time since the ensemble's time, s.
    pub delta_s: f64,
}

/// A decoded, checksum-valid ensemble.
#[derive(Debug, Clone, PartialEq)]
pub struct Ensemble {
    /// Byte offset of its first 7F in the file.
    pub offset: usize,
    /// Its length in bytes, checksum included (nbytes + 2).
    pub size: usize,
    /// The fixed leader.
    pub fixed: FixedLeader,
    /// The variable leader.
    pub variable: VariableLeader,
    /// The bottom track, when the ensemble has one.
    pub bottom_track: Option<BottomTrack>,
    /// GPS position fixes (NMEA GGA) in the ensemble.
    pub gga: Vec<GpsFix>,
    /// GPS velocities (NMEA VTG) in the ensemble.
    pub vtg: Vec<GpsVelocity>,
}

/// The incomplete ensemble at the end of a buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Truncation {
    /// Byte offset of its header.
    pub offset: usize,
    /// Bytes the header announces (nbytes + 2 for the checksum).
    pub needed: usize,
    /// Bytes present from the header to the end of the buffer.
    pub available: usize,
}

/// Accounting of everything the reader met.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct DecodeStats {
    /// Bytes read.
    pub bytes_total: usize,
    /// Bytes outside every checksum-valid ensemble (junk, false headers, damaged ensembles,
    /// the truncated tail).
    pub bytes_skipped: usize,
    /// Checksum-valid ensembles decoded.
    pub ensembles: usize,
    /// Candidate ensembles rejected, by reason. A candidate is a `7F 7F` whose header is
    /// self-consistent (type count and offsets fit the byte count); `7F 7F` pairs that are not
    /// are junk, counted in `false_headers`.
    pub rejected: BTreeMap<String, usize>,
    /// `7F 7F` pairs in junk whose header is not self-consistent.
    pub false_headers: usize,
    /// Occurrences of each data-type ID in checksum-valid ensembles.
    pub data_types: BTreeMap<u16, usize>,
    /// Occurrences of IDs this reader does not interpret (skipped; also in `data_types`).
    pub unknown_types: BTreeMap<u16, usize>,
    /// Per rejected candidate: (byte offset, reason), in file order; the first
    /// [`KEEP_REJECTIONS`] of them.
    pub rejections: Vec<(usize, String)>,
    /// The truncated tail, if the buffer ends inside an ensemble.
    pub truncated: Option<Truncation>,
    /// GGA sentences in decoded ensembles that gave no fix, by reason (`GGA checksum
    /// mismatch`, `GGA without a fix`, `GGA not decodable`, `binary GGA not decodable or
    /// without a fix`): every sentence is either a fix or counted here.
    pub gga_rejected: BTreeMap<String, usize>,
}

impl DecodeStats {
    /// Candidate ensembles met: decoded + rejected + a truncated tail.
    pub fn candidates(&self) -> usize {
        self.ensembles + self.rejected.values().sum::<usize>() + usize::from(self.truncated.is_some())
    }
    fn reject(&mut self, offset: usize, reason: &str) {
        *self.rejected.entry(reason.to_string()).or_default() += 1;
        if self.rejections.len() < KEEP_REJECTIONS {
            self.rejections.push((offset, reason.to_string()));
        }
    }
}

/// A whole decoded buffer.
#[derive(Debug, Clone, PartialEq)]
pub struct Pd0 {
    /// The decoded ensembles, in file order.
    pub ensembles: Vec<Ensemble>,
    /// What the reader met.
    pub stats: DecodeStats,
}

/// IDs this reader interprets or deliberately skips as profile data it does not need. Profile
/// blocks (velocity, correlation, echo intensity, percent good, status, surface layer) are
/// known but not decoded: navigation uses bottom track only.
fn is_known(id: u16) -> bool {
    matches!(
        id,
        0x0000 | 0x0080 | 0x0600 | 0x2000 | 0x2022 | 0x2101 | 0x2102
            | 0x0100 | 0x0200 | 0x0300 | 0x0400 | 0x0500
            | 0x0010 | 0x0110 | 0x0210 | 0x0310 | 0x0410 | 0x0510
    )
}

#[inline]
fn u16_at(b: &[u8], i: usize) -> Option<u16> {
    Some(u16::from_le_bytes(b.get(i..i + 2)?.try_into().ok()?))
}
#[inline]
fn i16_at(b: &[u8], i: usize) -> Option<i16> {
    Some(i16::from_le_bytes(b.get(i..i + 2)?.try_into().ok()?))
}
#[inline]
fn u32_at(b: &[u8], i: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(i..i + 4)?.try_into().ok()?))
}
#[inline]
fn f32_at(b: &[u8], i: usize) -> Option<f64> {
    Some(f32::from_le_bytes(b.get(i..i + 4)?.try_into().ok()?) as f64)
}
#[inline]
fn f64_at(b: &[u8], i: usize) -> Option<f64> {
    Some(f64::from_le_bytes(b.get(i..i + 8)?.try_into().ok()?))
}

/// Smallest possible ensemble: header with one type (8 bytes) + one 2-byte ID.
const MIN_NBYTES: usize = 10;

/// Header check without the checksum: does this `7F 7F` announce a plausible ensemble?
/// Returns the data-type offsets when it does.
fn header_offsets(buf: &[u8], pos: usize, nbytes: usize) -> Option<Vec<usize>> {
    let n_types = *buf.get(pos + 5)? as usize;
    let table_end = 6 + 2 * n_types;
    if n_types == 0 || nbytes < MIN_NBYTES || table_end + 2 > nbytes {
        return None;
    }
    let mut offs = Vec::with_capacity(n_types);
    let mut prev = table_end - 1;
    for k in 0..n_types {
        let o = u16_at(buf, pos + 6 + 2 * k)? as usize;
        // Offsets increase and each block has at least its 2-byte ID inside nbytes.
        if o <= prev || o + 2 > nbytes {
            return None;
        }
        prev = o + 1;
        offs.push(o);
    }
    Some(offs)
}

/// For a header that runs past the end of the buffer: is the part that is there consistent
/// (what [`header_offsets`] checks, on the offsets present)? Then it is a truncated ensemble.
fn header_prefix_plausible(buf: &[u8], pos: usize, nbytes: usize) -> bool {
    let Some(&n_types) = buf.get(pos + 5) else {
        // Only "7F 7F nbytes" left: nothing contradicts an ensemble.
        return nbytes >= MIN_NBYTES;
    };
    let n_types = n_types as usize;
    let table_end = 6 + 2 * n_types;
    if n_types == 0 || nbytes < MIN_NBYTES || table_end + 2 > nbytes {
        return false;
    }
    let mut prev = table_end - 1;
    for k in 0..n_types {
        let Some(o) = u16_at(buf, pos + 6 + 2 * k) else { break };
        let o = o as usize;
        if o <= prev || o + 2 > nbytes {
            return false;
        }
        prev = o + 1;
    }
    true
}

fn checksum(bytes: &[u8]) -> u16 {
    bytes.iter().fold(0u16, |s, &b| s.wrapping_add(b as u16))
}

/// Decode every checksum-valid ensemble in `buf` (no scan limit: a buffer is already in
/// memory). [`Reader`] does the same from a stream in bounded memory.
pub fn decode(buf: &[u8]) -> Pd0 {
    match Reader::new(buf, None).read_all() {
        Ok(p) => p,
        Err(_) => unreachable!("without a scan limit the reader of a slice cannot fail"),
    }
}

/// Rejections listed one by one in [`DecodeStats::rejections`] (all are counted in
/// [`DecodeStats::rejected`]): the list stays bounded on an endless damaged stream.
pub const KEEP_REJECTIONS: usize = 10_000;

/// Default scan limit of [`Reader`]: bytes read without finding a checksum-valid ensemble
/// before the reader gives up (16 MiB; a real ensemble is at most 65 537 bytes).
pub const DEFAULT_SCAN_LIMIT: u64 = 16 << 20;

/// Largest ensemble: `nbytes` (u16) + the 2-byte checksum.
const MAX_ENSEMBLE: usize = 0xFFFF + 2;

/// Bytes the reader asks the stream for at a time.
const CHUNK: usize = 64 << 10;

/// A streaming PD0 decoder: ensembles in file order from any [`std::io::Read`], in bounded
/// memory (a window of at most two ensembles' worth of bytes, about 200 KiB, whatever the
/// stream's length), with the same accounting as [`decode`].
///
/// The scan limit bounds the work on a stream that is not PD0 (`/dev/zero`, random bytes, a
/// FIFO or socket of junk): when that many bytes pass without a checksum-valid ensemble —
/// at the start, or after the last valid one — the reader stops with an error naming the
/// byte offset where the junk began. `None` reads to the end whatever it holds.
pub struct Reader<R> {
    src: R,
    buf: Vec<u8>,
    /// File offset of `buf[0]`.
    base: u64,
    /// Position in `buf`.
    pos: usize,
    eof: bool,
    stats: DecodeStats,
    covered: u64,
    pending_trunc: Option<Truncation>,
    /// File offset just after the last valid ensemble (0 before the first).
    last_good_end: u64,
    scan_limit: Option<u64>,
}

impl<R: std::io::Read> Reader<R> {
    /// A reader of `src` with the given scan limit (bytes without a valid ensemble).
    pub fn new(src: R, scan_limit: Option<u64>) -> Reader<R> {
        Reader {
            src,
            buf: Vec::new(),
            base: 0,
            pos: 0,
            eof: false,
            stats: DecodeStats::default(),
            covered: 0,
            pending_trunc: None,
            last_good_end: 0,
            scan_limit,
        }
    }

    /// What the reader met so far (complete once [`Self::next_ensemble`] returned `None`).
    pub fn stats(&self) -> &DecodeStats {
        &self.stats
    }

    /// Keep at least [`MAX_ENSEMBLE`] bytes after `pos` in the window unless the stream ended.
    fn fill(&mut self) -> crate::error::Result<()> {
        if self.eof || self.buf.len() - self.pos >= MAX_ENSEMBLE {
            return Ok(());
        }
        // Drop what lies before `pos`: nothing behind it is looked at again.
        self.buf.drain(..self.pos);
        self.base += self.pos as u64;
        self.pos = 0;
        while !self.eof && self.buf.len() < MAX_ENSEMBLE {
            let n = self.buf.len();
            self.buf.resize(n + CHUNK, 0);
            match self.src.read(&mut self.buf[n..]) {
                Ok(0) => {
                    self.buf.truncate(n);
                    self.eof = true;
                }
                Ok(k) => {
                    self.buf.truncate(n + k);
                    self.stats.bytes_total += k;
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => self.buf.truncate(n),
                Err(e) => {
                    self.buf.truncate(n);
                    return Err(crate::error::Error::Parse {
                        what: "PD0 stream".into(),
                        line: None,
                        message: format!("read error at byte {}: {e}", self.base + n as u64),
                    });
                }
            }
        }
        Ok(())
    }

    fn check_scan_limit(&self) -> crate::error::Result<()> {
        let at = self.base + self.pos as u64;
        match self.scan_limit {
            Some(lim) if at - self.last_good_end > lim => Err(crate::error::Error::Parse {
                what: "PD0 stream".into(),
                line: None,
                message: if self.stats.ensembles == 0 {
                    format!("no checksum-valid PD0 ensemble in the first {lim} bytes (the scan limit; byte 0 to {at}): not a PD0 stream")
                } else {
                    format!(
                        "no checksum-valid PD0 ensemble in the {lim} bytes (the scan limit) from byte {} (after the last valid one) to byte {at}: reading stopped",
                        self.last_good_end
                    )
                },
            }),
            _ => Ok(()),
        }
    }

    /// The next checksum-valid ensemble, `None` at the end of the stream.
    pub fn next_ensemble(&mut self) -> crate::error::Result<Option<Ensemble>> {
        loop {
            self.fill()?;
            let (buf, pos) = (&self.buf[..], self.pos);
            if pos + 1 >= buf.len() {
                return Ok(self.finish());
            }
            let abs = self.base + pos as u64;
            if abs & 0xFFFF == 0 {
                self.check_scan_limit()?;
            }
            if !(buf[pos] == 0x7F && buf[pos + 1] == 0x7F) {
                self.pos += 1;
                continue;
            }
            let Some(nbytes) = u16_at(buf, pos + 2).map(|n| n as usize) else {
                // "7F 7F" in the last 2–3 bytes: a header cut short.
                self.pending_trunc.get_or_insert(Truncation { offset: abs as usize, needed: 4, available: buf.len() - pos });
                self.pos = buf.len();
                return Ok(self.finish());
            };
            let avail = buf.len() - pos;
            if nbytes + 2 > avail {
                // Runs past the end (the window holds a whole ensemble unless the stream
                // ended). Plausible header → remember as a possible truncated tail. Only the
                // first such header can be the truncated tail; later ones lie inside it.
                if header_prefix_plausible(buf, pos, nbytes) && self.pending_trunc.is_none() {
                    self.pending_trunc = Some(Truncation { offset: abs as usize, needed: nbytes + 2, available: avail });
                } else {
                    self.stats.false_headers += 1;
                }
                self.pos += 1;
                continue;
            }
            let Some(offsets) = header_offsets(buf, pos, nbytes) else {
                self.stats.false_headers += 1;
                self.pos += 1;
                continue;
            };
            let want = u16_at(buf, pos + nbytes).unwrap_or(0);
            if checksum(&buf[pos..pos + nbytes]) != want {
                self.stats.reject(abs as usize, "bad checksum");
                self.pos += 1;
                continue;
            }
            // A valid ensemble: any earlier over-long header was a false start.
            if self.pending_trunc.take().is_some() {
                self.stats.false_headers += 1;
            }
            let decoded = decode_ensemble(&buf[pos..pos + nbytes], &offsets, abs as usize, &mut self.stats);
            self.pos += nbytes + 2;
            match decoded {
                Ok(e) => {
                    self.stats.ensembles += 1;
                    self.covered += (nbytes + 2) as u64;
                    self.last_good_end = abs + (nbytes + 2) as u64;
                    return Ok(Some(e));
                }
                Err(reason) => self.stats.reject(abs as usize, reason),
            }
        }
    }

    fn finish(&mut self) -> Option<Ensemble> {
        self.stats.truncated = self.pending_trunc;
        self.stats.bytes_skipped = self.stats.bytes_total - self.covered as usize;
        None
    }

    /// Every remaining ensemble and the accounting.
    pub fn read_all(mut self) -> crate::error::Result<Pd0> {
        let mut ensembles = Vec::new();
        while let Some(e) = self.next_ensemble()? {
            ensembles.push(e);
        }
        Ok(Pd0 { ensembles, stats: self.stats })
    }
}

/// Read and decode a PD0 file (or FIFO, or device) in bounded memory with `scan_limit`
/// ([`Reader`]). An unreadable file, a stream with no checksum-valid ensemble in the scan
/// limit, or a file without a single checksum-valid ensemble is an error naming the file and
/// the byte offset.
pub fn read_path(path: &std::path::Path, scan_limit: Option<u64>) -> crate::error::Result<Pd0> {
    use crate::error::ResultExt;
    let name = path.display().to_string();
    let f = std::fs::File::open(path).map_err(|e| crate::error::Error::io("read PD0 file", path, e))?;
    // A folder opens on Linux and fails on the first read: name it as the file error it is.
    if f.metadata().is_ok_and(|m| m.is_dir()) {
        return Err(crate::error::Error::io("read PD0 file", path, std::io::Error::from_raw_os_error(libc::EISDIR)));
    }
    let p = Reader::new(crate::formats::progress::counting(f), scan_limit).read_all().with_context(|| format!("in PD0 file {name}"))?;
    if p.ensembles.is_empty() {
        return Err(no_ensemble_error(&name, &p.stats));
    }
    Ok(p)
}

/// The error of a file read to its end without a checksum-valid ensemble (`name` is the file,
/// `s` the reader's accounting): why, with the byte offset of the first rejection or of the
/// truncated ensemble.
pub fn no_ensemble_error(name: &str, s: &DecodeStats) -> crate::error::Error {
    let total = s.bytes_total;
    let why = match (total, s.truncated, s.rejections.first()) {
        (0, _, _) => "the file is empty".to_string(),
        (_, _, Some((off, reason))) => format!("first candidate rejected at byte {off}: {reason}"),
        (_, Some(t), _) => format!("only a truncated ensemble at byte {} ({} of {} bytes)", t.offset, t.available, t.needed),
        _ => "no 7F 7F ensemble header found".to_string(),
    };
    crate::error::Error::Parse {
        what: name.to_string(),
        line: None,
        message: format!("{name}: no checksum-valid PD0 ensemble in {total} bytes ({why})"),
    }
}

/// Decode the blocks of one checksum-valid ensemble (`e` = its `nbytes` bytes).
fn decode_ensemble(
    e: &[u8],
    offsets: &[usize],
    file_offset: usize,
    stats: &mut DecodeStats,
) -> Result<Ensemble, &'static str> {
    let mut fixed = None;
    let mut variable_raw: Option<&[u8]> = None;
    let mut bt_raw: Option<&[u8]> = None;
    let mut nmea_blocks: Vec<&[u8]> = Vec::new();
    let mut text_blocks: Vec<&[u8]> = Vec::new();
    let mut vmdas: Option<&[u8]> = None;
    let mut ids = Vec::with_capacity(offsets.len());
    for (k, &o) in offsets.iter().enumerate() {
        let end = offsets.get(k + 1).copied().unwrap_or(e.len());
        let block = &e[o..end];
        let id = u16_at(block, 0).ok_or("data type shorter than its ID")?;
        ids.push(id);
        match id {
            0x0000 => fixed = Some(decode_fixed(block).ok_or("fixed leader too short")?),
            0x0080 => variable_raw = Some(block),
            0x0600 => bt_raw = Some(block),
            0x2022 => nmea_blocks.push(block),
            0x2101 | 0x2102 => text_blocks.push(block),
            0x2000 => vmdas = Some(block),
            _ => {}
        }
    }
    let fixed = fixed.ok_or("no fixed leader")?;
    // RDI instruments have 3, 4 or 5 (4 slanted + 1 vertical) beams; a fixed leader claiming
    // 0 or more than 5 is damaged, and decoding its bottom track as 4-beam would invent data.
    if fixed.n_beams == 0 || fixed.n_beams > 5 {
        return Err("fixed leader beam count out of range (not 1 to 5)");
    }
    let variable = decode_variable(variable_raw.ok_or("no variable leader")?, &fixed).ok_or("variable leader too short")?;
    if !variable.time.is_valid() {
        return Err("invalid clock time");
    }
    let bottom_track = match bt_raw {
        Some(b) => Some(decode_bottom_track(b).ok_or("bottom track too short")?),
        None => None,
    };
    let mut gga = Vec::new();
    let mut vtg = Vec::new();
    for b in nmea_blocks {
        decode_nmea_block(b, &mut gga, &mut vtg, &mut stats.gga_rejected);
    }
    // WinRiver (I) text blocks repeat what a 0x2022 block of the same ensemble may already
    // hold: keep a text fix only when no fix of the same time of day is there.
    for b in text_blocks {
        decode_text_block(b, &mut gga, &mut vtg, &mut stats.gga_rejected);
    }
    if let Some(f) = vmdas.and_then(decode_vmdas) {
        gga.push(f);
    }
    // Count types only for ensembles that are kept, so the counts describe the decoded data.
    for id in ids {
        *stats.data_types.entry(id).or_default() += 1;
        if !is_known(id) {
            *stats.unknown_types.entry(id).or_default() += 1;
        }
    }
    Ok(Ensemble { offset: file_offset, size: e.len() + 2, fixed, variable, bottom_track, gga, vtg })
}

fn decode_fixed(b: &[u8]) -> Option<FixedLeader> {
    // Bytes 0–41 exist in every firmware (Workhorse manual, Table 33).
    if b.len() < 42 {
        return None;
    }
    let ver = b[2];
    let rev = b[3];
    let cfg = u16_at(b, 4)?;
    let lsb = cfg as u8;
    let msb = (cfg >> 8) as u8;
    let frequency_khz = [75, 150, 300, 600, 1200, 2400, 38, 0][(lsb & 7) as usize];
    let cfg_angle = [15.0, 20.0, 30.0, 0.0][(msb & 3) as usize];
    let ex = b[25];
    let fw = ver as f64 + rev as f64 / 100.0;
    // Firmware ≥ 16.27 appends the serial number (54–57) and the beam angle (58).
    let (serial_number, fl_angle) = if fw >= 16.27 && b.len() >= 59 {
        (u32_at(b, 54), Some(b[58] as f64).filter(|&a| a > 0.0 && a < 90.0))
    } else {
        (None, None)
    };
    Some(FixedLeader {
        firmware_version: ver,
        firmware_revision: rev,
        system_config: cfg,
        frequency_khz,
        convex: lsb & 0x08 != 0,
        up_facing: lsb & 0x80 != 0,
        beam_angle_deg: fl_angle.unwrap_or(cfg_angle),
        n_beams: b[8],
        n_cells: b[9],
        pings_per_ensemble: u16_at(b, 10)?,
        cell_size_m: u16_at(b, 12)? as f64 * 0.01,
        blank_m: u16_at(b, 14)? as f64 * 0.01,
        coord_transform: ex,
        frame: [Frame::Beam, Frame::Instrument, Frame::Ship, Frame::Earth][((ex >> 3) & 3) as usize],
        tilts_used: ex & 0x04 != 0,
        three_beam_allowed: ex & 0x02 != 0,
        bin_mapping: ex & 0x01 != 0,
        heading_alignment_deg: i16_at(b, 26)? as f64 * 0.01,
        heading_bias_deg: i16_at(b, 28)? as f64 * 0.01,
        sensor_source: b[30],
        sensors_available: b[31],
        bin1_distance_m: u16_at(b, 32)? as f64 * 0.01,
        serial_number,
    })
}

fn decode_variable(b: &[u8], fixed: &FixedLeader) -> Option<VariableLeader> {
    // Bytes 0–33 hold everything navigation needs.
    if b.len() < 34 {
        return None;
    }
    let fw = fixed.firmware_version as f64 + fixed.firmware_revision as f64 / 100.0;
    // Two-digit year (bytes 4–10); firmware ≥ 16.05 repeats the clock with its century at
    // 57–64 ("Y2K RTC"). Without it, years 80–99 are 19xx.
    let yy = b[4] as i32;
    let mut time = ClockTime {
        year: if yy < 80 { 2000 + yy } else { 1900 + yy },
        month: b[5],
        day: b[6],
        hour: b[7],
        minute: b[8],
        second: b[9],
        hundredths: b[10],
    };
    if fw >= 16.05 && b.len() >= 65 && b[57] >= 19 {
        let y2k = ClockTime {
            year: b[57] as i32 * 100 + b[58] as i32,
            month: b[59],
            day: b[60],
            hour: b[61],
            minute: b[62],
            second: b[63],
            hundredths: b[64],
        };
        if y2k.is_valid() {
            time = y2k;
        }
    }
    let pressure_pa = if fw >= 8.13 && b.len() >= 52 { u32_at(b, 48).map(|p| p as f64 * 10.0) } else { None };
    Some(VariableLeader {
        ensemble_number: u16_at(b, 2)? as u32 + ((b[11] as u32) << 16),
        time,
        bit_result: u16_at(b, 12)?,
        speed_of_sound_mps: u16_at(b, 14)? as f64,
        depth_m: u16_at(b, 16)? as f64 * 0.1,
        heading_deg: u16_at(b, 18)? as f64 * 0.01,
        pitch_deg: i16_at(b, 20)? as f64 * 0.01,
        roll_deg: i16_at(b, 22)? as f64 * 0.01,
        salinity_ppt: u16_at(b, 24)? as f64,
        temperature_c: i16_at(b, 26)? as f64 * 0.01,
        pressure_pa,
    })
}

fn decode_bottom_track(b: &[u8]) -> Option<BottomTrack> {
    // Bytes 0–43: configuration, then per beam range (16), velocity (24), correlation (32),
    // evaluation amplitude (36), percent good (40).
    if b.len() < 44 {
        return None;
    }
    let mut bt = BottomTrack {
        velocity_raw: [0; 4],
        range_m: [0.0; 4],
        correlation: [0; 4],
        amplitude: [0; 4],
        percent_good: [0; 4],
    };
    // Range MSB bytes at 77–80 (Workhorse manual Table 45): range = LSB word + 65536 × MSB, cm.
    let has_msb = b.len() >= 81;
    for i in 0..4 {
        let msb = if has_msb { b[77 + i] as f64 * 65536.0 } else { 0.0 };
        bt.range_m[i] = (u16_at(b, 16 + 2 * i)? as f64 + msb) * 0.01;
        bt.velocity_raw[i] = i16_at(b, 24 + 2 * i)?;
        bt.correlation[i] = b[32 + i];
        bt.amplitude[i] = b[36 + i];
        bt.percent_good[i] = b[40 + i];
    }
    Some(bt)
}

/// A WinRiver II NMEA block (0x2022): ID, specific ID, size, delta time (f64), payload.
/// Specific IDs 4/5 carry the NMEA sentence as text; 104/105 carry TRDI's binary rewrite of
/// it (WinRiver II User's Guide). Blocks that do not parse add nothing (an empty sentence is
/// common when the receiver has no fix).
fn decode_nmea_block(b: &[u8], gga: &mut Vec<GpsFix>, vtg: &mut Vec<GpsVelocity>, rejected: &mut BTreeMap<String, usize>) {
    let (Some(spid), Some(size), Some(delta)) = (u16_at(b, 2), u16_at(b, 4), f64_at(b, 6)) else {
        return;
    };
    let Some(p) = b.get(14..(14 + size as usize).min(b.len())) else { return };
    if !delta.is_finite() {
        return;
    }
    match spid {
        4 => match parse_gga_text(p, delta) {
            Some(f) => gga.push(f),
            None => *rejected.entry(gga_text_reason(p).into()).or_default() += 1,
        },
        5 => {
            if let Some(v) = parse_vtg_text(p, delta) {
                vtg.push(v)
            }
        }
        104 => match parse_gga_binary(p, delta) {
            Some(f) => gga.push(f),
            None => *rejected.entry("binary GGA not decodable or without a fix".into()).or_default() += 1,
        },
        105 => {
            if let Some(v) = parse_vtg_binary(p, delta) {
                vtg.push(v)
            }
        }
        _ => {}
    }
}

/// A WinRiver (I) NMEA text block: ID 0x2101 (GGA) or 0x2102 (VTG), a u16 text length, then
/// the sentence. No delta time is recorded (taken as 0: the sentence is as old as the ping).
fn decode_text_block(b: &[u8], gga: &mut Vec<GpsFix>, vtg: &mut Vec<GpsVelocity>, rejected: &mut BTreeMap<String, usize>) {
    let (Some(id), Some(len)) = (u16_at(b, 0), u16_at(b, 2)) else { return };
    let Some(text) = b.get(4..(4 + len as usize).min(b.len())) else { return };
    match id {
        0x2101 => match parse_gga_text(text, 0.0) {
            Some(f) => {
                if !gga.iter().any(|g| (g.utc_seconds_of_day - f.utc_seconds_of_day).abs() < 1e-3) {
                    gga.push(f);
                }
            }
            None => *rejected.entry(gga_text_reason(text).into()).or_default() += 1,
        },
        _ => {
            if let Some(v) = parse_vtg_text(text, 0.0) {
                if vtg.is_empty() {
                    vtg.push(v);
                }
            }
        }
    }
}

/// VmDas navigation block (0x2000; VmDas User's Guide, "ENR/ENS/ENX navigation data"): UTC
/// date (day, month, u16 year) at 2–5, UTC time of the first fix since the previous ping
/// (u32, 1e-4 s) at 6, PC clock offset at 10, first fix lat/lon at 14/18, time of the last fix
/// before this ping at 22, its lat/lon at 26/30, as i32 binary angles (deg = x · 180 / 2³¹).
/// The last fix is kept; VmDas records no arrival delay, so it is taken as the ping's time
/// (delta 0). A zero position means no fix.
fn decode_vmdas(b: &[u8]) -> Option<GpsFix> {
    const BAM32: f64 = 180.0 / 2147483648.0;
    let t = u32_at(b, 22)? as f64 * 1e-4;
    let lat_raw = u32_at(b, 26)? as i32;
    let lon_raw = u32_at(b, 30)? as i32;
    if lat_raw == 0 && lon_raw == 0 || !(0.0..86401.0).contains(&t) {
        return None;
    }
    finite_fix(GpsFix {
        utc_seconds_of_day: t,
        lat_deg: lat_raw as f64 * BAM32,
        lon_deg: lon_raw as f64 * BAM32,
        quality: 1,
        n_satellites: 0,
        hdop: f64::NAN,
        altitude_m: f64::NAN,
        delta_s: 0.0,
    })
}

/// "hhmmss.ss" → seconds of day.
fn hms(t: &str) -> Option<f64> {
    let t = t.trim_matches(char::from(0)).trim();
    if t.len() < 6 || !t.is_ascii() {
        return None;
    }
    let h: f64 = t[0..2].parse().ok()?;
    let m: f64 = t[2..4].parse().ok()?;
    let s: f64 = t[4..].parse().ok()?;
    (h < 24.0 && m < 60.0 && (0.0..61.0).contains(&s)).then_some(h * 3600.0 + m * 60.0 + s)
}

fn finite_fix(f: GpsFix) -> Option<GpsFix> {
    let ok = f.lat_deg.is_finite()
        && f.lon_deg.is_finite()
        && f.lat_deg.abs() <= 90.0
        && f.lon_deg.abs() <= 180.0
        && f.quality > 0;
    ok.then_some(f)
}

/// TRDI's binary GGA: char[7] "$GPGGA", char[10] "hhmmss.ss", f64 lat, char N/S, f64 lon,
/// char E/W, u8 quality, u8 satellites, f32 HDOP, f32 altitude, char 'M', f32 geoid, char 'M',
/// f32 DGPS age, u16 station: 57 bytes.
fn parse_gga_binary(p: &[u8], delta: f64) -> Option<GpsFix> {
    if p.len() < 57 || !p.starts_with(b"$") || &p[3..6] != b"GGA" {
        return None;
    }
    let t = std::str::from_utf8(&p[7..17]).ok()?;
    let mut lat = f64_at(p, 17)?;
    if p[25] == b'S' {
        lat = -lat;
    }
    let mut lon = f64_at(p, 26)?;
    if p[34] == b'W' {
        lon = -lon;
    }
    finite_fix(GpsFix {
        utc_seconds_of_day: hms(t)?,
        lat_deg: lat,
        lon_deg: lon,
        quality: p[35],
        n_satellites: p[36],
        hdop: f32_at(p, 37)?,
        altitude_m: f32_at(p, 41)?,
        delta_s: delta,
    })
}

/// TRDI's binary VTG: char[7] "$GPVTG", f32 true course, 'T', f32 magnetic course, 'M',
/// f32 speed kn, 'N', f32 speed km/h, 'K', char mode: 28 bytes.
fn parse_vtg_binary(p: &[u8], delta: f64) -> Option<GpsVelocity> {
    if p.len() < 27 || !p.starts_with(b"$") || &p[3..6] != b"VTG" {
        return None;
    }
    let course = f32_at(p, 7)?;
    let kn = f32_at(p, 17)?;
    (course.is_finite() && kn.is_finite() && kn >= 0.0).then_some(GpsVelocity {
        course_true_deg: course,
        speed_mps: kn * 1852.0 / 3600.0,
        delta_s: delta,
    })
}

/// NMEA text, checksum verified when present: fields after the sentence name.
fn nmea_fields(p: &[u8], kind: &str) -> Option<Vec<String>> {
    let text = std::str::from_utf8(p).ok()?;
    let text = text.trim_matches(|c: char| c == '\0' || c.is_whitespace());
    let body = text.strip_prefix('$')?;
    let (body, sum) = match body.split_once('*') {
        Some((b, s)) => (b, Some(s)),
        None => (body, None),
    };
    if let Some(s) = sum {
        let want = u8::from_str_radix(s.get(0..2)?, 16).ok()?;
        if body.bytes().fold(0u8, |a, c| a ^ c) != want {
            return None;
        }
    }
    let mut f = body.split(',').map(str::to_string);
    let name = f.next()?;
    if name.len() < 5 || &name[name.len() - 3..] != kind {
        return None;
    }
    Some(f.collect())
}

/// Why a GGA text sentence gave no fix: its checksum, no fix in it (quality 0 or empty
/// position), or anything else.
fn gga_text_reason(p: &[u8]) -> &'static str {
    let text = String::from_utf8_lossy(p);
    let text = text.trim_matches(|c: char| c == '\0' || c.is_whitespace());
    let body = text.strip_prefix('$').unwrap_or(text);
    if let Some((b, s)) = body.split_once('*') {
        match s.get(0..2).and_then(|h| u8::from_str_radix(h, 16).ok()) {
            Some(want) if b.bytes().fold(0u8, |a, c| a ^ c) != want => return "GGA checksum mismatch",
            None => return "GGA checksum mismatch",
            _ => {}
        }
    }
    let f: Vec<&str> = body.split('*').next().unwrap_or("").split(',').collect();
    if f.len() >= 7 && (f[6] == "0" || f[2].is_empty() || f[4].is_empty()) {
        return "GGA without a fix";
    }
    "GGA not decodable"
}

/// "ddmm.mmmm" or "dddmm.mmmm" → degrees.
fn nmea_angle(v: &str, hemi: &str, neg: &str) -> Option<f64> {
    let x: f64 = v.parse().ok()?;
    let deg = (x / 100.0).trunc();
    let a = deg + (x - deg * 100.0) / 60.0;
    Some(if hemi == neg { -a } else { a })
}

fn parse_gga_text(p: &[u8], delta: f64) -> Option<GpsFix> {
    let f = nmea_fields(p, "GGA")?;
    if f.len() < 9 {
        return None;
    }
    finite_fix(GpsFix {
        utc_seconds_of_day: hms(&f[0])?,
        lat_deg: nmea_angle(&f[1], &f[2], "S")?,
        lon_deg: nmea_angle(&f[3], &f[4], "W")?,
        quality: f[5].parse().ok()?,
        n_satellites: f[6].parse().unwrap_or(0),
        hdop: f[7].parse().unwrap_or(f64::NAN),
        altitude_m: f[8].parse().unwrap_or(f64::NAN),
        delta_s: delta,
    })
}

fn parse_vtg_text(p: &[u8], delta: f64) -> Option<GpsVelocity> {
    let f = nmea_fields(p, "VTG")?;
    let course: f64 = f.first()?.parse().ok()?;
    let kn: f64 = f.get(4)?.parse().ok()?;
    (course.is_finite() && kn.is_finite() && kn >= 0.0).then_some(GpsVelocity {
        course_true_deg: course,
        speed_mps: kn * 1852.0 / 3600.0,
        delta_s: delta,
    })
}

#[cfg(test)]
mod tests;
