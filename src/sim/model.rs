//! `Model`: the compiled, constant description of a MuJoCo world (`mjModel`).

use super::callbacks::guard;
use super::error::SimError;
use super::ffi;
use std::ffi::{CStr, CString};
use std::os::raw::c_char;
use std::path::Path;
use std::ptr::NonNull;

/// The kinds of named objects we look up (a subset of `mjtObj`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjType {
    Body,
    Joint,
    Geom,
    Site,
    Actuator,
    Sensor,
    Key,
    Mesh,
}

impl ObjType {
    fn raw(self) -> i32 {
        (match self {
            ObjType::Body => ffi::mjtObj__mjOBJ_BODY,
            ObjType::Joint => ffi::mjtObj__mjOBJ_JOINT,
            ObjType::Geom => ffi::mjtObj__mjOBJ_GEOM,
            ObjType::Site => ffi::mjtObj__mjOBJ_SITE,
            ObjType::Actuator => ffi::mjtObj__mjOBJ_ACTUATOR,
            ObjType::Sensor => ffi::mjtObj__mjOBJ_SENSOR,
            ObjType::Key => ffi::mjtObj__mjOBJ_KEY,
            ObjType::Mesh => ffi::mjtObj__mjOBJ_MESH,
        }) as i32
    }

    /// The word used in error messages.
    pub fn noun(self) -> &'static str {
        match self {
            ObjType::Body => "body",
            ObjType::Joint => "joint",
            ObjType::Geom => "geom",
            ObjType::Site => "site",
            ObjType::Actuator => "actuator",
            ObjType::Sensor => "sensor",
            ObjType::Key => "keyframe",
            ObjType::Mesh => "mesh",
        }
    }
}

/// A loaded model. Shared by reference between any number of [`super::Data`].
pub struct Model {
    ptr: NonNull<ffi::mjModel>,
}

// SAFETY: an mjModel is only mutated through `&mut Model` (the setters below),
// which Rust makes exclusive; MuJoCo only reads it during simulation, so
// sharing a `&Model` across threads is sound.
unsafe impl Send for Model {}
unsafe impl Sync for Model {}

impl Drop for Model {
    fn drop(&mut self) {
        let m = self.ptr.as_ptr();
        // SAFETY: the pointer came from mj_loadXML and is freed exactly once.
        // A drop has no caller to report to: a MuJoCo error here is dropped too.
        let _ = guard(|| unsafe { ffi::mj_deleteModel(m) });
    }
}

/// Largest MJCF file handed to MuJoCo (bytes).
const MAX_XML_BYTES: u64 = 64 << 20;

/// Size of MuJoCo's error buffer for load errors.
const ERR_LEN: usize = 1000;

/// Counts of `mjModel` (its `int` size fields) as `usize`: `name;`.
macro_rules! model_sizes {
    ($($(#[$doc:meta])* $name:ident;)*) => {
        $(
            $(#[$doc])*
            pub fn $name(&self) -> usize {
                self.raw().$name as usize
            }
        )*
    };
}

/// Whole `mjModel` arrays of `f64`, read and written: `get, get_mut, field,
/// length(model);`.
macro_rules! model_arrays {
    ($($(#[$doc:meta])* $get:ident, $get_mut:ident, $field:ident, $len:expr;)*) => {
        $(
            $(#[$doc])*
            pub fn $get(&self) -> &[f64] {
                self.array(self.raw().$field, $len(self))
            }
            #[doc = concat!("Writable [`Model::", stringify!($get), "`].")]
            pub fn $get_mut(&mut self) -> &mut [f64] {
                let (p, n) = (self.raw().$field, $len(self));
                self.array_mut(p, n)
            }
        )*
    };
}

/// One actuator's row of a per-actuator `mjModel` array of `width` numbers
/// each, read and written: `get, get_mut, field, width;`.
macro_rules! actuator_rows {
    ($($(#[$doc:meta])* $get:ident, $get_mut:ident, $field:ident, $width:expr;)*) => {
        $(
            $(#[$doc])*
            pub fn $get(&self, act: usize) -> &[f64] {
                const N: usize = $width as usize;
                &self.array(self.raw().$field, N * self.nu())[N * act..N * act + N]
            }
            #[doc = concat!("Writable [`Model::", stringify!($get), "`].")]
            pub fn $get_mut(&mut self, act: usize) -> &mut [f64] {
                const N: usize = $width as usize;
                let (p, n) = (self.raw().$field, N * self.nu());
                &mut self.array_mut(p, n)[N * act..N * act + N]
            }
        )*
    };
}

impl Model {
    /// Loads and compiles an MJCF file.
    pub fn from_xml_file(path: impl AsRef<Path>) -> Result<Model, SimError> {
        let path = path.as_ref();
        let shown = path.display().to_string();
        let problem = match std::fs::metadata(path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Some("no such file"),
            Err(_) => Some("cannot be read (permission denied?)"),
            Ok(m) if m.is_dir() => Some("is a directory, not an MJCF file"),
            Ok(m) if !m.is_file() => Some("is not a regular file"),
            Ok(m) if m.len() > MAX_XML_BYTES => Some("is larger than 64 MiB: not an MJCF model"),
            Ok(_) => None,
        };
        if let Some(message) = problem {
            return Err(SimError::Load {
                path: shown,
                message: message.into(),
            });
        }
        let cpath = CString::new(shown.clone()).map_err(|_| SimError::Load {
            path: shown.clone(),
            message: "path contains a NUL byte".into(),
        })?;
        // SAFETY: cpath is NUL-terminated; no VFS.
        Self::load(&shown, |err| unsafe {
            ffi::mj_loadXML(cpath.as_ptr(), std::ptr::null(), err, ERR_LEN as i32)
        })
    }

    /// Compiles an MJCF document held in memory (through MuJoCo's virtual file system).
    pub fn from_xml_str(xml: &str) -> Result<Model, SimError> {
        Self::from_document(xml, "model.xml", "<string>")
    }

    /// Compiles `xml` stored in MuJoCo's virtual file system as the file
    /// `name` (relative assets resolve from its directory), every MuJoCo call
    /// inside the guard; errors name the document `shown`.
    fn from_document(xml: &str, name: &str, shown: &str) -> Result<Model, SimError> {
        if xml.len() as u64 > MAX_XML_BYTES {
            return Err(SimError::Load {
                path: shown.into(),
                message: "is larger than 64 MiB: not an MJCF model".into(),
            });
        }
        let refused = |message: &str| SimError::Load {
            path: shown.into(),
            message: message.into(),
        };
        let layout = std::alloc::Layout::new::<ffi::mjVFS>();
        // SAFETY: mjVFS is plain data (~2 MB, too large for the stack), zeroed here.
        let vfs = unsafe { std::alloc::alloc_zeroed(layout) } as *mut ffi::mjVFS;
        if vfs.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        let cname = CString::new(name).map_err(|_| refused("the path contains a NUL byte"))?;
        // SAFETY: vfs is initialised by mj_defaultVFS and filled through
        // MuJoCo's own API; the file written is the one just made, xml.len() + 1
        // bytes long (the size fits an i32: checked against MAX_XML_BYTES above).
        let loaded = guard(|| unsafe {
            ffi::mj_defaultVFS(vfs);
            // MuJoCo's parser reads the buffer as a C string: add the NUL.
            if ffi::mj_makeEmptyFileVFS(vfs, cname.as_ptr(), xml.len() as i32 + 1) != 0 {
                return Err(refused("MuJoCo's virtual file system refused the document"));
            }
            let idx = ffi::mj_findFileVFS(vfs, cname.as_ptr());
            match (*vfs).filedata.get(idx as usize) {
                Some(&data) if idx >= 0 && !data.is_null() => {
                    let dst = data as *mut u8;
                    std::ptr::copy_nonoverlapping(xml.as_ptr(), dst, xml.len());
                    *dst.add(xml.len()) = 0;
                    Self::load(shown, |err| {
                        ffi::mj_loadXML(cname.as_ptr(), vfs, err, ERR_LEN as i32)
                    })
                }
                _ => Err(refused("MuJoCo's virtual file system lost the document")),
            }
        });
        // SAFETY: vfs is initialised (or still zeroed: no files) and released
        // once, then deallocated with the layout it was allocated with. A
        // MuJoCo error while releasing it has nothing left to report.
        unsafe {
            let _ = guard(|| ffi::mj_deleteVFS(vfs));
            std::alloc::dealloc(vfs as *mut u8, layout);
        }
        loaded.map_err(|e| refused(&e.to_string()))?
    }

    fn load(
        shown: &str,
        call: impl FnOnce(*mut c_char) -> *mut ffi::mjModel,
    ) -> Result<Model, SimError> {
        let mut err = [0 as c_char; ERR_LEN];
        let raw = guard(|| call(err.as_mut_ptr())).map_err(|e| SimError::Load {
            path: shown.into(),
            message: e.to_string(),
        })?;
        match NonNull::new(raw) {
            Some(ptr) => Ok(Model { ptr }),
            None => {
                // SAFETY: MuJoCo writes a NUL-terminated message into err.
                let msg = unsafe { CStr::from_ptr(err.as_ptr()) }.to_string_lossy();
                Err(SimError::Load {
                    path: shown.into(),
                    message: one_line(&msg),
                })
            }
        }
    }

    /// An independent copy of the whole model (`mj_copyModel` into a new one),
    /// to change per episode without touching the original.
    pub fn try_clone(&self) -> Result<Model, SimError> {
        // SAFETY: valid source model; NULL destination makes MuJoCo allocate.
        let raw = guard(|| unsafe { ffi::mj_copyModel(std::ptr::null_mut(), self.as_ptr()) })?;
        NonNull::new(raw)
            .map(|ptr| Model { ptr })
            .ok_or_else(|| SimError::Mujoco("mj_copyModel returned NULL".into()))
    }

    /// Overwrites every field of this model with `src`'s (`mj_copyModel` into
    /// the existing buffer); both must have the same sizes (one a copy of the other).
    pub fn copy_from(&mut self, src: &Model) -> Result<(), SimError> {
        if self.raw().nbuffer != src.raw().nbuffer || self.nbody() != src.nbody() {
            return Err(SimError::Invalid(
                "cannot copy a model into one of different sizes".into(),
            ));
        }
        let (dst, from) = (self.ptr.as_ptr(), src.as_ptr());
        // SAFETY: both valid; equal buffer sizes, so MuJoCo copies in place.
        guard(|| unsafe { ffi::mj_copyModel(dst, from) })?;
        Ok(())
    }

    /// The raw struct, for the other wrapper files of this module.
    pub(super) fn raw(&self) -> &ffi::mjModel {
        // SAFETY: the pointer is valid for the lifetime of self.
        unsafe { self.ptr.as_ref() }
    }

    pub(super) fn as_ptr(&self) -> *const ffi::mjModel {
        self.ptr.as_ptr()
    }

    /// Id of a named object, if it exists.
    pub fn id(&self, kind: ObjType, name: &str) -> Option<usize> {
        let cname = CString::new(name).ok()?;
        // SAFETY: valid model and NUL-terminated name. MuJoCo raises an error
        // only for an object type it does not know, which `ObjType` never holds.
        let id = guard(|| unsafe { ffi::mj_name2id(self.as_ptr(), kind.raw(), cname.as_ptr()) });
        id.ok().filter(|&id| id >= 0).map(|id| id as usize)
    }

    /// Id of a named object, or an error naming what is missing.
    pub fn require(&self, kind: ObjType, name: &str) -> Result<usize, SimError> {
        self.id(kind, name).ok_or_else(|| SimError::Missing {
            kind: kind.noun(),
            name: name.into(),
        })
    }

    /// How many objects of `kind` the model has.
    pub fn count(&self, kind: ObjType) -> usize {
        let r = self.raw();
        (match kind {
            ObjType::Body => r.nbody,
            ObjType::Joint => r.njnt,
            ObjType::Geom => r.ngeom,
            ObjType::Site => r.nsite,
            ObjType::Actuator => r.nu,
            ObjType::Sensor => r.nsensor,
            ObjType::Key => r.nkey,
            ObjType::Mesh => r.nmesh,
        })
        .max(0) as usize
    }

    /// Name of object `id` of the given kind ("" if unnamed or if there is no such object).
    pub fn name(&self, kind: ObjType, id: usize) -> String {
        if id >= self.count(kind) {
            return String::new();
        }
        // SAFETY: valid model, id in range (checked above, so it fits an i32).
        // MuJoCo raises an error only for an object type it does not know.
        let p = guard(|| unsafe { ffi::mj_id2name(self.as_ptr(), kind.raw(), id as i32) });
        match p {
            // SAFETY: MuJoCo returns NULL or a NUL-terminated name in the model.
            Ok(p) if !p.is_null() => unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned(),
            _ => String::new(),
        }
    }

    model_sizes! {
        /// Number of generalized positions.
        nq;
        /// Number of degrees of freedom (generalized velocities).
        nv;
        /// Number of actuators (controls).
        nu;
        /// Number of actuator activations.
        na;
        /// Number of bodies, the world (body 0) included.
        nbody;
        /// Number of geoms.
        ngeom;
        /// Number of sensor readings (`sensordata`'s length).
        nsensordata;
        /// Number of keyframes.
        nkey;
    }
    /// Physics time step in seconds.
    pub fn timestep(&self) -> f64 {
        self.raw().opt.timestep
    }

    /// A whole model array: `ptr` is one of `mjModel`'s array fields and
    /// `len` its length by the sizes `mjmodel.h` gives it. Every accessor
    /// below indexes into the slice, so an id out of range panics instead of
    /// reading past the array.
    pub(super) fn array<T>(&self, ptr: *const T, len: usize) -> &[T] {
        if len == 0 || ptr.is_null() {
            return &[];
        }
        // SAFETY: MuJoCo allocates each model array with the length its
        // documentation gives (the callers pass exactly that), and the model
        // is never mutated while `self` is borrowed.
        unsafe { std::slice::from_raw_parts(ptr, len) }
    }

    /// A whole model array, writable: as [`Model::array`], with `&mut self`
    /// making the write exclusive. Indexing it is bounds-checked.
    pub(super) fn array_mut<T>(&mut self, ptr: *mut T, len: usize) -> &mut [T] {
        if len == 0 || ptr.is_null() {
            return &mut [];
        }
        // SAFETY: as in `array`; `&mut self` guarantees no other reader.
        unsafe { std::slice::from_raw_parts_mut(ptr, len) }
    }

    /// Gravity (`opt.gravity`, m/s², world frame).
    pub fn gravity(&self) -> [f64; 3] {
        self.raw().opt.gravity
    }
    /// Sets gravity (`opt.gravity`); a tilted vector is an exactly sloped plane.
    pub fn set_gravity(&mut self, g: [f64; 3]) {
        // SAFETY: `&mut self` is exclusive; opt is plain data inside the struct.
        unsafe { self.ptr.as_mut() }.opt.gravity = g;
    }
    /// Turns on MuJoCo's multi-point convex collision (`mjENBL_MULTICCD`):
    /// a mesh resting on a box face touches it at several points, not one.
    pub fn enable_multiccd(&mut self) {
        // SAFETY: as in `set_gravity`.
        unsafe { self.ptr.as_mut() }.opt.enableflags |= ffi::mjtEnableBit__mjENBL_MULTICCD as i32;
    }
    model_arrays! {
        /// Mass of each body (`body_mass`, nbody values; body 0 is the world).
        body_mass, body_mass_mut, body_mass, |m: &Model| m.nbody();
        /// Principal moments of inertia of each body (nbody × 3, in its inertia frame).
        body_inertia, body_inertia_mut, body_inertia, |m: &Model| 3 * m.nbody();
        /// Centre of mass of each body in its frame (`body_ipos`, nbody × 3).
        body_ipos, body_ipos_mut, body_ipos, |m: &Model| 3 * m.nbody();
        /// Friction of each geom: sliding, torsional, rolling (`geom_friction`, ngeom × 3).
        geom_friction, geom_friction_mut, geom_friction, |m: &Model| 3 * m.ngeom();
        /// Size parameters of each geom (`geom_size`, ngeom × 3; a plane's are
        /// its half sides as drawn, the plane colliding everywhere).
        geom_size, geom_size_mut, geom_size, |m: &Model| 3 * m.ngeom();
        /// Damping of each degree of freedom (`dof_damping`, nv).
        dof_damping, dof_damping_mut, dof_damping, |m: &Model| m.nv();
    }
    actuator_rows! {
        /// Gain parameters of actuator `act` (`actuator_gainprm`, mjNGAIN = 10 each;
        /// a position servo's kp is entry 0).
        actuator_gainprm, actuator_gainprm_mut, actuator_gainprm, ffi::mjNGAIN;
        /// Bias parameters of actuator `act` (`actuator_biasprm`, mjNBIAS = 10 each;
        /// a position servo's −kp and −kv are entries 1 and 2).
        actuator_biasprm, actuator_biasprm_mut, actuator_biasprm, ffi::mjNBIAS;
    }
    /// Writable force range `[lo, hi]` of actuator `act` (`actuator_forcerange`;
    /// it acts only where the actuator is force-limited).
    pub fn actuator_forcerange_mut(&mut self, act: usize) -> &mut [f64] {
        let (p, n) = (self.raw().actuator_forcerange, 2 * self.nu());
        &mut self.array_mut(p, n)[2 * act..2 * act + 2]
    }

    /// qpos address of joint `joint`.
    pub fn jnt_qposadr(&self, joint: usize) -> usize {
        self.array(self.raw().jnt_qposadr, self.count(ObjType::Joint))[joint] as usize
    }
    /// dof (qvel) address of joint `joint`.
    pub fn jnt_dofadr(&self, joint: usize) -> usize {
        self.array(self.raw().jnt_dofadr, self.count(ObjType::Joint))[joint] as usize
    }
    /// Whether joint `joint` is a free joint (7 qpos, 6 dofs).
    pub fn jnt_is_free(&self, joint: usize) -> bool {
        self.jnt_type(joint) == ffi::mjtJoint__mjJNT_FREE as i64
    }
    /// Whether joint `joint` is a hinge (1 qpos, 1 dof).
    pub fn jnt_is_hinge(&self, joint: usize) -> bool {
        self.jnt_type(joint) == ffi::mjtJoint__mjJNT_HINGE as i64
    }
    fn jnt_type(&self, joint: usize) -> i64 {
        self.array(self.raw().jnt_type, self.count(ObjType::Joint))[joint] as i64
    }
    /// Address and dimension of sensor `sensor` in `sensordata`.
    pub fn sensor_span(&self, sensor: usize) -> (usize, usize) {
        let n = self.count(ObjType::Sensor);
        let adr = self.array(self.raw().sensor_adr, n)[sensor] as usize;
        let dim = self.array(self.raw().sensor_dim, n)[sensor] as usize;
        (adr, dim)
    }
    /// Control range `[lo, hi]` of actuator `act` (±inf when not limited).
    pub fn actuator_ctrlrange(&self, act: usize) -> [f64; 2] {
        let r = self.raw();
        self.limited_range(r.actuator_ctrllimited, r.actuator_ctrlrange, self.nu(), act)
    }
    /// Range `[lo, hi]` of joint `joint` (±inf when not limited).
    pub fn jnt_range(&self, joint: usize) -> [f64; 2] {
        let r = self.raw();
        let n = self.count(ObjType::Joint);
        self.limited_range(r.jnt_limited, r.jnt_range, n, joint)
    }
    /// Force range `[lo, hi]` of actuator `act` (±inf when not limited).
    pub fn actuator_forcerange(&self, act: usize) -> [f64; 2] {
        let r = self.raw();
        self.limited_range(
            r.actuator_forcelimited,
            r.actuator_forcerange,
            self.nu(),
            act,
        )
    }
    /// Entry `i` of a `*_limited` flag array and its `*_range` array (n × 2).
    fn limited_range(&self, limited: *const u8, range: *const f64, n: usize, i: usize) -> [f64; 2] {
        if self.array(limited, n)[i] == 0 {
            return [f64::NEG_INFINITY, f64::INFINITY];
        }
        let r = &self.array(range, 2 * n)[2 * i..2 * i + 2];
        [r[0], r[1]]
    }

    /// Everything needed to draw geom `geom`.
    pub fn geom(&self, geom: usize) -> GeomInfo {
        let r = self.raw();
        let n = self.ngeom();
        let size = &self.array(r.geom_size, 3 * n)[3 * geom..3 * geom + 3];
        let pos = &self.array(r.geom_pos, 3 * n)[3 * geom..3 * geom + 3];
        let quat = &self.array(r.geom_quat, 4 * n)[4 * geom..4 * geom + 4];
        let rgba = &self.array(r.geom_rgba, 4 * n)[4 * geom..4 * geom + 4];
        let gtype = self.array(r.geom_type, n)[geom];
        let kind = match gtype as u32 {
            ffi::mjtGeom__mjGEOM_PLANE => GeomKind::Plane,
            ffi::mjtGeom__mjGEOM_SPHERE => GeomKind::Sphere,
            ffi::mjtGeom__mjGEOM_CAPSULE => GeomKind::Capsule,
            ffi::mjtGeom__mjGEOM_CYLINDER => GeomKind::Cylinder,
            ffi::mjtGeom__mjGEOM_BOX => GeomKind::Box,
            ffi::mjtGeom__mjGEOM_ELLIPSOID => GeomKind::Ellipsoid,
            ffi::mjtGeom__mjGEOM_HFIELD => {
                GeomKind::HField(self.array(r.geom_dataid, n)[geom] as usize)
            }
            ffi::mjtGeom__mjGEOM_MESH => {
                GeomKind::Mesh(self.array(r.geom_dataid, n)[geom] as usize)
            }
            _ => GeomKind::Other,
        };
        GeomInfo {
            body: self.array(r.geom_bodyid, n)[geom] as usize,
            kind,
            size: [size[0], size[1], size[2]],
            pos: [pos[0], pos[1], pos[2]],
            quat: [quat[0], quat[1], quat[2], quat[3]],
            rgba: [rgba[0], rgba[1], rgba[2], rgba[3]],
        }
    }

    /// Mesh `mesh`'s part of a mesh array of 3 numbers a row (`data`, `rows`
    /// rows in all), where `adr` and `num` give each mesh's first row and count.
    fn mesh_rows<T>(
        &self,
        mesh: usize,
        (adr, num): (*const i32, *const i32),
        data: *const T,
        rows: i32,
    ) -> &[T] {
        let n = self.count(ObjType::Mesh);
        let first = self.array(adr, n)[mesh] as usize;
        let count = self.array(num, n)[mesh] as usize;
        &self.array(data, 3 * rows.max(0) as usize)[3 * first..3 * (first + count)]
    }

    /// Vertices of mesh `mesh` (in the mesh's frame, as MuJoCo stores them).
    pub fn mesh_vertices(&self, mesh: usize) -> Vec<[f32; 3]> {
        let r = self.raw();
        let span = (r.mesh_vertadr.cast_const(), r.mesh_vertnum.cast_const());
        self.mesh_rows(mesh, span, r.mesh_vert, r.nmeshvert)
            .chunks_exact(3)
            .map(|v| [v[0], v[1], v[2]])
            .collect()
    }

    /// Triangles of mesh `mesh` (vertex indices into [`Model::mesh_vertices`]).
    pub fn mesh_faces(&self, mesh: usize) -> Vec<[u32; 3]> {
        let r = self.raw();
        let span = (r.mesh_faceadr.cast_const(), r.mesh_facenum.cast_const());
        self.mesh_rows(mesh, span, r.mesh_face, r.nmeshface)
            .chunks_exact(3)
            .map(|f| [f[0] as u32, f[1] as u32, f[2] as u32])
            .collect()
    }
}

/// The shape of a geom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GeomKind {
    Plane,
    Sphere,
    Capsule,
    Cylinder,
    Box,
    Ellipsoid,
    /// A height field geom, with its height field id.
    HField(usize),
    /// A mesh geom, with its mesh id.
    Mesh(usize),
    Other,
}

/// A geom's shape and placement in its body's frame, MuJoCo's `geom_*` arrays.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeomInfo {
    /// The body it is attached to.
    pub body: usize,
    /// Its shape.
    pub kind: GeomKind,
    /// Its dimensions (`geom_size`), which MuJoCo defines for each kind: a
    /// sphere's radius, a capsule's radius and half length, a box's half sizes.
    pub size: [f64; 3],
    /// Its position in the body's frame.
    pub pos: [f64; 3],
    /// Its orientation in the body's frame (a quaternion w, x, y, z).
    pub quat: [f64; 4],
    /// Its colour: red, green, blue and alpha in [0, 1].
    pub rgba: [f32; 4],
}

/// MuJoCo's load messages span lines; the CLI prints one.
fn one_line(msg: &str) -> String {
    msg.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Height fields and the collision filter: what a terrain model needs
/// (`env::terrain` builds and changes one).
impl Model {
    /// Compiles an MJCF document held in memory as if it were the file at
    /// `path`: the relative asset paths in it (meshes, height-field images)
    /// resolve from `path`'s directory, as [`Model::from_xml_file`]'s do.
    /// Errors name `path`. MuJoCo 2.2.2's virtual file system keeps only a
    /// file's name, so the document is stored under the name of `path`.
    pub fn from_xml_str_at(xml: &str, path: &Path) -> Result<Model, SimError> {
        let shown = path.display().to_string();
        Self::from_document(xml, &shown, &shown)
    }
}
