//! The robot contract: every named part, type and keyframe the code needs of an
//! MJCF (docs/robot.md), checked all at once so that `shellflip inspect`
//! lists every problem of a model, one line each.

use crate::sim::{GeomKind, Model, ObjType, SensorKind};

/// Leg names in model order: front-left, front-right, hind-left, hind-right.
pub const LEGS: [&str; 4] = ["fl", "fr", "hl", "hr"];

/// Smallest and largest physics timestep accepted (s): below, measuring the
/// model alone takes minutes of steps; above, contacts are not resolved.
pub const TIMESTEP_RANGE: (f64, f64) = (1e-4, 0.05);

/// Every way `model` breaks the contract, one line each, in the order of
/// docs/robot.md's table; empty when the model meets it.
pub fn violations(model: &Model) -> Vec<String> {
    let mut c = Check {
        model,
        out: Vec::new(),
    };
    let (lo, hi) = TIMESTEP_RANGE;
    let dt = model.timestep();
    if !(dt.is_finite() && (lo..=hi).contains(&dt)) {
        c.fail(format!(
            "the model's timestep {dt} s is outside [{lo}, {hi}] s"
        ));
    }
    let shell = c.need(ObjType::Body, "shell");
    if let Some(root) = c.need(ObjType::Joint, "root") {
        if !model.jnt_is_free(root) {
            c.fail("joint 'root' must be a free joint".into());
        } else if shell.is_some_and(|s| model.jnt_body(root) != s) {
            c.fail("joint 'root' must be the free joint of body 'shell'".into());
        }
    }
    if let Some(g) = c.need(ObjType::Geom, "shell") {
        let geom = model.geom(g);
        match geom.kind {
            GeomKind::Mesh(mesh) if model.mesh_vertices(mesh).len() < 3 => {
                c.fail("mesh of geom 'shell' has no vertices".into())
            }
            GeomKind::Mesh(_) => {}
            _ => c.fail("geom 'shell' must be a mesh (the shell's convex hull)".into()),
        }
        if shell.is_some_and(|s| geom.body != s) {
            c.fail("geom 'shell' must belong to body 'shell'".into());
        }
    }
    c.need(ObjType::Geom, "floor");
    let mut hip_ranges = Vec::new();
    for leg in LEGS {
        let thigh = c.need(ObjType::Body, &format!("thigh_{leg}"));
        for joint in ["hip", "knee"] {
            let name = format!("{joint}_{leg}");
            let j = c.need(ObjType::Joint, &name);
            if let Some(j) = j {
                c.long_axis_hinge(j, &name);
                if joint == "hip" && thigh.is_some_and(|t| model.jnt_body(j) != t) {
                    c.fail(format!("joint '{name}' must move body 'thigh_{leg}'"));
                }
            }
            if let Some(a) = c.need(ObjType::Actuator, &name) {
                let ranges = c.servo(a, &name, j);
                if joint == "hip" {
                    hip_ranges.extend(ranges);
                }
            }
        }
        c.need(ObjType::Geom, &format!("foot_{leg}"));
        let touch = format!("foot_{leg}_touch");
        if let Some(s) = c.need(ObjType::Sensor, &touch) {
            let dim = model.sensor_span(s).1;
            if model.sensor_kind(s) != SensorKind::Touch || dim != 1 {
                c.fail(format!(
                    "sensor '{touch}' must be a touch sensor (1 value), it is {}",
                    describe(model.sensor_kind(s), dim)
                ));
            }
        }
    }
    if hip_ranges.windows(2).any(|w| w[0] != w[1]) {
        c.fail("the four hip actuators must share one ctrl range and one force range".into());
    }
    if let Some(s) = c.need(ObjType::Sensor, "body_gyro") {
        let dim = model.sensor_span(s).1;
        if model.sensor_kind(s) != SensorKind::Gyro || dim != 3 {
            c.fail(format!(
                "sensor 'body_gyro' must be a gyro (3 values), it is {}",
                describe(model.sensor_kind(s), dim)
            ));
        }
    }
    c.need(ObjType::Key, "inverted");
    c.need(ObjType::Key, "standing");
    c.out
}

/// A sensor's type and size, as the contract's messages name them.
fn describe(kind: SensorKind, dim: usize) -> String {
    let what = match kind {
        SensorKind::Gyro => "a gyro",
        SensorKind::Touch => "a touch sensor",
        SensorKind::Other => "a sensor of another type",
    };
    let values = if dim == 1 { "value" } else { "values" };
    format!("{what} with {dim} {values}")
}

/// The problems found so far.
struct Check<'m> {
    model: &'m Model,
    out: Vec<String>,
}

impl Check<'_> {
    fn fail(&mut self, problem: String) {
        self.out.push(problem);
    }

    /// The id of the named part, or a "missing" line.
    fn need(&mut self, kind: ObjType, name: &str) -> Option<usize> {
        let id = self.model.id(kind, name);
        if id.is_none() {
            self.fail(format!("model has no {} named '{name}'", kind.noun()));
        }
        id
    }

    /// A leg joint: a hinge about the shell's long (x) axis, the axis the
    /// legs swing about.
    fn long_axis_hinge(&mut self, joint: usize, name: &str) {
        if !self.model.jnt_is_hinge(joint) {
            self.fail(format!("joint '{name}' must be a hinge"));
            return;
        }
        let [x, y, z] = self.model.jnt_axis(joint);
        if x.abs() < 0.999 * (x * x + y * y + z * z).sqrt() {
            self.fail(format!(
                "joint '{name}' must turn about the body's long (x) axis, its axis is ({x}, {y}, {z})"
            ));
        }
    }

    /// A position servo on `joint`: it drives that joint, with limited
    /// control and force ranges either side of 0. Returns its ranges.
    fn servo(&mut self, act: usize, name: &str, joint: Option<usize>) -> Option<[[f64; 2]; 2]> {
        let m = self.model;
        if joint.is_some() && m.actuator_joint(act) != joint {
            self.fail(format!("actuator '{name}' must drive joint '{name}'"));
        }
        let (ctrl, force) = (m.actuator_ctrlrange(act), m.actuator_forcerange(act));
        let around_zero =
            |r: [f64; 2]| r[0] < 0.0 && r[1] > 0.0 && r[0].is_finite() && r[1].is_finite();
        if !around_zero(ctrl) {
            self.fail(format!(
                "actuator '{name}' must have a limited ctrl range either side of 0 (its target in rad), it has [{}, {}]",
                ctrl[0], ctrl[1]
            ));
        }
        if !around_zero(force) {
            self.fail(format!(
                "actuator '{name}' must have a limited force range either side of 0 (its torque cap), it has [{}, {}]",
                force[0], force[1]
            ));
        }
        Some([ctrl, force])
    }
}
