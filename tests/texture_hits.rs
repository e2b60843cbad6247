//! Texture colours reported with the hits (`BpmHit.albedo`, `has_albedo`): they multiply the
//! material's colour, an untextured host is unaffected, and a bad colour fails the batch.

use bpm::ffi::*;
use bpm::render::tracer::{Hit, Ray, Tracer, TriangleTracer};
use glam::Vec3;
use std::ffi::{c_int, c_void};
use std::ptr::null_mut;

mod common;
use common::ffi::{camera, default_params, diffuse, emitters_of, occluded_flags};
use common::scenes::closed_box;

/// The furnace box traced exhaustively; every hit reports `albedo` when it is set.
struct Host {
    tracer: TriangleTracer,
    albedo: Option<[f32; 3]>,
}

unsafe extern "C" fn intersect(
    ctx: *mut c_void,
    rays: *const BpmRay,
    hits: *mut BpmHit,
    n: usize,
) -> c_int {
    let host = unsafe { &*(ctx as *const Host) };
    let rays = unsafe { std::slice::from_raw_parts(rays as *const Ray, n) };
    let hits = unsafe { std::slice::from_raw_parts_mut(hits as *mut Hit, n) };
    host.tracer.intersect(rays, hits).unwrap();
    if let Some(a) = host.albedo {
        for h in hits.iter_mut() {
            h.albedo = a;
            h.has_albedo = 1;
        }
    }
    0
}

unsafe extern "C" fn occluded(
    ctx: *mut c_void,
    rays: *const BpmRay,
    flags: *mut u8,
    n: usize,
) -> c_int {
    let host = unsafe { &*(ctx as *const Host) };
    unsafe { occluded_flags(&host.tracer, rays, flags, n) };
    0
}

/// Renders the furnace box (diffuse `color`, emitting 1) with `integrator` for 2 phases; the
/// image, or the status of the run.
fn render(color: f32, albedo: Option<[f32; 3]>, integrator: u32) -> Result<Vec<f32>, BpmStatus> {
    let mut tracer = TriangleTracer::default();
    closed_box(&mut tracer, Vec3::splat(-1.0), Vec3::splat(1.0), 0);
    let emitters = emitters_of(&tracer, 1.0);
    let host = Host { tracer, albedo };
    let mats = [diffuse(color, 1.0)];
    let scene = common::ffi::scene(camera(8, 8), &mats, &emitters);
    let mut p = default_params();
    p.integrator = integrator;
    p.light_paths = 5_000;
    p.max_depth = 20;
    p.threads = 1;
    let table = BpmTracer {
        ctx: &host as *const Host as *mut c_void,
        intersect: Some(intersect),
        occluded: Some(occluded),
    };
    let mut r = null_mut();
    assert_eq!(
        unsafe { bpm_renderer_create(&scene, &p, &table, &mut r) },
        BpmStatus::BPM_OK
    );
    let st = unsafe { bpm_renderer_run_phases(r, 2, None, null_mut()) };
    let mut rgb = vec![0.0f32; 8 * 8 * 3];
    if st == BpmStatus::BPM_OK {
        assert_eq!(
            unsafe { bpm_renderer_image(r, rgb.as_mut_ptr(), rgb.len()) },
            BpmStatus::BPM_OK
        );
    }
    unsafe { bpm_renderer_release(r) };
    if st == BpmStatus::BPM_OK {
        Ok(rgb)
    } else {
        Err(st)
    }
}

#[test]
fn a_hit_albedo_multiplies_the_material_colour() {
    for integrator in [BPM_INTEGRATOR_PHOTON, BPM_INTEGRATOR_PATH] {
        let plain = render(0.5, None, integrator).unwrap();
        let textured = render(1.0, Some([0.5; 3]), integrator).unwrap();
        assert_eq!(
            plain, textured,
            "integrator {integrator}: white x 0.5 is 0.5"
        );
        let mean = plain.iter().sum::<f32>() / plain.len() as f32;
        assert!(
            (mean - 2.0).abs() < 0.2,
            "integrator {integrator}: furnace mean {mean}"
        );
        // A darker texture darkens the furnace: radiance 1 / (1 - a).
        let dark = render(1.0, Some([0.25; 3]), integrator).unwrap();
        let dark_mean = dark.iter().sum::<f32>() / dark.len() as f32;
        assert!(
            (dark_mean - 4.0 / 3.0).abs() < 0.15,
            "integrator {integrator}: albedo 0.25 gives {dark_mean}"
        );
    }
}

#[test]
fn a_texture_colour_outside_zero_one_is_refused() {
    for bad in [[1.5, 0.5, 0.5], [f32::NAN, 0.5, 0.5], [-0.1, 0.0, 0.0]] {
        assert_eq!(
            render(1.0, Some(bad), BPM_INTEGRATOR_PATH),
            Err(BpmStatus::BPM_ERROR_INVALID_ARGUMENT),
            "albedo {bad:?}"
        );
    }
}
