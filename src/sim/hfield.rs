//! Height fields and the collision filter of a [`Model`]: what a terrain
//! model needs (`env::terrain` builds and changes one).

use super::callbacks::guard;
use super::ffi;
use super::model::Model;
use std::ffi::CString;

impl Model {
    /// Id of the height field (`<hfield>` asset) named `name`, if it exists.
    pub fn hfield_id(&self, name: &str) -> Option<usize> {
        let cname = CString::new(name).ok()?;
        // SAFETY: valid model and NUL-terminated name.
        let id = guard(|| unsafe {
            ffi::mj_name2id(
                self.as_ptr(),
                ffi::mjtObj__mjOBJ_HFIELD as i32,
                cname.as_ptr(),
            )
        })
        .ok()?;
        (id >= 0).then_some(id as usize)
    }

    /// Number of height fields.
    pub fn nhfield(&self) -> usize {
        self.raw().nhfield.max(0) as usize
    }

    /// Rows and columns of height field `hf` (`hfield_nrow`, `hfield_ncol`):
    /// row r lies at y = −s + 2·s·r/(nrow − 1) with s = `hfield_size[1]`, column c at the
    /// same in x.
    pub fn hfield_shape(&self, hf: usize) -> (usize, usize) {
        let (r, n) = (self.raw(), self.nhfield());
        (
            self.array(r.hfield_nrow, n)[hf].max(0) as usize,
            self.array(r.hfield_ncol, n)[hf].max(0) as usize,
        )
    }

    /// Size of height field `hf` (`hfield_size`): x and y half-extents, the
    /// elevation a stored 1 stands for, and the depth of its base (m).
    pub fn hfield_size(&self, hf: usize) -> [f64; 4] {
        let s = &self.array(self.raw().hfield_size, 4 * self.nhfield())[4 * hf..4 * hf + 4];
        [s[0], s[1], s[2], s[3]]
    }

    /// The stored heights of height field `hf`, row after row, each in
    /// [0, 1] of its elevation (`hfield_data` from `hfield_adr`).
    pub fn hfield_data(&self, hf: usize) -> &[f32] {
        let r = self.raw();
        let adr = self.array(r.hfield_adr, self.nhfield())[hf].max(0) as usize;
        let (rows, cols) = self.hfield_shape(hf);
        &self.array(r.hfield_data, r.nhfielddata.max(0) as usize)[adr..adr + rows * cols]
    }

    /// Writable heights of height field `hf` (as [`Model::hfield_data`]).
    /// Collision reads them at every step, so a change takes effect at once;
    /// a value outside [0, 1] would reach above the field's bounding size.
    pub fn hfield_data_mut(&mut self, hf: usize) -> &mut [f32] {
        let adr = self.array(self.raw().hfield_adr, self.nhfield())[hf].max(0) as usize;
        let (rows, cols) = self.hfield_shape(hf);
        let (p, n) = (
            self.raw().hfield_data,
            self.raw().nhfielddata.max(0) as usize,
        );
        &mut self.array_mut(p, n)[adr..adr + rows * cols]
    }

    /// The id of the height field geom `geom` draws (`geom_dataid`), if it is one.
    pub fn geom_hfield(&self, geom: usize) -> Option<usize> {
        let (r, n) = (self.raw(), self.ngeom());
        (self.array(r.geom_type, n)[geom] as u32 == ffi::mjtGeom__mjGEOM_HFIELD)
            .then(|| self.array(r.geom_dataid, n)[geom].max(0) as usize)
    }

    /// Radius of each geom's bounding sphere (`geom_rbound`, ngeom), which
    /// the broad phase of collision uses.
    pub fn geom_rbound(&self) -> &[f64] {
        self.array(self.raw().geom_rbound, self.ngeom())
    }

    /// Contact type bits of each geom (`geom_contype`, ngeom): two geoms
    /// collide when one's contype shares a bit with the other's conaffinity.
    pub fn geom_contype(&self) -> &[i32] {
        self.array(self.raw().geom_contype, self.ngeom())
    }
    /// Writable `geom_contype` (ngeom).
    pub fn geom_contype_mut(&mut self) -> &mut [i32] {
        let (p, n) = (self.raw().geom_contype, self.ngeom());
        self.array_mut(p, n)
    }
    /// Contact affinity bits of each geom (`geom_conaffinity`, ngeom).
    pub fn geom_conaffinity(&self) -> &[i32] {
        self.array(self.raw().geom_conaffinity, self.ngeom())
    }
    /// Writable `geom_conaffinity` (ngeom).
    pub fn geom_conaffinity_mut(&mut self) -> &mut [i32] {
        let (p, n) = (self.raw().geom_conaffinity, self.ngeom());
        self.array_mut(p, n)
    }
    /// Writable colour of each geom (`geom_rgba`, ngeom × 4).
    pub fn geom_rgba_mut(&mut self) -> &mut [f32] {
        let (p, n) = (self.raw().geom_rgba, 4 * self.ngeom());
        self.array_mut(p, n)
    }
}
