//! Starting an episode: one way in, [`Env::reset`], from a [`Start`] that
//! says where the episode begins and on which model.

use super::action::JOINTS;
use super::environment::Env;
use super::observation::{measure, Observation};
use super::proprio::measure_proprio;
use super::randomized::{self, Episode, Randomization};
use super::terrain::{self, Ground};
use crate::rng::Rng;
use crate::robot::Robot;
use crate::sim::SimError;

/// A physical state of the robot (generalized positions and velocities), to
/// start episodes from states seen elsewhere ([`Start::Snapshot`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
}

/// Where an episode starts.
#[derive(Debug, Clone, Copy)]
pub enum Start<'a> {
    /// The task's own start drawn from the seed: on the nominal task
    /// `inverted` plus a small perturbation ([`super::ResetNoise`]), on the
    /// randomized task a random fall, body, ground and sensing
    /// ([`Episode::draw`]). What Gymnasium's `reset(seed)` is.
    Seed(u64),
    /// `inverted` rolled by `roll` (rad) at `roll_rate` (rad/s), with the
    /// hips at `legs` (rad), on the nominal model.
    Pose {
        roll: f64,
        roll_rate: f64,
        legs: [f64; 4],
    },
    /// The positions and velocities of a snapshot. With `world: Some(seed)`
    /// the task's world is drawn from `seed` (on the randomized task its body,
    /// ground, sensing and latency; no fall: the start is the snapshot's);
    /// with `None`, the nominal model.
    Snapshot {
        snapshot: &'a Snapshot,
        world: Option<u64>,
    },
    /// Keyframe `key` as it is (e.g. `standing`, for tests of the recovered
    /// criterion), on the nominal model.
    Keyframe(usize),
}

/// Largest roll of a [`Start::Pose`] (rad): half a turn either way.
pub const MAX_START_ROLL: f64 = std::f64::consts::PI;
/// Largest roll rate of a [`Start::Pose`] (rad/s).
pub const MAX_START_ROLL_RATE: f64 = 50.0;

/// A [`Start::Pose`] the episode can begin from: `roll` within
/// ±[`MAX_START_ROLL`], `roll_rate` within ±[`MAX_START_ROLL_RATE`], each
/// hip within the servo's range ±`hip_max` (all finite).
fn check_pose(roll: f64, roll_rate: f64, legs: [f64; 4], hip_max: f64) -> Result<(), SimError> {
    let within = |v: f64, max: f64| v.is_finite() && v.abs() <= max;
    if !within(roll, MAX_START_ROLL) {
        return Err(SimError::Invalid(format!(
            "start roll must be within ±{MAX_START_ROLL:.4} rad, got {roll}"
        )));
    }
    if !within(roll_rate, MAX_START_ROLL_RATE) {
        return Err(SimError::Invalid(format!(
            "start roll_rate must be within ±{MAX_START_ROLL_RATE} rad/s, got {roll_rate}"
        )));
    }
    if let Some(l) = legs.iter().find(|&&l| !within(l, hip_max)) {
        return Err(SimError::Invalid(format!(
            "start legs must be within the hips' range ±{hip_max} rad, got {l}"
        )));
    }
    Ok(())
}

impl<'m> Env<'m> {
    /// Starts an episode at time 0 from `start`: controls, forces, the
    /// recovered clock and the warning baseline reset, the first
    /// observation returned (as the controller sees it).
    pub fn reset(&mut self, start: Start<'_>) -> Result<Observation, SimError> {
        match start {
            Start::Seed(seed) => match self.cfg.randomization {
                Some(r) => self.fall(seed, &r),
                None => {
                    let noise = self.cfg.reset_noise;
                    let mut rng = Rng::new(seed);
                    let roll = rng.range(-noise.roll, noise.roll);
                    let roll_rate = rng.range(-noise.roll_rate, noise.roll_rate);
                    let mut legs = [0.0; 4];
                    for l in &mut legs {
                        *l = rng.range(-noise.leg, noise.leg);
                    }
                    self.nominal_world();
                    self.pose(roll, roll_rate, legs)?;
                    self.begin()
                }
            },
            Start::Pose {
                roll,
                roll_rate,
                legs,
            } => {
                check_pose(roll, roll_rate, legs, self.robot.hip_target_max)?;
                self.nominal_world();
                self.pose(roll, roll_rate, legs)?;
                self.begin()
            }
            Start::Snapshot { snapshot, world } => {
                match (world, self.cfg.randomization) {
                    (Some(seed), Some(r)) => {
                        self.randomized_world(seed, &r)?;
                    }
                    _ => self.nominal_world(),
                }
                self.data.reset_keyframe(self.robot.key_inverted)?;
                self.data.qpos_mut().copy_from_slice(&snapshot.qpos);
                self.data.qvel_mut().copy_from_slice(&snapshot.qvel);
                self.begin()
            }
            Start::Keyframe(key) => {
                self.nominal_world();
                self.data.reset_keyframe(key)?;
                self.begin()
            }
        }
    }

    /// The current physical state.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            qpos: self.data.qpos().to_vec(),
            qvel: self.data.qvel().to_vec(),
        }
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
        self.ground = other.ground.clone();
        self.noise = other.noise.clone();
        self.proprio_noise = other.proprio_noise.clone();
        self.seen = other.seen;
        self.pending = other.pending;
        self.last_action = other.last_action;
        self.true_proprio = other.true_proprio;
        self.seen_proprio = other.seen_proprio;
        self.pending_joints = other.pending_joints;
        self.last_joints = other.last_joints;
        Ok(())
    }

    /// The nominal model, no sensor noise, no latency.
    fn nominal_world(&mut self) {
        self.data.use_shared_model();
        self.episode = None;
        self.ground = None;
    }

    /// Draws the episode of `seed` from `r`, applies its body and ground to
    /// this environment's private model copy (re-copied from the nominal
    /// model first) and seeds its sensing noise; returns the draw.
    fn randomized_world(&mut self, seed: u64, r: &Randomization) -> Result<Episode, SimError> {
        let ep = Episode::draw(r, seed);
        let robot = self.robot;
        // The terrain task's ground, written into the same model copy.
        let ground = self
            .cfg
            .terrain
            .filter(|_| terrain::is_generated(self.model))
            .map(|t| Ground::draw(&t, seed));
        self.data.use_changed_model(|m| {
            ep.apply(m, robot);
            if let Some(g) = &ground {
                g.write(m);
            }
        })?;
        self.episode = Some(ep);
        self.ground = ground;
        self.noise = Rng::derive(seed, randomized::RANDOMIZED_STREAM + 1);
        self.proprio_noise = Rng::derive(seed, randomized::RANDOMIZED_STREAM + 2);
        Ok(ep)
    }

    /// A randomized episode: draws it from `seed` ([`Env::randomized_world`]),
    /// places the fall, and lets it settle.
    fn fall(&mut self, seed: u64, r: &Randomization) -> Result<Observation, SimError> {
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
        hold_legs(&mut self.data.ctrl_mut()[..], robot, &ep);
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
        self.pending_joints = [0.0; JOINTS];
        self.last_joints = [0.0; JOINTS];
        self.obs = measure(self.robot, &self.data)?;
        self.true_proprio = measure_proprio(self.robot, &self.data, self.last_joints);
        self.seen = self.sense(self.obs);
        Ok(self.seen)
    }
}

/// The servo targets that hold a fall's start leg angles while it settles.
fn hold_legs(ctrl: &mut [f64], robot: &Robot, ep: &Episode) {
    for (&i, &h) in robot.hip_act.iter().zip(&ep.hips) {
        ctrl[i] = h;
    }
    for (&i, &k) in robot.knee_act.iter().zip(&ep.knees) {
        ctrl[i] = k;
    }
}
