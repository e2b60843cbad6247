//! The photon pipeline on small scenes with known answers, traced by the exhaustive triangle
//! tracer.

use bpm::render::bsdf::Bsdf;
use bpm::render::camera::Camera;
use bpm::render::emitters::{Emitter, EmitterSet};
use bpm::render::pipeline::{Material, RenderParams, Renderer, Scene};
use bpm::render::tracer::TriangleTracer;
use bpm::{StoreKind, StoreParams};
use glam::Vec3;

/// An axis-aligned box with its faces turned inwards, all of material `material`.
fn closed_box(tracer: &mut TriangleTracer, lo: Vec3, hi: Vec3, material: u32) {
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

fn mean(image: &[Vec3]) -> f32 {
    image.iter().map(|c| c.x).sum::<f32>() / image.len() as f32
}

fn furnace(params: RenderParams, phases: u32) -> Vec<Vec3> {
    let mut tracer = TriangleTracer::default();
    closed_box(&mut tracer, Vec3::splat(-1.0), Vec3::splat(1.0), 0);
    let le = Vec3::ONE;
    let emitters = EmitterSet::new(
        tracer
            .triangles
            .iter()
            .map(|t| Emitter::Triangle {
                v: t.v,
                radiance: le,
            })
            .collect(),
    )
    .unwrap();
    let scene = Scene {
        camera: Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 60.0, 12, 12).unwrap(),
        materials: vec![Material {
            bsdf: Bsdf::Diffuse {
                albedo: Vec3::splat(0.5),
            },
            emission: le,
        }],
        emitters,
        tracer: &tracer,
    };
    let mut r = Renderer::new(scene, params);
    for _ in 0..phases {
        r.run_phase().unwrap();
    }
    r.image()
}

fn furnace_params() -> RenderParams {
    RenderParams {
        light_paths: 20_000,
        max_depth: 40,
        radius_scale: 3.0,
        ..RenderParams::default()
    }
}

#[test]
fn furnace_converges_to_emission_over_one_minus_albedo() {
    // Inside a closed diffuse box of albedo 0.5 emitting 1 everywhere, radiance is 1 / (1 - 0.5).
    let image = furnace(furnace_params(), 4);
    let m = mean(&image);
    assert!((m - 2.0).abs() < 0.04, "mean radiance {m}, expected 2");
    // Single pixels are noisy after four phases; none may be far off or non-finite.
    for c in &image {
        assert!(c.is_finite() && c.x > 1.0 && c.x < 4.0, "pixel {c}");
    }
}

#[test]
fn point_light_on_a_plane_gives_the_analytic_radiance() {
    // A diffuse floor (albedo 0.6) 2 below a point light of intensity 5: L = 0.6/pi * 5 cos / d^2.
    let mut tracer = TriangleTracer::default();
    tracer.add_quad(
        Vec3::new(-50.0, 0.0, -50.0),
        Vec3::new(-50.0, 0.0, 50.0),
        Vec3::new(50.0, 0.0, 50.0),
        Vec3::new(50.0, 0.0, -50.0),
        0,
    );
    let light = Vec3::new(0.0, 2.0, 0.0);
    let camera = Camera::look_at(
        Vec3::new(0.5, 4.0, 0.0),
        Vec3::new(0.5, 0.0, 0.0),
        Vec3::Z,
        50.0,
        16,
        16,
    )
    .unwrap();
    let scene = Scene {
        camera,
        materials: vec![Material {
            bsdf: Bsdf::Diffuse {
                albedo: Vec3::splat(0.6),
            },
            emission: Vec3::ZERO,
        }],
        emitters: EmitterSet::new(vec![Emitter::Point {
            position: light,
            intensity: Vec3::splat(5.0),
        }])
        .unwrap(),
        tracer: &tracer,
    };
    let mut r = Renderer::new(
        scene,
        RenderParams {
            light_paths: 1000,
            samples_per_pixel: 64,
            ..RenderParams::default()
        },
    );
    r.run_phase().unwrap();
    let image = r.image();
    for y in 0..16 {
        for x in 0..16 {
            // The radiance averaged over the pixel on an 8 x 8 grid of floor points.
            let mut want = 0.0;
            for k in 0..64 {
                let d = camera.direction(
                    x as f32 + (k % 8) as f32 / 8.0 + 1.0 / 16.0,
                    y as f32 + (k / 8) as f32 / 8.0 + 1.0 / 16.0,
                );
                let p = camera.position + d * (-camera.position.y / d.y);
                let to = light - p;
                want += 0.6 / std::f32::consts::PI * 5.0 * (to.y / to.length())
                    / to.length_squared()
                    / 64.0;
            }
            let got = image[y * 16 + x].x;
            assert!(
                (got - want).abs() < 0.03 * want,
                "pixel ({x}, {y}): {got} vs {want}"
            );
        }
    }
}

#[test]
fn image_does_not_depend_on_threads_or_store_kind() {
    let params = RenderParams {
        light_paths: 4_000,
        ..furnace_params()
    };
    let reference = furnace(params, 2);
    let close = |a: &[Vec3], b: &[Vec3]| {
        a.iter()
            .zip(b)
            .all(|(x, y)| (*x - *y).abs().max_element() <= 1e-5 * x.abs().max_element().max(1.0))
    };
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let image = pool.install(|| furnace(params, 2));
        assert!(close(&reference, &image), "{threads} threads");
    }
    for kind in [
        StoreKind::KdTree,
        StoreKind::HashedGrid,
        StoreKind::BruteForce,
    ] {
        let image = furnace(
            RenderParams {
                store: StoreParams::new(kind),
                ..params
            },
            2,
        );
        assert!(close(&reference, &image), "{}", kind.name());
    }
}
