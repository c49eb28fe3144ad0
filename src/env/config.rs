//! What defines an episode besides the model and the seed: [`EnvConfig`] and
//! its parts, each with its defaults and its one validation.

use super::action::ActionMode;
use super::error::invalid;
use super::randomized::Randomization;
use super::recovered::RecoveryCriterion;
use super::reward::RewardWeights;
use super::terrain::Terrain;
use crate::error::Result;
use serde::{Deserialize, Serialize};

/// Everything that defines an episode besides the model and the seed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnvConfig {
    /// Control rate (Hz); the physics runs at the model's timestep.
    pub control_hz: f64,
    /// Episode limit in sim time (s).
    pub time_limit_s: f64,
    pub reset_noise: ResetNoise,
    pub push: Option<Push>,
    pub reward: RewardWeights,
    pub recovery: RecoveryCriterion,
    /// The randomized task's ranges; `None` is the nominal task (the reset above).
    #[serde(default)]
    pub randomization: Option<Randomization>,
    /// The terrain task's ranges (`None` on the other tasks: the model's own
    /// floor). Left out of JSON when `None`, so the other tasks' configs read
    /// and write as before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub terrain: Option<Terrain>,
    /// What an action commands: the paper's one number (`swing`, the
    /// default, left out of JSON) or the eight servo targets (`joints`).
    #[serde(default, skip_serializing_if = "ActionMode::is_swing")]
    pub action: ActionMode,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            control_hz: 50.0,
            time_limit_s: 20.0,
            reset_noise: ResetNoise::default(),
            push: None,
            reward: RewardWeights::default(),
            recovery: RecoveryCriterion::default(),
            randomization: None,
            terrain: None,
            action: ActionMode::Swing,
        }
    }
}

/// Most physics steps per control step.
pub const MAX_SUBSTEPS: f64 = 10_000.0;
/// Largest push force accepted (N); far beyond what any controller survives.
pub const MAX_PUSH_N: f64 = 1e5;

impl EnvConfig {
    /// An [`crate::error::ErrorKind::Invalid`] error naming the field unless
    /// every value is finite and in its range, for a model of physics timestep
    /// `timestep` (s): the control period must be at least one and at most
    /// [`MAX_SUBSTEPS`] physics steps, the time limit positive (infinite
    /// allowed), a push must start within the episode. The one validation of
    /// an environment's settings: the CLI, config.json and the Python module
    /// all come through it.
    pub fn validate(&self, timestep: f64) -> Result<()> {
        if !(self.control_hz.is_finite() && self.control_hz > 0.0) {
            return Err(invalid(
                "control_hz",
                format!("`control_hz` must be positive, got {}", self.control_hz),
            ));
        }
        let ratio = 1.0 / self.control_hz / timestep;
        if !(0.5..=MAX_SUBSTEPS).contains(&ratio) {
            return Err(invalid(
                "control_hz",
                format!(
                    "`control_hz` {} needs {ratio:.3} physics steps of {timestep} s per control step; 1 to {MAX_SUBSTEPS} are possible",
                    self.control_hz
                ),
            ));
        }
        // Infinite is allowed (benchmarks, open-ended stepping): nothing is
        // allocated in proportion to the time limit.
        if self.time_limit_s.is_nan() || self.time_limit_s <= 0.0 {
            return Err(invalid(
                "time_limit_s",
                format!("`time_limit_s` must be positive, got {}", self.time_limit_s),
            ));
        }
        self.reset_noise.validate()?;
        if let Some(p) = self.push {
            p.validate(self.time_limit_s)?;
        }
        self.reward.validate()?;
        self.recovery.validate()?;
        if let Some(r) = &self.randomization {
            r.validate()
                .map_err(|e| invalid("randomization", format!("`randomization`: {e}")))?;
        }
        if let Some(t) = &self.terrain {
            t.validate()
                .map_err(|e| invalid("terrain", format!("`terrain`: {e}")))?;
        }
        Ok(())
    }
}

/// The paper's "interference": a lateral force on the shell's centre of mass,
/// along world +y (negative `force_n` pushes along −y), which rolls the body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Push {
    pub force_n: f64,
    pub start_s: f64,
    pub duration_s: f64,
}

impl Push {
    /// A push of `force_n` newtons for 0.2 s (the standard duration) from
    /// sim time `start_s`.
    pub fn at(force_n: f64, start_s: f64) -> Push {
        Push {
            force_n,
            start_s,
            duration_s: 0.2,
        }
    }

    /// The force of the standard push used by `eval --push` without a value and
    /// by Table 2's push adjustment time (N).
    pub const STANDARD_FORCE_N: f64 = 10.0;

    /// The standard push (`docs/task.md`): [`Push::STANDARD_FORCE_N`] for 0.2 s from t = 1.0 s.
    pub fn standard() -> Push {
        Push::at(Push::STANDARD_FORCE_N, 1.0)
    }

    /// True while the force acts at sim time `t`.
    pub fn active(&self, t: f64) -> bool {
        t >= self.start_s && t < self.start_s + self.duration_s
    }

    /// An [`crate::error::ErrorKind::Invalid`] error unless the push is
    /// finite, at most [`MAX_PUSH_N`], and starts within an episode of
    /// `time_limit_s`.
    pub fn validate(&self, time_limit_s: f64) -> Result<()> {
        if !(self.force_n.is_finite() && self.force_n.abs() <= MAX_PUSH_N) {
            return Err(invalid(
                "force_n",
                format!(
                    "push `force_n` must be finite and at most {MAX_PUSH_N} N, got {}",
                    self.force_n
                ),
            ));
        }
        if !(self.start_s.is_finite() && self.start_s >= 0.0 && self.start_s < time_limit_s) {
            return Err(invalid(
                "start_s",
                format!(
                    "a push at `start_s` = {} s never acts: episodes end at {time_limit_s} s",
                    self.start_s
                ),
            ));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(invalid(
                "duration_s",
                format!(
                    "push `duration_s` must be positive, got {}",
                    self.duration_s
                ),
            ));
        }
        Ok(())
    }
}

/// Size of the seeded perturbation of the `inverted` keyframe at reset
/// (each a half-width of a uniform distribution).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ResetNoise {
    /// Roll angle (rad).
    pub roll: f64,
    /// Roll rate (rad/s).
    pub roll_rate: f64,
    /// Each hip angle (rad).
    pub leg: f64,
}

impl Default for ResetNoise {
    fn default() -> Self {
        ResetNoise {
            roll: 0.05,
            roll_rate: 0.05,
            leg: 0.05,
        }
    }
}

impl ResetNoise {
    /// Each half-width in [0, 10].
    fn validate(&self) -> Result<()> {
        if [self.roll, self.roll_rate, self.leg]
            .iter()
            .any(|v| !(v.is_finite() && *v >= 0.0 && *v <= 10.0))
        {
            return Err(invalid(
                "reset_noise",
                "`reset_noise` values must be in [0, 10]".into(),
            ));
        }
        Ok(())
    }
}
