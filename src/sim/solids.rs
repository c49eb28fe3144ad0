//! Geoms placed and shaped after compilation: what a terrain model's
//! per-episode ground needs (`env::terrain` moves its plane and turns its
//! spare geoms into the episode's steps and stones), and which body belongs
//! to which tree (the robot's, the terrain's).

use super::ffi;
use super::model::Model;

/// A shape a geom can be given after compilation ([`Model::set_geom_shape`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Solid {
    /// `size` is the three half sides.
    Box,
    /// `size` is the three semi-axes.
    Ellipsoid,
}

impl Model {
    /// Places geom `geom` at `pos` with orientation `quat` (w, x, y, z) in its
    /// body's frame, and tells MuJoCo to use them (`geom_sameframe` 0: a geom
    /// compiled at its body's origin would otherwise keep the body's pose).
    pub fn set_geom_pose(&mut self, geom: usize, pos: [f64; 3], quat: [f64; 4]) {
        let n = self.ngeom();
        let r = self.raw();
        let (p, q, same) = (r.geom_pos, r.geom_quat, r.geom_sameframe);
        self.array_mut(p, 3 * n)[3 * geom..3 * geom + 3].copy_from_slice(&pos);
        self.array_mut(q, 4 * n)[4 * geom..4 * geom + 4].copy_from_slice(&quat);
        self.array_mut(same, n)[geom] = 0;
    }

    /// Makes geom `geom` a [`Solid`] of `size`, with the bounding sphere
    /// (`geom_rbound`) the broad phase of collision needs for it.
    pub fn set_geom_shape(&mut self, geom: usize, solid: Solid, size: [f64; 3]) {
        let n = self.ngeom();
        let r = self.raw();
        let (t, s, b) = (r.geom_type, r.geom_size, r.geom_rbound);
        let (kind, rbound) = match solid {
            Solid::Box => (
                ffi::mjtGeom__mjGEOM_BOX,
                size.iter().map(|v| v * v).sum::<f64>().sqrt(),
            ),
            Solid::Ellipsoid => (
                ffi::mjtGeom__mjGEOM_ELLIPSOID,
                size.iter().fold(0.0, |m: f64, &v| m.max(v)),
            ),
        };
        self.array_mut(t, n)[geom] = kind as i32;
        self.array_mut(s, 3 * n)[3 * geom..3 * geom + 3].copy_from_slice(&size);
        self.array_mut(b, n)[geom] = rbound;
    }

    /// The child of the world that body `body` hangs from (`body_rootid`):
    /// one for every body of the robot, another for the terrain's.
    pub fn body_root(&self, body: usize) -> usize {
        self.array(self.raw().body_rootid, self.nbody())[body] as usize
    }

    /// The body geom `geom` is attached to (`geom_bodyid`).
    pub fn geom_body(&self, geom: usize) -> usize {
        self.array(self.raw().geom_bodyid, self.ngeom())[geom] as usize
    }
}
