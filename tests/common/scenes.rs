//! Small test scenes for the exhaustive triangle tracer, shared by the render tests and the
//! render benchmark.
#![allow(dead_code)]

use bpm::render::bsdf::Bsdf;
use bpm::render::camera::Camera;
use bpm::render::emitters::{Emitter, EmitterSet};
use bpm::render::medium::Media;
use bpm::render::tracer::{Tracer, Triangle, TriangleTracer};
use bpm::render::{Material, Scene};
use glam::Vec3;

/// An axis-aligned box with its faces turned inwards, all of material `material`.
pub fn closed_box(tracer: &mut TriangleTracer, lo: Vec3, hi: Vec3, material: u32) {
    let c = [lo, hi];
    let corner = |x: usize, y: usize, z: usize| Vec3::new(c[x].x, c[y].y, c[z].z);
    let centre = (lo + hi) * 0.5;
    let faces = [
        [
            corner(0, 0, 0),
            corner(0, 1, 0),
            corner(0, 1, 1),
            corner(0, 0, 1),
        ],
        [
            corner(1, 0, 0),
            corner(1, 1, 0),
            corner(1, 1, 1),
            corner(1, 0, 1),
        ],
        [
            corner(0, 0, 0),
            corner(1, 0, 0),
            corner(1, 0, 1),
            corner(0, 0, 1),
        ],
        [
            corner(0, 1, 0),
            corner(1, 1, 0),
            corner(1, 1, 1),
            corner(0, 1, 1),
        ],
        [
            corner(0, 0, 0),
            corner(1, 0, 0),
            corner(1, 1, 0),
            corner(0, 1, 0),
        ],
        [
            corner(0, 0, 1),
            corner(1, 0, 1),
            corner(1, 1, 1),
            corner(0, 1, 1),
        ],
    ];
    for [a, b, cc, d] in faces {
        let n = (b - a).cross(cc - a);
        if n.dot(centre - a) > 0.0 {
            tracer.add_quad(a, b, cc, d, material);
        } else {
            tracer.add_quad(a, d, cc, b, material);
        }
    }
}

/// A small grey room with a red and a green wall, a box in it, and a square light under the
/// ceiling (a Cornell-like test scene).
pub fn small_room(tracer: &mut TriangleTracer) -> (Vec<Material>, EmitterSet) {
    let (w, h) = (2.0f32, 2.0f32);
    let white = 0;
    let (red, green, light) = (1, 2, 3);
    // Floor, ceiling, back wall (white); left red, right green; open towards -z (the camera).
    tracer.add_quad(
        Vec3::new(-w, 0.0, -w),
        Vec3::new(-w, 0.0, w),
        Vec3::new(w, 0.0, w),
        Vec3::new(w, 0.0, -w),
        white,
    );
    tracer.add_quad(
        Vec3::new(-w, h, -w),
        Vec3::new(w, h, -w),
        Vec3::new(w, h, w),
        Vec3::new(-w, h, w),
        white,
    );
    tracer.add_quad(
        Vec3::new(-w, 0.0, w),
        Vec3::new(-w, h, w),
        Vec3::new(w, h, w),
        Vec3::new(w, 0.0, w),
        white,
    );
    tracer.add_quad(
        Vec3::new(w, 0.0, -w),
        Vec3::new(w, 0.0, w),
        Vec3::new(w, h, w),
        Vec3::new(w, h, -w),
        red,
    );
    tracer.add_quad(
        Vec3::new(-w, 0.0, -w),
        Vec3::new(-w, h, -w),
        Vec3::new(-w, h, w),
        Vec3::new(-w, 0.0, w),
        green,
    );
    closed_box(
        tracer,
        Vec3::new(-0.9, 0.0, 0.2),
        Vec3::new(0.1, 0.9, 1.2),
        white,
    );
    // The box's faces point inwards; turn them outwards.
    let n = tracer.triangles.len();
    for t in &mut tracer.triangles[n - 12..] {
        t.v.swap(1, 2);
    }
    let s = 0.5;
    let y = h - 0.01;
    let first = tracer.triangles.len();
    tracer.add_quad(
        Vec3::new(-s, y, -s),
        Vec3::new(s, y, -s),
        Vec3::new(s, y, s),
        Vec3::new(-s, y, s),
        light,
    );
    let le = Vec3::new(8.0, 7.0, 6.0);
    let emitters = emitters_of(&tracer.triangles[first..], le);
    let diffuse = |c: Vec3| Material {
        bsdf: Bsdf::Diffuse { albedo: c },
        emission: Vec3::ZERO,
    };
    let materials = vec![
        diffuse(Vec3::splat(0.7)),
        diffuse(Vec3::new(0.63, 0.065, 0.05)),
        diffuse(Vec3::new(0.14, 0.45, 0.091)),
        Material {
            bsdf: Bsdf::Diffuse { albedo: Vec3::ZERO },
            emission: le,
        },
    ];
    (materials, emitters)
}

/// A UV sphere of `n` x `n/2` quads with outward winding.
pub fn sphere(tracer: &mut TriangleTracer, c: Vec3, r: f32, n: usize, material: u32) {
    let p = |i: usize, j: usize| {
        let (theta, phi) = (
            std::f32::consts::PI * j as f32 / (n / 2) as f32,
            std::f32::consts::TAU * i as f32 / n as f32,
        );
        c + r * Vec3::new(
            theta.sin() * phi.cos(),
            theta.cos(),
            theta.sin() * phi.sin(),
        )
    };
    for j in 0..n / 2 {
        for i in 0..n {
            let (a, b, cc, d) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
            for tri in [[a, b, cc], [a, cc, d]] {
                let nrm = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
                if nrm.length_squared() < 1e-12 {
                    continue;
                }
                let tri = if nrm.dot(tri[0] - c) < 0.0 {
                    [tri[0], tri[2], tri[1]]
                } else {
                    tri
                };
                tracer.triangles.push(Triangle { v: tri, material });
            }
        }
    }
}

/// Emitters for triangles that emit `radiance` (the emissive faces of a scene).
pub fn emitters_of(triangles: &[Triangle], radiance: Vec3) -> EmitterSet {
    EmitterSet::new(
        triangles
            .iter()
            .map(|t| Emitter::Triangle { v: t.v, radiance })
            .collect(),
    )
    .unwrap()
}

/// The furnace: a closed box [-1, 1]^3 of albedo 0.5 emitting 1 everywhere, so the radiance
/// inside is 1 / (1 - 0.5) = 2.
pub fn furnace_box(tracer: &mut TriangleTracer) -> (Vec<Material>, EmitterSet) {
    closed_box(tracer, Vec3::splat(-1.0), Vec3::splat(1.0), 0);
    let materials = vec![Material {
        bsdf: Bsdf::Diffuse {
            albedo: Vec3::splat(0.5),
        },
        emission: Vec3::ONE,
    }];
    (materials, emitters_of(&tracer.triangles, Vec3::ONE))
}

/// The checked scene of `camera`, `materials` and `emitters` in vacuum, tracing through a copy
/// of `tracer` (a triangle tracer, or a scene's shared one).
pub fn scene_in_vacuum<T: Tracer + Clone + 'static>(
    camera: Camera,
    materials: Vec<Material>,
    emitters: EmitterSet,
    tracer: &T,
) -> Scene {
    Scene::new(
        camera,
        materials,
        emitters,
        Media::default(),
        tracer.clone(),
    )
    .expect("scene")
}
