//! Why a step was refused or failed.

use crate::error::{Error, ErrorKind};
use crate::sim::SimError;
use std::fmt;

/// Why `step` refused to run.
#[derive(Debug, Clone, PartialEq)]
pub enum EnvError {
    /// The action was NaN or infinite; the state is unchanged.
    NonFiniteAction(f64),
    /// `step` after the episode ended, or before `reset`.
    EpisodeOver,
    /// An action of `got` numbers for an environment whose action mode takes `expected`.
    ActionSize { got: usize, expected: usize },
    /// MuJoCo failed inside the step; the episode is over (call `reset`).
    Sim(SimError),
}

impl fmt::Display for EnvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EnvError::NonFiniteAction(a) => write!(f, "action must be finite, got {a}"),
            EnvError::EpisodeOver => {
                write!(f, "step called on an episode that is over; call reset")
            }
            EnvError::ActionSize { got, expected } => write!(
                f,
                "action must hold {expected} number{} in this action mode, got {got}",
                if *expected == 1 { "" } else { "s" }
            ),
            EnvError::Sim(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for EnvError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            EnvError::Sim(e) => Some(e),
            _ => None,
        }
    }
}

impl From<EnvError> for Error {
    /// A refused step is [`ErrorKind::Action`]; MuJoCo's failure keeps the
    /// simulator's kind. The `EnvError` stays the error's source.
    fn from(e: EnvError) -> Self {
        let kind = match &e {
            EnvError::NonFiniteAction(_) | EnvError::EpisodeOver | EnvError::ActionSize { .. } => {
                ErrorKind::Action
            }
            EnvError::Sim(s) => Error::from(s.clone()).kind(),
        };
        Error::with_source(kind, e)
    }
}

impl From<SimError> for EnvError {
    fn from(e: SimError) -> Self {
        EnvError::Sim(e)
    }
}

/// A refused environment setting, named as config.json spells it.
pub(super) fn invalid(setting: &'static str, msg: String) -> Error {
    Error::invalid(&[setting], format!("invalid environment setting: {msg}"))
}
