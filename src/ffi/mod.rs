//! The C ABI, declared in `include/bpm.h` (generated from this module by cbindgen).
//!
//! A thin shell over the Rust API and the only place in the crate that handles raw pointers.
//! Modules, after rustls-ffi:
//!
//! - `status`: [`BpmStatus`], the code every fallible function returns, with stable numbers.
//! - `error`: the thread-local last error behind [`bpm_last_error_message`].
//! - `panic`: `ffi_guard!`, the panic boundary every export is wrapped in.
//! - `ptr`: pointer and size checks, and the unaligned reads and writes of caller memory.
//! - `store`: the [`BpmStore`] handle and its functions.
//! - `scene`: the scene structs (camera, materials, media, emitters), checked into a Rust scene.
//! - `tracer`: rays, hits and the host's batched tracer callbacks.
//! - `renderer`: render parameters and stats, and the [`BpmRenderer`] handle.
//! - `capture`: a renderer's phase captures, written to files.
//!
//! # Conventions
//!
//! - Names: `bpm_` for functions, `Bpm` for types, `BPM_` for constants.
//! - Every fallible function returns a [`BpmStatus`]; `BPM_OK` is 0. On failure,
//!   [`bpm_last_error_message`] gives the reason, per thread. Out-parameters are written only
//!   on success; the exception is `BPM_ERROR_BUFFER_TOO_SMALL`, which reports the size needed.
//! - Every pointer is checked for NULL, every count and stride for range, every coordinate for
//!   NaN and infinity, before anything is written.
//! - Enumerations that C passes in (store kinds) arrive as integers and are converted with
//!   `TryFrom`; an unknown value is an error, never undefined behaviour.
//! - Handles are opaque, created by `_build` and destroyed by `_release`, which accepts NULL.
//! - No panic unwinds into C: a caught panic returns `BPM_ERROR_INTERNAL`.
//! - Callbacks take the caller's `void *user` first.
//! - Each function's documentation states its thread-safety.

#![deny(unsafe_op_in_unsafe_fn)]
#![warn(clippy::undocumented_unsafe_blocks)]

mod capture;
mod error;
mod panic;
mod ptr;
mod queries;
mod renderer;
mod scene;
mod status;
mod store;
mod store_types;
mod tracer;

pub use capture::{
    bpm_renderer_set_capture, bpm_renderer_write_capture, bpm_renderer_write_volume_capture,
};
pub use error::{bpm_clear_error, bpm_last_error_message, last_error};
pub use renderer::{
    bpm_render_params_default, bpm_renderer_create, bpm_renderer_image, bpm_renderer_paths_cut,
    bpm_renderer_release, bpm_renderer_run_phase_index, bpm_renderer_run_phases,
    bpm_renderer_set_phase_progress, bpm_renderer_stats, BpmPhaseProgressFn, BpmProgressFn,
    BpmRenderParams, BpmRenderStats, BpmRenderer, BPM_INTEGRATOR_PATH, BPM_INTEGRATOR_PHOTON,
    BPM_RADIUS_DENSITY, BPM_RADIUS_FOOTPRINT,
};
pub use scene::{
    BpmCamera, BpmEmitter, BpmMaterial, BpmMedium, BpmScene, BPM_EMITTER_POINT,
    BPM_EMITTER_TRIANGLE, BPM_MATERIAL_DIELECTRIC, BPM_MATERIAL_DIFFUSE, BPM_MATERIAL_GLOSSY,
    BPM_MATERIAL_MIRROR, BPM_MAX_MEDIA, BPM_VACUUM,
};
pub use status::{bpm_status_name, BpmStatus};
pub use store::{
    bpm_store_build, bpm_store_build_for, bpm_store_for_each_point, bpm_store_for_each_segment,
    bpm_store_params_default, bpm_store_query_point, bpm_store_query_points,
    bpm_store_query_segment, bpm_store_query_segments, bpm_store_release,
    bpm_store_release_build_scratch, bpm_store_stats, BpmStore, BPM_MAX_COORD, BPM_MAX_PHOTONS,
    BPM_QUERIES_POINTS, BPM_QUERIES_POINTS_AND_SEGMENTS, BPM_QUERIES_SEGMENTS,
    BPM_STORE_BRUTE_FORCE, BPM_STORE_HASHED_GRID, BPM_STORE_HASH_TREE, BPM_STORE_KD_TREE,
};
pub use store_types::{BpmPointHitFn, BpmSegment, BpmSegmentHitFn, BpmStoreParams, BpmStoreStats};
pub use tracer::{BpmHit, BpmIntersectFn, BpmOccludedFn, BpmRay, BpmTracer, BPM_MISS};

/// Major version of the library this header belongs to (`bpm_version() >> 16`).
pub const BPM_VERSION_MAJOR: u32 = 0;
/// Minor version of the library this header belongs to (`(bpm_version() >> 8) & 0xff`).
pub const BPM_VERSION_MINOR: u32 = 1;
/// Patch version of the library this header belongs to (`bpm_version() & 0xff`).
pub const BPM_VERSION_PATCH: u32 = 0;

/// The version of the linked library: `major << 16 | minor << 8 | patch`. Compare it with the
/// `BPM_VERSION_*` constants of the header a program was compiled with; a different major
/// version (or, before 1.0, a different minor version) is incompatible.
///
/// Thread safety: may be called from any thread at any time.
#[no_mangle]
pub extern "C" fn bpm_version() -> u32 {
    panic::ffi_guard!(0, {
        BPM_VERSION_MAJOR << 16 | BPM_VERSION_MINOR << 8 | BPM_VERSION_PATCH
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn version_constants_follow_cargo() {
        assert_eq!(
            BPM_VERSION_MAJOR.to_string(),
            env!("CARGO_PKG_VERSION_MAJOR")
        );
        assert_eq!(
            BPM_VERSION_MINOR.to_string(),
            env!("CARGO_PKG_VERSION_MINOR")
        );
        assert_eq!(
            BPM_VERSION_PATCH.to_string(),
            env!("CARGO_PKG_VERSION_PATCH")
        );
        const { assert!(BPM_VERSION_MINOR < 256 && BPM_VERSION_PATCH < 256) };
        let part = |s: &str| s.parse::<u32>().unwrap();
        let packed = part(env!("CARGO_PKG_VERSION_MAJOR")) << 16
            | part(env!("CARGO_PKG_VERSION_MINOR")) << 8
            | part(env!("CARGO_PKG_VERSION_PATCH"));
        assert_eq!(bpm_version(), packed);
    }
}
