//! The named parts of `mjcf/robot.xml` and the geometry measured from them.
//!
//! Everything above the simulator addresses the robot through [`Robot`], so a
//! model that lacks a part fails here, once, with the part's name.

use crate::sim::{Data, GeomKind, Model, ObjType, SimError};

pub mod contract;

pub use contract::LEGS;

/// Ids and addresses of the robot's parts, and its measured geometry.
#[derive(Debug, Clone)]
pub struct Robot {
    /// The shell body (carries the free joint).
    pub shell: usize,
    pub shell_geom: usize,
    pub floor_geom: usize,
    /// The terrain model's body (`env::terrain`: its height field, plane
    /// and spare geoms), if the model has one.
    pub terrain_body: Option<usize>,
    pub foot_geoms: [usize; 4],
    /// qpos address of the free joint (position xyz, quaternion wxyz).
    pub root_qpos: usize,
    /// qvel address of the free joint (linear xyz in world, angular xyz in body frame).
    pub root_dof: usize,
    pub hip_qpos: [usize; 4],
    pub hip_dof: [usize; 4],
    pub hip_act: [usize; 4],
    pub knee_qpos: [usize; 4],
    pub knee_dof: [usize; 4],
    pub knee_act: [usize; 4],
    /// Body ids of the thighs (the hip frames).
    pub thighs: [usize; 4],
    /// sensordata address of the body gyro (3 values, body frame).
    pub gyro: usize,
    /// sensordata address of each foot's touch sensor.
    pub foot_touch: [usize; 4],
    pub key_inverted: usize,
    pub key_standing: usize,
    /// Largest hip servo target (rad): action ±1 maps to ±this.
    pub hip_target_max: f64,
    /// The servo target range `[lo, hi]` of each motor (hips fl, fr, hl, hr,
    /// then knees): its joint's range within its actuator's control range,
    /// what the joints action mode (`env::ActionMode::Joints`) maps ±1 onto.
    pub joint_targets: [[f64; 2]; 8],
    /// Largest hip torque (N·m).
    pub hip_torque_max: f64,
    /// Hip-to-foot-centre distance with a straight knee (m).
    pub leg_length: f64,
    /// Arc radius of the shell's cross-section (m).
    pub arc_radius: f64,
    /// Roll angle at which the shell's edge (the chord end) touches the ground (rad).
    pub edge_angle: f64,
    /// Extent of the shell along its long axis (m).
    pub body_length: f64,
    /// Height of the shell frame's origin in `standing` after settling (m).
    pub standing_centre_z: f64,
    /// Ground to highest point of the shell in `standing` after settling (m).
    pub standing_height: f64,
}

impl Robot {
    /// Resolves every named part of the robot in `model` and measures its geometry.
    /// A model that breaks the [`contract`] fails with its first problem and
    /// the count of the others.
    pub fn new(model: &Model) -> Result<Robot, SimError> {
        let problems = contract::violations(model);
        if let Some(first) = problems.first() {
            return Err(SimError::Invalid(match problems.len() {
                1 => first.clone(),
                n => format!(
                    "{first} (and {} more problems with the robot contract: `shellflip inspect` lists them all)",
                    n - 1
                ),
            }));
        }
        let id = |kind, name: &str| model.require(kind, name);
        let per_leg = |kind, prefix: &str| -> Result<[usize; 4], SimError> {
            let mut out = [0; 4];
            for (o, leg) in out.iter_mut().zip(LEGS) {
                *o = id(kind, &format!("{prefix}_{leg}"))?;
            }
            Ok(out)
        };
        let shell = id(ObjType::Body, "shell")?;
        let root = id(ObjType::Joint, "root")?;
        let hips = per_leg(ObjType::Joint, "hip")?;
        let knees = per_leg(ObjType::Joint, "knee")?;
        let hip_act = per_leg(ObjType::Actuator, "hip")?;
        let gyro_sensor = id(ObjType::Sensor, "body_gyro")?;
        let touch = {
            let mut out = [0; 4];
            for (o, leg) in out.iter_mut().zip(LEGS) {
                *o = model
                    .sensor_span(id(ObjType::Sensor, &format!("foot_{leg}_touch"))?)
                    .0;
            }
            out
        };
        let shell_geom = id(ObjType::Geom, "shell")?;
        let GeomKind::Mesh(mesh) = model.geom(shell_geom).kind else {
            return Err(SimError::Missing {
                kind: "mesh geom",
                name: "shell".into(),
            });
        };
        // MuJoCo re-centres meshes on their own frame and stores that frame as
        // the geom's pos/quat: bring the vertices back into the shell's frame.
        let g = model.geom(shell_geom);
        let verts: Vec<[f64; 3]> = model
            .mesh_vertices(mesh)
            .iter()
            .map(|v| {
                let r = rotate(g.quat, [v[0] as f64, v[1] as f64, v[2] as f64]);
                [r[0] + g.pos[0], r[1] + g.pos[1], r[2] + g.pos[2]]
            })
            .collect();
        let arc_radius = verts.iter().map(|v| v[1].hypot(v[2])).fold(0.0, f64::max);
        let edge_angle = verts
            .iter()
            .map(|v| v[1].atan2(v[2]).abs())
            .fold(0.0, f64::max);
        let (xmin, xmax) = verts
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v[0]), b.max(v[0])));

        let knee_act = per_leg(ObjType::Actuator, "knee")?;
        let mut joint_targets = [[0.0; 2]; 8];
        for (k, (&j, &a)) in hips
            .iter()
            .chain(&knees)
            .zip(hip_act.iter().chain(&knee_act))
            .enumerate()
        {
            let (jr, cr) = (model.jnt_range(j), model.actuator_ctrlrange(a));
            joint_targets[k] = [jr[0].max(cr[0]), jr[1].min(cr[1])];
        }
        let hip_range = model.actuator_ctrlrange(hip_act[0]);
        let hip_force = model.actuator_forcerange(hip_act[0]);
        let mut robot = Robot {
            shell,
            shell_geom,
            floor_geom: id(ObjType::Geom, "floor")?,
            terrain_body: model.id(ObjType::Body, "terrain"),
            foot_geoms: per_leg(ObjType::Geom, "foot")?,
            root_qpos: model.jnt_qposadr(root),
            root_dof: model.jnt_dofadr(root),
            hip_qpos: hips.map(|j| model.jnt_qposadr(j)),
            hip_dof: hips.map(|j| model.jnt_dofadr(j)),
            hip_act,
            knee_qpos: knees.map(|j| model.jnt_qposadr(j)),
            knee_dof: knees.map(|j| model.jnt_dofadr(j)),
            knee_act,
            thighs: per_leg(ObjType::Body, "thigh")?,
            gyro: model.sensor_span(gyro_sensor).0,
            foot_touch: touch,
            key_inverted: id(ObjType::Key, "inverted")?,
            key_standing: id(ObjType::Key, "standing")?,
            hip_target_max: hip_range[1].min(-hip_range[0]),
            joint_targets,
            hip_torque_max: hip_force[1].min(-hip_force[0]),
            leg_length: 0.0,
            arc_radius,
            edge_angle,
            body_length: xmax - xmin,
            standing_centre_z: 0.0,
            standing_height: 0.0,
        };
        robot.measure_standing(model, &verts)?;
        Ok(robot)
    }

    /// Settles `standing` for 1 s with the servos at their zero targets and
    /// measures the centre height, the overall height and the leg length.
    fn measure_standing(&mut self, model: &Model, verts: &[[f64; 3]]) -> Result<(), SimError> {
        let mut data = Data::new(model)?;
        data.reset_keyframe(self.key_standing)?;
        data.forward()?;
        let hip = data.body_pos(self.thighs[0]);
        let foot = {
            let p = &data.geom_xpos()[3 * self.foot_geoms[0]..];
            [p[0], p[1], p[2]]
        };
        self.leg_length = (0..3)
            .map(|i| (hip[i] - foot[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        let steps = (1.0 / model.timestep()).round() as usize;
        for _ in 0..steps {
            data.step()?;
        }
        let p = data.body_pos(self.shell);
        let r = data.body_mat(self.shell);
        let top = verts
            .iter()
            .map(|v| p[2] + r[6] * v[0] + r[7] * v[1] + r[8] * v[2])
            .fold(f64::MIN, f64::max);
        self.standing_centre_z = p[2];
        self.standing_height = top;
        Ok(())
    }

    /// The rigid rolling-shell parameters of the `inverted` keyframe: distance of
    /// the centre of mass below the arc centre, and the moment of inertia about
    /// the contact line (the model behind the energy controller and `inspect`).
    pub fn rolling(&self, model: &Model) -> Result<Rolling, SimError> {
        let mut data = Data::new(model)?;
        data.reset_keyframe(self.key_inverted)?;
        data.forward()?;
        let com = &data.subtree_com()[3 * self.shell..3 * self.shell + 3];
        let centre = data.body_pos(self.shell);
        let contact = [com[0], centre[1], centre[2] - self.arc_radius];
        let (mass, inertia) = (model.body_mass(), model.body_inertia());
        let (xipos, ximat) = (data.xipos(), data.ximat());
        let mut i_contact = 0.0;
        for b in (1..model.nbody()).filter(|&b| model.body_root(b) == self.shell) {
            // Inertia about world x of body b: Σ_k R_xk² I_k, then the parallel axis.
            let r = &ximat[9 * b..9 * b + 9];
            let own: f64 = (0..3).map(|k| r[k] * r[k] * inertia[3 * b + k]).sum();
            let p = &xipos[3 * b..3 * b + 3];
            let dist2 = (p[1] - contact[1]).powi(2) + (p[2] - contact[2]).powi(2);
            i_contact += own + mass[b] * dist2;
        }
        Ok(Rolling {
            mass: self.mass(model),
            com_below_centre: centre[2] - com[2],
            inertia_contact: i_contact,
        })
    }

    /// The robot's mass as MuJoCo computed it (kg): every body of the
    /// shell's tree (a terrain model's ground is not the robot's).
    pub fn mass(&self, model: &Model) -> f64 {
        let mass = model.body_mass();
        (1..model.nbody())
            .filter(|&b| model.body_root(b) == self.shell)
            .map(|b| mass[b])
            .sum()
    }
}

/// Rotates `v` by the unit quaternion `q` (w, x, y, z).
pub fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [w, x, y, z] = q;
    // v + 2w(u×v) + 2u×(u×v), u = (x, y, z)
    let c1 = [
        y * v[2] - z * v[1],
        z * v[0] - x * v[2],
        x * v[1] - y * v[0],
    ];
    let c2 = [
        y * c1[2] - z * c1[1],
        z * c1[0] - x * c1[2],
        x * c1[1] - y * c1[0],
    ];
    [
        v[0] + 2.0 * (w * c1[0] + c2[0]),
        v[1] + 2.0 * (w * c1[1] + c2[1]),
        v[2] + 2.0 * (w * c1[2] + c2[2]),
    ]
}

/// The robot as a rigid shell rolling on its arc (the paper's Eqs. 4–15 with the
/// legs frozen): enough for the small-oscillation period and the rocking energy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rolling {
    /// Total mass (kg).
    pub mass: f64,
    /// Distance d of the centre of mass below the arc centre when inverted (m).
    pub com_below_centre: f64,
    /// Moment of inertia I_A about the contact line when inverted (kg m²).
    pub inertia_contact: f64,
}

/// Standard gravity (m/s²), as in the MJCF.
pub const GRAVITY: f64 = 9.81;

impl Rolling {
    /// Small-oscillation period 2π √(I_A / (M g d)) (s).
    pub fn period(&self) -> f64 {
        std::f64::consts::TAU
            * (self.inertia_contact / (self.mass * GRAVITY * self.com_below_centre)).sqrt()
    }

    /// Rocking energy above the inverted rest: ½ I_A φ̇² + M g d (1 − cos φ) (J).
    pub fn energy(&self, phi: f64, phi_dot: f64) -> f64 {
        0.5 * self.inertia_contact * phi_dot * phi_dot
            + self.mass * GRAVITY * self.com_below_centre * (1.0 - phi.cos())
    }
}
