//! MuJoCo's global error and warning hooks, routed into Rust values.
//!
//! By default MuJoCo prints warnings to stdout and a log file, and `exit`s on
//! errors. We install handlers once: warnings are not printed (the per-`mjData`
//! counters in `mjData.warning`, which [`super::Data::warnings`] reads, still
//! count them), and errors unwind (with `resume_unwind`, so no panic message
//! is printed) to [`guard`], which turns them back into a [`SimError`].
//! The same once, our height field contacts take the (height field, mesh)
//! entry of MuJoCo's collision table ([`super::contact_table`]).

use super::error::SimError;
use super::ffi;
use std::ffi::CStr;
use std::os::raw::c_char;
use std::sync::Once;

/// Payload of the panic raised by the error handler.
struct MujocoPanic(String);

extern "C-unwind" fn on_error(msg: *const c_char) {
    // SAFETY: MuJoCo passes a NUL-terminated message.
    let text = unsafe { CStr::from_ptr(msg) }
        .to_string_lossy()
        .into_owned();
    std::panic::resume_unwind(Box::new(MujocoPanic(text)));
}

/// Swallows a warning's text: `mjData.warning` has counted it already.
extern "C-unwind" fn on_warning(_msg: *const c_char) {}

/// Installs the handlers and the height field contacts (idempotent, thread-safe).
pub(crate) fn install() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // SAFETY: written once, before any other MuJoCo call of ours; the
        // handlers match `void (*)(const char*)`. build.rs declares every
        // MuJoCo function C-unwind, so the error handler's unwind may cross them.
        unsafe {
            ffi::mju_user_error = Some(on_error);
            ffi::mju_user_warning = Some(on_warning);
            super::contact_table::install();
        }
    });
}

/// Runs `f`, turning a MuJoCo fatal error inside it into `Err`.
pub(crate) fn guard<T>(f: impl FnOnce() -> T) -> Result<T, SimError> {
    install();
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|payload| {
        match payload.downcast::<MujocoPanic>() {
            Ok(p) => SimError::Mujoco(p.0),
            Err(other) => std::panic::resume_unwind(other),
        }
    })
}
