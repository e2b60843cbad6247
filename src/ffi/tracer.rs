//! The host's ray tracer through the C ABI: rays and hits with the renderer's own layout, and
//! the batched `intersect` / `occluded` callbacks, called from worker threads.

use super::error::{fail, FfiResult};
use super::status::BpmStatus;
use crate::render::tracer::{Hit, Ray, TraceError, Tracer};
use crate::store::MAX_COORD;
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
        for (h, r) in hits.iter_mut().zip(rays) {
            if h.material != BPM_MISS {
                check_hit(h, r, self.materials)?;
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

/// The trace status that stands for a hit the renderer cannot use: a material index out of
/// range or a NaN or infinite value.
pub(crate) const INVALID_HIT: c_int = c_int::MIN;
/// A hit whose `t` is outside the ray's `[tmin, tmax]`.
pub(crate) const HIT_T_OUT_OF_RANGE: c_int = c_int::MIN + 1;
/// A hit with a zero-length (or denormal) normal.
pub(crate) const HIT_ZERO_NORMAL: c_int = c_int::MIN + 2;
/// A hit beyond the coordinates a photon may have ([`MAX_COORD`]).
pub(crate) const HIT_TOO_FAR: c_int = c_int::MIN + 3;

/// Checks a hit of `ray` from the host, and renormalises its normals: NaN or infinite values
/// and materials past `materials` are refused ([`INVALID_HIT`]), `t` must lie in the ray's
/// `[tmin, tmax]`, the position within [`MAX_COORD`], and each normal must have a length
/// (normals of any other length are scaled to unit length).
fn check_hit(h: &mut Hit, ray: &Ray, materials: u32) -> Result<(), TraceError> {
    let finite = h.t.is_finite()
        && h.position
            .iter()
            .chain(&h.geometric_normal)
            .chain(&h.shading_normal)
            .all(|v| v.is_finite());
    let albedo_ok = h.has_albedo == 0 || h.albedo.iter().all(|c| (0.0..=1.0).contains(c));
    if h.material >= materials || !finite || !albedo_ok {
        return Err(TraceError(INVALID_HIT));
    }
    if !(h.t >= ray.tmin && h.t <= ray.tmax) {
        return Err(TraceError(HIT_T_OUT_OF_RANGE));
    }
    if h.position.iter().any(|v| v.abs() > MAX_COORD) {
        return Err(TraceError(HIT_TOO_FAR));
    }
    for n in [&mut h.geometric_normal, &mut h.shading_normal] {
        // In f64, so that normals of any finite length (1e-30 or 1e30) keep their direction.
        let len = n.iter().map(|&v| v as f64 * v as f64).sum::<f64>().sqrt();
        if len.is_nan() || len <= 1e-30 {
            return Err(TraceError(HIT_ZERO_NORMAL));
        }
        if (len - 1.0).abs() > 1e-5 {
            for v in n.iter_mut() {
                *v = (*v as f64 / len) as f32;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hit(t: f32, n: [f32; 3]) -> Hit {
        Hit {
            t,
            position: [0.0, 0.0, t],
            geometric_normal: n,
            shading_normal: n,
            material: 0,
            ..Hit::MISS
        }
    }

    #[test]
    fn hits_are_checked_and_their_normals_renormalised() {
        let ray = Ray {
            origin: [0.0; 3],
            tmin: 0.5,
            dir: [0.0, 0.0, 1.0],
            tmax: 5.0,
        };
        let mut h = hit(2.0, [0.0, 0.0, -3.0]);
        assert_eq!(check_hit(&mut h, &ray, 1), Ok(()));
        assert_eq!(h.geometric_normal, [0.0, 0.0, -1.0]);
        assert_eq!(h.shading_normal, [0.0, 0.0, -1.0]);
        let mut tiny = hit(2.0, [1e-20, 0.0, 0.0]);
        assert_eq!(check_hit(&mut tiny, &ray, 1), Ok(()));
        assert_eq!(tiny.shading_normal, [1.0, 0.0, 0.0]);
        let err = |mut h: Hit, materials| check_hit(&mut h, &ray, materials).unwrap_err().0;
        assert_eq!(err(hit(5.5, [0.0, 0.0, 1.0]), 1), HIT_T_OUT_OF_RANGE);
        assert_eq!(err(hit(0.25, [0.0, 0.0, 1.0]), 1), HIT_T_OUT_OF_RANGE);
        assert_eq!(err(hit(2.0, [0.0; 3]), 1), HIT_ZERO_NORMAL);
        assert_eq!(err(hit(2.0, [0.0, 0.0, 1.0]), 0), INVALID_HIT);
        assert_eq!(err(hit(f32::NAN, [0.0, 0.0, 1.0]), 1), INVALID_HIT);
        let mut far = hit(2.0, [0.0, 0.0, 1.0]);
        far.position[1] = -2e18;
        assert_eq!(err(far, 1), HIT_TOO_FAR);
    }
}
