//! The simulator: a safe wrapper over MuJoCo's C API, and the only module with `unsafe`.
//!
//! Mirrors MuJoCo's split: [`Model`] is the compiled, constant world (shared by
//! reference), [`Data`] the mutable state of one rollout (borrowed mutably).

mod callbacks;
mod collide;
mod contact_table;
mod data;
mod error;
mod ffi;
mod hfield;
mod linearize;
mod model;
mod parts;
mod render;
mod solids;

pub use data::{Contact, Data};
pub use error::SimError;
pub use linearize::{transition_fd, Linearization};
pub use model::{GeomInfo, GeomKind, Model, ObjType};
pub use parts::SensorKind;
pub use render::{camera_id, Renderer, View};
pub use solids::Solid;

/// MuJoCo's version string, e.g. "2.2.2" (or the error MuJoCo raised instead).
pub fn mujoco_version() -> String {
    // SAFETY: returns a static NUL-terminated string.
    callbacks::guard(|| unsafe { std::ffi::CStr::from_ptr(ffi::mj_versionString()) })
        .map_or_else(|e| e.to_string(), |v| v.to_string_lossy().into_owned())
}
