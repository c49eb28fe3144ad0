//! The recovery task: the robot lies on its shell and must end up standing.
//!
//! Shaped like a Gymnasium environment: [`Env::reset`] → [`Observation`],
//! [`Env::step`] → [`Step`]. One control step holds the action for
//! `physics_hz / control_hz` MuJoCo steps. Nothing is allocated per step.

pub mod randomized;

pub use randomized::{Episode, Randomization};

use crate::rng::Rng;
use crate::robot::{Robot, Rolling};
use crate::sim::{Data, Model, SimError};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;

/// Length of [`Observation::to_array`]: the paper's S plus the contact force.
pub const OBS_DIM: usize = 7;

/// The names of [`Observation::to_array`]'s entries, in order: the field names,
/// as the MCAP state messages and the Python module call them.
pub const OBS_FIELDS: [&str; OBS_DIM] = [
    "x",
    "x_dot",
    "theta",
    "theta_dot",
    "phi",
    "phi_dot",
    "contact_force",
];

/// The paper's state S = [x, ẋ, θ, θ̇, φ, φ̇] plus the shell–ground contact force f.
/// See `docs/model.md` for what each is on this robot.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Observation {
    /// Foot position: mean lateral offset of the feet from their hips, in the body frame (m).
    pub x: f64,
    /// Foot speed: rate of `x` over the last control step (m/s).
    pub x_dot: f64,
    /// Leg swing angle: mean hip angle (rad).
    pub theta: f64,
    /// Leg swing rate: mean hip angular velocity (rad/s).
    pub theta_dot: f64,
    /// Roll of the body about its long axis: 0 resting inverted, ±π upright (rad).
    pub phi: f64,
    /// Roll rate about the long axis, from the body gyro (rad/s).
    pub phi_dot: f64,
    /// Normal force between shell and ground (N).
    pub contact_force: f64,
}

impl Observation {
    /// The observation as the vector the networks see, in the order of the fields.
    pub fn to_array(&self) -> [f64; OBS_DIM] {
        [
            self.x,
            self.x_dot,
            self.theta,
            self.theta_dot,
            self.phi,
            self.phi_dot,
            self.contact_force,
        ]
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

/// The weights of the reward, one place for all of them.
///
/// Per control step: `r = −dt·(leg_angle·e² + angular_velocity·φ̇² + foot_position·x²)`
/// where `e` = [`leg_mount_angle`] is the angle of the legs' mounting
/// direction from world down (π when inverted, 0 standing), `x` the foot
/// position: the paper's three penalties. On recovery the
/// terminal step adds `recovery_bonus`. On top, a potential-based shaping term
/// (Ng, Harada & Russell 1999) `energy_shaping·(γ E(s′) − E(s))` on the rocking
/// energy E of [`crate::robot::Rolling`] pays for the work the legs pump into
/// the rocking; with γ = `shaping_discount` equal to the learner's discount it
/// leaves the best policy unchanged and only makes "swing in phase with the
/// roll" visible to learning. `action_rate` (0 by default) subtracts
/// `action_rate·|a_k − a_(k−1)|` per step, a price on chattering actions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RewardWeights {
    pub leg_angle: f64,
    pub angular_velocity: f64,
    pub foot_position: f64,
    pub recovery_bonus: f64,
    /// Weight of the energy shaping term (per joule of rocking energy).
    pub energy_shaping: f64,
    /// γ of the shaping term: the discount of the learner (DDPG's default).
    pub shaping_discount: f64,
    /// Weight of the action-rate penalty, per unit of |a_k − a_(k−1)| (0: none).
    #[serde(default)]
    pub action_rate: f64,
}

impl Default for RewardWeights {
    fn default() -> Self {
        RewardWeights {
            leg_angle: 1.0,
            angular_velocity: 0.05,
            foot_position: 0.5,
            recovery_bonus: 20.0,
            energy_shaping: 5.0,
            shaping_discount: 0.995,
            action_rate: 0.0,
        }
    }
}

/// "Recovered" (`docs/task.md`): upright, on its feet, standing tall, still — for a while.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RecoveryCriterion {
    /// Largest angle between body up and world up (rad).
    pub max_tilt: f64,
    /// Fewest feet touching the ground.
    pub min_feet: usize,
    /// Body centre at least this fraction of its height in `standing`.
    pub min_height_frac: f64,
    /// Largest body angular speed (rad/s).
    pub max_angular_speed: f64,
    /// How long all of the above must hold (s).
    pub hold_s: f64,
}

impl Default for RecoveryCriterion {
    fn default() -> Self {
        RecoveryCriterion {
            max_tilt: 20f64.to_radians(),
            min_feet: 3,
            min_height_frac: 0.8,
            max_angular_speed: 0.5,
            hold_s: 0.5,
        }
    }
}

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
}

/// The two tasks: `nominal` (one pose with tiny noise, flat ground, the exact
/// model; Table 2's task) and `randomized` (`docs/task.md`, "The randomized task").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    #[default]
    Nominal,
    Randomized,
}

impl Task {
    /// The name on the command line, in logs and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Task::Nominal => "nominal",
            Task::Randomized => "randomized",
        }
    }

    /// The environment of this task: the default config, with the default
    /// [`Randomization`] for `randomized`.
    pub fn config(self) -> EnvConfig {
        EnvConfig::default().with_task(self)
    }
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
        }
    }
}

/// Most physics steps per control step.
pub const MAX_SUBSTEPS: f64 = 10_000.0;
/// Largest push force accepted (N); far beyond what any controller survives.
pub const MAX_PUSH_N: f64 = 1e5;

impl EnvConfig {
    /// Which task this config is.
    pub fn task(&self) -> Task {
        if self.randomization.is_some() {
            Task::Randomized
        } else {
            Task::Nominal
        }
    }

    /// This config on `task`: keeps its randomization ranges if it has some
    /// and `task` is randomized, takes the defaults if it has none.
    pub fn with_task(self, task: Task) -> EnvConfig {
        EnvConfig {
            randomization: match task {
                Task::Nominal => None,
                Task::Randomized => Some(self.randomization.unwrap_or_default()),
            },
            ..self
        }
    }

    /// A one-line error unless every value is finite and in its range, for a
    /// model of physics timestep `timestep` (s): the control period must be at
    /// least one and at most [`MAX_SUBSTEPS`] physics steps, the time limit
    /// positive (infinite allowed), a push must start within the episode.
    pub fn validate(&self, timestep: f64) -> Result<(), String> {
        let bad = |what: String| Err(format!("invalid environment setting: {what}"));
        if !(self.control_hz.is_finite() && self.control_hz > 0.0) {
            return bad(format!(
                "control_hz must be positive, got {}",
                self.control_hz
            ));
        }
        let ratio = 1.0 / self.control_hz / timestep;
        if !(0.5..=MAX_SUBSTEPS).contains(&ratio) {
            return bad(format!(
                "control_hz {} needs {ratio:.3} physics steps of {timestep} s per control step; 1 to {MAX_SUBSTEPS} are possible",
                self.control_hz
            ));
        }
        // Infinite is allowed (benchmarks, open-ended stepping): nothing is
        // allocated in proportion to the time limit.
        if self.time_limit_s.is_nan() || self.time_limit_s <= 0.0 {
            return bad(format!(
                "time_limit_s must be positive, got {}",
                self.time_limit_s
            ));
        }
        let n = &self.reset_noise;
        if [n.roll, n.roll_rate, n.leg]
            .iter()
            .any(|v| !(v.is_finite() && *v >= 0.0 && *v <= 10.0))
        {
            return bad("reset_noise values must be in [0, 10]".into());
        }
        if let Some(p) = self.push {
            p.validate(self.time_limit_s)
                .map_err(|e| format!("invalid environment setting: {e}"))?;
        }
        let w = &self.reward;
        if [
            w.leg_angle,
            w.angular_velocity,
            w.foot_position,
            w.recovery_bonus,
            w.energy_shaping,
            w.shaping_discount,
            w.action_rate,
        ]
        .iter()
        .any(|v| !v.is_finite())
        {
            return bad("reward weights must be finite".into());
        }
        let c = &self.recovery;
        let non_negative = |v: f64| v.is_finite() && v >= 0.0;
        let in_range = non_negative(c.max_tilt)
            && c.min_height_frac.is_finite()
            && non_negative(c.max_angular_speed)
            && non_negative(c.hold_s)
            && c.min_feet <= 4;
        if !in_range {
            return bad(
                "recovery criterion out of range (finite, non-negative, at most 4 feet)".into(),
            );
        }
        if let Some(r) = &self.randomization {
            r.validate().or_else(bad)?;
        }
        Ok(())
    }
}

impl Push {
    /// A one-line error unless the push is finite, at most [`MAX_PUSH_N`],
    /// and starts within an episode of `time_limit_s`.
    pub fn validate(&self, time_limit_s: f64) -> Result<(), String> {
        if !(self.force_n.is_finite() && self.force_n.abs() <= MAX_PUSH_N) {
            return Err(format!(
                "push force must be finite and at most {MAX_PUSH_N} N, got {}",
                self.force_n
            ));
        }
        if !(self.start_s.is_finite() && self.start_s >= 0.0 && self.start_s < time_limit_s) {
            return Err(format!(
                "a push at {} s never acts: episodes end at {time_limit_s} s",
                self.start_s
            ));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(format!(
                "push duration must be positive, got {}",
                self.duration_s
            ));
        }
        Ok(())
    }
}

/// Why `step` refused to run.
#[derive(Debug, Clone, PartialEq)]
pub enum EnvError {
    /// The action was NaN or infinite; the state is unchanged.
    NonFiniteAction(f64),
    /// `step` after the episode ended, or before `reset`.
    EpisodeOver,
    /// MuJoCo failed inside the step; the episode is over (call `reset`).
    Sim(SimError),
}

impl fmt::Display for EnvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EnvError::NonFiniteAction(a) => write!(f, "action must be finite, got {a}"),
            EnvError::EpisodeOver => {
                write!(f, "step called on an episode that is over; call reset")
            }
            EnvError::Sim(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for EnvError {}

impl From<EnvError> for crate::error::Error {
    fn from(e: EnvError) -> Self {
        crate::error::Error::new(e.to_string())
    }
}

impl From<SimError> for EnvError {
    fn from(e: SimError) -> Self {
        EnvError::Sim(e)
    }
}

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

/// A physical state of the robot (generalized positions and velocities), to
/// start episodes from states seen elsewhere ([`Env::reset_to_snapshot`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
}

/// The recovery environment. Owns one `Data`; many `Env`s may share a `Model`.
pub struct Env<'m> {
    model: &'m Model,
    robot: &'m Robot,
    rolling: Rolling,
    data: Data<'m>,
    cfg: EnvConfig,
    substeps: usize,
    obs: Observation,
    recovered_since: Option<f64>,
    over: bool,
    warnings: u64,
    /// The randomized task's draw for this episode (`None`: nominal).
    episode: Option<Episode>,
    /// The observation noise of this episode (randomized task).
    noise: Rng,
    /// The observation as the controller sees it: `obs` plus sensor noise.
    seen: Observation,
    /// The action chosen last step, applied this step when the episode acts late.
    pending: f64,
    /// The action chosen last step (0 before the first), for the action-rate penalty.
    last_action: f64,
}

impl<'m> Env<'m> {
    /// An environment on `model`, whose parts `robot` names.
    pub fn new(model: &'m Model, robot: &'m Robot, cfg: EnvConfig) -> Result<Env<'m>, SimError> {
        cfg.validate(model.timestep()).map_err(SimError::Invalid)?;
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
            noise: Rng::new(0),
            seen: Observation::default(),
            pending: 0.0,
            last_action: 0.0,
        })
    }

    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// Changes the push for the next episodes (tolerance search, push studies).
    pub fn set_push(&mut self, push: Option<Push>) {
        self.cfg.push = push;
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

    /// Starts an episode from `seed`: on the nominal task `inverted` plus a
    /// small perturbation, on the randomized task a random fall, body, ground
    /// and sensing ([`Episode::draw`]).
    pub fn reset(&mut self, seed: u64) -> Result<Observation, SimError> {
        if let Some(r) = self.cfg.randomization {
            return self.reset_randomized(seed, &r);
        }
        let noise = self.cfg.reset_noise;
        let mut rng = Rng::new(seed);
        let roll = rng.range(-noise.roll, noise.roll);
        let roll_rate = rng.range(-noise.roll_rate, noise.roll_rate);
        let mut legs = [0.0; 4];
        for l in &mut legs {
            *l = rng.range(-noise.leg, noise.leg);
        }
        self.reset_to(roll, roll_rate, legs)
    }

    /// Starts an episode from `inverted` rolled by `roll` (rad) at `roll_rate`
    /// (rad/s), with the hips at `legs` (rad), with the nominal model.
    pub fn reset_to(
        &mut self,
        roll: f64,
        roll_rate: f64,
        legs: [f64; 4],
    ) -> Result<Observation, SimError> {
        self.nominal_world();
        self.pose(roll, roll_rate, legs)?;
        self.begin()
    }

    /// The nominal model, no sensor noise, no latency.
    fn nominal_world(&mut self) {
        self.data.use_shared_model();
        self.episode = None;
    }

    /// Draws the episode of `seed` from `r`, applies its body and ground to
    /// this environment's private model copy (re-copied from the nominal
    /// model first) and seeds its sensing noise; returns the draw.
    fn randomized_world(&mut self, seed: u64, r: &Randomization) -> Result<Episode, SimError> {
        let ep = Episode::draw(r, seed);
        let robot = self.robot;
        self.data.use_changed_model(|m| ep.apply(m, robot))?;
        self.episode = Some(ep);
        self.noise = Rng::derive(seed, randomized::RANDOMIZED_STREAM + 1);
        Ok(ep)
    }

    /// A randomized episode: draws it from `seed`, applies its body and
    /// ground to this environment's private model copy (re-copied from the
    /// nominal model first), places the fall, and lets it settle.
    fn reset_randomized(&mut self, seed: u64, r: &Randomization) -> Result<Observation, SimError> {
        let ep = self.randomized_world(seed, r)?;
        let robot = self.robot;
        self.pose(ep.roll, ep.roll_rate, ep.hips)?;
        for (&a, &k) in robot.knee_qpos.iter().zip(&ep.knees) {
            self.data.qpos_mut()[a] = k;
        }
        // Lift it out of the ground (a side start's legs, a bent knee), then drop it.
        self.data.forward()?;
        let depth = (0..self.data.ncon())
            .map(|i| self.data.contact(i))
            .try_fold(0.0, |m: f64, c| c.map(|c| m.max(-c.dist)))?;
        self.data.qpos_mut()[robot.root_qpos + 2] += depth + ep.drop_height_m;
        {
            let ctrl = self.data.ctrl_mut();
            for (&i, &h) in robot.hip_act.iter().zip(&ep.hips) {
                ctrl[i] = h;
            }
            for (&i, &k) in robot.knee_act.iter().zip(&ep.knees) {
                ctrl[i] = k;
            }
        }
        // Unstable settling leaves the warning count above this baseline,
        // so the first step ends the episode as unstable.
        let baseline = self.data.warning_count();
        let steps = (r.settle_s / self.model.timestep()).round() as usize;
        for _ in 0..steps {
            self.data.step()?;
            if self.data.warning_count() != baseline || !self.data.is_finite() {
                break;
            }
        }
        self.data.set_time(0.0);
        self.begin()?;
        self.warnings = baseline;
        Ok(self.seen)
    }

    /// Sets `inverted` rolled by `roll` at `roll_rate` with the hips at `legs`.
    fn pose(&mut self, roll: f64, roll_rate: f64, legs: [f64; 4]) -> Result<(), SimError> {
        let r = self.robot;
        self.data.reset_keyframe(r.key_inverted)?;
        {
            let q = self.data.qpos_mut();
            // Roll about world x, rolling without slip on the arc: the centre
            // moves by −R·roll along y.
            let (c, s) = ((roll / 2.0).cos(), (roll / 2.0).sin());
            let q0 = [
                q[r.root_qpos + 3],
                q[r.root_qpos + 4],
                q[r.root_qpos + 5],
                q[r.root_qpos + 6],
            ];
            // (c, s, 0, 0) ⊗ q0
            q[r.root_qpos + 3] = c * q0[0] - s * q0[1];
            q[r.root_qpos + 4] = c * q0[1] + s * q0[0];
            q[r.root_qpos + 5] = c * q0[2] - s * q0[3];
            q[r.root_qpos + 6] = c * q0[3] + s * q0[2];
            q[r.root_qpos + 1] -= r.arc_radius * roll;
            for (&a, &l) in r.hip_qpos.iter().zip(&legs) {
                q[a] = l;
            }
        }
        {
            // The free joint's angular velocity is in the body frame, whose x
            // axis is world x when inverted.
            let v = self.data.qvel_mut();
            v[r.root_dof + 3] = roll_rate;
            v[r.root_dof + 1] = -r.arc_radius * roll_rate;
        }
        Ok(())
    }

    /// The current physical state.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            qpos: self.data.qpos().to_vec(),
            qvel: self.data.qvel().to_vec(),
        }
    }

    /// Starts an episode (at time 0, everything else reset) from the positions
    /// and velocities of `snap`, with the nominal model.
    pub fn reset_to_snapshot(&mut self, snap: &Snapshot) -> Result<Observation, SimError> {
        self.nominal_world();
        self.snapshot_start(snap)
    }

    /// [`Env::reset_to_snapshot`] on this environment's task: on the
    /// randomized task the body, ground, sensing and latency are drawn from
    /// `seed` (the start is the snapshot's, without a drop); on the nominal
    /// task the same as `reset_to_snapshot`.
    pub fn reset_to_snapshot_seeded(
        &mut self,
        snap: &Snapshot,
        seed: u64,
    ) -> Result<Observation, SimError> {
        match self.cfg.randomization {
            Some(r) => {
                self.randomized_world(seed, &r)?;
                self.snapshot_start(snap)
            }
            None => self.reset_to_snapshot(snap),
        }
    }

    /// Starts at time 0 from `snap`'s positions and velocities, with the model in use.
    fn snapshot_start(&mut self, snap: &Snapshot) -> Result<Observation, SimError> {
        self.data.reset_keyframe(self.robot.key_inverted)?;
        self.data.qpos_mut().copy_from_slice(&snap.qpos);
        self.data.qvel_mut().copy_from_slice(&snap.qvel);
        self.begin()
    }

    /// Makes this environment an exact copy of `other`'s episode so far: the
    /// full MuJoCo state (`mj_copyData`), the last observation, the recovered
    /// clock and the warning baseline, and the randomized task's episode
    /// (its model, sensor noise and latency). Both must share one model. The
    /// configuration (push, time limit) stays this environment's own, so a
    /// planner can look ahead from a live episode without its future push.
    pub fn copy_state_from(&mut self, other: &Env<'_>) -> Result<(), SimError> {
        self.data.copy_from(&other.data)?;
        self.obs = other.obs;
        self.recovered_since = other.recovered_since;
        self.over = other.over;
        self.warnings = other.warnings;
        self.episode = other.episode;
        self.noise = other.noise.clone();
        self.seen = other.seen;
        self.pending = other.pending;
        self.last_action = other.last_action;
        Ok(())
    }

    /// Starts an episode from keyframe `key` as it is (e.g. `standing`, for tests
    /// of the recovered criterion), with the nominal model.
    pub fn reset_keyframe(&mut self, key: usize) -> Result<Observation, SimError> {
        self.nominal_world();
        self.data.reset_keyframe(key)?;
        self.begin()
    }

    /// Zeroes controls and forces and computes the first observation.
    fn begin(&mut self) -> Result<Observation, SimError> {
        self.data.ctrl_mut().fill(0.0);
        self.data.xfrc_applied_mut().fill(0.0);
        self.data.forward()?;
        self.recovered_since = None;
        self.over = false;
        self.warnings = self.data.warning_count();
        self.pending = 0.0;
        self.last_action = 0.0;
        self.obs = self.measure()?;
        self.seen = self.sense(self.obs);
        Ok(self.seen)
    }

    /// What the controller sees of `obs`: the randomized task adds Gaussian
    /// noise to the roll and to the gyro's roll rate.
    fn sense(&mut self, obs: Observation) -> Observation {
        match (self.episode, self.cfg.randomization) {
            (Some(_), Some(r)) => Observation {
                phi: obs.phi + r.roll_noise_rad * self.noise.normal(),
                phi_dot: obs.phi_dot + r.gyro_noise_rad_s * self.noise.normal(),
                ..obs
            },
            _ => obs,
        }
    }

    /// Applies action `a` ∈ [−1, 1] (clipped) for one control period.
    ///
    /// `a` sets all four hip servo targets to `a·hip_target_max`; the servos'
    /// torque is capped at 40 N × leg length (see `docs/model.md`). Knees hold straight.
    /// A MuJoCo error inside the step ends the episode: it is returned, and
    /// every later `step` is refused with [`EnvError::EpisodeOver`] until a reset.
    pub fn step(&mut self, a: f64) -> Result<Step, EnvError> {
        if !a.is_finite() {
            return Err(EnvError::NonFiniteAction(a));
        }
        if self.over {
            return Err(EnvError::EpisodeOver);
        }
        let r = self.robot;
        let a = a.clamp(-1.0, 1.0);
        // A late episode applies the action chosen one step before.
        let applied = match self.episode {
            Some(ep) if ep.latency => std::mem::replace(&mut self.pending, a),
            _ => a,
        };
        let target = applied * r.hip_target_max;
        {
            let ctrl = self.data.ctrl_mut();
            for &i in &r.hip_act {
                ctrl[i] = target;
            }
            for &i in &r.knee_act {
                ctrl[i] = 0.0;
            }
        }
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
        if unstable {
            // Keep the last good observation: no NaN leaves the environment.
            self.over = true;
            return Ok(Step {
                obs: self.seen,
                reward: 0.0,
                terminated: false,
                truncated: true,
                info: StepInfo {
                    t,
                    pushing,
                    unstable: true,
                    recovered_since: None,
                    feet_down: 0,
                    actuator_energy_j: energy,
                    peak_hip_torque_nm: peak_torque,
                },
            });
        }
        let prev = self.obs;
        let mut obs = self.measure()?;
        obs.x_dot = (obs.x - prev.x) / self.dt();
        self.obs = obs;

        let (upright, feet_down) = self.recovered_now();
        // The criterion holds from the end of the first control step it holds at.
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
        let change = (a - std::mem::replace(&mut self.last_action, a)).abs();
        let reward = self.reward(&prev, &obs) - self.cfg.reward.action_rate * change
            + if terminated {
                self.cfg.reward.recovery_bonus
            } else {
                0.0
            };
        self.seen = self.sense(obs);
        Ok(Step {
            obs: self.seen,
            reward,
            terminated,
            truncated,
            info: StepInfo {
                t,
                pushing,
                unstable: false,
                recovered_since: self.recovered_since,
                feet_down,
                actuator_energy_j: energy,
                peak_hip_torque_nm: peak_torque,
            },
        })
    }

    /// Per-step reward of [`RewardWeights`] for the step from `prev` to `obs`.
    fn reward(&self, prev: &Observation, obs: &Observation) -> f64 {
        let w = &self.cfg.reward;
        let e = leg_mount_angle(obs.phi);
        let penalty = w.leg_angle * e * e
            + w.angular_velocity * obs.phi_dot.powi(2)
            + w.foot_position * obs.x.powi(2);
        let shaping = w.shaping_discount * self.rolling.energy(obs.phi, obs.phi_dot)
            - self.rolling.energy(prev.phi, prev.phi_dot);
        -self.dt() * penalty + w.energy_shaping * shaping
    }

    /// Whether the instantaneous recovered conditions hold, and the feet down.
    fn recovered_now(&self) -> (bool, usize) {
        let r = self.robot;
        let c = &self.cfg.recovery;
        let d = &self.data;
        let sens = d.sensordata();
        let feet = r.foot_touch.iter().filter(|&&a| sens[a] > 1e-3).count();
        let mat = d.body_mat(r.shell);
        let up_z = mat[8];
        let height = d.body_pos(r.shell)[2];
        let w = &sens[r.gyro..r.gyro + 3];
        let speed = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        let ok = up_z >= c.max_tilt.cos()
            && feet >= c.min_feet
            && height >= c.min_height_frac * r.standing_centre_z
            && speed < c.max_angular_speed;
        (ok, feet)
    }

    /// Reads the observation from the current state (`x_dot` is filled by `step`).
    fn measure(&self) -> Result<Observation, SimError> {
        let r = self.robot;
        let d = &self.data;
        let q = d.qpos();
        let v = d.qvel();
        let mat = d.body_mat(r.shell);
        // Body z axis (the dome's direction) in world: third column.
        let (uy, uz) = (mat[5], mat[8]);
        let phi = uy.atan2(-uz);
        let sens = d.sensordata();
        let phi_dot = sens[r.gyro];
        let theta = r.hip_qpos.iter().map(|&a| q[a]).sum::<f64>() / 4.0;
        let theta_dot = r.hip_dof.iter().map(|&a| v[a]).sum::<f64>() / 4.0;
        // Foot offset from its hip along the body's y axis (second column).
        let geom = d.geom_xpos();
        let mut x = 0.0;
        for (&foot, &thigh) in r.foot_geoms.iter().zip(&r.thighs) {
            let hip = d.body_pos(thigh);
            let f = &geom[3 * foot..3 * foot + 3];
            x += (f[0] - hip[0]) * mat[1] + (f[1] - hip[1]) * mat[4] + (f[2] - hip[2]) * mat[7];
        }
        x /= 4.0;
        let mut force = 0.0;
        for i in 0..d.ncon() {
            let c = d.contact(i)?;
            let pair = (c.geom1, c.geom2);
            if pair == (r.shell_geom, r.floor_geom) || pair == (r.floor_geom, r.shell_geom) {
                force += c.normal_force;
            }
        }
        Ok(Observation {
            x,
            x_dot: 0.0,
            theta,
            theta_dot,
            phi,
            phi_dot,
            contact_force: force,
        })
    }
}

/// Angle of the legs' mounting direction (the body's "down", the direction
/// straight legs point) from world down (rad, in [0, π]): π lying inverted,
/// 0 standing. The hip angle is left out on purpose: measured with it, legs
/// swung downhill would shorten the angle and be rewarded for propping the
/// body on the ground — the opposite of what flips it.
pub fn leg_mount_angle(phi: f64) -> f64 {
    PI - wrap_pi(phi).abs()
}

/// Wraps an angle into (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obs_fields_name_the_entries_of_to_array() {
        let obs = Observation {
            x: 1.0,
            x_dot: 2.0,
            theta: 3.0,
            theta_dot: 4.0,
            phi: 5.0,
            phi_dot: 6.0,
            contact_force: 7.0,
        };
        let json = serde_json::to_value(obs).unwrap();
        assert_eq!(json.as_object().unwrap().len(), OBS_DIM);
        for (name, value) in OBS_FIELDS.iter().zip(obs.to_array()) {
            assert_eq!(json[name], value, "{name}");
        }
    }
}
