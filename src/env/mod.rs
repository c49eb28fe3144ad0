//! The recovery task: the robot lies on its shell and must end up standing.
//!
//! Shaped like a Gymnasium environment: [`Env::reset`] from a [`Start`] →
//! [`Observation`], [`Env::step`] → [`Step`]. One control step holds the
//! action for `physics_hz / control_hz` MuJoCo steps. Nothing is allocated
//! per step. Each file does one job:
//!
//! - `config.rs`: [`EnvConfig`] and its parts (push, reset noise) with their one validation;
//! - `task.rs`: the tasks by name ([`Task`]) and the config each runs with;
//! - `randomized.rs`: the randomized task's ranges and per-episode draw;
//! - `environment.rs`: the [`Env`] and what callers may read of it;
//! - `reset.rs`: the one way into an episode, [`Env::reset`] from a [`Start`];
//! - `step.rs`: [`Env::step`] in its phases (latency, actuation, physics,
//!   observation, "recovered", reward);
//! - `action.rs`: the action modes ([`ActionMode`]) and the joint-space servo mapping;
//! - `observation.rs`: the paper's state read from MuJoCo;
//! - `proprio.rs`: the joints mode's added sensing ([`Proprio`]);
//! - `reward.rs`: the reward's named, weighted terms;
//! - `recovered.rs`: the "recovered" criterion;
//! - `error.rs`: why a step was refused.

pub mod action;
mod config;
mod environment;
mod error;
mod observation;
mod proprio;
pub mod randomized;
mod recovered;
mod reset;
pub mod reward;
mod step;
mod task;
pub mod terrain;

pub use action::{joint_target, swing_in_joints, ActionMode, JOINTS, JOINT_NAMES};
pub use config::{EnvConfig, Push, ResetNoise, MAX_PUSH_N, MAX_SUBSTEPS};
pub use environment::Env;
pub use error::EnvError;
pub use observation::{
    leg_mount_angle, measure, wrap_pi, Observation, OBS_DIM, OBS_FIELDS, OBS_UNITS,
};
pub use proprio::{measure_proprio, proprio_fields, proprio_units, Proprio, PROPRIO_DIM};
pub use randomized::{Episode, Randomization};
pub use recovered::{RecoveryCriterion, FOOT_TOUCH_N};
pub use reset::{Snapshot, Start};
pub use reward::RewardWeights;
pub use step::{Step, StepInfo};
pub use task::Task;
