//! Photons in structure-of-arrays order, and the 8-wide kernels that test them.
//!
//! Each store keeps its photons once, permuted into the order its structure walks them: as
//! separate `x`, `y`, `z`, `r2` arrays plus the original ids ([`PhotonSoa`]), or in blocks of
//! eight ([`PhotonBlocks`]). Padding never matches (`r2 = -1`).

mod blocks;
mod placement;
mod soa;

pub(crate) use blocks::filled;
pub use blocks::{Candidates, PhotonBlocks};
pub use soa::PhotonSoa;

use crate::geom::LocalSegment;
use glam::Vec3;
use wide::f32x8;

pub const LANES: usize = 8;

/// The widening of a segment test's squared reach, `(r + eps)^2`, over its four f32
/// roundings (each under 2^-24 of it; the square doubles the first two): 2^-20 of it.
const REACH_GROW: f32 = 1.0 + 1.0 / (1u32 << 20) as f32;

/// A [`LocalSegment`] in eight lanes, for the photon tests of one query.
#[derive(Clone, Copy, Debug)]
pub struct SegmentLanes {
    origin: [f32x8; 3],
    start: [f32x8; 3],
    dir: [f32x8; 3],
    inv_len2: f32x8,
    t_end: f32x8,
    eps: f32x8,
}

impl SegmentLanes {
    #[inline(always)]
    pub fn new(l: &LocalSegment) -> SegmentLanes {
        let splat = |v: Vec3| v.to_array().map(f32x8::splat);
        SegmentLanes {
            origin: splat(l.origin),
            start: splat(l.start),
            dir: splat(l.dir),
            inv_len2: f32x8::splat(l.inv_len2),
            t_end: f32x8::splat(l.t_end),
            eps: f32x8::splat(l.eps),
        }
    }
}
