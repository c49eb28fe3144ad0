//! `shellflip inspect`: what the model is, as MuJoCo computed it
//! ([`crate::inspect`]), or every way it breaks the robot contract
//! ([`crate::robot::contract`]).

use crate::error::{Error, Result};
use crate::robot::{contract, Robot};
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
    let problems = contract::violations(&model);
    if !problems.is_empty() {
        if args.json {
            let v = serde_json::json!({ "contract_violations": problems });
            crate::outln!("{}", serde_json::to_string_pretty(&v)?)?;
        } else {
            for p in &problems {
                crate::outln!("{p}")?;
            }
        }
        let n = problems.len();
        let places = if n == 1 { "place" } else { "places" };
        return Err(Error::new(format!(
            "{} breaks the robot contract (docs/robot.md) in {n} {places}, listed on stdout; the first: {}",
            args.mjcf.display(),
            problems[0]
        )));
    }
    let robot = Robot::new(&model)?;
    let r = crate::inspect::report(&model, &robot)?;
    if args.json {
        crate::outln!("{}", serde_json::to_string_pretty(&r)?)?;
        return Ok(());
    }
    print_report(&args.mjcf, &r)
}

/// Prints the report as labelled lines, the actuators one per line.
fn print_report(mjcf: &std::path::Path, r: &crate::inspect::Report) -> Result<()> {
    let width = 17;
    let print = super::render::print_labelled;
    print(
        width,
        &[
            (
                "model",
                format!("{} (MuJoCo {})", mjcf.display(), r.mujoco_version),
            ),
            ("total mass", format!("{:.3} kg", r.total_mass_kg)),
            (
                "standing height",
                format!(
                    "{:.3} m (ground to top of shell, settled)",
                    r.standing_height_m
                ),
            ),
            ("body length", format!("{:.3} m", r.body_length_m)),
            ("nq / nv / nu", format!("{} / {} / {}", r.nq, r.nv, r.nu)),
        ],
    )?;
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
    print(
        width,
        &[
            ("arc radius", format!("{:.3} m", r.arc_radius_m)),
            ("edge angle", format!("{:.1} deg", r.edge_angle_deg)),
            (
                "COM below centre",
                format!("{:.3} m (inverted)", r.com_below_centre_m),
            ),
            (
                "I about contact",
                format!("{:.3} kg m^2", r.inertia_contact_kgm2),
            ),
            (
                "rocking period",
                format!(
                    "{:.2} s measured (5 deg release), {:.2} s rigid rolling-shell formula",
                    r.period_measured_s, r.period_formula_s
                ),
            ),
        ],
    )?;
    let d = &r.derived;
    let t = &d.tuning;
    let tail = |f: &crate::inspect::FinisherInfo| {
        format!(
            "kick at {:.2} rad, fold {:.2} s, push-up {:.2} /s",
            f.kick_at_rad, f.fold_hold_s, f.push_rate_per_s
        )
    };
    crate::outln!("derived constants (docs/robot.md)")?;
    print(
        width,
        &[
            (
                "  scales",
                format!(
                    "period {:.2} s (omega {:.3} rad/s), edge {:.3} rad, edge energy {:.2} J",
                    t.period_s,
                    t.omega(),
                    t.edge_angle,
                    t.edge_energy_j
                ),
            ),
            (
                "  tail",
                format!(
                    "{}; debounce {:.2} s",
                    tail(&d.finisher),
                    d.pid.min_switch_s
                ),
            ),
            (
                "  bangbang",
                format!(
                    "{}; debounce {:.2} s",
                    tail(&d.bangbang.finisher),
                    d.bangbang.min_switch_s
                ),
            ),
            (
                "  pid",
                format!(
                    "target amplitude {:.2} rad, ki {:.2}",
                    d.pid.target_amplitude, d.pid.ki
                ),
            ),
            (
                "  energy",
                format!(
                    "target {:.2} rad, k {:.2} /J",
                    d.energy.target_angle, d.energy.k
                ),
            ),
            ("  lqr", format!("margin {:.2} rad", d.lqr.margin)),
        ],
    )?;
    Ok(())
}
