//! Gives the shared library (the cdylib, `libbpm.so`) its soname, `libbpm.so.<major>`, so that
//! programs linked against it ask for `libbpm.so.0` and an installed tree can carry the usual
//! `libbpm.so -> libbpm.so.0 -> libbpm.so.0.1.0` links. Only ELF targets take the flag.
fn main() {
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    let major = std::env::var("CARGO_PKG_VERSION_MAJOR").unwrap_or_else(|_| "0".into());
    if matches!(
        os.as_str(),
        "linux" | "freebsd" | "netbsd" | "openbsd" | "dragonfly"
    ) {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libbpm.so.{major}");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
