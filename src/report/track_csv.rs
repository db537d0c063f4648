//! Writing `track.csv` in the common schema ([`crate::nav::track`]): the header of
//! [`track_header`] with the mode's extras, then one [`TrackRow`] per line, flushed row by row
//! when asked (a live run's file is readable while it runs).

use crate::nav::track::{track_header, TrackRow};
use crate::error::{Error, Result};
use crate::report::api::{Style, Table};
use std::path::{Path, PathBuf};

/// A `track.csv` being written: the header, then one row per [`TrackWriter::write`].
pub struct TrackWriter {
    w: csv::Writer<std::fs::File>,
    path: PathBuf,
    columns: usize,
    flush_each: bool,
}

impl TrackWriter {
    /// Create `path` and write the header: the common columns, then `extras`.
    pub fn create(path: &Path, extras: &[&str], flush_each: bool) -> Result<TrackWriter> {
        let mut w = csv::Writer::from_path(path).map_err(|e| Error::write(path, e))?;
        let header = track_header(extras);
        w.write_record(&header).map_err(|e| Error::write(path, e))?;
        Ok(TrackWriter { w, path: path.to_path_buf(), columns: header.len(), flush_each })
    }

    /// Write one row (flushed if asked at [`TrackWriter::create`]).
    pub fn write(&mut self, r: &TrackRow) -> Result<()> {
        let f = r.fields();
        debug_assert_eq!(f.len(), self.columns, "a row of {} fields under {} columns", f.len(), self.columns);
        self.w.write_record(&f).map_err(|e| Error::write(&self.path, e))?;
        if self.flush_each {
            self.w.flush().map_err(|e| Error::write(&self.path, e))?;
        }
        Ok(())
    }

    /// Flush what was written so far (the file readable up to the last row).
    pub fn flush(&mut self) -> Result<()> {
        self.w.flush().map_err(|e| Error::write(&self.path, e))
    }

    /// Flush the file.
    pub fn finish(mut self) -> Result<()> {
        self.w.flush().map_err(|e| Error::write(&self.path, e))
    }
}

/// A whole track as a [`Table`] named `track`: the common columns of [`track_header`] and
/// `extras`, printed as [`TrackRow::fields`] prints them (fixed decimals, a non-finite value
/// as an empty cell; extras that are whole numbers without decimals).
pub(crate) fn track_table(rows: &[TrackRow], extras: &[&str]) -> Table {
    let header = track_header(extras);
    let col = |f: &dyn Fn(&TrackRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let fx = |d| Style::Fixed(d);
    let common: [(usize, &dyn Fn(&TrackRow) -> f64); 17] = [
        (3, &|r| r.t),
        (9, &|r| r.lat_deg),
        (9, &|r| r.lon_deg),
        (3, &|r| r.east_m),
        (3, &|r| r.north_m),
        (3, &|r| r.depth_m),
        (4, &|r| r.v_east),
        (4, &|r| r.v_north),
        (4, &|r| r.v_up),
        (4, &|r| r.heading_deg),
        (4, &|r| r.pitch_deg),
        (4, &|r| r.roll_deg),
        (3, &|r| r.sigma_east_m),
        (3, &|r| r.sigma_north_m),
        (4, &|r| r.sigma_v_east),
        (4, &|r| r.sigma_v_north),
        (4, &|r| r.sigma_heading_deg),
    ];
    let mut t = Table::new("track");
    for (k, (d, f)) in common.iter().enumerate() {
        t = t.num_or_blank(header[k], fx(*d), col(*f));
    }
    t = t
        .text(header[17], rows.iter().map(|r| r.status.clone()).collect())
        .num_or_blank(header[18], fx(3), col(&|r| r.nis))
        .num_or_blank(header[19], fx(6), col(&|r| r.lag_s));
    for (j, name) in extras.iter().enumerate() {
        t = t.num_or_blank(name, Style::WholeOrFixed(6), col(&|r| r.extras.get(j).copied().unwrap_or(f64::NAN)));
    }
    t
}

/// A track as GeoJSON (RFC 7946: positions are [lon, lat]): one LineString feature per
/// (properties, positions), as pretty JSON text.
pub(crate) fn geojson(lines: &[(serde_json::Value, Vec<serde_json::Value>)]) -> String {
    let parts: Vec<(serde_json::Value, Vec<Vec<serde_json::Value>>)> = lines.iter().map(|(p, c)| (p.clone(), vec![c.clone()])).collect();
    geojson_parts(&parts)
}

/// A track in parts as GeoJSON: one feature per (properties, parts), a LineString when it has
/// one part, else a MultiLineString with a line per part (a dead-reckoned track broken at its
/// gaps, crate::nav::dr_driver: nothing is drawn across them).
pub(crate) fn geojson_parts(lines: &[(serde_json::Value, Vec<Vec<serde_json::Value>>)]) -> String {
    let features: Vec<serde_json::Value> = lines
        .iter()
        .map(|(props, parts)| match parts.as_slice() {
            [one] => feature(props, "LineString", serde_json::json!(one)),
            _ => feature(props, "MultiLineString", serde_json::json!(parts)),
        })
        .collect();
    collection(features)
}

/// A GeoJSON feature of `kind` with its coordinates.
fn feature(props: &serde_json::Value, kind: &str, coordinates: serde_json::Value) -> serde_json::Value {
    let geometry = serde_json::json!({"type": kind, "coordinates": coordinates});
    serde_json::json!({"type": "Feature", "properties": props, "geometry": geometry})
}

/// The features as a collection, pretty JSON text.
fn collection(features: Vec<serde_json::Value>) -> String {
    let v = serde_json::json!({"type": "FeatureCollection", "features": features});
    serde_json::to_string_pretty(&v).unwrap_or_default() + "\n"
}

/// `track.geojson` written as the positions arrive, one LineString feature per line, the text
/// byte for byte that of `geojson` on the whole lines: the collection is printed once with a
/// placeholder for each line's coordinates, and each position is printed where its
/// placeholder was, with the indentation the pretty printer gives it. Only the current
/// position is in memory.
pub struct GeoJsonStream<W: std::io::Write = std::io::BufWriter<std::fs::File>> {
    w: W,
    path: PathBuf,
    /// The text between the placeholders (one more than the lines), and each placeholder's
    /// indentation.
    pieces: Vec<String>,
    indent: Vec<String>,
    /// The line being written, and its positions so far.
    line: usize,
    count: u64,
}

impl GeoJsonStream<Vec<u8>> {
    /// The same text into memory (`name` for error messages): [`GeoJsonStream::into_text`].
    pub fn in_memory(name: &str, props: &[serde_json::Value]) -> Result<GeoJsonStream<Vec<u8>>> {
        let (pieces, indent) = placeholders(props)?;
        let mut w = Vec::new();
        w.extend_from_slice(pieces[0].as_bytes());
        Ok(GeoJsonStream { w, path: PathBuf::from(name), pieces, indent, line: 0, count: 0 })
    }

    /// End the lines not yet ended; the text.
    pub fn into_text(mut self) -> Result<String> {
        while self.line + 1 < self.pieces.len() {
            self.next_line()?;
        }
        String::from_utf8(self.w).map_err(|_| Error::invalid("track.geojson", "not UTF-8"))
    }
}

/// The collection's text cut at each line's coordinates placeholder, and each placeholder's
/// indentation.
fn placeholders(props: &[serde_json::Value]) -> Result<(Vec<String>, Vec<String>)> {
    let mark = |i: usize| format!("@@auvnav-coordinates-{i}@@");
    let features = props.iter().enumerate().map(|(i, p)| feature(p, "LineString", serde_json::json!(mark(i)))).collect();
    let mut text = collection(features);
    let (mut pieces, mut indent) = (Vec::new(), Vec::new());
    for i in 0..props.len() {
        let m = format!("\"{}\"", mark(i));
        let at = text.find(&m).ok_or_else(|| Error::invalid("properties", "a GeoJSON line's properties hold its placeholder"))?;
        let line_start = text[..at].rfind('\n').map(|k| k + 1).unwrap_or(0);
        indent.push(text[line_start..at].chars().take_while(|c| *c == ' ').collect());
        pieces.push(text[..at].to_string());
        text = text[at + m.len()..].to_string();
    }
    pieces.push(text);
    Ok((pieces, indent))
}

impl GeoJsonStream {
    /// Create `path` for one line per properties in `props`, and begin the first.
    pub fn create(path: &Path, props: &[serde_json::Value]) -> Result<GeoJsonStream> {
        let (pieces, indent) = placeholders(props)?;
        use std::io::Write;
        let f = std::fs::File::create(path).map_err(|e| Error::write(path, e))?;
        let mut w = std::io::BufWriter::new(f);
        w.write_all(pieces[0].as_bytes()).map_err(|e| Error::write(path, e))?;
        Ok(GeoJsonStream { w, path: path.to_path_buf(), pieces, indent, line: 0, count: 0 })
    }
}

impl<W: std::io::Write> GeoJsonStream<W> {
    /// The next position of the current line (RFC 7946: [lon, lat], degrees).
    pub fn position(&mut self, lon_deg: f64, lat_deg: f64) -> Result<()> {
        let item = serde_json::to_string_pretty(&serde_json::json!([lon_deg, lat_deg])).unwrap_or_default();
        let pad = format!("{}  ", self.indent[self.line]);
        let mut out = String::from(if self.count == 0 { "[\n" } else { ",\n" });
        for (k, l) in item.lines().enumerate() {
            if k > 0 {
                out.push('\n');
            }
            out.push_str(&pad);
            out.push_str(l);
        }
        self.count += 1;
        self.w.write_all(out.as_bytes()).map_err(|e| Error::write(&self.path, e))
    }

    /// End the current line and begin the next (or end the file after the last).
    pub fn next_line(&mut self) -> Result<()> {
        let close = if self.count == 0 { "[]".to_string() } else { format!("\n{}]", self.indent[self.line]) };
        self.line += 1;
        self.count = 0;
        let piece = &self.pieces[self.line];
        self.w.write_all(close.as_bytes()).and_then(|_| self.w.write_all(piece.as_bytes())).map_err(|e| Error::write(&self.path, e))
    }

    /// Flush what was written so far.
    pub fn flush(&mut self) -> Result<()> {
        self.w.flush().map_err(|e| Error::write(&self.path, e))
    }

    /// End the lines not yet ended and flush.
    pub fn finish(mut self) -> Result<()> {
        while self.line + 1 < self.pieces.len() {
            self.next_line()?;
        }
        self.flush()
    }
}

/// The parts of a dead-reckoned track between its gaps: a row of status `gap` (position held,
/// not measured) ends a part and belongs to none, a `restart` row begins a new one.
pub fn segments(track: &[TrackRow]) -> Vec<&[TrackRow]> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, r) in track.iter().enumerate() {
        match r.status.as_str() {
            "gap" => {
                if i > start {
                    out.push(&track[start..i]);
                }
                start = i + 1;
            }
            "restart" => {
                if i > start {
                    out.push(&track[start..i]);
                }
                start = i;
            }
            _ => {}
        }
    }
    if track.len() > start {
        out.push(&track[start..]);
    }
    out
}

/// The most points a drawn line keeps ([`Thinned`]): the figure's lines (`track.svg`) and the
/// report page's track and updates.
pub const MAX_DRAWN_POINTS: usize = 5000;

/// A line's points (track rows, update records, figure points) thinned as they arrive, in
/// memory that does not grow with the line: every point while there are at most `max`; past
/// that the points at every s-th index, s doubled (every other kept point dropped) each time
/// more than `max` are kept — evenly spaced in index, so in time for a regular clock — plus,
/// always, the first and last point of each part and each break between parts
/// ([`Thinned::push_break`]: a gap of a dead-reckoned track). A line of at most `max` points
/// comes out whole. Kept: at most `max` points, and the ends of each part and its break.
#[derive(Debug, Clone)]
pub struct Thinned<T> {
    max: usize,
    stride: u64,
    n: u64,
    /// (index, point, pinned: a part's end or a break).
    kept: Vec<(u64, T, bool)>,
    pinned: usize,
    last: Option<(u64, T)>,
    part_start: bool,
}

impl<T: Clone> Thinned<T> {
    /// Keep at most `max` (≥ 2) points besides the parts' ends and breaks.
    pub fn new(max: usize) -> Thinned<T> {
        Thinned { max: max.max(2), stride: 1, n: 0, kept: Vec::new(), pinned: 0, last: None, part_start: true }
    }

    /// The next point.
    pub fn push(&mut self, x: T) {
        let i = self.n;
        self.n += 1;
        let pin = std::mem::replace(&mut self.part_start, false);
        if pin || i % self.stride == 0 {
            self.kept.push((i, x.clone(), pin));
            self.pinned += pin as usize;
        }
        self.last = Some((i, x));
        while self.kept.len() - self.pinned > self.max {
            self.stride *= 2;
            let s = self.stride;
            self.kept.retain(|(i, _, pin)| *pin || i % s == 0);
        }
    }

    /// End the current part (its last point kept) and keep `sep`, the break; the next point
    /// begins a new part.
    pub fn push_break(&mut self, sep: T) {
        self.close_part();
        let i = self.n;
        self.n += 1;
        self.kept.push((i, sep, true));
        self.pinned += 1;
        self.part_start = true;
    }

    fn close_part(&mut self) {
        if let Some((i, x)) = self.last.take() {
            match self.kept.last_mut() {
                // Kept already (on the stride): pin it, or a coarser stride would drop it.
                Some(k) if k.0 == i => {
                    if !k.2 {
                        k.2 = true;
                        self.pinned += 1;
                    }
                }
                _ => {
                    self.kept.push((i, x, true));
                    self.pinned += 1;
                }
            }
        }
    }

    /// Points (and breaks) seen.
    pub fn seen(&self) -> u64 {
        self.n
    }

    /// The points kept, in order.
    pub fn finish(mut self) -> Vec<T> {
        self.close_part();
        self.kept.into_iter().map(|k| k.1).collect()
    }

    /// [`Thinned`] of a whole line.
    pub fn of(points: impl IntoIterator<Item = T>, max: usize, is_break: impl Fn(&T) -> bool) -> Vec<T> {
        let mut t = Thinned::new(max);
        for p in points {
            if is_break(&p) {
                t.push_break(p);
            } else {
                t.push(p);
            }
        }
        t.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_track_table_prints_as_track_rows_do() {
        let row = |t: f64, nis: f64, extra: f64| TrackRow {
            t,
            lat_deg: 30.123456789123,
            lon_deg: -120.5,
            east_m: 1.23456,
            north_m: -0.0004,
            depth_m: f64::NAN,
            v_east: 0.5,
            v_north: 1e-9,
            v_up: f64::NAN,
            heading_deg: 359.99995,
            pitch_deg: f64::INFINITY,
            roll_deg: -1.0,
            sigma_east_m: 1.0,
            sigma_north_m: 2.0,
            sigma_v_east: 0.1,
            sigma_v_north: 0.1,
            sigma_heading_deg: f64::NAN,
            status: "updated".into(),
            nis,
            lag_s: 0.000_001_5,
            extras: vec![extra, 3.0],
        };
        let rows = [row(1.0, 0.5, 2.5), row(2.0005, f64::NAN, 7.0)];
        let t = track_table(&rows, &["a", "b"]);
        assert_eq!(t.headers(), track_header(&["a", "b"]));
        // Oracle: TrackRow::fields, the row-by-row writer's own format.
        for (i, r) in rows.iter().enumerate() {
            let cells: Vec<String> = (0..t.columns.len()).map(|j| t.cell(i, j)).collect();
            assert_eq!(cells, r.fields());
        }
    }

    #[test]
    fn segments_break_at_gaps_and_restarts() {
        let r = |status: &str| TrackRow {
            t: 0.0,
            lat_deg: 0.0,
            lon_deg: 0.0,
            east_m: 0.0,
            north_m: 0.0,
            depth_m: 0.0,
            v_east: 0.0,
            v_north: 0.0,
            v_up: 0.0,
            heading_deg: 0.0,
            pitch_deg: 0.0,
            roll_deg: 0.0,
            sigma_east_m: 0.0,
            sigma_north_m: 0.0,
            sigma_v_east: 0.0,
            sigma_v_north: 0.0,
            sigma_heading_deg: 0.0,
            status: status.into(),
            nis: 0.0,
            lag_s: 0.0,
            extras: vec![],
        };
        let track: Vec<TrackRow> = ["updated", "updated", "gap", "gap", "restart", "updated", "restart", "gap"].iter().map(|s| r(s)).collect();
        let parts = segments(&track);
        let lens: Vec<usize> = parts.iter().map(|p| p.len()).collect();
        assert_eq!(lens, [2, 2, 1]);
        assert_eq!(parts[1][0].status, "restart");
        let g: serde_json::Value = serde_json::from_str(&geojson_parts(&[(serde_json::json!({}), vec![vec![], vec![]])])).unwrap();
        assert_eq!(g["features"][0]["geometry"]["type"], "MultiLineString");
        let g: serde_json::Value = serde_json::from_str(&geojson(&[(serde_json::json!({}), vec![])])).unwrap();
        assert_eq!(g["features"][0]["geometry"]["type"], "LineString");
    }

    #[test]
    fn thinning_keeps_short_lines_whole_and_every_break_and_part_end_of_long_ones() {
        let nan = |p: &(f64, f64)| !(p.0.is_finite() && p.1.is_finite());
        // A line of at most `max` points comes out whole (the figure of a short log is unchanged).
        let line: Vec<(f64, f64)> = (0..500).map(|i| (i as f64, (i as f64).sin())).collect();
        assert_eq!(Thinned::of(line.clone(), 500, nan), line);
        // A long line in parts (breaks at irregular places), thinned to 1000.
        let mut pts = Vec::new();
        let mut parts: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for i in 0..100_000u64 {
            if i % 9973 == 17 || i == 50_001 || i == 50_003 {
                pts.push((f64::NAN, f64::NAN));
                parts.push(Vec::new());
                continue;
            }
            let p = (i as f64, (i % 101) as f64);
            pts.push(p);
            parts.last_mut().unwrap().push(p);
        }
        let thin = Thinned::of(pts.clone(), 1000, nan);
        // Oracle: the undecimated line's parts (split at its breaks, as track_csv::segments and
        // the plot split them): the thinned line has as many, each with the same first and last
        // point, its points a subsequence of the part's, evenly spaced.
        let split = |v: &[(f64, f64)]| -> Vec<Vec<(f64, f64)>> { v.split(nan).map(|s| s.to_vec()).collect() };
        let got = split(&thin);
        assert_eq!(got.len(), parts.len());
        let pinned = 3 * parts.len();
        assert!(thin.len() <= 1000 + pinned, "{} points", thin.len());
        assert!(thin.len() > 500, "{} points", thin.len());
        for (g, p) in got.iter().zip(&parts) {
            assert_eq!((g.first(), g.last()), (p.first(), p.last()));
            let mut it = p.iter();
            assert!(g.iter().all(|x| it.any(|y| y == x)), "not a subsequence");
        }
        let idx: Vec<u64> = thin.iter().filter(|p| !nan(p)).map(|p| p.0 as u64).collect();
        let stride = 128;
        assert!(idx.iter().filter(|&&i| i % stride != 0).count() <= 2 * parts.len(), "not on the stride");
        // Bounded as it goes: the memory at the end is that of the kept points.
        let mut t = Thinned::new(1000);
        for i in 0..1_000_000u64 {
            t.push(i);
        }
        assert!(t.kept.len() <= 1001 && t.seen() == 1_000_000);
        let v = t.finish();
        assert_eq!((v[0], *v.last().unwrap()), (0, 999_999));
    }

    #[test]
    fn the_geojson_stream_is_the_whole_texts_bytes() {
        // Oracle: geojson() of the whole lines, serde_json's own pretty printer.
        let dir = tempfile::tempdir().unwrap();
        let props = [serde_json::json!({"name": "a \"quoted\" line", "stroke": "#1f77b4"}), serde_json::json!({"name": "empty"}), serde_json::json!({"name": "b"})];
        let lines: [Vec<(f64, f64)>; 3] = [(0..7).map(|i| (120.0 + i as f64 * 1e-7, 30.5 - i as f64 * 3e-9)).collect(), vec![], vec![(f64::NAN, 1.0), (-0.0, 2.5e-12)]];
        let p = dir.path().join("t.geojson");
        let mut g = GeoJsonStream::create(&p, &props).unwrap();
        for (k, l) in lines.iter().enumerate() {
            if k > 0 {
                g.next_line().unwrap();
            }
            for &(lon, lat) in l {
                g.position(lon, lat).unwrap();
            }
        }
        g.finish().unwrap();
        let whole: Vec<(serde_json::Value, Vec<serde_json::Value>)> = props
            .iter()
            .zip(&lines)
            .map(|(p, l)| (p.clone(), l.iter().map(|&(lon, lat)| serde_json::json!([lon, lat])).collect()))
            .collect();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), geojson(&whole));
    }
}
