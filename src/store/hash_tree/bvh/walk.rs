//! The walk of a segment through the wide tree: the segment's planes, set up once, tested
//! against eight child bounds per node, and a stack of the children still to visit.

use super::{steps, BottomNode, UpperNode, WideTree, HIGH, LOW, WIDTH};
use crate::geom::{per_axis, LocalSegment, SegmentF64, SegmentHit, SEGMENT_EPS_REL};
use crate::store::hash_tree::refs::unpack;
use crate::store::photons::{Candidates, SegmentLanes};
use crate::store::PhotonBlocks;
use glam::Vec3;
use wide::{f32x8, CmpLe};

/// Stack entries of a traversal, one per level of a tree at most 64 levels deep (60 kd levels
/// plus the splitting of long leaves): a node and the children of it still to visit. (One
/// entry per waiting child needed seven per level, and zeroing those 1.8 KB cost a short
/// segment's query 5%.)
const STACK: usize = 64 + 1;

/// The segment as the nodes' slab tests read it, set up once per query: per axis the inverse
/// direction, and where the segment starts relative to the store's corner moved by `+eps`
/// (for the low planes) and by `-eps` (for the high ones), times the inverse: ten scalars, each
/// splat to eight lanes where a node's test reads it. (Held as eight-lane vectors, set up per
/// segment, the walks took 1.07x the instructions on `fog_caustic` and 1.14x on the 1M uniform
/// set's chords, under cachegrind.) A child's plane is then one fused multiply-subtract,
/// `t = b * inv - from * inv`: `o - corner` is a difference of nearby f32 values (ulps of the
/// extent), and the start's residual, `eps` and the products round by ulps of the extent times
/// the inverse, far inside `eps`.
///
/// Nothing in a node's test depends on the segment's signs: per axis the entry is the smaller
/// of the two planes' `t` and the exit the larger (an index per axis chosen by sign cost five
/// scalar instructions a plane in address arithmetic), and an axis the segment does not move
/// along gets a huge inverse instead of an inside test (a point in the grown slab gives `t` of
/// both signs, which do not cut the range; outside it, both beyond the segment's ends). `big`
/// keeps every `t` of a real bound finite: its factors stay within a few extents, which are
/// `eps / SEGMENT_EPS_REL`.
#[derive(Clone, Copy)]
pub(super) struct Planes {
    inv: [f32; 3],
    from_low: [f32; 3],
    from_high: [f32; 3],
    t_end: f32,
}

impl Planes {
    /// The segment `s` for bounds relative to `min`.
    #[inline(always)]
    pub(super) fn new(s: &LocalSegment, min: Vec3) -> Planes {
        let eps = s.eps;
        let big = (1e37 * SEGMENT_EPS_REL / eps).min(1e37);
        let inv = per_axis(|a| if s.dir[a] == 0.0 { big } else { s.inv_dir[a] });
        // A difference of nearby f32 values (ulps of the extent).
        let o_local = s.origin - min;
        let from = |a: usize, grow: f32| ((o_local[a] + s.start[a]) + grow) * inv[a];
        Planes {
            inv,
            from_low: per_axis(|a| from(a, eps)),
            from_high: per_axis(|a| from(a, -eps)),
            t_end: s.t_end,
        }
    }

    /// The children met of eight boxes given by their low and high planes per axis.
    #[inline(always)]
    fn boxes_met(&self, planes: impl Fn(usize) -> (f32x8, f32x8)) -> u32 {
        let [(n0, f0), (n1, f1), (n2, f2)] = per_axis(|a| {
            let (lo, hi) = planes(a);
            let inv = f32x8::splat(self.inv[a]);
            let t_lo = lo.mul_sub(inv, f32x8::splat(self.from_low[a]));
            let t_hi = hi.mul_sub(inv, f32x8::splat(self.from_high[a]));
            (t_lo.fast_min(t_hi), t_lo.fast_max(t_hi))
        });
        // As trees of two levels, not chains of three: the test is on the walk's critical path.
        let t0 = n0.fast_max(n1).fast_max(n2.fast_max(f32x8::ZERO));
        let t1 = f0
            .fast_min(f1)
            .fast_min(f2.fast_min(f32x8::splat(self.t_end)));
        t0.cmp_le(t1).move_mask() as u32
    }

    /// The children of a bottom node whose bounds the segment meets, as a bit mask. The
    /// bounds are dequantised in f32 first, `base + q * step` (one rounding, ulps of the
    /// node's extent), then tested as an upper node's.
    #[inline(always)]
    pub(super) fn chunks_met(&self, node: &BottomNode) -> u32 {
        let met = self.boxes_met(|a| {
            let (base, step) = (f32x8::splat(node.base[a]), f32x8::splat(node.step[a]));
            (
                steps(&node.q[LOW][a]).mul_add(step, base),
                steps(&node.q[HIGH][a]).mul_add(step, base),
            )
        });
        let live = (1u32 << node.count) - 1;
        met & live
    }

    /// The children of `node` whose bounds the segment meets, as a bit mask.
    #[inline(always)]
    pub(super) fn children_met(&self, node: &UpperNode) -> u32 {
        self.boxes_met(|a| (f32x8::from(node.b[LOW][a]), f32x8::from(node.b[HIGH][a])))
    }
}

/// One segment's walk, a node at a time. The chunks met wait in `held` with their photons
/// prefetched, so that those misses overlap with the rest of the walk, and are tested in the
/// order they were met. (Two segments' walks taking turns a step at a time, so that the core
/// could overlap their chains, ran as fast as one after the other on the fog captures, with
/// 1.04x the instructions and 1.27x the mispredicted branches.)
struct Walk {
    planes: Planes,
    lanes: SegmentLanes,
    exact: SegmentF64,
    stack_node: [u32; STACK],
    stack_waiting: [u8; STACK],
    sp: usize,
    next: Option<u32>,
    held: [u32; HELD],
    count: usize,
    cand: Candidates,
}

/// Chunks a walk holds before their photons are tested.
const HELD: usize = 32;

impl Walk {
    /// Sets the walk up for another segment, keeping its arrays: only the entries below `sp`
    /// and `count` are ever read.
    #[inline(always)]
    fn restart(&mut self, min: Vec3, exact: &SegmentF64, s: &LocalSegment) {
        debug_assert!(
            self.cand.is_empty(),
            "the last query's candidates were flushed"
        );
        self.planes = Planes::new(s, min);
        self.lanes = SegmentLanes::new(s);
        self.exact = *exact;
        self.sp = 0;
        self.next = Some(0);
        self.count = 0;
    }

    #[inline(always)]
    fn new(min: Vec3, exact: &SegmentF64, s: &LocalSegment) -> Walk {
        Walk {
            planes: Planes::new(s, min),
            lanes: SegmentLanes::new(s),
            exact: *exact,
            stack_node: [0; STACK],
            stack_waiting: [0; STACK],
            sp: 0,
            next: Some(0),
            held: [0; HELD],
            count: 0,
            cand: Candidates::default(),
        }
    }

    /// Whether one more step could hold more chunks than there is room for (a step holds at
    /// most two nodes' chunks).
    #[inline(always)]
    fn full(&self) -> bool {
        self.count + 2 * WIDTH > HELD
    }

    /// Tests the photons of the chunks held, in the order they were met; their candidates for
    /// the exact test wait in `cand` until four are there, across chunks and calls (the walk
    /// flushes it at its end).
    #[inline(always)]
    fn open(&mut self, photons: &PhotonBlocks, out: &mut Vec<SegmentHit>) {
        for &r in &self.held[..self.count] {
            let (slot, len) = unpack(r);
            let (exact, lanes) = (&self.exact, &self.lanes);
            photons.collect_segment_chunk(slot, len, exact, lanes, &mut self.cand, out);
        }
        self.count = 0;
    }

    /// Holds the chunks of `refs` whose bits are set in `mask`.
    #[inline(always)]
    fn hold(&mut self, mut mask: u32, refs: &[u32; WIDTH], photons: &PhotonBlocks) {
        while mask != 0 {
            let k = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            photons.prefetch_chunk(unpack(refs[k]).0);
            self.held[self.count] = refs[k];
            self.count += 1;
        }
    }

    /// Tests one node (there is room for its chunks: see [`Walk::full`]); false once the walk
    /// is over.
    #[inline(always)]
    fn step(&mut self, tree: &WideTree, photons: &PhotonBlocks) -> bool {
        // The upper node to test: the root first, then the child met last of the node tested
        // before, else the last waiting child of the deepest node with children left (the
        // order of a stack of single children). A waiting bottom node is tested where it
        // comes up and holds its chunks; it waited, like the others, with its lines
        // prefetched (tested at once instead, the 1M uniform set's long segments ran 0.96x as
        // fast).
        let id = match self.next.take() {
            Some(id) => id,
            None if self.sp == 0 => return false,
            None => {
                let sp = self.sp;
                let waiting = &mut self.stack_waiting[sp - 1];
                let k = 7 - waiting.leading_zeros();
                *waiting &= !(1 << k);
                let parent = &tree.upper[self.stack_node[sp - 1] as usize];
                let child = parent.child[k as usize];
                if *waiting == 0 {
                    self.sp -= 1;
                }
                if parent.bottom_mask & (1 << k) != 0 {
                    let node = &tree.bottom[child as usize];
                    self.hold(self.planes.chunks_met(node), &node.child, photons);
                    return true;
                }
                child
            }
        };
        let node = &tree.upper[id as usize];
        let met = self.planes.children_met(node);
        self.hold(met & node.leaf_mask, &node.child, photons);
        let mut mask = met & !node.leaf_mask;
        if mask == 0 {
            return true;
        }
        // The last child met goes next, without a round trip through the stack (it would be
        // the first to leave it); the others wait there.
        let k = 31 - mask.leading_zeros() as usize;
        mask &= !(1 << k);
        if mask != 0 {
            self.stack_node[self.sp] = id;
            self.stack_waiting[self.sp] = mask as u8;
            self.sp += 1;
            while mask != 0 {
                let w = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                if node.bottom_mask & (1 << w) != 0 {
                    prefetch_node(&tree.bottom, node.child[w]);
                } else {
                    prefetch_node(&tree.upper, node.child[w]);
                }
            }
        }
        let child = node.child[k];
        if node.bottom_mask & (1 << k) != 0 {
            let bottom = &tree.bottom[child as usize];
            self.hold(self.planes.chunks_met(bottom), &bottom.child, photons);
        } else {
            self.next = Some(child);
        }
        true
    }

    /// Walks to the end, testing the chunks held whenever there may be no room for more.
    #[inline(always)]
    fn finish(&mut self, tree: &WideTree, photons: &PhotonBlocks, out: &mut Vec<SegmentHit>) {
        loop {
            if self.full() {
                self.open(photons, out);
            }
            if !self.step(tree, photons) {
                break;
            }
        }
        self.open(photons, out);
        self.cand.flush(&self.exact, out);
    }
}

/// Segment queries one after another through one walk, whose arrays are set up once: made
/// afresh for each of `fog_caustic`'s short segments (one photon each), they cost 3-4% of
/// the query.
#[derive(Default)]
pub struct Walker(Option<Walk>);

impl Walker {
    /// Appends the hits of every chunk in `tree` whose bounds the segment meets (bounds
    /// relative to `min`, the root cell's corner), reusing this walker's walk.
    #[inline(always)]
    pub fn query(
        &mut self,
        tree: &WideTree,
        min: Vec3,
        photons: &PhotonBlocks,
        exact: &SegmentF64,
        s: &LocalSegment,
        out: &mut Vec<SegmentHit>,
    ) {
        if tree.upper.is_empty() {
            return;
        }
        let walk = match &mut self.0 {
            Some(w) => {
                w.restart(min, exact, s);
                w
            }
            None => self.0.insert(Walk::new(min, exact, s)),
        };
        walk.finish(tree, photons, out);
    }
}

#[inline(always)]
fn prefetch_node<T>(nodes: &[T], i: u32) {
    if let Some(n) = nodes.get(i as usize) {
        crate::store::prefetch_all(n);
    }
}
