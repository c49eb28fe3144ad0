//! Controllers: anything that maps an observation to an action.
//!
//! One trait serves the classical baselines, the scripted swing and the trained
//! DDPG policy, so [`crate::rollout`] runs them all the same way.

use crate::env::{swing_in_joints, Env, Observation, JOINTS};

pub mod energy;
pub mod finisher;
pub mod lqr;
pub mod mpc;
pub mod pid;
pub mod swing;
pub mod tuning;

/// A feedback controller for the recovery task.
pub trait Controller {
    /// Short name used on the command line and as the MCAP topic prefix ("pid", "ddpg" ...).
    fn name(&self) -> &'static str;
    /// Forgets everything about the previous episode.
    fn reset(&mut self);
    /// The action a ∈ [−1, 1] for observation `obs`; called once per control step of `dt` s.
    fn act(&mut self, obs: &Observation, dt: f64) -> f64;
    /// The action with the environment's full simulator state at hand as well.
    /// [`crate::rollout`] calls this; only a planner that simulates ahead
    /// (the MPC oracle) reads `env`, every other controller acts on `obs`
    /// alone (training's reference states are recorded here too:
    /// `train::reference_states`).
    fn act_in(&mut self, env: &Env<'_>, obs: &Observation, dt: f64) -> f64 {
        let _ = env;
        self.act(obs, dt)
    }
    /// The joints action mode's action: eight servo targets in [−1, 1] (hips
    /// fl, fr, hl, hr, then knees). [`crate::rollout`] calls this instead of
    /// `act_in` when the environment is in the joints mode. By default the 1-D
    /// action in joint space — every hip at `act_in`'s action, knees straight
    /// ([`swing_in_joints`]), which commands exactly the 1-D mode's servo
    /// targets —, so every controller runs in either mode; a policy trained
    /// in the joints mode drives each motor itself.
    fn act_joints(&mut self, env: &Env<'_>, obs: &Observation, dt: f64) -> [f64; JOINTS] {
        swing_in_joints(self.act_in(env, obs, dt))
    }
}

/// Builds a fresh controller; called once per worker thread of a batch.
pub type Factory<'a> = dyn Fn() -> crate::error::Result<Box<dyn Controller + 'a>> + Sync + 'a;
