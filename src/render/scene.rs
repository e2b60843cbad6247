//! A scene as both integrators see it: the camera, the materials, the emitters, the media, and
//! the tracer that answers its rays. [`Scene::new`] checks every value once, so that a phase
//! never meets a NaN colour or an index out of range; the C ABI refuses bad scenes through the
//! same checks.

use super::bsdf::Bsdf;
use super::camera::Camera;
use super::emitters::{EmitterSet, MAX_POWER};
use super::input::{check_colour, check_colour_at_most};
pub use super::input::{InputError, InputFault};
use super::medium::{Interior, Media, Medium};
use super::tracer::{Tracer, MISS};
use crate::store::MAX_COORD;
use glam::Vec3;
use std::sync::Arc;

/// A surface material: how it scatters and what it emits (on the side its winding faces).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    pub bsdf: Bsdf,
    pub emission: Vec3,
}

/// The scene of a renderer. It owns its tracer (shared, so that several renderers may trace
/// the same geometry).
pub struct Scene {
    pub camera: Camera,
    pub materials: Vec<Material>,
    pub emitters: EmitterSet,
    pub media: Media,
    pub tracer: Arc<dyn Tracer>,
}

impl Scene {
    /// A checked scene: a finite camera whose image fits in memory, 1 to `MISS - 1` materials
    /// with finite non-negative colours (at most 1 for reflectances) and valid parameters,
    /// and media whose ids name existing media. The emitters were checked when their set was
    /// made ([`EmitterSet::new`]). The tracer may be shared between scenes as an `Arc`.
    pub fn new(
        camera: Camera,
        materials: Vec<Material>,
        emitters: EmitterSet,
        media: Media,
        tracer: impl Tracer + 'static,
    ) -> Result<Scene, InputError> {
        check_camera(&camera)?;
        if materials.is_empty() || materials.len() >= MISS as usize {
            return Err(InputError::out_of_range(format!(
                "material_count {} must be in 1..{}",
                materials.len(),
                MISS
            )));
        }
        for (i, m) in materials.iter().enumerate() {
            check_material(m, i)?;
        }
        check_media(&media, materials.len())?;
        Ok(Scene {
            camera,
            materials,
            emitters,
            media,
            tracer: Arc::new(tracer),
        })
    }

    /// The same scene with `media` instead of its own, checked as [`Scene::new`] checks them.
    pub fn with_media(self, media: Media) -> Result<Scene, InputError> {
        check_media(&media, self.materials.len())?;
        Ok(Scene { media, ..self })
    }

    /// The number of pixels of the camera's image.
    pub fn pixels(&self) -> usize {
        self.camera.pixels()
    }
}

fn check_camera(c: &Camera) -> Result<(), InputError> {
    let finite = c.position.is_finite()
        && c.forward.is_finite()
        && c.right.is_finite()
        && c.up.is_finite()
        && c.tan_half_fov.is_finite();
    if !finite {
        return Err(InputError::non_finite(
            "the camera has a NaN or infinite value",
        ));
    }
    if c.position.abs().max_element() > MAX_COORD {
        return Err(InputError::out_of_range(format!(
            "the camera position {:?} is beyond +-{MAX_COORD:e}",
            c.position.to_array()
        )));
    }
    if c.width == 0 || c.height == 0 || c.tan_half_fov <= 0.0 {
        return Err(InputError::out_of_range(format!(
            "the camera is degenerate: a zero-size image or a field of view outside (0, 180) ({c:?})"
        )));
    }
    let fits = (c.width as usize)
        .checked_mul(c.height as usize)
        .and_then(|p| p.checked_mul(3 * size_of::<f32>()))
        .is_some_and(|b| b <= isize::MAX as usize);
    if !fits {
        return Err(InputError::too_large(format!(
            "an image of {} x {} does not fit the address space",
            c.width, c.height
        )));
    }
    // Pixels are indexed by u32 in the film and in camera photons.
    if c.pixels() > u32::MAX as usize {
        return Err(InputError::too_large(format!(
            "an image of {} x {} has more than {} pixels",
            c.width,
            c.height,
            u32::MAX
        )));
    }
    Ok(())
}

fn check_material(m: &Material, i: usize) -> Result<(), InputError> {
    let what = format!("material {i}");
    let colour = match m.bsdf {
        Bsdf::Diffuse { albedo } => albedo,
        Bsdf::Mirror { reflectance } | Bsdf::Glossy { reflectance, .. } => reflectance,
        Bsdf::Dielectric { transmittance, .. } => transmittance,
    };
    let colour_name = format!("{what}'s color");
    check_colour(colour, &colour_name)?;
    let max_power = format!("{MAX_POWER:e}");
    check_colour_at_most(
        m.emission,
        &format!("{what}'s emission"),
        MAX_POWER,
        &max_power,
    )?;
    check_colour_at_most(colour, &colour_name, 1.0, "1")?;
    match m.bsdf {
        Bsdf::Dielectric { ior, .. } if !(ior.is_finite() && ior > 0.0) => Err(
            InputError::out_of_range(format!("{what} has ior {ior}; it must be finite and > 0")),
        ),
        Bsdf::Glossy { roughness, .. } if !(0.0..=1.0).contains(&roughness) => {
            Err(InputError::out_of_range(format!(
                "{what} has roughness {roughness}; it must be in [0, 1]"
            )))
        }
        _ => Ok(()),
    }
}

/// The largest absorption or scattering coefficient of a medium, per scene unit: their sum
/// and their products with distances stay finite in f32.
pub const MAX_SIGMA: f32 = 1e20;

/// The largest number of media a scene may have.
pub const MAX_MEDIA: usize = 1 << 16;

fn check_medium(m: &Medium, i: usize) -> Result<(), InputError> {
    let what = format!("medium {i}");
    for (sigma, name) in [(m.sigma_a, "sigma_a"), (m.sigma_s, "sigma_s")] {
        let limit = format!("{MAX_SIGMA:e} per unit");
        check_colour_at_most(sigma, &format!("{what}'s {name}"), MAX_SIGMA, &limit)?;
    }
    if !m.g.is_finite() {
        return Err(InputError::non_finite(format!("{what}'s g is {}", m.g)));
    }
    if !(m.g > -1.0 && m.g < 1.0) {
        return Err(InputError::out_of_range(format!(
            "{what}'s g is {}; it must be in (-1, 1)",
            m.g
        )));
    }
    Ok(())
}

fn check_media(media: &Media, materials: usize) -> Result<(), InputError> {
    let n = media.media.len();
    if n > MAX_MEDIA {
        return Err(InputError::too_large(format!(
            "medium_count {n} exceeds {MAX_MEDIA}"
        )));
    }
    for (i, m) in media.media.iter().enumerate() {
        check_medium(m, i)?;
    }
    let exists = |k: u32, what: &str| {
        if (k as usize) < n {
            Ok(())
        } else {
            Err(InputError::out_of_range(format!(
                "{what} is medium id {}, but the scene has {n} media (ids 0..={n})",
                k as u64 + 1
            )))
        }
    };
    if let Some(k) = media.ambient {
        exists(k, "ambient_medium")?;
    }
    if media.interior.len() > materials {
        return Err(InputError::out_of_range(format!(
            "the media name interiors for {} materials, but the scene has {materials}",
            media.interior.len()
        )));
    }
    for (i, interior) in media.interior.iter().enumerate() {
        if let Interior::Medium(k) = interior {
            exists(*k, &format!("material {i}'s interior_medium"))?;
        }
    }
    Ok(())
}
