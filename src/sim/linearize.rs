//! Discrete-time linearization of the dynamics around a state (`mjd_transitionFD`).

use super::callbacks::guard;
use super::data::Data;
use super::error::SimError;
use super::ffi;
use nalgebra::DMatrix;

/// `x⁺ ≈ A x + B u` for one time step, in MuJoCo's tangent-space state
/// `x = [dq (nv), qvel (nv), act (na)]` around the current state of `data`.
pub struct Linearization {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
}

/// Finite-difference linearization of one `mj_step` at the current state and controls.
/// `eps` is the perturbation; `centered` uses central differences.
pub fn transition_fd(
    data: &mut Data<'_>,
    eps: f64,
    centered: bool,
) -> Result<Linearization, SimError> {
    let m = data.model();
    let n = 2 * m.nv() + m.na();
    let nu = m.nu();
    // MuJoCo writes row-major matrices.
    let mut a = vec![0.0; n * n];
    let mut b = vec![0.0; n * nu];
    let (mp, dp) = (m.as_ptr(), data.as_mut_ptr());
    // SAFETY: valid model and data; a and b have the sizes mujoco.h requires;
    // C and D are not requested.
    guard(|| unsafe {
        ffi::mjd_transitionFD(
            mp,
            dp,
            eps,
            centered as u8,
            a.as_mut_ptr(),
            b.as_mut_ptr(),
            std::ptr::null_mut(),
            std::ptr::null_mut(),
        )
    })?;
    Ok(Linearization {
        a: DMatrix::from_row_slice(n, n, &a),
        b: DMatrix::from_row_slice(n, nu, &b),
    })
}
