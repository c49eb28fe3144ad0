//! Runs a controller through one episode and records what happened.
//!
//! A [`Trace`] is the one record of an episode: [`crate::metrics`] computes
//! Table 2 from it, [`crate::log`] writes it to MCAP and reads it back.

use crate::control::Controller;
use crate::env::terrain::Ground;
use crate::env::{ActionMode, Env, EnvError, Observation, Push, Start, Step, JOINTS};
use serde::{Deserialize, Serialize};

/// One control step: the observation the controller saw, what it did, what it got.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Sim time of the observation (s).
    pub t: f64,
    pub obs: Observation,
    /// Action in [−1, 1] (×40 N in the paper's units); in the joints mode the
    /// mean of the four hips' actions (what the hips do together).
    pub action: f64,
    /// The joints mode's action: the eight servo targets in [−1, 1] (hips
    /// fl, fr, hl, hr, then knees); `None` in the 1-D mode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<[f64; JOINTS]>,
    /// Reward received for this action.
    pub reward: f64,
    /// Actuator energy spent during this step, ∫ Σ|τ·q̇| dt (J; NaN in logs
    /// written before it was recorded).
    #[serde(default = "nan")]
    pub actuator_energy_j: f64,
    /// Largest |hip torque| during this step (N·m; NaN in older logs).
    #[serde(default = "nan")]
    pub peak_hip_torque_nm: f64,
}

/// NaN, for a field that older records do not have.
fn nan() -> f64 {
    f64::NAN
}

/// Something that happened at a point in sim time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Event {
    PushStart {
        t: f64,
        force_n: f64,
    },
    PushEnd {
        t: f64,
    },
    /// The episode terminated recovered at `t`; the hold window began at `since`.
    Recovered {
        t: f64,
        since: f64,
    },
    /// The time limit ended the episode.
    Truncated {
        t: f64,
    },
    /// Physics went unstable and ended the episode.
    Unstable {
        t: f64,
        detail: String,
    },
}

impl Event {
    pub fn t(&self) -> f64 {
        match self {
            Event::PushStart { t, .. }
            | Event::PushEnd { t }
            | Event::Recovered { t, .. }
            | Event::Truncated { t }
            | Event::Unstable { t, .. } => *t,
        }
    }
}

/// Everything recorded about one episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// Index of the episode in its batch.
    pub episode: usize,
    /// Seed its reset was drawn from.
    pub seed: u64,
    /// Roll angle at which the shell's edge touches the ground (rad), for `swing_periods`.
    pub edge_angle: f64,
    /// The push of this episode, if any.
    pub push: Option<Push>,
    pub samples: Vec<Sample>,
    pub events: Vec<Event>,
    /// World poses of every body at each sample, for drawing the robot: per
    /// sample `nbody × 7` values (position xyz, quaternion wxyz), body 0 the
    /// world. Empty unless the rollout was asked to record them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub poses: Vec<f64>,
    /// The terrain task's ground of this episode (`None` on the other tasks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground: Option<Ground>,
}

impl Trace {
    /// Start of the recovered hold window, if the episode recovered.
    pub fn recovered_since(&self) -> Option<f64> {
        self.events.iter().find_map(|e| match e {
            Event::Recovered { since, .. } => Some(*since),
            _ => None,
        })
    }

    /// The episode ended on unstable physics.
    pub fn unstable(&self) -> bool {
        self.events
            .iter()
            .any(|e| matches!(e, Event::Unstable { .. }))
    }
}

/// Builds the [`Trace`] of an episode from the steps of an [`Env`] as they
/// happen, whoever chooses the actions (a [`Controller`] in [`run_episode_with`],
/// a Python agent through the Gymnasium binding).
#[derive(Debug, Clone)]
pub struct Recorder {
    trace: Trace,
    /// Sim time of the observation the next action answers.
    t: f64,
    was_pushing: bool,
}

impl Recorder {
    /// Starts the trace of episode `episode`, reset from `seed`, on `env`
    /// (call right after the reset).
    pub fn new(env: &Env<'_>, episode: usize, seed: u64) -> Recorder {
        Recorder {
            trace: Trace {
                episode,
                seed,
                edge_angle: env.robot().edge_angle,
                push: env.config().push,
                samples: Vec::with_capacity(
                    (env.config().time_limit_s / env.dt()).ceil().min(1e5) as usize + 1,
                ),
                events: Vec::new(),
                poses: Vec::new(),
                ground: env.ground().cloned(),
            },
            t: env.data().time(),
            was_pushing: false,
        }
    }

    /// Records that `action` answered observation `obs` and `env` returned
    /// `step`; returns true when the step ended the episode (its end event is
    /// then recorded).
    pub fn record(&mut self, env: &Env<'_>, obs: Observation, action: f64, step: &Step) -> bool {
        self.record_action(env, obs, action, None, step)
    }

    /// [`Recorder::record`] of the joints mode's action `joints` (eight servo targets).
    pub fn record_joints(
        &mut self,
        env: &Env<'_>,
        obs: Observation,
        joints: &[f64; JOINTS],
        step: &Step,
    ) -> bool {
        let a = joints.map(|v| v.clamp(-1.0, 1.0));
        let hips = a[..4].iter().sum::<f64>() / 4.0;
        self.record_action(env, obs, hips, Some(a), step)
    }

    fn record_action(
        &mut self,
        env: &Env<'_>,
        obs: Observation,
        action: f64,
        joints: Option<[f64; JOINTS]>,
        step: &Step,
    ) -> bool {
        let trace = &mut self.trace;
        trace.samples.push(Sample {
            t: self.t,
            obs,
            action: action.clamp(-1.0, 1.0),
            joints,
            reward: step.reward,
            actuator_energy_j: step.info.actuator_energy_j,
            peak_hip_torque_nm: step.info.peak_hip_torque_nm,
        });
        if step.info.pushing != self.was_pushing {
            let push = env.config().push.expect("pushing without a push");
            trace.events.push(if step.info.pushing {
                Event::PushStart {
                    t: push.start_s,
                    force_n: push.force_n,
                }
            } else {
                Event::PushEnd {
                    t: push.start_s + push.duration_s,
                }
            });
            self.was_pushing = step.info.pushing;
        }
        let t = step.info.t;
        self.t = t;
        if step.info.unstable {
            let detail = env
                .data()
                .warnings()
                .iter()
                .map(|(n, c)| format!("{n}×{c}"))
                .collect::<Vec<_>>()
                .join(",");
            let detail = if detail.is_empty() {
                "non-finite state".to_string()
            } else {
                detail
            };
            trace.events.push(Event::Unstable { t, detail });
            return true;
        }
        if step.terminated {
            let since = step.info.recovered_since.unwrap_or(t);
            trace.events.push(Event::Recovered { t, since });
            return true;
        }
        if step.truncated {
            trace.events.push(Event::Truncated { t });
            return true;
        }
        false
    }

    /// The trace so far.
    pub fn trace(&self) -> &Trace {
        &self.trace
    }

    /// The trace's pose buffer, which [`run_episode_with`] fills.
    fn poses_mut(&mut self) -> &mut Vec<f64> {
        &mut self.trace.poses
    }

    /// The finished trace.
    pub fn into_trace(self) -> Trace {
        self.trace
    }
}

/// Runs `ctrl` on `env` for one episode from `seed`; with `record_poses` the
/// trace also holds every body's pose at each sample (for the 3D log).
pub fn run_episode_with(
    env: &mut Env<'_>,
    ctrl: &mut dyn Controller,
    episode: usize,
    seed: u64,
    record_poses: bool,
) -> Result<Trace, EnvError> {
    ctrl.reset();
    let mut obs = env.reset(Start::Seed(seed))?;
    let dt = env.dt();
    let mut rec = Recorder::new(env, episode, seed);
    let joints = env.action_mode() == ActionMode::Joints;
    loop {
        if joints {
            let action = ctrl.act_joints(env, &obs, dt);
            if record_poses {
                push_poses(env, rec.poses_mut());
            }
            let step = env.step_joints(&action)?;
            if rec.record_joints(env, obs, &action, &step) {
                return Ok(rec.into_trace());
            }
            obs = step.obs;
            continue;
        }
        let action = ctrl.act_in(env, &obs, dt);
        if record_poses {
            push_poses(env, rec.poses_mut());
        }
        let step = env.step(action)?;
        if rec.record(env, obs, action, &step) {
            return Ok(rec.into_trace());
        }
        obs = step.obs;
    }
}

/// [`run_episode_with`] without recording poses.
pub fn run_episode(
    env: &mut Env<'_>,
    ctrl: &mut dyn Controller,
    episode: usize,
    seed: u64,
) -> Result<Trace, EnvError> {
    run_episode_with(env, ctrl, episode, seed, false)
}

/// Appends the world pose of every body (at the sample's time).
fn push_poses(env: &Env<'_>, out: &mut Vec<f64>) {
    let d = env.data();
    for (p, q) in d.xpos().chunks_exact(3).zip(d.xquat().chunks_exact(4)) {
        out.extend_from_slice(p);
        out.extend_from_slice(q);
    }
}
