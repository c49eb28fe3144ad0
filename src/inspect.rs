//! What the model is, as MuJoCo computes it: mass, size, joints, actuators,
//! the shell's geometry and its rocking period (`shellflip inspect`).

use crate::env::{Env, EnvConfig, Start};
use crate::error::Result;
use crate::robot::Robot;
use crate::sim::{Model, ObjType};
use serde::Serialize;

/// One actuator as `inspect` lists it.
#[derive(Debug, Clone, Serialize)]
pub struct ActuatorInfo {
    pub name: String,
    pub ctrl_range: [f64; 2],
    pub force_range: [f64; 2],
}

/// The model's measured properties.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub mujoco_version: String,
    pub total_mass_kg: f64,
    pub standing_height_m: f64,
    pub body_length_m: f64,
    pub nq: usize,
    pub nv: usize,
    pub nu: usize,
    pub actuators: Vec<ActuatorInfo>,
    pub arc_radius_m: f64,
    pub edge_angle_deg: f64,
    /// Centre of mass below the arc centre when inverted (m).
    pub com_below_centre_m: f64,
    /// Moment of inertia about the contact line when inverted (kg m²).
    pub inertia_contact_kgm2: f64,
    /// 2π √(I_A / (M g d)): small rolling oscillation of a rigid shell.
    pub period_formula_s: f64,
    /// Measured by releasing the inverted robot from 5° with zero action.
    pub period_measured_s: f64,
}

/// Measures everything `inspect` prints.
pub fn report(model: &Model, robot: &Robot) -> Result<Report> {
    let actuators = (0..model.nu())
        .map(|i| ActuatorInfo {
            name: model.name(ObjType::Actuator, i),
            ctrl_range: model.actuator_ctrlrange(i),
            force_range: model.actuator_forcerange(i),
        })
        .collect();
    let rolling = robot.rolling(model)?;
    let (d, inertia, mass) = (
        rolling.com_below_centre,
        rolling.inertia_contact,
        rolling.mass,
    );
    Ok(Report {
        mujoco_version: crate::sim::mujoco_version(),
        total_mass_kg: mass,
        standing_height_m: robot.standing_height,
        body_length_m: robot.body_length,
        nq: model.nq(),
        nv: model.nv(),
        nu: model.nu(),
        actuators,
        arc_radius_m: robot.arc_radius,
        edge_angle_deg: robot.edge_angle.to_degrees(),
        com_below_centre_m: d,
        inertia_contact_kgm2: inertia,
        period_formula_s: rolling.period(),
        period_measured_s: measure_period(model, robot, 5f64.to_radians())?,
    })
}

/// Period of the free rocking (s): mean time between successive positive
/// peaks of φ after releasing the robot at `roll` with zero action.
pub fn measure_period(model: &Model, robot: &Robot, roll: f64) -> Result<f64> {
    let cfg = EnvConfig {
        time_limit_s: 15.0,
        ..EnvConfig::default()
    };
    let mut env = Env::new(model, robot, cfg)?;
    let mut prev = env.reset(Start::Pose {
        roll,
        roll_rate: 0.0,
        legs: [0.0; 4],
    })?;
    let mut peaks = Vec::new();
    loop {
        let step = env.step(0.0)?;
        // A peak: the rate turns from positive to non-positive with φ > 0.
        if prev.phi_dot > 0.0 && step.obs.phi_dot <= 0.0 && step.obs.phi > 0.0 {
            // Interpolate the zero of φ̇ within the step.
            let frac = prev.phi_dot / (prev.phi_dot - step.obs.phi_dot);
            peaks.push(step.info.t - env.dt() * (1.0 - frac));
        }
        prev = step.obs;
        if step.terminated || step.truncated {
            break;
        }
    }
    if peaks.len() < 2 {
        return Err(crate::error::Error::new(
            "the robot does not rock: fewer than two peaks of roll in 15 s",
        ));
    }
    Ok((peaks[peaks.len() - 1] - peaks[0]) / (peaks.len() - 1) as f64)
}
