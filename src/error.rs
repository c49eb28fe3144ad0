//! The program's error: a message for the user, one line, with context, and
//! its [`ErrorKind`] for callers that act on what failed.

use std::fmt;

/// What failed, for the callers (and tests) that tell failures apart; the
/// message says the rest.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// Any failure callers do not tell apart.
    Other,
    /// Stdout was closed by its reader (`shellflip … | head`): the program
    /// stops quietly, as other command-line tools do.
    BrokenPipe,
    /// `--resume` of a directory that does not exist or holds no run.
    NoRun,
    /// A new run into a directory that already holds one.
    RunExists,
    /// A new run into a directory that holds files but no run.
    NotEmpty,
    /// The run directory is locked by another `shellflip train`.
    Locked,
    /// A checkpoint that is damaged, cut short or not a checkpoint at all.
    CorruptCheckpoint,
    /// A sound checkpoint of other hyperparameters or another network shape
    /// than the run's `config.json` (or the caller's) says.
    CheckpointMismatch,
}

/// An error as the user sees it: `shellflip` prints it on one line and exits 2.
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    kind: ErrorKind,
    message: String,
}

/// Result with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An error of kind [`ErrorKind::Other`].
    pub fn new(msg: impl Into<String>) -> Error {
        Error::of_kind(ErrorKind::Other, msg)
    }

    /// An error of kind `kind`.
    pub fn of_kind(kind: ErrorKind, msg: impl Into<String>) -> Error {
        Error {
            kind,
            message: msg.into(),
        }
    }

    /// Stdout is a closed pipe ([`ErrorKind::BrokenPipe`]).
    pub fn broken_pipe() -> Error {
        Error::of_kind(ErrorKind::BrokenPipe, "stdout is a closed pipe")
    }

    /// What failed.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// Prefixes the message with what was being done; the kind stays.
    pub fn context(self, what: impl fmt::Display) -> Error {
        Error {
            kind: self.kind,
            message: format!("{what}: {}", self.message),
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Keep it to one line whatever the source said.
        let one: Vec<&str> = self.message.split_whitespace().collect();
        write!(f, "{}", one.join(" "))
    }
}

impl std::error::Error for Error {}

/// An I/O error's cause in words, without Rust's "(os error N)".
pub fn io_cause(e: &std::io::Error) -> String {
    let s = e.to_string();
    match s.find(" (os error") {
        Some(i) => s[..i].to_string(),
        None => s,
    }
}

macro_rules! from_display {
    ($($t:ty),*) => {$(
        impl From<$t> for Error {
            fn from(e: $t) -> Error {
                Error::new(e.to_string())
            }
        }
    )*};
}

from_display!(std::io::Error, serde_json::Error, tch::TchError);

impl From<mcap::McapError> for Error {
    fn from(e: mcap::McapError) -> Error {
        match e {
            // mcap's own message leaves out the cause ("No space left on device").
            mcap::McapError::Io(io) => Error::new(io_cause(&io)),
            other => Error::new(other.to_string()),
        }
    }
}

/// Adds context to any error convertible to [`Error`].
pub trait Context<T> {
    fn context(self, what: impl fmt::Display) -> Result<T>;
}

impl<T, E: Into<Error>> Context<T> for std::result::Result<T, E> {
    fn context(self, what: impl fmt::Display) -> Result<T> {
        self.map_err(|e| e.into().context(what))
    }
}

/// Writes one line to stdout: a closed pipe is [`Error::broken_pipe`], any
/// other failure (a full disk behind a redirection) a one-line error.
pub fn stdout_line(line: fmt::Arguments<'_>) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_fmt(line)
        .and_then(|_| out.write_all(b"\n"))
        .map_err(|e| {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                Error::broken_pipe()
            } else {
                Error::new(format!("cannot write to stdout: {}", io_cause(&e)))
            }
        })
}

/// `println!` that returns a [`Result`] instead of panicking (see [`stdout_line`]).
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::error::stdout_line(format_args!($($arg)*))
    };
}
