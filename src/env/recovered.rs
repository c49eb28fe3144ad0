//! "Recovered" (`docs/task.md`): upright, on its feet, standing tall, still —
//! for a while. [`RecoveryCriterion`] holds the thresholds; [`holds_now`] checks
//! the instantaneous conditions, and the step keeps the clock of how long they
//! have held.

use super::error::invalid;
use crate::error::Result;
use crate::robot::Robot;
use crate::sim::Data;
use serde::{Deserialize, Serialize};

/// The thresholds of "recovered".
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

impl RecoveryCriterion {
    /// Finite, non-negative thresholds, at most 4 feet.
    pub(super) fn validate(&self) -> Result<()> {
        let non_negative = |v: f64| v.is_finite() && v >= 0.0;
        let in_range = non_negative(self.max_tilt)
            && self.min_height_frac.is_finite()
            && non_negative(self.max_angular_speed)
            && non_negative(self.hold_s)
            && self.min_feet <= 4;
        if !in_range {
            return Err(invalid(
                "recovery",
                "`recovery` criterion out of range (finite, non-negative, at most 4 feet)".into(),
            ));
        }
        Ok(())
    }
}

/// Height of the ground the robot stands on (m): 0, the plane's, on a model
/// without terrain; on a terrain model the mean height of the ground under
/// the feet that touch it (each foot's centre less its radius), so a robot
/// standing across two steps is measured from between them; 0 while no foot
/// touches (then "recovered" fails on its feet anyway).
fn ground_level(robot: &Robot, d: &Data<'_>) -> f64 {
    if robot.terrain_body.is_none() {
        return 0.0;
    }
    let sens = d.sensordata();
    let geom = d.geom_xpos();
    let model = d.model();
    let (sum, n) = robot
        .foot_touch
        .iter()
        .zip(&robot.foot_geoms)
        .filter(|(&t, _)| sens[t] > 1e-3)
        .map(|(_, &g)| geom[3 * g + 2] - model.geom(g).size[0])
        .fold((0.0, 0usize), |(s, n), z| (s + z, n + 1));
    if n == 0 {
        0.0
    } else {
        sum / n as f64
    }
}

/// A foot touches the ground when its touch sensor reads more than this (N).
pub const FOOT_TOUCH_N: f64 = 1e-3;

/// Whether the instantaneous recovered conditions of `c` hold in `d`, and the
/// number of feet touching the ground.
pub fn holds_now(c: &RecoveryCriterion, robot: &Robot, d: &Data<'_>) -> (bool, usize) {
    let r = robot;
    let sens = d.sensordata();
    let feet = r
        .foot_touch
        .iter()
        .filter(|&&a| sens[a] > FOOT_TOUCH_N)
        .count();
    let mat = d.body_mat(r.shell);
    let up_z = mat[8];
    let height = d.body_pos(r.shell)[2] - ground_level(robot, d);
    let w = &sens[r.gyro..r.gyro + 3];
    let speed = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    let ok = up_z >= c.max_tilt.cos()
        && feet >= c.min_feet
        && height >= c.min_height_frac * r.standing_centre_z
        && speed < c.max_angular_speed;
    (ok, feet)
}
