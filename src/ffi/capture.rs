//! Phase captures through the C ABI: one phase's photon-store workload kept by a renderer and
//! written to a file for outside benchmarks (the format is `PhaseCapture`'s, restated below).

use super::error::{fail, status_of};
use super::panic::ffi_guard;
use super::ptr::require;
use super::renderer::{BpmRenderer, Integrator};
use super::status::BpmStatus;

/// Turns the capture of each phase's store workload on (nonzero) or off. With it on, each
/// phase keeps its camera photons (centres and radii) and the light pass's queries (light hits
/// and light path segments) until the next phase, for `bpm_renderer_write_capture`. The image
/// does not change. The path tracer has no store: `BPM_ERROR_INVALID_ARGUMENT`.
///
/// Thread safety: one thread at a time per renderer.
///
/// # Safety
/// `renderer` is NULL or a live handle.
#[no_mangle]
pub unsafe extern "C" fn bpm_renderer_set_capture(
    renderer: *mut BpmRenderer,
    enabled: u32,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_renderer_set_capture", || {
            require(renderer, "renderer")?;
            // SAFETY: checked non-NULL; a live handle used by one thread at a time.
            let r = unsafe { &mut *renderer };
            match &mut r.integrator {
                Integrator::Photon(p) => {
                    p.set_capture(enabled != 0);
                    Ok(())
                }
                Integrator::Path(_) => Err(fail(
                    BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                    "the path tracer builds no photon store to capture",
                )),
            }
        })
    })
}

/// The body of both capture writers: the surface capture, or with `volume` its volume part.
///
/// # Safety
/// As for `bpm_renderer_write_capture`.
unsafe fn write_capture_file(
    renderer: *const BpmRenderer,
    path: *const std::ffi::c_char,
    function: &str,
    volume: bool,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of(function, || {
            require(renderer, "renderer")?;
            require(path, "path")?;
            // SAFETY: checked non-NULL; the caller passes a NUL-terminated string.
            let path = unsafe { std::ffi::CStr::from_ptr(path) }
                .to_str()
                .map_err(|_| fail(BpmStatus::BPM_ERROR_INVALID_ARGUMENT, "path is not UTF-8"))?;
            // SAFETY: checked non-NULL; a live handle.
            let r = unsafe { &*renderer };
            let captured = match &r.integrator {
                Integrator::Photon(p) if volume => p.captured_volume(),
                Integrator::Photon(p) => p.captured(),
                Integrator::Path(_) => None,
            }
            .ok_or_else(|| {
                fail(
                    BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                    if volume {
                        "no phase with volume photons has run with capture on (bpm_renderer_set_capture)"
                    } else {
                        "no phase has run with capture on (bpm_renderer_set_capture)"
                    },
                )
            })?;
            let io = |e: std::io::Error| fail(BpmStatus::BPM_ERROR_IO, format!("{path}: {e}"));
            let file = std::fs::File::create(path).map_err(io)?;
            let mut w = std::io::BufWriter::new(file);
            captured.write_to(&mut w).map_err(io)?;
            std::io::Write::flush(&mut w).map_err(io)
        })
    })
}

/// Writes the last captured phase to the file `path` (a NUL-terminated UTF-8 string), in the
/// little-endian format: magic `BPMCAPT1`; u64 photon, point and segment counts; per photon
/// f32 x, y, z, radius; per point f32 x, y, z; per segment f32 origin x, y, z, unit direction
/// x, y, z, tmin, tmax.
///
/// Returns `BPM_ERROR_INVALID_ARGUMENT` when no phase has run with capture on, and
/// `BPM_ERROR_IO` when the file cannot be written.
///
/// Thread safety: one thread at a time per renderer.
///
/// # Safety
/// `renderer` is NULL or a live handle; `path` is NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn bpm_renderer_write_capture(
    renderer: *const BpmRenderer,
    path: *const std::ffi::c_char,
) -> BpmStatus {
    // SAFETY: forwarded under the same contract.
    unsafe { write_capture_file(renderer, path, "bpm_renderer_write_capture", false) }
}

/// Writes the volume part of the last captured phase to the file `path` (a NUL-terminated
/// UTF-8 string), in the format of `bpm_renderer_write_capture`: its volume photons (camera
/// photons in media) and, as segment queries, the light path segments that gathered from them;
/// no point queries.
///
/// Returns `BPM_ERROR_INVALID_ARGUMENT` when no phase with volume photons has run with capture
/// on, and `BPM_ERROR_IO` when the file cannot be written.
///
/// Thread safety: one thread at a time per renderer.
///
/// # Safety
/// `renderer` is NULL or a live handle; `path` is NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn bpm_renderer_write_volume_capture(
    renderer: *const BpmRenderer,
    path: *const std::ffi::c_char,
) -> BpmStatus {
    // SAFETY: forwarded under the same contract.
    unsafe { write_capture_file(renderer, path, "bpm_renderer_write_volume_capture", true) }
}
