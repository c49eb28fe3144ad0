//! The controller registry: every controller by its name (as `eval`, the
//! logs and the tests name it), and the factory that builds one per worker
//! thread. It sits above `train` because a DDPG policy is loaded from a run
//! directory's config and checkpoint.

use crate::control::tuning::Tuning;
use crate::control::{energy, lqr, mpc, pid, swing, Controller, Factory};
use crate::error::{Error, Result};
use crate::robot::Robot;
use crate::sim::Model;
use std::path::Path;

/// The controllers an evaluation can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerKind {
    /// PID on the rocking amplitude.
    Pid,
    /// LQR (LQG) on the linearized rocking.
    Lqr,
    /// Energy pumping (Åström–Furuta).
    Energy,
    /// The scripted swing (reference, no model).
    Swing,
    /// Full-effort bang-bang pumping, the tuned classical law.
    Bangbang,
    /// The sampling-MPC oracle (simulates ahead).
    Mpc,
    /// A trained DDPG policy (from a run directory).
    Ddpg,
}

impl ControllerKind {
    /// Every controller, in the order they are listed.
    pub const ALL: [ControllerKind; 7] = [
        ControllerKind::Pid,
        ControllerKind::Lqr,
        ControllerKind::Energy,
        ControllerKind::Swing,
        ControllerKind::Bangbang,
        ControllerKind::Mpc,
        ControllerKind::Ddpg,
    ];

    /// The name on the command line, in logs and as the MCAP topic prefix.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Pid => "pid",
            ControllerKind::Lqr => "lqr",
            ControllerKind::Energy => "energy",
            ControllerKind::Swing => "swing",
            ControllerKind::Bangbang => "bangbang",
            ControllerKind::Mpc => "mpc",
            ControllerKind::Ddpg => "ddpg",
        }
    }

    /// The controller named `name`, or a one-line error listing the names.
    pub fn parse(name: &str) -> Result<ControllerKind> {
        let found = ControllerKind::ALL.into_iter().find(|k| k.name() == name);
        found.ok_or_else(|| {
            let names: Vec<&str> = ControllerKind::ALL.iter().map(|k| k.name()).collect();
            Error::new(format!(
                "unknown controller '{name}': expected one of {}",
                names.join(", ")
            ))
        })
    }
}

/// A factory for the controller named `name` (as on the command line);
/// `policy` is the run directory of a trained DDPG policy. `mpc` gets the
/// default planner sizes ([`factory_with`] sets them).
pub fn factory<'a>(
    name: &str,
    policy: Option<&Path>,
    model: &'a Model,
    robot: &'a Robot,
) -> Result<Box<Factory<'a>>> {
    factory_with(
        ControllerKind::parse(name)?,
        policy,
        model,
        robot,
        mpc::MpcConfig::default(),
    )
}

/// [`factory`] for `kind`, with the MPC planner's sizes `mpc` (used by `mpc` only).
pub fn factory_with<'a>(
    kind: ControllerKind,
    policy: Option<&Path>,
    model: &'a Model,
    robot: &'a Robot,
    mpc: mpc::MpcConfig,
) -> Result<Box<Factory<'a>>> {
    let name = kind.name();
    if kind != ControllerKind::Ddpg && policy.is_some() {
        return Err(Error::invalid(
            &["policy", "controller"],
            format!("`policy` is only for `controller` ddpg, not '{name}'"),
        ));
    }
    // The classical controllers' constants, measured on this model.
    let tuned = || Tuning::measure(model, robot);
    match kind {
        ControllerKind::Swing => {
            let gains = swing::SwingGains::tuned(&tuned()?);
            Ok(Box::new(move || {
                Ok(Box::new(swing::Swing::new(gains)) as Box<dyn Controller>)
            }))
        }
        ControllerKind::Bangbang => {
            let gains = swing::SwingGains::bangbang(&tuned()?);
            Ok(Box::new(move || {
                Ok(Box::new(swing::Swing::named("bangbang", gains)) as Box<dyn Controller>)
            }))
        }
        ControllerKind::Mpc => {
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
        ControllerKind::Pid => {
            let gains = pid::PidGains::tuned(&tuned()?);
            Ok(Box::new(move || {
                Ok(Box::new(pid::Pid::new(gains)) as Box<dyn Controller>)
            }))
        }
        ControllerKind::Energy => {
            let gains = energy::EnergyGains::tuned(&tuned()?);
            let rolling = robot.rolling(model)?;
            Ok(Box::new(move || {
                Ok(Box::new(energy::Energy::new(gains, rolling)) as Box<dyn Controller>)
            }))
        }
        ControllerKind::Lqr => {
            let substeps =
                crate::env::Env::new(model, robot, crate::env::EnvConfig::default())?.substeps();
            let rocking = lqr::linearize_rocking(model, robot, substeps)?;
            let ctrl = lqr::Lqr::new(lqr::LqrGains::tuned(&tuned()?), &rocking)?;
            Ok(Box::new(move || {
                Ok(Box::new(ctrl.clone()) as Box<dyn Controller>)
            }))
        }
        ControllerKind::Ddpg => {
            let dir = policy.ok_or_else(|| {
                Error::invalid(
                    &["controller", "policy"],
                    "`controller` ddpg needs `policy` DIR (a train run directory)",
                )
            })?;
            // Loaded once; each worker thread gets its own copy (plain numbers, no torch).
            if !dir.is_dir() {
                return Err(Error::invalid(
                    &["policy"],
                    format!("`policy` {} is not a run directory", dir.display()),
                ));
            }
            let config = crate::train::read_config(dir)?;
            let policy =
                crate::ddpg::Policy::load_for(&crate::rundir::checkpoint_path(dir), &config.hyper)?;
            Ok(Box::new(move || {
                Ok(Box::new(crate::ddpg::Ddpg::new(policy.clone())) as Box<dyn Controller>)
            }))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_controller_is_found_by_its_name() {
        for kind in ControllerKind::ALL {
            assert_eq!(ControllerKind::parse(kind.name()).unwrap(), kind);
        }
        let err = ControllerKind::parse("pd").unwrap_err().to_string();
        assert!(err.contains("expected one of pid, lqr"), "{err}");
    }
}
