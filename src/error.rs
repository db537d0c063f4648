//! The library's error type: one enum for every fallible library function, each variant
//! saying where (the file, the configuration key, the line) and what went wrong.
//!
//! The messages are those the `auvnav` command prints. Its error handler prints
//! `auvnav: error: {e}` and then `  caused by: {cause}` for every further link of the
//! [`std::error::Error::source`] chain, so a wrapped error reads, for example,
//!
//! ```text
//! auvnav: error: in scenario file scenarios/lawnmower.toml
//!   caused by: `dvl.interval` must be positive, got 0 (SI)
//! ```
//!
//! [`Error::Context`] is the link that names the file or the table ("in scenario file X"),
//! added with [`ResultExt::context`] / [`ResultExt::with_context`]; the innermost error names
//! the key or the line. The existing typed errors of the layers ([`FilterError`],
//! [`GateError`], [`NavError`]) convert with `?` and keep their own messages.
//!
//! [`Error`] is `Send + Sync + 'static`, so code using `anyhow` takes it with `?` as well.

use crate::filters::gate::GateError;
use crate::filters::FilterError;
use crate::nav::NavError;
use std::path::PathBuf;

/// A boxed error from another component (an encoder, a caller's own error type).
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// The error of every fallible library function.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file or folder could not be read, written or created: `cannot {action} {path}`,
    /// caused by the operating system's error.
    #[error("cannot {action} {}", path.display())]
    Io {
        /// What was attempted, e.g. `read scenario file`, `write`, `create output folder`.
        action: &'static str,
        /// The file or folder.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// Writing an output file failed in its encoder (CSV table, JSON summary, SVG figure):
    /// `cannot write {path}`, caused by the encoder's error.
    #[error("cannot write {}", path.display())]
    Write {
        /// The file being written.
        path: PathBuf,
        /// The encoder's error.
        #[source]
        source: BoxError,
    },
    /// Text that does not parse (TOML, CSV, JSON). The message is the parser's own (for TOML
    /// it shows the line, the column and the offending text); the file is named by the
    /// enclosing [`Error::Context`].
    #[error("{message}")]
    Parse {
        /// What was parsed: a file name or a description such as `params/imu.toml`.
        what: String,
        /// The 1-based line of the error, where the parser tells it.
        line: Option<u64>,
        /// The parser's message.
        message: String,
    },
    /// A configuration value that parses but is not allowed (a negative σ, a non-positive
    /// interval, inconsistent keys). The message is the whole sentence and names the key.
    #[error("{message}")]
    Invalid {
        /// The configuration key, dotted as in the file (`dvl.interval`, `trajectory.segment`).
        key: String,
        /// What is wrong with it, naming the key.
        message: String,
    },
    /// A name that is not one of the known ones (an IMU grade, a built-in parameter set).
    #[error("no {what} `{name}`; known: {}", known.join(", "))]
    Unknown {
        /// What kind of name, e.g. `IMU grade`.
        what: &'static str,
        /// The name asked for.
        name: String,
        /// The names there are.
        known: Vec<String>,
    },
    /// Where an error happened: `context` (e.g. `in scenario file X`), caused by `source`.
    #[error("{context}")]
    Context {
        /// Where, e.g. `in scenario file scenarios/lawnmower.toml` or ``in `imu.grade` ``.
        context: String,
        /// What happened there.
        #[source]
        source: Box<Error>,
    },
    /// A Kalman filter failed (a non-positive-definite covariance, a singular innovation).
    #[error(transparent)]
    Filter(#[from] FilterError),
    /// An innovation gate could not be built.
    #[error(transparent)]
    Gate(#[from] GateError),
    /// The navigator rejected an event.
    #[error(transparent)]
    Nav(#[from] NavError),
    /// An error of another component, passed through with its message and its source chain.
    #[error(transparent)]
    Other(BoxError),
}

/// `Result` with the library's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An [`Error::Invalid`] for `key`; `message` is the whole sentence and names the key.
    pub fn invalid(key: impl Into<String>, message: impl Into<String>) -> Error {
        Error::Invalid { key: key.into(), message: message.into() }
    }

    /// An [`Error::Io`]: `cannot {action} {path}`.
    pub fn io(action: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Error {
        Error::Io { action, path: path.into(), source }
    }

    /// An [`Error::Write`]: `cannot write {path}`, caused by an encoder's error.
    pub fn write(path: impl Into<PathBuf>, source: impl Into<BoxError>) -> Error {
        Error::Write { path: path.into(), source: source.into() }
    }

    /// An [`Error::Parse`] from a TOML error in `text`, read from `what`; the line is taken
    /// from the error's span.
    pub fn toml(what: impl Into<String>, text: &str, e: &toml::de::Error) -> Error {
        let line = e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() as u64 + 1);
        Error::Parse { what: what.into(), line, message: e.to_string() }
    }

    /// An [`Error::Other`] from any error (including `anyhow::Error`), keeping its message
    /// and its source chain.
    pub fn other(e: impl Into<BoxError>) -> Error {
        Error::Other(e.into())
    }

    /// This error, wrapped in an [`Error::Context`] that says where it happened.
    pub fn context(self, context: impl Into<String>) -> Error {
        Error::Context { context: context.into(), source: Box::new(self) }
    }
}

/// `invalid!(key, "format", args…)`: return an [`Error::Invalid`] for `key` whose message is
/// the formatted sentence (the `bail!` of configuration checks).
macro_rules! invalid {
    ($key:expr, $($fmt:tt)+) => {
        return Err($crate::error::Error::invalid($key, format!($($fmt)+)))
    };
}
pub(crate) use invalid;

/// `.context(…)` and `.with_context(|| …)` on results, as with `anyhow`, producing an
/// [`Error::Context`].
pub trait ResultExt<T> {
    /// Wrap the error in an [`Error::Context`] saying where it happened.
    fn context(self, context: impl Into<String>) -> Result<T>;
    /// Like [`ResultExt::context`], the context built only on error.
    fn with_context<C: Into<String>, F: FnOnce() -> C>(self, f: F) -> Result<T>;
}

impl<T, E: Into<Error>> ResultExt<T> for std::result::Result<T, E> {
    fn context(self, context: impl Into<String>) -> Result<T> {
        self.map_err(|e| e.into().context(context))
    }

    fn with_context<C: Into<String>, F: FnOnce() -> C>(self, f: F) -> Result<T> {
        self.map_err(|e| e.into().context(f()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain(e: &(dyn std::error::Error + 'static)) -> Vec<String> {
        let mut out = vec![e.to_string()];
        let mut s = e.source();
        while let Some(c) = s {
            out.push(c.to_string());
            s = c.source();
        }
        out
    }

    #[test]
    fn context_chains_like_anyhow() {
        let r: Result<()> = Err(Error::invalid("dvl.interval", "`dvl.interval` must be positive"));
        let e = r.context("in `dvl`").with_context(|| "in scenario file x.toml").unwrap_err();
        assert_eq!(chain(&e), ["in scenario file x.toml", "in `dvl`", "`dvl.interval` must be positive"]);
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone");
        let e = Error::io("read scenario file", "a/b.toml", io);
        assert_eq!(chain(&e), ["cannot read scenario file a/b.toml", "gone"]);
    }

    #[test]
    fn other_keeps_the_chain_and_toml_the_line() {
        let inner: Result<()> = Err(Error::invalid("k", "bad k"));
        let e = Error::other(inner.context("outer").unwrap_err());
        assert_eq!(chain(&e), ["outer", "bad k"]);
        let text = "a = 1\nb = \n";
        let te = toml::from_str::<toml::Table>(text).unwrap_err();
        match Error::toml("t.toml", text, &te) {
            Error::Parse { line, message, .. } => {
                assert_eq!(line, Some(2));
                assert_eq!(message, te.to_string());
            }
            e => panic!("{e:?}"),
        }
    }

    #[test]
    fn is_send_sync_static() {
        fn f<E: std::error::Error + Send + Sync + 'static>() {}
        f::<Error>();
    }
}
