//! MuJoCo's own renderer (`mjv_*` scene, `mjr_*` OpenGL context) drawing
//! offscreen into memory through OSMesa, Mesa's software OpenGL: no display,
//! no GPU. [`Renderer`] draws a [`Data`] whose body poses were set from a
//! log ([`Data::set_body_poses`]) or computed by a simulation.
//!
//! An OSMesa context is bound to the thread that makes it current: a
//! `Renderer` holds raw pointers, so it is neither `Send` nor `Sync`, and
//! each [`Renderer::render`] makes its own context current first (several
//! renderers may take turns on one thread).

use super::callbacks::guard;
use super::data::Data;
use super::error::SimError;
use super::ffi;
use super::model::Model;
use std::ffi::{c_void, CString};
use std::os::raw::{c_int, c_uint};

/// OSMesa's API (`GL/osmesa.h`), linked from `libOSMesa` by build.rs; it is
/// not in mujoco.h, so bindgen does not see it.
mod osmesa {
    use std::ffi::c_void;
    use std::os::raw::{c_int, c_uchar, c_uint};

    /// `OSMesaContext`: an opaque pointer.
    pub type Context = *mut c_void;
    /// `OSMESA_RGBA` (= `GL_RGBA`).
    pub const RGBA: c_uint = 0x1908;
    /// `GL_UNSIGNED_BYTE`.
    pub const UNSIGNED_BYTE: c_uint = 0x1401;

    extern "C" {
        pub fn OSMesaCreateContextExt(
            format: c_uint,
            depth_bits: c_int,
            stencil_bits: c_int,
            accum_bits: c_int,
            sharelist: Context,
        ) -> Context;
        pub fn OSMesaMakeCurrent(
            ctx: Context,
            buffer: *mut c_void,
            kind: c_uint,
            width: c_int,
            height: c_int,
        ) -> c_uchar;
        pub fn OSMesaDestroyContext(ctx: Context);
    }
}

/// Largest side of a rendered image (pixels): far above any video's, and
/// within what Mesa's software renderer allocates (16 384).
pub const MAX_SIDE: usize = 8192;

/// Where the camera looks from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum View {
    /// MuJoCo's free camera looking at `lookat` (world, m) from `distance`
    /// (m), `azimuth` and `elevation` (degrees, MuJoCo's conventions:
    /// azimuth 90 looks along +y, a negative elevation looks down).
    Orbit {
        lookat: [f64; 3],
        distance: f64,
        azimuth: f64,
        elevation: f64,
    },
    /// Camera `id` of the model (see [`camera_id`]).
    Fixed(usize),
}

/// The id of the model's camera `name`, if it has one; a camera that moves
/// otherwise than fixed to its body (MJCF `mode="track"`, `"targetbody"` …)
/// is refused: its pose is computed here only from its body's.
pub fn camera_id(model: &Model, name: &str) -> Result<Option<usize>, SimError> {
    let Ok(cname) = CString::new(name) else {
        return Ok(None);
    };
    let obj = ffi::mjtObj__mjOBJ_CAMERA as c_int;
    // SAFETY: valid model, NUL-terminated name, a known object type.
    let id = guard(|| unsafe { ffi::mj_name2id(model.as_ptr(), obj, cname.as_ptr()) })?;
    if id < 0 {
        return Ok(None);
    }
    let id = id as usize;
    let ncam = model.raw().ncam.max(0) as usize;
    if model.array(model.raw().cam_mode, ncam)[id] != ffi::mjtCamLight__mjCAMLIGHT_FIXED as c_int {
        return Err(SimError::Invalid(format!(
            "camera '{name}' moves by itself (its mode is not \"fixed\"): only a camera fixed to its body can be replayed"
        )));
    }
    Ok(Some(id))
}

/// An offscreen OpenGL context with MuJoCo's scene and rendering context for
/// one model, drawing `width × height` RGB images.
pub struct Renderer {
    ctx: osmesa::Context,
    /// OSMesa's own (window) buffer: MuJoCo draws into its offscreen
    /// framebuffer instead, but a context needs one to be made current.
    window: Vec<u8>,
    scene: Box<ffi::mjvScene>,
    con: Box<ffi::mjrContext>,
    opt: ffi::mjvOption,
    width: usize,
    height: usize,
    /// The last image read back, rows bottom first as OpenGL gives them.
    pixels: Vec<u8>,
    /// The image turned top row first.
    image: Vec<u8>,
    /// The sizes of the model the context was made for: a state of another
    /// (meshes, textures or height fields MuJoCo did not upload) is refused.
    sizes: Sizes,
}

/// The counts of a model that its scene and rendering context depend on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Sizes {
    nbody: c_int,
    ngeom: c_int,
    nsite: c_int,
    ncam: c_int,
    nlight: c_int,
    nmesh: c_int,
    nhfield: c_int,
    ntex: c_int,
    nskin: c_int,
}

impl Sizes {
    fn of(model: &Model) -> Sizes {
        let r = model.raw();
        Sizes {
            nbody: r.nbody,
            ngeom: r.ngeom,
            nsite: r.nsite,
            ncam: r.ncam,
            nlight: r.nlight,
            nmesh: r.nmesh,
            nhfield: r.nhfield,
            ntex: r.ntex,
            nskin: r.nskin,
        }
    }
}

/// Side of OSMesa's window buffer (pixels): small, it is never drawn into.
const WINDOW_SIDE: usize = 16;

/// Geoms the scene holds at most (the robot has a few dozen).
const MAX_GEOMS: c_int = 2000;

impl Renderer {
    /// A renderer of `model`'s meshes, textures and height fields (uploaded
    /// now: a model whose heights change per episode, as the terrain task's
    /// copy does, is given as that episode's copy) for images of
    /// `width × height` pixels, with shadows or without (a software renderer
    /// spends about half of a frame on them).
    pub fn new(
        model: &Model,
        width: usize,
        height: usize,
        shadows: bool,
    ) -> Result<Renderer, SimError> {
        if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
            return Err(SimError::Invalid(format!(
                "an image of {width}×{height} pixels: each side must be from 1 to {MAX_SIDE}"
            )));
        }
        // The offscreen framebuffer's size and sampling are the model's
        // (`visual/global` and `visual/quality`): set them on a copy.
        let sized = model.try_clone()?;
        {
            // SAFETY: `sized` is this function's own copy; vis is plain data.
            let vis = unsafe { &mut (*(sized.as_ptr() as *mut ffi::mjModel)).vis };
            vis.global.offwidth = width as c_int;
            vis.global.offheight = height as c_int;
            // Multisampling nearly triples a software-rendered frame.
            vis.quality.offsamples = 0;
            vis.quality.shadowsize = 1024;
        }
        // SAFETY: a format, depth and stencil OSMesa supports; no shared context.
        let ctx =
            unsafe { osmesa::OSMesaCreateContextExt(osmesa::RGBA, 24, 8, 0, std::ptr::null_mut()) };
        if ctx.is_null() {
            return Err(SimError::Gl(
                "OSMesa could not create an OpenGL context (is libosmesa6 installed?)".into(),
            ));
        }
        let mut r = Renderer {
            ctx,
            window: vec![0; WINDOW_SIDE * WINDOW_SIDE * 4],
            // SAFETY: plain C structs, initialised by MuJoCo's defaults below.
            scene: Box::new(unsafe { std::mem::zeroed() }),
            con: Box::new(unsafe { std::mem::zeroed() }),
            opt: unsafe { std::mem::zeroed() },
            width,
            height,
            pixels: vec![0; width * height * 3],
            image: vec![0; width * height * 3],
            sizes: Sizes::of(model),
        };
        r.make_current()?;
        // Text about 1/25 of the image's height.
        let fontscale = if height >= 1000 {
            ffi::mjtFontScale__mjFONTSCALE_250
        } else if height >= 700 {
            ffi::mjtFontScale__mjFONTSCALE_200
        } else if height >= 400 {
            ffi::mjtFontScale__mjFONTSCALE_150
        } else {
            ffi::mjtFontScale__mjFONTSCALE_100
        } as c_int;
        let (scn, con, opt) = (
            &mut *r.scene as *mut _,
            &mut *r.con as *mut _,
            &mut r.opt as *mut _,
        );
        let m = sized.as_ptr();
        // SAFETY: the context is current; the structs are MuJoCo's, set to
        // their defaults before use; `m` is valid for the calls (MuJoCo
        // copies what it keeps into GL objects and the scene's own buffers).
        guard(|| unsafe {
            ffi::mjv_defaultOption(opt);
            ffi::mjv_defaultScene(scn);
            ffi::mjv_makeScene(m, scn, MAX_GEOMS);
            ffi::mjr_defaultContext(con);
            ffi::mjr_makeContext(m, con, fontscale);
            ffi::mjr_setBuffer(ffi::mjtFramebuffer__mjFB_OFFSCREEN as c_int, con);
        })
        .map_err(|e| match e {
            // MuJoCo refuses the OpenGL it was given (too old, no framebuffers).
            SimError::Mujoco(msg) => {
                SimError::Gl(format!("MuJoCo's renderer cannot use it: {msg}"))
            }
            other => other,
        })?;
        if r.con.offWidth < width as c_int || r.con.offHeight < height as c_int {
            return Err(SimError::Gl(format!(
                "the offscreen framebuffer is {}×{}, not the {width}×{height} asked",
                r.con.offWidth, r.con.offHeight
            )));
        }
        let flags = &mut r.scene.flags;
        flags[ffi::mjtRndFlag__mjRND_SHADOW as usize] = u8::from(shadows);
        flags[ffi::mjtRndFlag__mjRND_REFLECTION as usize] = 0;
        flags[ffi::mjtRndFlag__mjRND_SKYBOX as usize] = 0;
        Ok(r)
    }

    /// Image width (pixels).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height (pixels).
    pub fn height(&self) -> usize {
        self.height
    }

    /// Makes this renderer's OpenGL context the thread's current one.
    fn make_current(&mut self) -> Result<(), SimError> {
        let side = WINDOW_SIDE as c_int;
        // SAFETY: a live context and a buffer of side × side RGBA bytes that
        // lives as long as the context.
        let ok = unsafe {
            osmesa::OSMesaMakeCurrent(
                self.ctx,
                self.window.as_mut_ptr() as *mut c_void,
                osmesa::UNSIGNED_BYTE as c_uint,
                side,
                side,
            )
        };
        if ok == 0 {
            return Err(SimError::Gl(
                "OSMesa could not make its OpenGL context current".into(),
            ));
        }
        Ok(())
    }

    /// Draws `data` (its model's world at its current poses) from `view`,
    /// with `text` in the top left corner (MuJoCo's overlay: a column of
    /// titles and a column of values, lines separated by `\n`), and returns
    /// the image: RGB, top row first, `width × height × 3` bytes.
    pub fn render(
        &mut self,
        data: &mut Data<'_>,
        view: &View,
        text: (&str, &str),
    ) -> Result<&[u8], SimError> {
        if Sizes::of(data.physics_model()) != self.sizes {
            return Err(SimError::Invalid(
                "a state of another model than the renderer was made for".into(),
            ));
        }
        if let View::Fixed(id) = *view {
            if id >= self.sizes.ncam.max(0) as usize {
                return Err(SimError::Invalid(format!(
                    "camera {id} out of range (the model has {})",
                    self.sizes.ncam
                )));
            }
        }
        self.make_current()?;
        let mut cam: ffi::mjvCamera = Default::default();
        // SAFETY: plain struct, given MuJoCo's defaults.
        unsafe { ffi::mjv_defaultCamera(&mut cam) };
        match *view {
            View::Orbit {
                lookat,
                distance,
                azimuth,
                elevation,
            } => {
                cam.type_ = ffi::mjtCamera__mjCAMERA_FREE as c_int;
                cam.lookat = lookat;
                cam.distance = distance;
                cam.azimuth = azimuth;
                cam.elevation = elevation;
            }
            View::Fixed(id) => {
                cam.type_ = ffi::mjtCamera__mjCAMERA_FIXED as c_int;
                cam.fixedcamid = id as c_int;
            }
        }
        let title = CString::new(text.0.replace('\0', " ")).unwrap_or_default();
        let value = CString::new(text.1.replace('\0', " ")).unwrap_or_default();
        let viewport = ffi::mjrRect {
            left: 0,
            bottom: 0,
            width: self.width as c_int,
            height: self.height as c_int,
        };
        let m = data.physics_model().as_ptr();
        let d = data.as_mut_ptr();
        let (opt, scn, con) = (
            &self.opt as *const ffi::mjvOption,
            &mut *self.scene as *mut ffi::mjvScene,
            &*self.con as *const ffi::mjrContext,
        );
        let rgb = self.pixels.as_mut_ptr();
        let cam = &mut cam as *mut ffi::mjvCamera;
        // SAFETY: the context is current; model and data belong together;
        // the scene and context were made for a model of the same sizes
        // (checked above), a fixed camera's id is in range; the pixel buffer
        // holds width × height × 3 bytes; the strings are NUL-terminated.
        guard(|| unsafe {
            ffi::mjv_updateScene(
                m,
                d,
                opt,
                std::ptr::null(),
                cam,
                ffi::mjtCatBit__mjCAT_ALL as c_int,
                scn,
            );
            ffi::mjr_render(viewport, scn, con);
            if !text.0.is_empty() || !text.1.is_empty() {
                ffi::mjr_overlay(
                    ffi::mjtFont__mjFONT_NORMAL as c_int,
                    ffi::mjtGridPos__mjGRID_TOPLEFT as c_int,
                    viewport,
                    title.as_ptr(),
                    value.as_ptr(),
                    con,
                );
            }
            ffi::mjr_readPixels(rgb, std::ptr::null_mut(), viewport, con);
        })?;
        let row = self.width * 3;
        for (dst, src) in self
            .image
            .chunks_exact_mut(row)
            .zip(self.pixels.chunks_exact(row).rev())
        {
            dst.copy_from_slice(src);
        }
        Ok(&self.image)
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        // MuJoCo's GL objects are freed with their context current. A drop
        // has no caller to report to: a failure here is dropped too.
        let current = self.make_current().is_ok();
        let (scn, con) = (&mut *self.scene as *mut _, &mut *self.con as *mut _);
        // SAFETY: the scene and context were made by MuJoCo and are freed
        // once; the OSMesa context is destroyed after them.
        let _ = guard(|| unsafe {
            ffi::mjv_freeScene(scn);
            if current {
                ffi::mjr_freeContext(con);
            }
        });
        // SAFETY: a context of ours, destroyed once.
        unsafe { osmesa::OSMesaDestroyContext(self.ctx) };
    }
}

/// Poses set from outside the simulation, for drawing only.
impl Data<'_> {
    /// Places every body at the world pose given for it — `poses` holds
    /// `nbody × 7` values, position xyz and quaternion wxyz per body, body 0
    /// (the world) first, as [`crate::rollout::Trace::poses`] records them —
    /// and everything attached to the bodies with them (geoms, sites,
    /// lights, cameras, as `mj_kinematics` places them), so the renderer
    /// draws the recorded state. Nothing is simulated: the joint positions
    /// stay as they were.
    pub fn set_body_poses(&mut self, poses: &[f64]) -> Result<(), SimError> {
        let m = self.physics_model();
        let r = m.raw();
        let nbody = m.nbody();
        if poses.len() != 7 * nbody {
            return Err(SimError::Invalid(format!(
                "{} pose values for a model of {nbody} bodies ({} expected)",
                poses.len(),
                7 * nbody
            )));
        }
        if poses.iter().any(|v| !v.is_finite()) {
            return Err(SimError::Invalid("a body pose is not finite".into()));
        }
        let (ngeom, nsite) = (m.ngeom(), r.nsite.max(0) as usize);
        let (ncam, nlight) = (r.ncam.max(0) as usize, r.nlight.max(0) as usize);
        let mp = m.as_ptr();
        let d = self.as_mut_ptr();
        // SAFETY: every array is MuJoCo's, of the length mjmodel.h and
        // mjdata.h give it for this model, and indexed within it; `d`
        // belongs to the model `mp` (the state's own); the mju_ functions
        // read and write 3, 4 or 9 numbers at the pointers given.
        guard(|| unsafe {
            let (xpos, xquat, xmat) = ((*d).xpos, (*d).xquat, (*d).xmat);
            for b in 0..nbody {
                let p = &poses[7 * b..7 * b + 7];
                std::ptr::copy_nonoverlapping(p.as_ptr(), xpos.add(3 * b), 3);
                let q = xquat.add(4 * b);
                std::ptr::copy_nonoverlapping(p[3..].as_ptr(), q, 4);
                ffi::mju_normalize4(q);
                ffi::mju_quat2Mat(xmat.add(9 * b), q);
                // The inertial frame, which the camera's centre of mass uses.
                attach(
                    d,
                    b,
                    (*mp).body_ipos.add(3 * b),
                    (*mp).body_iquat.add(4 * b),
                    (*d).xipos.add(3 * b),
                    (*d).ximat.add(9 * b),
                );
            }
            let place = |n: usize,
                         body: *const c_int,
                         pos: *const f64,
                         quat: *const f64,
                         xp: *mut f64,
                         xm: *mut f64| {
                for i in 0..n {
                    attach(
                        d,
                        *body.add(i) as usize,
                        pos.add(3 * i),
                        quat.add(4 * i),
                        xp.add(3 * i),
                        xm.add(9 * i),
                    );
                }
            };
            place(
                ngeom,
                (*mp).geom_bodyid,
                (*mp).geom_pos,
                (*mp).geom_quat,
                (*d).geom_xpos,
                (*d).geom_xmat,
            );
            place(
                nsite,
                (*mp).site_bodyid,
                (*mp).site_pos,
                (*mp).site_quat,
                (*d).site_xpos,
                (*d).site_xmat,
            );
            place(
                ncam,
                (*mp).cam_bodyid,
                (*mp).cam_pos,
                (*mp).cam_quat,
                (*d).cam_xpos,
                (*d).cam_xmat,
            );
            for i in 0..nlight {
                let b = *(*mp).light_bodyid.add(i) as usize;
                let bm = xmat.add(9 * b);
                let xp = (*d).light_xpos.add(3 * i);
                ffi::mju_rotVecMat(xp, (*mp).light_pos.add(3 * i), bm);
                ffi::mju_addTo3(xp, xpos.add(3 * b));
                ffi::mju_rotVecMat((*d).light_xdir.add(3 * i), (*mp).light_dir.add(3 * i), bm);
            }
        })
    }
}

/// World pose (`xp`, `xm`) of a frame at `pos`, `quat` in body `b`'s frame.
///
/// # Safety
/// `d`'s body arrays hold body `b`; the pointers hold 3, 4, 3 and 9 numbers.
unsafe fn attach(
    d: *mut ffi::mjData,
    b: usize,
    pos: *const f64,
    quat: *const f64,
    xp: *mut f64,
    xm: *mut f64,
) {
    let mut q = [0.0f64; 4];
    ffi::mju_rotVecMat(xp, pos, (*d).xmat.add(9 * b));
    ffi::mju_addTo3(xp, (*d).xpos.add(3 * b));
    ffi::mju_mulQuat(q.as_mut_ptr(), (*d).xquat.add(4 * b), quat);
    ffi::mju_quat2Mat(xm, q.as_ptr());
}
