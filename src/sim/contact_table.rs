//! The shell's contacts with a height field in MuJoCo's collision table:
//! the (height field, mesh) entry of `mjCOLLISIONFUNC` runs
//! [`super::collide`]'s test on the mesh's hull.

use super::collide::{contacts, Field, Hull, Pose};
use super::ffi;
use std::os::raw::c_int;

/// A hull with the mesh it was built from: its vertices and hull faces as
/// MuJoCo holds them.
struct Cached {
    verts: Vec<f32>,
    faces: Vec<c_int>,
    hull: Hull,
}

thread_local! {
    /// The hull this thread last collided: models are copied per episode, a
    /// mesh is not. It is checked against the mesh's own numbers, not its
    /// address: a freed model's memory is reused by the next.
    static HULL: std::cell::RefCell<Option<Cached>> = const { std::cell::RefCell::new(None) };
}

/// MuJoCo's collision function for (height field `g1`, mesh `g2`): the
/// mesh's hull (its vertices and the convex hull MuJoCo's compiler made,
/// `mesh_graph`) at its pose in the field's frame, [`contacts`], and the
/// contacts in the world frame.
///
/// # Safety
/// MuJoCo calls it from `mj_collision` with a valid model and data, `con`
/// room for `mjMAXCONPAIR` contacts, `g1` a height field geom and `g2` a
/// mesh geom.
unsafe extern "C-unwind" fn hfield_mesh(
    m: *const ffi::mjModel,
    d: *const ffi::mjData,
    con: *mut ffi::mjContact,
    g1: c_int,
    g2: c_int,
    margin: ffi::mjtNum,
) -> c_int {
    let (m, d) = (&*m, &*d);
    let (g1, g2) = (g1 as usize, g2 as usize);
    let hf = *m.geom_dataid.add(g1) as usize;
    let mesh = *m.geom_dataid.add(g2) as usize;
    let (nrow, ncol) = (
        *m.hfield_nrow.add(hf) as usize,
        *m.hfield_ncol.add(hf) as usize,
    );
    let graph_adr = *m.mesh_graphadr.add(mesh);
    if nrow < 2 || ncol < 2 || graph_adr < 0 {
        // A mesh of under 4 vertices has no hull graph.
        return 0;
    }
    let field = Field {
        heights: std::slice::from_raw_parts(
            m.hfield_data.add(*m.hfield_adr.add(hf) as usize),
            nrow * ncol,
        ),
        nrow,
        ncol,
        size: *(m.hfield_size.add(4 * hf) as *const [f64; 4]),
    };
    // The hull graph: numvert, numface, vert_edgeadr, vert_globalid,
    // edge_localid (numvert + 3·numface), face_globalid (3·numface: mesh
    // vertex ids).
    let graph = m.mesh_graph.add(graph_adr as usize);
    let (numvert, numface) = (*graph as usize, *graph.add(1) as usize);
    let face_ids =
        std::slice::from_raw_parts(graph.add(2 + 3 * numvert + 3 * numface), 3 * numface);
    let vertnum = *m.mesh_vertnum.add(mesh) as usize;
    let mesh_verts = std::slice::from_raw_parts(
        m.mesh_vert.add(3 * *m.mesh_vertadr.add(mesh) as usize),
        3 * vertnum,
    );
    // Mesh frame → field frame: rot = mat1ᵀ mat2, pos = mat1ᵀ (pos2 − pos1).
    let pos1 = *(d.geom_xpos.add(3 * g1) as *const [f64; 3]);
    let mat1 = *(d.geom_xmat.add(9 * g1) as *const [f64; 9]);
    let pos2 = *(d.geom_xpos.add(3 * g2) as *const [f64; 3]);
    let mat2 = *(d.geom_xmat.add(9 * g2) as *const [f64; 9]);
    let pose = Pose {
        rot: std::array::from_fn(|k| {
            (0..3)
                .map(|j| mat1[3 * j + k / 3] * mat2[3 * j + k % 3])
                .sum()
        }),
        pos: std::array::from_fn(|i| (0..3).map(|j| mat1[3 * j + i] * (pos2[j] - pos1[j])).sum()),
    };
    let mut found = Vec::new();
    HULL.with(|cache| {
        let mut cache = cache.borrow_mut();
        let fresh = cache
            .as_ref()
            .is_some_and(|c| c.verts == mesh_verts && c.faces == face_ids);
        if !fresh {
            let verts = mesh_verts
                .chunks_exact(3)
                .map(|v| [f64::from(v[0]), f64::from(v[1]), f64::from(v[2])])
                .collect();
            let faces: Vec<[usize; 3]> = face_ids
                .chunks_exact(3)
                .map(|f| [f[0] as usize, f[1] as usize, f[2] as usize])
                .filter(|f| f.iter().all(|&i| i < vertnum))
                .collect();
            *cache = Some(Cached {
                verts: mesh_verts.to_vec(),
                faces: face_ids.to_vec(),
                hull: Hull::new(verts, &faces),
            });
        }
        let hull = &cache.as_ref().expect("filled above").hull;
        contacts(&field, hull, &pose, margin, &mut found);
    });
    for (k, f) in found.iter().enumerate() {
        let c = &mut *con.add(k);
        c.dist = f.dist;
        c.pos = std::array::from_fn(|i| {
            pos1[i] + (0..3).map(|j| mat1[3 * i + j] * f.pos[j]).sum::<f64>()
        });
        c.frame = [0.0; 9];
        for i in 0..3 {
            c.frame[i] = (0..3).map(|j| mat1[3 * i + j] * f.normal[j]).sum();
        }
    }
    found.len() as c_int
}

/// Puts [`hfield_mesh`] in MuJoCo's collision table (callers: once, before
/// any collision).
///
/// # Safety
/// No other thread may be inside MuJoCo while the table is written.
pub(crate) unsafe fn install() {
    let (hf, mesh) = (
        ffi::mjtGeom__mjGEOM_HFIELD as usize,
        ffi::mjtGeom__mjGEOM_MESH as usize,
    );
    ffi::mjCOLLISIONFUNC[hf][mesh] = Some(hfield_mesh);
}
