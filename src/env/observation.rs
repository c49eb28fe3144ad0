//! What the controller sees: the paper's state S = [x, ẋ, θ, θ̇, φ, φ̇] plus
//! the shell–ground contact force, read from the MuJoCo state ([`measure`]),
//! and the angle helpers the task and the learner share.

use crate::robot::Robot;
use crate::sim::{Data, SimError};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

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

/// The unit of each of [`OBS_FIELDS`].
pub const OBS_UNITS: [&str; OBS_DIM] = ["m", "m/s", "rad", "rad/s", "rad", "rad/s", "N"];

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

/// Reads the observation from the state in `d` (`x_dot` is left 0: it is a
/// rate over a control step, which the step fills in).
pub fn measure(robot: &Robot, d: &Data<'_>) -> Result<Observation, SimError> {
    let r = robot;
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
        let ground = |g: usize| {
            g == r.floor_geom || r.terrain_body.is_some_and(|b| d.model().geom_body(g) == b)
        };
        if (pair.0 == r.shell_geom && ground(pair.1)) || (pair.1 == r.shell_geom && ground(pair.0))
        {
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
