//! Generates the FMI 2.0 types and function typedefs from `include/` so that
//! every export can be pinned to the standard's signature at compile time.

use std::env;
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=include");
    let bindings = bindgen::Builder::default()
        .header("include/fmi2Functions.h")
        .allowlist_type("fmi2.*")
        .allowlist_var("fmi2.*")
        // An out-of-range enum value arriving from C must not be undefined behaviour.
        .newtype_enum("fmi2.*")
        .derive_default(true)
        .layout_tests(false)
        .generate()
        .unwrap_or_else(|e| {
            panic!(
                "bindgen failed on include/fmi2Functions.h ({e}); it needs libclang: \
                 apt-get install -y libclang-dev"
            )
        });
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    bindings
        .write_to_file(out.join("fmi2.rs"))
        .expect("write fmi2.rs into OUT_DIR");
}
