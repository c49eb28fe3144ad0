//! `Data`: the mutable simulation state of one rollout (`mjData`).

use super::callbacks::guard;
use super::error::SimError;
use super::ffi;
use super::model::Model;
use std::ptr::NonNull;

/// One contact between two geoms, with its force in the contact frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    pub geom1: usize,
    pub geom2: usize,
    /// Normal force (N), the first component of `mj_contactForce`.
    pub normal_force: f64,
    /// Contact point in world coordinates.
    pub pos: [f64; 3],
    /// Signed distance between the geoms (m): negative where they penetrate.
    pub dist: f64,
}

/// The state of one simulation. Borrows its [`Model`]; many `Data` may share one.
///
/// A `Data` may also step with a private copy of its model whose parameters
/// (masses, friction, gravity, gains ...) differ per episode
/// ([`Data::use_changed_model`]): the copy belongs to this `Data` alone, so
/// nothing changed in it reaches another `Data`, thread or the shared model.
pub struct Data<'m> {
    model: &'m Model,
    /// The per-episode copy of `model` that stepping uses, when there is one.
    private: Option<Model>,
    ptr: NonNull<ffi::mjData>,
}

// SAFETY: an mjData is owned by exactly one Data and only touched through &mut
// self or &self, so moving it to another thread is sound.
unsafe impl Send for Data<'_> {}

impl Drop for Data<'_> {
    fn drop(&mut self) {
        let d = self.ptr.as_ptr();
        // SAFETY: the pointer came from mj_makeData and is freed exactly once.
        // A drop has no caller to report to: a MuJoCo error here is dropped too.
        let _ = guard(|| unsafe { ffi::mj_deleteData(d) });
    }
}

/// Read-only views of `mjData` arrays: `name, field, length(model);`.
macro_rules! data_slices {
    ($($(#[$doc:meta])* $get:ident, $field:ident, $len:expr;)*) => {
        $(
            $(#[$doc])*
            pub fn $get(&self) -> &[f64] {
                let n = $len(self.model);
                // SAFETY: MuJoCo allocates this array with n elements for the model.
                unsafe { std::slice::from_raw_parts(self.raw().$field, n) }
            }
        )*
    };
}

/// Mutable views of `mjData` arrays: `name, field, length(model);`.
macro_rules! data_slices_mut {
    ($($(#[$doc:meta])* $get_mut:ident, $field:ident, $len:expr;)*) => {
        $(
            $(#[$doc])*
            pub fn $get_mut(&mut self) -> &mut [f64] {
                let n = $len(self.model);
                // SAFETY: MuJoCo allocates this array with n elements for the
                // model; &mut self guarantees exclusive access.
                unsafe { std::slice::from_raw_parts_mut(self.raw_mut().$field, n) }
            }
        )*
    };
}

impl<'m> Data<'m> {
    /// Allocates the state for `model`, at its default configuration.
    pub fn new(model: &'m Model) -> Result<Data<'m>, SimError> {
        // SAFETY: valid model; a NULL return or a MuJoCo error is reported.
        let raw = guard(|| unsafe { ffi::mj_makeData(model.as_ptr()) })?;
        let ptr = NonNull::new(raw)
            .ok_or_else(|| SimError::Mujoco("mj_makeData returned NULL".into()))?;
        Ok(Data {
            model,
            private: None,
            ptr,
        })
    }

    /// The model this state belongs to (the shared one, never changed).
    pub fn model(&self) -> &'m Model {
        self.model
    }

    /// The model stepping uses: the private copy while one is in use, else [`Data::model`].
    pub fn physics_model(&self) -> &Model {
        self.private.as_ref().unwrap_or(self.model)
    }

    /// The MuJoCo model pointer every call on this state passes.
    fn m(&self) -> *const ffi::mjModel {
        self.physics_model().as_ptr()
    }

    /// From now on steps with a private copy of the shared model, freshly
    /// re-copied from it (so nothing of an earlier change survives) and then
    /// changed by `change`. The copy is allocated once and reused.
    pub fn use_changed_model(&mut self, change: impl FnOnce(&mut Model)) -> Result<(), SimError> {
        match &mut self.private {
            Some(m) => m.copy_from(self.model)?,
            None => self.private = Some(self.model.try_clone()?),
        }
        if let Some(m) = self.private.as_mut() {
            change(m);
        }
        Ok(())
    }

    /// From now on steps with the shared model again, as a fresh `Data` does.
    pub fn use_shared_model(&mut self) {
        self.private = None;
    }

    fn raw(&self) -> &ffi::mjData {
        // SAFETY: valid for the lifetime of self.
        unsafe { self.ptr.as_ref() }
    }

    fn raw_mut(&mut self) -> &mut ffi::mjData {
        // SAFETY: valid for the lifetime of self; &mut self is exclusive.
        unsafe { self.ptr.as_mut() }
    }

    /// Resets to keyframe `key` (`mj_resetDataKeyframe`).
    pub fn reset_keyframe(&mut self, key: usize) -> Result<(), SimError> {
        let nkey = self.model.nkey();
        if key >= nkey {
            return Err(SimError::Invalid(format!(
                "keyframe {key} out of range (the model has {nkey})"
            )));
        }
        let (m, d) = (self.m(), self.ptr.as_ptr());
        // SAFETY: valid model and data; key checked above, so it fits an i32.
        guard(|| unsafe { ffi::mj_resetDataKeyframe(m, d, key as i32) })
    }

    /// Advances the simulation by one time step (`mj_step`).
    pub fn step(&mut self) -> Result<(), SimError> {
        let (m, d) = (self.m(), self.ptr.as_ptr());
        // SAFETY: valid model and data.
        guard(|| unsafe { ffi::mj_step(m, d) })
    }

    /// Computes all derived quantities without advancing time (`mj_forward`).
    pub fn forward(&mut self) -> Result<(), SimError> {
        let (m, d) = (self.m(), self.ptr.as_ptr());
        // SAFETY: valid model and data.
        guard(|| unsafe { ffi::mj_forward(m, d) })
    }

    /// The first geom a ray from `from` along `dir` meets, of every group and
    /// static geoms included (`mj_ray`, on the poses of the last
    /// [`Data::forward`] or step; fully transparent geoms are not hit): its
    /// distance in units of |`dir`| and its id.
    pub fn ray(&self, from: [f64; 3], dir: [f64; 3]) -> Result<Option<(f64, usize)>, SimError> {
        let (m, d) = (self.m(), self.ptr.as_ptr());
        let mut geom = -1;
        // SAFETY: valid model and data; the points are 3 numbers each, a null
        // group filter means every group, and `geom` outlives the call.
        let dist = guard(|| unsafe {
            ffi::mj_ray(
                m,
                d,
                from.as_ptr(),
                dir.as_ptr(),
                std::ptr::null(),
                1,
                -1,
                &mut geom,
            )
        })?;
        Ok((geom >= 0 && dist >= 0.0).then_some((dist, geom as usize)))
    }

    /// Simulation time in seconds.
    pub fn time(&self) -> f64 {
        self.raw().time
    }

    /// Sets the simulation clock (s), e.g. back to 0 after a settling phase.
    pub fn set_time(&mut self, t: f64) {
        self.raw_mut().time = t;
    }

    data_slices! {
        /// Generalized positions (nq).
        qpos, qpos, |m: &Model| m.nq();
        /// Generalized velocities (nv).
        qvel, qvel, |m: &Model| m.nv();
        /// Sensor readings (nsensordata).
        sensordata, sensordata, |m: &Model| m.nsensordata();
        /// Body positions in the world (nbody × 3).
        xpos, xpos, |m: &Model| 3 * m.nbody();
        /// Body orientations as quaternions w,x,y,z (nbody × 4).
        xquat, xquat, |m: &Model| 4 * m.nbody();
        /// Body orientations as row-major rotation matrices (nbody × 9).
        xmat, xmat, |m: &Model| 9 * m.nbody();
        /// Body centres of mass in the world (nbody × 3).
        xipos, xipos, |m: &Model| 3 * m.nbody();
        /// Body inertia frames, row-major (nbody × 9).
        ximat, ximat, |m: &Model| 9 * m.nbody();
        /// Geom positions in the world (ngeom × 3).
        geom_xpos, geom_xpos, |m: &Model| 3 * m.ngeom();
        /// Centre of mass of each body's subtree (nbody × 3).
        subtree_com, subtree_com, |m: &Model| 3 * m.nbody();
        /// Force (torque for a hinge) each actuator applies (nu).
        actuator_force, actuator_force, |m: &Model| m.nu();
        /// Velocity of each actuator's transmission (joint speed for a hinge, nu).
        actuator_velocity, actuator_velocity, |m: &Model| m.nu();
        /// Actuator controls (nu): the servo targets of the last step.
        ctrl, ctrl, |m: &Model| m.nu();
    }

    data_slices_mut! {
        /// Generalized positions (nq), to set a state.
        qpos_mut, qpos, |m: &Model| m.nq();
        /// Generalized velocities (nv), to set a state.
        qvel_mut, qvel, |m: &Model| m.nv();
        /// Actuator controls (nu).
        ctrl_mut, ctrl, |m: &Model| m.nu();
        /// External Cartesian force and torque on each body (nbody × 6: force, torque).
        xfrc_applied_mut, xfrc_applied, |m: &Model| 6 * m.nbody();
    }

    /// Position of body `body` in the world.
    pub fn body_pos(&self, body: usize) -> [f64; 3] {
        let p = &self.xpos()[3 * body..3 * body + 3];
        [p[0], p[1], p[2]]
    }

    /// Rotation matrix (row-major) of body `body`.
    pub fn body_mat(&self, body: usize) -> [f64; 9] {
        let mut out = [0.0; 9];
        out.copy_from_slice(&self.xmat()[9 * body..9 * body + 9]);
        out
    }

    /// Number of active contacts.
    pub fn ncon(&self) -> usize {
        self.raw().ncon as usize
    }

    /// Contact `i` (< [`Data::ncon`]) with its normal force.
    pub fn contact(&self, i: usize) -> Result<Contact, SimError> {
        assert!(i < self.ncon(), "contact index out of range");
        // SAFETY: i < ncon, so contact[i] is initialised.
        let c = unsafe { &*self.raw().contact.add(i) };
        let mut f = [0.0f64; 6];
        let (m, d, out) = (self.m(), self.ptr.as_ptr(), f.as_mut_ptr());
        // SAFETY: valid model/data, i < ncon (so it fits an i32), f has 6 elements.
        guard(|| unsafe { ffi::mj_contactForce(m, d, i as i32, out) })?;
        Ok(Contact {
            geom1: c.geom1 as usize,
            geom2: c.geom2 as usize,
            normal_force: f[0],
            pos: c.pos,
            dist: c.dist,
        })
    }

    /// Total count of MuJoCo warnings raised on this state since the last reset
    /// (bad qacc/qpos/qvel, full contact or constraint buffers, ...).
    pub fn warning_count(&self) -> u64 {
        self.raw()
            .warning
            .iter()
            .map(|w| w.number.max(0) as u64)
            .sum()
    }

    /// Names and counts of the warnings raised since the last reset.
    pub fn warnings(&self) -> Vec<(&'static str, u64)> {
        const NAMES: [&str; 8] = [
            "inertia",
            "contactfull",
            "cnstrfull",
            "vgeomfull",
            "badqpos",
            "badqvel",
            "badqacc",
            "badctrl",
        ];
        self.raw()
            .warning
            .iter()
            .zip(NAMES)
            .filter(|(w, _)| w.number > 0)
            .map(|(w, n)| (n, w.number as u64))
            .collect()
    }

    /// True when every position, velocity and acceleration is finite.
    pub fn is_finite(&self) -> bool {
        let nv = self.model.nv();
        // SAFETY: qacc has nv elements.
        let qacc = unsafe { std::slice::from_raw_parts(self.raw().qacc, nv) };
        self.qpos()
            .iter()
            .chain(self.qvel())
            .chain(qacc)
            .all(|x| x.is_finite())
    }

    /// Copies the full state (time, qpos, qvel, act, ctrl, applied forces, warnings)
    /// of `other`, which must belong to the same model, and the model it steps
    /// with (its private copy, if it uses one).
    pub fn copy_from(&mut self, other: &Data<'_>) -> Result<(), SimError> {
        if !std::ptr::eq(self.model, other.model) {
            return Err(SimError::Invalid(
                "cannot copy the state of another model's simulation".into(),
            ));
        }
        // Both private copies are copies of the one shared model, so their
        // sizes agree and MuJoCo copies in place.
        match &other.private {
            Some(src) => match &mut self.private {
                Some(m) => m.copy_from(src)?,
                None => self.private = Some(src.try_clone()?),
            },
            None => self.private = None,
        }
        let (dst, m, src) = (self.ptr.as_ptr(), self.m(), other.ptr.as_ptr());
        // SAFETY: same model, so mj_copyData's sizes match.
        guard(|| unsafe { ffi::mj_copyData(dst, m, src) })?;
        Ok(())
    }

    pub(super) fn as_mut_ptr(&mut self) -> *mut ffi::mjData {
        self.ptr.as_ptr()
    }
}
