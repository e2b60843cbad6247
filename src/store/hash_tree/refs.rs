//! Cell lists: the leaves a table cell references, with their sphere bounds, eight per block.
//!
//! A block holds the bounds of eight leaves in SoA order and their ids, so one SIMD pass tells
//! which of eight listed leaves can hold the point at all; only those are opened. A reference
//! packs the leaf's first photon block and its length (`block << 5 | (len - 1)`, so a leaf is at
//! most 32 photons and the store at most 2^27 blocks), so opening a leaf needs no further lookup.
//! Unused lanes hold an empty box (min = +inf, max = -inf) and `NO_LEAF`.

use crate::geom::{Aabb, LocalSegment};
use wide::{f32x8, CmpEq, CmpGe, CmpLe};

pub const NO_LEAF: u32 = u32::MAX;
/// Longest leaf a reference can describe; longer kd leaves are cut into chunks.
pub const MAX_LEAF: u32 = 32;
/// Photon blocks a reference can address.
pub const MAX_BLOCKS: usize = 1 << 27;

pub fn pack(first_block: u32, len: u32) -> u32 {
    debug_assert!(len >= 1 && len <= MAX_LEAF && (first_block as usize) < MAX_BLOCKS);
    first_block << 5 | (len - 1)
}

/// (first block, length) of a packed reference.
#[inline(always)]
pub fn unpack(r: u32) -> (usize, usize) {
    ((r >> 5) as usize, (r & 31) as usize + 1)
}

#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct RefBlock {
    pub min: [[f32; 8]; 3],
    pub max: [[f32; 8]; 3],
    pub leaf: [u32; 8],
}

impl RefBlock {
    pub const EMPTY: RefBlock = RefBlock { min: [[f32::INFINITY; 8]; 3], max: [[f32::NEG_INFINITY; 8]; 3], leaf: [NO_LEAF; 8] };

    pub fn set(&mut self, lane: usize, leaf: u32, b: &Aabb) {
        for a in 0..3 {
            self.min[a][lane] = b.min[a];
            self.max[a][lane] = b.max[a];
        }
        self.leaf[lane] = leaf;
    }

    /// Bit `k` set when lane `k`'s bounds contain `p` (splatted per axis).
    #[inline(always)]
    pub fn containing(&self, p: &[f32x8; 3]) -> u32 {
        let mut m = p[0].cmp_ge(f32x8::from(self.min[0])) & p[0].cmp_le(f32x8::from(self.max[0]));
        m = m & p[1].cmp_ge(f32x8::from(self.min[1])) & p[1].cmp_le(f32x8::from(self.max[1]));
        m = m & p[2].cmp_ge(f32x8::from(self.min[2])) & p[2].cmp_le(f32x8::from(self.max[2]));
        m.move_mask() as u32
    }

    /// Bit `k` set unless the segment certainly misses lane `k`'s bounds grown by `eps` (the
    /// slab test of [`LocalSegment::may_meet`], eight lanes at once). Empty lanes never pass.
    #[inline(always)]
    pub fn meeting(&self, s: &LocalSegment) -> u32 {
        let eps = f32x8::splat(s.eps);
        let mut t0 = f32x8::ZERO;
        let mut t1 = f32x8::splat(s.t_end);
        let mut inside = f32x8::splat(0.0).cmp_eq(f32x8::ZERO);
        for a in 0..3 {
            let o = f32x8::splat(s.origin[a]);
            let lo = f32x8::from(self.min[a]) - eps - o;
            let hi = f32x8::from(self.max[a]) + eps - o;
            if s.dir[a] == 0.0 {
                inside = inside & lo.cmp_le(f32x8::ZERO) & hi.cmp_ge(f32x8::ZERO);
            } else {
                let inv = f32x8::splat(s.inv_dir[a]);
                let (ta, tb) = (lo * inv, hi * inv);
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            }
        }
        // Empty lanes: lo = +inf, hi = -inf, so the slab is empty (or `inside` fails).
        let valid = f32x8::from(self.min[0]).cmp_le(f32x8::from(self.max[0]));
        (inside & valid & t0.cmp_le(t1)).move_mask() as u32
    }

}
