//! Cell lists: the leaves a table cell references, with their sphere bounds, eight per block.
//!
//! A block holds the bounds of sixteen leaves in SoA order and their references, so one SIMD pass tells
//! which of eight listed leaves can hold the point at all; only those are opened. A reference
//! packs the leaf's first photon slot and its length (`slot << 3 | (len - 1)`, so a leaf is at
//! most 8 photons and the store at most 2^29 slots), so opening a leaf needs no further lookup.
//! Bounds are clipped to the cell (a query in the cell only needs that part) and quantised to
//! 8 bits per axis in the cell's frame, rounded outwards: 10 bytes a reference instead of 28
//! for f32 bounds, and sixteen are tested with one 16-lane byte comparison per bound.

use glam::Vec3;
use wide::{f32x4, f32x8, u8x16};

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

/// References per block.
pub const REFS: usize = 16;
/// Quantisation steps per frame side (8 bits).
pub const STEPS: f32 = 256.0;

/// Three values in four lanes (the fourth zero).
#[inline(always)]
pub fn lanes(v: [f32; 3]) -> f32x4 {
    f32x4::from([v[0], v[1], v[2], 0.0])
}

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
    /// steps, clamped to `0..=255`. Every operation is monotone, so `a <= b` per axis implies
    /// `q(a) <= q(b)`; a point inside the frame is never clamped.
    #[inline(always)]
    pub fn quantise(&self, u: Vec3) -> [u8; 3] {
        // The same operations per axis, four lanes at once (the fourth unused); `u` is finite
        // (points and bounds inside the store's box), so the fast clamp and truncation are exact.
        let x = (lanes(u.to_array()) * lanes(self.scale) - lanes(self.origin))
            * lanes(self.inv_cells)
            * f32x4::splat(STEPS);
        let q = x
            .floor()
            .fast_max(f32x4::ZERO)
            .fast_min(f32x4::splat(STEPS - 1.0))
            .fast_trunc_int()
            .to_array();
        [q[0] as u8, q[1] as u8, q[2] as u8]
    }

    /// [`Frame::quantise`] of two points at once, lane for lane the same operations (so the
    /// same values), in the two halves of one eight-lane register.
    #[inline(always)]
    pub fn quantise_two(&self, a: Vec3, b: Vec3) -> ([u8; 3], [u8; 3]) {
        let two = |v: [f32; 3]| f32x8::from([v[0], v[1], v[2], 0.0, v[0], v[1], v[2], 0.0]);
        let x = f32x8::from([a.x, a.y, a.z, 0.0, b.x, b.y, b.z, 0.0]);
        let x =
            (x * two(self.scale) - two(self.origin)) * two(self.inv_cells) * f32x8::splat(STEPS);
        let q = x
            .floor()
            .fast_max(f32x8::ZERO)
            .fast_min(f32x8::splat(STEPS - 1.0))
            .fast_trunc_int()
            .to_array();
        (
            [q[0] as u8, q[1] as u8, q[2] as u8],
            [q[4] as u8, q[5] as u8, q[6] as u8],
        )
    }
}

/// Sixteen references with their bounds quantised to 8 bits in the block's frame: 160 bytes,
/// of which a point query reads the 96 bytes of bounds and only the references that pass.
/// A lane passes when `lo <= q <= hi` on every axis; unused lanes (`lo = 255 > hi = 0`) never do.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct RefBlock {
    pub lo: [[u8; REFS]; 3],
    pub hi: [[u8; REFS]; 3],
    pub leaf: [u32; REFS],
}

impl RefBlock {
    pub const EMPTY: RefBlock = RefBlock {
        lo: [[255; REFS]; 3],
        hi: [[0; REFS]; 3],
        leaf: [NO_LEAF; REFS],
    };

    /// Sets a lane to the normalised box `(lo, hi)` clipped to the frame.
    pub fn set(&mut self, lane: usize, leaf: u32, frame: &Frame, lo: Vec3, hi: Vec3) {
        let (ql, qh) = frame.quantise_two(lo, hi);
        for a in 0..3 {
            self.lo[a][lane] = ql[a];
            self.hi[a][lane] = qh[a];
        }
        self.leaf[lane] = leaf;
    }

    /// Bit `k` set when lane `k`'s bounds contain the point quantised as `q` (splatted).
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // the axis indexes three arrays
    pub fn containing(&self, q: &[u8x16; 3]) -> u32 {
        let mut m = u8x16::splat(255);
        for a in 0..3 {
            m = m
                & q[a].max(u8x16::from(self.lo[a])).cmp_eq(q[a])
                & q[a].min(u8x16::from(self.hi[a])).cmp_eq(q[a]);
        }
        m.move_mask() as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The build quantises a chunk's two corners at once and a query its point alone: the
    /// containment test holds only if both give the same steps, bit for bit.
    #[test]
    fn two_points_quantise_as_one_each() {
        let mut next = crate::test_rng::xorshift(0x9e37_79b9_7f4a_7c15);
        let mut unit = || (next() >> 40) as f32 / (1u64 << 24) as f32;
        for _ in 0..20_000 {
            let bits = [0, 3, 11, 20].map(|b| b + (unit() * 4.0) as u32);
            let scale = [0, 1, 2].map(|a| (1u32 << bits[a]) as f32);
            let cells = [0, 1, 2].map(|_| (1u32 << (unit() * 4.0) as u32) as f32);
            let origin = [0, 1, 2].map(|a| ((unit() * scale[a]) as u32) as f32);
            let frame = Frame {
                scale,
                origin,
                inv_cells: cells.map(|c| 1.0 / c),
            };
            // Points in and around the frame, on its cell faces, and far outside.
            let mut point = || {
                Vec3::from_array([0, 1, 2].map(|a| match (unit() * 4.0) as u32 {
                    0 => (origin[a] + (unit() * cells[a] * 256.0).floor() / 256.0) / scale[a],
                    1 => (origin[a] + unit() * cells[a]) / scale[a],
                    2 => unit() * 3.0 - 1.0,
                    _ => (origin[a] + cells[a]) / scale[a],
                }))
            };
            let (a, b) = (point(), point());
            assert_eq!(
                frame.quantise_two(a, b),
                (frame.quantise(a), frame.quantise(b)),
                "{a} {b} in {frame:?}"
            );
        }
    }
}
