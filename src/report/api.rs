//! The library's entry points for embedding: one function per job of the `auvnav` command,
//! each taking an option struct and returning an [`Outcome`] (the `summary.json` value, the
//! CSV tables as columns, and the other text files: `track.geojson`, `compare.md`). A binding (Python, a vehicle's software) calls these; the
//! command calls them too, then writes the outcome with [`Outcome::write`], draws its figures
//! and prints its text, so the two cannot drift apart.
//!
//! | function | command |
//! |---|---|
//! | [`paper`] | `auvnav paper` |
//! | [`simulate`], [`simulate_scenario`] | `auvnav simulate SCENARIO.toml` |
//! | [`compare`] | `auvnav compare` |
//! | [`identify`] | `auvnav identify` |
//! | [`process_logs`] | `auvnav process logs CONFIG.toml` |
//! | [`process_pd0`] | `auvnav process pd0 FILE` |
//! | [`process_waterlinked_file`] | `auvnav process waterlinked --file FILE` |
//!
//! Every option struct has `Default` = the command's defaults and deserialises (serde) with
//! unknown keys refused, so a dictionary or a TOML table can be turned into one: a key the job
//! does not take is an error naming it. Quantities are unit strings where the command takes
//! unit strings (`"0.03 m/s"`, `"30 s"`, parsed by [`crate::math::units`]); enumerations are
//! their command-line names (`"sage-husa"`, `"van-loan"`, `"two-sided"`). Nested tables:
//! `tuning` (the adaptive filters', [`TuningOptions`]), `monitor` (the consistency monitor's,
//! [`MonitorOptions`]), `dr` (the dead reckoner's, [`DrOptions`]).
//!
//! Figures (SVG) are not part of an outcome: the command draws them (feature `cli`), and a
//! binding draws its own from the tables. A live Water Linked run (`--tcp`) streams its track
//! and stays in the command, which calls the same assembly as [`process_waterlinked_file`].
//!
//! A [`Table`] holds full-precision values; [`Outcome::write`] prints each column with the
//! number format the command has always used (fixed decimals, exponent, or as is), so the files
//! it writes are byte for byte those of the command. A blank cell of a numeric column (a
//! checkpoint a short run does not reach, a σ a mode does not estimate) is NaN in the column.

use crate::error::{Error, Result};
use serde::Deserialize;
use std::path::{Path, PathBuf};

pub use crate::analysis::cases::{Case, NoiseCase, Precision};
pub use crate::nav::dr_options::DrOptions;
pub use crate::report::compare::CompareCase;
pub use crate::report::process::{read_pd0_file, read_pd0_file_with, LOGS_EXTRAS};

/// What a job produced: its `summary.json`, its tables, and its other text files.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The summary, as written to `summary.json`.
    pub summary: serde_json::Value,
    /// The tables, each written as `NAME.csv`.
    pub tables: Vec<Table>,
    /// Other text files, (file name, contents): `track.geojson`, `compare.md`.
    pub files: Vec<(String, String)>,
}

/// One column of a [`Table`].
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    /// Numbers (NaN where the cell is blank).
    F64(Vec<f64>),
    /// Text (a status, a filter name, an ISO time, `true`/`false`).
    Text(Vec<String>),
}

impl Column {
    /// Rows in the column.
    pub fn len(&self) -> usize {
        match self {
            Column::F64(v) => v.len(),
            Column::Text(v) => v.len(),
        }
    }

    /// Whether the column has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// How a numeric column is printed in its CSV file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Style {
    /// Rust's `{}`: the shortest text that reads back to the same number (whole numbers
    /// without a decimal point).
    Plain,
    /// `{:.N}`.
    Fixed(usize),
    /// `{:e}`.
    Exp,
    /// `{:.Ne}`.
    ExpFixed(usize),
    /// A whole number as `{:.0}`, anything else `{:.N}` (a track's extras).
    WholeOrFixed(usize),
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Format {
    style: Style,
    /// Print a non-finite value as an empty cell (else as `NaN`, `inf`).
    blank_non_finite: bool,
}

/// A CSV table: named columns of equal length.
#[derive(Debug, Clone)]
pub struct Table {
    /// The file stem, e.g. `position_error` (written as `position_error.csv`).
    pub name: String,
    /// (header, values), in file order.
    pub columns: Vec<(String, Column)>,
    /// The print format of each column (None for text).
    formats: Vec<Option<Format>>,
}

impl Table {
    /// An empty table named `name`.
    pub(crate) fn new(name: impl Into<String>) -> Table {
        Table { name: name.into(), columns: Vec::new(), formats: Vec::new() }
    }

    /// Add a numeric column printed in `style` (NaN printed as `NaN`).
    pub(crate) fn num(mut self, header: &str, style: Style, values: Vec<f64>) -> Table {
        self.columns.push((header.to_string(), Column::F64(values)));
        self.formats.push(Some(Format { style, blank_non_finite: false }));
        self
    }

    /// Add a numeric column printed in `style`, a non-finite value as an empty cell.
    pub(crate) fn num_or_blank(mut self, header: &str, style: Style, values: Vec<f64>) -> Table {
        self.columns.push((header.to_string(), Column::F64(values)));
        self.formats.push(Some(Format { style, blank_non_finite: true }));
        self
    }

    /// Add a text column.
    pub(crate) fn text(mut self, header: &str, values: Vec<String>) -> Table {
        self.columns.push((header.to_string(), Column::Text(values)));
        self.formats.push(None);
        self
    }

    /// Rows in the table (those of its first column).
    pub fn rows(&self) -> usize {
        self.columns.first().map(|c| c.1.len()).unwrap_or(0)
    }

    /// The column named `header`.
    pub fn column(&self, header: &str) -> Option<&Column> {
        self.columns.iter().find(|c| c.0 == header).map(|c| &c.1)
    }

    /// The numbers of the column named `header` (None if there is none or it is text).
    pub fn f64(&self, header: &str) -> Option<&[f64]> {
        match self.column(header) {
            Some(Column::F64(v)) => Some(v),
            _ => None,
        }
    }

    /// The cell of row `i`, column `j`, as the CSV file prints it.
    pub(crate) fn cell(&self, i: usize, j: usize) -> String {
        match (&self.columns[j].1, self.formats[j]) {
            (Column::Text(v), _) => v[i].clone(),
            (Column::F64(v), f) => {
                let f = f.unwrap_or(Format { style: Style::Plain, blank_non_finite: false });
                let x = v[i];
                if f.blank_non_finite && !x.is_finite() {
                    return String::new();
                }
                // Beyond 10¹⁵ a fixed-point number is digits no one reads (1e300 is 301 of
                // them): it is written with an exponent in every style.
                let huge = x.is_finite() && x.abs() >= 1e15;
                let text = match f.style {
                    Style::Plain if huge => format!("{x:e}"),
                    Style::Plain => format!("{x}"),
                    Style::Fixed(d) | Style::WholeOrFixed(d) if huge => format!("{x:.d$e}"),
                    Style::Fixed(d) => format!("{x:.d$}"),
                    Style::Exp => format!("{x:e}"),
                    Style::ExpFixed(d) => format!("{x:.d$e}"),
                    Style::WholeOrFixed(d) => {
                        if x.is_finite() && x.fract() == 0.0 {
                            format!("{x:.0}")
                        } else {
                            format!("{x:.d$}")
                        }
                    }
                };
                crate::report::no_negative_zero(text)
            }
        }
    }

    /// The headers, in file order.
    pub fn headers(&self) -> Vec<&str> {
        self.columns.iter().map(|c| c.0.as_str()).collect()
    }

    /// Append the table's rows (no header) to `w`, the CSV file `path` (for messages), as
    /// [`Table::write_csv`] prints them: a long table written a slice at a time.
    pub(crate) fn append_rows<W: std::io::Write>(&self, w: &mut csv::Writer<W>, path: &Path) -> Result<()> {
        let n = self.rows();
        if let Some((h, _)) = self.columns.iter().find(|c| c.1.len() != n) {
            return Err(Error::invalid(&self.name, format!("table `{}`: column `{h}` has not {n} rows", self.name)));
        }
        for i in 0..n {
            w.write_record((0..self.columns.len()).map(|j| self.cell(i, j))).map_err(|e| Error::write(path, e))?;
        }
        Ok(())
    }

    /// Write the table as CSV (header row, then one line per row) to `path`.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let n = self.rows();
        if let Some((h, _)) = self.columns.iter().find(|c| c.1.len() != n) {
            return Err(Error::invalid(&self.name, format!("table `{}`: column `{h}` has not {n} rows", self.name)));
        }
        let cols = self.columns.len();
        crate::report::write_csv(path, &self.headers(), (0..n).map(|i| (0..cols).map(|j| self.cell(i, j)).collect()))
    }
}

impl Outcome {
    /// The table named `name`.
    pub fn table(&self, name: &str) -> Option<&Table> {
        self.tables.iter().find(|t| t.name == name)
    }

    /// The names of the files [`Outcome::write`] writes: `summary.json`, `NAME.csv` per table,
    /// the other files.
    pub fn file_names(&self) -> Vec<String> {
        let tables = self.tables.iter().map(|t| format!("{}.csv", t.name));
        std::iter::once("summary.json".to_string()).chain(tables).chain(self.files.iter().map(|f| f.0.clone())).collect()
    }

    /// Write `summary.json`, every table as `NAME.csv` and the other files into `dir` (created
    /// if missing), as the command writes them.
    pub fn write(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io("create output folder", dir, e))?;
        crate::report::write_json(&dir.join("summary.json"), &self.summary)?;
        for t in &self.tables {
            t.write_csv(&dir.join(format!("{}.csv", t.name)))?;
        }
        for (name, text) in &self.files {
            let p = dir.join(name);
            std::fs::write(&p, text).map_err(|e| Error::io("write", &p, e))?;
        }
        Ok(())
    }
}

pub use crate::analysis::cases::{MonitorOptions, TuningOptions};

/// Options of [`paper`] (`auvnav paper`).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PaperOptions {
    /// Scenario: the seed's, or the ill-conditioned variant (`"seed"`, `"ill-conditioned"`).
    pub case: Case,
    /// Parameter set: `printed`, `nominal`, or a TOML file with one set.
    pub params: String,
    /// Noise case (`"matched"`, `"mismatched"`).
    pub noise: NoiseCase,
    /// In the mis-modelled case, true σ of the gyro drifts, DVL offset and drift angle divided
    /// by the filter's.
    pub mismatch_factor: f64,
    /// Filter.
    #[serde(deserialize_with = "crate::analysis::cases::de::filter_kind")]
    pub filter: crate::filters::FilterKind,
    /// Arithmetic of the filter (`"f64"`, `"f32"`).
    pub precision: Precision,
    /// Discretisation of Φ and Q_k.
    #[serde(deserialize_with = "crate::analysis::cases::de::discretisation")]
    pub discretisation: crate::math::discretize::Discretisation,
    /// Monte Carlo runs.
    pub runs: usize,
    /// Random seed.
    pub seed: u64,
    /// χ² innovation gate probability (None: no gating).
    pub gate_probability: Option<f64>,
    /// With a gate: use the measurement after this many consecutive rejections.
    pub gate_max_rejections: Option<u32>,
    /// Position fixes `"INTERVAL,SIGMA"` (e.g. `"1800 s,5 m"`; docs/smoother.md). None: no fixes.
    pub fixes: Option<String>,
    /// Add the Rauch–Tung–Striebel smoother (`sigma_horizontal_smoothed_m`, …,
    /// `position_error_smoothed`).
    pub smooth: bool,
    /// The adaptive filters' tuning.
    pub tuning: TuningOptions,
    /// The consistency monitor.
    pub monitor: MonitorOptions,
}

impl Default for PaperOptions {
    fn default() -> Self {
        PaperOptions {
            case: Case::Seed,
            params: "printed".into(),
            noise: NoiseCase::Matched,
            mismatch_factor: 3.0,
            filter: crate::filters::FilterKind::Conventional,
            precision: Precision::F64,
            discretisation: crate::math::discretize::Discretisation::Seed,
            runs: 200,
            seed: 1,
            gate_probability: None,
            gate_max_rejections: None,
            fixes: None,
            smooth: false,
            tuning: TuningOptions::default(),
            monitor: MonitorOptions::default(),
        }
    }
}

/// The seed's simulation reproduced with statistics (`auvnav paper`): `summary.json`,
/// `position_error`, `diagnostics`.
pub fn paper(o: &PaperOptions) -> Result<Outcome> {
    Ok(crate::report::paper::run(o, &|_| {})?.outcome)
}

/// Options of [`simulate`] (`auvnav simulate`).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimulateOptions {
    /// Monte Carlo runs.
    pub runs: usize,
    /// Random seed; run r uses ChaCha8 streams 4r … 4r+3 of it.
    pub seed: u64,
    /// Filter (None: the scenario's `filter.kind`).
    pub filter: Option<String>,
    /// Where the Jacobians are evaluated, `estimate` | `fej` | `oc` (None: the scenario's).
    pub jacobians: Option<String>,
    /// Run the RTS smoother after every run (summary `smoothed`, table `statistics_smoothed`).
    pub smooth: bool,
    /// The consistency monitor.
    pub monitor: MonitorOptions,
}

impl Default for SimulateOptions {
    fn default() -> Self {
        SimulateOptions { runs: 20, seed: 1, filter: None, jacobians: None, smooth: false, monitor: MonitorOptions::default() }
    }
}

/// The full nonlinear simulation of a scenario file (`auvnav simulate SCENARIO.toml`):
/// `summary.json`, `nav` (run 0), `statistics` (over runs).
pub fn simulate(scenario: &Path, o: &SimulateOptions) -> Result<Outcome> {
    let sc = crate::sim::scenario::Scenario::from_file(scenario)?;
    simulate_scenario(sc, o)
}

/// [`simulate`] on a scenario given as TOML text (`name` names it in error messages).
pub fn simulate_toml(text: &str, name: &str, o: &SimulateOptions) -> Result<Outcome> {
    simulate_scenario(crate::sim::scenario::Scenario::from_str(text, name)?, o)
}

/// [`simulate`] on a parsed scenario.
pub fn simulate_scenario(sc: crate::sim::scenario::Scenario, o: &SimulateOptions) -> Result<Outcome> {
    Ok(crate::report::simulate::run(sc, o, &|_| {})?.outcome)
}

/// Options of [`compare`] (`auvnav compare`).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CompareOptions {
    /// Case (`"seed"`: matched and mismatched, `"matched"`, `"mismatched"`, `"huang2018"`).
    pub case: CompareCase,
    /// Parameter set of the seed cases: `printed`, `nominal`, or a TOML file.
    pub params: String,
    /// In the mis-modelled seed case, true σ divided by the filter's.
    pub mismatch_factor: f64,
    /// Discretisation of Φ and Q_k (seed cases).
    #[serde(deserialize_with = "crate::analysis::cases::de::discretisation")]
    pub discretisation: crate::math::discretize::Discretisation,
    /// Arithmetic of the filters.
    pub precision: Precision,
    /// Monte Carlo runs.
    pub runs: usize,
    /// Random seed.
    pub seed: u64,
    /// A scenario file of the full nonlinear simulation: replaces `case`.
    pub scenario: Option<PathBuf>,
    /// The adaptive filters' tuning.
    pub tuning: TuningOptions,
    /// The consistency monitor.
    pub monitor: MonitorOptions,
}

impl Default for CompareOptions {
    fn default() -> Self {
        CompareOptions {
            case: CompareCase::Seed,
            params: "printed".into(),
            mismatch_factor: 3.0,
            discretisation: crate::math::discretize::Discretisation::Seed,
            precision: Precision::F64,
            runs: 200,
            seed: 1,
            scenario: None,
            tuning: TuningOptions::default(),
            monitor: MonitorOptions::default(),
        }
    }
}

/// Every filter on the same case and random numbers (`auvnav compare`): `summary.json`, one
/// `compare-CASE` table per case, `compare.md`. The `us_per_step` column is wall time.
pub fn compare(o: &CompareOptions) -> Result<Outcome> {
    Ok(crate::report::compare::run(o, &mut |_| {})?.outcome)
}

/// Options of [`identify`] (`auvnav identify`).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IdentifyOptions {
    /// Parameter set: `printed`, `nominal`, or a TOML file with one set.
    pub params: String,
    /// Evaluation point (`"matched"`, `"mismatched"`).
    pub noise: NoiseCase,
    /// In the mis-modelled case, true σ divided by the filter's.
    pub mismatch_factor: f64,
    /// Discretisation of Φ and Q_k.
    #[serde(deserialize_with = "crate::analysis::cases::de::discretisation")]
    pub discretisation: crate::math::discretize::Discretisation,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        IdentifyOptions {
            params: "printed".into(),
            noise: NoiseCase::Matched,
            mismatch_factor: 3.0,
            discretisation: crate::math::discretize::Discretisation::Seed,
        }
    }
}

/// Noise identifiability of the seed's model (`auvnav identify`): `summary.json`, `identify`.
pub fn identify(o: &IdentifyOptions) -> Result<Outcome> {
    Ok(crate::report::identify::run(o)?.outcome)
}

/// IMU + DVL (+ depth) CSV logs through the engine (`auvnav process logs CONFIG.toml`):
/// `summary.json`, `track`, `track.geojson`.
pub fn process_logs(config: &Path) -> Result<Outcome> {
    Ok(crate::report::process::logs(config, false, false)?.outcome)
}

/// Options of [`process_pd0`] (`auvnav process pd0 FILE`).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Pd0ProcessOptions {
    /// The dead reckoner's options.
    pub dr: DrOptions,
    /// Speeds above this are out of range: the ping is rejected (a speed with its unit).
    pub max_speed: String,
    /// A time step longer than this is reported as a gap (a time with its unit).
    pub max_gap: String,
    /// Bytes read without a checksum-valid ensemble (at the start or after the last valid one)
    /// after which the file is refused as not (or no longer) PD0: a data size with its unit,
    /// 64 KiB … 1 TiB, or `none` (default `16 MiB`; [`crate::formats::bounded::parse_scan_limit`]).
    pub scan_limit: String,
}

impl Default for Pd0ProcessOptions {
    fn default() -> Self {
        Pd0ProcessOptions {
            dr: DrOptions::default(),
            max_speed: "10 m/s".into(),
            max_gap: "30 s".into(),
            scan_limit: crate::formats::bounded::DEFAULT_SCAN_LIMIT_TEXT.into(),
        }
    }
}

/// DVL dead reckoning from a PD0 file, compared with the file's GPS (`auvnav process pd0`):
/// `summary.json`, `track`, `gps_error`, `track.geojson`.
pub fn process_pd0(path: &Path, o: &Pd0ProcessOptions) -> Result<Outcome> {
    Ok(crate::report::process::pd0(path, o)?.outcome)
}

/// Options of [`process_waterlinked_file`] (`auvnav process waterlinked --file FILE`).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WaterlinkedOptions {
    /// The dead reckoner's options.
    pub dr: DrOptions,
    /// A velocity report uses the latest attitude only if it is at most this old (a time with
    /// its unit).
    pub max_attitude_age: String,
    /// An interval longer than this without a measured velocity (no report, no bottom lock,
    /// a lost connection) is a gap: dead reckoning stops across it (a time with its unit).
    pub max_gap: String,
    /// Bytes read without a decodable report (at the start or after the last one) after which
    /// the stream is given up as not a Water Linked DVL's: a data size with its unit,
    /// 64 KiB … 1 TiB, or `none` (default `16 MiB`; [`crate::formats::bounded::parse_scan_limit`]).
    pub scan_limit: String,
}

impl Default for WaterlinkedOptions {
    fn default() -> Self {
        WaterlinkedOptions {
            dr: DrOptions::default(),
            max_attitude_age: "2 s".into(),
            max_gap: "30 s".into(),
            scan_limit: crate::formats::bounded::DEFAULT_SCAN_LIMIT_TEXT.into(),
        }
    }
}

/// DVL dead reckoning from a recording of a Water Linked DVL's JSON stream (`auvnav process
/// waterlinked --file FILE`): `summary.json`, `track`, `track.geojson`.
pub fn process_waterlinked_file(path: &Path, o: &WaterlinkedOptions) -> Result<Outcome> {
    Ok(crate::report::process::waterlinked_file(path, o)?.outcome)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_refuse_unknown_keys_and_default_to_the_commands() {
        let o: PaperOptions = serde_json::from_value(serde_json::json!({"runs": 5, "filter": "sage-husa", "tuning": {"vb_tau": 2.0}})).unwrap();
        assert_eq!((o.runs, o.filter, o.params.as_str(), o.tuning.vb_tau), (5, crate::filters::FilterKind::SageHusa, "printed", 2.0));
        let e = serde_json::from_value::<PaperOptions>(serde_json::json!({"rnus": 5})).unwrap_err().to_string();
        assert!(e.contains("rnus"), "{e}");
        let e = serde_json::from_value::<PaperOptions>(serde_json::json!({"filter": "kalman"})).unwrap_err().to_string();
        assert!(e.contains("kalman"), "{e}");
        let e = serde_json::from_value::<Pd0ProcessOptions>(serde_json::json!({"dr": {"bt_nosie": "1 m/s"}})).unwrap_err().to_string();
        assert!(e.contains("bt_nosie"), "{e}");
    }

    #[test]
    fn cells_print_in_the_column_format() {
        let t = Table::new("t")
            .num("a", Style::Plain, vec![10.0, 0.5])
            .num("b", Style::Fixed(3), vec![f64::NAN, -0.0])
            .num_or_blank("c", Style::Fixed(3), vec![f64::NAN, 1.0])
            .num("d", Style::ExpFixed(2), vec![1234.5, 0.0])
            .num("e", Style::WholeOrFixed(2), vec![7.0, 7.25])
            .text("f", vec!["x".into(), "y".into()]);
        let rows: Vec<Vec<String>> = (0..2).map(|i| (0..6).map(|j| t.cell(i, j)).collect()).collect();
        // Oracle: the format! strings the command used before the tables existed.
        assert_eq!(rows[0], ["10", "NaN", "", "1.23e3", "7", "x"]);
        assert_eq!(rows[1], ["0.5", "0.000", "1.000", "0.00e0", "7.25", "y"]);
    }
}
