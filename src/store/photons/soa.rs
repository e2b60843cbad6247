//! Photons as separate `x`, `y`, `z`, `r2` arrays plus ids: the layout of the brute-force
//! oracle and the hashed grid. Eight padding slots at the end let a kernel load eight lanes
//! from any start without a bounds branch.

use super::LANES;
use crate::geom::{point_in_ball, segment_enters_ball, SegmentF64, SegmentHit};
use glam::{DVec3, Vec3};
use wide::{f32x8, CmpLe};

#[derive(Clone, Debug, Default)]
pub struct PhotonSoa {
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub z: Vec<f32>,
    /// Squared radius, `r * r` in f32: the only radius the predicates read.
    pub r2: Vec<f32>,
    /// Original id of the photon in each slot.
    pub ids: Vec<u32>,
}

impl PhotonSoa {
    /// Gathers the photons `order[k]` into slots `k`.
    pub fn gather(centers: &[[f32; 3]], radii: &[f32], order: &[u32]) -> Self {
        let n = order.len() + LANES;
        let mut s = PhotonSoa {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            z: Vec::with_capacity(n),
            r2: Vec::with_capacity(n),
            ids: Vec::with_capacity(n),
        };
        for &i in order {
            let c = centers[i as usize];
            let r = radii[i as usize];
            s.x.push(c[0]);
            s.y.push(c[1]);
            s.z.push(c[2]);
            s.r2.push(r * r);
            s.ids.push(i);
        }
        for _ in 0..LANES {
            s.x.push(0.0);
            s.y.push(0.0);
            s.z.push(0.0);
            s.r2.push(-1.0);
            s.ids.push(u32::MAX);
        }
        s
    }

    /// Photons held (padding excluded).
    pub fn len(&self) -> usize {
        self.ids.len() - LANES
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn bytes(&self) -> usize {
        use crate::store::vec_bytes;
        vec_bytes(&self.x)
            + vec_bytes(&self.y)
            + vec_bytes(&self.z)
            + vec_bytes(&self.r2)
            + vec_bytes(&self.ids)
    }

    pub fn center(&self, slot: usize) -> Vec3 {
        Vec3::new(self.x[slot], self.y[slot], self.z[slot])
    }

    /// Appends the ids of slots `start..start+len` whose balls contain `p`, eight lanes at a time.
    #[inline]
    pub fn collect_point(&self, start: usize, len: usize, p: Vec3, out: &mut Vec<u32>) {
        let px = f32x8::splat(p.x);
        let py = f32x8::splat(p.y);
        let pz = f32x8::splat(p.z);
        let mut s = start;
        let end = start + len;
        while s < end {
            let mut mask = self.point_mask8(s, px, py, pz);
            let left = end - s;
            if left < LANES {
                mask &= (1u32 << left) - 1;
            }
            while mask != 0 {
                let lane = mask.trailing_zeros() as usize;
                out.push(self.ids[s + lane]);
                mask &= mask - 1;
            }
            s += LANES;
        }
    }

    /// Bit `k` set when slot `s + k` contains the point. Same operations, same order as
    /// [`point_in_ball`], so the answer is bit-identical to the scalar predicate.
    #[inline(always)]
    fn point_mask8(&self, s: usize, px: f32x8, py: f32x8, pz: f32x8) -> u32 {
        let x = load8(&self.x, s);
        let y = load8(&self.y, s);
        let z = load8(&self.z, s);
        let r2 = load8(&self.r2, s);
        let dx = px - x;
        let dy = py - y;
        let dz = pz - z;
        let d2 = dx * dx + dy * dy + dz * dz;
        d2.cmp_le(r2).move_mask() as u32
    }

    /// Scalar form for one slot (used where slots are gathered by reference).
    #[inline(always)]
    pub fn slot_contains(&self, slot: usize, p: Vec3) -> bool {
        point_in_ball(p, self.center(slot), self.r2[slot])
    }

    /// Segment test of one slot.
    #[inline(always)]
    pub fn slot_segment(&self, slot: usize, seg: &SegmentF64) -> Option<SegmentHit> {
        let c = DVec3::new(
            self.x[slot] as f64,
            self.y[slot] as f64,
            self.z[slot] as f64,
        );
        segment_enters_ball(seg, c, self.r2[slot] as f64).map(|t| SegmentHit {
            id: self.ids[slot],
            t: t as f32,
        })
    }

    /// Appends the hits of slots `start..start+len` on the segment.
    #[inline]
    pub fn collect_segment(
        &self,
        start: usize,
        len: usize,
        seg: &SegmentF64,
        out: &mut Vec<SegmentHit>,
    ) {
        for slot in start..start + len {
            if let Some(h) = self.slot_segment(slot, seg) {
                out.push(h);
            }
        }
    }
}

#[inline(always)]
fn load8(v: &[f32], s: usize) -> f32x8 {
    let a: [f32; LANES] = v[s..s + LANES].try_into().expect("padded array");
    f32x8::from(a)
}
