//! `auvnav pd0 FILE`: the decoded ensembles as CSV on stdout, the file's accounting on stderr.

use crate::formats::pd0::Pd0;
use crate::report::api::read_pd0_file;
use crate::report::pd0::{describe, ensemble_row, COLUMNS};
use anyhow::Result;
use clap::Args;
use std::io::Write;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub(crate) struct Pd0Args {
    /// A Teledyne RDI PD0 file (DVL/ADCP binary ensembles, e.g. *.PD0, *.000, *.ENR).
    pub file: PathBuf,
}

pub(crate) fn run(a: &Pd0Args) -> Result<()> {
    let bar = crate::commands::options::bytes_bar(format!("pd0 {}", a.file.display()));
    let p = read_pd0_file(&a.file);
    bar.finish();
    let p = p?;
    match write_rows(&p) {
        Ok(()) => {}
        // A reader that stops early (`| head`) is not an error; the rows it took are right.
        Err(e) if is_broken_pipe(&e) => return Ok(()),
        Err(e) => return Err(e.into()),
    }
    // stderr may be closed too: the summary is best effort, never a panic.
    let _ = write!(std::io::stderr(), "{}", describe(&a.file, &p.stats));
    Ok(())
}

fn is_broken_pipe(e: &csv::Error) -> bool {
    matches!(e.kind(), csv::ErrorKind::Io(io) if io.kind() == std::io::ErrorKind::BrokenPipe)
}

fn write_rows(p: &Pd0) -> Result<(), csv::Error> {
    let stdout = std::io::stdout();
    let mut w = csv::Writer::from_writer(stdout.lock());
    w.write_record(COLUMNS)?;
    for e in &p.ensembles {
        w.write_record(ensemble_row(e))?;
    }
    w.flush()?;
    Ok(())
}
