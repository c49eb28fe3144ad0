//! The program's error: a message for the user, one line, with context, and
//! its [`ErrorKind`] for callers that act on what failed.

use std::fmt;
use std::sync::Arc;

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
    /// A setting out of its range: a field of one of the library's settings
    /// types (`Hyper`, `Schedule`, `MpcConfig`, …), named by
    /// [`Error::settings`]. The command line renames it to its flag
    /// ([`Error::rename_settings`]).
    Invalid,
    /// The model cannot be used: the MJCF does not load or compile, or lacks
    /// a part or property the task needs.
    Model,
    /// MuJoCo failed during a call (`mju_error`).
    Mujoco,
    /// A step the environment refused: a non-finite action, or a step of an
    /// episode that is over.
    Action,
}

/// An error as the user sees it: `shellflip` prints it on one line and exits 2.
#[derive(Debug, Clone)]
pub struct Error {
    kind: ErrorKind,
    message: String,
    /// The settings the message names, each written `` `field` `` in it.
    settings: Vec<&'static str>,
    /// The typed error this one was made from (a `SimError`, an `EnvError`),
    /// for callers that want more than the kind ([`std::error::Error::source`]).
    source: Option<Arc<dyn std::error::Error + Send + Sync>>,
}

impl PartialEq for Error {
    /// Equal kind, message and settings (the source is what they were made from).
    fn eq(&self, other: &Error) -> bool {
        self.kind == other.kind && self.message == other.message && self.settings == other.settings
    }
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
            settings: Vec::new(),
            source: None,
        }
    }

    /// An error of kind `kind` whose message is `source`'s and which keeps
    /// `source` as its [`std::error::Error::source`].
    pub fn with_source(
        kind: ErrorKind,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> Error {
        Error {
            kind,
            message: source.to_string(),
            settings: Vec::new(),
            source: Some(Arc::new(source)),
        }
    }

    /// A refused setting ([`ErrorKind::Invalid`]): `msg` names each of
    /// `settings` — field names as the library's types and `config.json`
    /// spell them — in backticks, e.g.
    /// `` Error::invalid(&["buffer_size", "batch_size"], "`buffer_size` must be at least `batch_size`") ``.
    pub fn invalid(settings: &[&'static str], msg: impl Into<String>) -> Error {
        let message = msg.into();
        debug_assert!(
            settings.iter().all(|s| message.contains(&format!("`{s}`"))),
            "{message} must name {settings:?} in backticks"
        );
        Error {
            kind: ErrorKind::Invalid,
            message,
            settings: settings.to_vec(),
            source: None,
        }
    }

    /// The settings (field names) the message names: empty unless the
    /// error is [`ErrorKind::Invalid`] and not yet renamed.
    pub fn settings(&self) -> &[&'static str] {
        &self.settings
    }

    /// The message with each setting it names written as `name(setting)`
    /// instead (the command line: the flag that sets it); the settings are
    /// then words of the message only, and [`Error::settings`] is empty.
    pub fn rename_settings(mut self, name: impl Fn(&str) -> String) -> Error {
        for s in std::mem::take(&mut self.settings) {
            self.message = self.message.replace(&format!("`{s}`"), &name(s));
        }
        self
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
            settings: self.settings,
            source: self.source,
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

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source
            .as_deref()
            .map(|e| e as &(dyn std::error::Error + 'static))
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refused_setting_is_renamed_through_its_context() {
        let e = Error::invalid(&["eval_every"], "`eval_every` must be at least 1").context("run");
        assert_eq!(e.kind(), ErrorKind::Invalid);
        assert_eq!(e.settings(), ["eval_every"]);
        assert_eq!(e.to_string(), "run: `eval_every` must be at least 1");
        let e = e.rename_settings(|s| format!("<{}>", s.replace('_', "-")));
        assert_eq!(e.to_string(), "run: <eval-every> must be at least 1");
        assert!(e.settings().is_empty());
        assert_eq!(e.kind(), ErrorKind::Invalid);
    }
}
