//! Only the `fmi2*` functions of this crate may be exported from the shared
//! library: hide every symbol of the static libraries it links.
fn main() {
    println!("cargo:rustc-cdylib-link-arg=-Wl,--exclude-libs=ALL");
}
