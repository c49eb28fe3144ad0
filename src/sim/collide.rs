//! Our own contact test of a convex mesh (the shell) against a height field
//! (rough ground), in place of MuJoCo 2.2.2's.
//!
//! MuJoCo tests a mesh against one triangular prism per height field cell
//! under the mesh's bounding box, each with a convex (MPR) search over the
//! mesh's vertices: about 120 searches a physics step for the shell, which made
//! rough ground the slowest ground by far. A height field is a surface
//! `z = h(x, y)`, piecewise linear on MuJoCo's own triangulation, and the
//! shell is convex (MuJoCo collides a mesh's convex hull), so contact comes
//! in two kinds, each a direct test:
//!
//! - a hull vertex below the surface: its depth along the normal of the cell
//!   triangle under it;
//! - a field vertex inside the hull: its depth below the hull face it is
//!   nearest to leave through, along that face's normal.
//!
//! A field vertex counts only where it rises above the mean of its row and
//! column neighbours (a crest, a ridge, a peak): where the field is flat, a
//! slope or a hollow, the hull rests on its own vertices, which the first
//! test finds. An edge of the hull crossing an edge of the field between
//! their vertices is not a contact until a vertex of either goes in. On the
//! shell (radius R = 0.55 m, 10 cm cells) that lets a ridge under it sink at
//! most R − √(R² − (0.05 m)²) ≈ 2.3 mm before it is caught, about the depth
//! soft contacts rest at. Of the contacts found, three are kept ([`KEEP`]),
//! by the rule of MuJoCo's own plane for a mesh: the deepest, then the
//! deepest of those at least [`APART`] × the hull's radius from it. On a
//! flat field the shell then rocks as on the floor; keeping four, spread as
//! far apart as they go, or every contact (up to 50), made it more damped.
//!
//! This file is the geometry alone; `super::contact_table` puts it in MuJoCo's
//! table of collision functions for the (height field, mesh) pair, once per
//! process; every other pair stays MuJoCo's.

/// A contact found: signed distance (negative: penetration), midpoint
/// between the two surfaces, and normal from the height field to the mesh,
/// all in the height field's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Found {
    pub dist: f64,
    pub pos: [f64; 3],
    pub normal: [f64; 3],
}

/// A height field in its own frame: `nrow` × `ncol` vertices over
/// ±`size[0]` in x (columns) and ±`size[1]` in y (rows), a stored value `v`
/// standing at height `v · size[2]`.
pub(crate) struct Field<'a> {
    pub heights: &'a [f32],
    pub nrow: usize,
    pub ncol: usize,
    pub size: [f64; 4],
}

impl Field<'_> {
    fn step(&self) -> (f64, f64) {
        (
            2.0 * self.size[0] / (self.ncol - 1) as f64,
            2.0 * self.size[1] / (self.nrow - 1) as f64,
        )
    }

    fn at(&self, r: usize, c: usize) -> f64 {
        f64::from(self.heights[r * self.ncol + c]) * self.size[2]
    }

    /// Whether the vertex at row `r`, column `c` stands above the mean of
    /// its neighbours along the rows and columns (those the field has).
    fn rises(&self, r: usize, c: usize) -> bool {
        let (mut sum, mut n) = (0.0, 0.0);
        let mut add = |rr: usize, cc: usize| {
            sum += self.at(rr, cc);
            n += 1.0;
        };
        if r > 0 {
            add(r - 1, c);
        }
        if r + 1 < self.nrow {
            add(r + 1, c);
        }
        if c > 0 {
            add(r, c - 1);
        }
        if c + 1 < self.ncol {
            add(r, c + 1);
        }
        n > 0.0 && self.at(r, c) > sum / n + 1e-9
    }

    /// The vertex at row `r`, column `c`.
    fn vertex(&self, r: usize, c: usize) -> [f64; 3] {
        let (dx, dy) = self.step();
        [
            dx * c as f64 - self.size[0],
            dy * r as f64 - self.size[1],
            self.at(r, c),
        ]
    }

    /// The surface's height at (x, y) and its slope (∂h/∂x, ∂h/∂y) there,
    /// on MuJoCo's triangulation (each cell cut along its diagonal from
    /// (r, c) to (r + 1, c + 1)); `None` outside the field.
    fn gradient(&self, x: f64, y: f64) -> Option<(f64, [f64; 2])> {
        let (dx, dy) = self.step();
        let (fc, fr) = ((x + self.size[0]) / dx, (y + self.size[1]) / dy);
        let (cells_x, cells_y) = ((self.ncol - 1) as f64, (self.nrow - 1) as f64);
        if !(0.0..=cells_x).contains(&fc) || !(0.0..=cells_y).contains(&fr) {
            return None;
        }
        // fc, fr ≥ 0 here: truncation is floor.
        let (c, r) = (
            (fc as usize).min(self.ncol - 2),
            (fr as usize).min(self.nrow - 2),
        );
        let (u, w) = (fc - c as f64, fr - r as f64);
        let (h00, h01, h10, h11) = (
            self.at(r, c),
            self.at(r + 1, c),
            self.at(r, c + 1),
            self.at(r + 1, c + 1),
        );
        // The triangle holding (r + 1, c) when w ≥ u, else the one holding (r, c + 1).
        let (gx, gy) = if w >= u {
            (h11 - h01, h01 - h00)
        } else {
            (h10 - h00, h11 - h10)
        };
        Some((h00 + u * gx + w * gy, [gx / dx, gy / dy]))
    }

    /// The surface's height at (x, y) and its unit normal there ([`Field::gradient`]).
    #[cfg(test)]
    fn surface(&self, x: f64, y: f64) -> Option<(f64, [f64; 3])> {
        let (h, [gx, gy]) = self.gradient(x, y)?;
        let norm = (gx * gx + gy * gy + 1.0).sqrt();
        Some((h, [-gx / norm, -gy / norm, 1.0 / norm]))
    }

    /// A point `v` closer to the surface than `margin` along the normal of
    /// the cell triangle under it: (signed distance, normal); the normal's
    /// square root is only taken for such points.
    fn below(&self, v: [f64; 3], margin: f64) -> Option<(f64, [f64; 3])> {
        let (h, g) = self.gradient(v[0], v[1])?;
        let (above, g2) = (v[2] - h, g[0] * g[0] + g[1] * g[1]);
        if above >= 0.0 && (margin <= 0.0 || above * above >= margin * margin * (1.0 + g2)) {
            return None;
        }
        let norm = (g2 + 1.0).sqrt();
        let n = [-g[0] / norm, -g[1] / norm, 1.0 / norm];
        let dist = n[2] * above;
        (dist < margin).then_some((dist, n))
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// A convex hull in its own frame: its vertices, its distinct face planes
/// `n·v ≤ d` (n outward, unit) and its bounding box.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Hull {
    verts: Vec<[f64; 3]>,
    planes: Vec<([f64; 3], f64)>,
    lo: [f64; 3],
    hi: [f64; 3],
    /// The largest distance of a vertex from the vertices' mean.
    radius: f64,
}

impl Hull {
    /// The hull of vertices `verts` with triangles `faces` (indices into
    /// `verts`): coplanar triangles (a flat end cap, the two halves of a
    /// quad) make one plane.
    pub fn new(verts: Vec<[f64; 3]>, faces: &[[usize; 3]]) -> Hull {
        let n = verts.len().max(1) as f64;
        let centre = verts
            .iter()
            .fold([0.0; 3], |s, v| [s[0] + v[0], s[1] + v[1], s[2] + v[2]])
            .map(|s| s / n);
        let mut planes: Vec<([f64; 3], f64)> = Vec::new();
        for &[a, b, c] in faces {
            let n = cross(sub(verts[b], verts[a]), sub(verts[c], verts[a]));
            let len = dot(n, n).sqrt();
            if len <= 1e-12 {
                continue;
            }
            let mut n = n.map(|x| x / len);
            let mut d = dot(n, verts[a]);
            if dot(n, centre) > d {
                (n, d) = (n.map(|x| -x), -d);
            }
            let same = |&(m, e): &([f64; 3], f64)| dot(m, n) > 1.0 - 1e-9 && (e - d).abs() < 1e-9;
            if !planes.iter().any(same) {
                planes.push((n, d));
            }
        }
        let (lo, hi) = verts.iter().fold(
            ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
            |(lo, hi), v| {
                (
                    std::array::from_fn(|i| lo[i].min(v[i])),
                    std::array::from_fn(|i| hi[i].max(v[i])),
                )
            },
        );
        let radius = verts
            .iter()
            .map(|&v| {
                let d = sub(v, centre);
                dot(d, d).sqrt()
            })
            .fold(0.0, f64::max);
        Hull {
            verts,
            planes,
            lo,
            hi,
            radius,
        }
    }

    /// The plane `p` is nearest to leave the hull through and its `n·p − d`
    /// (negative inside), or `None` when `p` is farther out than `margin`.
    /// `hint`: the plane the previous point was outside of, checked first
    /// (neighbouring points mostly are outside the same one), updated.
    fn exit(&self, p: [f64; 3], margin: f64, hint: &mut usize) -> Option<([f64; 3], f64)> {
        if (0..3).any(|i| p[i] < self.lo[i] - margin || p[i] > self.hi[i] + margin) {
            return None;
        }
        let (n, d) = *self.planes.get(*hint)?;
        if dot(n, p) - d >= margin {
            return None;
        }
        let mut best = (f64::NEG_INFINITY, [0.0; 3]);
        for (i, &(n, d)) in self.planes.iter().enumerate() {
            let s = dot(n, p) - d;
            if s >= margin {
                *hint = i;
                return None;
            }
            if s > best.0 {
                best = (s, n);
            }
        }
        Some((best.1, best.0))
    }
}

/// Where a hull is in the field's frame: `p = rot · v + pos` (`rot` row-major).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pose {
    pub rot: [f64; 9],
    pub pos: [f64; 3],
}

impl Pose {
    fn apply(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rot;
        [
            r[0] * v[0] + r[1] * v[1] + r[2] * v[2] + self.pos[0],
            r[3] * v[0] + r[4] * v[1] + r[5] * v[2] + self.pos[1],
            r[6] * v[0] + r[7] * v[1] + r[8] * v[2] + self.pos[2],
        ]
    }
    fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rot;
        [
            r[0] * v[0] + r[1] * v[1] + r[2] * v[2],
            r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
            r[6] * v[0] + r[7] * v[1] + r[8] * v[2],
        ]
    }
    /// The inverse: field frame → hull frame.
    fn invert(&self, p: [f64; 3]) -> [f64; 3] {
        let (r, q) = (&self.rot, sub(p, self.pos));
        [
            r[0] * q[0] + r[3] * q[1] + r[6] * q[2],
            r[1] * q[0] + r[4] * q[1] + r[7] * q[2],
            r[2] * q[0] + r[5] * q[1] + r[8] * q[2],
        ]
    }
}

/// The contacts of `hull` at `pose` with `field`, in the field's frame:
/// of every contact closer than `margin`, [`KEEP`] of them ([`keep`]),
/// written to `out` (cleared first).
pub(crate) fn contacts(
    field: &Field<'_>,
    hull: &Hull,
    pose: &Pose,
    margin: f64,
    out: &mut Vec<Found>,
) {
    out.clear();
    // The hull in the field's frame, and its box.
    let verts: Vec<[f64; 3]> = hull.verts.iter().map(|&v| pose.apply(v)).collect();
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for v in &verts {
        for i in 0..3 {
            lo[i] = lo[i].min(v[i]);
            hi[i] = hi[i].max(v[i]);
        }
    }
    let (dx, dy) = field.step();
    // The field's vertices under the box (and its margin), and the cells
    // around them.
    let range = |lo: f64, hi: f64, half: f64, step: f64, n: usize, grow: f64| {
        let first = ((lo - margin + half) / step - grow).ceil().max(0.0) as usize;
        let last = ((hi + margin + half) / step + grow)
            .floor()
            .min((n - 1) as f64);
        first..(last + 1.0).max(0.0) as usize
    };
    let cells = (
        range(lo[0], hi[0], field.size[0], dx, field.ncol, 1.0),
        range(lo[1], hi[1], field.size[1], dy, field.nrow, 1.0),
    );
    // No hull vertex above the highest of them can be below the surface
    // (nor, with no margin, closer to it than the margin).
    let top = cells
        .1
        .clone()
        .flat_map(|r| cells.0.clone().map(move |c| (r, c)))
        .map(|(r, c)| field.at(r, c))
        .fold(f64::NEG_INFINITY, f64::max);
    // Hull vertices below the surface.
    for &v in verts.iter().filter(|v| margin > 0.0 || v[2] < top) {
        if let Some((dist, n)) = field.below(v, margin) {
            let half = dist / 2.0;
            out.push(Found {
                dist,
                pos: [v[0] - n[0] * half, v[1] - n[1] * half, v[2] - n[2] * half],
                normal: n,
            });
        }
    }
    // Field vertices inside the hull.
    let columns = range(lo[0], hi[0], field.size[0], dx, field.ncol, 0.0);
    let mut hint = 0;
    for r in range(lo[1], hi[1], field.size[1], dy, field.nrow, 0.0) {
        for c in columns.clone() {
            let p = field.vertex(r, c);
            if p[2] < lo[2] - margin || !field.rises(r, c) {
                continue;
            }
            if let Some((n, dist)) = hull.exit(pose.invert(p), margin, &mut hint) {
                // Out through that face: the hull moves along −n.
                let n = pose.rotate(n);
                let half = dist / 2.0;
                out.push(Found {
                    dist,
                    pos: [p[0] - n[0] * half, p[1] - n[1] * half, p[2] - n[2] * half],
                    normal: n.map(|x| -x),
                });
            }
        }
    }
    keep(out, APART * hull.radius);
}

/// Contacts kept per pair, as MuJoCo's own plane keeps of a mesh's vertices
/// (`maxplanemesh`).
pub(crate) const KEEP: usize = 3;

/// How far from the deepest contact (a fraction of the hull's radius) the
/// others kept must be, as MuJoCo's own plane has it (`tolplanemesh`): a
/// shell lying on a patch is held at both ends, not twice at one.
pub(crate) const APART: f64 = 0.3;

/// Keeps [`KEEP`] of the contacts `out`: the deepest, then the deepest of
/// those at least `apart` (m) from it (ties: the first found).
fn keep(out: &mut Vec<Found>, apart: f64) {
    let Some(deepest) = (0..out.len()).min_by(|&a, &b| out[a].dist.total_cmp(&out[b].dist)) else {
        return;
    };
    let first = out[deepest];
    let far = |c: &Found| {
        let d = sub(c.pos, first.pos);
        dot(d, d) >= apart * apart
    };
    // In place (this runs every physics step): the deepest and the far
    // ones, in the order found; the deepest to the front; then the deepest
    // of the rest one by one, each moved up without reordering the others.
    let (mut i, mut at) = (0, 0);
    out.retain(|c| {
        let kept = i == deepest || far(c);
        if i < deepest && kept {
            at += 1;
        }
        i += 1;
        kept
    });
    out[..=at].rotate_right(1);
    for k in 1..KEEP.min(out.len()) {
        let best = (k..out.len())
            .min_by(|&a, &b| out[a].dist.total_cmp(&out[b].dist))
            .expect("k < len");
        out[k..=best].rotate_right(1);
    }
    out.truncate(KEEP);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2 m square field of 21 × 21 vertices, flat at height `h` but for
    /// the vertices `bumps` (row, column, height).
    fn field<'a>(heights: &'a mut Vec<f32>, h: f32, bumps: &[(usize, usize, f32)]) -> Field<'a> {
        *heights = vec![h; 21 * 21];
        for &(r, c, z) in bumps {
            heights[r * 21 + c] = z;
        }
        Field {
            heights,
            nrow: 21,
            ncol: 21,
            size: [1.0, 1.0, 1.0, 0.1],
        }
    }

    /// A cube of side 0.2 m centred at `c` (its hull, and the pose that puts
    /// it there: none).
    fn cube(c: [f64; 3]) -> (Hull, Pose) {
        let verts = (0..8)
            .map(|i| {
                [
                    c[0] + if i & 1 == 0 { -0.1 } else { 0.1 },
                    c[1] + if i & 2 == 0 { -0.1 } else { 0.1 },
                    c[2] + if i & 4 == 0 { -0.1 } else { 0.1 },
                ]
            })
            .collect();
        let quads = [
            [0, 1, 3, 2],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 3, 7, 6],
            [0, 2, 6, 4],
            [1, 3, 7, 5],
        ];
        let faces: Vec<[usize; 3]> = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        let hull = Hull::new(verts, &faces);
        assert_eq!(hull.planes.len(), 6, "two triangles per face, one plane");
        let pose = Pose {
            rot: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            pos: [0.0; 3],
        };
        (hull, pose)
    }

    #[test]
    fn a_cube_sunk_into_flat_ground_is_held_at_its_corners() {
        let mut h = Vec::new();
        let f = field(&mut h, 0.3, &[]);
        // Bottom face at 0.299: 1 mm in; its corners off the field's
        // vertices, four of which (x, y ∈ {0, 0.1}) lie under it, flat, so
        // not contacts: the four corners, of which three stay.
        let (hull, pose) = cube([0.033, 0.027, 0.399]);
        let mut out = Vec::new();
        contacts(&f, &hull, &pose, 0.0, &mut out);
        assert_eq!(out.len(), KEEP, "{out:?}");
        for c in &out {
            assert!((c.dist + 0.001).abs() < 1e-6, "{c:?}");
            assert!((c.normal[2] - 1.0).abs() < 1e-12, "{c:?}");
            assert!((c.pos[2] - 0.2995).abs() < 1e-6, "{c:?}");
            let corner = |x: f64, at: f64| ((x - at).abs() - 0.1).abs() < 1e-9;
            assert!(corner(c.pos[0], 0.033) && corner(c.pos[1], 0.027), "{c:?}");
        }
        // Lifted 1 mm clear: nothing, unless the margin reaches it.
        let (hull, pose) = cube([0.033, 0.027, 0.401]);
        contacts(&f, &hull, &pose, 0.0, &mut out);
        assert!(out.is_empty(), "{out:?}");
        contacts(&f, &hull, &pose, 0.002, &mut out);
        assert_eq!(out.len(), KEEP);
        assert!(out.iter().all(|c| (c.dist - 0.001).abs() < 1e-6));
    }

    #[test]
    fn a_spike_of_the_field_inside_the_cube_pushes_it_out_through_the_nearest_face() {
        let mut h = Vec::new();
        // Vertex (row 10, column 10) is at (0, 0): a spike to 0.35 under a
        // cube whose bottom is at 0.32, its corners clear of the ground.
        let f = field(&mut h, 0.0, &[(10, 10, 0.35)]);
        let (hull, pose) = cube([0.01, -0.02, 0.42]);
        let mut out = Vec::new();
        contacts(&f, &hull, &pose, 0.0, &mut out);
        assert_eq!(out.len(), 1, "{out:?}");
        let c = out[0];
        assert!((c.dist + 0.03).abs() < 1e-6, "{c:?}");
        assert_eq!(c.normal, [0.0, 0.0, 1.0]);
        assert!((c.pos[2] - 0.335).abs() < 1e-6);
        // The same spike entering the cube's side (x = 0.1 − 0.02 inside):
        // out through the −x face, normal +x from the ground to the cube.
        let (hull, pose) = cube([0.08, 0.0, 0.3]);
        contacts(&f, &hull, &pose, 0.0, &mut out);
        let c = out
            .iter()
            .find(|c| c.normal[0] > 0.5)
            .expect("a side contact");
        assert!((c.dist + 0.02).abs() < 1e-6, "{c:?}");
    }

    #[test]
    fn the_surface_follows_mujocos_triangulation() {
        let mut h = Vec::new();
        // One raised vertex (row 10, column 11 at x = 0.1, y = 0): the cell
        // from (10, 10) rises towards it only in its triangle below the
        // diagonal (u ≥ w), the plane through (0, 0, 0), (0.1, 0, 0.1) and
        // (0.1, 0.1, 0).
        let f = field(&mut h, 0.0, &[(10, 11, 0.1)]);
        let (z, n) = f.surface(0.07, 0.02).unwrap();
        assert!((z - 0.05).abs() < 1e-6, "{z}");
        assert!(n[0] < 0.0 && n[2] > 0.0);
        let (z, _) = f.surface(0.02, 0.07).unwrap();
        assert!(z.abs() < 1e-6, "{z}");
        assert!(f.surface(1.01, 0.0).is_none());
        assert!(f.surface(1.0, 1.0).is_some());
    }

    #[test]
    fn of_many_contacts_the_deepest_and_the_deepest_apart_from_it_stay() {
        // A fine field (81 × 81 over 0.4 m) at 0.3 m under a 0.2 m cube sunk
        // to 0.2995, one vertex 1.5 mm higher near its centre and its four
        // neighbours 1 mm higher, a bump: the bump's top is deepest, its
        // sides next, but they lie within APART of it (0.3 × the cube's
        // radius, 0.17 m); kept: the top, then two corners.
        let mut heights = vec![0.3f32; 81 * 81];
        heights[41 * 81 + 40] = 0.3015;
        for k in [40 * 81 + 40, 42 * 81 + 40, 41 * 81 + 39, 41 * 81 + 41] {
            heights[k] = 0.3005;
        }
        let f = Field {
            heights: &heights,
            nrow: 81,
            ncol: 81,
            size: [0.2, 0.2, 1.0, 0.1],
        };
        let (hull, pose) = cube([0.0, 0.0, 0.3995]);
        let mut out = Vec::new();
        contacts(&f, &hull, &pose, 0.0, &mut out);
        assert_eq!(out.len(), KEEP);
        assert!((out[0].dist + 0.002).abs() < 1e-6, "{:?}", out[0]);
        assert!(out[0].pos[0].abs() < 1e-6 && (out[0].pos[1] - 0.005).abs() < 1e-6);
        for c in &out[1..] {
            assert!(c.pos[0].abs() > 0.095 && c.pos[1].abs() > 0.095, "{c:?}");
        }
    }

    #[test]
    fn the_surface_is_where_mujocos_own_ray_meets_the_field() {
        use crate::sim::{Data, Model};
        let mut m = Model::from_xml_str(
            r#"<mujoco><asset><hfield name="f" nrow="11" ncol="13" size="1.2 1 0.5 0.1"/></asset>
               <worldbody><geom name="f" type="hfield" hfield="f" pos="0.3 -0.2 0.1"/></worldbody></mujoco>"#,
        )
        .unwrap();
        let mut seed = 7u64;
        let mut next = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for v in m.hfield_data_mut(0) {
            *v = next() as f32;
        }
        let mut d = Data::new(&m).unwrap();
        d.forward().unwrap();
        let field = Field {
            heights: m.hfield_data(0),
            nrow: 11,
            ncol: 13,
            size: m.hfield_size(0),
        };
        for _ in 0..2000 {
            let (x, y) = (2.4 * next() - 1.2, 2.0 * next() - 1.0);
            let (h, n) = field.surface(x, y).unwrap();
            let (dist, _) = d
                .ray([x + 0.3, y - 0.2, 5.0], [0.0, 0.0, -1.0])
                .unwrap()
                .expect("the ray meets the field");
            assert!(
                (5.0 - dist - (h + 0.1)).abs() < 1e-6,
                "at ({x}, {y}): {h} vs {}",
                4.9 - dist
            );
            assert!((dot(n, n) - 1.0).abs() < 1e-12 && n[2] > 0.0);
        }
    }
}
