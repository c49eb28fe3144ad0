//! [`Env`]: one episode's state on a shared model, and what callers may read
//! of it. Resetting is in `reset.rs`, stepping in `step.rs`.

use super::action::{ActionMode, JOINTS};
use super::config::{EnvConfig, Push};
use super::observation::Observation;
use super::proprio::Proprio;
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
    /// The joints mode's own sensing noise (a stream of its own, so the
    /// paper's fields see the same noise in either mode).
    pub(super) proprio_noise: Rng,
    /// The observation as the controller sees it: `obs` plus sensor noise.
    pub(super) seen: Observation,
    /// The action chosen last step, applied this step when the episode acts late.
    pub(super) pending: f64,
    /// The action chosen last step (0 before the first), for the action-rate penalty.
    pub(super) last_action: f64,
    /// The joints mode's sensing, true (`true_proprio`) and as the controller sees it (`seen_proprio`).
    pub(super) true_proprio: Proprio,
    pub(super) seen_proprio: Proprio,
    /// The joints mode's `pending` and `last_action`.
    pub(super) pending_joints: [f64; JOINTS],
    pub(super) last_joints: [f64; JOINTS],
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
            proprio_noise: Rng::new(0),
            seen: Observation::default(),
            pending: 0.0,
            last_action: 0.0,
            true_proprio: Proprio::default(),
            seen_proprio: Proprio::default(),
            pending_joints: [0.0; JOINTS],
            last_joints: [0.0; JOINTS],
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

    /// What an action commands in this environment.
    pub fn action_mode(&self) -> ActionMode {
        self.cfg.action
    }

    /// The joints mode's sensing of the latest step, as the controller sees it
    /// (with the randomized task's sensor noise; read in either mode).
    pub fn proprio(&self) -> Proprio {
        self.seen_proprio
    }

    /// The randomized task's draw for the current episode (`None` on the nominal task).
    pub fn episode(&self) -> Option<&Episode> {
        self.episode.as_ref()
    }

    /// The terrain task's ground for the current episode (`None` on the other tasks).
    pub fn ground(&self) -> Option<&Ground> {
        self.ground.as_ref()
    }

    /// What the controller sees of `obs` (returned) and of the true
    /// `proprio` (kept as `seen_proprio`): the randomized task adds Gaussian
    /// noise to the roll and to the gyro's roll rate; in the joints mode the
    /// gyro's x reads that same noisy roll rate, its y and z get fresh noise
    /// of the same σ, and the gravity direction is turned about the body's
    /// long axis by the roll's noise. Joint encoders, foot contacts and the
    /// last action are read exactly. The fresh noise comes from a stream of
    /// its own, so the paper's fields get the same noise in either mode.
    pub(super) fn sense(&mut self, obs: Observation) -> Observation {
        let mut seen = self.true_proprio;
        let out = match (self.episode, self.cfg.randomization) {
            (Some(_), Some(r)) => {
                let roll_err = r.roll_noise_rad * self.noise.normal();
                let rate_err = r.gyro_noise_rad_s * self.noise.normal();
                if self.cfg.action == ActionMode::Joints {
                    seen.gyro[0] += rate_err;
                    seen.gyro[1] += r.gyro_noise_rad_s * self.proprio_noise.normal();
                    seen.gyro[2] += r.gyro_noise_rad_s * self.proprio_noise.normal();
                    let (c, s) = (roll_err.cos(), roll_err.sin());
                    let [gx, gy, gz] = seen.gravity;
                    seen.gravity = [gx, c * gy - s * gz, s * gy + c * gz];
                }
                Observation {
                    phi: obs.phi + roll_err,
                    phi_dot: obs.phi_dot + rate_err,
                    ..obs
                }
            }
            _ => obs,
        };
        self.seen_proprio = seen;
        out
    }
}
