//! The mission report page: one self-contained `report.html` per run (`--report` on
//! `process logs`, `process pd0`, `process bag` and `simulate`), readable offline in any browser — the figures are inline SVG
//! drawn with plotters' SVG backend, the style sheet and the one small script are inline, and
//! nothing is fetched (no CDN, no font, no image file).
//!
//! # Contents
//!
//! 1. **Verdict** — the summary's `verdict` field (`ok`, `degraded`, `failed`, with
//!    `verdict_reasons`) in a coloured banner at the top; a summary without one shows
//!    "no verdict".
//! 2. **Track** — East/North of the start in metres with *equal scales* on both axes (one metre
//!    is the same number of pixels across and up, so shapes and distances read true), a
//!    latitude/longitude grid drawn from the same [`LocalFrame`] that placed the track, the
//!    start and end marked, the true track when there is one (simulate), and position σ
//!    ellipses at up to [`ELLIPSES`] evenly spaced epochs.
//! 3. **Error and σ against time** — with a truth (simulate): run 0's north and east error with
//!    ±1σ and ±3σ of the filter, and the horizontal error with σ_H and, over several runs, the
//!    Monte Carlo RMS. Without a truth (process): the filter's σ east, north and horizontal.
//! 4. **Innovations and NIS** — the DVL innovation (east, north, m/s) where the records carry
//!    it, and the NIS of every DVL epoch against the χ² bounds below.
//! 5. **Accounting** — every input record counted as used or rejected, by reason, with a check
//!    that read = used + rejected, the first rejection messages, and the aiding epochs by
//!    outcome.
//! 6. **Summary and configuration** — the summary's scalar keys as a table, the whole
//!    summary.json, and the configuration text the run used.
//!
//! # The σ ellipses
//!
//! A track row carries σ_E and σ_N but not the East/North covariance, so the ellipses are drawn
//! with their axes along East and North (correlation taken as zero; the page says so). For a
//! Gaussian horizontal error with covariance P = diag(σ_E², σ_N²) the squared Mahalanobis
//! distance e'P⁻¹e is χ² with 2 degrees of freedom, whose p-quantile has the closed form
//! k²(p) = −2 ln(1 − p). The p = 95 % region is therefore the ellipse
//!
//! ```text
//! (e/σ_E)² + (n/σ_N)² = k²,  k = √(−2 ln 0.05) = 2.4477,
//! ```
//!
//! with semi-axes kσ_E and kσ_N. When the largest ellipse is smaller than 2 % of the plotted
//! span it would be invisible; the ellipses are then magnified by a factor 1, 2 or 5 × 10ⁿ,
//! written in the legend (the track itself is never scaled).
//!
//! # The NIS bounds
//!
//! The DVL update is horizontal: its innovation ν has two components and, when the filter's
//! model is right, NIS = ν'S⁻¹ν ~ χ²(2) (Bar-Shalom, Li & Kirubarajan 2001, §5.4). The page
//! draws
//!
//! - the two-sided 95 % band of one NIS, [q(0.025), q(0.975)] of χ²(2) = [0.0506, 7.38] —
//!   about 95 % of the points fall inside when the filter is consistent, and the page prints
//!   the fraction that does;
//! - the mean over a moving window of W updates (W = [`NIS_WINDOW`], or fewer on short runs):
//!   W · mean ~ χ²(2W), so the band of the mean is [q(0.025), q(0.975)] of χ²(2W) divided by W;
//! - the gate threshold q(P_gate) of χ²(2) when the χ² gate is on.
//!
//! The records carry no innovation covariance S, so the innovation plot has no ±√S bounds:
//! the NIS plot is its normalised form.
//!
//! # Escaping
//!
//! Every text that comes from outside — file names, configuration text, summary keys and
//! values, rejection messages — goes through [`escape`] before it is placed in the page, and
//! plot labels go into SVG `<text>` through plotters' own escaping, so a `<script>` in a file
//! name or a key is shown, never run.

use crate::earth::local::LocalFrame;
use crate::error::{Error, Result};
use crate::filters::gate::chi2_quantile;
use crate::nav::track::TrackRow;
use crate::nav::{Aid, UpdateRecord};
use crate::report::track_csv::{Thinned, MAX_DRAWN_POINTS};
use crate::sim::closed_loop::McResult;
use crate::sim::scenario::Scenario;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// σ ellipses drawn on the track, at most.
pub const ELLIPSES: usize = 12;
/// Probability of the σ ellipses.
pub const ELLIPSE_PROBABILITY: f64 = 0.95;
/// Updates in the moving window of the mean NIS (fewer on short runs: a quarter of them).
pub const NIS_WINDOW: usize = 50;
/// Degrees of freedom of a DVL NIS (the update is horizontal: east and north).
pub const NIS_DOF: usize = 2;
/// Points of one curve drawn, at most (longer series are thinned to every k-th point).
const MAX_POINTS: usize = 2500;

/// One aiding epoch of the run: what the update records say.
#[derive(Debug, Clone, PartialEq)]
pub struct Update {
    /// Measurement time, s.
    pub t: f64,
    /// The aid: `dvl`, `depth`, `fix`, `tick`.
    pub aid: &'static str,
    /// What happened: `updated`, `forced`, `rejected`, `no-bottom-lock`, …
    pub status: String,
    /// NIS (NaN where none was formed).
    pub nis: f64,
    /// The innovation (DVL: east, north, m/s; NaN where none was formed or not recorded).
    pub innovation: [f64; 2],
}

impl From<&UpdateRecord> for Update {
    fn from(r: &UpdateRecord) -> Update {
        let aid = match r.aid {
            Aid::Dvl => "dvl",
            Aid::Depth => "depth",
            Aid::Fix => "fix",
            Aid::Range => "range",
            Aid::Heading => "heading",
            Aid::Tick => "tick",
            Aid::DvlBeams => "dvl-beams",
        };
        Update { t: r.t, aid, status: r.status.name().to_string(), nis: r.nis, innovation: r.innovation }
    }
}

/// Exact tallies of a run's aiding epochs, accumulated one epoch at a time ([`UpdateTally::push`]):
/// what the page states in numbers — the epochs, their outcomes, the DVL NIS statistics and
/// the intervals without bottom lock — whatever it draws. A long run's page draws at most
/// [`crate::report::track_csv::MAX_DRAWN_POINTS`] of its epochs
/// ([`crate::report::track_csv::Thinned`]), while its tally has seen every one.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UpdateTally {
    /// Aiding epochs seen.
    pub epochs: usize,
    /// Epochs by (aid, outcome), in the order first seen.
    pub outcomes: Vec<(&'static str, String, usize)>,
    /// DVL epochs with a finite NIS.
    pub nis_n: usize,
    /// Σ of those NIS, summed in order.
    pub nis_sum: f64,
    /// Those inside the 95 % band of one NIS ([`nis_band`]`(1)`).
    pub nis_inside: usize,
    /// Intervals of consecutive DVL epochs without bottom lock (each epoch covers the interval
    /// since the previous DVL epoch).
    pub no_lock: Vec<(f64, f64)>,
    prev_dvl_t: Option<f64>,
}

impl UpdateTally {
    /// The tally of `updates`.
    pub fn of<'a>(updates: impl IntoIterator<Item = &'a Update>) -> UpdateTally {
        let mut t = UpdateTally::default();
        for u in updates {
            t.push(u);
        }
        t
    }

    /// Count one more epoch.
    pub fn push(&mut self, u: &Update) {
        self.epochs += 1;
        match self.outcomes.iter_mut().find(|o| o.0 == u.aid && o.1 == u.status) {
            Some(o) => o.2 += 1,
            None => self.outcomes.push((u.aid, u.status.clone(), 1)),
        }
        if u.aid != "dvl" {
            return;
        }
        if u.nis.is_finite() {
            let band = nis_band(1);
            self.nis_n += 1;
            self.nis_sum += u.nis;
            self.nis_inside += (u.nis >= band.0 && u.nis <= band.1) as usize;
        }
        if u.status == "no-bottom-lock" {
            let a = self.prev_dvl_t.filter(|t| t.is_finite()).unwrap_or(u.t);
            match self.no_lock.last_mut() {
                Some(l) if l.1 == a => l.1 = u.t,
                _ => self.no_lock.push((a, u.t)),
            }
        }
        self.prev_dvl_t = Some(u.t);
    }

    /// The NIS statistics of the DVL epochs counted.
    pub fn nis_stats(&self) -> NisStats {
        NisStats::of_sums(self.nis_n, self.nis_sum, self.nis_inside)
    }
}

/// Errors against a truth, per epoch (simulate's run 0), and the Monte Carlo statistics.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ErrorSeries {
    /// Time, s.
    pub t: Vec<f64>,
    /// Position error (estimated − true) east, m.
    pub east: Vec<f64>,
    /// Position error north, m.
    pub north: Vec<f64>,
    /// The filter's 1σ east, m.
    pub sigma_east: Vec<f64>,
    /// The filter's 1σ north, m.
    pub sigma_north: Vec<f64>,
    /// Monte Carlo RMS horizontal error per epoch, m (empty with one run).
    pub mc_rms_horizontal: Vec<f64>,
    /// Runs of the Monte Carlo.
    pub runs: usize,
}

/// One input's accounting: records read, used, rejected by reason.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SourceAccount {
    /// The input (a log, the DVL pings of a simulation).
    pub name: String,
    /// Records read.
    pub read: u64,
    /// Records used.
    pub used: u64,
    /// Records not used, by reason.
    pub rejected: Vec<(String, u64)>,
}

impl SourceAccount {
    /// Records read but neither used nor rejected with a reason (0 when all are accounted).
    pub fn unaccounted(&self) -> i64 {
        self.read as i64 - self.used as i64 - self.rejected.iter().map(|r| r.1 as i64).sum::<i64>()
    }
}

/// Everything the page shows.
#[derive(Debug, Clone)]
pub struct ReportPage {
    /// Page title (the configuration or scenario).
    pub title: String,
    /// What produced the run (`process logs`, `simulate`).
    pub mode: String,
    /// The tangent plane of the track's East/North (for the latitude/longitude grid).
    pub frame: LocalFrame,
    /// The estimated track.
    pub track: Vec<TrackRow>,
    /// The true track, East/North in `frame`, m (empty without a truth).
    pub truth: Vec<(f64, f64)>,
    /// Errors against the truth (None without one).
    pub errors: Option<ErrorSeries>,
    /// The aiding epochs drawn (the DVL's are plotted): all of them, or a long run's thinned.
    pub updates: Vec<Update>,
    /// The tallies of every aiding epoch of the run (the numbers the page prints).
    pub tally: UpdateTally,
    /// The χ² gate's acceptance probability (None: no gate).
    pub gate_probability: Option<f64>,
    /// Accounting of the inputs.
    pub accounting: Vec<SourceAccount>,
    /// The first rejection messages (naming file and line or byte offset).
    pub messages: Vec<String>,
    /// The run's summary.json.
    pub summary: Value,
    /// The configuration's file name.
    pub config_name: String,
    /// The configuration's text.
    pub config_text: String,
}

impl ReportPage {
    /// A `process logs` run: its track rows, the update records of its DVL epochs, its summary
    /// (the accounting is read from its `logs` table, else from the common keys of
    /// [`crate::report::summary`]) and its configuration.
    pub fn from_logs(
        track: &[TrackRow],
        records: &[UpdateRecord],
        summary: &Value,
        frame: &LocalFrame,
        gate_probability: Option<f64>,
        config_name: &str,
        config_text: &str,
    ) -> ReportPage {
        let updates: Vec<Update> = records.iter().map(Update::from).collect();
        ReportPage {
            title: config_name.to_string(),
            mode: "process logs".into(),
            frame: *frame,
            track: track.to_vec(),
            truth: Vec::new(),
            errors: None,
            tally: UpdateTally::of(&updates),
            updates,
            gate_probability,
            accounting: accounting_of_summary(summary),
            messages: string_list(&summary["rejection_messages"]),
            summary: summary.clone(),
            config_name: config_name.to_string(),
            config_text: config_text.to_string(),
        }
    }

    /// A dead-reckoning run (`process pd0`): its track rows, whose status and NIS are those of
    /// the dead reckoner's two-component velocity update (crate::nav::dead_reckoning: NIS ~
    /// χ²(2), the page's DVL bounds), no innovation values and no gate; the accounting from
    /// the common keys of its summary; `config_text` the options the run used. Times are drawn
    /// from the first row (a PD0 track's are seconds since 1970).
    pub fn from_dead_reckoning(track: &[TrackRow], summary: &Value, frame: &LocalFrame, config_name: &str, config_text: &str) -> ReportPage {
        let t0 = track.first().map(|r| r.t).unwrap_or(0.0);
        let track: Vec<TrackRow> = track.iter().map(|r| TrackRow { t: r.t - t0, ..r.clone() }).collect();
        let updates: Vec<Update> = track
            .iter()
            .map(|r| Update { t: r.t, aid: "dvl", status: r.status.clone(), nis: r.nis, innovation: [f64::NAN; 2] })
            .collect();
        let track = &track[..];
        ReportPage {
            title: summary["file"].as_str().or(summary["source"].as_str()).map(str::to_string).unwrap_or_else(|| config_name.to_string()),
            mode: "process pd0".into(),
            tally: UpdateTally::of(&updates),
            updates,
            gate_probability: None,
            ..ReportPage::from_logs(track, &[], summary, frame, None, config_name, config_text)
        }
    }

    /// The same page, saying `mode` produced it (`process bag`, …).
    pub fn with_mode(mut self, mode: &str) -> ReportPage {
        self.mode = mode.to_string();
        self
    }

    /// The same page with the tally of every aiding epoch of the run, where the page was given
    /// its epochs thinned (a streamed `process logs` run).
    pub fn with_tally(mut self, tally: UpdateTally) -> ReportPage {
        self.tally = tally;
        self
    }

    /// A `simulate` run: run 0's estimated and true tracks, its errors and σ, the Monte Carlo
    /// RMS, the DVL epochs of run 0 (their NIS; the simulation keeps no innovation values) and
    /// the ping accounting over all runs.
    pub fn from_simulation(sc: &Scenario, mc: &McResult, summary: &Value, config_name: &str, config_text: &str) -> ReportPage {
        let frame = LocalFrame::new(sc.trajectory.latitude.si.to_degrees(), sc.trajectory.longitude.si.to_degrees());
        let rows = &mc.run0.rows;
        let track: Vec<TrackRow> = rows
            .iter()
            .map(|r| {
                let (lat, lon) = (r.est.lat.to_degrees(), r.est.lon.to_degrees());
                let p = frame.to_local(lat, lon);
                TrackRow {
                    t: r.out.t,
                    lat_deg: lat,
                    lon_deg: lon,
                    east_m: p.x,
                    north_m: p.y,
                    depth_m: -r.est.h,
                    v_east: r.est.vel.x,
                    v_north: r.est.vel.y,
                    v_up: r.est.vel.z,
                    heading_deg: r.est_euler.0.to_degrees().rem_euclid(360.0),
                    pitch_deg: r.est_euler.1.to_degrees(),
                    roll_deg: r.est_euler.2.to_degrees(),
                    sigma_east_m: r.out.var_e.sqrt(),
                    sigma_north_m: r.out.var_n.sqrt(),
                    sigma_v_east: f64::NAN,
                    sigma_v_north: f64::NAN,
                    sigma_heading_deg: r.var_heading.max(0.0).sqrt().to_degrees(),
                    status: r.out.status.name().to_string(),
                    nis: r.out.nis,
                    lag_s: f64::NAN,
                    extras: Vec::new(),
                }
            })
            .collect();
        let truth = rows
            .iter()
            .map(|r| {
                let p = frame.to_local(r.truth.lat.to_degrees(), r.truth.lon.to_degrees());
                (p.x, p.y)
            })
            .collect();
        // Every epoch is tallied; at most MAX_DRAWN_POINTS of them (evenly spaced, the first and
        // the last) are drawn, so the page's memory does not grow with the mission.
        let e = &mc.run0.epochs;
        let update = |x: &crate::sim::closed_loop::EpochOut| Update { t: x.t, aid: "dvl", status: x.status.name().to_string(), nis: x.nis, innovation: [f64::NAN; 2] };
        let mut tally = UpdateTally::default();
        for x in e {
            tally.push(&update(x));
        }
        let drawn = Thinned::of(0..e.len(), MAX_DRAWN_POINTS, |_| false);
        let errors = ErrorSeries {
            t: drawn.iter().map(|&i| e[i].t).collect(),
            east: drawn.iter().map(|&i| e[i].err_e).collect(),
            north: drawn.iter().map(|&i| e[i].err_n).collect(),
            sigma_east: drawn.iter().map(|&i| e[i].var_e.sqrt()).collect(),
            sigma_north: drawn.iter().map(|&i| e[i].var_n.sqrt()).collect(),
            mc_rms_horizontal: if mc.runs > 1 { drawn.iter().map(|&i| mc.stats.get(i).map_or(f64::NAN, |s| s.rms_h())).collect() } else { Vec::new() },
            runs: mc.runs,
        };
        let updates = drawn.iter().map(|&i| update(&e[i])).collect();
        let c = &mc.counts;
        let accounting = vec![SourceAccount {
            name: format!("DVL pings, all {} runs", mc.runs),
            read: c.pings,
            used: c.updates,
            rejected: vec![
                ("rejected (χ² gate or failed update)".into(), c.rejected),
                ("no bottom lock".into(), c.no_bottom_lock),
                ("dropout (no report)".into(), c.dropouts),
                ("unused (free-inertial run)".into(), c.unused),
            ],
        }];
        ReportPage {
            title: format!("{} ({config_name})", sc.name),
            mode: "simulate".into(),
            frame,
            track,
            truth,
            errors: Some(errors),
            updates,
            tally,
            gate_probability: sc.filter.gate.probability,
            accounting,
            messages: Vec::new(),
            summary: summary.clone(),
            config_name: config_name.to_string(),
            config_text: config_text.to_string(),
        }
    }

    /// The page as HTML text.
    pub fn render(&self) -> Result<String> {
        let mut h = String::with_capacity(1 << 20);
        let title = format!("auvnav report — {}", self.title);
        let _ = write!(
            h,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<header><h1>{}</h1><p class=\"sub\">{} · auvnav {} · {} track epochs · {} aiding epochs</p></header>\n",
            escape(&title),
            escape(&title),
            escape(&self.mode),
            env!("CARGO_PKG_VERSION"),
            self.track.len(),
            self.tally.epochs
        );
        h.push_str(&verdict_html(&self.summary));
        h.push_str("<nav><a href=\"#track\">track</a> · <a href=\"#time\">error and σ</a> · <a href=\"#nis\">innovations and NIS</a> · <a href=\"#accounting\">accounting</a> · <a href=\"#summary\">summary</a> · <a href=\"#config\">configuration</a></nav>\n");

        // Track.
        let (map, view) = map_svg(self)?;
        let _ = write!(
            h,
            "<section id=\"track\"><h2>Track</h2><figure class=\"map\" data-e0=\"{}\" data-e1=\"{}\" data-n0=\"{}\" data-n1=\"{}\" data-px0=\"{}\" data-px1=\"{}\" data-py0=\"{}\" data-py1=\"{}\" data-lat0=\"{}\" data-lon0=\"{}\" data-m-per-deg-lat=\"{}\" data-m-per-deg-lon=\"{}\">{map}<figcaption>East and North of the start (equal scales: {:.3} m per pixel on both axes); grey dashed lines: latitude and longitude; {}. <span class=\"readout\">Point at the map for coordinates.</span></figcaption></figure></section>\n",
            view.x.0, view.x.1, view.y.0, view.y.1, view.px.0, view.px.1, view.py.0, view.py.1,
            self.frame.lat0, self.frame.lon0, view.m_per_deg.0, view.m_per_deg.1,
            view.m_per_px.0,
            escape(&view.ellipse_note)
        );

        // Error and σ against time.
        h.push_str("<section id=\"time\"><h2>Error and σ against time</h2>");
        match &self.errors {
            Some(e) => {
                let shade = &self.tally.no_lock;
                for (axis, err, sig) in [("north", &e.north, &e.sigma_north), ("east", &e.east, &e.sigma_east)] {
                    h.push_str(&figure(&axis_error_svg(axis, &e.t, err, sig, &shade)?, &format!("Run 0: {axis} position error (estimated − true) and the filter's ±1σ, ±3σ; grey: no bottom lock.")));
                }
                h.push_str(&figure(&horizontal_error_svg(e, &shade)?, "Horizontal error of run 0, the filter's σ_H and, over several runs, the Monte Carlo RMS."));
            }
            None => {
                h.push_str("<p class=\"note\">No truth for this run: the plot shows the filter's own σ only.</p>");
                h.push_str(&figure(&sigma_svg(&self.track)?, "The filter's 1σ position uncertainty east, north and horizontal (√(σ_E² + σ_N²))."));
            }
        }
        h.push_str("</section>\n");

        // Innovations and NIS.
        h.push_str("<section id=\"nis\"><h2>Innovations and NIS</h2>");
        let dvl: Vec<&Update> = self.updates.iter().filter(|u| u.aid == "dvl").collect();
        if dvl.iter().any(|u| u.innovation.iter().all(|x| x.is_finite())) {
            h.push_str(&figure(&innovation_svg(&dvl)?, "DVL innovation (measured − predicted velocity) east and north of every epoch that formed one; the records carry no innovation covariance, so the normalised form is the NIS below."));
        } else {
            h.push_str("<p class=\"note\">This run's records keep no innovation values (a simulation or a dead-reckoning run keeps the NIS only).</p>");
        }
        // The numbers are of every DVL epoch (the tally), the plot of the drawn ones.
        let stats = self.tally.nis_stats();
        if stats.n > 0 {
            h.push_str(&figure(&nis_svg(&dvl, self.gate_probability)?, &format!("NIS of each DVL epoch (χ² with {NIS_DOF} degrees of freedom if the filter is consistent), its 95 % band, the moving mean over {} updates with its band, and the gate threshold.", stats.window)));
            let _ = write!(
                h,
                "<table class=\"kv\"><tr><th>DVL epochs with a NIS</th><td>{}</td></tr><tr><th>mean NIS</th><td>{:.3} (2 if consistent; 95 % band of the mean of {} values: [{:.3}, {:.3}])</td></tr><tr><th>inside the 95 % band [{:.4}, {:.3}]</th><td>{:.1} % (95 % if consistent)</td></tr></table>",
                stats.n,
                stats.mean,
                stats.n,
                stats.mean_band.0,
                stats.mean_band.1,
                stats.band.0,
                stats.band.1,
                100.0 * stats.inside
            );
        } else {
            h.push_str("<p class=\"note\">No DVL epoch formed a NIS.</p>");
        }
        h.push_str("</section>\n");

        h.push_str(&accounting_html(&self.accounting, &self.messages, &self.tally));
        h.push_str(&summary_html(&self.summary));
        let _ = write!(
            h,
            "<section id=\"config\"><h2>Configuration</h2><p>{}</p><pre class=\"config\">{}</pre></section>\n",
            escape(&self.config_name),
            escape(&self.config_text)
        );
        let _ = write!(h, "<footer>Written by auvnav {}; self-contained: opens offline.</footer>\n<script>{JS}</script>\n</body>\n</html>\n", env!("CARGO_PKG_VERSION"));
        Ok(h)
    }
}

/// Write `report.html` into `dir`; returns its path.
pub fn write_report(dir: &Path, page: &ReportPage) -> Result<PathBuf> {
    let path = dir.join("report.html");
    let text = page.render().map_err(|e| e.context(format!("drawing {}", path.display())))?;
    std::fs::write(&path, text).map_err(|e| Error::io("write", &path, e))?;
    Ok(path)
}

/// `s` with `& < > " '` replaced by their character references: safe as HTML text and inside a
/// quoted attribute.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

const CSS: &str = "
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0 auto;max-width:1180px;padding:0 16px 40px;color:#222;background:#fff}
h1{font-size:1.5em;margin:18px 0 2px}h2{font-size:1.2em;border-bottom:1px solid #ccc;padding-bottom:3px;margin-top:28px}
.sub{color:#666;margin:0 0 10px}nav{margin:8px 0 4px;color:#666}a{color:#1f5fa0}
.verdict{border-radius:6px;padding:12px 16px;margin:10px 0;font-size:1.15em;border:2px solid}
.verdict b{font-size:1.3em;text-transform:uppercase;letter-spacing:.05em}
.v-ok{background:#e8f5e9;border-color:#2e7d32;color:#1b5e20}.v-degraded{background:#fff8e1;border-color:#f9a825;color:#7a5200}
.v-failed{background:#ffebee;border-color:#c62828;color:#8e0000}.v-none{background:#f2f2f2;border-color:#999;color:#444}
.verdict ul{margin:6px 0 0;font-size:.9em}
figure{margin:10px 0 18px}figure svg{max-width:100%;height:auto;display:block}figcaption{color:#555;font-size:.9em;margin-top:4px}
.readout{font-family:ui-monospace,monospace;color:#1f5fa0}
table{border-collapse:collapse;margin:8px 0;font-size:.92em}td,th{border:1px solid #ccc;padding:3px 8px;text-align:left;vertical-align:top}
th{background:#f4f4f4}td.n{text-align:right;font-variant-numeric:tabular-nums}.bad{color:#c62828;font-weight:bold}.good{color:#2e7d32}
.note{color:#555;font-style:italic}pre{background:#f7f7f7;border:1px solid #ddd;padding:8px;overflow:auto;max-height:520px;font-size:.85em}
footer{margin-top:30px;color:#888;font-size:.85em}
";

/// The page's one script: the map's coordinate readout, and a marker that the page was built
/// (`data-report-ready` on `<html>`, with the number of figures; the browser test reads it).
const JS: &str = r#"
(function(){
  var figs=document.querySelectorAll('figure svg');
  var m=document.querySelector('figure.map');
  if(m){
    var d=m.dataset, svg=m.querySelector('svg'), out=m.querySelector('.readout');
    var num=function(k){return parseFloat(d[k]);};
    svg.addEventListener('mousemove',function(ev){
      var pt=svg.createSVGPoint(); pt.x=ev.clientX; pt.y=ev.clientY;
      var p=pt.matrixTransform(svg.getScreenCTM().inverse());
      var fx=(p.x-num('px0'))/(num('px1')-num('px0')), fy=(p.y-num('py0'))/(num('py1')-num('py0'));
      if(fx<0||fx>1||fy<0||fy>1){out.textContent='Point at the map for coordinates.';return;}
      var e=num('e0')+fx*(num('e1')-num('e0')), n=num('n1')-fy*(num('n1')-num('n0'));
      var lat=num('lat0')+n/num('mPerDegLat'), lon=num('lon0')+e/num('mPerDegLon');
      out.textContent='E '+e.toFixed(1)+' m, N '+n.toFixed(1)+' m ('+Math.abs(lat).toFixed(6)+'°'+(lat<0?'S':'N')+', '+Math.abs(lon).toFixed(6)+'°'+(lon<0?'W':'E')+')';
    });
  }
  var drawn=0; figs.forEach(function(s){ if(s.childElementCount>0) drawn++; });
  document.documentElement.setAttribute('data-report-ready', drawn+'/'+figs.length);
  console.log('auvnav report ready: '+drawn+' of '+figs.length+' figures drawn');
})();
"#;

fn figure(svg: &str, caption: &str) -> String {
    format!("<figure>{svg}<figcaption>{}</figcaption></figure>\n", escape(caption))
}

fn string_list(v: &Value) -> Vec<String> {
    v.as_array().map(|a| a.iter().map(|x| x.as_str().map(String::from).unwrap_or_else(|| x.to_string())).collect()).unwrap_or_default()
}

/// The accounting of a process summary: each log of its `logs` table (an
/// [`crate::formats::accounting::Accounting`] each), else the common keys.
pub fn accounting_of_summary(s: &Value) -> Vec<SourceAccount> {
    let one = |name: &str, a: &Value| -> Option<SourceAccount> {
        let read = a["records_read"].as_u64()?;
        let rejected = a["rejected"].as_object().map(|m| m.iter().map(|(k, v)| (k.clone(), v.as_u64().unwrap_or(0))).collect()).unwrap_or_default();
        Some(SourceAccount { name: name.to_string(), read, used: a["records_used"].as_u64().unwrap_or(0), rejected })
    };
    if let Some(logs) = s["logs"].as_object() {
        let v: Vec<SourceAccount> = logs.iter().filter_map(|(k, a)| one(k, a)).collect();
        if !v.is_empty() {
            return v;
        }
    }
    one("all inputs", s).into_iter().collect()
}

fn verdict_html(s: &Value) -> String {
    let (word, reasons) = match &s["verdict"] {
        Value::String(v) => (v.clone(), string_list(&s["verdict_reasons"])),
        Value::Object(o) => (
            o.get("verdict").or_else(|| o.get("status")).and_then(Value::as_str).unwrap_or("present").to_string(),
            string_list(o.get("reasons").unwrap_or(&s["verdict_reasons"])),
        ),
        Value::Null => {
            return "<div class=\"verdict v-none\" id=\"verdict\"><b>no verdict</b> — this run's summary has no <code>verdict</code> field.</div>\n".into()
        }
        other => (other.to_string(), Vec::new()),
    };
    let class = match word.as_str() {
        "ok" => "v-ok",
        "degraded" => "v-degraded",
        "failed" => "v-failed",
        _ => "v-none",
    };
    let mut h = format!("<div class=\"verdict {class}\" id=\"verdict\">Verdict: <b>{}</b>", escape(&word));
    if !reasons.is_empty() {
        h.push_str("<ul>");
        for r in &reasons {
            let _ = write!(h, "<li>{}</li>", escape(r));
        }
        h.push_str("</ul>");
    }
    h.push_str("</div>\n");
    h
}

fn accounting_html(acc: &[SourceAccount], messages: &[String], tally: &UpdateTally) -> String {
    let mut h = String::from("<section id=\"accounting\"><h2>Accounting</h2><table><tr><th>input</th><th>read</th><th>used</th><th>not used, by reason</th><th>check</th></tr>");
    for a in acc {
        let _ = write!(h, "<tr><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td>", escape(&a.name), a.read, a.used);
        let listed: Vec<_> = a.rejected.iter().filter(|r| r.1 > 0).collect();
        if listed.is_empty() {
            h.push_str("none");
        }
        for (k, n) in listed {
            let _ = write!(h, "{}: {n}<br>", escape(k));
        }
        let u = a.unaccounted();
        if u == 0 {
            h.push_str("</td><td class=\"good\">read = used + not used ✓</td></tr>");
        } else {
            let _ = write!(h, "</td><td class=\"bad\">{u} records unaccounted</td></tr>");
        }
    }
    h.push_str("</table>");
    if !messages.is_empty() {
        let _ = write!(h, "<details><summary>The first {} rejection messages</summary><ul>", messages.len());
        for m in messages {
            let _ = write!(h, "<li><code>{}</code></li>", escape(m));
        }
        h.push_str("</ul></details>");
    }
    let by: BTreeMap<(&str, &str), usize> = tally.outcomes.iter().map(|(aid, st, n)| ((*aid, st.as_str()), *n)).collect();
    if !by.is_empty() {
        h.push_str("<p>Aiding epochs of the plotted run by outcome:</p><table><tr><th>aid</th><th>outcome</th><th>epochs</th></tr>");
        for ((aid, st), n) in by {
            let _ = write!(h, "<tr><td>{aid}</td><td>{}</td><td class=\"n\">{n}</td></tr>", escape(st));
        }
        h.push_str("</table>");
    }
    h.push_str("</section>\n");
    h
}

fn summary_html(s: &Value) -> String {
    let mut h = String::from("<section id=\"summary\"><h2>Summary</h2><table class=\"kv\">");
    if let Some(o) = s.as_object() {
        for (k, v) in o {
            let text = match v {
                Value::String(x) => x.clone(),
                Value::Number(x) => match (x.as_i64(), x.as_f64()) {
                    (Some(i), _) => i.to_string(),
                    (None, Some(f)) => format!("{}", (f * 1e6).round() / 1e6),
                    _ => x.to_string(),
                },
                Value::Bool(b) => b.to_string(),
                Value::Null => "—".into(),
                _ => continue,
            };
            let _ = write!(h, "<tr><th>{}</th><td>{}</td></tr>", escape(k), escape(&text));
        }
    }
    let pretty = serde_json::to_string_pretty(s).unwrap_or_default();
    let _ = write!(h, "</table><details><summary>summary.json in full</summary><pre>{}</pre></details></section>\n", escape(&pretty));
    h
}

// ───────────────────────────── figures ─────────────────────────────

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
type DrawResult<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn draw_error(what: &str, e: Box<dyn std::error::Error>) -> Error {
    Error::other(format!("drawing the {what} figure: {e}"))
}

/// Figure width and the legend strip on its right, pixels.
const W: u32 = 1100;
const LEGEND_W: u32 = 250;
const FONT: &str = "sans-serif";
const GREY: RGBColor = RGBColor(150, 150, 150);
const BLUE: RGBColor = RGBColor(31, 119, 180);
const RED: RGBColor = RGBColor(214, 39, 40);
const GREEN: RGBColor = RGBColor(44, 160, 44);
const ORANGE: RGBColor = RGBColor(255, 127, 14);
const PURPLE: RGBColor = RGBColor(148, 103, 189);

/// Line styles of curves and legend entries.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Dash {
    Solid,
    Dashed,
    Dotted,
}

/// A legend entry's symbol.
#[derive(Debug, Clone, Copy)]
enum Mark {
    Line(RGBColor, Dash),
    Dot(RGBColor),
    Fill(RGBColor),
}

/// Every k-th point, so that at most [`MAX_POINTS`] remain (the last point kept).
fn thin<T: Copy>(v: &[T]) -> Vec<T> {
    let k = v.len().div_ceil(MAX_POINTS).max(1);
    let mut o: Vec<T> = v.iter().step_by(k).copied().collect();
    if k > 1 && (v.len() - 1) % k != 0 {
        o.push(v[v.len() - 1]);
    }
    o
}

fn finite_pts(x: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    x.iter().zip(y).filter(|(a, b)| a.is_finite() && b.is_finite()).map(|(&a, &b)| (a, b)).collect()
}

fn draw_curve<DB: DrawingBackend, CT: CoordTranslate<From = (f64, f64)>>(
    chart: &mut ChartContext<DB, CT>,
    pts: &[(f64, f64)],
    color: RGBColor,
    dash: Dash,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let pts = thin(pts);
    let style = color.stroke_width(2);
    match dash {
        Dash::Solid => chart.draw_series(LineSeries::new(pts, style)).map(|_| ()),
        Dash::Dashed => chart.draw_series(DashedLineSeries::new(pts, 9, 6, style)).map(|_| ()),
        Dash::Dotted => chart.draw_series(DashedLineSeries::new(pts, 2, 5, style)).map(|_| ()),
    }
    .map_err(|e| e.to_string().into())
}

/// The legend in its own strip right of the plot, never over the data.
fn draw_legend(area: &Area, entries: &[(String, Mark)]) -> DrawResult<()> {
    let (x, mut y) = (12i32, 30i32);
    for (label, mark) in entries {
        match *mark {
            Mark::Line(c, dash) => {
                let (on, off) = match dash {
                    Dash::Solid => (30, 0),
                    Dash::Dashed => (9, 6),
                    Dash::Dotted => (2, 5),
                };
                let mut a = 0;
                while a < 30 {
                    let b = (a + on).min(30);
                    area.draw(&PathElement::new(vec![(x + a, y), (x + b, y)], c.stroke_width(2)))?;
                    if off == 0 {
                        break;
                    }
                    a = b + off;
                }
            }
            Mark::Dot(c) => area.draw(&Circle::new((x + 15, y), 4, c.filled()))?,
            Mark::Fill(c) => area.draw(&Rectangle::new([(x, y - 7), (x + 30, y + 7)], c.filled()))?,
        }
        // Long labels wrap onto a second line.
        let mut lines = vec![String::new()];
        for w in label.split(' ') {
            if lines.last().unwrap().chars().count() + w.chars().count() > 26 {
                lines.push(String::new());
            }
            let l = lines.last_mut().unwrap();
            if !l.is_empty() {
                l.push(' ');
            }
            l.push_str(w);
        }
        for (i, l) in lines.iter().enumerate() {
            area.draw(&Text::new(l.clone(), (x + 40, y - 8 + 17 * i as i32), (FONT, 15)))?;
        }
        y += 17 * lines.len() as i32 + 12;
    }
    Ok(())
}

/// Render a figure of `h` pixels: `draw` gets the plot area and returns the legend entries.
fn svg_figure(what: &str, h: u32, draw: impl FnOnce(&Area) -> DrawResult<Vec<(String, Mark)>>) -> Result<String> {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (W, h)).into_drawing_area();
        let r: DrawResult<()> = (|| {
            root.fill(&WHITE)?;
            let (plot, legend) = root.split_horizontally(W - LEGEND_W);
            let entries = draw(&plot)?;
            draw_legend(&legend, &entries)?;
            root.present()?;
            Ok(())
        })();
        r.map_err(|e| draw_error(what, e))?;
    }
    Ok(buf)
}

/// An axis label: the value to 6 decimals without trailing zeros (2000, 0.3, −1.25).
fn tick(v: &f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.replace('-', "−") }
}

fn range_of(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = vals.filter(|v| v.is_finite()).fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
    if lo > hi {
        (0.0, 1.0)
    } else if lo == hi {
        (lo - 1.0, hi + 1.0)
    } else {
        (lo, hi)
    }
}

/// A time-series chart over `t` with `y` range, labelled axes, the shaded intervals in grey.
fn time_chart<'a, 'b>(
    area: &'a Area<'b>,
    t: (f64, f64),
    y: (f64, f64),
    y_label: &str,
    shade: &[(f64, f64)],
) -> DrawResult<ChartContext<'a, SVGBackend<'b>, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>> {
    let pad = 0.05 * (y.1 - y.0);
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(t.0..t.1, (y.0 - pad)..(y.1 + pad))?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc(y_label)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .light_line_style(RGBColor(238, 238, 238))
        .draw()?;
    for &(a, b) in shade {
        chart.draw_series(std::iter::once(Rectangle::new([(a, y.0 - pad), (b, y.1 + pad)], RGBColor(200, 200, 200).mix(0.5).filled())))?;
    }
    Ok(chart)
}

/// Intervals of consecutive DVL epochs without bottom lock (each epoch covers the interval
/// since the previous epoch).
#[cfg(test)]
fn no_lock_intervals(updates: &[Update]) -> Vec<(f64, f64)> {
    UpdateTally::of(updates).no_lock
}

fn axis_error_svg(axis: &str, t: &[f64], err: &[f64], sig: &[f64], shade: &[(f64, f64)]) -> Result<String> {
    svg_figure(&format!("{axis} error"), 400, |area| {
        let three: Vec<f64> = sig.iter().map(|s| 3.0 * s).collect();
        let lim = range_of(err.iter().copied().chain(three.iter().copied()).chain(three.iter().map(|v| -v)));
        let mut chart = time_chart(area, range_of(t.iter().copied()), lim, &format!("{axis} error [m]"), shade)?;
        let neg = |v: &[f64]| v.iter().map(|x| -x).collect::<Vec<f64>>();
        draw_curve(&mut chart, &finite_pts(t, &three), GREY, Dash::Dotted)?;
        draw_curve(&mut chart, &finite_pts(t, &neg(&three)), GREY, Dash::Dotted)?;
        draw_curve(&mut chart, &finite_pts(t, sig), RGBColor(0, 0, 0), Dash::Dashed)?;
        draw_curve(&mut chart, &finite_pts(t, &neg(sig)), RGBColor(0, 0, 0), Dash::Dashed)?;
        draw_curve(&mut chart, &finite_pts(t, err), BLUE, Dash::Solid)?;
        let mut l = vec![
            (format!("{axis} error, run 0"), Mark::Line(BLUE, Dash::Solid)),
            ("filter ±1σ".to_string(), Mark::Line(RGBColor(0, 0, 0), Dash::Dashed)),
            ("filter ±3σ".to_string(), Mark::Line(GREY, Dash::Dotted)),
        ];
        if !shade.is_empty() {
            l.push(("no bottom lock".into(), Mark::Fill(RGBColor(210, 210, 210))));
        }
        Ok(l)
    })
}

fn horizontal_error_svg(e: &ErrorSeries, shade: &[(f64, f64)]) -> Result<String> {
    svg_figure("horizontal error", 400, |area| {
        let herr: Vec<f64> = e.east.iter().zip(&e.north).map(|(a, b)| a.hypot(*b)).collect();
        let sh: Vec<f64> = e.sigma_east.iter().zip(&e.sigma_north).map(|(a, b)| a.hypot(*b)).collect();
        let (_, hi) = range_of(herr.iter().chain(&sh).chain(&e.mc_rms_horizontal).copied());
        let mut chart = time_chart(area, range_of(e.t.iter().copied()), (0.0, hi), "horizontal error [m]", shade)?;
        draw_curve(&mut chart, &finite_pts(&e.t, &sh), RGBColor(0, 0, 0), Dash::Dashed)?;
        draw_curve(&mut chart, &finite_pts(&e.t, &herr), BLUE, Dash::Solid)?;
        let mut l = vec![
            ("horizontal error, run 0".to_string(), Mark::Line(BLUE, Dash::Solid)),
            ("filter σ_H, run 0".to_string(), Mark::Line(RGBColor(0, 0, 0), Dash::Dashed)),
        ];
        if !e.mc_rms_horizontal.is_empty() {
            draw_curve(&mut chart, &finite_pts(&e.t, &e.mc_rms_horizontal), RED, Dash::Solid)?;
            l.push((format!("Monte Carlo RMS, {} runs", e.runs), Mark::Line(RED, Dash::Solid)));
        }
        if !shade.is_empty() {
            l.push(("no bottom lock".into(), Mark::Fill(RGBColor(210, 210, 210))));
        }
        Ok(l)
    })
}

fn sigma_svg(track: &[TrackRow]) -> Result<String> {
    svg_figure("σ", 400, |area| {
        let t: Vec<f64> = track.iter().map(|r| r.t).collect();
        let se: Vec<f64> = track.iter().map(|r| r.sigma_east_m).collect();
        let sn: Vec<f64> = track.iter().map(|r| r.sigma_north_m).collect();
        let sh: Vec<f64> = se.iter().zip(&sn).map(|(a, b)| a.hypot(*b)).collect();
        let (_, hi) = range_of(sh.iter().copied());
        let mut chart = time_chart(area, range_of(t.iter().copied()), (0.0, hi), "1σ position [m]", &[])?;
        draw_curve(&mut chart, &finite_pts(&t, &sh), RGBColor(0, 0, 0), Dash::Solid)?;
        draw_curve(&mut chart, &finite_pts(&t, &se), BLUE, Dash::Dashed)?;
        draw_curve(&mut chart, &finite_pts(&t, &sn), RED, Dash::Dotted)?;
        Ok(vec![
            ("σ horizontal".to_string(), Mark::Line(RGBColor(0, 0, 0), Dash::Solid)),
            ("σ east".to_string(), Mark::Line(BLUE, Dash::Dashed)),
            ("σ north".to_string(), Mark::Line(RED, Dash::Dotted)),
        ])
    })
}

fn innovation_svg(dvl: &[&Update]) -> Result<String> {
    svg_figure("innovation", 400, |area| {
        let ok: Vec<&&Update> = dvl.iter().filter(|u| u.innovation.iter().all(|x| x.is_finite())).collect();
        let lim = range_of(ok.iter().flat_map(|u| u.innovation));
        let m = lim.0.abs().max(lim.1.abs());
        let mut chart = time_chart(area, range_of(dvl.iter().map(|u| u.t)), (-m, m), "innovation [m/s]", &[])?;
        let pts = |i: usize| thin(&ok.iter().map(|u| (u.t, u.innovation[i])).collect::<Vec<_>>());
        chart.draw_series(pts(0).into_iter().map(|p| Circle::new(p, 2, BLUE.filled())))?;
        chart.draw_series(pts(1).into_iter().map(|p| Circle::new(p, 2, RED.filled())))?;
        Ok(vec![("east innovation".into(), Mark::Dot(BLUE)), ("north innovation".into(), Mark::Dot(RED))])
    })
}

/// NIS statistics against χ²([`NIS_DOF`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NisStats {
    /// Epochs with a finite NIS.
    pub n: usize,
    /// Their mean.
    pub mean: f64,
    /// The two-sided 95 % band of one NIS.
    pub band: (f64, f64),
    /// Fraction of the NIS values inside `band`.
    pub inside: f64,
    /// The 95 % band of the mean of `n` values: χ²(n·dof) quantiles / n.
    pub mean_band: (f64, f64),
    /// Updates in the moving window.
    pub window: usize,
}

impl NisStats {
    /// The statistics of the finite NIS values of `updates`.
    pub fn of(updates: &[&Update]) -> NisStats {
        let band = nis_band(1);
        let (mut n, mut sum, mut inside) = (0, 0.0, 0);
        for x in updates.iter().map(|u| u.nis).filter(|x| x.is_finite()) {
            n += 1;
            sum += x;
            inside += (x >= band.0 && x <= band.1) as usize;
        }
        NisStats::of_sums(n, sum, inside)
    }

    /// The statistics of `n` finite NIS values of sum `sum`, `inside` of them inside the band
    /// of one NIS.
    pub fn of_sums(n: usize, sum: f64, inside: usize) -> NisStats {
        NisStats {
            n,
            mean: sum / n.max(1) as f64,
            band: nis_band(1),
            inside: inside as f64 / n.max(1) as f64,
            mean_band: nis_band(n.max(1)),
            window: NIS_WINDOW.min((n / 4).max(1)),
        }
    }
}

/// The two-sided 95 % band of the mean of `w` independent χ²([`NIS_DOF`]) values.
pub fn nis_band(w: usize) -> (f64, f64) {
    let k = w * NIS_DOF;
    (chi2_quantile(0.025, k) / w as f64, chi2_quantile(0.975, k) / w as f64)
}

/// The trailing moving mean over `w` values: one point per value from the w-th on.
pub fn moving_mean(t: &[f64], v: &[f64], w: usize) -> Vec<(f64, f64)> {
    if w == 0 || v.len() < w {
        return Vec::new();
    }
    let mut out = Vec::with_capacity(v.len() - w + 1);
    let mut s: f64 = v[..w].iter().sum();
    out.push((t[w - 1], s / w as f64));
    for i in w..v.len() {
        s += v[i] - v[i - w];
        out.push((t[i], s / w as f64));
    }
    out
}

fn nis_svg(dvl: &[&Update], gate: Option<f64>) -> Result<String> {
    svg_figure("NIS", 460, |area| {
        let with: Vec<&&Update> = dvl.iter().filter(|u| u.nis.is_finite()).collect();
        let st = NisStats::of(dvl);
        let t: Vec<f64> = with.iter().map(|u| u.t).collect();
        let v: Vec<f64> = with.iter().map(|u| u.nis).collect();
        let floor = 1e-4;
        let threshold = gate.map(|p| chi2_quantile(p, NIS_DOF));
        let top = v.iter().copied().chain(threshold).fold(st.band.1, f64::max) * 2.0;
        let tr = range_of(dvl.iter().map(|u| u.t));
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(80)
            .build_cartesian_2d(tr.0..tr.1, (floor..top).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc("NIS (log scale)")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .x_label_formatter(&tick)
            .light_line_style(RGBColor(238, 238, 238))
            .y_label_formatter(&tick)
            .draw()?;
        let mut legend = Vec::new();
        for (status, color) in [("updated", BLUE), ("forced", ORANGE), ("rejected", RED)] {
            let pts: Vec<(f64, f64)> = with.iter().filter(|u| u.status.starts_with(status)).map(|u| (u.t, u.nis.max(floor))).collect();
            if pts.is_empty() {
                continue;
            }
            let n = pts.len();
            let shown = thin(&pts);
            chart.draw_series(shown.iter().map(|&p| Circle::new(p, 2, color.filled())))?;
            let thinned = if shown.len() < n { format!(", 1 in {} shown", n.div_ceil(MAX_POINTS)) } else { String::new() };
            legend.push((format!("NIS, {status} ({n}{thinned})"), Mark::Dot(color)));
        }
        let hline = |y: f64| vec![(tr.0, y), (tr.1, y)];
        draw_curve(&mut chart, &hline(st.band.0), RGBColor(0, 0, 0), Dash::Dashed)?;
        draw_curve(&mut chart, &hline(st.band.1), RGBColor(0, 0, 0), Dash::Dashed)?;
        legend.push((format!("95 % band of one NIS [{:.3}, {:.2}]", st.band.0, st.band.1), Mark::Line(RGBColor(0, 0, 0), Dash::Dashed)));
        let mm = moving_mean(&t, &v, st.window);
        if !mm.is_empty() {
            let wb = nis_band(st.window);
            draw_curve(&mut chart, &mm, GREEN, Dash::Solid)?;
            draw_curve(&mut chart, &hline(wb.0), GREEN, Dash::Dotted)?;
            draw_curve(&mut chart, &hline(wb.1), GREEN, Dash::Dotted)?;
            legend.push((format!("mean of the last {} NIS", st.window), Mark::Line(GREEN, Dash::Solid)));
            legend.push((format!("its 95 % band [{:.2}, {:.2}]", wb.0, wb.1), Mark::Line(GREEN, Dash::Dotted)));
        }
        if let (Some(th), Some(p)) = (threshold, gate) {
            draw_curve(&mut chart, &hline(th), PURPLE, Dash::Dashed)?;
            legend.push((format!("χ² gate threshold {th:.1} (P = {p})"), Mark::Line(PURPLE, Dash::Dashed)));
        }
        Ok(legend)
    })
}

/// Where the map's data sit in its SVG: the metre ranges, the plot area's pixel box, metres
/// per pixel on each axis (equal), metres per degree of latitude and longitude at the origin.
#[derive(Debug, Clone, PartialEq)]
pub struct MapView {
    /// East range, m.
    pub x: (f64, f64),
    /// North range, m.
    pub y: (f64, f64),
    /// Plot area, pixels across.
    pub px: (i32, i32),
    /// Plot area, pixels down.
    pub py: (i32, i32),
    /// Metres per pixel, East and North.
    pub m_per_px: (f64, f64),
    /// Metres per degree of latitude, of longitude.
    pub m_per_deg: (f64, f64),
    /// What the ellipses show (probability, magnification).
    pub ellipse_note: String,
    /// The latitudes and longitudes of the grid lines drawn, degrees.
    pub grid: (Vec<f64>, Vec<f64>),
}

/// Points of the ellipse (e/a)² + (n/b)² = 1 about (`e0`, `n0`), closed.
pub fn ellipse(e0: f64, n0: f64, a: f64, b: f64, points: usize) -> Vec<(f64, f64)> {
    (0..=points)
        .map(|i| {
            let th = std::f64::consts::TAU * i as f64 / points as f64;
            (e0 + a * th.cos(), n0 + b * th.sin())
        })
        .collect()
}

/// Grid values: multiples of a step of 1, 2 or 5 × 10ⁿ giving 3 to 8 lines over (`lo`, `hi`).
pub fn nice_steps(lo: f64, hi: f64) -> Vec<f64> {
    let span = hi - lo;
    if !(span > 0.0) || !span.is_finite() {
        return Vec::new();
    }
    let mut step = 10f64.powf((span / 5.0).log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if span / (step * m) <= 8.0 {
            step *= m;
            break;
        }
    }
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|i| i as f64 * step).collect()
}

/// Decimals that show a step of `step` degrees (a step of m × 10ⁿ, n < 0, needs −n).
fn decimals(step: f64) -> usize {
    (-(step.log10() + 1e-9).floor()).max(0.0) as usize
}

/// The track map: equal scales, a latitude/longitude grid, the σ ellipses, the truth.
fn map_svg(p: &ReportPage) -> Result<(String, MapView)> {
    let h = 760u32;
    let est: Vec<(f64, f64)> = p.track.iter().map(|r| (r.east_m, r.north_m)).filter(|(e, n)| e.is_finite() && n.is_finite()).collect();
    let k = chi2_quantile(ELLIPSE_PROBABILITY, 2).sqrt();
    // The epochs of the ellipses: evenly spaced in time over the rows with a σ.
    let with_sigma: Vec<&TrackRow> = p.track.iter().filter(|r| r.sigma_east_m.is_finite() && r.sigma_north_m.is_finite() && r.east_m.is_finite()).collect();
    let picks: Vec<&TrackRow> = if with_sigma.is_empty() {
        Vec::new()
    } else {
        let n = with_sigma.len();
        let m = ELLIPSES.min(n);
        let mut v: Vec<&TrackRow> = (0..m).map(|i| with_sigma[if m == 1 { n - 1 } else { i * (n - 1) / (m - 1) }]).collect();
        v.dedup_by(|a, b| std::ptr::eq(*a, *b));
        v
    };
    let all = || est.iter().chain(&p.truth).copied();
    let (e0, e1) = range_of(all().map(|q| q.0));
    let (n0, n1) = range_of(all().map(|q| q.1));
    let span = (e1 - e0).max(n1 - n0).max(1.0);
    let a_max = picks.iter().map(|r| k * r.sigma_east_m.max(r.sigma_north_m)).fold(0.0, f64::max);
    let mut mag = 1.0;
    if a_max > 0.0 {
        'outer: for exp in 0..8 {
            for m in [1.0, 2.0, 5.0] {
                mag = m * 10f64.powi(exp);
                if mag * a_max >= 0.02 * span {
                    break 'outer;
                }
            }
        }
    }
    let ellipses: Vec<Vec<(f64, f64)>> =
        picks.iter().map(|r| ellipse(r.east_m, r.north_m, mag * k * r.sigma_east_m, mag * k * r.sigma_north_m, 72)).collect();
    let (e0, e1) = range_of(all().chain(ellipses.iter().flatten().copied()).map(|q| q.0));
    let (n0, n1) = range_of(all().chain(ellipses.iter().flatten().copied()).map(|q| q.1));
    // The plot area's pixels (the margins and label areas below, the legend strip aside).
    let (margin, xl, yl) = (14u32, 50u32, 84u32);
    let (pw, ph) = ((W - LEGEND_W - 2 * margin - yl) as f64, (h - 2 * margin - xl) as f64);
    let scale = ((e1 - e0) / pw).max((n1 - n0) / ph).max(1e-3) * 1.08;
    let (ce, cn) = ((e0 + e1) / 2.0, (n0 + n1) / 2.0);
    let x = (ce - scale * pw / 2.0, ce + scale * pw / 2.0);
    let y = (cn - scale * ph / 2.0, cn + scale * ph / 2.0);
    let frame = p.frame;
    let m_per_deg = (frame.to_local(frame.lat0 + 1.0, frame.lon0).y, frame.to_local(frame.lat0, frame.lon0 + 1.0).x);
    let (lat_a, lon_a) = frame.to_geo(&nalgebra::Vector2::new(x.0, y.0));
    let (lat_b, lon_b) = frame.to_geo(&nalgebra::Vector2::new(x.1, y.1));
    let lats = nice_steps(lat_a, lat_b);
    let lons = nice_steps(lon_a, lon_b);
    let mut pixels = ((0, 0), (0, 0));
    let ellipse_note = if picks.is_empty() {
        "no σ on this track, no ellipses".to_string()
    } else {
        format!(
            "orange: {:.0} % position ellipses (k = {k:.3} σ) at {} epochs{}, axes along East and North because the track rows carry σ_E and σ_N but not their correlation",
            100.0 * ELLIPSE_PROBABILITY,
            picks.len(),
            if mag > 1.0 { format!(", magnified ×{mag} to be visible") } else { String::new() }
        )
    };
    let svg = svg_figure("track", h, |area| {
        let mut chart = ChartBuilder::on(area)
            .margin(margin)
            .x_label_area_size(xl)
            .y_label_area_size(yl)
            .build_cartesian_2d(x.0..x.1, y.0..y.1)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("East of the start [m]")
            .y_desc("North of the start [m]")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .draw()?;
        let (px, py) = chart.plotting_area().get_pixel_range();
        pixels = ((px.start, px.end), (py.start, py.end));
        let grid_style = RGBColor(170, 170, 170);
        let ld = decimals(lats.windows(2).next().map(|w| w[1] - w[0]).unwrap_or(1.0));
        let od = decimals(lons.windows(2).next().map(|w| w[1] - w[0]).unwrap_or(1.0));
        for &lat in &lats {
            let n = frame.to_local(lat, frame.lon0).y;
            draw_curve(&mut chart, &[(x.0, n), (x.1, n)], grid_style, Dash::Dashed)?;
            let label = format!("{:.*}°{}", ld, lat.abs(), if lat < 0.0 { 'S' } else { 'N' });
            // Right end, just above its line (a text's anchor is its top-left corner), on white.
            let at = (x.1 - 80.0 * scale, n + 17.0 * scale);
            chart.draw_series(std::iter::once(Rectangle::new([(at.0 - 2.0 * scale, at.1 + scale), (at.0 + 76.0 * scale, at.1 - 15.0 * scale)], WHITE.mix(0.85).filled())))?;
            chart.draw_series(std::iter::once(Text::new(label, at, (FONT, 13).into_font().color(&RGBColor(110, 110, 110)))))?;
        }
        for &lon in &lons {
            let e = frame.to_local(frame.lat0, lon).x;
            draw_curve(&mut chart, &[(e, y.0), (e, y.1)], grid_style, Dash::Dashed)?;
            let label = format!("{:.*}°{}", od, lon.abs(), if lon < 0.0 { 'W' } else { 'E' });
            // Bottom, right of its line, on white.
            let at = (e + 4.0 * scale, y.0 + 19.0 * scale);
            chart.draw_series(std::iter::once(Rectangle::new([(at.0 - 2.0 * scale, at.1 + scale), (at.0 + 76.0 * scale, at.1 - 15.0 * scale)], WHITE.mix(0.85).filled())))?;
            chart.draw_series(std::iter::once(Text::new(label, at, (FONT, 13).into_font().color(&RGBColor(110, 110, 110)))))?;
        }
        let mut legend = Vec::new();
        for el in &ellipses {
            chart.draw_series(std::iter::once(Polygon::new(el.clone(), ORANGE.mix(0.15).filled())))?;
            draw_curve(&mut chart, el, ORANGE, Dash::Solid)?;
        }
        // The estimate first, the true track dashed over it: both stay visible where they meet.
        draw_curve(&mut chart, &est, BLUE, Dash::Solid)?;
        legend.push((if p.truth.is_empty() { "estimated track" } else { "estimated track, run 0" }.to_string(), Mark::Line(BLUE, Dash::Solid)));
        if !p.truth.is_empty() {
            draw_curve(&mut chart, &p.truth, RGBColor(0, 0, 0), Dash::Dashed)?;
            legend.push(("true track".to_string(), Mark::Line(RGBColor(0, 0, 0), Dash::Dashed)));
        }
        if let (Some(&a), Some(&b)) = (est.first(), est.last()) {
            chart.draw_series(std::iter::once(Circle::new(a, 6, GREEN.filled())))?;
            chart.draw_series(std::iter::once(Circle::new(b, 6, RED.filled())))?;
            legend.push(("start".into(), Mark::Dot(GREEN)));
            legend.push(("end".into(), Mark::Dot(RED)));
        }
        if !ellipses.is_empty() {
            let magn = if mag > 1.0 { format!(" magnified ×{mag}") } else { String::new() };
            legend.push((format!("{:.0} % σ ellipse{magn}", 100.0 * ELLIPSE_PROBABILITY), Mark::Line(ORANGE, Dash::Solid)));
        }
        legend.push(("latitude / longitude".into(), Mark::Line(grid_style, Dash::Dashed)));
        Ok(legend)
    })?;
    let (px, py) = pixels;
    let m_per_px = ((x.1 - x.0) / (px.1 - px.0) as f64, (y.1 - y.0) / (py.1 - py.0) as f64);
    Ok((svg, MapView { x, y, px, py, m_per_px, m_per_deg, ellipse_note, grid: (lats, lons) }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn row(t: f64, e: f64, n: f64, se: f64, sn: f64) -> TrackRow {
        let f = LocalFrame::new(30.0, 120.0);
        let (lat, lon) = f.to_geo(&nalgebra::Vector2::new(e, n));
        TrackRow {
            t,
            lat_deg: lat,
            lon_deg: lon,
            east_m: e,
            north_m: n,
            depth_m: 10.0,
            v_east: 0.0,
            v_north: 0.0,
            v_up: 0.0,
            heading_deg: 0.0,
            pitch_deg: 0.0,
            roll_deg: 0.0,
            sigma_east_m: se,
            sigma_north_m: sn,
            sigma_v_east: f64::NAN,
            sigma_v_north: f64::NAN,
            sigma_heading_deg: f64::NAN,
            status: "updated".into(),
            nis: 1.0,
            lag_s: 0.0,
            extras: vec![],
        }
    }

    fn page(track: Vec<TrackRow>, summary: Value) -> ReportPage {
        ReportPage {
            title: "t".into(),
            mode: "test".into(),
            frame: LocalFrame::new(30.0, 120.0),
            track,
            truth: vec![],
            errors: None,
            updates: vec![],
            tally: UpdateTally::default(),
            gate_probability: None,
            accounting: vec![],
            messages: vec![],
            summary,
            config_name: "c.toml".into(),
            config_text: String::new(),
        }
    }

    #[test]
    fn escape_neutralises_markup() {
        assert_eq!(escape(r#"<script>alert("x")</script> & 'y'"#), "&lt;script&gt;alert(&quot;x&quot;)&lt;/script&gt; &amp; &#39;y&#39;");
        // A page whose configuration, file name and summary carry markup shows it as text.
        let mut p = page(vec![row(0.0, 0.0, 0.0, 1.0, 1.0), row(1.0, 100.0, 30.0, 1.0, 2.0)], json!({"<img src=x onerror=alert(1)>": "</td><script>bad()</script>"}));
        p.config_name = "<b>name</b>.toml".into();
        p.config_text = "description = \"</pre><script>bad()</script>\"".into();
        p.messages = vec!["<iframe>".into()];
        let h = p.render().unwrap();
        assert!(!h.contains("<script>bad") && !h.contains("<img src=x") && !h.contains("<b>name") && !h.contains("<iframe>"));
        assert!(h.contains("&lt;script&gt;bad()") && h.contains("&lt;b&gt;name&lt;/b&gt;.toml"));
        // Exactly one script element: the page's own.
        assert_eq!(h.matches("<script").count(), 1);
    }

    #[test]
    fn the_page_fetches_nothing() {
        let h = page(vec![row(0.0, 0.0, 0.0, 1.0, 1.0), row(1.0, 10.0, 3.0, 1.0, 2.0)], json!({})).render().unwrap();
        for bad in ["src=\"http", "href=\"http", "<link", "@import", "url(http", "<img", "<iframe"] {
            assert!(!h.contains(bad), "page contains {bad}");
        }
    }

    #[test]
    fn verdict_is_shown_or_its_absence_said() {
        assert!(verdict_html(&json!({})).contains("no verdict"));
        let v = verdict_html(&json!({"verdict": "degraded", "verdict_reasons": ["only 40 % of DVL pings used"]}));
        assert!(v.contains("v-degraded") && v.contains("<b>degraded</b>") && v.contains("only 40 % of DVL pings used"));
        let v = verdict_html(&json!({"verdict": {"verdict": "failed", "reasons": ["<none used>"]}}));
        assert!(v.contains("v-failed") && v.contains("&lt;none used&gt;"));
    }

    #[test]
    fn ellipse_points_lie_on_the_ellipse() {
        // Oracle: the implicit equation of the ellipse.
        for (x, y) in ellipse(5.0, -3.0, 2.0, 0.5, 40) {
            assert!((((x - 5.0) / 2.0).powi(2) + ((y + 3.0) / 0.5).powi(2) - 1.0).abs() < 1e-12);
        }
        // The 95 % radius: a second method, the closed form of the χ²(2) quantile.
        let k2 = chi2_quantile(ELLIPSE_PROBABILITY, 2);
        assert!((k2 - (-2.0 * (1.0f64 - 0.95).ln())).abs() < 1e-9, "{k2}");
    }

    #[test]
    fn nis_bounds_match_closed_forms_and_cover_95_percent() {
        // One NIS of 2 d.o.f.: q(p) = −2 ln(1 − p).
        let (lo, hi) = nis_band(1);
        assert!((lo - (-2.0 * 0.975f64.ln())).abs() < 1e-9 && (hi - (-2.0 * 0.025f64.ln())).abs() < 1e-9, "{lo} {hi}");
        // The band of a mean narrows around 1 per d.o.f. … (mean of χ²(2)/2·2 = 2).
        let (a, b) = nis_band(400);
        assert!(a < 2.0 && b > 2.0 && b - a < 0.6, "{a} {b}");
        // Monte Carlo: χ²(2) draws (−2 ln U) fall inside the one-NIS band 95 % of the time
        // and their mean inside the band of the mean.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = 20_000;
        let ups: Vec<Update> =
            (0..n).map(|i| Update { t: i as f64, aid: "dvl", status: "updated".into(), nis: -2.0 * (1.0 - rng.gen::<f64>()).ln(), innovation: [0.0; 2] }).collect();
        let refs: Vec<&Update> = ups.iter().collect();
        let s = NisStats::of(&refs);
        let sd = (0.95 * 0.05 / n as f64).sqrt();
        assert!((s.inside - 0.95).abs() < 4.0 * sd, "inside {}", s.inside);
        assert!(s.mean > s.mean_band.0 && s.mean < s.mean_band.1, "mean {} band {:?}", s.mean, s.mean_band);
    }

    #[test]
    fn moving_mean_against_direct_sums() {
        let t: Vec<f64> = (0..10).map(|i| i as f64).collect();
        let v: Vec<f64> = (0..10).map(|i| (i * i) as f64).collect();
        let m = moving_mean(&t, &v, 3);
        assert_eq!(m.len(), 8);
        for (j, (tt, mm)) in m.iter().enumerate() {
            let direct = (v[j] + v[j + 1] + v[j + 2]) / 3.0;
            assert_eq!(*tt, t[j + 2]);
            assert!((mm - direct).abs() < 1e-12);
        }
    }

    #[test]
    fn a_thinned_page_states_the_tally_of_every_epoch() {
        // 12 000 DVL epochs (NIS cycling through values inside and outside the band, two stretches
        // without bottom lock) and some depth epochs; the page draws at most MAX_DRAWN_POINTS of
        // them, and its numbers must be those of all of them, counted here directly.
        let band = nis_band(1);
        let mut ups = Vec::new();
        for i in 0..12_000 {
            let t = i as f64;
            let lost = (3000..3010).contains(&i) || (9000..9500).contains(&i);
            let nis = if lost { f64::NAN } else { [0.01, 0.5, 2.0, 9.0][i % 4] + (i % 7) as f64 * 0.01 };
            let status = if lost { "no-bottom-lock" } else if i % 4 == 3 { "rejected" } else { "updated" };
            ups.push(Update { t, aid: "dvl", status: status.into(), nis, innovation: [f64::NAN; 2] });
            if i % 10 == 0 {
                ups.push(Update { t, aid: "depth", status: "updated".into(), nis: 0.3, innovation: [f64::NAN; 2] });
            }
        }
        let finite: Vec<f64> = ups.iter().filter(|u| u.aid == "dvl").map(|u| u.nis).filter(|x| x.is_finite()).collect();
        let tally = UpdateTally::of(&ups);
        assert_eq!(tally.epochs, ups.len());
        assert_eq!(tally.nis_n, finite.len());
        assert_eq!(tally.nis_inside, finite.iter().filter(|&&x| x >= band.0 && x <= band.1).count());
        assert!((tally.nis_sum - finite.iter().sum::<f64>()).abs() < 1e-9);
        assert_eq!(tally.no_lock, vec![(2999.0, 3009.0), (8999.0, 9499.0)]);
        let count = |aid: &str, st: &str| ups.iter().filter(|u| u.aid == aid && u.status == st).count();
        for (aid, st, n) in &tally.outcomes {
            assert_eq!(*n, count(aid, st), "{aid} {st}");
        }
        assert_eq!(tally.outcomes.iter().map(|o| o.2).sum::<usize>(), ups.len());
        // The page with its epochs thinned and the tally states the numbers of the whole run.
        let mut p = page(vec![row(0.0, 0.0, 0.0, 1.0, 1.0), row(1.0, 100.0, 30.0, 1.0, 2.0)], json!({}));
        p.updates = Thinned::of(ups.iter().cloned(), MAX_DRAWN_POINTS, |_| false);
        assert!(p.updates.len() <= MAX_DRAWN_POINTS + 2);
        let p = p.with_tally(tally.clone());
        let html = p.render().unwrap();
        assert!(html.contains(&format!("{} aiding epochs", ups.len())), "the header's count");
        assert!(html.contains(&format!("<tr><th>DVL epochs with a NIS</th><td>{}</td></tr>", finite.len())));
        let st = NisStats::of_sums(finite.len(), finite.iter().sum(), tally.nis_inside);
        assert!(html.contains(&format!("{:.1} % (95 % if consistent)", 100.0 * st.inside)));
        assert!(html.contains(&format!("<tr><td>dvl</td><td>no-bottom-lock</td><td class=\"n\">{}</td></tr>", count("dvl", "no-bottom-lock"))));
        assert!(html.contains(&format!("<tr><td>depth</td><td>updated</td><td class=\"n\">{}</td></tr>", count("depth", "updated"))));
        // What the drawn epochs alone would say differs (the check can fail).
        assert_ne!(UpdateTally::of(&p.updates).epochs, ups.len());
    }

    #[test]
    fn nice_steps_are_round_and_inside() {
        let s = nice_steps(30.00123, 30.01987);
        assert!((3..=8).contains(&s.len()), "{s:?}");
        assert!(s.iter().all(|&v| (30.00123..=30.01987).contains(&v)));
        let d = s[1] - s[0];
        let m = d / 10f64.powf(d.log10().floor());
        assert!([1.0, 2.0, 5.0].iter().any(|x| (m - x).abs() < 1e-6), "step {d}");
    }

    #[test]
    fn map_has_equal_scales_and_grid_lines_where_the_frame_puts_them() {
        // A long thin track (2 km East, 50 m North) must not be stretched to fill the plot.
        let tr: Vec<TrackRow> = (0..=100).map(|i| row(i as f64, 20.0 * i as f64, 0.5 * i as f64, 1.0 + 0.05 * i as f64, 2.0)).collect();
        let p = page(tr, json!({}));
        let (svg, v) = map_svg(&p).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("viewBox"));
        assert!((v.m_per_px.0 / v.m_per_px.1 - 1.0).abs() < 0.01, "m/px east {} north {}", v.m_per_px.0, v.m_per_px.1);
        assert!(v.x.0 <= 0.0 && v.x.1 >= 2000.0 && v.y.0 <= 0.0 && v.y.1 >= 50.0);
        // Oracle for the lat/lon grid: the frame's inverse mapping, and 1° of latitude on
        // WGS-84 at 30° is 110 852 m (meridian arc), 1° of longitude 96 486 m.
        assert!((v.m_per_deg.0 - 110_852.0).abs() < 5.0 && (v.m_per_deg.1 - 96_486.0).abs() < 5.0, "{:?}", v.m_per_deg);
        assert!(!v.grid.1.is_empty(), "longitude lines over 2 km");
        for lon in &v.grid.1 {
            let e = (lon - 120.0) * v.m_per_deg.1;
            assert!(e >= v.x.0 && e <= v.x.1);
        }
        assert!(v.ellipse_note.contains("95 %") && v.ellipse_note.contains("correlation"));
    }

    #[test]
    fn accounting_adds_up_or_says_what_is_missing() {
        let s = json!({"logs": {"imu": {"records_read": 10, "records_used": 8, "rejected": {"duplicate time": 2}},
                                "dvl": {"records_read": 5, "records_used": 3, "rejected": {"non-finite": 1}}}});
        let a = accounting_of_summary(&s);
        assert_eq!(a.len(), 2);
        let dvl = a.iter().find(|x| x.name == "dvl").unwrap();
        assert_eq!((dvl.unaccounted(), a.iter().find(|x| x.name == "imu").unwrap().unaccounted()), (1, 0));
        let h = accounting_html(&a, &[], &UpdateTally::default());
        assert!(h.contains("1 records unaccounted") && h.contains("read = used + not used ✓"));
        // Without a `logs` table, the common keys.
        let a = accounting_of_summary(&json!({"records_read": 3, "records_used": 3, "rejected": {}}));
        assert_eq!((a.len(), a[0].unaccounted()), (1, 0));
    }

    #[test]
    fn no_lock_intervals_join_consecutive_epochs() {
        let st = ["updated", "no-bottom-lock", "no-bottom-lock", "updated", "no-bottom-lock"];
        let ups: Vec<Update> = st.iter().enumerate().map(|(i, s)| Update { t: i as f64, aid: "dvl", status: s.to_string(), nis: 1.0, innovation: [0.0; 2] }).collect();
        assert_eq!(no_lock_intervals(&ups), vec![(0.0, 2.0), (3.0, 4.0)]);
    }
}
