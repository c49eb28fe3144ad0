//! `shellflip inspect`: what the model is, as MuJoCo computed it ([`crate::inspect`]).

use crate::error::Result;
use crate::robot::Robot;
use crate::sim::Model;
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

/// Runs `shellflip inspect`.
pub fn run(args: Args) -> Result<()> {
    let model = Model::from_xml_file(&args.mjcf)?;
    let robot = Robot::new(&model)?;
    let r = crate::inspect::report(&model, &robot)?;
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
