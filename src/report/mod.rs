//! Writing results: output folders, JSON summaries, CSV tables; one module per job of the
//! command (`paper`, `simulate`, `compare`, `identify`, `process`) assembling its outcome, and
//! [`api`], the entry points a binding or a vehicle's software calls.

pub mod api;
pub mod bench;
pub(crate) mod compare;
pub(crate) mod identify;
pub(crate) mod paper;
pub(crate) mod pd0;
#[cfg(feature = "cli")]
pub mod html;
pub mod limits;
pub mod out_dir;
#[cfg(feature = "cli")]
pub mod plot;
pub(crate) mod process;
pub(crate) mod simulate;
pub mod shard;
pub mod summary;
pub mod track_csv;
pub mod verdict;

use crate::error::{Error, Result};
use std::path::Path;

pub use out_dir::{check_output_target, fresh_output_dir, fresh_output_dir_for, holds_outputs, output_dir, RUN_OUTPUTS};

/// `x` with `d` decimals for a message: `n/a` when it is not finite (NaN never reaches a
/// reader), an exponent beyond 10¹⁵ (never hundreds of digits), no sign on a zero (`0.0`,
/// not `-0.0`).
pub fn fixed(x: f64, d: usize) -> String {
    if !x.is_finite() {
        "n/a".to_string()
    } else if x.abs() >= 1e15 {
        format!("{x:.d$e}")
    } else {
        no_negative_zero(format!("{x:.d$}"))
    }
}

/// A printed number without the sign of a zero: `-0.000` (a tiny negative rounded, or −0.0)
/// is `0.000`, `-0e0` is `0e0`; any other text is returned as it is.
pub fn no_negative_zero(text: String) -> String {
    match text.strip_prefix('-') {
        Some(rest) if is_zero(rest) => rest.to_string(),
        _ => text,
    }
}

fn is_zero(s: &str) -> bool {
    let mantissa = s.split(['e', 'E']).next().unwrap_or(s);
    !mantissa.is_empty() && mantissa.chars().all(|c| c == '0' || c == '.') && mantissa.contains('0')
}

/// `value` with every −0.0 made 0.0 (serde_json prints −0.0 as `-0.0`).
pub fn without_negative_zeros(value: &serde_json::Value) -> serde_json::Value {
    use serde_json::Value;
    match value {
        Value::Number(n) if n.as_f64() == Some(0.0) && n.is_f64() => serde_json::json!(0.0),
        Value::Array(a) => Value::Array(a.iter().map(without_negative_zeros).collect()),
        Value::Object(o) => Value::Object(o.iter().map(|(k, v)| (k.clone(), without_negative_zeros(v))).collect()),
        v => v.clone(),
    }
}

/// Write `value` as pretty JSON (a −0.0 written as 0.0).
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<()> {
    let text = serde_json::to_string_pretty(&without_negative_zeros(value)).map_err(|e| Error::write(path, e))?;
    std::fs::write(path, text + "\n").map_err(|e| Error::io("write", path, e))
}

/// Write a CSV table with a header row.
pub fn write_csv(path: &Path, header: &[&str], rows: impl IntoIterator<Item = Vec<String>>) -> Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(|e| Error::write(path, e))?;
    w.write_record(header).map_err(|e| Error::write(path, e))?;
    for r in rows {
        w.write_record(&r).map_err(|e| Error::write(path, e))?;
    }
    w.flush().map_err(|e| Error::io("write", path, e))
}

/// A float for JSON: non-finite values become null rather than invalid JSON.
pub fn num(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else {
        serde_json::Value::Null
    }
}
