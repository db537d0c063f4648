//! `auvnav pd0 FILE`: the decoded ensembles as CSV on stdout, the file's accounting on stderr.

use crate::report::pd0::{describe, write_table, TableError};
use anyhow::Result;
use clap::Args;
use std::io::Write;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub(crate) struct Pd0Args {
    /// A Teledyne RDI PD0 file (DVL/ADCP binary ensembles, e.g. *.PD0, *.000, *.ENR).
    pub file: PathBuf,
    /// Give up on the file as not (or no longer) PD0 after this many bytes without a
    /// checksum-valid ensemble, at the start or after the last valid one: a data size with
    /// its unit (64 KiB … 1 TiB), or `none` to read to the end whatever it holds.
    #[arg(long, default_value = crate::formats::bounded::DEFAULT_SCAN_LIMIT_TEXT, allow_hyphen_values = true)]
    pub scan_limit: String,
}

pub(crate) fn run(a: &Pd0Args) -> Result<()> {
    let scan_limit = crate::formats::bounded::parse_scan_limit(&a.scan_limit, "scan-limit")?;
    // Rows are written as the ensembles are decoded (bounded memory whatever the file's size).
    let bar = crate::commands::options::bytes_bar(format!("pd0 {}", a.file.display()));
    let stdout = std::io::stdout();
    let table = write_table(&a.file, stdout.lock(), scan_limit);
    bar.finish();
    let stats = match table {
        Ok(s) => s,
        // A reader that stops early (`| head`) is not an error; the rows it took are right.
        Err(TableError::Write(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => return Ok(()),
        Err(TableError::Write(e)) => return Err(e.into()),
        Err(TableError::Read(e)) => return Err(e.into()),
    };
    // stderr may be closed too: the summary is best effort, never a panic.
    let _ = write!(std::io::stderr(), "{}", describe(&a.file, &stats));
    Ok(())
}
