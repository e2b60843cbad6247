//! The photon pipeline on small scenes with known answers, traced by the exhaustive triangle
//! tracer.

use bpm::render::bsdf::Bsdf;
use bpm::render::camera::Camera;
use bpm::render::emitters::{Emitter, EmitterSet};
use bpm::render::medium::Media;
use bpm::render::tracer::TriangleTracer;
use bpm::render::{Material, RenderParams, Renderer, Scene};
use bpm::{StoreKind, StoreParams};
use glam::Vec3;

mod common;
use common::scenes::{closed_box, emitters_of, furnace_box, scene_in_vacuum, small_room, sphere};

/// The small room, seen from its open side at 24 x 24, after `phases` photon-mapping phases.
fn render_room(params: RenderParams, phases: u32) -> (Vec<Vec3>, bpm::render::RenderStats) {
    let mut tracer = TriangleTracer::default();
    let (materials, emitters) = small_room(&mut tracer);
    let scene = scene_in_vacuum(room_camera(), materials, emitters, &tracer);
    let mut r = Renderer::new(scene, params).unwrap();
    for _ in 0..phases {
        r.run_phase().unwrap();
    }
    (r.image(), r.stats())
}

fn room_camera() -> Camera {
    Camera::look_at(
        Vec3::new(0.0, 1.0, -5.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::Y,
        45.0,
        24,
        24,
    )
    .unwrap()
}

fn mean(image: &[Vec3]) -> f32 {
    image.iter().map(|c| c.x).sum::<f32>() / image.len() as f32
}

fn furnace(params: RenderParams, phases: u32) -> Vec<Vec3> {
    let mut tracer = TriangleTracer::default();
    let (materials, emitters) = furnace_box(&mut tracer);
    let scene = scene_in_vacuum(
        Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 60.0, 12, 12).unwrap(),
        materials,
        emitters,
        &tracer,
    );
    let mut r = Renderer::new(scene, params).unwrap();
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
    let scene = scene_in_vacuum(
        camera,
        vec![Material {
            bsdf: Bsdf::Diffuse {
                albedo: Vec3::splat(0.6),
            },
            emission: Vec3::ZERO,
        }],
        EmitterSet::new(vec![Emitter::Point {
            position: light,
            intensity: Vec3::splat(5.0),
        }])
        .unwrap(),
        &tracer,
    );
    let mut r = Renderer::new(
        scene,
        RenderParams {
            light_paths: 1000,
            samples_per_pixel: 64,
            ..RenderParams::default()
        },
    )
    .unwrap();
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
        // The same through the renderer's own pool.
        let image = furnace(
            RenderParams {
                threads: threads as u32,
                ..params
            },
            2,
        );
        assert!(close(&reference, &image), "threads = {threads}");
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

use bpm::render::PathTracer;

#[test]
fn path_tracer_furnace_converges_too() {
    let mut tracer = TriangleTracer::default();
    let (materials, emitters) = furnace_box(&mut tracer);
    let scene = scene_in_vacuum(
        Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 60.0, 8, 8).unwrap(),
        materials,
        emitters,
        &tracer,
    );
    let mut pt = PathTracer::new(
        scene,
        RenderParams {
            samples_per_pixel: 64,
            max_depth: 40,
            ..RenderParams::default()
        },
    )
    .unwrap();
    pt.run_pass().unwrap();
    let m = mean(&pt.image());
    assert!(
        (m - 2.0).abs() < 0.03,
        "path-traced furnace {m}, expected 2"
    );
}

/// RMSE over 4 x 4-pixel blocks of a 24 x 24 image, leaving out the blocks that see the light
/// itself. Both integrators jitter the light's edges alike, and averaging over a block keeps
/// the reference's rare bright paths from dominating.
fn rmse(a: &[Vec3], b: &[Vec3]) -> f32 {
    let block = |img: &[Vec3], bx: usize, by: usize| -> Vec3 {
        (0..16)
            .map(|k| img[(by * 4 + k / 4) * 24 + bx * 4 + k % 4])
            .sum::<Vec3>()
            / 16.0
    };
    let mut sum = 0.0;
    let mut count = 0;
    for by in 0..6 {
        for bx in 0..6 {
            let lit =
                (0..16).any(|k| b[(by * 4 + k / 4) * 24 + bx * 4 + k % 4].max_element() > 1.0);
            if !lit {
                sum += (block(a, bx, by) - block(b, bx, by)).length_squared();
                count += 1;
            }
        }
    }
    (sum / count as f32).sqrt()
}

#[test]
fn photon_mapping_converges_to_the_path_traced_room() {
    let mut tracer = TriangleTracer::default();
    let (materials, emitters) = small_room(&mut tracer);
    let camera = Camera::look_at(
        Vec3::new(0.0, 1.0, -5.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::Y,
        45.0,
        24,
        24,
    )
    .unwrap();
    let params = RenderParams {
        samples_per_pixel: 1,
        light_paths: 5_000,
        max_depth: 12,
        radius_scale: 1.0,
        ..RenderParams::default()
    };
    let scene =
        |m: &Vec<Material>, e: &EmitterSet| scene_in_vacuum(camera, m.clone(), e.clone(), &tracer);
    let mut pt = PathTracer::new(
        scene(&materials, &emitters),
        RenderParams {
            samples_per_pixel: 4096,
            ..params
        },
    )
    .unwrap();
    pt.run_pass().unwrap();
    let reference = pt.image();
    let mut pm = Renderer::new(scene(&materials, &emitters), params).unwrap();
    let mut errors = Vec::new();
    for phases in [1u32, 4, 16] {
        while pm.phases() < phases {
            pm.run_phase().unwrap();
        }
        errors.push(rmse(&pm.image(), &reference));
    }
    // Means away from the light itself: how the light's edge falls in a pixel is jitter noise
    // of the camera pass (16 samples here against the reference's 4096), not light transport.
    let away: Vec<bool> = reference.iter().map(|c| c.max_element() < 1.0).collect();
    let mean_away = |img: &[Vec3]| {
        img.iter()
            .zip(&away)
            .filter(|(_, a)| **a)
            .map(|(c, _)| c.x)
            .sum::<f32>()
            / away.iter().filter(|a| **a).count() as f32
    };
    let (m_pm, m_pt) = (mean_away(&pm.image()), mean_away(&reference));
    assert!(
        (m_pm - m_pt).abs() < 0.05 * m_pt,
        "photon-mapping mean {m_pm} vs path-traced {m_pt}"
    );
    eprintln!("RMSE after 1, 4, 16 phases: {errors:?}; means {m_pm} {m_pt}");
    assert!(
        errors[2] < errors[1] && errors[1] < 0.8 * errors[0],
        "RMSE does not fall with phases: {errors:?}"
    );
    assert!(
        errors[2] < 0.12 * m_pt,
        "RMSE after 16 phases {} against a mean of {m_pt}",
        errors[2]
    );
}

#[test]
fn area_light_is_not_shadowed_by_itself_far_from_the_origin() {
    // Shadow rays end just short of the light. Far from the origin, the margin they start off
    // the floor with must not carry them into the light itself. Under a square light of
    // half-width a at height h, the floor's radiance is rho * Le * F, with the form factor F of
    // the square seen from its centre's normal.
    for offset in [0.0f32, 50.0, 3000.0] {
        let o = Vec3::new(offset, 0.0, offset);
        let (a, h, le, rho) = (0.5f32, 1.0f32, 2.0f32, 0.6f32);
        let mut tracer = TriangleTracer::default();
        tracer.add_quad(
            o + Vec3::new(-20.0, 0.0, -20.0),
            o + Vec3::new(-20.0, 0.0, 20.0),
            o + Vec3::new(20.0, 0.0, 20.0),
            o + Vec3::new(20.0, 0.0, -20.0),
            0,
        );
        let first = tracer.triangles.len();
        tracer.add_quad(
            o + Vec3::new(-a, h, -a),
            o + Vec3::new(a, h, -a),
            o + Vec3::new(a, h, a),
            o + Vec3::new(-a, h, a),
            1,
        );
        let emitters = emitters_of(&tracer.triangles[first..], Vec3::splat(le));
        let camera = Camera::look_at(o + Vec3::new(0.0, 0.8, 0.0), o, Vec3::Z, 2.0, 9, 9).unwrap();
        let scene = scene_in_vacuum(
            camera,
            vec![
                Material {
                    bsdf: Bsdf::Diffuse {
                        albedo: Vec3::splat(rho),
                    },
                    emission: Vec3::ZERO,
                },
                Material {
                    bsdf: Bsdf::Diffuse { albedo: Vec3::ZERO },
                    emission: Vec3::splat(le),
                },
            ],
            emitters,
            &tracer,
        );
        let mut r = Renderer::new(
            scene,
            RenderParams {
                samples_per_pixel: 4096,
                light_paths: 1,
                max_depth: 1,
                ..RenderParams::default()
            },
        )
        .unwrap();
        r.run_phase().unwrap();
        let x = a / h;
        let q = (1.0 + x * x).sqrt();
        let form_factor = (4.0 / (2.0 * std::f32::consts::PI)) * 2.0 * (x / q) * (x / q).atan();
        let want = rho * le * form_factor;
        let got = r.image()[4 * 9 + 4].x;
        assert!(
            (got - want).abs() < 0.02 * want,
            "offset {offset}: {got} vs {want}"
        );
    }
}

#[test]
fn stats_count_phases_photons_paths_and_stage_times() {
    let mut tracer = TriangleTracer::default();
    let (materials, emitters) = furnace_box(&mut tracer);
    let scene = scene_in_vacuum(
        Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 60.0, 8, 8).unwrap(),
        materials,
        emitters,
        &tracer,
    );
    let mut r = Renderer::new(
        scene,
        RenderParams {
            light_paths: 3_000,
            samples_per_pixel: 2,
            ..RenderParams::default()
        },
    )
    .unwrap();
    r.run_phase().unwrap();
    r.run_phase().unwrap();
    let s = r.stats();
    assert_eq!(s.phases, 2);
    // Every camera ray in a closed box ends on a diffuse wall: one photon each.
    assert_eq!(s.camera_photons, 2 * 8 * 8 * 2);
    assert_eq!(s.light_paths, 6_000);
    assert!(s.gathers > 0);
    assert_eq!(s.store.photons, 8 * 8 * 2);
    let t = s.times;
    for (name, v) in [
        ("search", t.photon_search),
        ("tracing", t.photon_tracing),
        ("build", t.store_build),
        ("geometry", t.geometry),
        ("luminance", t.luminance),
        ("camera", t.camera_pass),
    ] {
        assert!(v.is_finite() && v >= 0.0, "{name}: {v}");
    }
    assert!(t.geometry > 0.0 && t.photon_search > 0.0 && t.luminance > 0.0);
}

#[test]
fn glass_sphere_caustic_converges_to_the_path_tracer() {
    // Light through a glass ball onto a diffuse floor: photon mapping gathers the caustic after
    // two specular refractions; the path tracer finds it by BSDF sampling the light through
    // the ball (a large light keeps that affordable).
    let mut tracer = TriangleTracer::default();
    tracer.add_quad(
        Vec3::new(-4.0, 0.0, -4.0),
        Vec3::new(-4.0, 0.0, 4.0),
        Vec3::new(4.0, 0.0, 4.0),
        Vec3::new(4.0, 0.0, -4.0),
        0,
    );
    sphere(&mut tracer, Vec3::new(0.0, 1.0, 0.0), 0.5, 24, 1);
    let first = tracer.triangles.len();
    let (s, y) = (1.2f32, 3.0f32);
    tracer.add_quad(
        Vec3::new(-s, y, -s),
        Vec3::new(s, y, -s),
        Vec3::new(s, y, s),
        Vec3::new(-s, y, s),
        2,
    );
    let le = Vec3::splat(3.0);
    let emitters = emitters_of(&tracer.triangles[first..], le);
    let materials = vec![
        Material {
            bsdf: Bsdf::Diffuse {
                albedo: Vec3::splat(0.7),
            },
            emission: Vec3::ZERO,
        },
        Material {
            bsdf: Bsdf::Dielectric {
                ior: 1.5,
                transmittance: Vec3::ONE,
            },
            emission: Vec3::ZERO,
        },
        Material {
            bsdf: Bsdf::Diffuse { albedo: Vec3::ZERO },
            emission: le,
        },
    ];
    // Looking down at the floor under the ball, from the side so the ball hides little of it.
    let camera = Camera::look_at(
        Vec3::new(0.0, 2.5, -2.5),
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::Y,
        40.0,
        16,
        16,
    )
    .unwrap();
    let scene = || scene_in_vacuum(camera, materials.clone(), emitters.clone(), &tracer);
    let params = RenderParams {
        samples_per_pixel: 1,
        light_paths: 20_000,
        max_depth: 8,
        radius_scale: 1.5,
        ..RenderParams::default()
    };
    let mut pt = PathTracer::new(
        scene(),
        RenderParams {
            samples_per_pixel: 1024,
            ..params
        },
    )
    .unwrap();
    pt.run_pass().unwrap();
    let reference = pt.image();
    let mut pm = Renderer::new(scene(), params).unwrap();
    pm.run_phase().unwrap();
    let first = pm.image();
    while pm.phases() < 8 {
        pm.run_phase().unwrap();
    }
    let image = pm.image();
    // Pixels whose whole footprint sees the floor.
    let floor: Vec<bool> = (0..16 * 16)
        .map(|i| {
            use bpm::render::tracer::{Hit, Ray, Tracer};
            [
                (0.05f32, 0.05f32),
                (0.95, 0.05),
                (0.05, 0.95),
                (0.95, 0.95),
                (0.5, 0.5),
            ]
            .iter()
            .all(|&(dx, dy)| {
                let d = camera.direction((i % 16) as f32 + dx, (i / 16) as f32 + dy);
                let mut h = [Hit::MISS];
                tracer
                    .intersect(
                        &[Ray {
                            origin: camera.position.to_array(),
                            tmin: 0.0,
                            dir: d.to_array(),
                            tmax: f32::INFINITY,
                        }],
                        &mut h,
                    )
                    .unwrap();
                h[0].material == 0
            })
        })
        .collect();
    // Split the floor by where its pixel centre lands: far from the ball, or right under it.
    let floor_xz = |i: usize| {
        let d = camera.direction((i % 16) as f32 + 0.5, (i / 16) as f32 + 0.5);
        let p = camera.position + d * (-camera.position.y / d.y);
        Vec3::new(p.x, 0.0, p.z).length()
    };
    let open: Vec<usize> = (0..256)
        .filter(|&i| floor[i] && floor_xz(i) > 1.3)
        .collect();
    let under: Vec<usize> = (0..256)
        .filter(|&i| floor[i] && floor_xz(i) < 0.25)
        .collect();
    assert!(
        open.len() > 40 && under.len() > 2,
        "open {} / under {} pixels",
        open.len(),
        under.len()
    );
    let mean_of =
        |img: &[Vec3], px: &[usize]| px.iter().map(|&i| img[i].x).sum::<f32>() / px.len() as f32;
    let rmse_of = |img: &[Vec3], px: &[usize]| {
        (px.iter()
            .map(|&i| (img[i] - reference[i]).length_squared())
            .sum::<f32>()
            / px.len() as f32)
            .sqrt()
    };
    let (open_pm, open_pt) = (mean_of(&image, &open), mean_of(&reference, &open));
    assert!(
        (open_pm - open_pt).abs() < 0.05 * open_pt,
        "open floor: photon mapping {open_pm}, path tracing {open_pt}"
    );
    let (e1, e8) = (rmse_of(&first, &open), rmse_of(&image, &open));
    assert!(
        e8 < 0.7 * e1,
        "open-floor RMSE does not fall: {e1} after 1 phase, {e8} after 8"
    );
    // The ball focuses the light that falls on it into its shadow, where the two integrators
    // agree too (the photon estimate blurs the focus a little).
    let (caustic, caustic_pt) = (mean_of(&image, &under), mean_of(&reference, &under));
    assert!(
        (caustic - caustic_pt).abs() < 0.12 * caustic_pt,
        "under the ball: photon mapping {caustic}, path tracing {caustic_pt}"
    );
    assert!(
        caustic > 0.8 * open_pm,
        "under the ball {caustic} against {open_pm} on the open floor"
    );
}

#[test]
fn stores_grouped_by_material_render_the_same_light() {
    // One material: the grouped map is the single store.
    let params = RenderParams {
        light_paths: 4_000,
        ..furnace_params()
    };
    let one = furnace(params, 2);
    let grouped = furnace(
        RenderParams {
            group_by_material: true,
            ..params
        },
        2,
    );
    assert!(one
        .iter()
        .zip(&grouped)
        .all(|(a, b)| (*a - *b).abs().max_element() <= 1e-5 * a.max_element().max(1.0)));
    // Several materials: a hit gathers only from its own material's photons, which changes
    // the estimate only at material borders.
    let render = |group_by_material: bool| {
        let (image, stats) = render_room(
            RenderParams {
                light_paths: 20_000,
                group_by_material,
                ..RenderParams::default()
            },
            4,
        );
        (mean(&image), stats)
    };
    let ((m1, s1), (m2, s2)) = (render(false), render(true));
    assert!((m1 - m2).abs() < 0.03 * m1, "one store {m1}, grouped {m2}");
    assert_eq!(s1.camera_photons, s2.camera_photons);
    // The largest group's store holds fewer photons than all of them.
    assert!(
        s2.store.photons < s1.store.photons,
        "{} vs {}",
        s2.store.photons,
        s1.store.photons
    );
}

#[test]
fn density_radii_keep_the_furnace_and_the_room() {
    use bpm::render::RadiusPolicy;
    let image = furnace(
        RenderParams {
            radius_policy: RadiusPolicy::Density,
            ..furnace_params()
        },
        4,
    );
    let m = mean(&image);
    assert!((m - 2.0).abs() < 0.05, "furnace with density radii: {m}");
    let render = |radius_policy: RadiusPolicy| {
        render_room(
            RenderParams {
                light_paths: 20_000,
                radius_policy,
                ..RenderParams::default()
            },
            4,
        )
        .0
    };
    let (a, b) = (
        render(RadiusPolicy::Footprint),
        render(RadiusPolicy::Density),
    );
    let (ma, mb) = (mean(&a), mean(&b));
    assert!((ma - mb).abs() < 0.04 * ma, "footprint {ma}, density {mb}");
    assert!(a != b, "the density policy changed no radius");
}

#[test]
fn capture_keeps_the_phase_workload_and_changes_no_pixel() {
    let params = RenderParams {
        light_paths: 4_000,
        ..RenderParams::default()
    };
    let mut tracer = TriangleTracer::default();
    let (materials, emitters) = small_room(&mut tracer);
    let scene = || scene_in_vacuum(room_camera(), materials.clone(), emitters.clone(), &tracer);
    let mut plain = Renderer::new(scene(), params).unwrap();
    let mut captured = Renderer::new(scene(), params).unwrap();
    captured.set_capture(true);
    for _ in 0..2 {
        plain.run_phase().unwrap();
        captured.run_phase().unwrap();
    }
    assert_eq!(plain.image(), captured.image(), "capture changes no pixel");
    assert!(plain.captured().is_none());
    let c = captured.captured().expect("the last phase is kept");
    let s = captured.stats();
    assert_eq!(c.centers.len(), s.store.photons);
    assert_eq!(c.radii.len(), c.centers.len());
    assert!(c.radii.iter().all(|r| r.is_finite() && *r > 0.0));
    // Every gather came from one point query: the queries find at least the gathered photons.
    let store = bpm::build_store(
        &c.centers,
        &c.radii,
        &StoreParams::new(StoreKind::BruteForce),
    )
    .unwrap();
    let mut found = Vec::new();
    let mut total = 0u64;
    for p in &c.points {
        found.clear();
        store.query_point(Vec3::from(*p), &mut found);
        total += found.len() as u64;
    }
    let last_phase_gathers =
        s.gathers - plain_gathers_of_first_phase(&materials, &emitters, &tracer);
    assert!(
        total >= last_phase_gathers && last_phase_gathers > 0,
        "{total} found, {last_phase_gathers} gathered"
    );
    // Light paths: at least one segment per path that hit anything, each from its origin to a hit.
    assert!(c.segments.len() >= c.points.len() && c.segments.len() > 1000);
    for seg in &c.segments {
        assert!(
            (seg.dir.length() - 1.0).abs() < 1e-4 && seg.tmax > seg.tmin && seg.tmax.is_finite()
        );
    }
    captured.set_capture(false);
    assert!(captured.captured().is_none());
}

/// The gathers of phase 1 alone, to isolate the last phase's count in the test above.
fn plain_gathers_of_first_phase(
    materials: &[bpm::render::Material],
    emitters: &bpm::render::emitters::EmitterSet,
    tracer: &TriangleTracer,
) -> u64 {
    let scene = scene_in_vacuum(room_camera(), materials.to_vec(), emitters.clone(), tracer);
    let mut r = Renderer::new(
        scene,
        RenderParams {
            light_paths: 4_000,
            ..RenderParams::default()
        },
    )
    .unwrap();
    r.run_phase().unwrap();
    r.stats().gathers
}

/// The scene filled with a homogeneous medium, as the path tracer sees it.
fn medium_render(
    scene: Scene,
    medium: bpm::render::medium::Medium,
    params: RenderParams,
    passes: u32,
) -> Vec<Vec3> {
    let scene = scene.with_media(Media::filling(medium)).unwrap();
    let mut pt = PathTracer::new(scene, params).unwrap();
    for _ in 0..passes {
        pt.run_pass().unwrap();
    }
    pt.image()
}

#[test]
fn absorbing_medium_attenuates_by_beer_lambert_exactly() {
    // A camera 3 units in front of an emitting wall (Le = 2), through a medium that only
    // absorbs (sigma_a per channel): every pixel sees Le exp(-sigma_a d) along its own ray.
    let mut tracer = TriangleTracer::default();
    let (a, b, c, d) = (
        Vec3::new(-50.0, -50.0, 3.0),
        Vec3::new(-50.0, 50.0, 3.0),
        Vec3::new(50.0, 50.0, 3.0),
        Vec3::new(50.0, -50.0, 3.0),
    );
    // Wound towards the camera (-z), so its emitting side faces it.
    tracer.add_quad(a, b, c, d, 0);
    let emission = Vec3::splat(2.0);
    let camera = Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 40.0, 8, 8).unwrap();
    let scene = scene_in_vacuum(
        camera,
        vec![Material {
            bsdf: Bsdf::Diffuse { albedo: Vec3::ZERO },
            emission,
        }],
        emitters_of(&tracer.triangles, emission),
        &tracer,
    );
    let sigma_a = Vec3::new(0.1, 0.3, 0.6);
    let medium = bpm::render::medium::Medium {
        sigma_a,
        sigma_s: Vec3::ZERO,
        g: 0.0,
    };
    let params = RenderParams {
        samples_per_pixel: 16,
        ..RenderParams::default()
    };
    let image = medium_render(scene, medium, params, 1);
    for y in 0..8 {
        for x in 0..8 {
            // Distances vary within a pixel; bound the expected value by the pixel's corners.
            let dist = |sx: f32, sy: f32| 3.0 / camera.direction(sx, sy).z;
            let (near, far) = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
                .iter()
                .map(|(dx, dy)| dist(x as f32 + dx, y as f32 + dy))
                .fold((f32::MAX, 0.0f32), |(lo, hi), d| (lo.min(d), hi.max(d)));
            let got = image[y * 8 + x];
            for ch in 0..3 {
                let (hi, lo) = (
                    emission[ch] * (-sigma_a[ch] * near).exp(),
                    emission[ch] * (-sigma_a[ch] * far).exp(),
                );
                assert!(
                    got[ch] <= hi * 1.0001 && got[ch] >= lo * 0.9999,
                    "pixel ({x}, {y}) channel {ch}: {} not in [{lo}, {hi}]",
                    got[ch]
                );
            }
        }
    }
}

#[test]
fn single_scattering_from_a_point_light_matches_the_integral() {
    // An infinite thin medium, no geometry, a point light of intensity I beside a narrow
    // camera ray along +z. With one bounce, the radiance is the single-scattering integral
    //   L = int_0^inf sigma_s T(t) p(cos) I T(r) / r^2 dt,  x(t) = t z, r = |light - x(t)|.
    let tracer = TriangleTracer::default();
    let light = Vec3::new(0.0, 1.0, 2.0);
    let intensity = 10.0f32;
    let camera = Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 0.2, 1, 1).unwrap();
    let scene = scene_in_vacuum(
        camera,
        vec![Material {
            bsdf: Bsdf::Diffuse {
                albedo: Vec3::splat(0.5),
            },
            emission: Vec3::ZERO,
        }],
        EmitterSet::new(vec![Emitter::Point {
            position: light,
            intensity: Vec3::splat(intensity),
        }])
        .unwrap(),
        &tracer,
    );
    let medium = bpm::render::medium::Medium {
        sigma_a: Vec3::splat(0.02),
        sigma_s: Vec3::splat(0.08),
        g: 0.4,
    };
    let params = RenderParams {
        samples_per_pixel: 1 << 16,
        max_depth: 1,
        rr_depth: 8,
        ..RenderParams::default()
    };
    let scene_pm = scene_in_vacuum(
        scene.camera,
        scene.materials.clone(),
        scene.emitters.clone(),
        &scene.tracer,
    );
    let got = medium_render(scene, medium, params, 4)[0];
    // The photon pipeline: light sampling at its volume photons gives the same single scattering.
    let mut pm = Renderer::new(
        scene_pm.with_media(Media::filling(medium)).unwrap(),
        RenderParams {
            light_paths: 1000,
            samples_per_pixel: 1 << 14,
            ..params
        },
    )
    .unwrap();
    for _ in 0..4 {
        pm.run_phase().unwrap();
    }
    let got_pm = pm.image()[0];
    let (sigma_t, sigma_s) = (0.1f64, 0.08f64);
    let (g, i) = (0.4f64, intensity as f64);
    let hg = |c: f64| {
        (1.0 - g * g) / (4.0 * std::f64::consts::PI * (1.0 + g * g - 2.0 * g * c).powf(1.5))
    };
    let mut want = 0.0f64;
    let dt = 1e-3;
    let mut t = 0.5 * dt;
    while t < 300.0 {
        let to = glam::DVec3::new(0.0, 1.0, 2.0 - t);
        let r = to.length();
        // The path runs along +z and turns towards the light: cos = z . (to / r).
        want +=
            sigma_s * (-sigma_t * t).exp() * hg(to.z / r) * i * (-sigma_t * r).exp() / (r * r) * dt;
        t += dt;
    }
    eprintln!("single scattering: path tracer {got:?}, photon mapping {got_pm:?}, integral {want}");
    for ch in 0..3 {
        let rel_pm = (got_pm[ch] as f64 - want).abs() / want;
        assert!(
            rel_pm < 0.02,
            "photon mapping, channel {ch}: {} vs {want}",
            got_pm[ch]
        );
        let rel = (got[ch] as f64 - want).abs() / want;
        assert!(
            rel < 0.02,
            "channel {ch}: {} vs {want} ({:.2} %)",
            got[ch],
            100.0 * rel
        );
    }
}

fn fog() -> bpm::render::medium::Medium {
    bpm::render::medium::Medium {
        sigma_a: Vec3::new(0.04, 0.05, 0.06),
        sigma_s: Vec3::new(0.30, 0.25, 0.20),
        g: 0.3,
    }
}

#[test]
fn photon_mapping_in_fog_converges_to_the_path_tracer() {
    // The small room filled with fog: volume camera photons and light segments gathering from
    // them, against volumetric path tracing of the same scene.
    use bpm::render::medium::Media;
    let mut tracer = TriangleTracer::default();
    let (materials, emitters) = small_room(&mut tracer);
    let camera = room_camera();
    // 16 camera samples a phase: light sampling at volume photons near the light is spiky.
    let params = RenderParams {
        samples_per_pixel: 16,
        light_paths: 8_000,
        max_depth: 12,
        radius_scale: 1.5,
        ..RenderParams::default()
    };
    let scene = || scene_in_vacuum(camera, materials.clone(), emitters.clone(), &tracer);
    let foggy = || scene().with_media(Media::filling(fog())).unwrap();
    let mut pt = PathTracer::new(
        foggy(),
        RenderParams {
            samples_per_pixel: 4096,
            ..params
        },
    )
    .unwrap();
    pt.run_pass().unwrap();
    let reference = pt.image();
    let mut pm = Renderer::new(foggy(), params).unwrap();
    let mut errors = Vec::new();
    for phases in [1u32, 4, 16] {
        while pm.phases() < phases {
            pm.run_phase().unwrap();
        }
        errors.push(rmse(&pm.image(), &reference));
    }
    let s = pm.stats();
    assert!(s.volume_photons > 0 && s.gathers > 0);
    // Means over the pixels whose centre does not see the light: chosen by geometry, since a
    // choice by the reference's values would leave out its fireflies and bias the comparison.
    let away: Vec<bool> = (0..camera.width * camera.height)
        .map(|k| {
            let d = camera.direction(
                (k % camera.width) as f32 + 0.5,
                (k / camera.width) as f32 + 0.5,
            );
            let ray = bpm::render::tracer::Ray {
                origin: camera.position.to_array(),
                tmin: 0.0,
                dir: d.to_array(),
                tmax: f32::INFINITY,
            };
            let mut hit = [bpm::render::tracer::Hit::MISS];
            bpm::render::tracer::Tracer::intersect(&tracer, &[ray], &mut hit).unwrap();
            !hit[0].is_hit() || materials[hit[0].material as usize].emission == Vec3::ZERO
        })
        .collect();
    let mean_away = |img: &[Vec3]| {
        img.iter()
            .zip(&away)
            .filter(|(_, a)| **a)
            .map(|(c, _)| c.x + c.y + c.z)
            .sum::<f32>()
            / away.iter().filter(|a| **a).count() as f32
    };
    let (m_pm, m_pt) = (mean_away(&pm.image()), mean_away(&reference));
    eprintln!("fog: RMSE after 1, 4, 16 phases: {errors:?}; means {m_pm} {m_pt}");
    assert!(
        (m_pm - m_pt).abs() < 0.05 * m_pt,
        "photon-mapping mean {m_pm} vs path-traced {m_pt}"
    );
    assert!(
        errors[2] < errors[1] && errors[1] < 0.8 * errors[0],
        "RMSE does not fall with phases: {errors:?}"
    );
    assert!(
        errors[2] < 0.15 * m_pt / 3.0,
        "RMSE after 16 phases {}",
        errors[2]
    );
}

#[test]
fn fog_image_does_not_depend_on_the_store_kind() {
    use bpm::render::medium::Media;
    let mut tracer = TriangleTracer::default();
    let (materials, emitters) = small_room(&mut tracer);
    let mut images = Vec::new();
    for kind in [
        StoreKind::HashTree,
        StoreKind::KdTree,
        StoreKind::HashedGrid,
        StoreKind::BruteForce,
    ] {
        let scene = scene_in_vacuum(room_camera(), materials.clone(), emitters.clone(), &tracer);
        let mut r = Renderer::new(
            scene.with_media(Media::filling(fog())).unwrap(),
            RenderParams {
                light_paths: 3_000,
                store: StoreParams::new(kind),
                ..RenderParams::default()
            },
        )
        .unwrap();
        r.run_phase().unwrap();
        r.run_phase().unwrap();
        assert!(r.stats().volume_photons > 0);
        images.push(r.image());
    }
    for (k, img) in images.iter().enumerate().skip(1) {
        assert_eq!(img, &images[0], "store kind {k} changes the fog image");
    }
}

#[test]
fn absorbing_slab_attenuates_both_integrators_by_beer_lambert() {
    // A slab (a closed box, 1 thick, of IOR 1 glass that bends nothing) filled with an absorbing
    // medium, between the camera and an emitting wall: L = Le exp(-sigma_a d), d = 1 / cos.
    use bpm::render::medium::{Interior, Media, Medium};
    let mut tracer = TriangleTracer::default();
    tracer.add_quad(
        Vec3::new(-50.0, -50.0, 4.0),
        Vec3::new(-50.0, 50.0, 4.0),
        Vec3::new(50.0, 50.0, 4.0),
        Vec3::new(50.0, -50.0, 4.0),
        0,
    );
    let emitters = emitters_of(&tracer.triangles, Vec3::splat(2.0));
    closed_box(
        &mut tracer,
        Vec3::new(-20.0, -20.0, 1.5),
        Vec3::new(20.0, 20.0, 2.5),
        1,
    );
    // closed_box winds inwards; a medium boundary must wind outwards.
    let n = tracer.triangles.len();
    for t in &mut tracer.triangles[n - 12..] {
        t.v.swap(1, 2);
    }
    let camera = Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 30.0, 8, 8).unwrap();
    let materials = vec![
        Material {
            bsdf: Bsdf::Diffuse { albedo: Vec3::ZERO },
            emission: Vec3::splat(2.0),
        },
        Material {
            bsdf: Bsdf::Dielectric {
                ior: 1.0,
                transmittance: Vec3::ONE,
            },
            emission: Vec3::ZERO,
        },
    ];
    let sigma_a = Vec3::new(0.2, 0.5, 1.0);
    let media = Media {
        media: vec![Medium {
            sigma_a,
            sigma_s: Vec3::ZERO,
            g: 0.0,
        }],
        ambient: None,
        interior: vec![Interior::NotABoundary, Interior::Medium(0)],
    };
    let scene = || scene_in_vacuum(camera, materials.clone(), emitters.clone(), &tracer);
    let params = RenderParams {
        samples_per_pixel: 16,
        light_paths: 1000,
        ..RenderParams::default()
    };
    let mut pt = PathTracer::new(scene().with_media(media.clone()).unwrap(), params).unwrap();
    pt.run_pass().unwrap();
    let mut pm = Renderer::new(scene().with_media(media).unwrap(), params).unwrap();
    pm.run_phase().unwrap();
    for (name, image) in [("path tracer", pt.image()), ("photon mapping", pm.image())] {
        for y in 0..8 {
            for x in 0..8 {
                // The slab's thickness along the pixel's rays lies between its corners'.
                let d = |sx: f32, sy: f32| 1.0 / camera.direction(sx, sy).z;
                let (near, far) = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
                    .iter()
                    .map(|(dx, dy)| d(x as f32 + dx, y as f32 + dy))
                    .fold((f32::MAX, 0.0f32), |(lo, hi), v| (lo.min(v), hi.max(v)));
                let got = image[y * 8 + x];
                for ch in 0..3 {
                    let (hi, lo) = (
                        2.0 * (-sigma_a[ch] * near).exp(),
                        2.0 * (-sigma_a[ch] * far).exp(),
                    );
                    assert!(
                        got[ch] <= hi * 1.0001 && got[ch] >= lo * 0.9999,
                        "{name}, pixel ({x}, {y}) channel {ch}: {} not in [{lo}, {hi}]",
                        got[ch]
                    );
                }
            }
        }
    }
}

#[test]
fn phases_by_index_in_any_order_sum_to_the_sequential_image() {
    // The building block of distributed rendering: phase k is the same frame wherever it runs.
    let mut tracer = TriangleTracer::default();
    let (materials, emitters) = small_room(&mut tracer);
    let scene = || scene_in_vacuum(room_camera(), materials.clone(), emitters.clone(), &tracer);
    let params = RenderParams {
        light_paths: 2_000,
        ..RenderParams::default()
    };
    let mut sequential = Renderer::new(scene(), params).unwrap();
    for _ in 0..4 {
        sequential.run_phase().unwrap();
    }
    let (mut a, mut b) = (
        Renderer::new(scene(), params).unwrap(),
        Renderer::new(scene(), params).unwrap(),
    );
    for k in [3u64, 1] {
        a.run_phase_index(k).unwrap();
    }
    for k in [4u64, 2] {
        b.run_phase_index(k).unwrap();
    }
    let want = sequential.image();
    let (ia, ib) = (a.image(), b.image());
    for (k, w) in want.iter().enumerate() {
        let got = (ia[k] * 2.0 + ib[k] * 2.0) / 4.0;
        assert!(
            (got - *w).abs().max_element() <= 1e-5 * w.max_element().max(1e-3),
            "pixel {k}: {got:?} vs {w:?}"
        );
    }
    // And the path tracer's passes likewise.
    let mut pt_seq = PathTracer::new(scene(), params).unwrap();
    pt_seq.run_pass().unwrap();
    pt_seq.run_pass().unwrap();
    let mut pt = PathTracer::new(scene(), params).unwrap();
    pt.run_pass_index(2).unwrap();
    pt.run_pass_index(1).unwrap();
    let (s, p) = (pt_seq.image(), pt.image());
    for (x, y) in s.iter().zip(&p) {
        assert!((*x - *y).abs().max_element() <= 1e-5 * x.max_element().max(1e-3));
    }
}

#[test]
fn dense_fog_with_stores_grouped_by_material_renders() {
    // Every camera path scatters before it reaches a surface: a phase without surface photons,
    // whose grouped map holds no store at all.
    use bpm::render::medium::{Media, Medium};
    let mut tracer = TriangleTracer::default();
    let (materials, emitters) = small_room(&mut tracer);
    let scene = scene_in_vacuum(room_camera(), materials, emitters, &tracer);
    let dense = Media::filling(Medium {
        sigma_a: Vec3::splat(1.0),
        sigma_s: Vec3::splat(1e4),
        g: 0.0,
    });
    let mut r = Renderer::new(
        scene.with_media(dense).unwrap(),
        RenderParams {
            light_paths: 2_000,
            group_by_material: true,
            ..RenderParams::default()
        },
    )
    .unwrap();
    r.run_phase().unwrap();
    let s = r.stats();
    assert_eq!(s.camera_photons, 0);
    assert!(s.volume_photons > 0);
    assert!(r.image().iter().all(|c| c.is_finite()));
}
