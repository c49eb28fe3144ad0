//! Controllers: anything that maps an observation to an action.
//!
//! One trait serves the classical baselines, the scripted swing and the trained
//! DDPG policy, so [`crate::rollout`] runs them all the same way.

use crate::env::Observation;

pub mod swing;

/// A feedback controller for the recovery task.
pub trait Controller {
    /// Short name used on the command line and as the MCAP topic prefix ("pid", "ddpg" ...).
    fn name(&self) -> &'static str;
    /// Forgets everything about the previous episode.
    fn reset(&mut self);
    /// The action a ∈ [−1, 1] for observation `obs`; called once per control step of `dt` s.
    fn act(&mut self, obs: &Observation, dt: f64) -> f64;
}
