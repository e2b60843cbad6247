//! Hostile inputs through the C ABI (issue 13): every one is handled correctly or refused
//! before any work, with its own status and a message, never an abort or a silently wrong
//! image. One test per finding, named after it.

use bpm::ffi::*;
use bpm::render::memory::phase_bytes;
use bpm::render::tracer::{Hit, Ray, Tracer, TriangleTracer};
use bpm::render::RenderParams;
use bpm::store::{build_store, StoreKind, StoreParams};
use bpm::{Segment, SegmentHit};
use glam::Vec3;
use std::ffi::{c_int, c_void};
use std::ptr::null_mut;
use std::sync::atomic::{AtomicU64, Ordering};

mod common;
use common::ffi::{camera, default_params, diffuse, emitters_of, occluded_flags};
use common::scenes::closed_box;

/// How the test tracer spoils its hits.
#[derive(Clone, Copy, PartialEq)]
enum Spoil {
    None,
    /// Both normals scaled by this factor.
    ScaleNormals(f32),
    ZeroNormal,
    /// `t` before the ray's `tmin`.
    TBeforeTmin,
    /// The position moved to x = 2e18.
    FarPosition,
}

struct Host {
    tracer: TriangleTracer,
    spoil: Spoil,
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
    for (h, r) in hits.iter_mut().zip(rays).filter(|(h, _)| h.is_hit()) {
        match host.spoil {
            Spoil::None => {}
            Spoil::ScaleNormals(k) => {
                for v in h
                    .geometric_normal
                    .iter_mut()
                    .chain(h.shading_normal.iter_mut())
                {
                    *v *= k;
                }
            }
            Spoil::ZeroNormal => h.shading_normal = [0.0; 3],
            Spoil::TBeforeTmin => h.t = r.tmin - 1.0,
            Spoil::FarPosition => h.position[0] = 2e18,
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

/// A closed box of albedo 0.5 emitting `radiance` everywhere.
fn furnace(spoil: Spoil, radiance: f32) -> (Host, Vec<BpmEmitter>) {
    let mut tracer = TriangleTracer::default();
    closed_box(&mut tracer, Vec3::splat(-1.0), Vec3::splat(1.0), 0);
    let emitters = emitters_of(&tracer, radiance);
    (Host { tracer, spoil }, emitters)
}

fn material(emission: f32) -> BpmMaterial {
    diffuse(0.5, emission)
}

fn scene(mats: &[BpmMaterial], emitters: &[BpmEmitter], width: u32, height: u32) -> BpmScene {
    common::ffi::scene(camera(width, height), mats, emitters)
}

fn params(integrator: u32) -> BpmRenderParams {
    let mut p = default_params();
    p.integrator = integrator;
    p.light_paths = 4000;
    p.max_depth = 8;
    p
}

fn message() -> String {
    unsafe { std::ffi::CStr::from_ptr(bpm_last_error_message()) }
        .to_string_lossy()
        .into_owned()
}

fn create(
    scene: &BpmScene,
    params: &BpmRenderParams,
    host: &Host,
) -> Result<*mut BpmRenderer, BpmStatus> {
    common::ffi::create_renderer(scene, params, host, Some(intersect), Some(occluded))
}

/// Creation fails with `want`, and the message contains `needle`.
fn refused(scene: &BpmScene, params: &BpmRenderParams, host: &Host, want: BpmStatus, needle: &str) {
    match create(scene, params, host) {
        Ok(r) => {
            unsafe { bpm_renderer_release(r) };
            panic!("accepted; want {want:?} ({needle})");
        }
        Err(st) => {
            assert_eq!(st, want, "{}", message());
            assert!(
                message().contains(needle),
                "message {:?} lacks {needle:?}",
                message()
            );
        }
    }
}

fn run(r: *mut BpmRenderer, phases: u32) -> BpmStatus {
    unsafe { bpm_renderer_run_phases(r, phases, None, null_mut()) }
}

fn image(r: *mut BpmRenderer, pixels: usize) -> Vec<f32> {
    let mut rgb = vec![f32::NAN; pixels * 3];
    assert_eq!(
        unsafe { bpm_renderer_image(r, rgb.as_mut_ptr(), rgb.len()) },
        BpmStatus::BPM_OK
    );
    rgb
}

fn store_params(kind: u32) -> BpmStoreParams {
    let mut p = unsafe { std::mem::zeroed::<BpmStoreParams>() };
    assert_eq!(
        unsafe { bpm_store_params_default(kind, &mut p) },
        BpmStatus::BPM_OK
    );
    p
}

/// Item 1: store parameters outside their documented ranges are refused, at build and at
/// renderer create, before any allocation.
#[test]
fn item01_store_params_out_of_range_are_refused() {
    let centers = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0]];
    let radii = [0.5f32, 0.5];
    type Mutation = (&'static str, fn(&mut BpmStoreParams));
    let bad: [Mutation; 12] = [
        ("grid_cell_scale", |p| p.grid_cell_scale = 0.001),
        ("grid_cell_scale", |p| p.grid_cell_scale = 0.005),
        ("grid_cell_scale", |p| p.grid_cell_scale = 2e6),
        ("grid_cell_scale", |p| p.grid_cell_scale = f32::NAN),
        ("overflow_cells", |p| p.overflow_cells = 4_000_000_000),
        ("table_entry_budget", |p| p.table_entry_budget = 1e30),
        ("table_entry_budget", |p| p.table_entry_budget = 0.5),
        ("threads", |p| p.threads = 8000),
        ("leaf_size", |p| p.leaf_size = 0),
        ("leaf_size", |p| p.leaf_size = 70_000),
        ("max_table_levels", |p| p.max_table_levels = 5),
        ("max_table_depth", |p| p.max_table_depth = 31),
    ];
    let (host, emitters) = furnace(Spoil::None, 1.0);
    let mats = [material(1.0)];
    let s = scene(&mats, &emitters, 4, 4);
    for kind in [
        BPM_STORE_HASH_TREE,
        BPM_STORE_KD_TREE,
        BPM_STORE_HASHED_GRID,
        BPM_STORE_BRUTE_FORCE,
    ] {
        for (name, spoil) in bad {
            let mut p = store_params(kind);
            spoil(&mut p);
            let mut store = null_mut();
            let st = unsafe {
                bpm_store_build(
                    centers.as_ptr().cast(),
                    12,
                    radii.as_ptr(),
                    4,
                    2,
                    &p,
                    &mut store,
                )
            };
            assert_eq!(
                st,
                BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                "{name}: {}",
                message()
            );
            assert!(store.is_null() && message().contains(name), "{}", message());
            let mut rp = params(BPM_INTEGRATOR_PHOTON);
            rp.store = p;
            refused(&s, &rp, &host, BpmStatus::BPM_ERROR_INVALID_ARGUMENT, name);
        }
        // The documented bounds themselves are accepted.
        let mut p = store_params(kind);
        p.grid_cell_scale = 0.5;
        p.overflow_cells = 65_536;
        p.table_entry_budget = 1024.0;
        p.threads = 2;
        let mut store = null_mut();
        let st = unsafe {
            bpm_store_build(
                centers.as_ptr().cast(),
                12,
                radii.as_ptr(),
                4,
                2,
                &p,
                &mut store,
            )
        };
        assert_eq!(st, BpmStatus::BPM_OK, "{}", message());
        unsafe { bpm_store_release(store) };
    }
}

/// Item 1 through the Rust API: a renderer refuses store parameters out of range too.
#[test]
fn item01_render_params_check_the_store_ranges() {
    let mut p = RenderParams::default();
    assert!(p.check().is_ok());
    p.store.grid_cell_scale = 0.001;
    assert!(p
        .check()
        .unwrap_err()
        .message
        .contains("grid_cell_scale 0.001"));
    p.store.grid_cell_scale = 1.0;
    p.store.threads = 8000;
    assert!(p.check().is_err());
    p.store.threads = 0;
    p.store.table_entry_budget = 1e30;
    assert!(p.check().is_err());
}

/// Items 2 and 4: a phase's memory is estimated at create and refused past the limit with
/// `BPM_ERROR_OUT_OF_MEMORY` (not an abort); the light pass's share does not grow with the
/// light paths.
#[test]
fn item02_04_phase_memory_is_bounded_at_create() {
    let (host, emitters) = furnace(Spoil::None, 1.0);
    let mats = [material(1.0)];
    let p = params(BPM_INTEGRATOR_PHOTON);
    // 16000 x 16000: 2.6e8 pixels, about a hundred GiB.
    let huge = scene(&mats, &emitters, 16000, 16000);
    refused(
        &huge,
        &p,
        &host,
        BpmStatus::BPM_ERROR_OUT_OF_MEMORY,
        "memory limit",
    );
    let mut path = params(BPM_INTEGRATOR_PATH);
    path.memory_limit = 1 << 30;
    refused(
        &huge,
        &path,
        &host,
        BpmStatus::BPM_ERROR_OUT_OF_MEMORY,
        "memory limit",
    );
    // A radius of 1000 pixel footprints: every light hit would find every photon.
    let s512 = scene(&mats, &emitters, 512, 512);
    let mut wide = p;
    wide.radius_scale = 1000.0;
    refused(
        &s512,
        &wide,
        &host,
        BpmStatus::BPM_ERROR_OUT_OF_MEMORY,
        "radius_scale 1000",
    );
    // 65536 samples per pixel pass each limit alone but not their product.
    let mut spp = p;
    spp.samples_per_pixel = 65536;
    let s60 = scene(&mats, &emitters, 60, 60);
    refused(
        &s60,
        &spp,
        &host,
        BpmStatus::BPM_ERROR_OUT_OF_MEMORY,
        "65536 samples",
    );
    // The caller's limit is used: a tiny one refuses a tiny image, 0 means none.
    let s4 = scene(&mats, &emitters, 4, 4);
    let mut tight = p;
    tight.memory_limit = 1000;
    refused(
        &s4,
        &tight,
        &host,
        BpmStatus::BPM_ERROR_OUT_OF_MEMORY,
        "memory limit",
    );
    tight.memory_limit = 0;
    let r = create(&s4, &tight, &host).unwrap();
    unsafe { bpm_renderer_release(r) };
    // Many light paths are accepted: the light pass streams its gathers.
    let mut many = p;
    many.light_paths = 268_435_456;
    let r = create(&s512, &many, &host).unwrap();
    unsafe { bpm_renderer_release(r) };
    let rp = RenderParams::default();
    let bytes = |light_paths| {
        phase_bytes(
            512 * 512,
            &RenderParams { light_paths, ..rp },
            true,
            false,
            2,
        )
    };
    assert_eq!(
        bytes(1 << 20),
        bytes(1 << 28),
        "light-pass memory grows with the light paths"
    );
    assert!(bytes(1 << 28) < 1 << 30);
}

/// Item 4: the streamed light pass gives the image of one pass over all chunks, and the same
/// image for any thread count (more light paths than one group of chunks).
#[test]
fn item04_streamed_light_pass_is_independent_of_threads() {
    let (host, emitters) = furnace(Spoil::None, 1.0);
    let mats = [material(1.0)];
    let s = scene(&mats, &emitters, 8, 8);
    let mut images = Vec::new();
    for threads in [1, 3] {
        let mut p = params(BPM_INTEGRATOR_PHOTON);
        p.threads = threads;
        p.light_paths = 20 * 1024 + 17;
        p.max_depth = 4;
        let r = create(&s, &p, &host).unwrap();
        assert_eq!(run(r, 1), BpmStatus::BPM_OK, "{}", message());
        images.push(image(r, 64));
        let mut stats = BpmRenderStats::default();
        assert_eq!(
            unsafe { bpm_renderer_stats(r, &mut stats) },
            BpmStatus::BPM_OK
        );
        assert_eq!(stats.light_paths, p.light_paths as u64);
        unsafe { bpm_renderer_release(r) };
    }
    for (a, b) in images[0].iter().zip(&images[1]) {
        assert!((a - b).abs() <= 1e-5 * a.abs().max(1.0), "{a} vs {b}");
    }
}

/// Item 5: pixel counts past u32 are refused (never a partly written image), and every pixel
/// of an odd-sized image is rendered.
#[test]
fn item05_pixel_counts_past_u32_are_refused_and_every_pixel_renders() {
    let (host, emitters) = furnace(Spoil::None, 1.0);
    let mats = [material(1.0)];
    let mut p = params(BPM_INTEGRATOR_PHOTON);
    p.memory_limit = 0;
    let s = scene(&mats, &emitters, 65536, 65537);
    refused(&s, &p, &host, BpmStatus::BPM_ERROR_COUNT_OVERFLOW, "pixels");
    let mut path = params(BPM_INTEGRATOR_PATH);
    path.memory_limit = 0;
    refused(
        &s,
        &path,
        &host,
        BpmStatus::BPM_ERROR_COUNT_OVERFLOW,
        "pixels",
    );
    for integrator in [BPM_INTEGRATOR_PHOTON, BPM_INTEGRATOR_PATH] {
        let s = scene(&mats, &emitters, 7, 3);
        let r = create(&s, &params(integrator), &host).unwrap();
        assert_eq!(run(r, 1), BpmStatus::BPM_OK);
        let rgb = image(r, 21);
        assert!(rgb.iter().all(|v| v.is_finite() && *v > 0.5), "{rgb:?}");
        unsafe { bpm_renderer_release(r) };
    }
}

/// Item 6: emission, lights and media whose light would overflow f32 (an all-NaN image) are
/// refused at create; the largest accepted values render a finite image.
#[test]
fn item06_overflowing_lights_and_media_are_refused() {
    let mats = [material(1.0)];
    let p = params(BPM_INTEGRATOR_PHOTON);
    for radiance in [1e38f32, 1e34, 3e38] {
        let (host, emitters) = furnace(Spoil::None, radiance);
        let s = scene(&mats, &emitters, 4, 4);
        refused(
            &s,
            &p,
            &host,
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
            "exceeds",
        );
    }
    let (host, emitters) = furnace(Spoil::None, 1.0);
    let hot = [material(1e38)];
    refused(
        &scene(&hot, &emitters, 4, 4),
        &p,
        &host,
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        "emission",
    );
    // A point light at FLT_MAX.
    let far = [BpmEmitter {
        kind: BPM_EMITTER_POINT,
        vertices: [[f32::MAX, 0.0, 0.0]; 3],
        radiance: [1.0; 3],
        material: 0,
    }];
    refused(
        &scene(&mats, &far, 4, 4),
        &p,
        &host,
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        "beyond",
    );
    // A medium with sigma 3e38.
    let media = [BpmMedium {
        sigma_a: [0.0; 3],
        sigma_s: [3e38; 3],
        g: 0.0,
    }];
    let mut fog = scene(&mats, &emitters, 4, 4);
    fog.media = media.as_ptr();
    fog.medium_count = 1;
    fog.ambient_medium = 1;
    refused(
        &fog,
        &p,
        &host,
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        "sigma_s",
    );
    // Bright but representable: finite.
    let (host, emitters) = furnace(Spoil::None, 1e15);
    let bright = [material(1e15)];
    let s = scene(&bright, &emitters, 4, 4);
    let r = create(&s, &p, &host).unwrap();
    assert_eq!(run(r, 1), BpmStatus::BPM_OK);
    assert!(image(r, 16).iter().all(|v| v.is_finite() && *v > 0.0));
    unsafe { bpm_renderer_release(r) };
}

/// Brute-force oracle of a segment query.
fn brute_segment(centers: &[[f32; 3]], radii: &[f32], seg: &Segment) -> Vec<SegmentHit> {
    let store = build_store(centers, radii, &StoreParams::new(StoreKind::BruteForce)).unwrap();
    let mut out = Vec::new();
    store.query_segment(seg, &mut out);
    out
}

/// Item 7: a segment from (1e38, 0, 0) along -x over t in [0, 2e38] meets the unit sphere at
/// the origin in every store.
#[test]
fn item07_a_segment_from_near_flt_max_meets_the_sphere() {
    let centers = [[0.0f32; 3]];
    let radii = [1.0f32];
    let seg = Segment::new(Vec3::new(1e38, 0.0, 0.0), Vec3::NEG_X, 0.0, 2e38);
    let want = brute_segment(&centers, &radii, &seg);
    assert_eq!(want.len(), 1);
    for kind in [
        StoreKind::HashTree,
        StoreKind::KdTree,
        StoreKind::HashedGrid,
    ] {
        let store = build_store(&centers, &radii, &StoreParams::new(kind)).unwrap();
        let mut got = Vec::new();
        store.query_segment(&seg, &mut got);
        assert_eq!(got, want, "{kind:?}");
    }
}

/// A random float of any magnitude up to FLT_MAX, either sign (log-uniform exponent).
fn wild(rng: &mut common::datasets::Rng) -> f32 {
    let e = rng.range(-30.0, 38.5);
    let sign = if rng.f32() < 0.5 { -1.0 } else { 1.0 };
    (sign * 10f32.powf(e) * rng.range(1.0, 3.4)).clamp(-f32::MAX, f32::MAX)
}

/// Item 7, the random form: 3000 segments with components up to FLT_MAX against photons
/// around the origin, each store against brute force (such as origin z = -5.4e32 with
/// direction z = FLT_MAX, which reaches the photons at t = 1.6e-6). `BPM_SWEEP_SEED` picks
/// another seed; the first difference per store is printed.
#[test]
fn item07_segments_with_extreme_components_match_brute_force() {
    let seed = std::env::var("BPM_SWEEP_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(13);
    let mut rng = common::datasets::Rng(seed);
    let n = 200;
    let centers: Vec<[f32; 3]> = (0..n)
        .map(|_| {
            [
                rng.range(-10.0, 10.0),
                rng.range(-10.0, 10.0),
                rng.range(-10.0, 10.0),
            ]
        })
        .collect();
    let radii: Vec<f32> = (0..n).map(|_| rng.range(0.1, 2.0)).collect();
    let brute = build_store(&centers, &radii, &StoreParams::new(StoreKind::BruteForce)).unwrap();
    let stores: Vec<_> = [
        StoreKind::HashTree,
        StoreKind::KdTree,
        StoreKind::HashedGrid,
    ]
    .into_iter()
    .map(|k| build_store(&centers, &radii, &StoreParams::new(k)).unwrap())
    .collect();
    let mut differ = vec![0usize; stores.len()];
    for _ in 0..3000 {
        let o = Vec3::new(wild(&mut rng), wild(&mut rng), wild(&mut rng));
        let d = Vec3::new(wild(&mut rng), wild(&mut rng), wild(&mut rng));
        let (a, b) = (wild(&mut rng).abs(), wild(&mut rng).abs());
        let seg = Segment::new(o, d, a.min(b), a.max(b));
        if !seg.is_valid() {
            continue;
        }
        let mut want = Vec::new();
        brute.query_segment(&seg, &mut want);
        want.sort_by_key(|h| h.id);
        for (k, s) in stores.iter().enumerate() {
            let mut got = Vec::new();
            s.query_segment(&seg, &mut got);
            got.sort_by_key(|h| h.id);
            if got != want {
                if differ[k] == 0 {
                    eprintln!("store {k}: {seg:?}: got {got:?}, brute force {want:?}");
                }
                differ[k] += 1;
            }
        }
    }
    assert_eq!(
        differ,
        vec![0; stores.len()],
        "segments differing per store (hash tree, kd-tree, grid)"
    );
}

/// Item 10: hits with non-unit normals are renormalised (the image is that of unit normals);
/// zero normals and `t` before `tmin` are refused with their own message (`t` past `tmax` is
/// covered by the unit test of `check_hit` in src/ffi/tracer.rs: the renderer's intersect
/// rays here have no finite `tmax`).
#[test]
fn item10_bad_hits_from_the_tracer_are_renormalised_or_refused() {
    let mats = [material(1.0)];
    let mut reference = Vec::new();
    for (k, spoil) in [
        Spoil::None,
        Spoil::ScaleNormals(3.0),
        Spoil::ScaleNormals(1e-3),
    ]
    .into_iter()
    .enumerate()
    {
        let (host, emitters) = furnace(spoil, 1.0);
        let s = scene(&mats, &emitters, 6, 6);
        for integrator in [BPM_INTEGRATOR_PHOTON, BPM_INTEGRATOR_PATH] {
            let r = create(&s, &params(integrator), &host).unwrap();
            assert_eq!(run(r, 1), BpmStatus::BPM_OK, "{}", message());
            let img = image(r, 36);
            unsafe { bpm_renderer_release(r) };
            if k == 0 {
                reference.push(img);
            } else {
                let want = &reference[integrator as usize];
                for (a, b) in img.iter().zip(want) {
                    assert!((a - b).abs() <= 1e-4 * b.abs().max(1.0), "{a} vs {b}");
                }
            }
        }
    }
    for (spoil, needle) in [
        (Spoil::ZeroNormal, "zero-length normal"),
        (Spoil::TBeforeTmin, "[tmin, tmax]"),
    ] {
        let (host, emitters) = furnace(spoil, 1.0);
        let s = scene(&mats, &emitters, 4, 4);
        for integrator in [BPM_INTEGRATOR_PHOTON, BPM_INTEGRATOR_PATH] {
            let r = create(&s, &params(integrator), &host).unwrap();
            assert_eq!(
                run(r, 1),
                BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                "{needle}: {}",
                message()
            );
            assert!(message().contains(needle), "{}", message());
            unsafe { bpm_renderer_release(r) };
        }
    }
}

/// Item 11: what the library refuses is never `BPM_ERROR_INTERNAL`: a huge radius scale and
/// more photons than the hash tree holds are refused at create, hits beyond the photon range
/// in the phase with `BPM_ERROR_NON_FINITE`.
#[test]
fn item11_refusals_have_their_own_status() {
    let (host, emitters) = furnace(Spoil::None, 1.0);
    let mats = [material(1.0)];
    let s = scene(&mats, &emitters, 4, 4);
    let mut p = params(BPM_INTEGRATOR_PHOTON);
    p.radius_scale = 1e20;
    refused(
        &s,
        &p,
        &host,
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        "radius_scale",
    );
    let mut p = params(BPM_INTEGRATOR_PHOTON);
    p.memory_limit = 0;
    let big = scene(&mats, &emitters, 16384, 16385);
    refused(
        &big,
        &p,
        &host,
        BpmStatus::BPM_ERROR_COUNT_OVERFLOW,
        "camera photons",
    );
    let (far, emitters) = furnace(Spoil::FarPosition, 1.0);
    let s = scene(&mats, &emitters, 4, 4);
    for integrator in [BPM_INTEGRATOR_PHOTON, BPM_INTEGRATOR_PATH] {
        let r = create(&s, &params(integrator), &far).unwrap();
        assert_eq!(run(r, 1), BpmStatus::BPM_ERROR_NON_FINITE, "{}", message());
        assert!(message().contains("beyond"), "{}", message());
        unsafe { bpm_renderer_release(r) };
    }
}

static CALLS: AtomicU64 = AtomicU64::new(0);

unsafe extern "C" fn count_progress(user: *mut c_void, done: u64, total: u64) -> c_int {
    CALLS.fetch_add(1, Ordering::Relaxed);
    let seen = unsafe { &*(user as *const AtomicU64) };
    assert!(done <= total);
    seen.fetch_max(done, Ordering::Relaxed);
    0
}

unsafe extern "C" fn cancel_progress(_: *mut c_void, _: u64, _: u64) -> c_int {
    1
}

/// In-phase progress: called after every chunk inside a phase with items done of the phase's
/// total; nonzero cancels the phase in progress, whose frame is dropped.
#[test]
fn progress_is_reported_and_cancels_inside_a_phase() {
    let (host, emitters) = furnace(Spoil::None, 1.0);
    let mats = [material(1.0)];
    let s = scene(&mats, &emitters, 40, 40);
    for integrator in [BPM_INTEGRATOR_PHOTON, BPM_INTEGRATOR_PATH] {
        let mut p = params(integrator);
        p.samples_per_pixel = 2;
        p.light_paths = 5000;
        // Photon mapping traces two camera samples per photon sample (the header's total).
        let total = if integrator == BPM_INTEGRATOR_PHOTON {
            6400 + 5000
        } else {
            3200
        };
        let r = create(&s, &p, &host).unwrap();
        let seen = AtomicU64::new(0);
        CALLS.store(0, Ordering::Relaxed);
        let user = &seen as *const AtomicU64 as *mut c_void;
        assert_eq!(
            unsafe { bpm_renderer_set_phase_progress(r, Some(count_progress), user) },
            BpmStatus::BPM_OK
        );
        assert_eq!(run(r, 1), BpmStatus::BPM_OK);
        assert_eq!(seen.load(Ordering::Relaxed), total);
        // Chunks of 1024 items: 7 of camera samples and 5 of light paths, or 4.
        let chunks = if integrator == BPM_INTEGRATOR_PHOTON {
            7 + 5
        } else {
            4
        };
        assert_eq!(CALLS.load(Ordering::Relaxed), chunks);
        let before = image(r, 1600);
        assert_eq!(
            unsafe { bpm_renderer_set_phase_progress(r, Some(cancel_progress), null_mut()) },
            BpmStatus::BPM_OK
        );
        assert_eq!(run(r, 2), BpmStatus::BPM_ERROR_CANCELLED);
        assert!(message().contains("cancelled"), "{}", message());
        let mut stats = BpmRenderStats::default();
        assert_eq!(
            unsafe { bpm_renderer_stats(r, &mut stats) },
            BpmStatus::BPM_OK
        );
        assert_eq!(stats.phases, 1);
        assert_eq!(image(r, 1600), before);
        assert_eq!(
            unsafe { bpm_renderer_set_phase_progress(r, None, null_mut()) },
            BpmStatus::BPM_OK
        );
        assert_eq!(run(r, 1), BpmStatus::BPM_OK);
        unsafe { bpm_renderer_release(r) };
    }
    assert_eq!(
        unsafe { bpm_renderer_set_phase_progress(null_mut(), None, null_mut()) },
        BpmStatus::BPM_ERROR_NULL_POINTER
    );
}
