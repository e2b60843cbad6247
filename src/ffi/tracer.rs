//! The host's ray tracer through the C ABI: rays and hits with the renderer's own layout, and
//! the batched `intersect` / `occluded` callbacks, called from worker threads.

use super::error::{fail, FfiResult};
use super::status::BpmStatus;
use crate::render::tracer::{Hit, Ray, TraceError, Tracer};
use std::cell::RefCell;
use std::ffi::{c_int, c_void};
use std::mem::{align_of, size_of};

/// `BpmHit.material` of a ray that hit nothing.
pub const BPM_MISS: u32 = u32::MAX;

/// A ray `origin + t * dir` for `t` in `(tmin, tmax)`; `dir` is a unit vector.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BpmRay {
    pub origin: [f32; 3],
    pub tmin: f32,
    pub dir: [f32; 3],
    pub tmax: f32,
}

/// The closest hit of a ray; `material` is `BPM_MISS` when it hit nothing (the other fields are
/// then ignored).
///
/// Textures: a host that textures its surfaces looks the texture up itself (at the hit's
/// texture coordinates, with its own filtering) and reports the colour in `albedo` with
/// `has_albedo = 1`; the renderer multiplies the material's colour by it at that hit (the
/// albedo, reflectance or transmittance, by kind; emission is not textured). A zeroed hit, or
/// one whose `has_albedo` the host leaves alone, is untextured: the renderer sets `has_albedo`
/// to 0 before each `intersect` call.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BpmHit {
    pub t: f32,
    pub position: [f32; 3],
    /// Unit geometric normal, as the triangle winds.
    pub geometric_normal: [f32; 3],
    /// Unit shading normal (the geometric one where there are no vertex normals).
    pub shading_normal: [f32; 3],
    pub material: u32,
    /// Linear RGB texture colour at the hit, each channel in [0, 1]; read when `has_albedo` is
    /// nonzero (a channel outside [0, 1] or NaN stops the phase with
    /// `BPM_ERROR_INVALID_ARGUMENT`).
    pub albedo: [f32; 3],
    /// Nonzero: `albedo` multiplies the material's colour at this hit. 0: untextured.
    pub has_albedo: u32,
}

// The renderer hands its own ray and hit arrays to the host: the layouts must be the same.
const _: () =
    assert!(size_of::<BpmRay>() == size_of::<Ray>() && align_of::<BpmRay>() == align_of::<Ray>());
const _: () =
    assert!(size_of::<BpmHit>() == size_of::<Hit>() && align_of::<BpmHit>() == align_of::<Hit>());

/// Finds the closest hit of `n` rays; returns 0, or a nonzero status that stops the phase.
pub type BpmIntersectFn = Option<
    unsafe extern "C" fn(
        ctx: *mut c_void,
        rays: *const BpmRay,
        hits: *mut BpmHit,
        n: usize,
    ) -> c_int,
>;
/// Sets `occluded[k]` to 1 if anything blocks ray `k` within its range, else 0; returns 0, or a
/// nonzero status that stops the phase.
pub type BpmOccludedFn = Option<
    unsafe extern "C" fn(
        ctx: *mut c_void,
        rays: *const BpmRay,
        occluded: *mut u8,
        n: usize,
    ) -> c_int,
>;

/// The host's ray tracer. Both callbacks are called from the renderer's worker threads, several
/// at once, with batches of up to about a thousand rays; they must be thread-safe.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct BpmTracer {
    pub ctx: *mut c_void,
    pub intersect: BpmIntersectFn,
    pub occluded: BpmOccludedFn,
}

/// The host's callbacks as a [`Tracer`]; hits naming a material past `materials` are refused.
pub(crate) struct HostTracer {
    table: BpmTracer,
    materials: u32,
}

impl HostTracer {
    /// The tracer of `table`, if both its callbacks are set.
    pub(crate) fn new(table: BpmTracer, materials: u32) -> FfiResult<HostTracer> {
        if table.intersect.is_none() || table.occluded.is_none() {
            return Err(fail(
                BpmStatus::BPM_ERROR_NULL_POINTER,
                "the tracer's intersect and occluded callbacks must not be NULL",
            ));
        }
        Ok(HostTracer { table, materials })
    }
}

// SAFETY: the documented contract of `BpmTracer` is that its callbacks are thread-safe and its
// `ctx` outlives the renderer; the table itself is only read.
unsafe impl Sync for HostTracer {}
// SAFETY: as above; the renderer may be moved to another thread between calls.
unsafe impl Send for HostTracer {}

thread_local! {
    static OCCLUDED: RefCell<Vec<u8>> = const { RefCell::new(Vec::new()) };
}

impl Tracer for HostTracer {
    fn intersect(&self, rays: &[Ray], hits: &mut [Hit]) -> Result<(), TraceError> {
        let f = self.table.intersect.expect("checked at create");
        // Hosts that do not texture never write `has_albedo`: it starts at 0 in every call.
        for h in hits.iter_mut() {
            h.has_albedo = 0;
        }
        // SAFETY: `Ray`/`BpmRay` and `Hit`/`BpmHit` have the same layout (asserted above); the
        // host reads `n` rays and writes `n` hits, both within the slices.
        let status = unsafe {
            f(
                self.table.ctx,
                rays.as_ptr() as *const BpmRay,
                hits.as_mut_ptr() as *mut BpmHit,
                rays.len().min(hits.len()),
            )
        };
        if status != 0 {
            return Err(TraceError(status));
        }
        for h in hits.iter() {
            let finite = h.t.is_finite()
                && h.position
                    .iter()
                    .chain(&h.geometric_normal)
                    .chain(&h.shading_normal)
                    .all(|v| v.is_finite());
            let albedo_ok = h.has_albedo == 0 || h.albedo.iter().all(|c| (0.0..=1.0).contains(c));
            if h.material != BPM_MISS && (h.material >= self.materials || !finite || !albedo_ok) {
                return Err(TraceError(INVALID_HIT));
            }
        }
        Ok(())
    }

    fn occluded(&self, rays: &[Ray], occluded: &mut [bool]) -> Result<(), TraceError> {
        let f = self.table.occluded.expect("checked at create");
        OCCLUDED.with(|buf| {
            let mut buf = buf.borrow_mut();
            buf.clear();
            buf.resize(rays.len(), 0);
            // SAFETY: same layouts as above; the host writes `n` flags into `buf`, of length `n`.
            let status = unsafe {
                f(
                    self.table.ctx,
                    rays.as_ptr() as *const BpmRay,
                    buf.as_mut_ptr(),
                    rays.len(),
                )
            };
            if status != 0 {
                return Err(TraceError(status));
            }
            for (o, &b) in occluded.iter_mut().zip(buf.iter()) {
                *o = b != 0;
            }
            Ok(())
        })
    }
}

/// The trace status that stands for a hit the renderer cannot use.
pub(crate) const INVALID_HIT: c_int = c_int::MIN;
