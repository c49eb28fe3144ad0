//! What the model is, as MuJoCo computes it: mass, size, joints, actuators,
//! the shell's geometry, its rocking period and the controller constants
//! derived from them (`shellflip inspect`).

use crate::control::energy::EnergyGains;
use crate::control::lqr::LqrGains;
use crate::control::pid::PidGains;
use crate::control::swing::SwingGains;
use crate::control::tuning::{measure_period, Tuning};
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
    /// What the controllers' constants scale with, and the constants.
    pub derived: Derived,
}

/// The classical controllers' constants derived from the model
/// ([`crate::control::tuning`]).
#[derive(Debug, Clone, Serialize)]
pub struct Derived {
    pub tuning: Tuning,
    pub pid: PidGains,
    pub lqr: LqrGains,
    pub energy: EnergyGains,
    /// The tail (kick angle, fold, push-up) of PID, LQR, energy and swing.
    pub finisher: FinisherInfo,
    /// `bangbang`'s debounce and tail.
    pub bangbang: SwingInfo,
}

/// A swing-up's debounce and tail, as `inspect` lists them.
#[derive(Debug, Clone, Serialize)]
pub struct SwingInfo {
    pub min_switch_s: f64,
    pub finisher: FinisherInfo,
}

/// The kick/fold/push-up tail's constants.
#[derive(Debug, Clone, Serialize)]
pub struct FinisherInfo {
    pub kick_at_rad: f64,
    pub upright_at_rad: f64,
    pub fold_hold_s: f64,
    pub push_rate_per_s: f64,
}

impl From<crate::control::finisher::FinisherGains> for FinisherInfo {
    fn from(f: crate::control::finisher::FinisherGains) -> FinisherInfo {
        FinisherInfo {
            kick_at_rad: f.kick_at,
            upright_at_rad: f.upright_at,
            fold_hold_s: f.fold_hold_s,
            push_rate_per_s: f.push_rate,
        }
    }
}

impl Derived {
    /// Every classical controller's constants for the robot measured as `t`.
    pub fn new(t: Tuning) -> Derived {
        let bangbang = SwingGains::bangbang(&t);
        Derived {
            pid: PidGains::tuned(&t),
            lqr: LqrGains::tuned(&t),
            energy: EnergyGains::tuned(&t),
            finisher: SwingGains::tuned(&t).finisher.into(),
            bangbang: SwingInfo {
                min_switch_s: bangbang.min_switch_s,
                finisher: bangbang.finisher.into(),
            },
            tuning: t,
        }
    }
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
    let period = measure_period(model, robot, 5f64.to_radians())?;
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
        period_measured_s: period,
        derived: Derived::new(Tuning::with_period(model, robot, period)?),
    })
}
