//! Small scenes and photon sets that the light pass's and the probes' tests share.

use super::camera_pass::{CameraPhoton, SurfacePhotons};
use super::photon_map::PhotonMap;
use super::surface_limits::SurfaceLimits;
use crate::render::bsdf::Bsdf;
use crate::render::camera::Camera;
use crate::render::emitters::{Emitter, EmitterSet};
use crate::render::medium::Media;
use crate::render::sampling::Frame;
use crate::render::scene::{Material, Scene};
use crate::render::tracer::TriangleTracer;
use crate::store::StoreParams;
use glam::Vec3;

/// Diffuse squares (albedo 0.5) `(half width, z, facing +z, material)` centred on the z axis,
/// lit by a point light at `(0, 0, light_z)`, seen by a camera at `(0, 0, eye_z)` looking
/// down, of `width` x 1 pixels. Materials `0..=` the largest index given are all the same
/// diffuse one.
pub(crate) fn squares_under_a_point_light(
    squares: &[(f32, f32, bool, u32)],
    light_z: f32,
    eye_z: f32,
    width: u32,
) -> Scene {
    let mut t = TriangleTracer::default();
    for &(h, z, up, material) in squares {
        let [a, b, c, d] = [(-h, -h), (h, -h), (h, h), (-h, h)].map(|(x, y)| Vec3::new(x, y, z));
        if up {
            t.add_quad(a, b, c, d, material);
        } else {
            t.add_quad(d, c, b, a, material);
        }
    }
    let eye = Vec3::new(0.0, 0.0, eye_z);
    let camera = Camera::look_at(eye, Vec3::ZERO, Vec3::Y, 40.0, width, 1).unwrap();
    let wall = Material {
        bsdf: Bsdf::Diffuse {
            albedo: Vec3::splat(0.5),
        },
        emission: Vec3::ZERO,
    };
    let materials = squares
        .iter()
        .map(|s| s.3)
        .max()
        .map_or(1, |m| m as usize + 1);
    let light = Emitter::Point {
        position: Vec3::new(0.0, 0.0, light_z),
        intensity: Vec3::ONE,
    };
    Scene::new(
        camera,
        vec![wall; materials],
        EmitterSet::new(vec![light]).unwrap(),
        Media::default(),
        t,
    )
    .unwrap()
}

/// Two facing diffuse walls, z = 0 (facing +z) and z = 1 (facing -z), and a point light
/// between them: light reaches the floor wall after one bounce off the ceiling wall.
pub(crate) fn corridor() -> Scene {
    squares_under_a_point_light(&[(20.0, 0.0, true, 0), (20.0, 1.0, false, 0)], 0.5, 0.9, 2)
}

/// A lit 1 x 1 square (a dot, a decal, the top of a small object) at z = 1 above a far
/// floor at z = 0, both diffuse and facing +z, under a ceiling at z = 3 that a point
/// light at z = 2 lights: the light reaching the square and the floor after one bounce
/// comes down from the ceiling.
pub(crate) fn feature_under_a_ceiling() -> Scene {
    let squares = [
        (0.5, 1.0, true, 0),
        (20.0, 0.0, true, 0),
        (20.0, 3.0, false, 0),
    ];
    squares_under_a_point_light(&squares, 2.0, 2.5, 3)
}

/// A camera photon of `bsdf` with normal +z, seen from `wo`, in pixel 3.
pub(crate) fn photon(bsdf: Bsdf, wo: Vec3, material: u32) -> CameraPhoton {
    CameraPhoton {
        material,
        frame: Frame::new(Vec3::Z),
        wo,
        bsdf,
        pixel: 3,
        throughput: Vec3::ONE,
    }
}

/// One photon map of `surface`, taken in an image of `width` x 1 pixels.
pub(crate) fn map_of(surface: &SurfacePhotons, width: u32) -> PhotonMap {
    let limits = SurfaceLimits::of(surface, (width, 1));
    PhotonMap::build(surface, limits, &StoreParams::default(), 1, false).unwrap()
}

/// Photon 0 on the floor's lit side (pixel 0), photon 1 at the same place but on the
/// floor's other side (pixel 1); material 0, radius 0.25.
pub(crate) fn photons() -> SurfacePhotons {
    let mut s = SurfacePhotons::default();
    for (pixel, n) in [(0u32, Vec3::Z), (1, Vec3::NEG_Z)] {
        s.photons.push(CameraPhoton {
            material: 0,
            frame: Frame::new(n),
            wo: Vec3::Z,
            bsdf: Bsdf::Diffuse {
                albedo: Vec3::splat(0.5),
            },
            pixel,
            throughput: Vec3::ONE,
        });
        s.centers.push([0.0, 0.0, 0.0]);
        s.radii.push(0.25);
    }
    s
}

/// Photons facing +z of radius 0.25 at the centre of [`feature_under_a_ceiling`]'s square
/// (pixel 0), on the middle of its edge (pixel 1), and at `third` (pixel 2).
pub(crate) fn square_photons(third: Vec3) -> SurfacePhotons {
    let mut surface = photons();
    surface.photons[1].frame = Frame::new(Vec3::Z);
    surface.centers = vec![[0.0, 0.0, 1.0], [0.5, 0.0, 1.0]];
    let mut p = surface.photons[0];
    p.pixel = 2;
    surface.push(p, third, 0.25);
    surface
}
