//! Cell lists: the leaves a table cell references, with their sphere bounds, eight per block.
//!
//! A block holds the bounds of eight leaves in SoA order and their references, so one SIMD pass tells
//! which of eight listed leaves can hold the point at all; only those are opened. A reference
//! packs the leaf's first photon slot and its length (`slot << 3 | (len - 1)`, so a leaf is at
//! most 8 photons and the store at most 2^29 slots), so opening a leaf needs no further lookup.
//! Bounds are clipped to the cell (a query in the cell only needs that part) and quantised to
//! 14 bits per axis in the cell's frame, rounded outwards: 16 bytes a reference instead of 28.

use crate::geom::LocalSegment;
use glam::Vec3;
use wide::{f32x8, i16x8, i32x8, CmpGe, CmpGt, CmpLe, CmpLt};

pub const NO_LEAF: u32 = u32::MAX;
/// Longest leaf a reference can describe; longer kd leaves are cut into chunks.
pub const MAX_LEAF: u32 = 8;
/// Photon slots a reference can address.
pub const MAX_SLOTS: usize = 1 << 29;

pub fn pack(first_slot: u32, len: u32) -> u32 {
    debug_assert!((1..=MAX_LEAF).contains(&len) && (first_slot as usize) < MAX_SLOTS);
    first_slot << 3 | (len - 1)
}

/// (first slot, length) of a packed reference.
#[inline(always)]
pub fn unpack(r: u32) -> (usize, usize) {
    ((r >> 3) as usize, (r & 7) as usize + 1)
}

/// Quantisation steps per cell side (14 bits, so `lo - 1` and `hi + 1` fit an i16).
pub const STEPS: f32 = 16384.0;

/// The box a block's bounds are quantised in: whole cells of one table, in the normalised
/// coordinates of [`super::levels::Levels`]. A cell list uses its own cell; an overflow list the
/// whole table.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    /// Cells per unit of normalised coordinate (`2^bits` at the table's depth).
    pub scale: [f32; 3],
    /// First cell of the frame, in the table's global cell coordinates.
    pub origin: [f32; 3],
    /// `1 / cells` spanned by the frame per axis (a power of two, so exact).
    pub inv_cells: [f32; 3],
}

impl Frame {
    /// Quantised coordinates of a normalised point: `floor` of its position in the frame in
    /// steps. Every operation is monotone, so `a <= b` per axis implies `q(a) <= q(b)`.
    #[inline(always)]
    pub fn quantise(&self, u: Vec3) -> [i32; 3] {
        [0, 1, 2].map(|a| {
            (((u[a] * self.scale[a] - self.origin[a]) * self.inv_cells[a]) * STEPS).floor() as i32
        })
    }

    /// Normalised coordinate of step `q` on axis `a` (for the segment test, which widens by eps).
    #[inline(always)]
    fn step_to_u(&self, q: f32x8, a: usize) -> f32x8 {
        (q * (1.0 / STEPS) * (1.0 / self.inv_cells[a]) + self.origin[a]) * (1.0 / self.scale[a])
    }
}

/// Eight references with their bounds quantised in the block's frame, 128 bytes. A lane passes
/// when `lo_m1 < q < hi_p1` on every axis; unused lanes can never pass.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct RefBlock {
    /// `lo - 1` per axis, lo in `0 ..= STEPS - 1`.
    pub lo_m1: [[i16; 8]; 3],
    /// `hi + 1` per axis.
    pub hi_p1: [[i16; 8]; 3],
    pub leaf: [u32; 8],
}

impl RefBlock {
    pub const EMPTY: RefBlock = RefBlock {
        lo_m1: [[STEPS as i16; 8]; 3],
        hi_p1: [[-1; 8]; 3],
        leaf: [NO_LEAF; 8],
    };

    /// Sets a lane to the normalised box `(lo, hi)` clipped to the frame.
    pub fn set(&mut self, lane: usize, leaf: u32, frame: &Frame, lo: Vec3, hi: Vec3) {
        let (ql, qh) = (frame.quantise(lo), frame.quantise(hi));
        let max = STEPS as i32 - 1;
        for a in 0..3 {
            self.lo_m1[a][lane] = (ql[a].clamp(0, max) - 1) as i16;
            self.hi_p1[a][lane] = (qh[a].clamp(0, max) + 1) as i16;
        }
        self.leaf[lane] = leaf;
    }

    /// Bit `k` set when lane `k`'s bounds contain the point quantised as `q` (splatted).
    #[inline(always)]
    pub fn containing(&self, q: &[i32x8; 3]) -> u32 {
        let mut m = i32x8::splat(-1);
        for a in 0..3 {
            let lo = i32x8::from(i16x8::from(self.lo_m1[a]));
            let hi = i32x8::from(i16x8::from(self.hi_p1[a]));
            m = m & q[a].cmp_gt(lo) & q[a].cmp_lt(hi);
        }
        m.move_mask() as u32
    }

    /// Bit `k` set unless the segment certainly misses lane `k`'s bounds grown by `eps` (the
    /// slab test of [`LocalSegment::may_meet`], eight lanes at once). Unused lanes never pass.
    #[inline(always)]
    pub fn meeting(&self, s: &LocalSegment, frame: &Frame, min: Vec3, ext: Vec3) -> u32 {
        let eps = f32x8::splat(s.eps);
        let mut t0 = f32x8::ZERO;
        let mut t1 = f32x8::splat(s.t_end);
        let mut ok = i32x8::splat(-1);
        let mut inside = f32x8::ZERO.cmp_le(f32x8::ZERO);
        for a in 0..3 {
            let lo_q = i32x8::from(i16x8::from(self.lo_m1[a])) + i32x8::splat(1);
            let hi_q = i32x8::from(i16x8::from(self.hi_p1[a]));
            ok = ok & lo_q.cmp_lt(hi_q);
            // World bounds of the quantised box (the upper step's far edge), relative to the origin.
            let o = f32x8::splat(s.origin[a] - min[a]);
            let e = f32x8::splat(ext[a]);
            let lo = frame.step_to_u(lo_q.round_float(), a) * e - eps - o;
            let hi = frame.step_to_u(hi_q.round_float(), a) * e + eps - o;
            if s.dir[a] == 0.0 {
                inside = inside & lo.cmp_le(f32x8::ZERO) & hi.cmp_ge(f32x8::ZERO);
            } else {
                let inv = f32x8::splat(s.inv_dir[a]);
                let (ta, tb) = (lo * inv, hi * inv);
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            }
        }
        ok.move_mask() as u32 & (inside & t0.cmp_le(t1)).move_mask() as u32
    }
}
