//! `--controller`: the controllers by their command-line names, and the
//! factory that builds one per worker thread.

use crate::control::{energy, lqr, mpc, pid, swing, Controller, Factory};
use crate::error::{Error, Result};
use crate::robot::Robot;
use crate::sim::Model;
use std::path::Path;

/// The controllers `eval --controller` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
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
    /// A trained DDPG policy (`--policy DIR`).
    Ddpg,
}

impl ControllerKind {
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
        <ControllerKind as clap::ValueEnum>::from_str(name, false).map_err(|_| {
            let names: Vec<&str> = <ControllerKind as clap::ValueEnum>::value_variants()
                .iter()
                .map(|k| k.name())
                .collect();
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
        return Err(Error::new(format!(
            "--policy is only for --controller ddpg, not '{name}'"
        )));
    }
    match kind {
        ControllerKind::Swing => Ok(Box::new(|| {
            Ok(Box::new(swing::Swing::new(swing::SwingGains::default())) as Box<dyn Controller>)
        })),
        ControllerKind::Bangbang => Ok(Box::new(|| {
            Ok(Box::new(swing::Swing::named(
                "bangbang",
                swing::SwingGains::bangbang(),
            )) as Box<dyn Controller>)
        })),
        ControllerKind::Mpc => {
            mpc.validate().map_err(|e| e.rename_settings(mpc_flag))?;
            Ok(Box::new(move || {
                Ok(Box::new(mpc::Mpc::new(
                    mpc,
                    model,
                    robot,
                    crate::env::EnvConfig::default(),
                )?) as Box<dyn Controller + 'a>)
            }))
        }
        ControllerKind::Pid => Ok(Box::new(|| {
            Ok(Box::new(pid::Pid::new(pid::PidGains::default())) as Box<dyn Controller>)
        })),
        ControllerKind::Energy => {
            let rolling = robot.rolling(model)?;
            Ok(Box::new(move || {
                Ok(
                    Box::new(energy::Energy::new(energy::EnergyGains::default(), rolling))
                        as Box<dyn Controller>,
                )
            }))
        }
        ControllerKind::Lqr => {
            let substeps =
                crate::env::Env::new(model, robot, crate::env::EnvConfig::default())?.substeps();
            let rocking = lqr::linearize_rocking(model, robot, substeps)?;
            let ctrl = lqr::Lqr::new(lqr::LqrGains::default(), &rocking)?;
            Ok(Box::new(move || {
                Ok(Box::new(ctrl.clone()) as Box<dyn Controller>)
            }))
        }
        ControllerKind::Ddpg => {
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
            let config = crate::train::read_config(dir)?;
            let policy =
                crate::ddpg::Policy::load_for(&crate::rundir::checkpoint_path(dir), &config.hyper)?;
            Ok(Box::new(move || {
                Ok(Box::new(crate::ddpg::Ddpg::new(policy.clone())) as Box<dyn Controller>)
            }))
        }
    }
}

/// The `eval` flag that sets the MPC planner's field `setting`
/// (`mpc::MpcConfig`): `--mpc-` and the field's name, shortened where the
/// flag is (`horizon_s` → `--mpc-horizon`, `replan_every` → `--mpc-replan`).
pub fn mpc_flag(setting: &str) -> String {
    match setting {
        "horizon_s" => "--mpc-horizon".into(),
        "replan_every" => "--mpc-replan".into(),
        other => format!("--mpc-{}", other.replace('_', "-")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_refused_planner_size_names_an_eval_flag() {
        use clap::CommandFactory;
        #[derive(clap::Parser)]
        struct Eval {
            #[command(flatten)]
            args: crate::cli::eval::Args,
        }
        let longs: Vec<String> = Eval::command()
            .get_arguments()
            .filter_map(|a| a.get_long())
            .map(|l| format!("--{l}"))
            .collect();
        let ok = mpc::MpcConfig::default();
        let refused = [
            mpc::MpcConfig { samples: 1, ..ok },
            mpc::MpcConfig {
                horizon_s: 0.0,
                ..ok
            },
            mpc::MpcConfig {
                replan_every: 0,
                ..ok
            },
            mpc::MpcConfig { knots: 1, ..ok },
            mpc::MpcConfig { noise: -1.0, ..ok },
            mpc::MpcConfig { threads: 0, ..ok },
        ];
        for cfg in refused {
            let err = cfg.validate().unwrap_err();
            let [field] = err.settings() else {
                panic!("{err}: one setting expected");
            };
            let flag = mpc_flag(field);
            assert!(longs.contains(&flag), "{field}: no {flag}");
            let line = err.rename_settings(mpc_flag).to_string();
            assert!(line.starts_with(&flag), "{line}");
        }
    }
}
