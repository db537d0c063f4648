//! `auvnav process`: recorded or live data through the engine's sources, assembled into the
//! common outputs: `summary.json` (the keys of [`crate::report::summary`], then the mode's
//! own), `track.csv` (the common schema of [`crate::nav::track`] plus the mode's extras) and
//! `track.geojson`; `process pd0` adds `gps_error.csv` (the dead-reckoned position against
//! each GPS fix in the file).
//!
//! - [`logs`]: IMU + DVL (+ depth, USBL/GPS fixes, beacon ranges) CSV logs ([`crate::formats::log_source`] → the Navigator);
//!   track extras `sigma_tilt_east_deg`, `sigma_tilt_north_deg`;
//! - [`pd0`]: a PD0 file's bottom track and compass through the dead reckoner
//!   ([`crate::formats::pd0::source`]), placed on and compared with the file's GPS;
//! - [`waterlinked`]: a Water Linked DVL's JSON stream, a recording or live
//!   ([`crate::formats::waterlinked::source`]).

use crate::earth::local::LocalFrame;
use crate::error::{Error, Result, ResultExt};
use crate::formats::log_source::{run_logs_streamed, AidRecord, AidRecordFile, AidSource, FixResiduals, FixResidualsStream, LogsConfig};
use crate::formats::logs::LogStats;
use crate::formats::pd0::iso_from_epoch;
use crate::formats::pd0::source::{compare, dead_reckon, place_track, reference_fixes, Pd0Options};
use crate::formats::pd0::{self as pd0fmt, Pd0};
use crate::formats::waterlinked::source::{drive_with, Control, End, WlSource};
use crate::math::units::{parse_option_quantity, Dim};
use crate::nav::track::TrackRow;
use crate::report::api::{Outcome, Pd0ProcessOptions, Style, Table, WaterlinkedOptions};
use crate::report::summary::{run_facts, summary, TrackStats};
use crate::report::verdict::{judge, Thresholds, Verdict};
use crate::report::num;
use crate::nav::dr_driver::{Gap, GapCause};
use crate::report::track_csv::{geojson, geojson_parts, segments, track_table, GeoJsonStream, Thinned, TrackWriter, MAX_DRAWN_POINTS};
use serde_json::json;
use std::collections::BTreeMap;
use std::io::BufRead;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Extra columns of the logs mode's track.csv.
pub const LOGS_EXTRAS: [&str; 2] = ["sigma_tilt_east_deg", "sigma_tilt_north_deg"];

/// A finished processing run: the outcome, and what the command prints and draws.
pub(crate) struct ProcessRun {
    /// summary.json, the tables, track.geojson.
    pub outcome: Outcome,
    /// The default output folder's name.
    pub dir_name: String,
    /// The figure's title and its (label, east/north points) lines.
    pub figure: (String, Vec<(&'static str, Vec<(f64, f64)>)>),
    /// The report printed on stderr (counts, rejections), without the "outputs in" line.
    pub text: String,
    /// What the report page (`--report`) draws, for the modes that have one.
    pub page: Option<PageInputs>,
    /// The run's verdict (crate::report::verdict), already in the summary.
    pub verdict: Verdict,
    /// Outputs written as they were produced, waiting in a spill folder ([`Spill`]).
    pub spill: Option<Spill>,
}

/// Outputs of a run written row by row as the run produced them (`process logs`: track.csv and
/// track.geojson), in a temporary folder until [`Spill::move_into`] puts them in the output
/// folder — so a run that fails leaves no output folder behind, as before.
pub(crate) struct Spill {
    dir: tempfile::TempDir,
    /// The files' names.
    pub files: Vec<String>,
}

impl Spill {
    /// Move (or copy, across file systems) the files into `out`.
    pub fn move_into(&self, out: &Path) -> Result<()> {
        for f in &self.files {
            let (from, to) = (self.dir.path().join(f), out.join(f));
            if std::fs::rename(&from, &to).is_err() {
                std::fs::copy(&from, &to).map_err(|e| Error::io("write", &to, e))?;
            }
        }
        Ok(())
    }
}

/// What a run hands the report page (crate::report::html): the track, the update records,
/// the local frame, the gate and the configuration used.
pub(crate) struct PageInputs {
    /// The track rows.
    pub track: Vec<TrackRow>,
    /// Every aiding update record.
    pub records: Vec<crate::nav::UpdateRecord>,
    /// The track's local frame.
    pub frame: LocalFrame,
    /// The χ² gate's probability, if gated.
    pub gate_probability: Option<f64>,
    /// The configuration's name and text.
    pub config: (String, String),
    /// The mode (`process logs`, `process pd0`): pd0's records are its track rows' velocity
    /// updates (crate::report::html::ReportPage::from_dead_reckoning).
    pub mode: &'static str,
    /// The tally of every update record, where `records` holds them thinned (`process logs`).
    #[cfg(feature = "cli")]
    pub tally: Option<crate::report::html::UpdateTally>,
}

/// Where `process logs` puts its track rows: kept (the library's outcome), or written to a
/// [`Spill`] folder as they come (track.csv, flushed at least each second, and track.geojson).
enum TrackSink {
    Memory(Vec<TrackRow>),
    Spill { dir: tempfile::TempDir, csv: TrackWriter, geo: GeoJsonStream, flushed: Instant },
}

impl TrackSink {
    /// A spill folder with track.csv and track.geojson begun (one GeoJSON line per `props`).
    fn spill(props: &[serde_json::Value]) -> Result<TrackSink> {
        let dir = tempfile::Builder::new().prefix("auvnav-track-").tempdir().map_err(|e| Error::io("create spill folder", std::env::temp_dir(), e))?;
        let csv = TrackWriter::create(&dir.path().join("track.csv"), &LOGS_EXTRAS, false)?;
        let geo = GeoJsonStream::create(&dir.path().join("track.geojson"), props)?;
        Ok(TrackSink::Spill { dir, csv, geo, flushed: Instant::now() })
    }

    fn row(&mut self, r: TrackRow) -> Result<()> {
        match self {
            TrackSink::Memory(v) => v.push(r),
            TrackSink::Spill { csv, geo, flushed, .. } => {
                csv.write(&r)?;
                geo.position(r.lon_deg, r.lat_deg)?;
                if flushed.elapsed() >= Duration::from_secs(1) {
                    csv.flush()?;
                    geo.flush()?;
                    *flushed = Instant::now();
                }
            }
        }
        Ok(())
    }

    /// The spill folder (None: in memory).
    fn dir(&self) -> Option<&Path> {
        match self {
            TrackSink::Memory(_) => None,
            TrackSink::Spill { dir, .. } => Some(dir.path()),
        }
    }

    /// Spilled: begin track.geojson's next line (the smoothed track's); kept: nothing.
    fn next_geo_line(&mut self) -> Result<()> {
        match self {
            TrackSink::Memory(_) => Ok(()),
            TrackSink::Spill { geo, .. } => geo.next_line(),
        }
    }

    /// Spilled: a position of track.geojson's present line; kept: nothing.
    fn geo_position(&mut self, lon_deg: f64, lat_deg: f64) -> Result<()> {
        match self {
            TrackSink::Memory(_) => Ok(()),
            TrackSink::Spill { geo, .. } => geo.position(lon_deg, lat_deg),
        }
    }

    /// The kept track, or the spill with its files finished (`more`: other files written
    /// into the spill folder).
    fn finish(self, more: &[&str]) -> Result<(Option<Vec<TrackRow>>, Option<Spill>)> {
        match self {
            TrackSink::Memory(v) => Ok((Some(v), None)),
            TrackSink::Spill { dir, csv, geo, .. } => {
                csv.finish()?;
                geo.finish()?;
                let files = ["track.csv", "track.geojson"].iter().chain(more).map(|f| f.to_string()).collect();
                Ok((None, Some(Spill { dir, files })))
            }
        }
    }
}

fn stem(p: &Path, default: &str) -> String {
    p.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| default.into())
}

fn coords(track: &[TrackRow]) -> Vec<serde_json::Value> {
    track.iter().map(|r| json!([r.lon_deg, r.lat_deg])).collect()
}

fn xy(track: &[TrackRow]) -> Vec<(f64, f64)> {
    track.iter().map(|r| (r.east_m, r.north_m)).collect()
}

/// A dead-reckoned track's parts between its gaps (crate::report::track_csv::segments) as
/// GeoJSON positions, one list per part.
fn coords_parts(track: &[TrackRow]) -> Vec<Vec<serde_json::Value>> {
    segments(track).into_iter().map(coords).collect()
}

/// The parts as figure points, a NaN point between two parts (the plot breaks the line there).
fn xy_parts(track: &[TrackRow]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for (k, part) in segments(track).into_iter().enumerate() {
        if k > 0 {
            out.push((f64::NAN, f64::NAN));
        }
        out.extend(xy(part));
    }
    out
}

/// The gaps of a dead-reckoned track for summary.json, with their cause.
fn gaps_json(gaps: &[Gap], iso: bool) -> Vec<serde_json::Value> {
    gaps.iter()
        .map(|g| {
            let mut v = json!({"from_s": g.from, "to_s": g.to, "length_s": g.to - g.from, "cause": g.cause.name(), "pings_inside": g.pings, "restarted": g.closed});
            if iso {
                v["from"] = json!(iso_from_epoch(g.from));
                v["to"] = json!(iso_from_epoch(g.to));
            }
            v
        })
        .collect()
}

/// The degraded-verdict reason of a track with gaps (None without).
fn gaps_reason(gaps: &[Gap], max_gap: f64) -> Option<String> {
    if gaps.is_empty() {
        return None;
    }
    let mut causes: BTreeMap<&str, usize> = BTreeMap::new();
    for g in gaps {
        *causes.entry(g.cause.name()).or_default() += 1;
    }
    let causes: Vec<String> = causes.iter().map(|(c, n)| format!("{n} {c}")).collect();
    let total: f64 = gaps.iter().map(|g| g.to - g.from).sum();
    Some(format!(
        "{} gap(s) longer than the maximum gap of {max_gap} s ({}; {total:.0} s in all): dead reckoning stopped across them, the position after a gap is not tied by measurement to the one before",
        gaps.len(),
        causes.join(", ")
    ))
}

/// `fixes.csv`: every fix, range and heading measurement of a log run, one row each — its
/// log and line, times, outcome, NIS, the forward filter's innovation before it (prior −
/// measurement, what the vehicle knew) and, with smoothing, the residual after the RTS pass
/// (smoothed − measurement); north/east m for fixes, `a` = range m or heading deg otherwise.
fn aid_table(records: &[crate::formats::log_source::AidRecord], smoothed: Option<&[Option<[f64; 2]>]>) -> Table {
    let scale = |a: &crate::formats::log_source::AidRecord| if a.source == AidSource::Heading { 1f64.to_degrees() } else { 1.0 };
    let col = |f: &dyn Fn(&crate::formats::log_source::AidRecord, usize) -> f64| records.iter().enumerate().map(|(i, a)| f(a, i)).collect::<Vec<f64>>();
    let sm = |i: usize, k: usize| smoothed.and_then(|s| s[i]).map(|r| r[k]).unwrap_or(f64::NAN);
    Table::new("fixes")
        .text("log", records.iter().map(|a| a.source.name().to_string()).collect())
        .num("line", Style::Plain, col(&|a, _| a.line as f64))
        .num("t_s", Style::Fixed(3), col(&|a, _| a.t))
        .num("t_state_s", Style::Fixed(3), col(&|a, _| a.t_state))
        .text("status", records.iter().map(|a| a.status.to_string()).collect())
        .num_or_blank("nis", Style::Fixed(3), col(&|a, _| a.nis))
        .num_or_blank("forward_north_or_a", Style::Fixed(3), col(&|a, _| a.innovation[0] * scale(a)))
        .num_or_blank("forward_east_m", Style::Fixed(3), col(&|a, _| a.innovation[1]))
        .num_or_blank("smoothed_north_or_a", Style::Fixed(3), col(&|a, i| sm(i, 0) * scale(a)))
        .num_or_blank("smoothed_east_m", Style::Fixed(3), col(&|_, i| sm(i, 1)))
}

/// Where `process logs` puts its fix, range and heading records: kept (for the library's
/// outcome, and for the smoothed residuals of `--smooth`), or written to `fixes.csv` in the
/// spill folder as they come (the file made at the first record: no records, no file, as the
/// table); the fix metrics of summary.json accumulated either way ([`FixResidualsStream`]).
struct FixesSink {
    kept: Option<Vec<AidRecord>>,
    file: Option<(std::path::PathBuf, Option<csv::Writer<std::fs::File>>)>,
    /// Spilled with smoothing: the records wait in a temporary file for the smoothed track.
    held: Option<AidRecordFile>,
    metrics: [FixResidualsStream; 3],
    gps: usize,
    error: Option<Error>,
}

impl FixesSink {
    /// Records kept (`spill` None), or written into the folder `spill` — with `smooth` only
    /// after the smoothed track is known: until then in an [`AidRecordFile`].
    fn new(spill: Option<&Path>, smooth: bool) -> Result<FixesSink> {
        let held = match (spill, smooth) {
            (Some(_), true) => Some(AidRecordFile::new().map_err(|e| Error::io("create a temporary file in", std::env::temp_dir(), e))?),
            _ => None,
        };
        Ok(FixesSink {
            kept: spill.is_none().then(Vec::new),
            file: spill.filter(|_| !smooth).map(|d| (d.join("fixes.csv"), None)),
            held,
            metrics: [AidSource::Usbl, AidSource::Gps, AidSource::Range].map(FixResidualsStream::new),
            gps: 0,
            error: None,
        })
    }

    fn push(&mut self, a: &AidRecord) {
        if self.error.is_some() {
            return;
        }
        self.gps += (a.source == AidSource::Gps) as usize;
        if let Err(e) = self.write(a) {
            self.error = Some(e);
        }
    }

    fn write(&mut self, a: &AidRecord) -> Result<()> {
        for m in &mut self.metrics {
            m.push(a)?;
        }
        if let Some(v) = &mut self.kept {
            v.push(*a);
        }
        if let Some(h) = &mut self.held {
            h.push(a).map_err(|e| Error::io("write a temporary file in", std::env::temp_dir(), e))?;
        }
        if let Some((path, w)) = &mut self.file {
            let path: &Path = path;
            // The row as the table prints it (aid_table of this one record).
            let t = aid_table(std::slice::from_ref(a), None);
            if w.is_none() {
                let mut new = csv::Writer::from_path(path).map_err(|e| Error::write(path, e))?;
                new.write_record(t.headers()).map_err(|e| Error::write(path, e))?;
                *w = Some(new);
            }
            let row: Vec<String> = (0..t.columns.len()).map(|j| t.cell(0, j)).collect();
            w.as_mut().expect("the writer").write_record(&row).map_err(|e| Error::write(path, e))?;
        }
        Ok(())
    }

    /// The kept records, the metrics of a source, whether fixes.csv was written (flushed),
    /// the GPS records and the held records.
    fn finish(self) -> Result<(Option<Vec<AidRecord>>, [FixResiduals; 3], bool, usize, Option<AidRecordFile>)> {
        if let Some(e) = self.error {
            return Err(e);
        }
        let mut written = false;
        if let Some((path, Some(mut w))) = self.file {
            w.flush().map_err(|e| Error::io("write", &path, e))?;
            written = true;
        }
        let [a, b, c] = self.metrics;
        Ok((self.kept, [a.finish()?, b.finish()?, c.finish()?], written, self.gps, self.held))
    }
}

/// The records of a spilled `--smooth` run ([`FixesSink`]'s held file, in `t_state` order)
/// met with the smoothed track in its walk: each record's residual at its epoch
/// (crate::nav::smoothing::aid_residual, the epoch [`crate::nav::smoothing::aid_residuals_walk`]
/// matches), its fixes.csv row written, the smoothed metrics accumulated
/// ([`FixResiduals::of_smoothed`]'s, bit for bit).
struct HeldFixes {
    reader: crate::formats::log_source::AidRecordReader,
    next: Option<AidRecord>,
    path: std::path::PathBuf,
    w: Option<csv::Writer<std::fs::File>>,
    /// Per fix source (usbl, gps, ranges): Σ e², the distances.
    smoothed: [(f64, crate::formats::log_source::OrderStatistics); 3],
}

impl HeldFixes {
    fn new(file: AidRecordFile, path: std::path::PathBuf) -> Result<HeldFixes> {
        let tmp = |e| Error::io("read a temporary file in", std::env::temp_dir(), e);
        let mut reader = file.reader().map_err(tmp)?;
        let next = reader.next_record().map_err(tmp)?;
        let stats = || (std::iter::empty::<f64>().sum(), crate::formats::log_source::OrderStatistics::new(crate::formats::log_source::OrderStatistics::IN_MEMORY));
        Ok(HeldFixes { reader, next, path, w: None, smoothed: [stats(), stats(), stats()] })
    }

    /// The records whose epoch is `e` (or, past the track's end, None: their residual).
    fn at_epoch(&mut self, earth: &dyn crate::earth::EarthModel, e: Option<&crate::nav::SmoothedEpoch>) -> Result<()> {
        while let Some(a) = self.next {
            let residual = match e {
                Some(e) if e.t >= a.t_state - 1e-6 => a.event.and_then(|ev| crate::nav::smoothing::aid_residual(earth, std::slice::from_ref(e), a.t_state, &ev)),
                Some(_) => return Ok(()),
                None => None,
            };
            self.record(&a, residual)?;
            self.next = self.reader.next_record().map_err(|e| Error::io("read a temporary file in", std::env::temp_dir(), e))?;
        }
        Ok(())
    }

    fn record(&mut self, a: &AidRecord, residual: Option<[f64; 2]>) -> Result<()> {
        let t = aid_table(std::slice::from_ref(a), Some(&[residual]));
        let path: &Path = &self.path;
        if self.w.is_none() {
            let mut new = csv::Writer::from_path(path).map_err(|e| Error::write(path, e))?;
            new.write_record(t.headers()).map_err(|e| Error::write(path, e))?;
            self.w = Some(new);
        }
        let row: Vec<String> = (0..t.columns.len()).map(|j| t.cell(0, j)).collect();
        self.w.as_mut().expect("the writer").write_record(&row).map_err(|e| Error::write(path, e))?;
        if let Some(k) = [AidSource::Usbl, AidSource::Gps, AidSource::Range].iter().position(|s| *s == a.source) {
            let norm = |e: [f64; 2]| if a.source == AidSource::Range { e[0].abs() } else { e[0].hypot(e[1]) };
            if let Some(d) = residual.map(norm).filter(|d| d.is_finite()) {
                self.smoothed[k].0 += d * d;
                self.smoothed[k].1.push(d)?;
            }
        }
        Ok(())
    }

    /// The records after the track's last epoch; the forward metrics `forward` with the
    /// smoothed ones added, and whether fixes.csv was written.
    fn finish(mut self, earth: &dyn crate::earth::EarthModel, forward: &[FixResiduals; 3]) -> Result<([FixResiduals; 3], bool)> {
        self.at_epoch(earth, None)?;
        let written = match self.w {
            Some(mut w) => {
                w.flush().map_err(|e| Error::io("write", &self.path, e))?;
                true
            }
            None => false,
        };
        let mut out = forward.clone();
        for (r, (sum_sq, mut d)) in out.iter_mut().zip(self.smoothed) {
            if !d.is_empty() {
                r.smoothed_rms_m = Some((sum_sq / d.len() as f64).sqrt());
                (r.smoothed_cep50_m, r.smoothed_cep95_m) = (Some(d.rank_quantile(0.5)?), Some(d.rank_quantile(0.95)?));
            }
        }
        Ok((out, written))
    }
}

/// What the innovations say of the declared noise (crate::analysis::noise_check): a line on
/// the printout for each flagged aid, `noise_check` in the summary, and the verdict's noise
/// rule (crate::report::verdict::Verdict::noise) applied before the verdict goes into the
/// summary. Shared by `process logs` and `process bag`.
fn noise_and_verdict(noise: Vec<crate::analysis::noise_check::NoiseSuggestion>, mut verdict: Verdict, summary: &mut serde_json::Value, text: &mut String) -> Verdict {
    for s in noise.iter().filter(|s| s.flagged) {
        *text += &format!("{}\n", s.line());
    }
    verdict.noise(&noise);
    verdict.insert_into(summary);
    summary["noise_check"] = json!(noise);
    verdict
}

/// `process logs CONFIG.toml`.
/// With `smooth`, the RTS-smoothed track too (`track_smoothed`, summary `smoothed`).
///
/// Memory. With `spill` (the command) nothing grows with the log's length (with `smooth` the
/// smoother's store, its track and the fix records go to temporary files past their budgets,
/// docs/postprocessing.md "Memory of the smoother"): each
/// track row is written to track.csv (flushed at least each second) and its position to
/// track.geojson (crate::report::track_csv::GeoJsonStream) as the navigator produces it, in a
/// [`Spill`] folder; the summary's track statistics are accumulated row by row
/// (crate::report::summary::TrackStats) and the noise check record by record; the figure and
/// the report page draw at most [`MAX_DRAWN_POINTS`] points of each line and the page at most
/// as many update records ([`Thinned`]: evenly spaced, with the first and last). Without
/// (the library's [`crate::report::api::process_logs`]) the track is a table of the outcome.
pub(crate) fn logs(config: &Path, smooth: bool, spill: bool) -> Result<ProcessRun> {
    use crate::formats::bounded::{read_text_file, MAX_CONFIG_FILE};
    let text = read_text_file(config, MAX_CONFIG_FILE as usize, MAX_CONFIG_FILE)?;
    let cfg = LogsConfig::from_str(&text, &config.display().to_string())?;
    let config_text = text;
    let base = config.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut setup = cfg.resolve(&base).with_context(|| format!("in configuration {}", config.display()))?;
    setup.smoothing = smooth.then(crate::nav::SmoothingConfig::default);
    let dir_name = format!("process-{}", stem(config, "logs"));
    let (lat0, lon0, _) = setup.position;
    let frame = LocalFrame::new(lat0.to_degrees(), lon0.to_degrees());
    let geo_props = json!({"name": "SINS/DVL", "source": config.display().to_string(), "stroke": "#1f77b4"});
    let smooth_props = json!({"name": "SINS/DVL smoothed (RTS)", "source": config.display().to_string(), "stroke": "#d62728"});
    let mut sink = match spill {
        true => {
            let props: Vec<serde_json::Value> = std::iter::once(geo_props.clone()).chain(smooth.then(|| smooth_props.clone())).collect();
            TrackSink::spill(&props)?
        }
        false => TrackSink::Memory(Vec::new()),
    };
    let mut stats = TrackStats::default();
    let (mut fig, mut page_track, mut page_records) = (Thinned::new(MAX_DRAWN_POINTS), Thinned::new(MAX_DRAWN_POINTS), Thinned::new(MAX_DRAWN_POINTS));
    // The page's numbers are of every record, its plots of the thinned ones.
    #[cfg(feature = "cli")]
    let mut page_tally = crate::report::html::UpdateTally::default();
    let mut noise = crate::analysis::noise_check::NoiseCheck::new();
    let mut epochs: BTreeMap<&'static str, usize> = BTreeMap::new();
    let mut sink_error = None;
    // The fix records are kept for the library's outcome, else written to the spill folder as
    // they come — with smoothing held in a temporary file until the smoothed track gives their
    // residuals.
    let mut fixes = FixesSink::new(sink.dir(), smooth)?;
    let mut run = run_logs_streamed(&setup, |rec, nav, status| {
        if let Some(sol) = nav.solution() {
            let mut row = TrackRow::from_solution(&sol, rec, status, &frame);
            row.extras = vec![sol.sigma_tilt[0].to_degrees(), sol.sigma_tilt[1].to_degrees()];
            stats.push(&row);
            fig.push((row.east_m, row.north_m));
            if let Some(r) = rec {
                page_records.push(*r);
                #[cfg(feature = "cli")]
                page_tally.push(&crate::report::html::Update::from(r));
                noise.push(r);
                *epochs.entry(r.status.name()).or_default() += 1;
            }
            page_track.push(row.clone());
            if sink_error.is_none() {
                sink_error = sink.row(row).err();
            }
        }
    }, |a| fixes.push(a))?;
    let (kept, fix_stream, fixes_written, gps_fixes, held) = fixes.finish()?;
    run.aid_records = kept.unwrap_or_default();
    if let Some(e) = sink_error {
        return Err(e);
    }
    // With smoothing: the smoothed track, and each fix's, range's and heading's residual
    // against it (crate::nav::smoothing::aid_residual), beside the forward innovation. Spilled:
    // the smoothed epochs stay in the smoother's temporary file past a budget
    // (crate::nav::SmoothedTrack) and are walked in time order into track_smoothed.csv and
    // the GeoJSON's second line; kept (the library's outcome) as a table.
    let title = format!("{} — SINS/DVL", config.file_name().map(|s| s.to_string_lossy()).unwrap_or_default());
    let mut figure = (title, vec![("SINS/DVL closed loop", fig.finish())]);
    let mut more_files: Vec<&str> = if fixes_written { vec!["fixes.csv"] } else { vec![] };
    let mut held_metrics = None;
    let (smoothed, smoothed_residuals) = if smooth {
        let budget = if sink.dir().is_some() { crate::nav::smoothing::DEFAULT_TRACK_BYTES } else { usize::MAX };
        let (mut sm, st) = run.navigator.smooth_track(budget)?;
        let earth = run.navigator.config().earth.model();
        // The held records meet the track in its walk; out of t_state order (not seen: the
        // engine applies them in time order) they are read back and matched as kept ones.
        let tmp = |e| Error::io("read a temporary file in", std::env::temp_dir(), e);
        let mut held = match (held, sink.dir()) {
            (Some(h), Some(dir)) if h.in_state_order() => Some(HeldFixes::new(h, dir.join("fixes.csv"))?),
            (Some(h), _) => {
                let mut r = h.reader().map_err(tmp)?;
                while let Some(a) = r.next_record().map_err(tmp)? {
                    run.aid_records.push(a);
                }
                None
            }
            (None, _) => None,
        };
        let at: Vec<(f64, Option<crate::nav::Event>)> = run.aid_records.iter().map(|a| (a.t_state, a.event)).collect();
        let residuals = crate::nav::smoothing::aid_residuals_walk(earth.as_ref(), &mut sm, &at)?;
        let mut thin = Thinned::new(MAX_DRAWN_POINTS);
        let mut kept = Vec::new();
        let mut csv = match sink.dir() {
            Some(dir) => Some(TrackWriter::create(&dir.join("track_smoothed.csv"), &[], false)?),
            None => None,
        };
        sink.next_geo_line()?;
        sm.for_each(|e| {
            if let Some(h) = &mut held {
                h.at_epoch(earth.as_ref(), Some(e))?;
            }
            let r = e.track_row(&frame);
            thin.push((r.east_m, r.north_m));
            match &mut csv {
                Some(w) => {
                    w.write(&r)?;
                    sink.geo_position(r.lon_deg, r.lat_deg)
                }
                None => {
                    kept.push(r);
                    Ok(())
                }
            }
        })?;
        figure.1.push(("RTS smoothed", thin.finish()));
        if let Some(h) = held {
            let (metrics, written) = h.finish(earth.as_ref(), &fix_stream)?;
            held_metrics = Some(metrics);
            if written {
                more_files.push("fixes.csv");
            }
        }
        if let Some(w) = csv {
            w.finish()?;
            more_files.push("track_smoothed.csv");
        }
        (Some((kept, sm.len(), st)), Some(residuals))
    } else {
        (None, None)
    };
    let nav = &run.navigator;
    let sol = nav.solution().expect("aligned");
    let counts = nav.counts();
    // The track's outputs: spilled (track.csv and track.geojson written), or in memory.
    let (track, spill) = sink.finish(&more_files)?;
    let geo = match &track {
        Some(track) => {
            let mut geo_lines = vec![(geo_props, coords(track))];
            if let Some((rows, _, _)) = &smoothed {
                geo_lines.push((smooth_props, coords(rows)));
            }
            Some(geojson(&geo_lines))
        }
        None => None,
    };
    // With smoothing from the kept records (the smoothed residuals too), else as accumulated.
    let fix_metrics = |src: AidSource| {
        let k = [AidSource::Usbl, AidSource::Gps, AidSource::Range].iter().position(|s| *s == src).expect("a fix log");
        match (&held_metrics, &smoothed_residuals) {
            (Some(m), _) => m[k].clone(),
            (None, Some(sm)) => FixResiduals::of_smoothed(&run.aid_records, src, Some(sm)),
            (None, None) => fix_stream[k].clone(),
        }
    };

    let logs: Vec<&LogStats> =
        [Some(&run.imu), Some(&run.dvl), run.depth.as_ref(), run.usbl.as_ref(), run.gps.as_ref(), run.ranges.as_ref(), run.heading.as_ref()]
            .into_iter()
            .flatten()
            .collect();
    // Reasons prefixed by the log they come from (`dvl: rejected by the χ² gate`).
    let mut rejected: BTreeMap<String, usize> = BTreeMap::new();
    for (name, st) in [
        ("imu", Some(&run.imu)),
        ("dvl", Some(&run.dvl)),
        ("depth", run.depth.as_ref()),
        ("usbl", run.usbl.as_ref()),
        ("gps", run.gps.as_ref()),
        ("ranges", run.ranges.as_ref()),
        ("heading", run.heading.as_ref()),
    ] {
        if let Some(st) = st {
            for (k, v) in &st.rejected {
                *rejected.entry(format!("{name}: {k}")).or_default() += v;
            }
        }
    }
    let read: usize = logs.iter().map(|s| s.records_read).sum();
    let used: usize = logs.iter().map(|s| s.records_used).sum();
    let dist = stats.distance_m;
    let first = stats.first.clone().expect("the run's start row");
    let (t_a, t_b) = (first.t, stats.last.as_ref().map(|r| r.t).unwrap_or(first.t));
    let f = &nav.config().filter;
    let s = &sol.sensors;
    let verdict = judge(&run_facts("DVL rows", run.dvl.records_read, run.dvl.records_used, Some(&run.imu), &stats), &Thresholds::default());
    let summary = summary(
        &logs,
        &stats,
        json!({
            "config": config.display().to_string(),
            "description": cfg.description,
            "rejected": rejected,
            "logs": {"imu": run.imu, "dvl": run.dvl, "depth": run.depth, "usbl": run.usbl, "gps": run.gps, "ranges": run.ranges, "heading": run.heading},
            "heading_declination": run.heading_declination,
            "imu_clock": match setup.rate { Some(r) => format!("grid of {r} Hz"), None => "the rows' own times".into() },
            "imu_rows_bridged_after_gaps": run.imu_rows_bridged,
            "imu_samples_resampled": counts.imu_resampled,
            "alignment_imu_rows": counts.imu_alignment,
            "depth_updates": counts.depth_updated,
            "dvl_epochs": epochs,
            "navigator_counts": counts,
            "max_abs_measurement_lag_s": run.max_abs_lag,
            "time_offsets_applied_s": setup.time_offsets,
            "dvl_clock_offset_estimate": run.dvl_clock,
            "gps_fixes": gps_fixes,
            "fixes": {
                "metrics_are": "against the fixes themselves (no truth): |forward filter − fix| just before each fix (for ranges |computed − measured range|)",
                "smoothed_are": smoothed_residuals.as_ref().map(|_| "|smoothed track − fix| at each fix's epoch (for ranges |computed − measured range|): what the RTS pass leaves; small residuals are expected (the fixes are in the smoothed solution)"),
                "usbl": run.usbl.as_ref().map(|_| fix_metrics(AidSource::Usbl)),
                "gps": run.gps.as_ref().map(|_| fix_metrics(AidSource::Gps)),
                "ranges": run.ranges.as_ref().map(|_| fix_metrics(AidSource::Range)),
            },
            "start_time_s": t_a,
            "end_time_s": t_b,
            "gaps": run.dvl_gaps.listed().map(|(a, b)| json!({"from_s": a, "to_s": b, "length_s": b - a})).collect::<Vec<_>>(),
            "initial_attitude": {
                "source": setup.attitude.source(),
                "heading_deg": first.heading_deg, "pitch_deg": first.pitch_deg, "roll_deg": first.roll_deg,
                "in_motion_alignment": nav.in_motion_alignment().map(|a| json!({
                    "heading_deg": a.heading.to_degrees(), "sigma_heading_deg": a.sigma_heading.to_degrees(),
                    "sigma_tilt_deg": a.sigma_tilt.to_degrees(), "window_s": a.window, "dvl_pings": a.pings,
                    "residual_rms_mps": a.residual_rms,
                })),
            },
            "start_depth_m": first.depth_m,
            "final_sigma_heading_deg": sol.sigma_heading.to_degrees(),
            "estimated_sensor_errors": {
                "gyro_drift_deg_h": s.gyro_drift.map(|g| g.to_degrees() * 3600.0),
                "accel_bias_ug": s.accel_bias.map(|a| a.map(|x| x / 9.80665e-6)),
                "dvl_offset_mps": s.dvl_offset,
                "drift_angle_deg": s.drift_angle.to_degrees(),
                "scale_factor": s.scale_factor,
            },
            "filter": {
                "kind": f.kind.name(),
                "discretisation": f.discretisation,
                "jacobians": f.jacobians,
                "states": f.states,
                "gate_probability": f.gate.probability,
                "gate_max_rejections": f.gate.max_rejections,
                "max_step_s": f.max_step,
            },
        }),
    );
    let mut text = format!(
        "{}: {read} records read, {used} used, {} rejected; distance {} m over {} s; final σ E/N {}/{} m\n",
        config.display(),
        rejected.values().sum::<usize>(),
        crate::report::fixed(dist, 1),
        crate::report::fixed(t_b - t_a, 0),
        crate::report::fixed(sol.sigma_east, 2),
        crate::report::fixed(sol.sigma_north, 2)
    );
    for st in &logs {
        for m in st.messages.iter().take(5) {
            text += &format!("  rejected: {m}\n");
        }
    }
    let mut summary = summary;
    // A log with more gaps than are listed (crate::formats::log_source::GapList): how many were
    // left out of `gaps`, and their length.
    let g = &run.dvl_gaps;
    if g.omitted.0 > 0 {
        summary["gaps_not_listed"] = json!({
            "count": g.omitted.0, "length_s": g.omitted.1, "gaps_in_all": g.count, "length_in_all_s": g.total_s,
            "listed": format!("the first {} and the last {} gaps", g.first.len(), g.last.len()),
        });
    }
    // A named `filter.states` layout: each estimated calibration with its σ (crate::nav::layout).
    if let (Some(cal), Some(o)) = (nav.calibration(), summary.as_object_mut()) {
        o.insert("calibration".into(), json!(cal));
    }
    // Water track (the DVL log's `track` column, docs/formats.md): its rows' accounting and
    // the estimated ocean current with its σ, also among the calibration estimates.
    if let (true, Some(o)) = (run.dvl_water.rows > 0 || nav.current().is_some(), summary.as_object_mut()) {
        o.insert("dvl_water_track".into(), json!(run.dvl_water));
        if let Some((c, p)) = nav.current() {
            let (se, sn) = (p[(0, 0)].sqrt(), p[(1, 1)].sqrt());
            o.insert(
                "ocean_current".into(),
                json!({"east_mps": c.x, "north_mps": c.y, "sigma_east_mps": se, "sigma_north_mps": sn, "correlation": p[(0, 1)] / (se * sn)}),
            );
            text += &format!(
                "estimated ocean current at the end: east {:.3} ± {:.3} m/s, north {:.3} ± {:.3} m/s ({} of {} water-track rows used)\n",
                c.x, se, c.y, sn, run.dvl_water.used, run.dvl_water.rows
            );
            if let Some(cal) = o.get_mut("calibration").and_then(|v| v.as_array_mut()) {
                cal.push(json!({"name": "current_east", "unit": "m/s", "value": c.x, "sigma": se}));
                cal.push(json!({"name": "current_north", "unit": "m/s", "value": c.y, "sigma": sn}));
            }
        }
    }
    let verdict = noise_and_verdict(noise.finish(), verdict, &mut summary, &mut text);
    let mut tables: Vec<Table> = track.iter().map(|t| track_table(t, &LOGS_EXTRAS)).collect();
    if !run.aid_records.is_empty() {
        tables.push(aid_table(&run.aid_records, smoothed_residuals.as_deref()));
    }
    if let Some((rows, epochs, st)) = smoothed {
        summary["smoothed"] = json!({"file": "track_smoothed.csv", "epochs": epochs, "store": st});
        if spill.is_none() {
            let mut t = track_table(&rows, &[]);
            t.name = "track_smoothed".into();
            tables.push(t);
        }
    }
    let outcome = Outcome { summary, tables, files: geo.map(|g| ("track.geojson".into(), g)).into_iter().collect() };
    let gate_probability = nav.config().filter.gate.probability;
    let (track, records) = (page_track.finish(), page_records.finish());
    let page = Some(PageInputs { track, records, frame, gate_probability, config: (config.display().to_string(), config_text), mode: "process logs", #[cfg(feature = "cli")] tally: Some(page_tally) });
    Ok(ProcessRun { outcome, dir_name, figure, text, page, verdict, spill })
}

/// `process bag BAG --config CONFIG.toml`: a ROS 2 bag through the one engine
/// (crate::formats::rosbag::run_bag), with the outputs, verdict and noise self-check of
/// `process logs`: `track.csv` (with `sigma_tilt_east_deg`, `sigma_tilt_north_deg`),
/// `track.geojson`, `summary.json` (the accounting of every configured topic) and the figure.
pub(crate) fn bag(bag: &Path, config: &Path) -> Result<ProcessRun> {
    use crate::formats::bounded::{read_text_file, MAX_CONFIG_FILE};
    use crate::formats::rosbag::{messages::MessageKind, run_bag, BagConfig};
    let config_text = read_text_file(config, MAX_CONFIG_FILE as usize, MAX_CONFIG_FILE)?;
    let cfg = BagConfig::from_str(&config_text, &config.display().to_string())?;
    let setup = cfg.resolve(bag).with_context(|| format!("in configuration {}", config.display()))?;
    let (lat0, lon0, _) = setup.logs.position;
    let frame = LocalFrame::new(lat0.to_degrees(), lon0.to_degrees());
    let mut track: Vec<TrackRow> = Vec::new();
    let mut epochs: BTreeMap<String, usize> = BTreeMap::new();
    let mut records = Vec::new();
    let run = run_bag(&setup, bag, |rec, nav, status| {
        if let Some(sol) = nav.solution() {
            let mut row = TrackRow::from_solution(&sol, rec, status, &frame);
            row.extras = vec![sol.sigma_tilt[0].to_degrees(), sol.sigma_tilt[1].to_degrees()];
            track.push(row);
            if let Some(r) = rec {
                records.push(*r);
                let aid = serde_json::to_value(r.aid).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default();
                *epochs.entry(format!("{aid}: {}", r.status.name())).or_default() += 1;
            }
        }
    })?;
    let nav = &run.navigator;
    let sol = nav.solution().ok_or_else(|| Error::invalid(bag.display().to_string(), "the bag ends before the navigation started (alignment window not complete)"))?;
    let name = bag.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    let geo = geojson(&[(json!({"name": "SINS/DVL", "source": bag.display().to_string(), "stroke": "#1f77b4"}), coords(&track))]);
    let figure = (format!("{name} — SINS/DVL"), vec![("SINS/DVL closed loop", xy(&track))]);
    let sources: Vec<_> = run.topics.iter().collect();
    let topics: BTreeMap<&str, _> = setup
        .topics
        .iter()
        .zip(&run.topics)
        .map(|(t, acc)| (t.name.as_str(), json!({"type": t.kind.ros_name(), "time": t.time, "accounting": acc})))
        .collect();
    let unused: Vec<_> = run.unused_topics.iter().map(|(n, k, c)| json!({"topic": n, "type": k, "messages": c})).collect();
    let stats = TrackStats::of(&track);
    let f = &nav.config().filter;
    // The verdict's facts: the DVL topics' messages and the IMU topic's.
    let (mut dvl_read, mut dvl_used) = (0usize, 0usize);
    let mut imu = None;
    for (t, acc) in setup.topics.iter().zip(&run.topics) {
        match t.kind {
            MessageKind::TwistStamped | MessageKind::Odometry | MessageKind::WaterLinkedDvl => {
                dvl_read += acc.records_read;
                dvl_used += acc.records_used;
            }
            MessageKind::Imu => imu = Some(acc),
            _ => {}
        }
    }
    let verdict = judge(&run_facts("DVL messages", dvl_read, dvl_used, imu, &stats), &Thresholds::default());
    let mut summary = summary(
        &sources,
        &stats,
        json!({
            "bag": bag.display().to_string(),
            "storage": run.storage,
            "config": config.display().to_string(),
            "description": cfg.description,
            "time_origin_unix_s": run.time_origin_ns as f64 / 1e9,
            "topics": topics,
            "topics_not_configured": unused,
            "dvl_beams_decoded": run.dvl_beams,
            "epochs": epochs,
            "navigator_counts": nav.counts(),
            "start_time_s": run.t_start,
            "end_time_s": sol.t,
            "max_abs_measurement_lag_s": run.max_abs_lag,
            "final_sigma_east_m": sol.sigma_east,
            "final_sigma_north_m": sol.sigma_north,
            "final_sigma_heading_deg": sol.sigma_heading.to_degrees(),
            "filter": {"kind": f.kind.name(), "jacobians": f.jacobians, "states": f.states},
        }),
    );
    let read: usize = sources.iter().map(|s| s.records_read).sum();
    let used: usize = sources.iter().map(|s| s.records_used).sum();
    let mut text = format!(
        "{}: {read} messages read on {} topics, {used} used, {} rejected; distance {} m; final σ E/N {}/{} m\n",
        bag.display(),
        sources.len(),
        read - used,
        crate::report::fixed(stats.distance_m, 1),
        crate::report::fixed(sol.sigma_east, 2),
        crate::report::fixed(sol.sigma_north, 2)
    );
    for st in &sources {
        for m in st.messages.iter().take(5) {
            text += &format!("  rejected: {m}\n");
        }
    }
    let verdict = noise_and_verdict(crate::analysis::noise_check::NoiseCheck::of(&records), verdict, &mut summary, &mut text);
    let stem_name = bag.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| "bag".into());
    let outcome = Outcome { summary, tables: vec![track_table(&track, &LOGS_EXTRAS)], files: vec![("track.geojson".into(), geo)] };
    let gate_probability = f.gate.probability;
    let page = Some(PageInputs { track, records, frame, gate_probability, config: (config.display().to_string(), config_text), mode: "process bag", #[cfg(feature = "cli")] tally: None });
    Ok(ProcessRun { outcome, dir_name: format!("bag-{stem_name}"), figure, text, page, verdict, spill: None })
}

/// Read and decode a PD0 file; an unreadable file, or one without a single checksum-valid
/// ensemble, is an error naming the file.
pub fn read_pd0_file(path: &Path) -> Result<Pd0> {
    pd0fmt::read_path(path, Some(pd0fmt::DEFAULT_SCAN_LIMIT))
}

/// [`read_pd0_file`] with a scan limit of its own ([`crate::formats::bounded::parse_scan_limit`]:
/// a data size with its unit, or `none`); the error names `scan_limit`.
pub fn read_pd0_file_with(path: &Path, scan_limit: &str) -> Result<Pd0> {
    pd0fmt::read_path(path, crate::formats::bounded::parse_scan_limit(scan_limit, "scan-limit")?)
}

/// The declination of a PD0 run (degrees) and where it came from: `--declination` when given,
/// else the World Magnetic Model's (crate::earth::magnetic) at the file's first GPS fix (else
/// `--start-lat`/`--start-lon`) on the date of its first ensemble; 0 with the reason when there
/// is no position or the date is outside the model.
fn pd0_declination(p: &Pd0, a: &Pd0ProcessOptions) -> (f64, String) {
    if let Some(d) = a.dr.declination {
        return (d, "--declination".into());
    }
    let fixes = reference_fixes(p);
    let place = fixes.first().map(|f| (f.lat_deg, f.lon_deg, "the first GPS fix")).or_else(|| a.dr.start().map(|(la, lo)| (la, lo, "--start-lat/--start-lon")));
    let Some((lat, lon, what)) = place else {
        return (0.0, "none (0°): no --declination, and no position for the World Magnetic Model (no GPS in the file, no --start-lat/--start-lon)".into());
    };
    let t0 = p.ensembles[0].variable.time.epoch_seconds();
    match crate::earth::magnetic::declination_at_unix(lat, lon, 0.0, t0) {
        Ok(d) => (d.deg, format!("World Magnetic Model at {what} ({lat:.5}°, {lon:.5}°) on {}, 1σ {:.2}°", d.date, d.sigma_deg)),
        Err(e) => (0.0, format!("none (0°): {e}")),
    }
}

/// `process pd0 FILE`: decode, dead-reckon, place on the first GPS fix, compare.
pub(crate) fn pd0(file: &Path, a: &Pd0ProcessOptions) -> Result<ProcessRun> {
    let cfg = a.dr.config()?;
    let max_speed = parse_option_quantity(&a.max_speed, Dim::Velocity, "max-speed")?;
    let max_gap = parse_option_quantity(&a.max_gap, Dim::Time, "max-gap")?;
    let scan_limit = crate::formats::bounded::parse_scan_limit(&a.scan_limit, "scan-limit")?;
    let p = pd0fmt::read_path(file, scan_limit)?;
    let (declination_deg, declination_source) = pd0_declination(&p, a);
    let opt = Pd0Options { declination: declination_deg.to_radians(), max_speed, max_gap };
    let dir_name = format!("process-{}", stem(file, "pd0"));
    let mut run = dead_reckon(&p, &file.display().to_string(), cfg, &opt);
    if run.track.is_empty() {
        return Err(Error::invalid("file", format!("{}: no ensemble with increasing time to navigate from", file.display())));
    }
    let fixes = reference_fixes(&p);
    let place = place_track(&mut run.track, &fixes, a.dr.start());
    let cmp = compare(&run.track, &place);
    let track = &run.track;
    let stats = TrackStats::of(track);
    let t_first = track[0].t;
    let t_last = track.last().unwrap().t;

    let errs = cmp.errors();
    let gps_len = cmp.gps_length();
    let final_err = errs.last().copied();
    let rms = (!errs.is_empty()).then(|| (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt());
    let max_err = errs.iter().copied().reduce(f64::max);
    let mut offsets: Vec<f64> = fixes.iter().map(|f| f.clock_offset_s).collect();
    offsets.sort_by(f64::total_cmp);
    let clock_offset = offsets.get(offsets.len() / 2).copied();

    let pairs = &cmp.pairs;
    let col = |f: &dyn Fn(&(crate::formats::pd0::source::RefFix, nalgebra::Vector2<f64>, nalgebra::Vector2<f64>)) -> f64| {
        pairs.iter().map(f).collect::<Vec<f64>>()
    };
    let f3 = Style::Fixed(3);
    let gps_error = Table::new("gps_error")
        .text("time", pairs.iter().map(|(f, _, _)| iso_from_epoch(f.t)).collect())
        .num("t_s", f3, col(&|(f, _, _)| f.t - t_first))
        .num("gps_east_m", f3, col(&|(_, g, _)| g.x))
        .num("gps_north_m", f3, col(&|(_, g, _)| g.y))
        .num("est_east_m", f3, col(&|(_, _, e)| e.x))
        .num("est_north_m", f3, col(&|(_, _, e)| e.y))
        .num("error_m", f3, col(&|(_, g, e)| (e - g).norm()));

    let gps_coords: Vec<_> = place.inside.iter().map(|f| json!([f.lon_deg, f.lat_deg])).collect();
    let mut lines = vec![(json!({"name": "dead reckoning", "source": file.display().to_string(), "stroke": "#1f77b4"}), coords_parts(track))];
    if gps_coords.len() >= 2 {
        lines.push((json!({"name": "GPS (reference)", "stroke": "#d62728"}), vec![gps_coords]));
    }
    let geo = geojson_parts(&lines);
    let gps_xy: Vec<(f64, f64)> = cmp.gps.iter().map(|g| (g.x, g.y)).collect();
    let title = format!("{} — dead reckoning vs GPS", file.file_name().map(|s| s.to_string_lossy()).unwrap_or_default());
    let figure = (title, vec![("dead reckoning (DVL + compass)", xy_parts(track)), ("GPS (reference)", gps_xy)]);

    let f0 = &p.ensembles[0].fixed;
    let mut filter = a.dr.summary(&cfg);
    filter.insert("max_speed_mps".into(), json!(opt.max_speed));
    filter.insert("max_gap_s".into(), json!(opt.max_gap));
    filter.insert("scan_limit_bytes".into(), json!(scan_limit));
    let acc = &run.accounting;
    let mut verdict = judge(&run_facts("ensembles", acc.records_read, acc.records_used, None, &stats), &Thresholds::default());
    if let Some(r) = gaps_reason(&run.dr_gaps, opt.max_gap) {
        verdict.degrade(r);
    }
    let mut s = summary(
        &[acc],
        &stats,
        json!({
            "mode": "pd0",
            "file": file.display().to_string(),
            "track_extras": crate::formats::pd0::source::EXTRAS,
            "instrument": {
                "serial_number": f0.serial_number,
                "firmware": format!("{}.{:02}", f0.firmware_version, f0.firmware_revision),
                "frequency_khz": f0.frequency_khz,
                "frame": f0.frame.name(),
                "beam_angle_deg": f0.beam_angle_deg,
                "heading_bias_eb_deg": f0.heading_bias_deg,
                "heading_alignment_ea_deg": f0.heading_alignment_deg,
            },
            "decode": {
                "bytes_total": p.stats.bytes_total,
                "bytes_skipped": p.stats.bytes_skipped,
                "false_headers": p.stats.false_headers,
                "checksum_valid_ensembles": p.stats.ensembles,
                "data_types": p.stats.data_types.iter().map(|(k, v)| (format!("{k:#06x}"), *v)).collect::<BTreeMap<_, _>>(),
                "unknown_data_types": p.stats.unknown_types.iter().map(|(k, v)| (format!("{k:#06x}"), *v)).collect::<BTreeMap<_, _>>(),
                "truncated": p.stats.truncated,
                "gga_rejected": p.stats.gga_rejected,
            },
            "gps_fixes": fixes.len(),
            "gps_fixes_in_track": place.inside.len(),
            "gps_path_length_m": num(gps_len),
            "gps_utc_minus_instrument_clock_s": clock_offset.map(num),
            "start_time": iso_from_epoch(t_first),
            "end_time": iso_from_epoch(t_last),
            "time_reference": "instrument clock (local time of the DVL), time_s in seconds since 1970",
            "gaps": gaps_json(&run.dr_gaps, true),
            "track_segments": segments(track).len(),
            "origin": {"lat_deg": place.frame.lat0, "lon_deg": place.frame.lon0, "source": place.origin_source},
            "declination_deg": declination_deg,
            "declination_source": declination_source.clone(),
            "final_error_vs_gps_m": final_err.map(num),
            "rms_error_vs_gps_m": rms.map(num),
            "max_error_vs_gps_m": max_err.map(num),
            "fit_vs_gps": cmp.fit().map(|(rot, scale)| json!({
                "heading_correction_deg": num(rot),
                "scale_factor": num(scale),
                "note": "diagnostic only, not applied: the rotation (clockwise +) and scale that best map the dead-reckoned track onto GPS",
            })),
            "percent_dt_final": final_err.filter(|_| gps_len > 0.0).map(|e| num(e / gps_len * 100.0)),
            "filter": filter,
        }),
    );
    let mut text = format!(
        "{}: {} ensembles read, {} used, {} rejected; {} GPS fixes; distance {:.1} m over {:.0} s{}\n",
        file.display(),
        acc.records_read,
        acc.records_used,
        acc.rejected_total(),
        fixes.len(),
        stats.distance_m + 0.0,
        t_last - t_first,
        match (final_err, rms) {
            (Some(f), Some(r)) if gps_len > 0.0 => {
                format!("; error vs GPS final {f:.1} m ({:.2} % of {gps_len:.0} m), RMS {r:.1} m", f / gps_len * 100.0)
            }
            (Some(f), Some(r)) => format!("; error vs GPS final {f:.1} m, RMS {r:.1} m"),
            _ => String::new(),
        }
    );
    text += &format!("declination {declination_deg:.2}° ({declination_source})\n");
    if acc.records_used == 0 {
        text += "warning: no ensemble had a usable bottom-track velocity; the track stays at its start\n";
    }
    let gga_rej: usize = p.stats.gga_rejected.values().sum();
    if gga_rej > 0 {
        let why: Vec<String> = p.stats.gga_rejected.iter().map(|(k, n)| format!("{n} {k}")).collect();
        text += &format!("  GPS: {gga_rej} GGA sentences gave no fix ({})\n", why.join(", "));
    }
    for g in &run.dr_gaps {
        text += &format!("  gap: {} of {:.1} s from {} ({} ensembles inside): dead reckoning stopped\n", g.cause.name(), g.to - g.from, iso_from_epoch(g.from), g.pings);
    }
    verdict.insert_into(&mut s);
    let tables = vec![track_table(track, &crate::formats::pd0::source::EXTRAS), gps_error];
    let options = format!(
        "# process pd0 {}: the options of the run (summary.json `filter`, `declination_deg`)\n{}\n",
        file.display(),
        serde_json::to_string_pretty(&json!({"declination_deg": s["declination_deg"], "filter": s["filter"]})).unwrap_or_default()
    );
    let page = PageInputs {
        track: track.clone(),
        records: Vec::new(),
        frame: place.frame,
        gate_probability: None,
        config: ("command-line options".into(), options),
        mode: "process pd0",
        #[cfg(feature = "cli")]
        tally: None,
    };
    let outcome = Outcome { summary: s, tables, files: vec![("track.geojson".into(), geo)] };
    Ok(ProcessRun { outcome, dir_name, figure, text, page: Some(page), verdict, spill: None })
}

/// Where a Water Linked stream comes from and when a live one stops.
pub(crate) struct WlInput<'a> {
    /// The file's path or HOST:PORT, as the outputs name it.
    pub source: String,
    /// Live from a TCP port (else a recording).
    pub live: bool,
    /// Live: stop at this instant.
    pub deadline: Option<Instant>,
    /// Live: stop after this long without data.
    pub idle: Option<Duration>,
    /// Live: stop when this flag is raised (the command raises it on SIGINT / SIGTERM); the
    /// run then ends as any other, every output written.
    pub stop: Option<&'a AtomicBool>,
    /// Live with `--reconnect`: called with the end of a lost stream, returns the next stream
    /// (connected again) or None to stop. The time without a connection is a gap of cause
    /// "connection lost" when longer than the maximum gap.
    pub reconnect: Option<&'a mut dyn FnMut(&End) -> Result<Option<Box<dyn BufRead>>>>,
    /// The default output folder's name.
    pub dir_name: String,
    /// Called with each track row as it is navigated (a live run writes track.csv row by row).
    pub on_row: &'a mut dyn FnMut(&TrackRow) -> Result<()>,
}

/// `process waterlinked`: dead-reckon the reports of `reader` as they arrive.
pub(crate) fn waterlinked(reader: &mut dyn BufRead, input: WlInput, a: &WaterlinkedOptions) -> Result<ProcessRun> {
    let cfg = a.dr.config()?;
    let (lat0, lon0) = a.dr.start().unwrap_or((0.0, 0.0));
    let max_att = parse_option_quantity(&a.max_attitude_age, Dim::Time, "max-attitude-age")?;
    let max_gap = parse_option_quantity(&a.max_gap, Dim::Time, "max-gap")?;
    let frame = LocalFrame::new(lat0, lon0);
    let source = input.source;
    let live = input.live;
    let scan_limit = crate::formats::bounded::parse_scan_limit(&a.scan_limit, "scan-limit")?;
    let mut wl = WlSource::new(&source, a.dr.declination.unwrap_or(0.0).to_radians(), max_att);
    wl.scan_limit = scan_limit;
    let mut dr = WlSource::driver(cfg, frame).max_gap(max_gap);
    let mut track: Vec<TrackRow> = Vec::new();
    let on_row = input.on_row;
    let control = Control { deadline: input.deadline, idle: input.idle, stop: input.stop };
    let mut reconnect = input.reconnect;
    let mut next: Option<Box<dyn BufRead>> = None;
    // Each lost connection: why, and for how long (wall clock) the run had none.
    let mut losses: Vec<serde_json::Value> = Vec::new();
    let end = loop {
        let r: &mut dyn BufRead = match next.as_mut() {
            Some(b) => b.as_mut(),
            None => &mut *reader,
        };
        let end = drive_with(&mut { r }, &mut wl, &mut dr, &control, |r| {
            track.push(r.clone());
            on_row(r)
        })?;
        let Some(again) = reconnect.as_mut().filter(|_| end.lost()) else { break end };
        let lost_at = Instant::now();
        match again(&end)? {
            Some(s) => {
                losses.push(json!({"end": end.keyword(true), "detail": end.describe(), "without_connection_s": lost_at.elapsed().as_secs_f64(), "reconnected": true}));
                dr.next_gap_cause(GapCause::ConnectionLost);
                next = Some(s);
            }
            None => {
                losses.push(json!({"end": end.keyword(true), "detail": end.describe(), "without_connection_s": lost_at.elapsed().as_secs_f64(), "reconnected": false}));
                if control.stop.is_some_and(|s| s.load(Ordering::SeqCst)) {
                    break End::Interrupted;
                }
                if control.deadline.is_some_and(|d| Instant::now() >= d) {
                    break End::Duration;
                }
                break end;
            }
        }
    };
    if let End::NoReports { .. } = end {
        return Err(Error::invalid("file", format!("{source}: {}: not a Water Linked DVL stream (JSON reports, docs/formats.md)", end.describe())));
    }
    let acc = &wl.accounting;
    if acc.records_read == 0 && !live {
        return Err(Error::invalid("file", format!("{source}: empty file (no lines)")));
    }
    let gaps = dr.gaps();
    let stats = TrackStats::of(&track);
    let geo = geojson_parts(&[(json!({"name": "dead reckoning (Water Linked DVL)", "source": source, "stroke": "#1f77b4"}), coords_parts(&track))]);
    let figure = (format!("{source} — dead reckoning"), vec![("dead reckoning (DVL)", xy_parts(&track))]);
    let mut filter = a.dr.summary(&cfg);
    filter.insert("max_attitude_age_s".into(), json!(max_att));
    filter.insert("max_gap_s".into(), json!(max_gap));
    filter.insert("scan_limit_bytes".into(), json!(scan_limit));
    let extras = crate::formats::waterlinked::source::EXTRAS;
    // Aiding records: the lines that were not attitude (position_local) reports; used: the
    // velocity reports the filter took.
    let updated = stats.by_status.get("updated").copied().unwrap_or(0) + stats.by_status.get("restart").copied().unwrap_or(0);
    let facts = run_facts("velocity lines", acc.records_read - wl.position_reports.min(acc.records_read), updated, None, &stats);
    let mut verdict = judge(&facts, &Thresholds::default());
    if let Some(r) = gaps_reason(&gaps, max_gap) {
        verdict.degrade(r);
    }
    if live && matches!(end, End::EndMidLine | End::Dropped(_)) {
        verdict.degrade(format!("the live stream ended abnormally ({}): the DVL or the link failed", end.describe()));
    }
    let mut s = summary(
        &[acc],
        &stats,
        json!({
            "mode": if live { "live TCP" } else { "file" },
            "source": source,
            "track_extras": extras,
            "protocol": "Water Linked DVL JSON (json_v3.1; json_v3 and later minor versions read alike)",
            "formats_seen": wl.formats,
            "end": end.keyword(live),
            "end_detail": end.describe(),
            "connection_losses": losses,
            "gaps": gaps_json(&gaps, true),
            "track_segments": segments(&track).len(),
            "velocity_reports": wl.velocity_reports,
            "position_local_reports": wl.position_reports,
            "attitude_clock": if wl.clocks_differ { "position_local ts on another clock than time_of_validity: attitude age judged by arrival" } else { "common" },
            "gps_fixes": 0,
            "start_time": stats.first.as_ref().map(|r| iso_from_epoch(r.t)),
            "end_time": stats.last.as_ref().map(|r| iso_from_epoch(r.t)),
            "time_reference": "time_of_validity (Unix time), time_s in seconds since 1970",
            "origin": {"lat_deg": lat0, "lon_deg": lon0, "source": if a.dr.start().is_some() { "--start-lat/--start-lon" } else { "none (0°N 0°E)" }},
            "dvl_own_dead_reckoning_m": wl.dvl_position.map(|(x, y, z)| json!({"x": x, "y": y, "z": z})),
            "declination_deg": a.dr.declination.unwrap_or(0.0),
            "filter": filter,
        }),
    );
    let mut text = format!(
        "{source}: {} lines read, {} used, {} rejected; distance {:.1} m; stopped on {}\n",
        acc.records_read,
        acc.records_used,
        acc.rejected_total(),
        stats.distance_m + 0.0,
        end.describe()
    );
    for g in &gaps {
        text += &format!("  gap: {} of {:.1} s from {} ({} pings inside): dead reckoning stopped\n", g.cause.name(), g.to - g.from, iso_from_epoch(g.from), g.pings);
    }
    for m in acc.messages.iter().take(10) {
        text += &format!("  rejected: {m}\n");
    }
    verdict.insert_into(&mut s);
    let options = format!(
        "# process waterlinked {source}: the options of the run (summary.json `filter`, `declination_deg`)\n{}\n",
        serde_json::to_string_pretty(&json!({"declination_deg": s["declination_deg"], "filter": s["filter"]})).unwrap_or_default()
    );
    let page = PageInputs {
        track: track.clone(),
        records: Vec::new(),
        frame,
        gate_probability: None,
        config: ("command-line options".into(), options),
        mode: "process waterlinked",
        #[cfg(feature = "cli")]
        tally: None,
    };
    let outcome = Outcome { summary: s, tables: vec![track_table(&track, &extras)], files: vec![("track.geojson".into(), geo)] };
    Ok(ProcessRun { outcome, dir_name: input.dir_name, figure, text, page: Some(page), verdict, spill: None })
}

/// `process waterlinked --file FILE`.
pub(crate) fn waterlinked_file(path: &Path, a: &WaterlinkedOptions) -> Result<ProcessRun> {
    let fh = std::fs::File::open(path).map_err(|e| Error::io("open", path, e))?;
    let mut reader = std::io::BufReader::new(crate::formats::progress::counting(fh));
    let input = WlInput {
        source: path.display().to_string(),
        live: false,
        deadline: None,
        idle: None,
        stop: None,
        reconnect: None,
        dir_name: format!("process-{}", stem(path, "waterlinked")),
        on_row: &mut |_| Ok(()),
    };
    waterlinked(&mut reader, input, a)
}

/// The track figure (`track.svg`) of a processing run.
#[cfg(feature = "cli")]
pub(crate) fn plot(path: &Path, run: &ProcessRun) -> Result<()> {
    use crate::report::plot::{track_plot, PALETTE};
    // At most MAX_DRAWN_POINTS points a line, every break (a gap) and part end kept.
    let thin: Vec<Vec<(f64, f64)>> =
        run.figure.1.iter().map(|(_, pts)| Thinned::of(pts.iter().copied(), MAX_DRAWN_POINTS, |p| !(p.0.is_finite() && p.1.is_finite()))).collect();
    let lines: Vec<(&str, &[(f64, f64)], _)> =
        run.figure.1.iter().zip(&thin).enumerate().map(|(i, ((label, _), pts))| (*label, pts.as_slice(), PALETTE[i])).collect();
    track_plot(path, &run.figure.0, &lines)
}
