//! shellflip: a fallen shell-backed quadruped learns to flip back onto its feet.
//!
//! Data flow: `mjcf/robot.xml` → [`sim`] (MuJoCo) → [`robot`] + [`env`](mod@env) (the
//! recovery task) → [`control`] (PID, LQR, energy, DDPG) → [`rollout`] (traces)
//! → [`metrics`] (Table 2) → [`log`] (MCAP) → [`compare`].
//!
//! `unsafe` is allowed in [`sim`] only, the wrapper over MuJoCo's C API.

#![deny(unsafe_code)]

pub mod bench;
pub mod cli;
pub mod compare;
pub mod control;
pub mod ddpg;
pub mod env;
pub mod error;
pub mod eval;
pub mod export;
pub mod files;
pub mod inspect;
pub mod log;
pub mod metrics;
pub mod onnx;
pub mod optimum;
pub mod registry;
pub mod rng;
pub mod robot;
pub mod rollout;
pub mod rundir;
pub mod settings;
#[allow(unsafe_code)]
pub mod sim;
pub mod train;
pub mod tune;
pub mod video;
