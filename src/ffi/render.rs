//! The renderer through the C ABI: scene structs, the host's batched tracer callbacks, and the
//! `BpmRenderer` handle that runs phases (photon mapping) or passes (the reference path tracer).
//!
//! Scene data is checked and copied at `bpm_renderer_create`; afterwards the caller's arrays may
//! be freed. The tracer table is copied too, but its `ctx` must stay valid until the renderer
//! is released: the renderer calls the callbacks from its worker threads, several at once.

use super::error::{fail, status_of, FfiResult};
use super::panic::ffi_guard;
use super::ptr::{check_extent, read_at, require, require_for, write_at};
use super::status::BpmStatus;
use super::store::{BpmStoreParams, BpmStoreStats};
use crate::render::bsdf::Bsdf;
use crate::render::camera::Camera;
use crate::render::emitters::{Emitter, EmitterSet};
use crate::render::medium::{Interior, Media, Medium};
use crate::render::path::PathTracer;
use crate::render::pipeline::{Material, RadiusPolicy, RenderError, RenderParams, Renderer, Scene};
use crate::render::tracer::{Hit, Ray, TraceError, Tracer};
use glam::Vec3;
use std::cell::RefCell;
use std::ffi::{c_int, c_void};
use std::mem::{align_of, size_of};

/// Material kind: Lambertian, `color` = albedo.
pub const BPM_MATERIAL_DIFFUSE: u32 = 0;
/// Material kind: perfect mirror, `color` = reflectance.
pub const BPM_MATERIAL_MIRROR: u32 = 1;
/// Material kind: smooth dielectric of index `ior`, `color` = transmittance.
pub const BPM_MATERIAL_DIELECTRIC: u32 = 2;
/// Material kind: GGX microfacet reflection, `color` = reflectance, `roughness` in [0, 1].
pub const BPM_MATERIAL_GLOSSY: u32 = 3;

/// Emitter kind: a one-sided triangle emitting `radiance` on the side its winding faces.
pub const BPM_EMITTER_TRIANGLE: u32 = 0;
/// Emitter kind: a point light at `vertices[0]` of intensity `radiance`.
pub const BPM_EMITTER_POINT: u32 = 1;

/// Integrator: bidirectional photon mapping with the photon store (the default).
pub const BPM_INTEGRATOR_PHOTON: u32 = 0;
/// Integrator: the unbiased reference path tracer (next-event estimation with MIS).
pub const BPM_INTEGRATOR_PATH: u32 = 1;

/// Radius policy: `radius_scale` pixel footprints at the photon's distance (the default).
pub const BPM_RADIUS_FOOTPRINT: u32 = 0;
/// Radius policy: footprint radii rescaled by the local photon density (see the crate docs of
/// `RadiusPolicy::Density`: `r * sqrt(k / max(n, 1))` clamped to `[r/2, 2r]`).
pub const BPM_RADIUS_DENSITY: u32 = 1;
/// The medium id of vacuum (no medium). Medium id `k + 1` is `BpmScene.media[k]`.
pub const BPM_VACUUM: u32 = 0;
/// The most media a scene may have.
pub const BPM_MAX_MEDIA: usize = 65_536;

/// `BpmHit.material` of a ray that hit nothing.
pub const BPM_MISS: u32 = u32::MAX;

/// A pinhole camera.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BpmCamera {
    pub position: [f32; 3],
    pub look_at: [f32; 3],
    /// Roughly up; must not be parallel to the view direction.
    pub up: [f32; 3],
    /// Vertical field of view in degrees, in (0, 180).
    pub vfov_degrees: f32,
    pub width: u32,
    pub height: u32,
}

/// A surface material, one of the `BPM_MATERIAL_*` kinds, with an emission on any kind.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BpmMaterial {
    pub kind: u32,
    /// Albedo, reflectance or transmittance (by kind), each channel in [0, 1].
    pub color: [f32; 3],
    /// Dielectric: index of refraction (> 0; the outside is 1).
    pub ior: f32,
    /// Glossy: roughness in [0, 1].
    pub roughness: f32,
    /// Emitted radiance on the side the triangle's winding faces (>= 0). An emissive material
    /// must also appear as `BPM_EMITTER_TRIANGLE` emitters, one per emissive triangle.
    pub emission: [f32; 3],
    /// Nonzero: the material's triangles close a volume (their winding faces outwards) filled
    /// with the medium `interior_medium`. A path that passes through such a surface enters it,
    /// or returns to the scene's `ambient_medium` (media do not nest). 0 (the default): the
    /// surface bounds no medium.
    pub medium_boundary: u32,
    /// The medium inside, as a medium id: `BPM_VACUUM` or `k + 1` for `BpmScene.media[k]`.
    pub interior_medium: u32,
}

/// A homogeneous participating medium: coefficients per unit length of the scene, per RGB
/// channel, and a Henyey-Greenstein phase function.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BpmMedium {
    /// Absorption coefficient, each channel >= 0.
    pub sigma_a: [f32; 3],
    /// Scattering coefficient, each channel >= 0.
    pub sigma_s: [f32; 3],
    /// Henyey-Greenstein asymmetry in (-1, 1): 0 is isotropic, > 0 scatters forwards.
    pub g: f32,
}

/// A light: an emissive triangle or a point light (`BPM_EMITTER_*`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BpmEmitter {
    pub kind: u32,
    /// Triangle corners; a point light uses `vertices[0]`.
    pub vertices: [[f32; 3]; 3],
    /// Radiance (triangle) or intensity (point light), each channel >= 0.
    pub radiance: [f32; 3],
    /// Triangle: the material of the scene triangle it is (its index must exist; the material's
    /// emission should equal `radiance`). Ignored for point lights.
    pub material: u32,
}

/// The scene: camera, materials (indexed by `BpmHit.material`) and emitters.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct BpmScene {
    pub camera: BpmCamera,
    pub materials: *const BpmMaterial,
    pub material_count: usize,
    pub emitters: *const BpmEmitter,
    pub emitter_count: usize,
    /// The media (may be NULL when `medium_count` is 0).
    pub media: *const BpmMedium,
    pub medium_count: usize,
    /// The medium id around everything, where the camera and the lights are: `BPM_VACUUM`
    /// (the default) or `k + 1` for `media[k]`.
    pub ambient_medium: u32,
}

/// A ray `origin + t * dir` for `t` in `(tmin, tmax)`; `dir` is a unit vector.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BpmRay {
    pub origin: [f32; 3],
    pub tmin: f32,
    pub dir: [f32; 3],
    pub tmax: f32,
}

/// The closest hit of a ray; `material` is `BPM_MISS` when it hit nothing (the other fields are
/// then ignored).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BpmHit {
    pub t: f32,
    pub position: [f32; 3],
    /// Unit geometric normal, as the triangle winds.
    pub geometric_normal: [f32; 3],
    /// Unit shading normal (the geometric one where there are no vertex normals).
    pub shading_normal: [f32; 3],
    pub material: u32,
}

// The renderer hands its own ray and hit arrays to the host: the layouts must be the same.
const _: () =
    assert!(size_of::<BpmRay>() == size_of::<Ray>() && align_of::<BpmRay>() == align_of::<Ray>());
const _: () =
    assert!(size_of::<BpmHit>() == size_of::<Hit>() && align_of::<BpmHit>() == align_of::<Hit>());

/// Finds the closest hit of `n` rays; returns 0, or a nonzero status that stops the phase.
pub type BpmIntersectFn = Option<
    unsafe extern "C" fn(
        ctx: *mut c_void,
        rays: *const BpmRay,
        hits: *mut BpmHit,
        n: usize,
    ) -> c_int,
>;
/// Sets `occluded[k]` to 1 if anything blocks ray `k` within its range, else 0; returns 0, or a
/// nonzero status that stops the phase.
pub type BpmOccludedFn = Option<
    unsafe extern "C" fn(
        ctx: *mut c_void,
        rays: *const BpmRay,
        occluded: *mut u8,
        n: usize,
    ) -> c_int,
>;

/// The host's ray tracer. Both callbacks are called from the renderer's worker threads, several
/// at once, with batches of up to about a thousand rays; they must be thread-safe.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct BpmTracer {
    pub ctx: *mut c_void,
    pub intersect: BpmIntersectFn,
    pub occluded: BpmOccludedFn,
}

/// Render parameters; start from `bpm_render_params_default`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BpmRenderParams {
    /// The photon store of each phase.
    pub store: BpmStoreParams,
    /// `BPM_INTEGRATOR_PHOTON` or `BPM_INTEGRATOR_PATH`.
    pub integrator: u32,
    /// Camera samples per pixel per phase (>= 1).
    pub samples_per_pixel: u32,
    /// Light paths per phase (photon mapping).
    pub light_paths: u32,
    /// Most bounces of a path (>= 1).
    pub max_depth: u32,
    /// Russian roulette starts after this many bounces.
    pub rr_depth: u32,
    /// Initial photon radius in pixel footprints (> 0).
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

/// The host's callbacks as a [`Tracer`].
struct HostTracer {
    table: BpmTracer,
    materials: u32,
}

// SAFETY: the documented contract of `BpmTracer` is that its callbacks are thread-safe and its
// `ctx` outlives the renderer; the table itself is only read.
unsafe impl Sync for HostTracer {}
// SAFETY: as above; the renderer may be moved to another thread between calls.
unsafe impl Send for HostTracer {}

thread_local! {
    static OCCLUDED: RefCell<Vec<u8>> = const { RefCell::new(Vec::new()) };
}

impl Tracer for HostTracer {
    fn intersect(&self, rays: &[Ray], hits: &mut [Hit]) -> Result<(), TraceError> {
        let f = self.table.intersect.expect("checked at create");
        // SAFETY: `Ray`/`BpmRay` and `Hit`/`BpmHit` have the same layout (asserted above); the
        // host reads `n` rays and writes `n` hits, both within the slices.
        let status = unsafe {
            f(
                self.table.ctx,
                rays.as_ptr() as *const BpmRay,
                hits.as_mut_ptr() as *mut BpmHit,
                rays.len().min(hits.len()),
            )
        };
        if status != 0 {
            return Err(TraceError(status));
        }
        for h in hits.iter() {
            let finite = h.t.is_finite()
                && h.position
                    .iter()
                    .chain(&h.geometric_normal)
                    .chain(&h.shading_normal)
                    .all(|v| v.is_finite());
            if h.material != BPM_MISS && (h.material >= self.materials || !finite) {
                return Err(TraceError(INVALID_HIT));
            }
        }
        Ok(())
    }

    fn occluded(&self, rays: &[Ray], occluded: &mut [bool]) -> Result<(), TraceError> {
        let f = self.table.occluded.expect("checked at create");
        OCCLUDED.with(|buf| {
            let mut buf = buf.borrow_mut();
            buf.clear();
            buf.resize(rays.len(), 0);
            // SAFETY: same layouts as above; the host writes `n` flags into `buf`, of length `n`.
            let status = unsafe {
                f(
                    self.table.ctx,
                    rays.as_ptr() as *const BpmRay,
                    buf.as_mut_ptr(),
                    rays.len(),
                )
            };
            if status != 0 {
                return Err(TraceError(status));
            }
            for (o, &b) in occluded.iter_mut().zip(buf.iter()) {
                *o = b != 0;
            }
            Ok(())
        })
    }
}

/// The trace status that stands for a hit the renderer cannot use.
const INVALID_HIT: c_int = c_int::MIN;

enum Integrator {
    Photon(Box<Renderer<'static>>),
    Path(Box<PathTracer<'static>>),
}

/// A renderer: a scene, its parameters, the host's tracer, and the image so far.
///
/// Created by `bpm_renderer_create`, destroyed by `bpm_renderer_release`. One thread at a time
/// may call functions on one renderer; it runs its own worker threads inside.
pub struct BpmRenderer {
    // Declared first so that it is dropped before the tracer it borrows.
    integrator: Integrator,
    _tracer: Box<HostTracer>,
    pixels: usize,
}

fn finite3(v: &[f32; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn colour(v: [f32; 3], what: &str) -> FfiResult<Vec3> {
    if !finite3(&v) {
        return Err(fail(
            BpmStatus::BPM_ERROR_NON_FINITE,
            format!("{what} {v:?} is NaN or infinite"),
        ));
    }
    if v.iter().any(|&c| c < 0.0) {
        return Err(fail(
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
            format!("{what} {v:?} is negative"),
        ));
    }
    Ok(Vec3::from(v))
}

fn material_from(m: &BpmMaterial, i: usize) -> FfiResult<Material> {
    let what = format!("material {i}");
    let c = colour(m.color, &format!("{what}'s color"))?;
    let emission = colour(m.emission, &format!("{what}'s emission"))?;
    if c.max_element() > 1.0 {
        return Err(fail(
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
            format!("{what}'s color {:?} exceeds 1", m.color),
        ));
    }
    let bsdf = match m.kind {
        BPM_MATERIAL_DIFFUSE => Bsdf::Diffuse { albedo: c },
        BPM_MATERIAL_MIRROR => Bsdf::Mirror { reflectance: c },
        BPM_MATERIAL_DIELECTRIC => {
            if !(m.ior.is_finite() && m.ior > 0.0) {
                return Err(fail(
                    BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                    format!("{what} has ior {}; it must be finite and > 0", m.ior),
                ));
            }
            Bsdf::Dielectric {
                ior: m.ior,
                transmittance: c,
            }
        }
        BPM_MATERIAL_GLOSSY => {
            if !(0.0..=1.0).contains(&m.roughness) {
                return Err(fail(
                    BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                    format!("{what} has roughness {}; it must be in [0, 1]", m.roughness),
                ));
            }
            Bsdf::Glossy {
                reflectance: c,
                roughness: m.roughness,
            }
        }
        k => {
            return Err(fail(
                BpmStatus::BPM_ERROR_UNKNOWN_KIND,
                format!("{what} has kind {k}, not a BPM_MATERIAL_* constant"),
            ))
        }
    };
    Ok(Material { bsdf, emission })
}

fn medium_from(m: &BpmMedium, i: usize) -> FfiResult<Medium> {
    let what = format!("medium {i}");
    let sigma_a = colour(m.sigma_a, &format!("{what}'s sigma_a"))?;
    let sigma_s = colour(m.sigma_s, &format!("{what}'s sigma_s"))?;
    if !m.g.is_finite() {
        return Err(fail(
            BpmStatus::BPM_ERROR_NON_FINITE,
            format!("{what}'s g is {}", m.g),
        ));
    }
    if !(m.g > -1.0 && m.g < 1.0) {
        return Err(fail(
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
            format!("{what}'s g is {}; it must be in (-1, 1)", m.g),
        ));
    }
    Ok(Medium {
        sigma_a,
        sigma_s,
        g: m.g,
    })
}

/// The scene's media: checked coefficients, and medium ids turned into indices.
fn media_from(scene: &BpmScene, materials: &[BpmMaterial]) -> FfiResult<Media> {
    let n = scene.medium_count;
    if n > BPM_MAX_MEDIA {
        return Err(fail(
            BpmStatus::BPM_ERROR_COUNT_OVERFLOW,
            format!("medium_count {n} exceeds {BPM_MAX_MEDIA}"),
        ));
    }
    let id = |v: u32, what: &str| -> FfiResult<Option<u32>> {
        if v as usize > n {
            return Err(fail(
                BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                format!("{what} is medium id {v}, but the scene has {n} media (ids 0..={n})"),
            ));
        }
        Ok(v.checked_sub(1))
    };
    let mut media = Vec::with_capacity(n);
    if n > 0 {
        require_for(scene.media, n, "media")?;
        for i in 0..n {
            // SAFETY: `media` is non-NULL and holds `medium_count` entries (caller's contract).
            let m = unsafe {
                read_at::<BpmMedium>(scene.media as *const u8, i * size_of::<BpmMedium>())
            };
            media.push(medium_from(&m, i)?);
        }
    }
    let ambient = id(scene.ambient_medium, "ambient_medium")?;
    let mut interior = Vec::with_capacity(materials.len());
    for (i, m) in materials.iter().enumerate() {
        interior.push(if m.medium_boundary == 0 {
            Interior::NotABoundary
        } else {
            match id(
                m.interior_medium,
                &format!("material {i}'s interior_medium"),
            )? {
                None => Interior::Vacuum,
                Some(k) => Interior::Medium(k),
            }
        });
    }
    Ok(Media {
        media,
        ambient,
        interior,
    })
}

fn emitter_from(e: &BpmEmitter, i: usize, materials: usize) -> FfiResult<Emitter> {
    let what = format!("emitter {i}");
    if e.kind == BPM_EMITTER_TRIANGLE && e.material as usize >= materials {
        return Err(fail(BpmStatus::BPM_ERROR_INVALID_ARGUMENT, format!("{what} names material {}, but the scene has {materials} materials (index out of range)", e.material)));
    }
    if !e.vertices.iter().all(finite3) {
        return Err(fail(
            BpmStatus::BPM_ERROR_NON_FINITE,
            format!("{what} has a NaN or infinite vertex"),
        ));
    }
    let radiance = colour(e.radiance, &format!("{what}'s radiance"))?;
    let emitter = match e.kind {
        BPM_EMITTER_TRIANGLE => Emitter::Triangle {
            v: e.vertices.map(Vec3::from),
            radiance,
        },
        BPM_EMITTER_POINT => Emitter::Point {
            position: Vec3::from(e.vertices[0]),
            intensity: radiance,
        },
        k => {
            return Err(fail(
                BpmStatus::BPM_ERROR_UNKNOWN_KIND,
                format!("{what} has kind {k}, not a BPM_EMITTER_* constant"),
            ))
        }
    };
    if !emitter.is_valid() {
        return Err(fail(
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
            format!("{what} emits nothing (zero area or zero radiance)"),
        ));
    }
    Ok(emitter)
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
    let bad = |why: String| Err(fail(BpmStatus::BPM_ERROR_INVALID_ARGUMENT, why));
    if p.samples_per_pixel == 0 || p.max_depth == 0 {
        return bad(format!(
            "samples_per_pixel ({}) and max_depth ({}) must be >= 1",
            p.samples_per_pixel, p.max_depth
        ));
    }
    if !(p.radius_scale.is_finite() && p.radius_scale > 0.0) {
        return bad(format!(
            "radius_scale {} must be finite and > 0",
            p.radius_scale
        ));
    }
    if !(p.alpha > 0.0 && p.alpha <= 1.0) {
        return bad(format!("alpha {} must be in (0, 1]", p.alpha));
    }
    let params = RenderParams {
        store,
        samples_per_pixel: p.samples_per_pixel,
        light_paths: p.light_paths,
        max_depth: p.max_depth,
        rr_depth: p.rr_depth,
        radius_scale: p.radius_scale,
        alpha: p.alpha,
        seed: p.seed,
        threads: if p.threads <= 1024 {
            p.threads
        } else {
            return Err(fail(
                BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                format!("threads {} must be <= 1024", p.threads),
            ));
        },
        radius_policy: match p.radius_policy {
            BPM_RADIUS_FOOTPRINT => RadiusPolicy::Footprint,
            BPM_RADIUS_DENSITY => RadiusPolicy::Density,
            k => {
                return Err(fail(
                    BpmStatus::BPM_ERROR_UNKNOWN_KIND,
                    format!("radius policy {k} is not a BPM_RADIUS_* constant"),
                ))
            }
        },
        group_by_material: p.group_by_material != 0,
    };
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
            if table.intersect.is_none() || table.occluded.is_none() {
                return Err(fail(
                    BpmStatus::BPM_ERROR_NULL_POINTER,
                    "the tracer's intersect and occluded callbacks must not be NULL",
                ));
            }
            let (params, path) = params_from(&params)?;
            let c = scene.camera;
            if !(finite3(&c.position)
                && finite3(&c.look_at)
                && finite3(&c.up)
                && c.vfov_degrees.is_finite())
            {
                return Err(fail(
                    BpmStatus::BPM_ERROR_NON_FINITE,
                    "the camera has a NaN or infinite value",
                ));
            }
            let Some(camera) = Camera::look_at(
                c.position.into(),
                c.look_at.into(),
                c.up.into(),
                c.vfov_degrees,
                c.width,
                c.height,
            ) else {
                return Err(fail(BpmStatus::BPM_ERROR_INVALID_ARGUMENT, format!("the camera is degenerate: a zero-size image, a field of view outside (0, 180), or look_at at the position or along up ({c:?})")));
            };
            let pixels = (c.width as usize)
                .checked_mul(c.height as usize)
                .filter(|p| {
                    p.checked_mul(3 * size_of::<f32>())
                        .is_some_and(|b| b <= isize::MAX as usize)
                });
            let Some(pixels) = pixels else {
                return Err(fail(
                    BpmStatus::BPM_ERROR_COUNT_OVERFLOW,
                    format!(
                        "an image of {} x {} does not fit the address space",
                        c.width, c.height
                    ),
                ));
            };
            if scene.material_count == 0 || scene.material_count >= BPM_MISS as usize {
                return Err(fail(
                    BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                    format!(
                        "material_count {} must be in 1..{}",
                        scene.material_count, BPM_MISS
                    ),
                ));
            }
            if scene.emitter_count == 0 {
                return Err(fail(
                    BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                    "the scene has no emitters",
                ));
            }
            check_extent(scene.material_count, size_of::<BpmMaterial>(), "materials")?;
            check_extent(scene.emitter_count, size_of::<BpmEmitter>(), "emitters")?;
            require_for(scene.materials, scene.material_count, "materials")?;
            require_for(scene.emitters, scene.emitter_count, "emitters")?;
            let mut materials = Vec::with_capacity(scene.material_count);
            let mut raw_materials = Vec::with_capacity(scene.material_count);
            for i in 0..scene.material_count {
                // SAFETY: `materials` is non-NULL and holds `material_count` entries (caller's contract).
                let m = unsafe {
                    read_at::<BpmMaterial>(
                        scene.materials as *const u8,
                        i * size_of::<BpmMaterial>(),
                    )
                };
                materials.push(material_from(&m, i)?);
                raw_materials.push(m);
            }
            check_extent(
                scene.medium_count.min(BPM_MAX_MEDIA + 1),
                size_of::<BpmMedium>(),
                "media",
            )?;
            let media = media_from(&scene, &raw_materials)?;
            let mut emitters = Vec::with_capacity(scene.emitter_count);
            for i in 0..scene.emitter_count {
                // SAFETY: as above, for `emitters`.
                let e = unsafe {
                    read_at::<BpmEmitter>(scene.emitters as *const u8, i * size_of::<BpmEmitter>())
                };
                emitters.push(emitter_from(&e, i, scene.material_count)?);
            }
            let emitters = EmitterSet::new(emitters).ok_or_else(|| {
                fail(
                    BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                    "the emitters emit nothing",
                )
            })?;
            let host = Box::new(HostTracer {
                table,
                materials: scene.material_count as u32,
            });
            // SAFETY: the box is owned by the renderer and lives, at a fixed address, until the
            // integrator that borrows it has been dropped (field order of `BpmRenderer`).
            let tracer_ref: &'static HostTracer = unsafe { &*(host.as_ref() as *const HostTracer) };
            let scene = Scene {
                camera,
                materials,
                emitters,
                tracer: tracer_ref,
            };
            let integrator = if path {
                let mut p = Box::new(PathTracer::new(scene, params));
                p.set_media(media);
                Integrator::Path(p)
            } else {
                let mut r = Box::new(Renderer::new(scene, params));
                r.set_media(media);
                Integrator::Photon(r)
            };
            let renderer = Box::new(BpmRenderer {
                integrator,
                _tracer: host,
                pixels,
            });
            // SAFETY: checked non-NULL; the caller provides a writable pointer slot.
            unsafe { write_at(out_renderer, 0, Box::into_raw(renderer)) };
            Ok(())
        })
    })
}

/// The status and message of a phase that failed.
fn phase_failure(e: RenderError) -> super::error::Failure {
    match e {
        RenderError::Trace(TraceError(INVALID_HIT)) => fail(
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
            "the tracer returned a hit with a material index out of range or NaN data",
        ),
        RenderError::Trace(TraceError(code)) => fail(
            BpmStatus::BPM_ERROR_CALLBACK_FAILED,
            format!("a tracer callback returned status {code}"),
        ),
        RenderError::Store(e) => fail(
            BpmStatus::BPM_ERROR_INTERNAL,
            format!("the photon store refused the camera photons: {e}"),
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
