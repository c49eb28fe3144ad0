//! Generates the MuJoCo FFI bindings from Debian's headers, links OSMesa
//! (offscreen OpenGL, for `render`) and points the final binaries at the
//! project's libtorch.

use std::path::Path;

const MUJOCO_HEADER: &str = "/usr/include/mujoco/mujoco.h";
/// OSMesa, Mesa's offscreen OpenGL, which `render` draws with (src/sim/render.rs).
const OSMESA_HEADER: &str = "/usr/include/GL/osmesa.h";

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed={MUJOCO_HEADER}");

    if !Path::new(MUJOCO_HEADER).exists() {
        eprintln!(
            "error: {MUJOCO_HEADER} not found: install MuJoCo with \
             `apt-get install libmujoco-dev libclang-dev` (or run scripts/setup.sh)"
        );
        std::process::exit(1);
    }
    println!("cargo:rustc-link-lib=dylib=mujoco");
    if !Path::new(OSMESA_HEADER).exists() {
        eprintln!(
            "error: {OSMESA_HEADER} not found: install OSMesa with \
             `apt-get install libosmesa6-dev` (or run scripts/setup.sh)"
        );
        std::process::exit(1);
    }
    println!("cargo:rustc-link-lib=dylib=OSMesa");

    let bindings = bindgen::Builder::default()
        .header(MUJOCO_HEADER)
        .clang_arg("-I/usr/include")
        .allowlist_function("mj.*")
        .allowlist_type("mj.*")
        .allowlist_var("mj.*")
        .allowlist_var("mju_user_.*")
        // mju_error unwinds (see src/sim/callbacks.rs): every MuJoCo call may unwind.
        .override_abi(bindgen::Abi::CUnwind, "mj.*")
        .derive_default(true)
        .layout_tests(false)
        .generate()
        .unwrap_or_else(|e| {
            eprintln!("error: bindgen failed on {MUJOCO_HEADER}: {e} (is libclang-dev installed?)");
            std::process::exit(1);
        });
    let out = Path::new(&std::env::var("OUT_DIR").unwrap()).join("mujoco_bindings.rs");
    bindings.write_to_file(&out).expect("write bindings");

    // torch-sys links libtorch but sets no rpath on our binaries: without it
    // they would load whatever libtorch the loader finds first.
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
    }
}
