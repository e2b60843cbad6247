//! The C API from C: `tests/c/store_test.c` and `tests/c/render_test.c` (a tiny C host with its
//! own triangle tracer) are compiled as C99 with warnings as errors against
//! `include/bpm.h`, linked with the crate's static library, and run; and the header alone is
//! compiled as C++17.
//!
//! The compiler is the one the `cc` crate finds for the host (honouring `CC`/`CXX`). The static
//! library is the `libbpm.a` that cargo builds next to this test binary: cargo compiles the
//! library with all its crate types (rlib, staticlib, cdylib) for integration tests, so the
//! archive is as fresh as the rlib this test links.

use std::path::{Path, PathBuf};
use std::process::Command;

const WARNINGS: [&str; 4] = ["-Wall", "-Wextra", "-Wpedantic", "-Werror"];

/// The host triple, from `rustc -vV`.
fn host_triple() -> String {
    let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
    let out = Command::new(rustc)
        .arg("-vV")
        .output()
        .expect("running rustc -vV");
    let text = String::from_utf8(out.stdout).expect("rustc -vV output");
    text.lines()
        .find_map(|l| l.strip_prefix("host: "))
        .expect("a host line in rustc -vV")
        .trim()
        .to_owned()
}

fn compiler(cpp: bool) -> cc::Tool {
    let host = host_triple();
    cc::Build::new()
        .cargo_metadata(false)
        .cargo_warnings(false)
        .opt_level(0)
        .debug(true)
        .cpp(cpp)
        .target(&host)
        .host(&host)
        .get_compiler()
}

/// `libbpm.a` of this build: next to the test binary (`target/<profile>/deps/`), or, after a
/// plain `cargo build`, one directory up.
fn static_library() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    let deps = exe.parent().expect("deps directory");
    let candidates = [
        deps.join("libbpm.a"),
        deps.parent().expect("profile directory").join("libbpm.a"),
    ];
    candidates
        .iter()
        .find(|p| p.is_file())
        .cloned()
        .unwrap_or_else(|| {
            panic!(
            "libbpm.a not found (looked for {:?}); it is built with the crate's staticlib crate \
             type, so `cargo build` with the same target directory and profile provides it",
            candidates
        )
        })
}

fn run(mut cmd: Command, what: &str) -> std::process::Output {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: could not run {cmd:?}: {e}"));
    if !out.status.success() {
        panic!(
            "{what} failed ({}):\n{cmd:?}\n--- stdout\n{}\n--- stderr\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    out
}

fn manifest_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Compiles `tests/c/store_test.c` with `extra` flags, runs it, and checks its summary.
fn build_and_run_store_test(name: &str, extra: &[&str]) {
    build_and_run_c_test("tests/c/store_test.c", name, extra, 1000);
}

/// Compiles the C test `source` with `extra` flags, runs it, and checks that its summary has at
/// least `min_checks` passed checks and none failed.
fn build_and_run_c_test(source: &str, name: &str, extra: &[&str], min_checks: usize) {
    let dir = manifest_dir();
    let exe = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let mut cmd = compiler(false).to_command();
    cmd.arg("-std=c99")
        .args(WARNINGS)
        .args(extra)
        .arg("-I")
        .arg(dir.join("include"))
        .arg(dir.join(source))
        .arg(static_library())
        .args(["-lpthread", "-ldl", "-lm"])
        .arg("-o")
        .arg(&exe);
    run(cmd, &format!("compiling {source}"));

    let out = run(Command::new(&exe), source);
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    let summary = stdout.lines().last().unwrap_or_default();
    assert!(
        summary.ends_with(" passed, 0 failed"),
        "unexpected summary: {summary:?}"
    );
    let passed: usize = summary.split_whitespace().next().unwrap().parse().unwrap();
    assert!(passed >= min_checks, "only {passed} checks ran");
}

#[test]
fn c_render_program_passes() {
    build_and_run_c_test("tests/c/render_test.c", "bpm_render_test", &[], 15);
}

#[test]
fn c_store_program_passes() {
    build_and_run_store_test("bpm_store_test", &[]);
}

/// The same program under AddressSanitizer (which also reports leaks, such as a store that
/// `bpm_store_release` did not free) and UndefinedBehaviorSanitizer, where the compiler has their
/// runtimes.
#[test]
fn c_store_program_passes_under_sanitizers() {
    const SANITIZE: [&str; 3] = [
        "-g",
        "-fsanitize=address,undefined",
        "-fno-sanitize-recover=undefined",
    ];
    let probe_src = Path::new(env!("CARGO_TARGET_TMPDIR")).join("bpm_sanitizer_probe.c");
    std::fs::write(&probe_src, "int main(void) { return 0; }\n").unwrap();
    let mut probe = compiler(false).to_command();
    probe
        .args(SANITIZE)
        .arg(&probe_src)
        .arg("-o")
        .arg(probe_src.with_extension(""));
    if !probe.output().is_ok_and(|o| o.status.success()) {
        eprintln!("skipped: the C compiler cannot link -fsanitize=address,undefined here");
        return;
    }
    build_and_run_store_test("bpm_store_test_sanitized", &SANITIZE);
    build_and_run_c_test(
        "tests/c/render_test.c",
        "bpm_render_test_sanitized",
        &SANITIZE,
        15,
    );
}

#[test]
fn header_compiles_as_cpp17() {
    let src = Path::new(env!("CARGO_TARGET_TMPDIR")).join("bpm_header_check.cpp");
    std::fs::write(
        &src,
        "#include \"bpm.h\"\n\
         static_assert(sizeof(BpmSegment) == 32, \"BpmSegment layout\");\n\
         static_assert(sizeof(BpmStoreParams) == 32, \"BpmStoreParams layout\");\n\
         static_assert(BPM_OK == 0, \"BPM_OK\");\n\
         int main() { return bpm_version() == 0 ? 1 : 0; }\n",
    )
    .unwrap();
    let mut cmd = compiler(true).to_command();
    cmd.args(["-x", "c++", "-std=c++17"])
        .args(WARNINGS)
        .arg("-fsyntax-only")
        .arg("-I")
        .arg(manifest_dir().join("include"))
        .arg(&src);
    run(cmd, "compiling include/bpm.h as C++17");
}

/// The C example in README.md compiles with warnings as errors and prints what it says.
#[test]
fn readme_example_compiles_and_runs() {
    let readme = std::fs::read_to_string(manifest_dir().join("README.md")).unwrap();
    let start = readme.find("```c\n").expect("a C example in README.md") + 5;
    let len = readme[start..].find("```").expect("end of the C example");
    let src = Path::new(env!("CARGO_TARGET_TMPDIR")).join("bpm_readme_example.c");
    std::fs::write(&src, &readme[start..start + len]).unwrap();
    let exe = src.with_extension("");
    let mut cmd = compiler(false).to_command();
    cmd.arg("-std=c99")
        .args(WARNINGS)
        .arg("-I")
        .arg(manifest_dir().join("include"))
        .arg(&src)
        .arg(static_library())
        .args(["-lpthread", "-ldl", "-lm"])
        .arg("-o")
        .arg(&exe);
    run(cmd, "compiling the README example");
    let out = run(Command::new(&exe), "the README example");
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        "2 photons contain the point"
    );
}
