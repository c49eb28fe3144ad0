//! One control step, in named phases: [`Env::step`] checks the action, sets
//! the servo targets (with the randomized task's latency), runs the physics
//! substeps (push, instability, effort accounting), then observes, judges
//! "recovered" and the episode's end, and computes the reward.

use super::action::{actuate_joints, swing_in_joints, ActionMode, JOINTS};
use super::environment::Env;
use super::error::EnvError;
use super::observation::{measure, Observation};
use super::proprio::measure_proprio;
use super::recovered::holds_now;
use super::reward::{reward, Transition};

/// What happened in one control step besides the observation and reward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepInfo {
    /// Sim time at the end of the step (s).
    pub t: f64,
    /// The push acted during this step.
    pub pushing: bool,
    /// Physics went unstable (MuJoCo warning or non-finite state) in this step.
    pub unstable: bool,
    /// When the recovered criterion started to hold continuously (s), if it holds now.
    pub recovered_since: Option<f64>,
    /// Feet touching the ground now.
    pub feet_down: usize,
    /// Actuator energy of this step, ∫ Σ|τ·q̇| dt over every actuator (J).
    pub actuator_energy_j: f64,
    /// Largest |hip torque| of any hip servo during this step (N·m).
    pub peak_hip_torque_nm: f64,
}

/// The result of one control step, as Gymnasium's `step` returns it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    pub obs: Observation,
    pub reward: f64,
    /// Recovered: the episode ended in the goal (do not bootstrap past it).
    pub terminated: bool,
    /// Time limit or unstable physics (bootstrap through a time limit only).
    pub truncated: bool,
    pub info: StepInfo,
}

/// What the physics substeps of one control step did.
struct Physics {
    /// Sim time at the end of the step (s).
    t: f64,
    pushing: bool,
    unstable: bool,
    energy_j: f64,
    peak_hip_torque_nm: f64,
}

impl<'m> Env<'m> {
    /// Applies action `a` ∈ [−1, 1] (clipped) for one control period.
    ///
    /// `a` sets all four hip servo targets to `a·hip_target_max`; the servos'
    /// torque is capped at 40 N × leg length (see `docs/model.md`). Knees hold straight.
    /// In the joints mode this is [`Env::step_joints`] of
    /// [`super::swing_in_joints`]`(a)`, which commands the same targets.
    /// A MuJoCo error inside the step ends the episode: it is returned, and
    /// every later `step` is refused with [`EnvError::EpisodeOver`] until a reset.
    pub fn step(&mut self, a: f64) -> Result<Step, EnvError> {
        if !a.is_finite() {
            return Err(EnvError::NonFiniteAction(a));
        }
        if self.cfg.action == ActionMode::Joints {
            return self.step_joints(&swing_in_joints(a));
        }
        if self.over {
            return Err(EnvError::EpisodeOver);
        }
        let a = a.clamp(-1.0, 1.0);
        let applied = self.delay(a);
        self.actuate(applied);
        let change = (a - std::mem::replace(&mut self.last_action, a)).abs();
        self.last_joints = swing_in_joints(a);
        self.advance(change)
    }

    /// Applies the joints mode's action for one control period: eight servo
    /// targets in [−1, 1] (each clipped), hips fl, fr, hl, hr then knees,
    /// each mapped onto its motor's range ([`super::joint_target`]), through
    /// the same servos and torque caps as [`Env::step`]. Refused in the 1-D
    /// mode ([`EnvError::ActionSize`]).
    pub fn step_joints(&mut self, a: &[f64]) -> Result<Step, EnvError> {
        let expected = self.cfg.action.dim();
        if a.len() != expected {
            return Err(EnvError::ActionSize {
                got: a.len(),
                expected,
            });
        }
        if let Some(&bad) = a.iter().find(|v| !v.is_finite()) {
            return Err(EnvError::NonFiniteAction(bad));
        }
        if self.over {
            return Err(EnvError::EpisodeOver);
        }
        let mut act = [0.0; JOINTS];
        for (o, &v) in act.iter_mut().zip(a) {
            *o = v.clamp(-1.0, 1.0);
        }
        let applied = match self.episode {
            Some(ep) if ep.latency => std::mem::replace(&mut self.pending_joints, act),
            _ => act,
        };
        actuate_joints(self.data.ctrl_mut(), self.robot, &applied);
        // The largest change of any motor: |Δa| of the 1-D mode when the hips move together.
        let change = act
            .iter()
            .zip(&self.last_joints)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        self.last_joints = act;
        self.last_action = act[..4].iter().sum::<f64>() / 4.0;
        self.advance(change)
    }

    /// The rest of a step once the servo targets are set: the physics, then
    /// the observation, "recovered", the episode's end and the reward
    /// (`change`: the action's change since the last step, for the
    /// action-rate penalty).
    fn advance(&mut self, change: f64) -> Result<Step, EnvError> {
        let physics = self.simulate()?;
        if physics.unstable {
            // Keep the last good observation: no NaN leaves the environment.
            self.over = true;
            return Ok(Step {
                obs: self.seen,
                reward: 0.0,
                terminated: false,
                truncated: true,
                info: physics.info(None, 0),
            });
        }
        let prev = self.obs;
        let mut obs = measure(self.robot, &self.data)?;
        obs.x_dot = (obs.x - prev.x) / self.dt();
        self.obs = obs;
        self.true_proprio = measure_proprio(self.robot, &self.data, self.last_joints);
        let (terminated, truncated, feet_down) = self.judge(physics.t);
        let reward = reward(
            &self.cfg.reward,
            &Transition {
                prev: &prev,
                obs: &obs,
                action_change: change,
                terminated,
                rolling: &self.rolling,
                discount: self.cfg.reward.shaping_discount,
            },
            self.dt(),
        );
        self.seen = self.sense(obs);
        Ok(Step {
            obs: self.seen,
            reward,
            terminated,
            truncated,
            info: physics.info(self.recovered_since, feet_down),
        })
    }

    /// Latency: a late episode applies the action chosen one step before.
    fn delay(&mut self, a: f64) -> f64 {
        match self.episode {
            Some(ep) if ep.latency => std::mem::replace(&mut self.pending, a),
            _ => a,
        }
    }

    /// Actuation: every hip servo's target at `a·hip_target_max`, knees straight.
    fn actuate(&mut self, a: f64) {
        let r = self.robot;
        let target = a * r.hip_target_max;
        let ctrl = self.data.ctrl_mut();
        for &i in &r.hip_act {
            ctrl[i] = target;
        }
        for &i in &r.knee_act {
            ctrl[i] = 0.0;
        }
    }

    /// The physics substeps of one control period: the push, `mj_step`, the
    /// instability check, the actuator energy and peak hip torque. A MuJoCo
    /// error ends the episode.
    fn simulate(&mut self) -> Result<Physics, EnvError> {
        let r = self.robot;
        let mut pushing = false;
        let mut unstable = false;
        let mut energy = 0.0;
        let mut peak_torque: f64 = 0.0;
        let h = self.model.timestep();
        // Sim time kept here too: MuJoCo resets its state (clock included)
        // when it detects instability, so `data.time()` is then meaningless.
        let start = self.data.time();
        let mut done = 0;
        for _ in 0..self.substeps {
            let force = match self.cfg.push {
                Some(p) if p.active(self.data.time()) => {
                    pushing = true;
                    p.force_n
                }
                _ => 0.0,
            };
            self.data.xfrc_applied_mut()[6 * r.shell + 1] = force;
            if let Err(e) = self.data.step() {
                // MuJoCo stopped inside mj_step: the state is half-stepped
                // and must not be stepped again. The episode is over.
                self.over = true;
                return Err(e.into());
            }
            done += 1;
            if self.data.warning_count() != self.warnings || !self.data.is_finite() {
                unstable = true;
                break;
            }
            // Forces and velocities of the state the step started from.
            let (force, vel) = (self.data.actuator_force(), self.data.actuator_velocity());
            energy += h * force
                .iter()
                .zip(vel)
                .map(|(f, v)| (f * v).abs())
                .sum::<f64>();
            for &i in &r.hip_act {
                peak_torque = peak_torque.max(force[i].abs());
            }
        }
        let t = if unstable {
            start + done as f64 * self.model.timestep()
        } else {
            self.data.time()
        };
        Ok(Physics {
            t,
            pushing,
            unstable,
            energy_j: energy,
            peak_hip_torque_nm: peak_torque,
        })
    }

    /// "Recovered" and the episode's end at sim time `t`: the recovered clock
    /// (it holds from the end of the first control step it holds at), then
    /// terminated (held for `hold_s`) or truncated (time limit). Returns
    /// (terminated, truncated, feet down).
    fn judge(&mut self, t: f64) -> (bool, bool, usize) {
        let (upright, feet_down) = holds_now(&self.cfg.recovery, self.robot, &self.data);
        self.recovered_since = if upright {
            self.recovered_since.or(Some(t))
        } else {
            None
        };
        let terminated = self
            .recovered_since
            .is_some_and(|since| t - since >= self.cfg.recovery.hold_s - 1e-9);
        let truncated = !terminated && t >= self.cfg.time_limit_s - 1e-9;
        self.over = terminated || truncated;
        (terminated, truncated, feet_down)
    }
}

impl Physics {
    /// The step's info, with the recovered clock and the feet down.
    fn info(&self, recovered_since: Option<f64>, feet_down: usize) -> StepInfo {
        StepInfo {
            t: self.t,
            pushing: self.pushing,
            unstable: self.unstable,
            recovered_since,
            feet_down,
            actuator_energy_j: self.energy_j,
            peak_hip_torque_nm: self.peak_hip_torque_nm,
        }
    }
}
