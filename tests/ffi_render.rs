//! The renderer's C ABI, driven from Rust as a C host would drive it: a tracer callback table
//! over the exhaustive triangle tracer, scene structs, phases, image, stats, and every refused
//! input.

use bpm::ffi::*;
use bpm::render::tracer::{Hit, Ray, Tracer, TriangleTracer};
use glam::Vec3;
use std::ffi::{c_int, c_void};
use std::ptr::{null, null_mut};

mod common;
use common::ffi::{default_params, diffuse, emitters_of, occluded_flags};
use common::scenes::closed_box;

/// What the tracer callbacks do, through `ctx`.
struct Host {
    tracer: TriangleTracer,
    /// Fail every call with this status (0 = work).
    fail_with: c_int,
    /// Report this material on every hit (None = the real one).
    material_override: Option<u32>,
}

unsafe extern "C" fn intersect(
    ctx: *mut c_void,
    rays: *const BpmRay,
    hits: *mut BpmHit,
    n: usize,
) -> c_int {
    let host = unsafe { &*(ctx as *const Host) };
    if host.fail_with != 0 {
        return host.fail_with;
    }
    let rays = unsafe { std::slice::from_raw_parts(rays as *const Ray, n) };
    let hits = unsafe { std::slice::from_raw_parts_mut(hits as *mut Hit, n) };
    host.tracer.intersect(rays, hits).unwrap();
    if let Some(m) = host.material_override {
        for h in hits.iter_mut().filter(|h| h.is_hit()) {
            h.material = m;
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
    if host.fail_with != 0 {
        return host.fail_with;
    }
    unsafe { occluded_flags(&host.tracer, rays, flags, n) };
    0
}

/// A closed box of albedo 0.5 emitting 1 everywhere (radiance inside: 2).
fn furnace_host() -> (Host, Vec<BpmEmitter>) {
    let mut tracer = TriangleTracer::default();
    closed_box(&mut tracer, Vec3::splat(-1.0), Vec3::splat(1.0), 0);
    let emitters = emitters_of(&tracer, 1.0);
    (
        Host {
            tracer,
            fail_with: 0,
            material_override: None,
        },
        emitters,
    )
}

fn material() -> BpmMaterial {
    diffuse(0.5, 1.0)
}

fn camera() -> BpmCamera {
    common::ffi::camera(16, 16)
}

/// The furnace box's scene; `mats` and `emitters` must outlive it.
fn furnace_scene(mats: &[BpmMaterial], emitters: &[BpmEmitter]) -> BpmScene {
    common::ffi::scene(camera(), mats, emitters)
}

fn params(integrator: u32) -> BpmRenderParams {
    let mut p = default_params();
    p.integrator = integrator;
    p.light_paths = 40_000;
    p.max_depth = 40;
    p.radius_scale = 1.5;
    p.samples_per_pixel = if integrator == BPM_INTEGRATOR_PATH {
        32
    } else {
        1
    };
    p
}

fn create(
    scene: &BpmScene,
    params: &BpmRenderParams,
    host: &Host,
) -> Result<*mut BpmRenderer, BpmStatus> {
    common::ffi::create_renderer(scene, params, host, Some(intersect), Some(occluded))
}

fn image(r: *mut BpmRenderer) -> Vec<f32> {
    let mut rgb = vec![0.0f32; 16 * 16 * 3];
    assert_eq!(
        unsafe { bpm_renderer_image(r, rgb.as_mut_ptr(), rgb.len()) },
        BpmStatus::BPM_OK
    );
    rgb
}

#[test]
fn both_integrators_render_the_furnace() {
    let (host, emitters) = furnace_host();
    let mats = [material()];
    let scene = furnace_scene(&mats, &emitters);
    for integrator in [BPM_INTEGRATOR_PHOTON, BPM_INTEGRATOR_PATH] {
        let r = create(&scene, &params(integrator), &host).unwrap();
        assert_eq!(
            unsafe { bpm_renderer_run_phases(r, 3, None, null_mut()) },
            BpmStatus::BPM_OK
        );
        let rgb = image(r);
        let mean = rgb.iter().sum::<f32>() / rgb.len() as f32;
        assert!(
            (mean - 2.0).abs() < 0.06,
            "integrator {integrator}: mean {mean}"
        );
        let mut stats = BpmRenderStats::default();
        assert_eq!(
            unsafe { bpm_renderer_stats(r, &mut stats) },
            BpmStatus::BPM_OK
        );
        assert_eq!(stats.phases, 3);
        if integrator == BPM_INTEGRATOR_PHOTON {
            assert_eq!(stats.camera_photons, 3 * 256);
            assert!(
                stats.gathers > 0 && stats.geometry_seconds > 0.0 && stats.store.photons == 256
            );
        }
        unsafe { bpm_renderer_release(r) };
    }
    unsafe { bpm_renderer_release(null_mut()) };
}

#[test]
fn bad_scenes_and_parameters_are_refused_at_create() {
    let (host, emitters) = furnace_host();
    let mats = [material()];
    let good = BpmScene {
        camera: camera(),
        materials: mats.as_ptr(),
        material_count: 1,
        emitters: emitters.as_ptr(),
        emitter_count: emitters.len(),
        media: null(),
        medium_count: 0,
        ambient_medium: BPM_VACUUM,
    };
    let p = params(BPM_INTEGRATOR_PHOTON);
    let table = BpmTracer {
        ctx: &host as *const Host as *mut c_void,
        intersect: Some(intersect),
        occluded: Some(occluded),
    };
    let mut out = null_mut();
    unsafe {
        assert_eq!(
            bpm_renderer_create(null(), &p, &table, &mut out),
            BpmStatus::BPM_ERROR_NULL_POINTER
        );
        assert_eq!(
            bpm_renderer_create(&good, null(), &table, &mut out),
            BpmStatus::BPM_ERROR_NULL_POINTER
        );
        assert_eq!(
            bpm_renderer_create(&good, &p, null(), &mut out),
            BpmStatus::BPM_ERROR_NULL_POINTER
        );
        assert_eq!(
            bpm_renderer_create(&good, &p, &table, null_mut()),
            BpmStatus::BPM_ERROR_NULL_POINTER
        );
        let no_cb = BpmTracer {
            occluded: None,
            ..table
        };
        assert_eq!(
            bpm_renderer_create(&good, &p, &no_cb, &mut out),
            BpmStatus::BPM_ERROR_NULL_POINTER
        );
    }
    let expect = |scene: BpmScene, params: BpmRenderParams, want: BpmStatus, needle: &str| {
        let got = create(&scene, &params, &host).map(|r| unsafe { bpm_renderer_release(r) });
        assert_eq!(got, Err(want), "{needle}");
        assert!(
            last_error().contains(needle),
            "message {:?} lacks {needle:?}",
            last_error()
        );
    };
    let mut nan_cam = camera();
    nan_cam.position[1] = f32::NAN;
    expect(
        BpmScene {
            camera: nan_cam,
            ..good
        },
        p,
        BpmStatus::BPM_ERROR_NON_FINITE,
        "camera",
    );
    let mut empty = camera();
    empty.width = 0;
    expect(
        BpmScene {
            camera: empty,
            ..good
        },
        p,
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        "zero-size image",
    );
    let bad_kind = [BpmMaterial {
        kind: 99,
        ..material()
    }];
    expect(
        BpmScene {
            materials: bad_kind.as_ptr(),
            ..good
        },
        p,
        BpmStatus::BPM_ERROR_UNKNOWN_KIND,
        "material 0",
    );
    let nan_mat = [BpmMaterial {
        color: [f32::NAN, 0.5, 0.5],
        ..material()
    }];
    expect(
        BpmScene {
            materials: nan_mat.as_ptr(),
            ..good
        },
        p,
        BpmStatus::BPM_ERROR_NON_FINITE,
        "material 0",
    );
    let glass = [BpmMaterial {
        kind: BPM_MATERIAL_DIELECTRIC,
        ior: -1.0,
        ..material()
    }];
    expect(
        BpmScene {
            materials: glass.as_ptr(),
            ..good
        },
        p,
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        "ior",
    );
    expect(
        BpmScene {
            material_count: 0,
            ..good
        },
        p,
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        "material_count",
    );
    expect(
        BpmScene {
            materials: null(),
            ..good
        },
        p,
        BpmStatus::BPM_ERROR_NULL_POINTER,
        "materials",
    );
    expect(
        BpmScene {
            emitter_count: 0,
            media: null(),
            medium_count: 0,
            ambient_medium: BPM_VACUUM,
            ..good
        },
        p,
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        "no emitters",
    );
    let flat = [BpmEmitter {
        kind: BPM_EMITTER_TRIANGLE,
        vertices: [[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
        radiance: [1.0; 3],
        material: 0,
    }];
    expect(
        BpmScene {
            emitters: flat.as_ptr(),
            emitter_count: 1,
            media: null(),
            medium_count: 0,
            ambient_medium: BPM_VACUUM,
            ..good
        },
        p,
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        "zero area",
    );
    let nan_em = [BpmEmitter {
        kind: BPM_EMITTER_POINT,
        vertices: [[f32::NAN, 0.0, 0.0], [0.0; 3], [0.0; 3]],
        radiance: [1.0; 3],
        material: 0,
    }];
    expect(
        BpmScene {
            emitters: nan_em.as_ptr(),
            emitter_count: 1,
            media: null(),
            medium_count: 0,
            ambient_medium: BPM_VACUUM,
            ..good
        },
        p,
        BpmStatus::BPM_ERROR_NON_FINITE,
        "emitter 0",
    );
    let mut wrong_material = emitters.clone();
    wrong_material[3].material = 5;
    expect(
        BpmScene {
            emitters: wrong_material.as_ptr(),
            ..good
        },
        p,
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        "material 5",
    );
    expect(
        good,
        BpmRenderParams { integrator: 7, ..p },
        BpmStatus::BPM_ERROR_UNKNOWN_KIND,
        "integrator",
    );
    expect(
        good,
        BpmRenderParams { alpha: 1.5, ..p },
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        "alpha",
    );
    expect(
        good,
        BpmRenderParams {
            samples_per_pixel: 0,
            ..p
        },
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        "samples_per_pixel",
    );
    let mut bad_store = p;
    bad_store.store.kind = 42;
    expect(good, bad_store, BpmStatus::BPM_ERROR_UNKNOWN_KIND, "42");
}

#[test]
fn failing_callbacks_bad_hits_cancellation_and_short_buffers() {
    let (mut host, emitters) = furnace_host();
    let mats = [material()];
    let scene = furnace_scene(&mats, &emitters);
    let p = BpmRenderParams {
        light_paths: 1000,
        ..params(BPM_INTEGRATOR_PHOTON)
    };
    // A callback that fails stops the phase with its status in the message.
    host.fail_with = 5;
    let r = create(&scene, &p, &host).unwrap();
    assert_eq!(
        unsafe { bpm_renderer_run_phases(r, 2, None, null_mut()) },
        BpmStatus::BPM_ERROR_CALLBACK_FAILED
    );
    assert!(last_error().contains("status 5"), "{}", last_error());
    let mut stats = BpmRenderStats::default();
    assert_eq!(
        unsafe { bpm_renderer_stats(r, &mut stats) },
        BpmStatus::BPM_OK
    );
    assert_eq!(stats.phases, 0, "a failed phase is not counted");
    unsafe { bpm_renderer_release(r) };
    // A hit naming a material that does not exist.
    host.fail_with = 0;
    host.material_override = Some(3);
    let r = create(&scene, &p, &host).unwrap();
    assert_eq!(
        unsafe { bpm_renderer_run_phases(r, 1, None, null_mut()) },
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT
    );
    assert!(last_error().contains("material index"), "{}", last_error());
    unsafe { bpm_renderer_release(r) };
    // The progress callback cancels after the second phase.
    host.material_override = None;
    unsafe extern "C" fn stop_after_two(user: *mut c_void, done: u32, total: u32) -> c_int {
        assert_eq!(total, 5);
        unsafe { *(user as *mut u32) = done };
        (done >= 2) as c_int
    }
    let r = create(&scene, &p, &host).unwrap();
    let mut seen = 0u32;
    assert_eq!(
        unsafe {
            bpm_renderer_run_phases(
                r,
                5,
                Some(stop_after_two),
                &mut seen as *mut u32 as *mut c_void,
            )
        },
        BpmStatus::BPM_ERROR_CANCELLED
    );
    assert_eq!(seen, 2);
    assert_eq!(
        unsafe { bpm_renderer_stats(r, &mut stats) },
        BpmStatus::BPM_OK
    );
    assert_eq!(stats.phases, 2);
    // A short image buffer.
    let mut small = vec![0.0f32; 10];
    assert_eq!(
        unsafe { bpm_renderer_image(r, small.as_mut_ptr(), small.len()) },
        BpmStatus::BPM_ERROR_BUFFER_TOO_SMALL
    );
    assert!(last_error().contains("768"), "{}", last_error());
    assert_eq!(
        unsafe { bpm_renderer_image(r, null_mut(), 768) },
        BpmStatus::BPM_ERROR_NULL_POINTER
    );
    assert_eq!(
        unsafe { bpm_renderer_run_phases(null_mut(), 1, None, null_mut()) },
        BpmStatus::BPM_ERROR_NULL_POINTER
    );
    unsafe { bpm_renderer_release(r) };
}

#[test]
fn capture_is_written_to_a_file_and_refused_where_it_cannot_be() {
    use bpm::render::capture::PhaseCapture;
    let (host, emitters) = furnace_host();
    let mats = [material()];
    let scene = furnace_scene(&mats, &emitters);
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let file = dir.join("ffi_capture.bin");
    let c_file = std::ffi::CString::new(file.to_str().unwrap()).unwrap();
    let r = create(&scene, &params(BPM_INTEGRATOR_PHOTON), &host).unwrap();
    unsafe {
        assert_eq!(
            bpm_renderer_write_capture(r, c_file.as_ptr()),
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT
        );
        assert!(last_error().contains("capture"));
        assert_eq!(bpm_renderer_set_capture(r, 1), BpmStatus::BPM_OK);
        assert_eq!(
            bpm_renderer_run_phases(r, 1, None, null_mut()),
            BpmStatus::BPM_OK
        );
        assert_eq!(
            bpm_renderer_write_capture(r, null()),
            BpmStatus::BPM_ERROR_NULL_POINTER
        );
        let bad = std::ffi::CString::new("/nonexistent-dir/x.bin").unwrap();
        assert_eq!(
            bpm_renderer_write_capture(r, bad.as_ptr()),
            BpmStatus::BPM_ERROR_IO
        );
        assert!(last_error().contains("/nonexistent-dir/x.bin"));
        assert_eq!(
            bpm_renderer_write_capture(r, c_file.as_ptr()),
            BpmStatus::BPM_OK
        );
        assert_eq!(
            bpm_renderer_set_capture(null_mut(), 1),
            BpmStatus::BPM_ERROR_NULL_POINTER
        );
        bpm_renderer_release(r);
    }
    let c = PhaseCapture::read_from(&mut std::fs::File::open(&file).unwrap()).unwrap();
    assert_eq!(
        c.centers.len(),
        256,
        "one photon per pixel of the closed box"
    );
    assert!(!c.points.is_empty() && c.segments.len() >= c.points.len());

    let p = create(&scene, &params(BPM_INTEGRATOR_PATH), &host).unwrap();
    unsafe {
        assert_eq!(
            bpm_renderer_set_capture(p, 1),
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT
        );
        bpm_renderer_release(p);
    }
}
