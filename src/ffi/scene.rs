//! The scene through the C ABI: camera, materials, media and emitters as plain structs,
//! turned into a checked [`Scene`] at `bpm_renderer_create`. The checks themselves are the
//! Rust scene's ([`Scene::new`]); this module adds those of the C structs alone (kinds given as
//! integers, counts, medium ids, an emitter's material index).

use super::error::{fail, Failure, FfiResult};
use super::ptr::{check_extent, read_at, require_for};
use super::status::BpmStatus;
use super::tracer::BPM_MISS;
use crate::render::bsdf::Bsdf;
use crate::render::camera::Camera;
use crate::render::emitters::{Emitter, EmitterSet};
use crate::render::medium::{Interior, Media, Medium};
use crate::render::scene::{InputError, InputFault, Material, Scene};
use crate::render::tracer::Tracer;
use glam::Vec3;
use std::mem::size_of;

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

/// The medium id of vacuum (no medium). Medium id `k + 1` is `BpmScene.media[k]`.
pub const BPM_VACUUM: u32 = 0;
/// The most media a scene may have.
pub const BPM_MAX_MEDIA: usize = 65_536;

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

/// The status of a refused scene or parameter.
pub(crate) fn input_failure(e: InputError) -> Failure {
    let status = match e.fault {
        InputFault::NonFinite => BpmStatus::BPM_ERROR_NON_FINITE,
        InputFault::OutOfRange => BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        InputFault::TooLarge => BpmStatus::BPM_ERROR_COUNT_OVERFLOW,
        InputFault::OutOfMemory => BpmStatus::BPM_ERROR_OUT_OF_MEMORY,
    };
    fail(status, e.message)
}

fn finite3(v: &[f32; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn camera_from(c: &BpmCamera) -> FfiResult<Camera> {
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
    Camera::look_at(
        c.position.into(),
        c.look_at.into(),
        c.up.into(),
        c.vfov_degrees,
        c.width,
        c.height,
    )
    .ok_or_else(|| {
        fail(
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
            format!("the camera is degenerate: a zero-size image, a field of view outside (0, 180), or look_at at the position or along up ({c:?})"),
        )
    })
}

fn material_from(m: &BpmMaterial, i: usize) -> FfiResult<Material> {
    let c = Vec3::from(m.color);
    let bsdf = match m.kind {
        BPM_MATERIAL_DIFFUSE => Bsdf::Diffuse { albedo: c },
        BPM_MATERIAL_MIRROR => Bsdf::Mirror { reflectance: c },
        BPM_MATERIAL_DIELECTRIC => Bsdf::Dielectric {
            ior: m.ior,
            transmittance: c,
        },
        BPM_MATERIAL_GLOSSY => Bsdf::Glossy {
            reflectance: c,
            roughness: m.roughness,
        },
        k => {
            return Err(fail(
                BpmStatus::BPM_ERROR_UNKNOWN_KIND,
                format!("material {i} has kind {k}, not a BPM_MATERIAL_* constant"),
            ))
        }
    };
    Ok(Material {
        bsdf,
        emission: Vec3::from(m.emission),
    })
}

/// The scene's media: medium ids turned into indices (the coefficients are checked by
/// [`Scene::new`]).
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
    let mut media = Vec::new();
    if n > 0 {
        check_extent(n, size_of::<BpmMedium>(), "media")?;
        require_for(scene.media, n, "media")?;
        media.reserve(n);
        for i in 0..n {
            // SAFETY: `media` is non-NULL and holds `medium_count` entries (caller's contract).
            let m = unsafe {
                read_at::<BpmMedium>(scene.media as *const u8, i * size_of::<BpmMedium>())
            };
            media.push(Medium {
                sigma_a: Vec3::from(m.sigma_a),
                sigma_s: Vec3::from(m.sigma_s),
                g: m.g,
            });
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
    match e.kind {
        BPM_EMITTER_TRIANGLE if e.material as usize >= materials => Err(fail(
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
            format!("emitter {i} names material {}, but the scene has {materials} materials (index out of range)", e.material),
        )),
        BPM_EMITTER_TRIANGLE => Ok(Emitter::Triangle {
            v: e.vertices.map(Vec3::from),
            radiance: Vec3::from(e.radiance),
        }),
        BPM_EMITTER_POINT => Ok(Emitter::Point {
            position: Vec3::from(e.vertices[0]),
            intensity: Vec3::from(e.radiance),
        }),
        k => Err(fail(
            BpmStatus::BPM_ERROR_UNKNOWN_KIND,
            format!("emitter {i} has kind {k}, not a BPM_EMITTER_* constant"),
        )),
    }
}

/// Reads `count` structs from the caller's array `items`, after checking the pointer and size.
fn read_array<T: Copy>(items: *const T, count: usize, name: &str) -> FfiResult<Vec<T>> {
    check_extent(count, size_of::<T>(), name)?;
    require_for(items, count, name)?;
    let mut out = Vec::new();
    out.try_reserve_exact(count).map_err(|_| {
        fail(
            BpmStatus::BPM_ERROR_OUT_OF_MEMORY,
            format!("cannot allocate {count} {name}"),
        )
    })?;
    for i in 0..count {
        // SAFETY: `items` is non-NULL and holds `count` entries (caller's contract, checked
        // for NULL and size above).
        out.push(unsafe { read_at::<T>(items as *const u8, i * size_of::<T>()) });
    }
    Ok(out)
}

/// The checked scene of `scene`, tracing through `tracer`.
pub(crate) fn scene_from(scene: &BpmScene, tracer: impl Tracer + 'static) -> FfiResult<Scene> {
    let camera = camera_from(&scene.camera)?;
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
    let raw_materials = read_array(scene.materials, scene.material_count, "materials")?;
    let raw_emitters = read_array(scene.emitters, scene.emitter_count, "emitters")?;
    let materials = raw_materials
        .iter()
        .enumerate()
        .map(|(i, m)| material_from(m, i))
        .collect::<FfiResult<Vec<_>>>()?;
    let media = media_from(scene, &raw_materials)?;
    let emitters = raw_emitters
        .iter()
        .enumerate()
        .map(|(i, e)| emitter_from(e, i, materials.len()))
        .collect::<FfiResult<Vec<_>>>()?;
    let emitters = EmitterSet::new(emitters).map_err(input_failure)?;
    Scene::new(camera, materials, emitters, media, tracer).map_err(input_failure)
}
