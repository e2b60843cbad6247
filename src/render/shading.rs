//! Textured colour at a hit: a host's tracer may report a texture's colour with each hit
//! ([`Hit::albedo`], when [`Hit::has_albedo`] is set), and it multiplies the material's colour
//! there (albedo, reflectance or transmittance by kind). Emission is not textured. Every
//! integrator reads a hit's material through [`material_at`].

use super::bsdf::Bsdf;
use super::scene::{Material, Scene};
use super::tracer::Hit;
use glam::Vec3;

/// The material at `hit`: the scene's material, with its colour multiplied by the hit's
/// albedo when the hit carries one. Without one it is the scene's material unchanged, so an
/// untextured scene renders bit for bit as before.
#[inline]
pub fn material_at(scene: &Scene, hit: &Hit) -> Material {
    let m = scene.materials[hit.material as usize];
    if hit.has_albedo == 0 {
        return m;
    }
    Material {
        bsdf: tinted(m.bsdf, Vec3::from(hit.albedo)),
        ..m
    }
}

/// `bsdf` with its colour multiplied by `c`.
pub fn tinted(bsdf: Bsdf, c: Vec3) -> Bsdf {
    match bsdf {
        Bsdf::Diffuse { albedo } => Bsdf::Diffuse { albedo: albedo * c },
        Bsdf::Mirror { reflectance } => Bsdf::Mirror {
            reflectance: reflectance * c,
        },
        Bsdf::Dielectric { ior, transmittance } => Bsdf::Dielectric {
            ior,
            transmittance: transmittance * c,
        },
        Bsdf::Glossy {
            reflectance,
            roughness,
        } => Bsdf::Glossy {
            reflectance: reflectance * c,
            roughness,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tint_multiplies_each_kind_and_keeps_the_rest() {
        let c = Vec3::new(0.5, 0.25, 1.0);
        assert_eq!(
            tinted(
                Bsdf::Diffuse {
                    albedo: Vec3::splat(0.8)
                },
                c
            ),
            Bsdf::Diffuse {
                albedo: Vec3::new(0.4, 0.2, 0.8)
            }
        );
        assert_eq!(
            tinted(
                Bsdf::Glossy {
                    reflectance: Vec3::ONE,
                    roughness: 0.3
                },
                c
            ),
            Bsdf::Glossy {
                reflectance: c,
                roughness: 0.3
            }
        );
        assert_eq!(
            tinted(
                Bsdf::Dielectric {
                    ior: 1.5,
                    transmittance: Vec3::ONE
                },
                c
            ),
            Bsdf::Dielectric {
                ior: 1.5,
                transmittance: c
            }
        );
        assert_eq!(
            tinted(
                Bsdf::Mirror {
                    reflectance: Vec3::ONE
                },
                c
            ),
            Bsdf::Mirror { reflectance: c }
        );
    }
}
