//! The renderer through the C ABI: its parameters and stats, and the `BpmRenderer` handle
//! that runs phases (photon mapping) or passes (the reference path tracer).
//!
//! Scene data is checked and copied at `bpm_renderer_create`; afterwards the caller's arrays may
//! be freed. The tracer table is copied too, but its `ctx` must stay valid until the renderer
//! is released: the renderer calls the callbacks from its worker threads, several at once.

use super::error::{fail, status_of, Failure, FfiResult};
use super::panic::ffi_guard;
use super::ptr::{read_at, require, require_for, write_at};
use super::scene::{input_failure, scene_from, BpmScene};
use super::status::BpmStatus;
use super::store_types::{BpmStoreParams, BpmStoreStats};
use super::tracer::{
    BpmTracer, HostTracer, HIT_TOO_FAR, HIT_T_OUT_OF_RANGE, HIT_ZERO_NORMAL, INVALID_HIT,
};
use crate::render::tracer::TraceError;
use crate::render::{PathTracer, ProgressFn, RadiusPolicy, RenderError, RenderParams, Renderer};
use crate::store::{BuildError, MAX_COORD};
use std::ffi::{c_int, c_void};
use std::sync::Arc;

/// Integrator: bidirectional photon mapping with the photon store (the default).
pub const BPM_INTEGRATOR_PHOTON: u32 = 0;
/// Integrator: the unbiased reference path tracer (next-event estimation with MIS).
pub const BPM_INTEGRATOR_PATH: u32 = 1;

/// Radius policy: `radius_scale` pixel footprints at the photon's distance (the default).
pub const BPM_RADIUS_FOOTPRINT: u32 = 0;
/// Radius policy: footprint radii rescaled by the local photon density (see the crate docs of
/// `RadiusPolicy::Density`: `r * sqrt(k / max(n, 1))` clamped to `[r/2, 2r]`).
pub const BPM_RADIUS_DENSITY: u32 = 1;

/// Render parameters; start from `bpm_render_params_default`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BpmRenderParams {
    /// The photon store of each phase.
    pub store: BpmStoreParams,
    /// `BPM_INTEGRATOR_PHOTON` or `BPM_INTEGRATOR_PATH`.
    pub integrator: u32,
    /// Camera samples per pixel per phase that leave photons (>= 1). Photon mapping traces
    /// twice as many: the others add only what the camera sees itself (emission directly or
    /// through specular chains, direct light, single scattering in media), which lowers the
    /// noise of small bright features such as a light's glints in glass for a camera path and
    /// a shadow ray each.
    pub samples_per_pixel: u32,
    /// Light paths per phase (photon mapping); 0 (the default): one per camera sample,
    /// `width * height * samples_per_pixel * 2` (every camera sample counted, as in the
    /// progress total), or `width * height * samples_per_pixel` in a scene with a scattering
    /// medium, where light paths cost more (each segment is also a beam query).
    pub light_paths: u32,
    /// Most bounces of a path (>= 1): a safety net, since Russian roulette ends paths; paths it
    /// cuts are counted by `bpm_renderer_paths_cut`.
    pub max_depth: u32,
    /// Russian roulette starts after this many bounces.
    pub rr_depth: u32,
    /// Initial photon radius in pixel footprints (> 0). Photons inside a surface, whose
    /// neighbours within two pixels all lie on it (away from edges, corners and occluders),
    /// get twice that, and volume photons (in a scattering medium) four times.
    pub radius_scale: f32,
    /// Progressive radius exponent in (0, 1]; 2/3 by default.
    pub alpha: f32,
    pub seed: u64,
    /// `BPM_RADIUS_FOOTPRINT` or `BPM_RADIUS_DENSITY`.
    pub radius_policy: u32,
    /// Worker threads (0..=1024); 0 uses all cores. The image does not depend on it.
    pub threads: u32,
    /// Nonzero: one photon store per material, built in parallel largest first (the paper's
    /// parallel option); a light hit gathers from its material's store only.
    pub group_by_material: u32,
    /// Light hits a photon's kernel must hold in a phase for the photon to use a disc of half
    /// or a quarter of its radius (0: always the full radius); each half of the light paths
    /// chooses the disc for the other half's estimate, so the choice adds no bias.
    pub adaptive_hits: u32,
    /// The most bytes a phase may need, estimated at `bpm_renderer_create` from the image size,
    /// the samples per pixel, the radius scale and the worker threads (camera photons, photon
    /// store, the light pass's batches of gathers, film); past it create fails with
    /// `BPM_ERROR_OUT_OF_MEMORY`. 0 means no limit; the default is 8 GiB. The light pass
    /// keeps a fixed number of batches in flight, so memory does not grow with `light_paths`.
    pub memory_limit: u64,
}

/// What a renderer did over its phases, with CPU seconds per stage in the paper's Table 1
/// categories (summed over worker threads; store build is wall time).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BpmRenderStats {
    pub phases: u64,
    pub camera_photons: u64,
    pub light_paths: u64,
    pub gathers: u64,
    pub photon_search_seconds: f64,
    pub photon_tracing_seconds: f64,
    pub store_build_seconds: f64,
    pub geometry_seconds: f64,
    pub luminance_seconds: f64,
    pub camera_pass_seconds: f64,
    /// The last phase's store (of surface photons).
    pub store: BpmStoreStats,
    /// Camera photons in media, over all phases (not counted in `camera_photons`).
    pub volume_photons: u64,
}

/// Called after each phase with the phases done and asked for; nonzero cancels the rest.
pub type BpmProgressFn =
    Option<unsafe extern "C" fn(user: *mut c_void, done: u32, total: u32) -> c_int>;

/// Called inside a phase (pass) of `bpm_renderer_run_phases` or `bpm_renderer_run_phase_index`
/// after every chunk of work items (1024 camera samples or light paths), with the items done
/// so far in this phase and the phase's total (photon mapping: `width * height *
/// samples_per_pixel * 2 + light_paths`, every camera sample counted, plus the extra camera
/// samples in pixels that see a specular surface first, at most a quarter of the camera
/// samples; path tracing: `width * height * samples_per_pixel`).
/// Nonzero cancels the phase: the run returns `BPM_ERROR_CANCELLED` and the image keeps the
/// phases before it.
///
/// It is called from the renderer's worker threads (not necessarily the calling thread), one
/// call at a time per renderer; it must not call into the same renderer, nor unwind out.
pub type BpmPhaseProgressFn =
    Option<unsafe extern "C" fn(user: *mut c_void, done: u64, total: u64) -> c_int>;

/// The in-phase progress callback and its `user` pointer.
struct PhaseProgress {
    f: unsafe extern "C" fn(user: *mut c_void, done: u64, total: u64) -> c_int,
    user: *mut c_void,
}

impl PhaseProgress {
    /// True when the callback asks to cancel.
    fn call(&self, done: u64, total: u64) -> bool {
        // SAFETY: the caller's callback with the caller's `user` (see the Send impl below).
        unsafe { (self.f)(self.user, done, total) != 0 }
    }
}

// SAFETY: the documented contract of `bpm_renderer_set_phase_progress` is that the callback
// may be called from any worker thread with `user` (one call at a time, which the renderer
// ensures).
unsafe impl Send for PhaseProgress {}
// SAFETY: as above.
unsafe impl Sync for PhaseProgress {}

/// The integrator a renderer runs.
pub(crate) enum Integrator {
    Photon(Box<Renderer>),
    Path(Box<PathTracer>),
}

/// A renderer: a scene, its parameters, the host's tracer, and the image so far.
///
/// Created by `bpm_renderer_create`, destroyed by `bpm_renderer_release`. One thread at a time
/// may call functions on one renderer; it runs its own worker threads inside.
pub struct BpmRenderer {
    pub(crate) integrator: Integrator,
    pixels: usize,
}

fn params_from(p: &BpmRenderParams) -> FfiResult<(RenderParams, bool)> {
    let store = p.store.to_params()?;
    let path = match p.integrator {
        BPM_INTEGRATOR_PHOTON => false,
        BPM_INTEGRATOR_PATH => true,
        k => {
            return Err(fail(
                BpmStatus::BPM_ERROR_UNKNOWN_KIND,
                format!("integrator {k} is not a BPM_INTEGRATOR_* constant"),
            ))
        }
    };
    let radius_policy = match p.radius_policy {
        BPM_RADIUS_FOOTPRINT => RadiusPolicy::Footprint,
        BPM_RADIUS_DENSITY => RadiusPolicy::Density,
        k => {
            return Err(fail(
                BpmStatus::BPM_ERROR_UNKNOWN_KIND,
                format!("radius policy {k} is not a BPM_RADIUS_* constant"),
            ))
        }
    };
    let params = RenderParams {
        store,
        samples_per_pixel: p.samples_per_pixel,
        light_paths: p.light_paths,
        max_depth: p.max_depth,
        rr_depth: p.rr_depth,
        radius_scale: p.radius_scale,
        alpha: p.alpha,
        seed: p.seed,
        threads: p.threads,
        radius_policy,
        group_by_material: p.group_by_material != 0,
        adaptive_hits: p.adaptive_hits,
        memory_limit: p.memory_limit,
        // Not in the C struct, whose layout stays: the default.
        interior_radius_scale: RenderParams::default().interior_radius_scale,
        volume_radius_scale: RenderParams::default().volume_radius_scale,
        direct_samples: RenderParams::default().direct_samples,
        specular_samples: RenderParams::default().specular_samples,
    };
    params.check().map_err(input_failure)?;
    Ok((params, path))
}

/// Writes the default render parameters (photon mapping with the hash tree) to `*out_params`.
///
/// Thread safety: may be called from any thread at any time.
///
/// # Safety
/// `out_params` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn bpm_render_params_default(out_params: *mut BpmRenderParams) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_render_params_default", || {
            require(out_params, "out_params")?;
            let d = RenderParams::default();
            let p = BpmRenderParams {
                store: BpmStoreParams::from_params(&d.store),
                integrator: BPM_INTEGRATOR_PHOTON,
                samples_per_pixel: d.samples_per_pixel,
                light_paths: d.light_paths,
                max_depth: d.max_depth,
                rr_depth: d.rr_depth,
                radius_scale: d.radius_scale,
                alpha: d.alpha,
                seed: d.seed,
                radius_policy: BPM_RADIUS_FOOTPRINT,
                threads: 0,
                group_by_material: d.group_by_material as u32,
                adaptive_hits: d.adaptive_hits,
                memory_limit: d.memory_limit,
            };
            // SAFETY: checked non-NULL; the caller provides a writable BpmRenderParams.
            unsafe { write_at(out_params, 0, p) };
            Ok(())
        })
    })
}

/// Creates a renderer for `scene` with `params`, tracing through `tracer`, in `*out_renderer`.
///
/// Every material, emitter, camera and parameter is checked here: NaN or infinite values give
/// `BPM_ERROR_NON_FINITE`; unknown kinds `BPM_ERROR_UNKNOWN_KIND`; a zero-size image, a
/// degenerate camera, a zero-area or dark emitter, an emitter naming a material index out of
/// range, no emitters, or values out of range `BPM_ERROR_INVALID_ARGUMENT`; NULL pointers (or
/// NULL callbacks) `BPM_ERROR_NULL_POINTER`. Geometry reaches the renderer only through the
/// tracer, so a hit whose material index is out of range is reported when a phase runs.
///
/// Thread safety: may be called from any thread; the new renderer is used by one thread at a time.
///
/// # Safety
/// `scene`, `params` and `tracer` are NULL or point to their structs; the scene's `materials`
/// and `emitters` are NULL or readable for their counts; `out_renderer` is NULL or writable;
/// the tracer's callbacks and `ctx` stay valid, and thread-safe, until the renderer is released.
#[no_mangle]
pub unsafe extern "C" fn bpm_renderer_create(
    scene: *const BpmScene,
    params: *const BpmRenderParams,
    tracer: *const BpmTracer,
    out_renderer: *mut *mut BpmRenderer,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_renderer_create", || {
            require(scene, "scene")?;
            require(params, "params")?;
            require(tracer, "tracer")?;
            require(out_renderer, "out_renderer")?;
            // SAFETY: all three checked non-NULL; read unaligned as plain data.
            let (scene, params, table) = unsafe {
                (
                    read_at::<BpmScene>(scene as *const u8, 0),
                    read_at::<BpmRenderParams>(params as *const u8, 0),
                    read_at::<BpmTracer>(tracer as *const u8, 0),
                )
            };
            let host = HostTracer::new(table, scene.material_count.min(u32::MAX as usize) as u32)?;
            let (params, path) = params_from(&params)?;
            let scene = scene_from(&scene, host)?;
            let pixels = scene.pixels();
            let integrator = if path {
                Integrator::Path(Box::new(
                    PathTracer::new(scene, params).map_err(input_failure)?,
                ))
            } else {
                Integrator::Photon(Box::new(
                    Renderer::new(scene, params).map_err(input_failure)?,
                ))
            };
            let renderer = Box::new(BpmRenderer { integrator, pixels });
            // SAFETY: checked non-NULL; the caller provides a writable pointer slot.
            unsafe { write_at(out_renderer, 0, Box::into_raw(renderer)) };
            Ok(())
        })
    })
}

/// The status and message of a phase that failed.
fn phase_failure(e: RenderError) -> Failure {
    match e {
        RenderError::Trace(TraceError(INVALID_HIT)) => fail(
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
            "the tracer returned a hit with a material index out of range, NaN data, or an albedo outside [0, 1]",
        ),
        RenderError::Trace(TraceError(HIT_T_OUT_OF_RANGE)) => fail(
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
            "the tracer returned a hit whose t is outside the ray's [tmin, tmax]",
        ),
        RenderError::Trace(TraceError(HIT_ZERO_NORMAL)) => fail(
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
            "the tracer returned a hit with a zero-length normal",
        ),
        RenderError::Trace(TraceError(HIT_TOO_FAR)) => fail(
            BpmStatus::BPM_ERROR_NON_FINITE,
            format!(
                "the tracer returned a hit beyond +-{MAX_COORD:e}, where photons cannot be stored"
            ),
        ),
        RenderError::Trace(TraceError(code)) => fail(
            BpmStatus::BPM_ERROR_CALLBACK_FAILED,
            format!("a tracer callback returned status {code}"),
        ),
        // What the store refuses are the phase's photons, made from the scene's hits and the
        // radius parameters: the caller's input, with the store's own status.
        RenderError::Store(e) => {
            let status = match e {
                BuildError::NonFiniteCenter(_) => BpmStatus::BPM_ERROR_NON_FINITE,
                BuildError::InvalidRadius(_) => BpmStatus::BPM_ERROR_INVALID_RADIUS,
                BuildError::TooManyPhotons { .. } => BpmStatus::BPM_ERROR_COUNT_OVERFLOW,
                BuildError::InvalidParams(_) => BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                BuildError::LengthMismatch { .. } => BpmStatus::BPM_ERROR_INTERNAL,
            };
            fail(
                status,
                format!("the photon store refused the phase's camera photons: {e}"),
            )
        }
        RenderError::Cancelled => fail(
            BpmStatus::BPM_ERROR_CANCELLED,
            "the phase was cancelled by the in-phase progress callback",
        ),
    }
}

/// Runs the phase (pass of the path tracer) with index `index`, counted from 1, and adds it
/// to the image. A phase's random streams and photon radii come from its index alone, so
/// renderers in several processes that run disjoint sets of indices, in any order, produce
/// frames whose sum is the image of one renderer running all of them: the distributed
/// renderer's building block. `bpm_renderer_run_phases` runs the indices after the phases so
/// far. Failures are those of `bpm_renderer_run_phases`; index 0 gives
/// `BPM_ERROR_INVALID_ARGUMENT`.
///
/// Thread safety: one thread at a time per renderer.
///
/// # Safety
/// `renderer` is NULL or a live handle.
#[no_mangle]
pub unsafe extern "C" fn bpm_renderer_run_phase_index(
    renderer: *mut BpmRenderer,
    index: u64,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_renderer_run_phase_index", || {
            require(renderer, "renderer")?;
            if index == 0 {
                return Err(fail(
                    BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                    "phase indices count from 1",
                ));
            }
            // SAFETY: checked non-NULL; the handle is used by one thread at a time (contract).
            let r = unsafe { &mut *renderer };
            match &mut r.integrator {
                Integrator::Photon(p) => p.run_phase_index(index),
                Integrator::Path(p) => p.run_pass_index(index),
            }
            .map_err(phase_failure)
        })
    })
}

/// Sets (or, with `progress` NULL, removes) the renderer's in-phase progress callback; see
/// `BpmPhaseProgressFn`. It stays in effect for every later phase until it is replaced, and
/// `user` must stay valid as long. The between-phases callback of `bpm_renderer_run_phases`
/// is independent of it.
///
/// Thread safety: one thread at a time per renderer, not during a run.
///
/// # Safety
/// `renderer` is NULL or a live handle; `progress`, if not NULL, may be called with `user`
/// from the renderer's worker threads.
#[no_mangle]
pub unsafe extern "C" fn bpm_renderer_set_phase_progress(
    renderer: *mut BpmRenderer,
    progress: BpmPhaseProgressFn,
    user: *mut c_void,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_renderer_set_phase_progress", || {
            require(renderer, "renderer")?;
            // SAFETY: checked non-NULL; the handle is used by one thread at a time (contract).
            let r = unsafe { &mut *renderer };
            let report = progress.map(|f| {
                let p = PhaseProgress { f, user };
                Arc::new(move |done: u64, total: u64| p.call(done, total)) as Arc<ProgressFn>
            });
            match &mut r.integrator {
                Integrator::Photon(p) => p.set_progress(report),
                Integrator::Path(p) => p.set_progress(report),
            }
            Ok(())
        })
    })
}

/// Releases a renderer; NULL is allowed and does nothing.
///
/// Thread safety: no other call may use the renderer at the same time or after.
///
/// # Safety
/// `renderer` is NULL or a live handle from `bpm_renderer_create`, released once.
#[no_mangle]
pub unsafe extern "C" fn bpm_renderer_release(renderer: *mut BpmRenderer) {
    ffi_guard!((), {
        if !renderer.is_null() {
            // SAFETY: a non-NULL renderer came from `Box::into_raw` in `bpm_renderer_create` and
            // is released once.
            drop(unsafe { Box::from_raw(renderer) });
        }
    })
}

/// Runs `phases` more phases (passes of the path tracer). After each, `progress(user, done,
/// phases)` is called if not NULL; a nonzero return stops with `BPM_ERROR_CANCELLED`, keeping
/// the phases done. A failing tracer callback stops with `BPM_ERROR_CALLBACK_FAILED` and a hit
/// with a material index out of range (or NaN data) with `BPM_ERROR_INVALID_ARGUMENT`; the
/// phase in progress is dropped and the image keeps the phases before it.
///
/// Thread safety: one thread at a time per renderer.
///
/// # Safety
/// `renderer` is NULL or a live handle; `progress`, if not NULL, may be called with `user`.
#[no_mangle]
pub unsafe extern "C" fn bpm_renderer_run_phases(
    renderer: *mut BpmRenderer,
    phases: u32,
    progress: BpmProgressFn,
    user: *mut c_void,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_renderer_run_phases", || {
            require(renderer, "renderer")?;
            // SAFETY: checked non-NULL; the handle came from `bpm_renderer_create` and no other
            // thread uses it now (documented contract).
            let r = unsafe { &mut *renderer };
            for done in 1..=phases {
                let result = match &mut r.integrator {
                    Integrator::Photon(p) => p.run_phase(),
                    Integrator::Path(p) => p.run_pass(),
                };
                result.map_err(phase_failure)?;
                if let Some(cb) = progress {
                    // SAFETY: the caller's callback with the caller's `user`.
                    if unsafe { cb(user, done, phases) } != 0 {
                        return Err(fail(BpmStatus::BPM_ERROR_CANCELLED, format!("cancelled by the progress callback after {done} of {phases} phases")));
                    }
                }
            }
            Ok(())
        })
    })
}

/// Writes the mean linear RGB radiance of the phases so far to `rgb`, row by row from the
/// top-left pixel, 3 floats per pixel. `len` is the capacity of `rgb` in floats; less than
/// `3 * width * height` gives `BPM_ERROR_BUFFER_TOO_SMALL` and writes nothing.
///
/// Thread safety: one thread at a time per renderer.
///
/// # Safety
/// `renderer` is NULL or a live handle; `rgb` is NULL or writable for `len` floats.
#[no_mangle]
pub unsafe extern "C" fn bpm_renderer_image(
    renderer: *const BpmRenderer,
    rgb: *mut f32,
    len: usize,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_renderer_image", || {
            require(renderer, "renderer")?;
            // SAFETY: checked non-NULL; a live handle.
            let r = unsafe { &*renderer };
            let need = r.pixels * 3;
            if len < need {
                return Err(fail(
                    BpmStatus::BPM_ERROR_BUFFER_TOO_SMALL,
                    format!("the image needs {need} floats, the buffer holds {len}"),
                ));
            }
            require_for(rgb as *const f32, need, "rgb")?;
            let image = match &r.integrator {
                Integrator::Photon(p) => p.image(),
                Integrator::Path(p) => p.image(),
            };
            for (i, c) in image.iter().enumerate() {
                for k in 0..3 {
                    // SAFETY: `rgb` holds at least `need` floats (checked above).
                    unsafe { write_at(rgb, 3 * i + k, c[k]) };
                }
            }
            Ok(())
        })
    })
}

/// Writes the renderer's stats to `*out_stats` (for the path tracer: phases only).
///
/// Thread safety: one thread at a time per renderer.
///
/// # Safety
/// `renderer` is NULL or a live handle; `out_stats` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn bpm_renderer_stats(
    renderer: *const BpmRenderer,
    out_stats: *mut BpmRenderStats,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_renderer_stats", || {
            require(renderer, "renderer")?;
            require(out_stats, "out_stats")?;
            // SAFETY: checked non-NULL; a live handle.
            let r = unsafe { &*renderer };
            let stats = match &r.integrator {
                Integrator::Photon(p) => {
                    let s = p.stats();
                    let t = s.times;
                    BpmRenderStats {
                        phases: s.phases as u64,
                        camera_photons: s.camera_photons,
                        light_paths: s.light_paths,
                        gathers: s.gathers,
                        photon_search_seconds: t.photon_search,
                        photon_tracing_seconds: t.photon_tracing,
                        store_build_seconds: t.store_build,
                        geometry_seconds: t.geometry,
                        luminance_seconds: t.luminance,
                        camera_pass_seconds: t.camera_pass,
                        store: BpmStoreStats::from_stats(&s.store, p.store_kind()),
                        volume_photons: s.volume_photons,
                    }
                }
                Integrator::Path(p) => BpmRenderStats {
                    phases: p.passes() as u64,
                    ..Default::default()
                },
            };
            // SAFETY: checked non-NULL.
            unsafe { write_at(out_stats, 0, stats) };
            Ok(())
        })
    })
}

/// Writes to `*out_paths` how many camera and light paths (path-tracer paths) the depth limit
/// `max_depth` has cut over the phases so far. Russian roulette ends paths, so a nonzero
/// count means the limit is low enough to darken the image.
///
/// Thread safety: one thread at a time per renderer.
///
/// # Safety
/// `renderer` is NULL or a live handle; `out_paths` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn bpm_renderer_paths_cut(
    renderer: *const BpmRenderer,
    out_paths: *mut u64,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_renderer_paths_cut", || {
            require(renderer, "renderer")?;
            require(out_paths, "out_paths")?;
            // SAFETY: checked non-NULL; a live handle.
            let r = unsafe { &*renderer };
            let cut = match &r.integrator {
                Integrator::Photon(p) => p.stats().paths_cut,
                Integrator::Path(p) => p.paths_cut(),
            };
            // SAFETY: checked non-NULL.
            unsafe { write_at(out_paths, 0, cut) };
            Ok(())
        })
    })
}
