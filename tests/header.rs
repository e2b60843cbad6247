//! `include/bpm.h` is generated from `src/ffi` by cbindgen and checked in. This test regenerates
//! it in memory and fails when the checked-in file differs; `BPM_UPDATE_HEADER=1 cargo test
//! --test header` writes the new header instead.
//!
//! cbindgen is given `src/ffi/mod.rs`, which it follows into the modules it declares, rather
//! than the whole crate: every exported item lives in `src/ffi`, and cbindgen exports every
//! `pub const` it parses, while the stores' internal constants have no place in the C API.

use std::path::Path;

fn generate() -> Vec<u8> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    // `src/ffi/mod.rs` and the modules it declares.
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(dir.join("src/ffi/mod.rs"))
        .generate()
        .expect("cbindgen could not generate the header");
    let mut out = Vec::new();
    bindings.write(&mut out);
    out
}

#[test]
fn header_is_up_to_date() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("include/bpm.h");
    let fresh = generate();
    if std::env::var_os("BPM_UPDATE_HEADER").is_some_and(|v| v == "1") {
        if std::fs::read(&path).ok().as_deref() != Some(&fresh[..]) {
            std::fs::write(&path, &fresh).expect("writing include/bpm.h");
            eprintln!("wrote {}", path.display());
        }
        return;
    }
    let current = std::fs::read(&path).unwrap_or_default();
    if current != fresh {
        let fresh_text = String::from_utf8_lossy(&fresh);
        let current_text = String::from_utf8_lossy(&current);
        let first_diff = fresh_text
            .lines()
            .map(Some)
            .chain(std::iter::repeat(None))
            .zip(
                current_text
                    .lines()
                    .map(Some)
                    .chain(std::iter::repeat(None)),
            )
            .take_while(|(a, b)| a.is_some() || b.is_some())
            .enumerate()
            .find(|(_, (a, b))| a != b)
            .map(|(k, (a, b))| {
                format!(
                    "first difference at line {}:\n  checked in: {}\n  generated:  {}",
                    k + 1,
                    b.unwrap_or("<end of file>"),
                    a.unwrap_or("<end of file>")
                )
            })
            .unwrap_or_else(|| "they differ in line endings".to_owned());
        panic!(
            "include/bpm.h is stale: it differs from what cbindgen generates from src/ffi.\n{first_diff}\n\
             Run `BPM_UPDATE_HEADER=1 cargo test --test header` and commit include/bpm.h."
        );
    }
}

#[test]
fn header_holds_no_internal_items() {
    let header = String::from_utf8(generate()).unwrap();
    for line in header.lines().filter(|l| l.starts_with("#define ")) {
        let name = line.split_whitespace().nth(1).unwrap();
        assert!(name.starts_with("BPM_"), "{name} is not a BPM_ constant");
    }
    for line in header.lines().filter(|l| l.starts_with("typedef ")) {
        assert!(
            line.contains(" Bpm") || line.contains("(*Bpm"),
            "unexpected type in the header: {line}"
        );
    }
}
