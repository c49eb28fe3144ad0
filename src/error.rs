//! The program's error: a message for the user, one line, with context.

use std::fmt;

/// An error as the user sees it: `shellflip` prints it on one line and exits 2.
#[derive(Debug, Clone, PartialEq)]
pub struct Error(pub String);

/// Result with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// The message of the error that stands for "stdout is a closed pipe".
const BROKEN_PIPE: &str = "stdout is a closed pipe";

impl Error {
    pub fn new(msg: impl Into<String>) -> Error {
        Error(msg.into())
    }

    /// Stdout was closed by its reader (`shellflip … | head`): the program
    /// stops quietly, as other command-line tools do.
    pub fn broken_pipe() -> Error {
        Error(BROKEN_PIPE.into())
    }

    /// This is [`Error::broken_pipe`].
    pub fn is_broken_pipe(&self) -> bool {
        self.0 == BROKEN_PIPE
    }

    /// Prefixes the message with what was being done.
    pub fn context(self, what: impl fmt::Display) -> Error {
        Error(format!("{what}: {}", self.0))
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Keep it to one line whatever the source said.
        let one: Vec<&str> = self.0.split_whitespace().collect();
        write!(f, "{}", one.join(" "))
    }
}

impl std::error::Error for Error {}

macro_rules! from_display {
    ($($t:ty),*) => {$(
        impl From<$t> for Error {
            fn from(e: $t) -> Error {
                Error(e.to_string())
            }
        }
    )*};
}

from_display!(
    crate::sim::SimError,
    crate::env::EnvError,
    std::io::Error,
    serde_json::Error,
    tch::TchError
);

impl From<mcap::McapError> for Error {
    fn from(e: mcap::McapError) -> Error {
        match e {
            // mcap's own message leaves out the cause ("No space left on device").
            mcap::McapError::Io(io) => Error(crate::files::io_cause(&io)),
            other => Error(other.to_string()),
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
                Error::new(format!(
                    "cannot write to stdout: {}",
                    crate::files::io_cause(&e)
                ))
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
