//! Bounded reading: what every reader of this layer uses so that no input — `/dev/zero`,
//! `/dev/urandom`, a FIFO or a TCP peer that never stops, a 500 MB line — makes it allocate
//! more than a fixed amount or read forever without finding a record.
//!
//! - [`read_line_bounded`]: a line of a text stream, never holding more than `max` bytes of
//!   it (the rest of an over-long line is read and dropped, and the line is flagged);
//! - [`read_text_file`]: a whole text file (a configuration) read line by line with a line
//!   limit and a size limit, refused at the first NUL byte (binary data) with the byte
//!   offset, before it is held in memory; invalid UTF-8 is left to the row checks.
//!
//! The CSV logs are not held: crate::formats::logs reads them one line at a time with the
//! same checks and messages ([`MAX_LINE`], [`MAX_TEXT_FILE`]).
//!
//! The PD0 decoder has its own window ([`crate::formats::pd0::Reader`]); the Water Linked
//! source uses [`read_line_bounded`] with its scan limit
//! ([`crate::formats::waterlinked::source::DEFAULT_SCAN_LIMIT`]).

use crate::error::{Error, Result};
use std::io::{BufRead, ErrorKind};
use std::path::Path;

/// Smallest scan limit accepted ([`parse_scan_limit`]): 64 KiB, one largest PD0 ensemble (the
/// PD0 reader checks its limit at every 64 KiB boundary of the stream).
pub const MIN_SCAN_LIMIT: u64 = 64 << 10;

/// Largest scan limit accepted ([`parse_scan_limit`]): 1 TiB (`none` reads without a limit).
pub const MAX_SCAN_LIMIT: u64 = 1 << 40;

/// The default scan limit of the binary and JSON readers, as an option writes it (16 MiB:
/// [`crate::formats::pd0::DEFAULT_SCAN_LIMIT`], [`crate::formats::waterlinked::source::DEFAULT_SCAN_LIMIT`]).
pub const DEFAULT_SCAN_LIMIT_TEXT: &str = "16 MiB";

/// Parse a scan limit (`--scan-limit`, the library options' `scan_limit`): how many bytes a
/// reader takes without finding one valid record — at the start, or after the last valid one —
/// before it gives up on the input as not (or no longer) of its format. A data size with its
/// unit (`"16 MiB"`, `"100 MB"`, `"1 GiB"`) from [`MIN_SCAN_LIMIT`] to [`MAX_SCAN_LIMIT`], or
/// `none` (read to the end whatever the input holds: a file known to hold long damaged
/// stretches; on an endless device it never ends). The error names `option`.
pub fn parse_scan_limit(text: &str, option: &str) -> Result<Option<u64>> {
    if text.trim().eq_ignore_ascii_case("none") {
        return Ok(None);
    }
    let v = crate::math::units::parse_option_quantity(text, crate::math::units::Dim::DataSize, option)?;
    if !(MIN_SCAN_LIMIT as f64..=MAX_SCAN_LIMIT as f64).contains(&v) {
        return Err(Error::invalid(option, format!("--{option}: \"{text}\" is outside 64 KiB … 1 TiB (or `none` for no limit)")));
    }
    Ok(Some(v.round() as u64))
}

/// Longest line of a text log accepted (1 MiB; a CSV row is < 1 kB).
pub const MAX_LINE: usize = 1 << 20;

/// Largest configuration or parameter file read (TOML), 16 MiB.
pub const MAX_CONFIG_FILE: u64 = 16 << 20;

/// Largest text log read (1 GiB): a FIFO or device that never ends is refused when it reaches
/// this, not read forever (a FIFO IMU log is also held in memory, crate::formats::log_source).
pub const MAX_TEXT_FILE: u64 = 1 << 30;

/// Append the bytes of `src` up to and including the next newline to `buf`, but never let
/// `buf` grow past `max` bytes: the rest of an over-long line is read and dropped, and
/// `*over` is set. Returns the bytes consumed (0 at the end of the stream) and whether a
/// newline ended the line. A read timeout after part of a line, or a buffer's worth of an
/// over-long line, returns what was read (`complete` false); call again to go on. Memory stays bounded by `max` whatever the
/// source sends.
pub fn read_line_bounded<R: BufRead + ?Sized>(src: &mut R, buf: &mut Vec<u8>, max: usize, over: &mut bool) -> std::io::Result<(usize, bool)> {
    let mut consumed = 0usize;
    loop {
        let avail = match src.fill_buf() {
            Ok(b) => b,
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) if consumed > 0 && matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => return Ok((consumed, false)),
            Err(e) => return Err(e),
        };
        if avail.is_empty() {
            return Ok((consumed, false));
        }
        let (take, done) = match avail.iter().position(|&c| c == b'\n') {
            Some(i) => (i + 1, true),
            None => (avail.len(), false),
        };
        let room = max.saturating_sub(buf.len());
        if take <= room {
            buf.extend_from_slice(&avail[..take]);
        } else {
            buf.extend_from_slice(&avail[..room]);
            *over = true;
        }
        src.consume(take);
        consumed += take;
        if done {
            return Ok((consumed, true));
        }
        if *over {
            // Return to the caller while the rest is dropped, so it can count the bytes
            // (its scan limit) and its deadlines on a stream that never sends a newline.
            return Ok((consumed, false));
        }
    }
}

fn refuse(name: &str, line: u64, message: String) -> Error {
    Error::Parse { what: name.to_string(), line: Some(line), message }
}

/// Read the text file at `path` (a file, FIFO or device) line by line, with at most
/// `max_line` bytes a line and `max_total` bytes in all. Refused, naming the file, the line
/// and the byte offset: a line longer than `max_line`, a NUL byte (binary data, `/dev/zero`,
/// `/dev/urandom`), more than `max_total` bytes. Invalid UTF-8 becomes U+FFFD (the row is
/// then rejected by the reader's checks). A UTF-8 byte-order mark at the start is dropped.
pub fn read_text_file(path: &Path, max_line: usize, max_total: u64) -> Result<String> {
    Ok(String::from_utf8_lossy(&read_text_bytes(path, max_line, max_total)?).into_owned())
}

/// [`read_text_file`] as bytes: invalid UTF-8 kept as it is (the CSV reader rejects and counts
/// such a row as unreadable).
pub fn read_text_bytes(path: &Path, max_line: usize, max_total: u64) -> Result<Vec<u8>> {
    let name = path.display().to_string();
    let f = std::fs::File::open(path).map_err(|e| Error::io("read", path, e))?;
    let mut src = std::io::BufReader::with_capacity(64 << 10, crate::formats::progress::counting(f));
    let mut out = Vec::new();
    let mut line = Vec::new();
    let (mut offset, mut line_no) = (0u64, 0u64);
    loop {
        let mut over = false;
        line.clear();
        let (n, _) = read_line_bounded(&mut src, &mut line, max_line, &mut over).map_err(|e| Error::io("read", path, e))?;
        if n == 0 {
            return Ok(out);
        }
        line_no += 1;
        if over {
            return Err(refuse(&name, line_no, format!("{name} line {line_no} (byte {offset}): longer than {max_line} bytes: not a text log")));
        }
        if offset == 0 && line.starts_with(b"\xEF\xBB\xBF") {
            line.drain(..3);
            offset += 3;
        }
        if let Some(i) = line.iter().position(|&c| c == 0) {
            return Err(refuse(&name, line_no, format!("{name} line {line_no} (byte {}): a NUL byte: binary data, not a text log", offset + i as u64)));
        }
        // Invalid UTF-8 in a line is left to the reader's row checks (the row is rejected and
        // counted, with U+FFFD where the bytes were); a NUL byte is not text at all.
        out.extend_from_slice(&line);
        offset += line.len() as u64;
        if offset > max_total {
            return Err(refuse(&name, line_no, format!("{name}: more than {max_total} bytes (at line {line_no}): larger than a log this reader holds in memory")));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scan_limits_parse_with_their_unit_or_none() {
        assert_eq!(parse_scan_limit(DEFAULT_SCAN_LIMIT_TEXT, "scan-limit").unwrap(), Some(crate::formats::pd0::DEFAULT_SCAN_LIMIT));
        assert_eq!(crate::formats::pd0::DEFAULT_SCAN_LIMIT, crate::formats::waterlinked::source::DEFAULT_SCAN_LIMIT);
        assert_eq!(parse_scan_limit("100 MB", "scan-limit").unwrap(), Some(100_000_000));
        assert_eq!(parse_scan_limit("64 KiB", "scan-limit").unwrap(), Some(MIN_SCAN_LIMIT));
        assert_eq!(parse_scan_limit("1 TiB", "scan-limit").unwrap(), Some(MAX_SCAN_LIMIT));
        assert_eq!(parse_scan_limit(" None ", "scan-limit").unwrap(), None);
        for bad in ["0 B", "-1 MiB", "63 KiB", "1.1 TiB", "16", "16 m", "abc", "nan MiB"] {
            let e = parse_scan_limit(bad, "scan-limit").unwrap_err().to_string();
            assert!(e.contains("--scan-limit"), "{bad}: {e}");
        }
    }

    #[test]
    fn an_over_long_line_is_dropped_as_it_is_read() {
        let text = format!("{}\nok\n", "x".repeat(100));
        let mut src = std::io::BufReader::with_capacity(7, text.as_bytes());
        let (mut buf, mut over) = (Vec::new(), false);
        let mut n = 0;
        loop {
            let (k, complete) = read_line_bounded(&mut src, &mut buf, 10, &mut over).unwrap();
            n += k;
            if complete {
                break;
            }
        }
        assert_eq!(n, 101);
        assert!(over && buf.len() == 10, "{} {over}", buf.len());
        let (mut buf, mut over) = (Vec::new(), false);
        assert_eq!(read_line_bounded(&mut src, &mut buf, 10, &mut over).unwrap(), (3, true));
        assert_eq!((buf.as_slice(), over), (&b"ok\n"[..], false));
        assert_eq!(read_line_bounded(&mut src, &mut buf, 10, &mut over).unwrap(), (0, false));
    }

    #[test]
    fn binary_long_lines_and_bom_are_handled_by_offset() {
        let dir = std::env::temp_dir().join(format!("auvnav-bounded-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.csv");
        std::fs::write(&p, b"\xEF\xBB\xBFtime_s,x\n1,2\n").unwrap();
        assert_eq!(read_text_file(&p, 100, 1000).unwrap(), "time_s,x\n1,2\n");
        std::fs::write(&p, b"ab\ncd\0e\n").unwrap();
        let e = read_text_file(&p, 100, 1000).unwrap_err().to_string();
        assert!(e.contains("line 2 (byte 5)") && e.contains("NUL"), "{e}");
        std::fs::write(&p, b"ab\n\xff\n").unwrap();
        assert_eq!(read_text_file(&p, 100, 1000).unwrap(), "ab\n\u{FFFD}\n");
        std::fs::write(&p, "a\n".repeat(10) + &"b".repeat(50)).unwrap();
        assert!(read_text_file(&p, 20, 1000).unwrap_err().to_string().contains("line 11 (byte 20): longer than 20 bytes"));
        assert!(read_text_file(&p, 100, 10).unwrap_err().to_string().contains("more than 10 bytes"));
    }
}
