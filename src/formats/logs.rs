//! CSV logs of an IMU, a DVL and a depth sensor (format: docs/formats.md).
//!
//! Each file starts with `# key = value` directives that declare its axis convention and
//! units, then a header row naming the columns, then one row per sample:
//! - IMU: `time_s, wx, wy, wz, fx, fy, fz` — angular rate ω_ib^b and specific force f^b,
//!   each the mean over the interval that ends at `time_s`; directives `frame`,
//!   `angular_rate_unit`, `specific_force_unit`;
//! - DVL: `time_s, vx, vy, vz, valid [, track] [, beam1 … beamN]` — velocity of the
//!   transducer head in the body frame, valid 1/0 (or true/false), optional `track`
//!   `bottom`/`water` (over the seabed, or through the water: water track; without the column
//!   every row is bottom track), optional per-beam velocities (empty where a beam is
//!   invalid); directives `frame`, `velocity_unit`;
//! - depth: `time_s, depth` — depth positive down; directive `depth_unit`;
//! - position fixes (USBL, GPS): `time_s, lat, lon, sigma_north, sigma_east` — the antenna's
//!   or transponder's position and its 1σ per axis; directives `angle_unit`, `length_unit`;
//! - beacon ranges: `time_s, beacon_lat, beacon_lon, beacon_depth, range, sigma` (or
//!   `travel_time` instead of `range`, in seconds, with the directive `sound_speed`: the range
//!   is the one-way travel time × the sound speed); directives `angle_unit`, `length_unit`.
//! - headings (compass, AHRS): `time_s, heading_deg [, magnetic]` — the heading clockwise
//!   from north in degrees, in \[−360°, 360°\]; `magnetic` 1/0 (or true/false): 1 for a magnetic
//!   heading (the declination is added when it is used), 0 for a true one; without the column
//!   every row is true. No directive.
//!
//! `frame` is `rfu` (x right, y forward, z up: the crate's body frame), `frd` (x forward,
//! y right, z down) or `flu` (x forward, y left, z up, as in ROS REP 103). Readings are
//! converted to SI and to the rfu frame on reading.
//!
//! Fields are comma-separated without quoting (a quote cannot swallow the lines after it);
//! blank lines are not records. Bad rows are rejected and counted by reason, with the file and line of each kept (the first
//! [`KEEP_MESSAGES`]); a bad file (missing, empty, no or wrong header, no data) is an error.
//! This module knows nothing of what the samples are used for.

use super::accounting::At;
use crate::math::units::{parse_quantity, Dim};
use crate::error::{Error, Result};
use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::path::Path;

/// Rejection messages kept per file (all are counted).
pub const KEEP_MESSAGES: usize = 100;
/// |ω| above this is beyond any marine IMU's range (≈ 1150 °/s): the row is junk.
pub const MAX_RATE: f64 = 20.0;
/// |f| above this (≈ 16 g) is beyond a navigation IMU's range.
pub const MAX_FORCE: f64 = 160.0;
/// DVL speeds above this are out of physical range for an AUV.
pub const MAX_SPEED: f64 = 20.0;
/// Depth range accepted, m (a little above the surface to full ocean depth).
pub const DEPTH_RANGE: (f64, f64) = (-10.0, 11_000.0);

/// Axis convention of a log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    /// x right, y forward, z up (the crate's body frame).
    Rfu,
    /// x forward, y right, z down.
    Frd,
    /// x forward, y left, z up (ROS REP 103).
    Flu,
}

impl Frame {
    /// The frame named `s` (`rfu`, `frd` or `flu`, any case).
    pub fn parse(s: &str) -> Option<Frame> {
        match s.trim().to_ascii_lowercase().as_str() {
            "rfu" => Some(Frame::Rfu),
            "frd" => Some(Frame::Frd),
            "flu" => Some(Frame::Flu),
            _ => None,
        }
    }
    /// A vector given in this frame, in rfu (x right, y forward, z up).
    pub fn to_rfu(self, v: [f64; 3]) -> Vector3<f64> {
        match self {
            Frame::Rfu => Vector3::new(v[0], v[1], v[2]),
            Frame::Frd => Vector3::new(v[1], v[0], -v[2]),
            Frame::Flu => Vector3::new(-v[1], v[0], v[2]),
        }
    }
}

/// What became of a file's rows: the accounting every source keeps
/// ([`crate::formats::Accounting`]), its messages naming the file and line.
pub type LogStats = super::accounting::Accounting;

/// An IMU row, in SI and rfu.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuRow {
    /// Time at the end of the interval, s.
    pub t: f64,
    /// ω_ib^b, rad/s, rfu.
    pub w: Vector3<f64>,
    /// f^b, m/s², rfu.
    pub f: Vector3<f64>,
    /// Line in the file.
    pub line: u64,
}

/// A DVL row, in SI and rfu.
#[derive(Debug, Clone, PartialEq)]
pub struct DvlRow {
    /// Time, s.
    pub t: f64,
    /// Body velocity, m/s, rfu (None: the row says invalid).
    pub v: Option<Vector3<f64>>,
    /// Per-beam velocities as given (None where empty), m/s.
    pub beams: Vec<Option<f64>>,
    /// A water-track ping (`track` = `water`: the velocity through the water); else bottom
    /// track.
    pub water: bool,
    /// Line in the file.
    pub line: u64,
}

/// A depth row, in SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthRow {
    /// Time, s.
    pub t: f64,
    /// Depth, positive down, m.
    pub depth: f64,
    /// Line in the file.
    pub line: u64,
}

/// A position-fix row, in SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixRow {
    /// Time the fix describes, s (as logged).
    pub t: f64,
    /// Latitude, rad.
    pub lat: f64,
    /// Longitude, rad.
    pub lon: f64,
    /// 1σ north, m.
    pub sigma_north: f64,
    /// 1σ east, m.
    pub sigma_east: f64,
    /// Line in the file.
    pub line: u64,
}

/// A beacon-range row, in SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeRow {
    /// Time, s.
    pub t: f64,
    /// Beacon latitude, rad.
    pub beacon_lat: f64,
    /// Beacon longitude, rad.
    pub beacon_lon: f64,
    /// Beacon depth, positive down, m.
    pub beacon_depth: f64,
    /// Slant range, m.
    pub range: f64,
    /// Its 1σ, m.
    pub sigma: f64,
    /// Line in the file.
    pub line: u64,
}

/// A heading row, as logged (the declination is the caller's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingRow {
    /// Time, s.
    pub t: f64,
    /// Heading, clockwise from north, rad.
    pub heading: f64,
    /// A magnetic heading (else true).
    pub magnetic: bool,
    /// Line in the file.
    pub line: u64,
}

/// The directives, the header and the CSV reader positioned at the first data row.
struct Opened<R: std::io::BufRead> {
    directives: BTreeMap<String, (String, u64)>,
    header: Vec<String>,
    rows: Rows<R>,
    name: String,
}

/// An [`Error::Parse`] of file `name`; `message` is the whole sentence, naming the file and
/// the line.
fn bad(name: &str, line: Option<u64>, message: String) -> Error {
    Error::Parse { what: name.to_string(), line, message }
}

/// A log's bytes one line at a time, as [`std::io::Read`] for the CSV reader: never more than
/// one line (≤ [`super::bounded::MAX_LINE`]) held, whatever the file's length. With `checks`
/// (a file: [`read`]) each line passes the checks of [`super::bounded::read_text_bytes`] as it
/// is read — not longer than the line limit, no NUL byte, the file within
/// [`super::bounded::MAX_TEXT_FILE`] — with the same messages (file, line, byte offset), and a
/// byte-order mark at the start is dropped; the first failure is kept in `err` and the CSV
/// reader sees an I/O error. Without (the bytes given to a `parse_*` function) the lines are
/// passed on as they are.
struct Lines<R> {
    src: R,
    name: String,
    /// The current line and how much of it the CSV reader took.
    line: Vec<u8>,
    pos: usize,
    line_no: u64,
    offset: u64,
    checks: bool,
    eof: bool,
    err: Option<Error>,
}

impl<R: std::io::BufRead> Lines<R> {
    fn new(src: R, name: &str, checks: bool) -> Lines<R> {
        Lines { src, name: name.to_string(), line: Vec::new(), pos: 0, line_no: 0, offset: 0, checks, eof: false, err: None }
    }

    /// Replace the current line by the next (empty at the end of the stream).
    fn next_line(&mut self) -> Result<()> {
        use super::bounded::{read_line_bounded, MAX_LINE, MAX_TEXT_FILE};
        self.line.clear();
        self.pos = 0;
        if self.eof {
            return Ok(());
        }
        let name = &self.name;
        let max = if self.checks { MAX_LINE } else { usize::MAX };
        let mut over = false;
        let io = |e: std::io::Error| Error::Parse { what: name.clone(), line: None, message: format!("{name}: read error: {e}") };
        let (n, _) = read_line_bounded(&mut self.src, &mut self.line, max, &mut over).map_err(io)?;
        if n == 0 {
            self.eof = true;
            return Ok(());
        }
        self.line_no += 1;
        if !self.checks {
            return Ok(());
        }
        let line_no = self.line_no;
        if over {
            return Err(bad(name, Some(line_no), format!("{name} line {line_no} (byte {}): longer than {MAX_LINE} bytes: not a text log", self.offset)));
        }
        if self.offset == 0 && self.line.starts_with(b"\xEF\xBB\xBF") {
            self.line.drain(..3);
            self.offset += 3;
        }
        if let Some(i) = self.line.iter().position(|&c| c == 0) {
            return Err(bad(name, Some(line_no), format!("{name} line {line_no} (byte {}): a NUL byte: binary data, not a text log", self.offset + i as u64)));
        }
        self.offset += self.line.len() as u64;
        if self.offset > MAX_TEXT_FILE {
            return Err(bad(name, Some(line_no), format!("{name}: more than {MAX_TEXT_FILE} bytes (at line {line_no}): larger than a log this reader holds in memory")));
        }
        Ok(())
    }
}

impl<R: std::io::BufRead> std::io::Read for Lines<R> {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        if self.err.is_some() {
            return Err(std::io::Error::other("log read stopped"));
        }
        if self.pos == self.line.len() {
            if let Err(e) = self.next_line() {
                self.err = Some(e);
                return Err(std::io::Error::other("log read stopped"));
            }
        }
        let n = out.len().min(self.line.len() - self.pos);
        out[..n].copy_from_slice(&self.line[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}

/// The data rows of an opened log, read as they are asked for: (line, the record or why it is
/// unreadable); an error when the file fails the line checks ([`Lines`]).
struct Rows<R> {
    it: csv::StringRecordsIntoIter<Lines<R>>,
    /// Lines before the CSV reader's first (the directives).
    line_no: u64,
    peeked: Option<(u64, std::result::Result<csv::StringRecord, String>)>,
}

impl<R: std::io::BufRead> Iterator for Rows<R> {
    type Item = Result<(u64, std::result::Result<csv::StringRecord, String>)>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(p) = self.peeked.take() {
            return Some(Ok(p));
        }
        let r = self.it.next()?;
        if let Some(e) = self.it.reader_mut().get_mut().err.take() {
            return Some(Err(e));
        }
        Some(Ok(match r {
            Ok(rec) => (rec.position().map(|p| p.line() + self.line_no).unwrap_or(0), Ok(rec)),
            Err(e) => (e.position().map(|p| p.line() + self.line_no).unwrap_or(0), Err(e.to_string())),
        }))
    }
}

/// A log file as read: its bytes counted for the command's progress bar (crate::formats::progress).
type FileSource = std::io::BufReader<super::progress::Counting<std::fs::File>>;

fn read(path: &Path) -> Result<(String, Lines<FileSource>)> {
    let name = path.display().to_string();
    let f = std::fs::File::open(path).map_err(|e| Error::io("read", path, e))?;
    Ok((name.clone(), Lines::new(std::io::BufReader::with_capacity(64 << 10, super::progress::counting(f)), &name, true)))
}

/// Open a log given as bytes (the `parse_*` functions): no line checks.
fn lines_of<'a>(name: &str, bytes: &'a [u8]) -> Lines<&'a [u8]> {
    Lines::new(bytes, name, false)
}

fn open<R: std::io::BufRead>(name: &str, mut src: Lines<R>, expect: &[&str]) -> Result<Opened<R>> {
    let name = name.to_string();
    src.next_line()?;
    // A UTF-8 byte-order mark (spreadsheet exports) is not part of the first directive.
    if src.line.starts_with(b"\xEF\xBB\xBF") {
        src.line.drain(..3);
    }
    if src.line.is_empty() {
        return Err(bad(&name, None, format!("{name}: empty file")));
    }
    // Directives: leading lines starting with '#'.
    let mut directives = BTreeMap::new();
    let mut line_no = 0u64;
    while src.line.first() == Some(&b'#') {
        line_no += 1;
        let end = src.line.iter().position(|&b| b == b'\n').unwrap_or(src.line.len());
        let text = String::from_utf8_lossy(&src.line[1..end]).trim().to_string();
        if let Some((k, v)) = text.split_once('=') {
            let k = k.trim().to_ascii_lowercase();
            let v = v.trim().trim_matches('"').to_string();
            if directives.insert(k.clone(), (v, line_no)).is_some() {
                return Err(bad(&name, Some(line_no), format!("{name} line {line_no}: `{k}` declared twice")));
            }
        }
        src.next_line()?;
    }
    if src.line.is_empty() {
        return Err(bad(&name, None, format!("{name}: no header row after the `#` directives (expected `{}`)", expect.join(","))));
    }
    let rdr = csv::ReaderBuilder::new().has_headers(false).flexible(true).quoting(false).trim(csv::Trim::All).from_reader(src);
    let mut it = rdr.into_records();
    let first = it.next();
    if let Some(e) = it.reader_mut().get_mut().err.take() {
        return Err(e);
    }
    let header: Vec<String> = match first {
        Some(Ok(h)) => h.iter().map(|s| s.to_ascii_lowercase()).collect(),
        Some(Err(e)) => return Err(bad(&name, Some(line_no + 1), format!("{name} line {}: unreadable header row: {e}", line_no + 1))),
        None => return Err(bad(&name, None, format!("{name}: no header row"))),
    };
    let header_line = line_no + 1;
    if header.len() < expect.len() || header[..expect.len()] != *expect {
        return Err(bad(&name, Some(header_line), format!("{name} line {header_line}: header is `{}`, expected it to start with `{}`", header.join(","), expect.join(","))));
    }
    let mut rows = Rows { it, line_no, peeked: None };
    match rows.next() {
        None => return Err(bad(&name, None, format!("{name}: header but no data rows"))),
        Some(r) => rows.peeked = Some(r?),
    }
    Ok(Opened { directives, header, rows, name })
}

impl<R: std::io::BufRead> Opened<R> {
    fn directive(&self, key: &str) -> Result<(&str, u64)> {
        self.directives
            .get(key)
            .map(|(v, l)| (v.as_str(), *l))
            .ok_or_else(|| bad(&self.name, None, format!("{}: missing directive `# {key} = …` before the header row (docs/formats.md)", self.name)))
    }
    fn unit(&self, key: &str, dim: Dim) -> Result<f64> {
        let (v, l) = self.directive(key)?;
        let f = parse_quantity(&format!("1 {v}"), dim).map_err(|e| bad(&self.name, Some(l), format!("{} line {l}: `{key}`: {e}", self.name)))?;
        Ok(f)
    }
    fn frame(&self) -> Result<Frame> {
        let (v, l) = self.directive("frame")?;
        Frame::parse(v).ok_or_else(|| bad(&self.name, Some(l), format!("{} line {l}: `frame = {v}`: expected rfu, frd or flu", self.name)))
    }
}

/// Parse the numeric fields of a row; Err(reason, detail).
fn numbers(rec: &csv::StringRecord, cols: std::ops::Range<usize>, header: &[String]) -> Result<Vec<f64>, (&'static str, String)> {
    let mut out = Vec::with_capacity(cols.len());
    for i in cols {
        let s = rec.get(i).unwrap_or("");
        let x: f64 = s.parse().map_err(|_| ("not a number", format!("`{}` = \"{s}\" is not a number", header[i])))?;
        if !x.is_finite() {
            return Err(("non-finite value", format!("`{}` = {s}", header[i])));
        }
        out.push(x);
    }
    Ok(out)
}

/// Time order: strictly increasing; equal is a duplicate.
/// The checks every row of a fixed-column log passes, in this order: readable, exactly `ncols`
/// columns, finite numbers, time increasing. `None` when the row was rejected (and counted with
/// its reason).
fn numeric_row(
    st: &mut LogStats,
    line: u64,
    row: &Result<csv::StringRecord, String>,
    ncols: usize,
    header: &[String],
    last: Option<f64>,
) -> Option<Vec<f64>> {
    let rec = match row {
        Ok(r) => r,
        Err(e) => {
            st.reject(At::Line(line), "unreadable row", e);
            return None;
        }
    };
    if rec.len() != ncols {
        st.reject(At::Line(line), "wrong column count", format!("{} columns, expected {ncols}", rec.len()));
        return None;
    }
    let x = match numbers(rec, 0..ncols, header) {
        Ok(x) => x,
        Err((reason, d)) => {
            st.reject(At::Line(line), reason, d);
            return None;
        }
    };
    if let Err((reason, d)) = check_time(x[0], last) {
        st.reject(At::Line(line), reason, d);
        return None;
    }
    Some(x)
}

fn check_time(t: f64, last: Option<f64>) -> Result<(), (&'static str, String)> {
    match last {
        Some(t0) if t == t0 => Err(("duplicate time", format!("time {t} s repeats the previous row"))),
        Some(t0) if t < t0 => Err(("time not increasing", format!("time {t} s before the previous row's {t0} s"))),
        _ => Ok(()),
    }
}

/// Read an IMU log: the rows accepted and the accounting of the rest.
pub fn read_imu(path: &Path) -> Result<(Vec<ImuRow>, LogStats)> {
    let (name, lines) = read(path)?;
    imu_rows(&name, lines)
}

/// [`read_imu`] of a file's bytes; `name` is used in messages.
pub fn parse_imu(name: &str, bytes: &[u8]) -> Result<(Vec<ImuRow>, LogStats)> {
    imu_rows(name, lines_of(name, bytes))
}

fn imu_rows<R: std::io::BufRead>(name: &str, src: Lines<R>) -> Result<(Vec<ImuRow>, LogStats)> {
    let mut rdr = ImuReader::open(name, src)?;
    let mut out = Vec::new();
    while let Some(r) = rdr.next_row()? {
        out.push(r);
    }
    Ok((out, rdr.st))
}

/// An IMU log read one row at a time (the memory does not grow with the log): the rows
/// [`read_imu`] returns, in order, with the same accounting in `st` when the end is reached.
pub struct ImuReader<R: std::io::BufRead = FileSource> {
    o: Opened<R>,
    frame: Frame,
    ku: f64,
    kf: f64,
    last: Option<f64>,
    /// The accounting of the rows read so far.
    pub st: LogStats,
}

impl ImuReader {
    /// Open the IMU log at `path` (directives and header checked; errors as [`read_imu`]'s).
    pub fn open_path(path: &Path) -> Result<ImuReader> {
        let (name, lines) = read(path)?;
        ImuReader::open(&name, lines)
    }
}

impl<R: std::io::BufRead> ImuReader<R> {
    fn open(name: &str, src: Lines<R>) -> Result<ImuReader<R>> {
        let head = ["time_s", "wx", "wy", "wz", "fx", "fy", "fz"];
        let o = open(name, src, &head)?;
        let frame = o.frame()?;
        let ku = o.unit("angular_rate_unit", Dim::AngularRate)?;
        let kf = o.unit("specific_force_unit", Dim::Acceleration)?;
        let st = LogStats::new(o.name.clone());
        Ok(ImuReader { o, frame, ku, kf, last: None, st })
    }

    /// The next row accepted (the rejected ones are counted in `st` on the way), `None` at the
    /// end of the log.
    pub fn next_row(&mut self) -> Result<Option<ImuRow>> {
        const NCOL: usize = 7;
        let (frame, ku, kf) = (self.frame, self.ku, self.kf);
        let st = &mut self.st;
        while let Some(row) = self.o.rows.next() {
            let (line, r) = &row?;
            st.records_read += 1;
            let Some(x) = numeric_row(st, *line, r, NCOL, &self.o.header, self.last) else { continue };
            let w = frame.to_rfu([x[1] * ku, x[2] * ku, x[3] * ku]);
            let f = frame.to_rfu([x[4] * kf, x[5] * kf, x[6] * kf]);
            if w.norm() > MAX_RATE || f.norm() > MAX_FORCE {
                st.reject(At::Line(*line), "value out of range", format!("|ω| {:.3} rad/s or |f| {:.1} m/s² beyond {MAX_RATE} rad/s / {MAX_FORCE} m/s²", w.norm(), f.norm()));
                continue;
            }
            self.last = Some(x[0]);
            st.records_used += 1;
            return Ok(Some(ImuRow { t: x[0], w, f, line: *line }));
        }
        Ok(None)
    }
}

/// Read a DVL log: the rows accepted and the accounting of the rest.
pub fn read_dvl(path: &Path) -> Result<(Vec<DvlRow>, LogStats)> {
    let (name, lines) = read(path)?;
    dvl_rows(&name, lines)
}

/// [`read_dvl`] of a file's bytes; `name` is used in messages.
pub fn parse_dvl(name: &str, bytes: &[u8]) -> Result<(Vec<DvlRow>, LogStats)> {
    dvl_rows(name, lines_of(name, bytes))
}

fn dvl_rows<R: std::io::BufRead>(name: &str, src: Lines<R>) -> Result<(Vec<DvlRow>, LogStats)> {
    let mut rdr = DvlReader::open(name, src)?;
    let mut out = Vec::new();
    while let Some(r) = rdr.next_row()? {
        out.push(r);
    }
    Ok((out, rdr.st))
}

/// A DVL log read one row at a time (the memory does not grow with the log): the rows
/// [`read_dvl`] returns, in order, with the same accounting in `st` when the end is reached.
pub struct DvlReader<R: std::io::BufRead = FileSource> {
    o: Opened<R>,
    frame: Frame,
    kv: f64,
    /// Whether the `track` column is there; the first beam column; the beam columns.
    track: bool,
    b0: usize,
    n_beams: usize,
    last: Option<f64>,
    /// The accounting of the rows read so far.
    pub st: LogStats,
}

impl DvlReader {
    /// Open the DVL log at `path` (directives and header checked; errors as [`read_dvl`]'s).
    pub fn open_path(path: &Path) -> Result<DvlReader> {
        let (name, lines) = read(path)?;
        DvlReader::open(&name, lines)
    }
}

impl<R: std::io::BufRead> DvlReader<R> {
    fn open(name: &str, src: Lines<R>) -> Result<DvlReader<R>> {
        let head = ["time_s", "vx", "vy", "vz", "valid"];
        let o = open(name, src, &head)?;
        let frame = o.frame()?;
        let kv = o.unit("velocity_unit", Dim::Velocity)?;
        // An optional `track` column right after `valid`, then the beams.
        let track = o.header.get(head.len()).is_some_and(|h| h == "track");
        let b0 = head.len() + track as usize;
        let n_beams = o.header.len() - b0;
        for (i, h) in o.header[b0..].iter().enumerate() {
            if *h != format!("beam{}", i + 1) {
                return Err(bad(&o.name, None, format!("{}: extra column `{h}`: columns after `valid` must be `track` (optional), then beam1, beam2, …", o.name)));
            }
        }
        let st = LogStats::new(o.name.clone());
        Ok(DvlReader { o, frame, kv, track, b0, n_beams, last: None, st })
    }

    /// The beam columns of the log (every row's [`DvlRow::beams`] has this many).
    pub fn beam_columns(&self) -> usize {
        self.n_beams
    }

    /// The next row accepted (the rejected ones are counted in `st` on the way), `None` at the
    /// end of the log.
    pub fn next_row(&mut self) -> Result<Option<DvlRow>> {
        let (frame, kv, track, b0, n_beams) = (self.frame, self.kv, self.track, self.b0, self.n_beams);
        let ncol = self.o.header.len();
        let st = &mut self.st;
        while let Some(row) = self.o.rows.next() {
            let (line, r) = &row?;
            st.records_read += 1;
            let rec = match r {
                Ok(r) => r,
                Err(e) => {
                    st.reject(At::Line(*line), "unreadable row", e);
                    continue;
                }
            };
            if rec.len() != ncol {
                st.reject(At::Line(*line), "wrong column count", format!("{} columns, expected {ncol}", rec.len()));
                continue;
            }
            let valid = match rec.get(4).unwrap_or("").to_ascii_lowercase().as_str() {
                "1" | "true" => true,
                "0" | "false" => false,
                s => {
                    st.reject(At::Line(*line), "not a number", format!("`valid` = \"{s}\": expected 1/0 or true/false"));
                    continue;
                }
            };
            let water = match track.then(|| rec.get(5).unwrap_or("").to_ascii_lowercase()).as_deref() {
                None | Some("bottom") => false,
                Some("water") => true,
                Some(s) => {
                    st.reject(At::Line(*line), "bad track", format!("`track` = \"{s}\": expected bottom or water"));
                    continue;
                }
            };
            // An invalid ping's velocity columns may hold anything (placeholders, NaN): only
            // its time must be good.
            let x = match numbers(rec, if valid { 0..4 } else { 0..1 }, &self.o.header) {
                Ok(x) => x,
                Err((reason, d)) => {
                    st.reject(At::Line(*line), reason, d);
                    continue;
                }
            };
            let mut beams = Vec::with_capacity(n_beams);
            let mut bad = None;
            for i in 0..n_beams {
                let s = rec.get(b0 + i).unwrap_or("");
                if s.is_empty() {
                    beams.push(None);
                    continue;
                }
                match s.parse::<f64>() {
                    Ok(b) if b.is_finite() && (b * kv).abs() <= MAX_SPEED => beams.push(Some(b * kv)),
                    Ok(b) if !b.is_finite() => bad = Some(("non-finite value", format!("`beam{}` = {s}", i + 1))),
                    Ok(_) => bad = Some(("value out of range", format!("`beam{}` = {s}", i + 1))),
                    Err(_) => bad = Some(("not a number", format!("`beam{}` = \"{s}\"", i + 1))),
                }
            }
            if let Some((reason, d)) = bad {
                st.reject(At::Line(*line), reason, d);
                continue;
            }
            if let Err((reason, d)) = check_time(x[0], self.last) {
                st.reject(At::Line(*line), reason, d);
                continue;
            }
            let v = if valid {
                let v = frame.to_rfu([x[1] * kv, x[2] * kv, x[3] * kv]);
                if v.norm() > MAX_SPEED {
                    st.reject(At::Line(*line), "value out of range", format!("speed {:.3} m/s above {MAX_SPEED} m/s", v.norm()));
                    continue;
                }
                Some(v)
            } else {
                None
            };
            self.last = Some(x[0]);
            st.records_used += 1;
            return Ok(Some(DvlRow { t: x[0], v, beams, water, line: *line }));
        }
        Ok(None)
    }
}

/// Read a depth log: the rows accepted and the accounting of the rest.
pub fn read_depth(path: &Path) -> Result<(Vec<DepthRow>, LogStats)> {
    let (name, lines) = read(path)?;
    depth_rows(&name, lines)
}

/// [`read_depth`] of a file's bytes; `name` is used in messages.
pub fn parse_depth(name: &str, bytes: &[u8]) -> Result<(Vec<DepthRow>, LogStats)> {
    depth_rows(name, lines_of(name, bytes))
}

fn depth_rows<R: std::io::BufRead>(name: &str, src: Lines<R>) -> Result<(Vec<DepthRow>, LogStats)> {
    let mut rdr = DepthReader::open(name, src)?;
    let mut out = Vec::new();
    while let Some(r) = rdr.next_row()? {
        out.push(r);
    }
    Ok((out, rdr.st))
}

/// A depth log read one row at a time: the rows [`read_depth`] returns, in order, with the same
/// accounting in `st` when the end is reached.
pub struct DepthReader<R: std::io::BufRead = FileSource> {
    o: Opened<R>,
    kd: f64,
    last: Option<f64>,
    /// The accounting of the rows read so far.
    pub st: LogStats,
}

impl DepthReader {
    /// Open the depth log at `path` (directives and header checked; errors as [`read_depth`]'s).
    pub fn open_path(path: &Path) -> Result<DepthReader> {
        let (name, lines) = read(path)?;
        DepthReader::open(&name, lines)
    }
}

impl<R: std::io::BufRead> DepthReader<R> {
    fn open(name: &str, src: Lines<R>) -> Result<DepthReader<R>> {
        let o = open(name, src, &["time_s", "depth"])?;
        let kd = o.unit("depth_unit", Dim::Length)?;
        let st = LogStats::new(o.name.clone());
        Ok(DepthReader { o, kd, last: None, st })
    }

    /// The next row accepted (the rejected ones counted in `st`), `None` at the end.
    pub fn next_row(&mut self) -> Result<Option<DepthRow>> {
        let kd = self.kd;
        let st = &mut self.st;
        while let Some(row) = self.o.rows.next() {
            let (line, r) = &row?;
            st.records_read += 1;
            let Some(x) = numeric_row(st, *line, r, 2, &self.o.header, self.last) else { continue };
            let d = x[1] * kd;
            if !(DEPTH_RANGE.0..=DEPTH_RANGE.1).contains(&d) {
                st.reject(At::Line(*line), "value out of range", format!("depth {d} m outside {} … {} m", DEPTH_RANGE.0, DEPTH_RANGE.1));
                continue;
            }
            self.last = Some(x[0]);
            st.records_used += 1;
            return Ok(Some(DepthRow { t: x[0], depth: d, line: *line }));
        }
        Ok(None)
    }
}

/// Read a position-fix log (USBL or GPS): the rows accepted and the accounting of the rest.
pub fn read_fixes(path: &Path) -> Result<(Vec<FixRow>, LogStats)> {
    let (name, lines) = read(path)?;
    fixes_rows(&name, lines)
}

/// Latitude within ±90°, σ positive.
fn check_fix(lat: f64, sigmas: &[f64]) -> Result<(), (&'static str, String)> {
    if lat.abs() > std::f64::consts::FRAC_PI_2 {
        return Err(("value out of range", format!("latitude {:.6}° beyond ±90°", lat.to_degrees())));
    }
    if let Some(s) = sigmas.iter().find(|s| !(**s > 0.0)) {
        return Err(("value out of range", format!("σ {s} m must be positive")));
    }
    Ok(())
}

/// [`read_fixes`] of a file's bytes; `name` is used in messages.
pub fn parse_fixes(name: &str, bytes: &[u8]) -> Result<(Vec<FixRow>, LogStats)> {
    fixes_rows(name, lines_of(name, bytes))
}

fn fixes_rows<R: std::io::BufRead>(name: &str, src: Lines<R>) -> Result<(Vec<FixRow>, LogStats)> {
    let mut rdr = FixReader::open(name, src)?;
    let mut out = Vec::new();
    while let Some(r) = rdr.next_row()? {
        out.push(r);
    }
    Ok((out, rdr.st))
}

/// A position-fix log read one row at a time (the memory does not grow with the log): the
/// rows [`read_fixes`] returns, in order, with the same accounting in `st` when the end is
/// reached.
pub struct FixReader<R: std::io::BufRead = FileSource> {
    o: Opened<R>,
    ka: f64,
    kl: f64,
    last: Option<f64>,
    /// The accounting of the rows read so far.
    pub st: LogStats,
}

impl FixReader {
    /// Open the fix log at `path` (directives and header checked; errors as [`read_fixes`]'s).
    pub fn open_path(path: &Path) -> Result<FixReader> {
        let (name, lines) = read(path)?;
        FixReader::open(&name, lines)
    }
}

impl<R: std::io::BufRead> FixReader<R> {
    const HEAD: [&'static str; 5] = ["time_s", "lat", "lon", "sigma_north", "sigma_east"];

    fn open(name: &str, src: Lines<R>) -> Result<FixReader<R>> {
        let o = open(name, src, &Self::HEAD)?;
        let ka = o.unit("angle_unit", Dim::Angle)?;
        let kl = o.unit("length_unit", Dim::Length)?;
        let st = LogStats::new(o.name.clone());
        Ok(FixReader { o, ka, kl, last: None, st })
    }

    /// The next row accepted (the rejected ones are counted in `st` on the way), `None` at the
    /// end of the log.
    pub fn next_row(&mut self) -> Result<Option<FixRow>> {
        let (ka, kl) = (self.ka, self.kl);
        let st = &mut self.st;
        while let Some(row) = self.o.rows.next() {
            let (line, r) = &row?;
            st.records_read += 1;
            let Some(x) = numeric_row(st, *line, r, Self::HEAD.len(), &self.o.header, self.last) else { continue };
            let row = FixRow { t: x[0], lat: x[1] * ka, lon: x[2] * ka, sigma_north: x[3] * kl, sigma_east: x[4] * kl, line: *line };
            if let Err((reason, d)) = check_fix(row.lat, &[row.sigma_north, row.sigma_east]) {
                st.reject(At::Line(*line), reason, d);
                continue;
            }
            self.last = Some(x[0]);
            st.records_used += 1;
            return Ok(Some(row));
        }
        Ok(None)
    }
}

/// Read a beacon-range log: the rows accepted and the accounting of the rest.
pub fn read_ranges(path: &Path) -> Result<(Vec<RangeRow>, LogStats)> {
    let (name, lines) = read(path)?;
    ranges_rows(&name, lines)
}

/// [`read_ranges`] of a file's bytes; `name` is used in messages.
pub fn parse_ranges(name: &str, bytes: &[u8]) -> Result<(Vec<RangeRow>, LogStats)> {
    ranges_rows(name, lines_of(name, bytes))
}

fn ranges_rows<R: std::io::BufRead>(name: &str, src: Lines<R>) -> Result<(Vec<RangeRow>, LogStats)> {
    let mut rdr = RangeReader::open(name, src)?;
    let mut out = Vec::new();
    while let Some(r) = rdr.next_row()? {
        out.push(r);
    }
    Ok((out, rdr.st))
}

/// A beacon-range log read one row at a time (the memory does not grow with the log): the
/// rows [`read_ranges`] returns, in order, with the same accounting in `st` when the end is
/// reached.
pub struct RangeReader<R: std::io::BufRead = FileSource> {
    o: Opened<R>,
    ka: f64,
    kl: f64,
    /// The range in metres per unit of the fifth column.
    k_range: f64,
    last: Option<f64>,
    /// The accounting of the rows read so far.
    pub st: LogStats,
}

impl RangeReader {
    /// Open the range log at `path` (directives and header checked; errors as
    /// [`read_ranges`]'s).
    pub fn open_path(path: &Path) -> Result<RangeReader> {
        let (name, lines) = read(path)?;
        RangeReader::open(&name, lines)
    }
}

impl<R: std::io::BufRead> RangeReader<R> {
    const HEAD: [&'static str; 4] = ["time_s", "beacon_lat", "beacon_lon", "beacon_depth"];

    fn open(name: &str, src: Lines<R>) -> Result<RangeReader<R>> {
        let head = Self::HEAD;
        let o = open(name, src, &head)?;
        let tail: Vec<&str> = o.header[head.len()..].iter().map(String::as_str).collect();
        let travel_time = match tail[..] {
            ["range", "sigma"] => false,
            ["travel_time", "sigma"] => true,
            _ => {
                return Err(bad(
                    &o.name,
                    None,
                    format!("{}: header is `{}`, expected `{},range,sigma` or `{},travel_time,sigma`", o.name, o.header.join(","), head.join(","), head.join(",")),
                ))
            }
        };
        let ka = o.unit("angle_unit", Dim::Angle)?;
        let kl = o.unit("length_unit", Dim::Length)?;
        let k_range = if travel_time {
            let (v, l) = o.directive("sound_speed")?;
            let c = parse_quantity(v, Dim::Velocity).map_err(|e| bad(&o.name, Some(l), format!("{} line {l}: `sound_speed`: {e}", o.name)))?;
            if !(1300.0..=1700.0).contains(&c) {
                return Err(bad(&o.name, Some(l), format!("{} line {l}: `sound_speed` = {c} m/s is not a speed of sound in sea water (1300 … 1700 m/s)", o.name)));
            }
            c
        } else {
            if o.directives.contains_key("sound_speed") {
                return Err(bad(&o.name, None, format!("{}: `sound_speed` applies only to a `travel_time` column; this log has `range`", o.name)));
            }
            kl
        };
        let st = LogStats::new(o.name.clone());
        Ok(RangeReader { o, ka, kl, k_range, last: None, st })
    }

    /// The next row accepted (the rejected ones are counted in `st` on the way), `None` at the
    /// end of the log.
    pub fn next_row(&mut self) -> Result<Option<RangeRow>> {
        let ncol = Self::HEAD.len() + 2;
        let (ka, kl, k_range) = (self.ka, self.kl, self.k_range);
        let st = &mut self.st;
        while let Some(row) = self.o.rows.next() {
            let (line, r) = &row?;
            st.records_read += 1;
            let Some(x) = numeric_row(st, *line, r, ncol, &self.o.header, self.last) else { continue };
            let row = RangeRow { t: x[0], beacon_lat: x[1] * ka, beacon_lon: x[2] * ka, beacon_depth: x[3] * kl, range: x[4] * k_range, sigma: x[5] * kl, line: *line };
            if let Err((reason, d)) = check_fix(row.beacon_lat, &[row.sigma]) {
                st.reject(At::Line(*line), reason, d);
                continue;
            }
            if !(row.range >= 0.0) {
                st.reject(At::Line(*line), "value out of range", format!("range {} m is negative", row.range));
                continue;
            }
            self.last = Some(x[0]);
            st.records_used += 1;
            return Ok(Some(row));
        }
        Ok(None)
    }
}

/// Read a heading log: the rows accepted and the accounting of the rest.
pub fn read_headings(path: &Path) -> Result<(Vec<HeadingRow>, LogStats)> {
    let (name, lines) = read(path)?;
    headings_rows(&name, lines)
}

/// [`read_headings`] of a file's bytes; `name` is used in messages.
pub fn parse_headings(name: &str, bytes: &[u8]) -> Result<(Vec<HeadingRow>, LogStats)> {
    headings_rows(name, lines_of(name, bytes))
}

fn headings_rows<R: std::io::BufRead>(name: &str, src: Lines<R>) -> Result<(Vec<HeadingRow>, LogStats)> {
    let mut rdr = HeadingReader::open(name, src)?;
    let mut out = Vec::new();
    while let Some(r) = rdr.next_row()? {
        out.push(r);
    }
    Ok((out, rdr.st))
}

/// A heading log read one row at a time (the memory does not grow with the log): the rows
/// [`read_headings`] returns, in order, with the same accounting in `st` when the end is
/// reached.
pub struct HeadingReader<R: std::io::BufRead = FileSource> {
    o: Opened<R>,
    /// Whether the `magnetic` column is there.
    flag: bool,
    last: Option<f64>,
    /// The accounting of the rows read so far.
    pub st: LogStats,
}

impl HeadingReader {
    /// Open the heading log at `path` (header checked; errors as [`read_headings`]'s).
    pub fn open_path(path: &Path) -> Result<HeadingReader> {
        let (name, lines) = read(path)?;
        HeadingReader::open(&name, lines)
    }
}

impl<R: std::io::BufRead> HeadingReader<R> {
    const HEAD: [&'static str; 2] = ["time_s", "heading_deg"];

    fn open(name: &str, src: Lines<R>) -> Result<HeadingReader<R>> {
        let head = Self::HEAD;
        let o = open(name, src, &head)?;
        let flag = match o.header[head.len()..].iter().map(String::as_str).collect::<Vec<_>>()[..] {
            [] => false,
            ["magnetic"] => true,
            _ => return Err(bad(&o.name, None, format!("{}: header is `{}`, expected `time_s,heading_deg` or `time_s,heading_deg,magnetic`", o.name, o.header.join(",")))),
        };
        let st = LogStats::new(o.name.clone());
        Ok(HeadingReader { o, flag, last: None, st })
    }

    /// The next row accepted (the rejected ones are counted in `st` on the way), `None` at the
    /// end of the log.
    pub fn next_row(&mut self) -> Result<Option<HeadingRow>> {
        let flag = self.flag;
        let st = &mut self.st;
        while let Some(row) = self.o.rows.next() {
            let (line, r) = &row?;
            st.records_read += 1;
            // The flag column as a number 1/0, or true/false.
            let r2: Result<csv::StringRecord, String>;
            let magnetic: Option<bool>;
            let row = match (flag, r) {
                (true, Ok(rec)) if rec.len() == 3 => {
                    magnetic = match rec.get(2).unwrap_or("").to_ascii_lowercase().as_str() {
                        "1" | "true" => Some(true),
                        "0" | "false" => Some(false),
                        _ => None,
                    };
                    let Some(_) = magnetic else {
                        st.reject(At::Line(*line), "not a number", format!("`magnetic` = \"{}\" is not 1/0 or true/false", rec.get(2).unwrap_or("")));
                        continue;
                    };
                    r2 = Ok(csv::StringRecord::from(vec![rec.get(0).unwrap_or(""), rec.get(1).unwrap_or("")]));
                    &r2
                }
                (true, Ok(rec)) => {
                    st.reject(At::Line(*line), "wrong column count", format!("{} columns, expected 3", rec.len()));
                    continue;
                }
                _ => {
                    magnetic = Some(false);
                    r
                }
            };
            let Some(x) = numeric_row(st, *line, row, Self::HEAD.len(), &self.o.header, self.last) else { continue };
            if !(x[1].abs() <= 360.0) {
                st.reject(At::Line(*line), "value out of range", format!("heading {} ° outside −360 … 360 °", x[1]));
                continue;
            }
            self.last = Some(x[0]);
            st.records_used += 1;
            return Ok(Some(HeadingRow { t: x[0], heading: x[1].to_radians(), magnetic: magnetic.unwrap_or(false), line: *line }));
        }
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Degrees by hand (90° = π/2 rad); the flag column read per row; every bad row counted
    /// with its reason and line.
    #[test]
    fn heading_log_reads_degrees_and_the_magnetic_flag() {
        let text = "time_s,heading_deg,magnetic\n1,90,1\n2,-45,0\n3,400,1\n3.5,10,maybe\n4,10\n4,12,true\n3.9,1,0\n";
        let (rows, st) = parse_headings("h.csv", text.as_bytes()).unwrap();
        assert_eq!(rows.len(), 3);
        assert!((rows[0].heading - std::f64::consts::FRAC_PI_2).abs() < 1e-15 && rows[0].magnetic);
        assert!(!rows[1].magnetic && rows[2].magnetic && rows[2].line == 7);
        assert_eq!(st.records_read, 7);
        assert_eq!(st.records_used + st.rejected_total(), 7);
        for (k, n) in [("value out of range", 1), ("not a number", 1), ("wrong column count", 1), ("time not increasing", 1)] {
            assert_eq!(st.rejected.get(k), Some(&n), "{k}: {:?}", st.rejected);
        }
        // Without the column every heading is true.
        let (rows, _) = parse_headings("h.csv", b"time_s,heading_deg\n1,359\n").unwrap();
        assert!(!rows[0].magnetic);
        let e = parse_headings("h.csv", b"time_s,heading_deg,extra\n1,2,3\n").unwrap_err().to_string();
        assert!(e.contains("h.csv") && e.contains("magnetic"), "{e}");
    }

    fn tmp(name: &str, text: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("auvnav-logs-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn frames_and_units_convert_to_si_rfu() {
        // Oracle: by hand — FRD (1 forward, 2 right, 3 down) is rfu (2, 1, −3); 1 deg/s is
        // π/180 rad/s; 1 g is 9.80665 m/s².
        let p = tmp(
            "imu.csv",
            "# frame = frd\n# angular_rate_unit = deg/s\n# specific_force_unit = g\ntime_s,wx,wy,wz,fx,fy,fz\n0.1,1,2,3,0,0,-1\n",
        );
        let (rows, st) = read_imu(&p).unwrap();
        let d = std::f64::consts::PI / 180.0;
        assert!((rows[0].w - Vector3::new(2.0 * d, d, -3.0 * d)).norm() < 1e-15);
        assert!((rows[0].f - Vector3::new(0.0, 0.0, 9.80665)).norm() < 1e-12);
        assert_eq!((st.records_read, st.records_used), (1, 1));
        assert_eq!(Frame::Flu.to_rfu([1.0, 2.0, 3.0]), Vector3::new(-2.0, 1.0, 3.0));
    }

    #[test]
    fn every_row_is_used_or_rejected_with_its_line() {
        let p = tmp(
            "dvl.csv",
            "# frame = rfu\n# velocity_unit = kn\ntime_s,vx,vy,vz,valid,beam1,beam2\n\
             1,0,2,0,1,1.0,\n1,0,2,0,1,,\n0.5,0,2,0,1,,\n2,0,nan,0,1,,\n3,0,100,0,1,,\n4,0,2,0\n5,x,x,x,0,,\n6,0,2,0,yes,,\n",
        );
        let (rows, st) = read_dvl(&p).unwrap();
        assert_eq!(st.records_read, 8);
        assert_eq!(st.records_used + st.rejected_total(), 8);
        assert_eq!(rows.len(), 2);
        assert!(rows[1].v.is_none(), "the invalid ping at 5 s is kept as invalid");
        assert!((rows[0].v.unwrap().y - 2.0 * 1852.0 / 3600.0).abs() < 1e-12);
        for (k, n) in [("duplicate time", 1), ("time not increasing", 1), ("non-finite value", 1), ("value out of range", 1), ("wrong column count", 1), ("not a number", 1)] {
            assert_eq!(st.rejected.get(k), Some(&n), "{k}: {:?}", st.rejected);
        }
        assert!(st.messages[0].contains("line 5"), "{}", st.messages[0]);
    }

    /// The `track` column: `bottom`/`water` (any case) read per row, another value rejected
    /// with its reason and line, the beams after it still read; without the column every row
    /// is bottom track.
    #[test]
    fn dvl_track_column_marks_water_rows() {
        let text = "# frame = rfu\n# velocity_unit = m/s\ntime_s,vx,vy,vz,valid,track,beam1\n1,0,1,0,1,bottom,0.5\n2,0,1,0,1,Water,\n3,0,1,0,0,water,\n4,0,1,0,1,sideways,0.5\n";
        let (rows, st) = parse_dvl("d.csv", text.as_bytes()).unwrap();
        assert_eq!(rows.iter().map(|r| r.water).collect::<Vec<_>>(), [false, true, true]);
        assert_eq!((rows[0].beams.clone(), rows[2].v), (vec![Some(0.5)], None));
        assert_eq!((st.records_read, st.records_used, st.rejected.get("bad track")), (4, 3, Some(&1)));
        assert!(st.messages[0].contains("line 7") && st.messages[0].contains("sideways"), "{}", st.messages[0]);
        let (rows, _) = parse_dvl("d.csv", b"# frame = rfu\n# velocity_unit = m/s\ntime_s,vx,vy,vz,valid\n1,0,1,0,1\n").unwrap();
        assert!(!rows[0].water);
    }

    /// Units by hand: 1 deg = π/180 rad, 1 ft = 0.3048 m; a travel time of 0.5 s at
    /// 1500 m/s is 750 m; bad rows are counted with their reason.
    #[test]
    fn fix_and_range_logs_convert_to_si_and_count_bad_rows() {
        let p = tmp("usbl.csv", "# angle_unit = deg
# length_unit = ft
time_s,lat,lon,sigma_north,sigma_east
10,25.5,120,10,20
10,25,120,1,1
20,95,120,1,1
30,25,120,0,1
40,25,120,1
");
        let (rows, st) = read_fixes(&p).unwrap();
        let d = std::f64::consts::PI / 180.0;
        assert_eq!(rows.len(), 1);
        assert!((rows[0].lat - 25.5 * d).abs() < 1e-15 && (rows[0].sigma_east - 20.0 * 0.3048).abs() < 1e-12);
        assert_eq!(st.records_read, 5);
        for (k, n) in [("duplicate time", 1), ("value out of range", 2), ("wrong column count", 1)] {
            assert_eq!(st.rejected.get(k), Some(&n), "{k}: {:?}", st.rejected);
        }
        let p = tmp("ranges.csv", "# angle_unit = deg
# length_unit = m
# sound_speed = 1500 m/s
time_s,beacon_lat,beacon_lon,beacon_depth,travel_time,sigma
5,25,120,400,0.5,1
6,25,120,400,-0.1,1
");
        let (rows, st) = read_ranges(&p).unwrap();
        assert_eq!((rows.len(), st.rejected.get("value out of range")), (1, Some(&1)));
        assert!((rows[0].range - 750.0).abs() < 1e-12 && rows[0].beacon_depth == 400.0);
        for (text, needle) in [
            ("# angle_unit = deg
# length_unit = m
time_s,beacon_lat,beacon_lon,beacon_depth,travel_time,sigma
5,25,120,400,0.5,1
", "sound_speed"),
            ("# angle_unit = deg
# length_unit = m
# sound_speed = 15 m/s
time_s,beacon_lat,beacon_lon,beacon_depth,travel_time,sigma
5,25,120,400,0.5,1
", "line 3"),
            ("# angle_unit = deg
# length_unit = m
time_s,beacon_lat,beacon_lon,beacon_depth,slant,sigma
5,25,120,400,0.5,1
", "expected"),
        ] {
            let p = tmp("ranges.csv", text);
            let e = format!("{:#}", read_ranges(&p).unwrap_err());
            assert!(e.contains("ranges.csv") && e.contains(needle), "{e}");
        }
    }

    #[test]
    fn bad_files_are_errors_naming_the_file() {
        for (text, needle) in [
            ("", "empty file"),
            ("# frame = rfu\n", "no header"),
            ("# frame = rfu\n# depth_unit = m\ntime_s,depth\n", "no data rows"),
            ("time_s,depth\n1,2\n", "depth_unit"),
            ("# depth_unit = furlong\ntime_s,depth\n1,2\n", "line 1"),
            ("# depth_unit = m\ntime,depth\n1,2\n", "line 2"),
        ] {
            let p = tmp("depth.csv", text);
            let e = format!("{:#}", read_depth(&p).unwrap_err());
            assert!(e.contains("depth.csv") && e.contains(needle), "{text:?}: {e}");
        }
    }
}
