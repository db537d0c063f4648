//! `read_pd0(path)`: a Teledyne RDI PD0 file through the library's decoder
//! ([`auvnav::formats::pd0::decode`]) as column arrays, one row per checksum-valid ensemble,
//! plus the decoder's accounting (bytes, ensembles, rejections by reason with their byte
//! offsets, data types met, a truncated tail).
//!
//! The file is read by the library's `read_pd0_file` (`auvnav pd0`'s reader). Values are those
//! of the decoder, in SI or the unit the column name says; a bottom-track
//! velocity RDI marks invalid (−32768) is NaN. The GPS fixes (GGA) and velocities (VTG) a
//! WinRiver II file carries have their own rows, with the index of the ensemble they came in.
//! `auvnav.read_pd0` (Python) adds the `xarray.Dataset` with dolfyn's names.

use crate::errors::{to_py, value_error};
use crate::tables::{Col, Columns};
use auvnav::formats::pd0::{Ensemble, Pd0};
use auvnav::report::api::{read_pd0_file, read_pd0_file_with};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

fn ensemble_columns(p: &Pd0) -> Columns {
    let es = &p.ensembles;
    let f = |g: &dyn Fn(&Ensemble) -> f64| Col::F64(es.iter().map(g).collect());
    let i = |g: &dyn Fn(&Ensemble) -> i64| Col::I64(es.iter().map(g).collect());
    let mut c = Columns::default();
    c.push("ensemble", i(&|e| e.variable.ensemble_number as i64));
    c.push("time", f(&|e| e.variable.time.epoch_seconds()));
    c.push("byte_offset", i(&|e| e.offset as i64));
    c.push("frame", Col::Text(es.iter().map(|e| e.fixed.frame.name().to_string()).collect()));
    c.push("heading_deg", f(&|e| e.variable.heading_deg));
    c.push("pitch_deg", f(&|e| e.variable.pitch_deg));
    c.push("roll_deg", f(&|e| e.variable.roll_deg));
    c.push("depth_m", f(&|e| e.variable.depth_m));
    c.push("temperature_c", f(&|e| e.variable.temperature_c));
    c.push("salinity_ppt", f(&|e| e.variable.salinity_ppt));
    c.push("sound_speed_mps", f(&|e| e.variable.speed_of_sound_mps));
    c.push("pressure_pa", f(&|e| e.variable.pressure_pa.unwrap_or(f64::NAN)));
    c.push("bit_result", i(&|e| e.variable.bit_result as i64));
    c.push("has_bottom_track", i(&|e| e.bottom_track.is_some() as i64));
    for k in 0..4 {
        let b = k + 1;
        c.push(&format!("bt_v{b}_mps"), f(&|e| e.bottom_track.as_ref().and_then(|bt| bt.velocity_mps(k)).unwrap_or(f64::NAN)));
    }
    for k in 0..4 {
        let b = k + 1;
        c.push(&format!("bt_r{b}_m"), f(&|e| e.bottom_track.as_ref().map_or(f64::NAN, |bt| bt.range_m[k])));
    }
    for (name, get) in [
        ("bt_corr", (|bt: &auvnav::formats::pd0::BottomTrack, k: usize| bt.correlation[k]) as fn(&_, usize) -> u8),
        ("bt_amp", |bt, k| bt.amplitude[k]),
        ("bt_pg", |bt, k| bt.percent_good[k]),
    ] {
        for k in 0..4 {
            c.push(&format!("{name}{}", k + 1), i(&|e| e.bottom_track.as_ref().map_or(-1, |bt| get(bt, k) as i64)));
        }
    }
    c.push("gps_fixes", i(&|e| e.gga.len() as i64));
    c
}

fn gps_columns(p: &Pd0) -> (Columns, Columns) {
    let gga: Vec<(usize, &auvnav::formats::pd0::GpsFix)> =
        p.ensembles.iter().enumerate().flat_map(|(k, e)| e.gga.iter().map(move |g| (k, g))).collect();
    let mut g = Columns::default();
    g.push("ensemble_index", Col::I64(gga.iter().map(|(k, _)| *k as i64).collect()));
    g.push("utc_seconds_of_day", Col::F64(gga.iter().map(|(_, f)| f.utc_seconds_of_day).collect()));
    g.push("lat_deg", Col::F64(gga.iter().map(|(_, f)| f.lat_deg).collect()));
    g.push("lon_deg", Col::F64(gga.iter().map(|(_, f)| f.lon_deg).collect()));
    g.push("quality", Col::I64(gga.iter().map(|(_, f)| f.quality as i64).collect()));
    g.push("n_satellites", Col::I64(gga.iter().map(|(_, f)| f.n_satellites as i64).collect()));
    g.push("hdop", Col::F64(gga.iter().map(|(_, f)| f.hdop).collect()));
    g.push("altitude_m", Col::F64(gga.iter().map(|(_, f)| f.altitude_m).collect()));
    g.push("delta_s", Col::F64(gga.iter().map(|(_, f)| f.delta_s).collect()));
    let vtg: Vec<(usize, &auvnav::formats::pd0::GpsVelocity)> =
        p.ensembles.iter().enumerate().flat_map(|(k, e)| e.vtg.iter().map(move |g| (k, g))).collect();
    let mut v = Columns::default();
    v.push("ensemble_index", Col::I64(vtg.iter().map(|(k, _)| *k as i64).collect()));
    v.push("course_true_deg", Col::F64(vtg.iter().map(|(_, f)| f.course_true_deg).collect()));
    v.push("speed_mps", Col::F64(vtg.iter().map(|(_, f)| f.speed_mps).collect()));
    v.push("delta_s", Col::F64(vtg.iter().map(|(_, f)| f.delta_s).collect()));
    (g, v)
}

/// The first ensemble's fixed leader (the instrument's configuration).
fn config_dict<'py>(py: Python<'py>, p: &Pd0) -> PyResult<Option<Bound<'py, PyDict>>> {
    let Some(e) = p.ensembles.first() else { return Ok(None) };
    let f = &e.fixed;
    let d = PyDict::new(py);
    d.set_item("firmware", format!("{}.{:02}", f.firmware_version, f.firmware_revision))?;
    d.set_item("system_config", f.system_config)?;
    d.set_item("frequency_khz", f.frequency_khz)?;
    d.set_item("beam_pattern", if f.convex { "convex" } else { "concave" })?;
    d.set_item("orientation", if f.up_facing { "up" } else { "down" })?;
    d.set_item("beam_angle_deg", f.beam_angle_deg)?;
    d.set_item("n_beams", f.n_beams)?;
    d.set_item("n_cells", f.n_cells)?;
    d.set_item("pings_per_ensemble", f.pings_per_ensemble)?;
    d.set_item("cell_size_m", f.cell_size_m)?;
    d.set_item("blank_m", f.blank_m)?;
    d.set_item("bin1_distance_m", f.bin1_distance_m)?;
    d.set_item("frame", f.frame.name())?;
    d.set_item("tilts_used", f.tilts_used)?;
    d.set_item("three_beam_allowed", f.three_beam_allowed)?;
    d.set_item("bin_mapping", f.bin_mapping)?;
    d.set_item("heading_alignment_deg", f.heading_alignment_deg)?;
    d.set_item("heading_bias_deg", f.heading_bias_deg)?;
    d.set_item("serial_number", f.serial_number)?;
    // Ensembles whose fixed leader differs from the first one's (a reconfigured instrument).
    d.set_item("ensembles_with_other_config", p.ensembles.iter().filter(|x| x.fixed != *f).count())?;
    Ok(Some(d))
}

/// Decode a PD0 file: `(ensembles, gga, vtg, config, accounting)`, the first three as column
/// dicts. An unreadable file is an `OSError`; a file without a single checksum-valid ensemble
/// is a `ValueError` saying why (the messages of `auvnav pd0`). `scan_limit` is `auvnav pd0
/// --scan-limit` (a data size with its unit, or `"none"`; default 16 MiB).
#[pyfunction]
#[pyo3(signature = (path, scan_limit = None))]
pub fn read_pd0<'py>(py: Python<'py>, path: PathBuf, scan_limit: Option<String>) -> PyResult<Bound<'py, PyAny>> {
    let p = py
        .allow_threads(|| match &scan_limit {
            Some(l) => read_pd0_file_with(&path, l),
            None => read_pd0_file(&path),
        })
        .map_err(to_py)?;
    let accounting = pythonize::pythonize(py, &p.stats).map_err(|e| value_error(e.to_string()))?;
    let (gga, vtg) = gps_columns(&p);
    let out = (
        ensemble_columns(&p).into_py(py)?,
        gga.into_py(py)?,
        vtg.into_py(py)?,
        config_dict(py, &p)?,
        accounting,
    );
    Ok(out.into_pyobject(py)?.into_any())
}
