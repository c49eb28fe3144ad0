//! The randomized task: random falls, a body that is not quite the model,
//! random ground, noisy sensing and late acting — every range in one struct,
//! [`Randomization`], every draw from the episode's seed ([`Episode::draw`]).
//! Definitions and the meaning of "recovered" on a slope: `docs/task.md`,
//! "The randomized task".

use crate::rng::Rng;
use crate::robot::Robot;
use crate::sim::Model;
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;

/// Every range the randomized task draws from. `[lo, hi]` pairs are uniform
/// intervals; scales multiply the model's own value.
/// In JSON a missing key takes its default, an unknown key is an error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Randomization {
    /// Roll of a start lying on the shell (rad; 0 is resting inverted).
    pub roll: [f64; 2],
    /// Roll rate of a start (rad/s).
    pub roll_rate: [f64; 2],
    /// Chance that a start lies on its side instead (roll near ±π/2, either side equally).
    pub side_probability: f64,
    /// Roll of a side start away from ±π/2 (rad).
    pub side_roll_offset: [f64; 2],
    /// Each hip's angle at the start (rad).
    pub hip: [f64; 2],
    /// Each knee's angle at the start (rad; 0 is straight).
    pub knee: [f64; 2],
    /// Height the robot is dropped from, above its lowest point touching the ground (m).
    pub drop_height_m: [f64; 2],
    /// Time it falls and settles, servos holding the start's leg angles, before
    /// the episode's clock starts at 0 (s).
    pub settle_s: f64,
    /// Scale of the shell's mass (and its inertia with it).
    pub shell_mass_scale: [f64; 2],
    /// Offset of the shell's centre of mass along each body axis (m).
    pub com_offset_m: [f64; 2],
    /// Scale of the hip servos' torque cap.
    pub hip_torque_cap_scale: [f64; 2],
    /// Scale of the hip servos' gains (stiffness and damping together).
    pub servo_gain_scale: [f64; 2],
    /// Scale of every leg joint's damping.
    pub joint_damping_scale: [f64; 2],
    /// Sliding friction coefficient of every robot–ground contact.
    pub friction: [f64; 2],
    /// Slope of the ground (degrees), made by tilting gravity.
    pub slope_deg: [f64; 2],
    /// Downhill direction of the slope, from the body's long axis (world x)
    /// towards world +y (degrees): 90 is downhill along +y, the rolling direction.
    pub slope_azimuth_deg: [f64; 2],
    /// Standard deviation of the noise on the observed roll φ (rad).
    pub roll_noise_rad: f64,
    /// Standard deviation of the noise on the observed roll rate φ̇, the gyro (rad/s).
    pub gyro_noise_rad_s: f64,
    /// Chance that an episode acts one control step late (each action is applied one step after it was chosen).
    pub latency_probability: f64,
}

impl Default for Randomization {
    fn default() -> Self {
        Randomization {
            roll: [-0.6, 0.6],
            roll_rate: [-0.5, 0.5],
            side_probability: 0.2,
            side_roll_offset: [-0.2, 0.2],
            hip: [-0.8, 0.8],
            knee: [0.0, 1.2],
            drop_height_m: [0.0, 0.05],
            settle_s: 0.5,
            shell_mass_scale: [0.8, 1.2],
            com_offset_m: [-0.02, 0.02],
            hip_torque_cap_scale: [0.8, 1.2],
            servo_gain_scale: [0.8, 1.2],
            joint_damping_scale: [0.7, 1.3],
            friction: [0.3, 1.2],
            slope_deg: [0.0, 10.0],
            slope_azimuth_deg: [0.0, 360.0],
            roll_noise_rad: 0.01,
            gyro_noise_rad_s: 0.05,
            latency_probability: 0.3,
        }
    }
}

impl Randomization {
    /// A one-line error unless every range is finite, ordered and physical.
    pub fn validate(&self) -> Result<(), String> {
        let ranges: [(&str, [f64; 2], f64, f64); 15] = [
            ("roll", self.roll, -4.0, 4.0),
            ("roll_rate", self.roll_rate, -20.0, 20.0),
            ("side_roll_offset", self.side_roll_offset, -1.0, 1.0),
            ("hip", self.hip, -1.6, 1.6),
            ("knee", self.knee, -0.2, 2.6),
            ("drop_height_m", self.drop_height_m, 0.0, 1.0),
            ("shell_mass_scale", self.shell_mass_scale, 0.1, 10.0),
            ("com_offset_m", self.com_offset_m, -0.1, 0.1),
            ("hip_torque_cap_scale", self.hip_torque_cap_scale, 0.1, 10.0),
            ("servo_gain_scale", self.servo_gain_scale, 0.1, 10.0),
            ("joint_damping_scale", self.joint_damping_scale, 0.0, 10.0),
            ("friction", self.friction, 0.01, 5.0),
            ("slope_deg", self.slope_deg, 0.0, 45.0),
            ("slope_azimuth_deg", self.slope_azimuth_deg, -360.0, 720.0),
            ("settle_s", [self.settle_s; 2], 0.0, 5.0),
        ];
        for (name, [lo, hi], min, max) in ranges {
            if !(lo.is_finite() && hi.is_finite() && min <= lo && lo <= hi && hi <= max) {
                return Err(format!(
                    "randomization {name} must be an interval [lo, hi] with {min} <= lo <= hi <= {max}, got [{lo}, {hi}]"
                ));
            }
        }
        for (name, p) in [
            ("side_probability", self.side_probability),
            ("latency_probability", self.latency_probability),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("randomization {name} must be in [0, 1], got {p}"));
            }
        }
        for (name, v) in [
            ("roll_noise_rad", self.roll_noise_rad),
            ("gyro_noise_rad_s", self.gyro_noise_rad_s),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(format!("randomization {name} must be in [0, 1], got {v}"));
            }
        }
        Ok(())
    }
}

impl Randomization {
    /// Reads ranges from the JSON object in file `path` (a missing key keeps
    /// its default, an unknown key is an error), checked by [`Randomization::validate`].
    pub fn from_file(path: &std::path::Path) -> crate::error::Result<Randomization> {
        let value = crate::files::read_json_object(
            path,
            "the randomization ranges",
            crate::files::MAX_CONFIG_BYTES,
        )?;
        let r: Randomization = serde_json::from_value(value).map_err(|e| {
            crate::error::Error::new(format!("{}: not randomization ranges: {e}", path.display()))
        })?;
        r.validate()
            .map_err(|e| crate::error::Error::new(format!("{}: {e}", path.display())))?;
        Ok(r)
    }
}

/// One episode's draw from a [`Randomization`]: everything that differs from the nominal task.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// Start roll (rad).
    pub roll: f64,
    /// Start roll rate (rad/s).
    pub roll_rate: f64,
    /// The start lies on its side.
    pub on_side: bool,
    /// Hip angles at the start (rad).
    pub hips: [f64; 4],
    /// Knee angles at the start (rad).
    pub knees: [f64; 4],
    /// Drop height (m).
    pub drop_height_m: f64,
    pub shell_mass_scale: f64,
    /// Shell centre-of-mass offset in the body frame (m).
    pub com_offset_m: [f64; 3],
    pub hip_torque_cap_scale: f64,
    pub servo_gain_scale: f64,
    pub joint_damping_scale: f64,
    pub friction: f64,
    /// Slope (rad).
    pub slope: f64,
    /// Downhill direction from world x towards +y (rad).
    pub slope_azimuth: f64,
    /// This episode acts one control step late.
    pub latency: bool,
}

impl Episode {
    /// The draw of episode seed `seed`: the same seed gives the same episode.
    pub fn draw(r: &Randomization, seed: u64) -> Episode {
        let mut rng = Rng::derive(seed, RANDOMIZED_STREAM);
        let mut u = |[lo, hi]: [f64; 2]| rng.range(lo, hi);
        let on_side_draw = u([0.0, 1.0]);
        let side_sign = if u([0.0, 1.0]) < 0.5 { -1.0 } else { 1.0 };
        let on_side = on_side_draw < r.side_probability;
        let roll = if on_side {
            side_sign * FRAC_PI_2 + u(r.side_roll_offset)
        } else {
            u(r.roll)
        };
        let roll_rate = u(r.roll_rate);
        let hips = [u(r.hip), u(r.hip), u(r.hip), u(r.hip)];
        let knees = [u(r.knee), u(r.knee), u(r.knee), u(r.knee)];
        Episode {
            roll,
            roll_rate,
            on_side,
            hips,
            knees,
            drop_height_m: u(r.drop_height_m),
            shell_mass_scale: u(r.shell_mass_scale),
            com_offset_m: [u(r.com_offset_m), u(r.com_offset_m), u(r.com_offset_m)],
            hip_torque_cap_scale: u(r.hip_torque_cap_scale),
            servo_gain_scale: u(r.servo_gain_scale),
            joint_damping_scale: u(r.joint_damping_scale),
            friction: u(r.friction),
            slope: u(r.slope_deg).to_radians(),
            slope_azimuth: u(r.slope_azimuth_deg).to_radians(),
            latency: u([0.0, 1.0]) < r.latency_probability,
        }
    }

    /// Gravity on this episode's ground, in the ground's frame (world z is
    /// the ground's normal): the nominal magnitude, tilted by the slope.
    pub fn gravity(&self, nominal: [f64; 3]) -> [f64; 3] {
        let g = nominal.iter().map(|v| v * v).sum::<f64>().sqrt();
        let (s, c) = self.slope.sin_cos();
        [
            g * s * self.slope_azimuth.cos(),
            g * s * self.slope_azimuth.sin(),
            -g * c,
        ]
    }

    /// Changes `model` (a fresh copy of the nominal one) into this episode's body and ground.
    pub fn apply(&self, model: &mut Model, robot: &Robot) {
        let b = robot.shell;
        model.body_mass_mut()[b] *= self.shell_mass_scale;
        for v in &mut model.body_inertia_mut()[3 * b..3 * b + 3] {
            *v *= self.shell_mass_scale;
        }
        for (v, d) in model.body_ipos_mut()[3 * b..3 * b + 3]
            .iter_mut()
            .zip(self.com_offset_m)
        {
            *v += d;
        }
        for &a in &robot.hip_act {
            for v in model.actuator_forcerange_mut(a) {
                *v *= self.hip_torque_cap_scale;
            }
            model.actuator_gainprm_mut(a)[0] *= self.servo_gain_scale;
            let bias = model.actuator_biasprm_mut(a);
            bias[1] *= self.servo_gain_scale;
            bias[2] *= self.servo_gain_scale;
        }
        for &d in robot.hip_dof.iter().chain(&robot.knee_dof) {
            model.dof_damping_mut()[d] *= self.joint_damping_scale;
        }
        // Every robot geom touches only the ground (and the ground only the
        // robot), so setting all of them sets the contact's coefficient
        // (MuJoCo takes the larger of the two geoms').
        for f in model.geom_friction_mut().chunks_exact_mut(3) {
            f[0] = self.friction;
        }
        let g = self.gravity(model.gravity());
        model.set_gravity(g);
    }
}

/// Index of the random stream an episode's draw comes from ([`Rng::derive`] of
/// the episode seed); the observation noise uses the next one.
pub const RANDOMIZED_STREAM: u64 = 0x005e_ed0f_fa11;
