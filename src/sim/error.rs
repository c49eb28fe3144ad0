//! The one error type of the simulator layer.

use crate::error::ErrorKind;
use std::fmt;

/// What went wrong below the safe wrapper: MuJoCo's own words where it has them.
#[derive(Debug, Clone, PartialEq)]
pub enum SimError {
    /// The MJCF could not be read or compiled; `message` is MuJoCo's (with its line number).
    Load { path: String, message: String },
    /// A body, joint, sensor, keyframe ... the caller needs is not in the model.
    Missing { kind: &'static str, name: String },
    /// MuJoCo raised a fatal error (`mju_error`) during a call.
    Mujoco(String),
    /// A model property or setting the program cannot work with (a sensor of
    /// the wrong size, a timestep out of range ...), in words.
    Invalid(String),
    /// No OpenGL context to render with (OSMesa failed), in words.
    Gl(String),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Load { path, message } => write!(f, "cannot load {path}: {message}"),
            SimError::Missing { kind, name } => write!(f, "model has no {kind} named '{name}'"),
            SimError::Mujoco(msg) => write!(f, "MuJoCo error: {msg}"),
            SimError::Invalid(msg) => write!(f, "{msg}"),
            SimError::Gl(msg) => write!(f, "no OpenGL context: {msg}"),
        }
    }
}

impl std::error::Error for SimError {}

impl From<SimError> for crate::error::Error {
    /// A model that cannot be used is [`ErrorKind::Model`], MuJoCo's failure
    /// during a call [`ErrorKind::Mujoco`], no OpenGL context
    /// [`ErrorKind::Other`]; the `SimError` stays the source.
    fn from(e: SimError) -> Self {
        let kind = match e {
            SimError::Load { .. } | SimError::Missing { .. } | SimError::Invalid(_) => {
                ErrorKind::Model
            }
            SimError::Mujoco(_) => ErrorKind::Mujoco,
            SimError::Gl(_) => ErrorKind::Other,
        };
        crate::error::Error::with_source(kind, e)
    }
}
