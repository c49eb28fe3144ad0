//! [`Env`]: one episode's state on a shared model, and what callers may read
//! of it. Resetting is in `reset.rs`, stepping in `step.rs`.

use super::config::{EnvConfig, Push};
use super::observation::Observation;
use super::randomized::Episode;
use super::terrain::Ground;
use crate::error::Result;
use crate::rng::Rng;
use crate::robot::{Robot, Rolling};
use crate::sim::{Data, Model};

/// The recovery environment. Owns one `Data`; many `Env`s may share a `Model`.
pub struct Env<'m> {
    pub(super) model: &'m Model,
    pub(super) robot: &'m Robot,
    pub(super) rolling: Rolling,
    pub(super) data: Data<'m>,
    pub(super) cfg: EnvConfig,
    pub(super) substeps: usize,
    /// The latest true observation (what the reward and "recovered" use).
    pub(super) obs: Observation,
    /// When the recovered conditions started to hold without a break.
    pub(super) recovered_since: Option<f64>,
    /// The episode has ended (or none has started): `step` is refused.
    pub(super) over: bool,
    /// MuJoCo's warning count when the episode started: more is unstable physics.
    pub(super) warnings: u64,
    /// The randomized task's draw for this episode (`None`: nominal).
    pub(super) episode: Option<Episode>,
    /// The terrain task's ground for this episode (`None`: another task).
    pub(super) ground: Option<Ground>,
    /// The observation noise of this episode (randomized task).
    pub(super) noise: Rng,
    /// The observation as the controller sees it: `obs` plus sensor noise.
    pub(super) seen: Observation,
    /// The action chosen last step, applied this step when the episode acts late.
    pub(super) pending: f64,
    /// The action chosen last step (0 before the first), for the action-rate penalty.
    pub(super) last_action: f64,
}

impl<'m> Env<'m> {
    /// An environment on `model`, whose parts `robot` names; `cfg` is
    /// validated first ([`EnvConfig::validate`]).
    pub fn new(model: &'m Model, robot: &'m Robot, cfg: EnvConfig) -> Result<Env<'m>> {
        cfg.validate(model.timestep())?;
        if cfg.terrain.is_some() && robot.terrain_body.is_none() {
            return Err(crate::error::Error::new(
                "the terrain task runs on a terrain model (env::terrain::model), not on the plain MJCF",
            ));
        }
        let substeps = ((1.0 / cfg.control_hz) / model.timestep()).round().max(1.0) as usize;
        Ok(Env {
            model,
            robot,
            rolling: robot.rolling(model)?,
            data: Data::new(model)?,
            cfg,
            substeps,
            obs: Observation::default(),
            recovered_since: None,
            over: true,
            warnings: 0,
            episode: None,
            ground: None,
            noise: Rng::new(0),
            seen: Observation::default(),
            pending: 0.0,
            last_action: 0.0,
        })
    }

    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// Changes the push for the next episodes (tolerance search, push studies),
    /// validated against the episode's time limit.
    pub fn set_push(&mut self, push: Option<Push>) -> Result<()> {
        if let Some(p) = push {
            p.validate(self.cfg.time_limit_s)?;
        }
        self.cfg.push = push;
        Ok(())
    }

    pub fn robot(&self) -> &'m Robot {
        self.robot
    }

    pub fn model(&self) -> &'m Model {
        self.model
    }

    /// The MuJoCo state, for loggers and tests (read-only).
    pub fn data(&self) -> &Data<'m> {
        &self.data
    }

    /// Physics steps per control step.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Control period (s).
    pub fn dt(&self) -> f64 {
        self.substeps as f64 * self.model.timestep()
    }

    /// The latest observation, as the controller sees it (with the
    /// randomized task's sensor noise).
    pub fn observation(&self) -> Observation {
        self.seen
    }

    /// The latest observation without sensor noise (what the reward and
    /// the recovered criterion use).
    pub fn true_observation(&self) -> Observation {
        self.obs
    }

    /// The randomized task's draw for the current episode (`None` on the nominal task).
    pub fn episode(&self) -> Option<&Episode> {
        self.episode.as_ref()
    }

    /// The terrain task's ground for the current episode (`None` on the other tasks).
    pub fn ground(&self) -> Option<&Ground> {
        self.ground.as_ref()
    }

    /// What the controller sees of `obs`: the randomized task adds Gaussian
    /// noise to the roll and to the gyro's roll rate.
    pub(super) fn sense(&mut self, obs: Observation) -> Observation {
        match (self.episode, self.cfg.randomization) {
            (Some(_), Some(r)) => Observation {
                phi: obs.phi + r.roll_noise_rad * self.noise.normal(),
                phi_dot: obs.phi_dot + r.gyro_noise_rad_s * self.noise.normal(),
                ..obs
            },
            _ => obs,
        }
    }
}
