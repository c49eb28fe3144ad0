//! Controllers: anything that maps an observation to an action.
//!
//! One trait serves the classical baselines, the scripted swing and the trained
//! DDPG policy, so [`crate::rollout`] runs them all the same way.

use crate::env::{Env, Observation};

pub mod ddpg;
pub mod energy;
pub mod finisher;
pub mod lqr;
pub mod mpc;
pub mod pid;
pub mod swing;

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
    /// (the MPC oracle) reads `env`, every other controller acts on `obs` alone.
    fn act_in(&mut self, env: &Env<'_>, obs: &Observation, dt: f64) -> f64 {
        let _ = env;
        self.act(obs, dt)
    }
}

/// Every controller name the command line accepts.
pub const NAMES: &str = "pid, lqr, energy, swing, bangbang, mpc, ddpg";

/// A factory for the controller named `name` (as on the command line);
/// `policy` is the run directory of a trained DDPG policy. `mpc` gets the
/// default planner sizes ([`factory_with`] sets them).
pub fn factory<'a>(
    name: &str,
    policy: Option<&std::path::Path>,
    model: &'a crate::sim::Model,
    robot: &'a crate::robot::Robot,
) -> crate::error::Result<Box<crate::eval::Factory<'a>>> {
    factory_with(name, policy, model, robot, mpc::MpcConfig::default())
}

/// [`factory`] with the MPC planner's sizes `mpc` (used by `mpc` only).
pub fn factory_with<'a>(
    name: &str,
    policy: Option<&std::path::Path>,
    model: &'a crate::sim::Model,
    robot: &'a crate::robot::Robot,
    mpc: mpc::MpcConfig,
) -> crate::error::Result<Box<crate::eval::Factory<'a>>> {
    use crate::error::Error;
    if name != "ddpg" && policy.is_some() {
        return Err(Error::new(format!(
            "--policy is only for --controller ddpg, not '{name}'"
        )));
    }
    match name {
        "swing" => Ok(Box::new(|| {
            Ok(Box::new(swing::Swing::new(swing::SwingGains::default())) as Box<dyn Controller>)
        })),
        "bangbang" => Ok(Box::new(|| {
            Ok(Box::new(swing::Swing::named(
                "bangbang",
                swing::SwingGains::bangbang(),
            )) as Box<dyn Controller>)
        })),
        "mpc" => {
            mpc.validate()?;
            Ok(Box::new(move || {
                Ok(Box::new(mpc::Mpc::new(
                    mpc,
                    model,
                    robot,
                    crate::env::EnvConfig::default(),
                )?) as Box<dyn Controller + 'a>)
            }))
        }
        "pid" => Ok(Box::new(|| {
            Ok(Box::new(pid::Pid::new(pid::PidGains::default())) as Box<dyn Controller>)
        })),
        "energy" => {
            let rolling = robot.rolling(model)?;
            Ok(Box::new(move || {
                Ok(
                    Box::new(energy::Energy::new(energy::EnergyGains::default(), rolling))
                        as Box<dyn Controller>,
                )
            }))
        }
        "lqr" => {
            let substeps =
                crate::env::Env::new(model, robot, crate::env::EnvConfig::default())?.substeps();
            let rocking = lqr::linearize_rocking(model, robot, substeps)?;
            let ctrl = lqr::Lqr::new(lqr::LqrGains::default(), &rocking)?;
            Ok(Box::new(move || {
                Ok(Box::new(ctrl.clone()) as Box<dyn Controller>)
            }))
        }
        "ddpg" => {
            let dir = policy.ok_or_else(|| {
                Error::new("--controller ddpg needs --policy DIR (a train run directory)")
            })?;
            // Loaded once; each worker thread gets its own copy (plain numbers, no torch).
            if !dir.is_dir() {
                return Err(Error::new(format!(
                    "--policy {} is not a run directory",
                    dir.display()
                )));
            }
            let config = crate::rundir::read_config(dir)?;
            let policy =
                ddpg::Policy::load_for(&crate::rundir::checkpoint_path(dir), &config.hyper)?;
            Ok(Box::new(move || {
                Ok(Box::new(ddpg::Ddpg::new(policy.clone())) as Box<dyn Controller>)
            }))
        }
        other => Err(Error::new(format!(
            "unknown controller '{other}': expected one of {NAMES}"
        ))),
    }
}
