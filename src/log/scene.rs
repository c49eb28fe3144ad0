//! The robot as a Foxglove `SceneUpdate`: one entity per body, built from the model's geoms.
//!
//! Each entity sits in the frame `{c}/<body>` that `/{c}/tf` moves, with
//! `frame_locked`, so Foxglove's 3D panel draws the robot moving with no set-up.
//! Capsules become a cylinder plus two end spheres; the shell mesh becomes a
//! triangle list; the floor plane a thin cube in the `world` frame.

use crate::robot::rotate;
use crate::sim::{GeomInfo, GeomKind, Model, ObjType};
use serde_json::{json, Value};

/// Name of the fixed frame every body transform is relative to.
pub const WORLD: &str = "world";

/// Side of the square drawn for an infinite plane (m).
const PLANE_SIDE_M: f64 = 10.0;
/// Thickness of the cube drawn for a plane (m).
const PLANE_THICKNESS_M: f64 = 0.002;

/// Frame name of body `body` in a log prefixed by `controller`.
pub fn frame(model: &Model, controller: &str, body: usize) -> String {
    if body == 0 {
        return WORLD.to_string();
    }
    let name = model.name(ObjType::Body, body);
    if name.is_empty() {
        format!("{controller}/body{body}")
    } else {
        format!("{controller}/{name}")
    }
}

fn vec3(v: [f64; 3]) -> Value {
    json!({"x": v[0], "y": v[1], "z": v[2]})
}

/// MuJoCo's wxyz quaternion as Foxglove's xyzw object.
fn quat(q: [f64; 4]) -> Value {
    json!({"x": q[1], "y": q[2], "z": q[3], "w": q[0]})
}

fn pose(pos: [f64; 3], q: [f64; 4]) -> Value {
    json!({"position": vec3(pos), "orientation": quat(q)})
}

fn color(rgba: [f32; 4]) -> Value {
    json!({"r": rgba[0] as f64, "g": rgba[1] as f64, "b": rgba[2] as f64, "a": rgba[3] as f64})
}

/// Primitives of one entity, by Foxglove field.
#[derive(Default)]
struct Primitives {
    cubes: Vec<Value>,
    spheres: Vec<Value>,
    cylinders: Vec<Value>,
    triangles: Vec<Value>,
}

impl Primitives {
    fn is_empty(&self) -> bool {
        self.cubes.is_empty()
            && self.spheres.is_empty()
            && self.cylinders.is_empty()
            && self.triangles.is_empty()
    }

    fn add(&mut self, model: &Model, g: &GeomInfo) {
        let c = color(g.rgba);
        let s = g.size;
        match g.kind {
            GeomKind::Sphere => self.spheres.push(json!({
                "pose": pose(g.pos, g.quat),
                "size": vec3([2.0 * s[0]; 3]),
                "color": c,
            })),
            GeomKind::Capsule | GeomKind::Cylinder => {
                self.cylinders.push(json!({
                    "pose": pose(g.pos, g.quat),
                    "size": vec3([2.0 * s[0], 2.0 * s[0], 2.0 * s[1]]),
                    "bottom_scale": 1.0,
                    "top_scale": 1.0,
                    "color": c,
                }));
                if g.kind == GeomKind::Capsule {
                    for end in [-1.0, 1.0] {
                        let d = rotate(g.quat, [0.0, 0.0, end * s[1]]);
                        let at = [g.pos[0] + d[0], g.pos[1] + d[1], g.pos[2] + d[2]];
                        self.spheres.push(json!({
                            "pose": pose(at, g.quat),
                            "size": vec3([2.0 * s[0]; 3]),
                            "color": c,
                        }));
                    }
                }
            }
            GeomKind::Box => self.cubes.push(json!({
                "pose": pose(g.pos, g.quat),
                "size": vec3([2.0 * s[0], 2.0 * s[1], 2.0 * s[2]]),
                "color": c,
            })),
            GeomKind::Plane => {
                let side = |half: f64| if half > 0.0 { 2.0 * half } else { PLANE_SIDE_M };
                let below = rotate(g.quat, [0.0, 0.0, -PLANE_THICKNESS_M / 2.0]);
                let at = [
                    g.pos[0] + below[0],
                    g.pos[1] + below[1],
                    g.pos[2] + below[2],
                ];
                self.cubes.push(json!({
                    "pose": pose(at, g.quat),
                    "size": vec3([side(s[0]), side(s[1]), PLANE_THICKNESS_M]),
                    "color": c,
                }));
            }
            GeomKind::Mesh(mesh) => {
                let points: Vec<Value> = model
                    .mesh_vertices(mesh)
                    .iter()
                    .map(|v| vec3([v[0] as f64, v[1] as f64, v[2] as f64]))
                    .collect();
                let indices: Vec<u32> = model.mesh_faces(mesh).iter().flatten().copied().collect();
                self.triangles.push(json!({
                    "pose": pose(g.pos, g.quat),
                    "points": points,
                    "color": c,
                    "colors": [],
                    "indices": indices,
                }));
            }
            GeomKind::Ellipsoid => self.spheres.push(json!({
                "pose": pose(g.pos, g.quat),
                "size": vec3([2.0 * s[0], 2.0 * s[1], 2.0 * s[2]]),
                "color": c,
            })),
            GeomKind::HField(hf) => self.triangles.push(height_field(model, hf, g, c)),
            GeomKind::Other => {}
        }
    }
}

/// Half the side of the square of a height field drawn, around the body's
/// origin (m): the ground the robot rolls on, not the whole field.
const FIELD_DRAWN_M: f64 = 2.5;

/// A height field as one triangle list (two triangles a cell), the part
/// within ±[`FIELD_DRAWN_M`] of its geom's centre.
fn height_field(model: &Model, hf: usize, g: &GeomInfo, c: Value) -> Value {
    let (rows, cols) = model.hfield_shape(hf);
    let [sx, sy, top, _] = model.hfield_size(hf);
    let data = model.hfield_data(hf);
    let at = |i: usize, n: usize, s: f64| -s + 2.0 * s * i as f64 / (n - 1).max(1) as f64;
    let keep = |i: usize, n: usize, s: f64| at(i, n, s).abs() <= FIELD_DRAWN_M;
    let (rs, cs): (Vec<usize>, Vec<usize>) = (
        (0..rows).filter(|&r| keep(r, rows, sy)).collect(),
        (0..cols).filter(|&c| keep(c, cols, sx)).collect(),
    );
    // Millimetres are enough to draw, and keep the message short.
    let mm = |v: f64| (v * 1e3).round() / 1e3;
    let points: Vec<Value> = rs
        .iter()
        .flat_map(|&r| cs.iter().map(move |&c| (r, c)))
        .map(|(r, c)| {
            vec3([
                mm(at(c, cols, sx)),
                mm(at(r, rows, sy)),
                mm(data[r * cols + c] as f64 * top),
            ])
        })
        .collect();
    let w = cs.len() as u32;
    let mut indices = Vec::new();
    for r in 0..rs.len().saturating_sub(1) as u32 {
        for c in 0..w.saturating_sub(1) {
            let v = r * w + c;
            indices.extend([v, v + 1, v + w, v + 1, v + w + 1, v + w]);
        }
    }
    json!({
        "pose": pose(g.pos, g.quat),
        "points": points,
        "color": c,
        "colors": [],
        "indices": indices,
    })
}

/// The entity drawing body `body`'s geoms, if it has any drawn.
fn entity(model: &Model, controller: &str, body: usize, p: Primitives) -> Option<Value> {
    if p.is_empty() {
        return None;
    }
    let zero = json!({"sec": 0, "nsec": 0});
    let frame_id = frame(model, controller, body);
    let id = if body == 0 {
        format!("{controller}/world")
    } else {
        frame_id.clone()
    };
    Some(json!({
        "timestamp": zero,
        "frame_id": frame_id,
        "id": id,
        "lifetime": zero,
        "frame_locked": true,
        "metadata": [],
        "arrows": [],
        "cubes": p.cubes,
        "spheres": p.spheres,
        "cylinders": p.cylinders,
        "lines": [],
        "triangles": p.triangles,
        "texts": [],
        "models": [],
    }))
}

/// The primitives of body `body`'s geoms that are drawn (not fully transparent).
fn primitives(model: &Model, body: usize) -> Primitives {
    let mut p = Primitives::default();
    for g in (0..model.ngeom()).map(|i| model.geom(i)) {
        if g.body == body && g.rgba[3] > 0.0 {
            p.add(model, &g);
        }
    }
    p
}

/// The `foxglove.SceneUpdate` drawing `model` with frames prefixed by `controller`.
pub fn scene_update(model: &Model, controller: &str) -> Value {
    let entities: Vec<Value> = (0..model.nbody())
        .filter_map(|body| entity(model, controller, body, primitives(model, body)))
        .collect();
    json!({"deletions": [], "entities": entities})
}

#[cfg(test)]
mod tests {
    use super::rotate;

    #[test]
    fn rotation_by_quarter_turn_about_x() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let v = rotate([h, h, 0.0, 0.0], [0.0, 0.0, 1.0]);
        assert!((v[0]).abs() < 1e-12 && (v[1] + 1.0).abs() < 1e-12 && v[2].abs() < 1e-12);
    }
}
