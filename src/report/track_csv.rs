//! Writing `track.csv` in the common schema ([`crate::nav::track`]): the header of
//! [`track_header`] with the mode's extras, then one [`TrackRow`] per line, flushed row by row
//! when asked (a live run's file is readable while it runs).

use crate::nav::track::{track_header, TrackRow};
use crate::error::{Error, Result};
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

    /// Flush the file.
    pub fn finish(mut self) -> Result<()> {
        self.w.flush().map_err(|e| Error::write(&self.path, e))
    }
}
