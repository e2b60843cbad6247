//! C-ABI scene pieces shared by the tests that render through `bpm.h`: the furnace box's
//! emitters, a diffuse material, the camera at the origin looking along +z, a scene over
//! caller-owned arrays, the default parameters, and the occlusion answer of a triangle tracer.
#![allow(dead_code)]

use bpm::ffi::*;
use bpm::render::tracer::{Ray, Tracer, TriangleTracer};
use std::ffi::c_void;
use std::ptr::{null, null_mut};

/// One triangle emitter of `radiance` per triangle of `tracer`, on material 0.
pub fn emitters_of(tracer: &TriangleTracer, radiance: f32) -> Vec<BpmEmitter> {
    tracer
        .triangles
        .iter()
        .map(|t| BpmEmitter {
            kind: BPM_EMITTER_TRIANGLE,
            vertices: t.v.map(|v| v.to_array()),
            radiance: [radiance; 3],
            material: 0,
        })
        .collect()
}

/// A diffuse material of albedo `color`, emitting `emission`.
pub fn diffuse(color: f32, emission: f32) -> BpmMaterial {
    BpmMaterial {
        kind: BPM_MATERIAL_DIFFUSE,
        color: [color; 3],
        ior: 1.5,
        roughness: 0.5,
        emission: [emission; 3],
        medium_boundary: 0,
        interior_medium: BPM_VACUUM,
    }
}

/// A camera at the origin looking along +z, 60 degrees, `width` x `height`.
pub fn camera(width: u32, height: u32) -> BpmCamera {
    BpmCamera {
        position: [0.0; 3],
        look_at: [0.0, 0.0, 1.0],
        up: [0.0, 1.0, 0.0],
        vfov_degrees: 60.0,
        width,
        height,
    }
}

/// The scene of `camera` over `mats` and `emitters`, without media; the arrays must outlive it.
pub fn scene(camera: BpmCamera, mats: &[BpmMaterial], emitters: &[BpmEmitter]) -> BpmScene {
    BpmScene {
        camera,
        materials: mats.as_ptr(),
        material_count: mats.len(),
        emitters: emitters.as_ptr(),
        emitter_count: emitters.len(),
        media: null(),
        medium_count: 0,
        ambient_medium: BPM_VACUUM,
    }
}

/// `bpm_render_params_default`, checked.
pub fn default_params() -> BpmRenderParams {
    let mut p = unsafe { std::mem::zeroed::<BpmRenderParams>() };
    assert_eq!(
        unsafe { bpm_render_params_default(&mut p) },
        BpmStatus::BPM_OK
    );
    p
}

/// The body of a test host's `occluded` callback: `tracer`'s answer for the `n` rays, as
/// 0 / 1 flags.
///
/// # Safety
/// `rays` is readable and `flags` writable for `n` entries.
pub unsafe fn occluded_flags(
    tracer: &TriangleTracer,
    rays: *const BpmRay,
    flags: *mut u8,
    n: usize,
) {
    let rays = unsafe { std::slice::from_raw_parts(rays as *const Ray, n) };
    let mut b = vec![false; n];
    tracer.occluded(rays, &mut b).unwrap();
    for (k, v) in b.into_iter().enumerate() {
        unsafe { *flags.add(k) = v as u8 };
    }
}

/// A renderer of `scene` tracing through `host` with its two callbacks; on failure, the status
/// (after checking that the out-parameter stayed NULL and that there is a message).
pub fn create_renderer<H>(
    scene: &BpmScene,
    params: &BpmRenderParams,
    host: &H,
    intersect: BpmIntersectFn,
    occluded: BpmOccludedFn,
) -> Result<*mut BpmRenderer, BpmStatus> {
    let table = BpmTracer {
        ctx: host as *const H as *mut c_void,
        intersect,
        occluded,
    };
    let mut r = null_mut();
    let st = unsafe { bpm_renderer_create(scene, params, &table, &mut r) };
    if st == BpmStatus::BPM_OK {
        Ok(r)
    } else {
        assert!(r.is_null(), "out-parameter written on failure");
        assert!(!last_error().is_empty(), "no message for {st:?}");
        Err(st)
    }
}
