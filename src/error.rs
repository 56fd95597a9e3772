//! The one error type of the library, split by cause.
//!
//! Every variant that comes from reading a file carries the file's path and
//! a [`Location`] (byte offset or line), and says what was expected and what
//! was found, so that the CLI can print a one- or two-line message a user can
//! act on. `thiserror` here, `anyhow` only in `main.rs`.

use std::fmt;
use std::path::PathBuf;

/// Where in a file a problem was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// A byte offset from the start of the file.
    Byte(u64),
    /// A 1-based line number (text formats and text headers).
    Line(u64),
    /// A 1-based line number together with the byte offset of that line.
    LineAt { line: u64, byte: u64 },
    /// The whole file (e.g. its length).
    File,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Location::Byte(b) => write!(f, "byte {b}"),
            Location::Line(l) => write!(f, "line {l}"),
            Location::LineAt { line, byte } => write!(f, "line {line} (byte {byte})"),
            Location::File => write!(f, "file"),
        }
    }
}

/// Errors of the `ivga` library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The operating system refused an operation on a file.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    /// A file's bytes do not match its format.
    #[error("{}: {at}: expected {expected}, found {found}", path.display())]
    Parse {
        path: PathBuf,
        at: Location,
        expected: String,
        found: String,
    },

    /// The file is well-formed but uses a feature ivga does not read.
    #[error("{}: {at}: unsupported: {what}", path.display())]
    Unsupported {
        path: PathBuf,
        at: Location,
        what: String,
    },

    /// A size or count exceeds what the file can hold or what ivga accepts;
    /// raised before anything of that size is allocated.
    #[error("{}: {at}: {what}: {claimed} exceeds the limit of {limit}", path.display())]
    TooLarge {
        path: PathBuf,
        at: Location,
        what: String,
        claimed: u64,
        limit: u64,
    },

    /// An `.ivga` container is damaged, hostile or from a newer major
    /// version; the source says which chunk, which byte, expected vs found.
    #[error("{}: {source}", path.display())]
    Format {
        path: PathBuf,
        #[source]
        source: crate::format::FormatError,
    },

    /// A scene file's key is missing, of the wrong type or out of range.
    #[error("{}: line {line}{}: {what}", path.display(), if key.is_empty() { String::new() } else { format!(", key `{key}`") })]
    Scene {
        path: PathBuf,
        line: usize,
        key: String,
        what: String,
    },

    /// A path that must name a regular file names something else (a FIFO,
    /// a device, a socket, a directory). Inputs are memory-mapped and read
    /// more than once; outputs are written beside under a temporary name
    /// and renamed, which would replace the node itself.
    #[error("{}: is {found}, not a regular file; {why}", path.display())]
    NotRegular {
        path: PathBuf,
        found: &'static str,
        why: &'static str,
    },

    /// An input changed while ivga was reading it (truncated under its
    /// memory map, or overwritten in place between or during passes), so
    /// what was read is not one version of the file.
    #[error("{}: changed while it was being read: {what}", path.display())]
    Changed { path: PathBuf, what: String },

    /// One step of writing an output failed (`creating DIR`, `encoding
    /// FILE.png`): the step, then its cause as the source, so that a chain
    /// printer shows both.
    #[error("{what}")]
    Step {
        what: String,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },

    /// The caller asked for something inconsistent (bad option values, an
    /// output that exists without `--force`, ...).
    #[error("{0}")]
    Invalid(String),
}

impl Error {
    /// [`Error::Step`]: `what` failed because of `source`.
    pub fn step(
        what: impl Into<String>,
        source: impl Into<Box<dyn std::error::Error + Send + Sync>>,
    ) -> Self {
        Error::Step {
            what: what.into(),
            source: source.into(),
        }
    }

    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    pub fn parse(
        path: impl Into<PathBuf>,
        at: Location,
        expected: impl Into<String>,
        found: impl Into<String>,
    ) -> Self {
        Error::Parse {
            path: path.into(),
            at,
            expected: expected.into(),
            found: found.into(),
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A number for a message, readable at any magnitude: up to 7 significant
/// digits, in exponent form outside `1e-4 .. 1e7` (Rust's `{}` prints
/// `1e298` as 299 digits).
pub fn short_number(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if (1e-4..1e7).contains(&a) {
        // Seven significant digits, trailing zeros dropped.
        let decimals = (6 - a.log10().floor() as i32).clamp(0, 10) as usize;
        let s = format!("{x:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        let s = format!("{x:.6e}");
        // `1.500000e3` -> `1.5e3`.
        match s.split_once('e') {
            Some((m, e)) if m.contains('.') => {
                format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => s,
        }
    }
}

/// Shows at most `max` bytes of `bytes` for an error message, escaping
/// anything that is not printable ASCII, so that binary garbage in a header
/// never reaches the terminal raw.
pub fn show_bytes(bytes: &[u8], max: usize) -> String {
    let mut s = String::from("\"");
    for &b in bytes.iter().take(max) {
        match b {
            b'"' => s.push_str("\\\""),
            b'\\' => s.push_str("\\\\"),
            0x20..=0x7e => s.push(b as char),
            b'\n' => s.push_str("\\n"),
            b'\r' => s.push_str("\\r"),
            b'\t' => s.push_str("\\t"),
            _ => s.push_str(&format!("\\x{b:02x}")),
        }
    }
    s.push('"');
    if bytes.len() > max {
        s.push_str("...");
    }
    s
}
