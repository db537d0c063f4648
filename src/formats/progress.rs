//! Progress of the inputs being read, in bytes, for a command's progress bar.
//!
//! The readers that open an input file (the text logs, `crate::formats::bounded`; PD0,
//! `crate::formats::pd0::read_path`; a Water Linked recording) wrap it in [`Counting`]:
//! a `Read` that tells the current [`Progress`] sink, set by the command with [`report_to`],
//! the input's length when it is a regular file (`None` for a FIFO, a device, a socket: the
//! bar is then a spinner with the bytes read) and every count of bytes read. Without a sink
//! (the library called by a program, the tests) the wrapper only counts nothing and costs one
//! branch a read. The numbers read are the same with or without it.

use std::io::Read;
use std::sync::{Arc, Mutex};

/// What the readers tell about their inputs.
pub trait Progress: Send + Sync {
    /// An input was opened: its length in bytes when it is a regular file, else `None`.
    fn opened(&self, len: Option<u64>);
    /// `n` more bytes were read from an input.
    fn read(&self, n: u64);
}

static SINK: Mutex<Option<Arc<dyn Progress>>> = Mutex::new(None);

/// While the returned guard lives, every input a reader opens reports to `sink`; dropping the
/// guard removes it (one sink at a time: a second `report_to` replaces the first).
pub fn report_to(sink: Arc<dyn Progress>) -> SinkGuard {
    *SINK.lock().unwrap_or_else(|e| e.into_inner()) = Some(sink);
    SinkGuard(())
}

/// Removes the sink of [`report_to`] when dropped.
#[must_use = "the sink is removed when the guard is dropped"]
pub struct SinkGuard(());

impl Drop for SinkGuard {
    fn drop(&mut self) {
        *SINK.lock().unwrap_or_else(|e| e.into_inner()) = None;
    }
}

/// A reader that reports its bytes to a [`Progress`] sink.
pub struct Counting<R> {
    inner: R,
    sink: Option<Arc<dyn Progress>>,
}

impl<R: Read> Counting<R> {
    /// `inner`, of length `len` (`None`: unknown), reporting to `sink` (told `opened` now).
    pub fn new(inner: R, len: Option<u64>, sink: Option<Arc<dyn Progress>>) -> Counting<R> {
        if let Some(s) = &sink {
            s.opened(len);
        }
        Counting { inner, sink }
    }
}

/// `file` reporting to the current sink of [`report_to`] (if any), with its length when it is
/// a regular file.
pub fn counting(file: std::fs::File) -> Counting<std::fs::File> {
    let sink = SINK.lock().unwrap_or_else(|e| e.into_inner()).clone();
    let len = if sink.is_some() { file.metadata().ok().filter(|m| m.is_file()).map(|m| m.len()) } else { None };
    Counting::new(file, len, sink)
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        if let Some(s) = &self.sink {
            s.read(n as u64);
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicU64, Ordering};

    #[derive(Default)]
    struct Sum {
        opened: Mutex<Vec<Option<u64>>>,
        bytes: AtomicU64,
    }

    impl Progress for Sum {
        fn opened(&self, len: Option<u64>) {
            self.opened.lock().unwrap().push(len);
        }
        fn read(&self, n: u64) {
            self.bytes.fetch_add(n, Ordering::Relaxed);
        }
    }

    #[test]
    fn the_bytes_reported_are_the_files_length_and_the_data_unchanged() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("x.bin");
        let data: Vec<u8> = (0..100_003u32).map(|i| (i * 7 % 251) as u8).collect();
        std::fs::write(&p, &data).unwrap();
        let sum = Arc::new(Sum::default());
        let f = std::fs::File::open(&p).unwrap();
        let len = f.metadata().unwrap().len();
        let mut r = std::io::BufReader::with_capacity(4096, Counting::new(f, Some(len), Some(sum.clone() as Arc<dyn Progress>)));
        let mut back = Vec::new();
        r.read_to_end(&mut back).unwrap();
        assert_eq!(back, data);
        assert_eq!(*sum.opened.lock().unwrap(), vec![Some(data.len() as u64)]);
        assert_eq!(sum.bytes.load(Ordering::Relaxed), data.len() as u64);
        // Through the command's sink: a device has no length (a spinner, not a bar). Other
        // tests may open files meanwhile, so only this open's report is looked for.
        let sum = Arc::new(Sum::default());
        {
            let _g = report_to(sum.clone());
            let mut r = counting(std::fs::File::open("/dev/null").unwrap());
            assert_eq!(r.read(&mut [0u8; 8]).unwrap(), 0);
        }
        assert!(sum.opened.lock().unwrap().contains(&None));
        // No sink: the data pass through.
        let mut back = Vec::new();
        Counting::new(std::fs::File::open(&p).unwrap(), None, None).read_to_end(&mut back).unwrap();
        assert_eq!(back, data);
    }
}
