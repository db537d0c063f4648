//! Writing `track.csv` in the common schema ([`crate::nav::track`]): the header of
//! [`track_header`] with the mode's extras, then one [`TrackRow`] per line, flushed row by row
//! when asked (a live run's file is readable while it runs).

use crate::nav::track::{track_header, TrackRow};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

pub struct TrackWriter {
    w: csv::Writer<std::fs::File>,
    path: PathBuf,
    columns: usize,
    flush_each: bool,
}

impl TrackWriter {
    /// Create `path` and write the header: the common columns, then `extras`.
    pub fn create(path: &Path, extras: &[&str], flush_each: bool) -> Result<TrackWriter> {
        let mut w = csv::Writer::from_path(path).with_context(|| format!("cannot write {}", path.display()))?;
        let header = track_header(extras);
        w.write_record(&header).with_context(|| format!("cannot write {}", path.display()))?;
        Ok(TrackWriter { w, path: path.to_path_buf(), columns: header.len(), flush_each })
    }

    pub fn write(&mut self, r: &TrackRow) -> Result<()> {
        let f = r.fields();
        debug_assert_eq!(f.len(), self.columns, "a row of {} fields under {} columns", f.len(), self.columns);
        self.w.write_record(&f).with_context(|| format!("cannot write {}", self.path.display()))?;
        if self.flush_each {
            self.w.flush().with_context(|| format!("cannot write {}", self.path.display()))?;
        }
        Ok(())
    }

    pub fn finish(mut self) -> Result<()> {
        self.w.flush().with_context(|| format!("cannot write {}", self.path.display()))
    }
}
