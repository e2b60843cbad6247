//! Cell lists: the leaves a table cell references, with their sphere bounds, eight per block.
//!
//! A block holds the bounds of eight leaves in SoA order and their ids, so one SIMD pass tells
//! which of eight listed leaves can hold the point at all; only those are opened. A reference
//! packs the leaf's first photon block and its length (`block << 5 | (len - 1)`, so a leaf is at
//! most 32 photons and the store at most 2^27 blocks), so opening a leaf needs no further lookup.
//! Unused lanes hold an empty box (min = +inf, max = -inf) and `NO_LEAF`.

use crate::geom::Aabb;
use glam::Vec3;
use wide::{f32x8, CmpGe, CmpLe};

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

    pub fn bounds(&self, lane: usize) -> Aabb {
        Aabb { min: Vec3::new(self.min[0][lane], self.min[1][lane], self.min[2][lane]), max: Vec3::new(self.max[0][lane], self.max[1][lane], self.max[2][lane]) }
    }
}
