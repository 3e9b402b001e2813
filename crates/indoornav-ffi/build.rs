//! Gives the shared library an ELF SONAME: Android's loader refuses libraries without one in apps that target
//! API level 23 or later, and the JNI glue linked against it then names it the same on every system.
fn main() {
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if os == "linux" || os == "android" {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libindoornav_ffi.so");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
