//! `shellflip inspect`: what the model is, as MuJoCo computed it.

use crate::env::{Env, EnvConfig};
use crate::error::Result;
use crate::robot::Robot;
use crate::sim::{Model, ObjType};
use serde::Serialize;
use std::path::PathBuf;

/// Arguments of `shellflip inspect`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The robot's MJCF file.
    pub mjcf: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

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
    let mut prev = env.reset_to(roll, 0.0, [0.0; 4])?;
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

/// Runs `shellflip inspect`.
pub fn run(args: Args) -> Result<()> {
    let model = Model::from_xml_file(&args.mjcf)?;
    let robot = Robot::new(&model)?;
    let r = report(&model, &robot)?;
    if args.json {
        crate::outln!("{}", serde_json::to_string_pretty(&r)?)?;
        return Ok(());
    }
    crate::outln!(
        "model            {} (MuJoCo {})",
        args.mjcf.display(),
        r.mujoco_version
    )?;
    crate::outln!("total mass       {:.3} kg", r.total_mass_kg)?;
    crate::outln!(
        "standing height  {:.3} m (ground to top of shell, settled)",
        r.standing_height_m
    )?;
    crate::outln!("body length      {:.3} m", r.body_length_m)?;
    crate::outln!("nq / nv / nu     {} / {} / {}", r.nq, r.nv, r.nu)?;
    crate::outln!("actuators")?;
    for a in &r.actuators {
        crate::outln!(
            "  {:<8} ctrl [{:+.2}, {:+.2}]  force [{:+.1}, {:+.1}]",
            a.name,
            a.ctrl_range[0],
            a.ctrl_range[1],
            a.force_range[0],
            a.force_range[1]
        )?;
    }
    crate::outln!("arc radius       {:.3} m", r.arc_radius_m)?;
    crate::outln!("edge angle       {:.1} deg", r.edge_angle_deg)?;
    crate::outln!("COM below centre {:.3} m (inverted)", r.com_below_centre_m)?;
    crate::outln!("I about contact  {:.3} kg m^2", r.inertia_contact_kgm2)?;
    crate::outln!(
        "rocking period   {:.2} s measured (5 deg release), {:.2} s rigid rolling-shell formula",
        r.period_measured_s,
        r.period_formula_s
    )?;
    Ok(())
}
