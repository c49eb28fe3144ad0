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

/// A factory for the controller named `name` (as on the command line);
/// `policy` is the run directory of a trained DDPG policy.
pub fn factory<'a>(
    name: &str,
    policy: Option<&std::path::Path>,
    _model: &'a crate::sim::Model,
    _robot: &'a crate::robot::Robot,
) -> crate::error::Result<Box<crate::eval::Factory<'a>>> {
    use crate::error::Error;
    if name != "ddpg" && policy.is_some() {
        return Err(Error::new(format!("--policy is only for --controller ddpg, not '{name}'")));
    }
    match name {
        "swing" => Ok(Box::new(|| Ok(Box::new(swing::Swing::new(swing::SwingGains::default())) as Box<dyn Controller>))),
        other => Err(Error::new(format!(
            "unknown controller '{other}': expected one of pid, lqr, energy, swing, ddpg"
        ))),
    }
}
