//! What a real robot measures of itself, added to the observation of the
//! joints action mode: joint encoders, the IMU, the feet's contact switches
//! and the action it sent last ([`Proprio`], read by [`measure_proprio`]).

use super::action::{JOINTS, JOINT_NAMES};
use crate::robot::Robot;
use crate::sim::Data;
use serde::{Deserialize, Serialize};

/// Length of [`Proprio::to_array`].
pub const PROPRIO_DIM: usize = 3 * JOINTS + 3 + 3 + 4;

/// The joints mode's sensing, in [`Proprio::to_array`]'s order.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Proprio {
    /// Joint angles, hips fl, fr, hl, hr then knees (rad; 0 is the leg straight, down from the body).
    pub joint_pos: [f64; JOINTS],
    /// Joint angular velocities, same order (rad/s).
    pub joint_vel: [f64; JOINTS],
    /// Gravity's direction in the body frame (unit vector; (0, 0, −1) standing level, (0, 0, 1) lying inverted).
    pub gravity: [f64; 3],
    /// The body gyro: angular velocity in the body frame (rad/s); x is the roll rate φ̇.
    pub gyro: [f64; 3],
    /// Foot contacts fl, fr, hl, hr: 1 when the foot's touch sensor reads more than 1 mN, else 0.
    pub feet: [f64; 4],
    /// The action chosen at the previous control step (0 before the first), in [−1, 1].
    pub last_action: [f64; JOINTS],
}

/// The names of [`Proprio::to_array`]'s entries, in order.
pub fn proprio_fields() -> Vec<String> {
    let mut out = Vec::with_capacity(PROPRIO_DIM);
    out.extend(JOINT_NAMES.iter().map(|j| format!("{j}_angle")));
    out.extend(JOINT_NAMES.iter().map(|j| format!("{j}_vel")));
    out.extend(["gravity_x", "gravity_y", "gravity_z"].map(String::from));
    out.extend(["gyro_x", "gyro_y", "gyro_z"].map(String::from));
    out.extend(
        crate::robot::LEGS
            .iter()
            .map(|l| format!("foot_{l}_contact")),
    );
    out.extend(JOINT_NAMES.iter().map(|j| format!("last_{j}")));
    out
}

/// The unit of each of [`proprio_fields`], in order.
pub fn proprio_units() -> Vec<&'static str> {
    let mut out = Vec::with_capacity(PROPRIO_DIM);
    out.extend([["rad"; JOINTS], ["rad/s"; JOINTS]].concat());
    out.extend(["1"; 3]);
    out.extend(["rad/s"; 3]);
    out.extend(["1"; 4]);
    out.extend(["1"; JOINTS]);
    out
}

impl Proprio {
    /// The sensing as one vector: angles, velocities, gravity, gyro, contacts, last action.
    pub fn to_array(&self) -> [f64; PROPRIO_DIM] {
        let mut out = [0.0; PROPRIO_DIM];
        let parts: [&[f64]; 6] = [
            &self.joint_pos,
            &self.joint_vel,
            &self.gravity,
            &self.gyro,
            &self.feet,
            &self.last_action,
        ];
        let mut at = 0;
        for p in parts {
            out[at..at + p.len()].copy_from_slice(p);
            at += p.len();
        }
        out
    }
}

/// Reads the sensing from the state in `d`; `last_action` is the action
/// chosen at the previous step. Gravity's direction is the episode's gravity
/// (tilted on a randomized slope, as an accelerometer at rest reads it)
/// turned into the body frame.
pub fn measure_proprio(robot: &Robot, d: &Data<'_>, last_action: [f64; JOINTS]) -> Proprio {
    let r = robot;
    let (q, v, sens) = (d.qpos(), d.qvel(), d.sensordata());
    let mut p = Proprio {
        last_action,
        ..Proprio::default()
    };
    for (k, (&qa, &da)) in r
        .hip_qpos
        .iter()
        .chain(&r.knee_qpos)
        .zip(r.hip_dof.iter().chain(&r.knee_dof))
        .enumerate()
    {
        p.joint_pos[k] = q[qa];
        p.joint_vel[k] = v[da];
    }
    // Rᵀ·ĝ: the body-frame components of the unit gravity vector.
    let m = d.body_mat(r.shell);
    let g = d.physics_model().gravity();
    let norm = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2])
        .sqrt()
        .max(f64::MIN_POSITIVE);
    for (j, out) in p.gravity.iter_mut().enumerate() {
        *out = (m[j] * g[0] + m[3 + j] * g[1] + m[6 + j] * g[2]) / norm;
    }
    p.gyro.copy_from_slice(&sens[r.gyro..r.gyro + 3]);
    for (f, &a) in p.feet.iter_mut().zip(&r.foot_touch) {
        *f = f64::from(u8::from(sens[a] > super::recovered::FOOT_TOUCH_N));
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_and_units_name_every_entry() {
        assert_eq!(proprio_fields().len(), PROPRIO_DIM);
        assert_eq!(proprio_units().len(), PROPRIO_DIM);
        let p = Proprio {
            gyro: [1.0, 2.0, 3.0],
            ..Proprio::default()
        };
        let a = p.to_array();
        let at = proprio_fields().iter().position(|f| f == "gyro_y").unwrap();
        assert_eq!(a[at], 2.0);
    }
}
