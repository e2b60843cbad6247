//! The segment index of the hash tree: the same kd-tree, its top regrouped, collapsed into
//! eight-wide nodes.
//!
//! The paper walks a segment through the tables with 3D-DDA and tests every chunk listed in
//! each cell it crosses. A long segment crosses many cells and meets the same chunks again from
//! neighbouring cells, while a bounding-volume tree prunes whole subtrees at once. So segments
//! also get a wide tree over the leaf chunks (as Embree's BVH8): each node holds the sphere
//! bounds of up to eight children in SoA order, tested against the segment in one 8-lane slab
//! test with a precomputed inverse direction. It is built from the kd-tree the tables come
//! from, whose levels above small subtrees are first rebuilt by the surface area heuristic
//! ([`regroup`]): a node opens the child with the largest bounds (surface area) until it has
//! eight, and every chunk is in exactly one leaf slot (no mailbox). Runs of chunks too small
//! to fill a node on their own share leaf-only nodes (first fit), so nodes hold 6.2-6.4
//! children on average.
//!
//! Two kinds of node. The bottom level, nodes whose children are all chunks (about 70% of
//! the nodes), has its bounds quantised to 8 bits per axis in the node's own box, rounded
//! outwards: 128 bytes (two cache lines) instead of 256. The nodes above it are fewer, but
//! they are most of a walk's tests (66-84% on the captures), so they keep f32 bounds, whose
//! slab test is one fused multiply-subtract per plane (and a min and a max per axis); a bottom
//! node's planes are dequantised first (a conversion and a fused multiply-add), then tested the
//! same way. The walk of a segment through the nodes is in [`walk`], the builder in
//! [`builder`].

use crate::geom::Aabb;
use glam::Vec3;
use wide::{f32x8, i16x8, i32x8, u8x16};

mod builder;
pub mod regroup;
mod walk;

pub use builder::{build, KdView};
#[cfg(test)]
pub use builder::{Children, ChunkRange};
pub use walk::Walker;

pub const WIDTH: usize = 8;

/// Half the surface area of a box (zero for an empty one): what both the collapse and the
/// regrouping weigh a box by.
fn area(b: &Aabb) -> f32 {
    let e = b.extent().max(Vec3::ZERO);
    e.x * e.y + e.y * e.z + e.z * e.x
}
/// Child slot value of an unused lane.
const NO_CHILD: u32 = u32::MAX;

/// A node of the bottom level: up to eight chunks (packed photon references) with quantised
/// bounds.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct BottomNode {
    /// Position of quantisation step 0 (relative to the store's corner, as all bounds here)
    /// and the size of one step, per axis.
    base: [f32; 3],
    step: [f32; 3],
    count: u32,
    /// Quantised child bounds: `q[LOW][axis]` and `q[HIGH][axis]`, a lane per child.
    q: [[[u8; WIDTH]; 3]; 2],
    child: [u32; WIDTH],
}

const STEPS: f32 = 255.0;
const LOW: usize = 0;
const HIGH: usize = 1;

impl BottomNode {
    /// A node over `chunks`: their bounds and packed references.
    fn new(chunks: &[(Aabb, u32)]) -> BottomNode {
        let b = chunks.iter().fold(Aabb::EMPTY, |acc, c| acc.union(&c.0));
        // One step is 1/255 of the box, grown until 255 steps reach its far side. The steps
        // are chosen by exact arithmetic (f64 holds every sum of an f32 and a small multiple
        // of an f32 step exactly enough); the query's f32 evaluation errs by ulps of the
        // extent, far inside its `eps`.
        let mut step = ((b.max - b.min) * (1.0 / STEPS) * (1.0 + 4.0 * f32::EPSILON))
            .max(Vec3::splat(f32::MIN_POSITIVE));
        let at = |base: f32, q: f32, step: f32| base as f64 + q as f64 * step as f64;
        if !chunks.is_empty() {
            for a in 0..3 {
                while at(b.min[a], STEPS, step[a]) < b.max[a] as f64 {
                    step[a] *= 1.0 + 1.0 / 1024.0;
                }
            }
        }
        let mut node = BottomNode {
            base: b.min.to_array(),
            step: step.to_array(),
            count: chunks.len() as u32,
            q: [[[255; WIDTH]; 3], [[0; WIDTH]; 3]],
            child: [NO_CHILD; WIDTH],
        };
        for a in 0..3 {
            // Unused lanes quantise the node's own corner (they are never tested).
            let (mut lo, mut hi) = ([b.min[a]; WIDTH], [b.min[a]; WIDTH]);
            for (k, c) in chunks.iter().enumerate() {
                lo[k] = c.0.min[a];
                hi[k] = c.0.max[a];
            }
            // All eight lanes, the unused ones set back to `lo = 255 > hi = 0` lane by lane
            // (a copy of the used lanes' variable length was a call each).
            let (ql, qh) = (
                quantise(lo, b.min[a], step[a], false),
                quantise(hi, b.min[a], step[a], true),
            );
            let count = chunks.len();
            for k in 0..WIDTH {
                node.q[LOW][a][k] = if k < count { ql[k] } else { 255 };
                node.q[HIGH][a][k] = if k < count { qh[k] } else { 0 };
            }
        }
        for (k, &(_, r)) in chunks.iter().enumerate() {
            node.child[k] = r;
        }
        node
    }

    /// Words that identify the node: its chunks and their quantised bounds (for digests).
    fn words(&self) -> impl Iterator<Item = u64> + '_ {
        let bounds = self.q.iter().flatten().map(|q| u64::from_le_bytes(*q));
        self.child.iter().map(|&c| c as u64).chain(bounds)
    }

    /// The dequantised bounds of child `k`, exactly (for checks).
    #[cfg(test)]
    fn child_bounds(&self, k: usize) -> [[f64; 3]; 2] {
        let f = |q: u8, a: usize| self.base[a] as f64 + q as f64 * self.step[a] as f64;
        [
            [0, 1, 2].map(|a| f(self.q[LOW][a][k], a)),
            [0, 1, 2].map(|a| f(self.q[HIGH][a][k], a)),
        ]
    }
}

/// Eight children above the bottom level: f32 bounds (relative to the store's corner, as all
/// bounds here), and a node index (upper or bottom) or a packed chunk reference each.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct UpperNode {
    /// `b[LOW][axis]` and `b[HIGH][axis]`, a lane per child; unused lanes hold the point at
    /// `f32::MAX` on every axis, which no segment meets (both planes of an axis give `t` of
    /// one sign, huge or infinite).
    b: [[[f32; WIDTH]; 3]; 2],
    child: [u32; WIDTH],
    /// Bit `k` set: child `k` is a chunk.
    leaf_mask: u32,
    /// Bit `k` set: child `k` is a bottom node.
    bottom_mask: u32,
}

/// What a child of an upper node is.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Chunk,
    Upper,
    Bottom,
}

impl UpperNode {
    const EMPTY: UpperNode = UpperNode {
        b: [[[f32::MAX; WIDTH]; 3], [[f32::MAX; WIDTH]; 3]],
        child: [NO_CHILD; WIDTH],
        leaf_mask: 0,
        bottom_mask: 0,
    };

    fn new(children: &[(Aabb, u32, Kind)]) -> UpperNode {
        let mut node = UpperNode::EMPTY;
        for (k, &(b, child, kind)) in children.iter().enumerate() {
            for a in 0..3 {
                node.b[LOW][a][k] = b.min[a];
                node.b[HIGH][a][k] = b.max[a];
            }
            node.child[k] = child;
            match kind {
                Kind::Chunk => node.leaf_mask |= 1 << k,
                Kind::Bottom => node.bottom_mask |= 1 << k,
                Kind::Upper => {}
            }
        }
        node
    }

    /// The node with its node children's indices moved by `upper` and `bottom`.
    fn moved_by(mut self, upper: u32, bottom: u32) -> UpperNode {
        for k in 0..WIDTH {
            if self.child[k] == NO_CHILD || self.leaf_mask & (1 << k) != 0 {
                continue;
            }
            self.child[k] += if self.bottom_mask & (1 << k) != 0 {
                bottom
            } else {
                upper
            };
        }
        self
    }

    /// Words that identify the node: its children and their bounds (for digests).
    fn words(&self) -> impl Iterator<Item = u64> + '_ {
        let bounds = self
            .b
            .iter()
            .flatten()
            .flatten()
            .map(|v| v.to_bits() as u64);
        self.child
            .iter()
            .map(|&c| c as u64)
            .chain(bounds)
            .chain([self.leaf_mask as u64, self.bottom_mask as u64])
    }
}

/// The segment index: upper nodes (node 0 is the root) and bottom nodes.
#[derive(Default)]
pub struct WideTree {
    upper: Vec<UpperNode>,
    bottom: Vec<BottomNode>,
}

impl WideTree {
    /// An empty tree with room for the nodes over `chunks` chunks: the captures and the 1M
    /// sets need 6-8 chunks a bottom node and 16-30 an upper one, and growing the lists by
    /// doubling copied them a fifth of the segment index's instructions.
    pub fn for_chunks(chunks: u32) -> WideTree {
        let chunks = chunks as usize;
        WideTree {
            upper: Vec::with_capacity(chunks / 8 + 1),
            bottom: Vec::with_capacity(chunks / 4 + 1),
        }
    }

    pub fn bytes(&self) -> usize {
        crate::store::vec_bytes(&self.upper) + crate::store::vec_bytes(&self.bottom)
    }

    /// Words that identify the tree (for digests).
    pub fn words(&self) -> impl Iterator<Item = u64> + '_ {
        let upper = self.upper.iter().flat_map(|n| n.words());
        upper.chain(self.bottom.iter().flat_map(|n| n.words()))
    }
}

/// Eight values in steps of `step` from `base`, rounded outwards: down (`up = false`) or up,
/// within `0..=255` (the caller's steps reach its values). The quotient is computed in f32
/// with three roundings, under 2e-7 of it, so under 5e-5 of a step at 255 steps: moving it by
/// 1/4096 of a step before rounding makes the result outward in exact arithmetic, at the
/// price of one more step for the rare value within 1/4096 of a step boundary.
#[inline(always)]
fn quantise(v: [f32; WIDTH], base: f32, step: f32, up: bool) -> [u8; WIDTH] {
    const SLACK: f32 = 1.0 / 4096.0;
    let x = (f32x8::from(v) - f32x8::splat(base)) * f32x8::splat(step.recip());
    let q = if up {
        (x + f32x8::splat(SLACK)).ceil()
    } else {
        (x - f32x8::splat(SLACK)).floor()
    };
    // Whole numbers in 0..=255 after the clamp: the fast conversion is exact.
    q.fast_max(f32x8::ZERO)
        .fast_min(f32x8::splat(STEPS))
        .fast_trunc_int()
        .to_array()
        .map(|q| q as u8)
}

/// Eight quantised steps as floats.
#[inline(always)]
fn steps(v: &[u8; WIDTH]) -> f32x8 {
    let mut w = [0u8; 16];
    w[..WIDTH].copy_from_slice(v);
    i32x8::from(i16x8::from_u8x16_low(u8x16::from(w))).round_float()
}

#[cfg(test)]
mod tests {
    use super::walk::Planes;
    use super::*;
    use crate::geom::LocalSegment;

    /// A kd-tree over `chunks` chunks as the builder sees it: a node is a range of chunks,
    /// split at a random point until at most `leaf` remain; node `i` has `kids[i]`.
    struct SyntheticKd {
        ranges: Vec<(u32, u32)>,
        kids: Vec<Option<[Option<u32>; 2]>>,
        node_bounds: Vec<Aabb>,
        chunk_bounds: Vec<Aabb>,
        chunk_refs: Vec<u32>,
    }

    impl SyntheticKd {
        fn new(chunks: u32, leaf: u32, seed: u64) -> SyntheticKd {
            let mut next = crate::test_rng::unit_f32s(seed);
            let chunk_bounds: Vec<Aabb> = (0..chunks)
                .map(|c| {
                    // Chunks along a curve, so that subtrees are spatially coherent.
                    let t = c as f32 / chunks as f32;
                    let at = Vec3::new(t * 10.0, (t * 31.0).sin(), next() * 0.1);
                    let e = Vec3::new(next(), next(), next()) * 0.05 + 0.001;
                    Aabb {
                        min: at - e,
                        max: at + e,
                    }
                })
                .collect();
            let mut kd = SyntheticKd {
                ranges: Vec::new(),
                kids: Vec::new(),
                node_bounds: Vec::new(),
                chunk_refs: (0..chunks).map(|c| c * 8 + 7).collect(),
                chunk_bounds,
            };
            let mut cut = move |n: u32| 1 + (next() * (n - 1) as f32) as u32 % (n - 1);
            kd.split(0, chunks, leaf, &mut cut);
            kd
        }

        fn split(&mut self, f: u32, n: u32, leaf: u32, cut: &mut impl FnMut(u32) -> u32) -> u32 {
            let id = self.ranges.len() as u32;
            self.ranges.push((f, n));
            self.kids.push(None);
            let b = self.chunk_bounds[f as usize..(f + n) as usize]
                .iter()
                .fold(Aabb::EMPTY, |a, b| a.union(b));
            self.node_bounds.push(b);
            if n > leaf {
                let h = cut(n);
                let low = self.split(f, h, leaf, cut);
                let high = self.split(f + h, n - h, leaf, cut);
                self.kids[id as usize] = Some([Some(low), Some(high)]);
            }
            id
        }

        fn tree(&self) -> WideTree {
            let children = |i: u32| self.kids[i as usize];
            let chunks = |i: u32| self.ranges[i as usize];
            build(
                &KdView {
                    children: &children,
                    chunks: &chunks,
                    node_bounds: &self.node_bounds,
                    chunk_bounds: &self.chunk_bounds,
                    chunk_refs: &self.chunk_refs,
                },
                0,
            )
        }
    }

    /// Every chunk is in exactly one slot of the tree; upper nodes hold their children's
    /// bounds exactly, bottom nodes hold only chunks, within quantised bounds that contain
    /// them; every node is reached once. The same tree on one thread and on three.
    #[test]
    fn the_mixed_tree_holds_every_chunk_once_within_its_bounds() {
        for (chunks, leaf) in [(1, 4), (7, 4), (9, 3), (300, 5), (40_000, 20)] {
            let kd = SyntheticKd::new(chunks, leaf, 0x5eed ^ chunks as u64);
            let tree = kd.tree();
            let index: std::collections::HashMap<u32, u32> = kd
                .chunk_refs
                .iter()
                .enumerate()
                .map(|(c, &r)| (r, c as u32))
                .collect();
            let mut seen = vec![0u32; chunks as usize];
            let (mut upper_seen, mut bottom_seen) = (0, 0);
            // The union of the chunk bounds under an upper node's child, checked against the
            // child's stored bounds.
            fn walk(
                tree: &WideTree,
                id: u32,
                kd: &SyntheticKd,
                index: &std::collections::HashMap<u32, u32>,
                seen: &mut [u32],
                counts: &mut (usize, usize),
            ) -> Aabb {
                counts.0 += 1;
                let node = &tree.upper[id as usize];
                let mut all = Aabb::EMPTY;
                for k in 0..WIDTH {
                    if node.child[k] == NO_CHILD {
                        assert_eq!(node.b[HIGH][0][k], f32::MAX, "unused lanes hold far points");
                        continue;
                    }
                    let b = if node.leaf_mask & (1 << k) != 0 {
                        let c = index[&node.child[k]];
                        seen[c as usize] += 1;
                        kd.chunk_bounds[c as usize]
                    } else if node.bottom_mask & (1 << k) != 0 {
                        counts.1 += 1;
                        let bottom = &tree.bottom[node.child[k] as usize];
                        let chunks = &bottom.child[..bottom.count as usize];
                        assert!(
                            !chunks.is_empty() && chunks.iter().all(|r| index.contains_key(r)),
                            "only chunks"
                        );
                        let mut b = Aabb::EMPTY;
                        for j in 0..bottom.count as usize {
                            let c = index[&bottom.child[j]];
                            seen[c as usize] += 1;
                            let q = bottom.child_bounds(j);
                            let cb = kd.chunk_bounds[c as usize];
                            let (lo, hi) = (cb.min.as_dvec3(), cb.max.as_dvec3());
                            assert!(lo.cmpge(q[0].into()).all() && hi.cmple(q[1].into()).all());
                            b = b.union(&cb);
                        }
                        b
                    } else {
                        walk(tree, node.child[k], kd, index, seen, counts)
                    };
                    for a in 0..3 {
                        assert_eq!(node.b[LOW][a][k], b.min[a]);
                        assert_eq!(node.b[HIGH][a][k], b.max[a]);
                    }
                    all = all.union(&b);
                }
                all
            }
            let mut counts = (0, 0);
            walk(&tree, 0, &kd, &index, &mut seen, &mut counts);
            (upper_seen, bottom_seen) = (upper_seen + counts.0, bottom_seen + counts.1);
            assert!(seen.iter().all(|&s| s == 1), "{chunks} chunks: {seen:?}");
            assert_eq!(
                (upper_seen, bottom_seen),
                (tree.upper.len(), tree.bottom.len())
            );
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(3)
                .build()
                .unwrap();
            let threaded = pool.install(|| kd.tree());
            assert!(
                threaded.words().eq(tree.words()),
                "{chunks} chunks on three threads"
            );
            let one = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap();
            assert!(one.install(|| kd.tree()).words().eq(tree.words()));
        }
    }

    /// Both nodes' slab tests never prune a child that the segment meets (its box grown by half
    /// the tolerance, to leave room for the clip's rounding, clipped in f64), and never meet an
    /// unused lane: segments of every direction, with components of zero and of every sign, from
    /// inside and outside the store, through stores near and far from the origin.
    #[test]
    fn the_slab_tests_are_conservative() {
        let mut next = crate::test_rng::unit_f32s(0x0bad_cafe_f00d_1234);
        let (mut met, mut tested) = (0usize, 0usize);
        for (scale, shift) in [
            (1.0f32, 0.0f32),
            (1e-3, 0.0),
            (1e4, 0.0),
            (1.0, 2e4),
            (1.0, -1e6),
        ] {
            let corner = Vec3::new(0.3, -0.7, 0.1) * shift;
            let store = Aabb {
                min: corner,
                max: corner + Vec3::splat(scale),
            };
            let clip = crate::geom::ClipBox::new(&store);
            for round in 0..400 {
                let count = 1 + round % WIDTH;
                let boxes: Vec<Aabb> = (0..count)
                    .map(|_| {
                        let c = corner + Vec3::new(next(), next(), next()) * scale;
                        let e = Vec3::new(next(), next(), next()) * scale * 0.05;
                        // Inside the store, as every chunk's bounds are.
                        Aabb {
                            min: (c - e).max(store.min),
                            max: (c + e).min(store.max),
                        }
                        .union(&Aabb { min: c, max: c })
                    })
                    .collect();
                let local = |b: &Aabb| Aabb {
                    min: b.min - corner,
                    max: b.max - corner,
                };
                let upper = UpperNode::new(
                    &boxes
                        .iter()
                        .enumerate()
                        .map(|(k, b)| (local(b), k as u32, Kind::Chunk))
                        .collect::<Vec<_>>(),
                );
                let chunks: Vec<(Aabb, u32)> = boxes
                    .iter()
                    .enumerate()
                    .map(|(k, b)| (local(b), k as u32))
                    .collect();
                let bottom = BottomNode::new(&chunks);
                for k in 0..20 {
                    let pick = |v: f32, k: usize| match k % 4 {
                        0 => 0.0,
                        1 => v - 0.5,
                        2 => (v - 0.5) * 1e-4,
                        _ => (v - 0.5) * 1e3,
                    };
                    let d = Vec3::new(pick(next(), k), pick(next(), k / 4), pick(next(), k / 16));
                    let d = if d == Vec3::ZERO { Vec3::X } else { d };
                    // Aimed at a child, near and past its faces too.
                    let aim = &boxes[k % count];
                    let u = Vec3::new(next(), next(), next()) * 1.2 - 0.1;
                    let target = aim.min + (aim.max - aim.min) * u;
                    let back = [0.0, 0.3, 3.0][k % 3] * scale / d.length();
                    let seg = crate::geom::Segment::new(
                        target - d * back,
                        d,
                        0.0,
                        back + next() * 2.0 * scale / d.length(),
                    );
                    let s = seg.to_f64();
                    let Some(ls) = LocalSegment::clip(&s, &clip) else {
                        continue;
                    };
                    let planes = Planes::new(&ls, corner);
                    let (up, low) = (planes.children_met(&upper), planes.chunks_met(&bottom));
                    assert_eq!(up >> count, 0, "an unused lane was met");
                    assert_eq!(low >> count, 0, "an unused lane was met");
                    for (c, b) in boxes.iter().enumerate() {
                        tested += 1;
                        if b.clip_segment(&s, 0.5 * ls.eps as f64).is_some() {
                            met += 1;
                            assert!(up & (1 << c) != 0, "upper pruned {c}: {seg:?} {b:?}");
                            assert!(low & (1 << c) != 0, "bottom pruned {c}: {seg:?} {b:?}");
                        }
                    }
                }
            }
        }
        assert!(met > tested / 10 && met < tested, "{met} of {tested} met");
    }

    #[test]
    fn quantised_bounds_contain_the_children() {
        let mut next = crate::test_rng::unit_f32s(0x1234_5678_9abc_def0);
        for (scale, far) in [1e-6f32, 1.0, 3e4, 1e12]
            .into_iter()
            .flat_map(|s| [(s, 0.0), (s, 1.0)])
        {
            let shift = Vec3::new(1e5, -3e4, 7e4) * scale * far;
            let children: Vec<(Aabb, u32)> = (0..8)
                .map(|k| {
                    let c = shift + Vec3::new(next(), next(), next()) * scale;
                    let e = Vec3::new(next(), next(), next()) * scale * 0.1;
                    (
                        Aabb {
                            min: c - e,
                            max: c + e,
                        },
                        k,
                    )
                })
                .collect();
            check(&children);
            // Children whose bounds lie on the node's step lattice, or up to two ulps off it:
            // their union is child 0, so the node has the steps of a node over child 0 alone.
            let whole = children[0].0.union(&children[1].0);
            let lattice = BottomNode::new(&[(whole, 0)]);
            let (base, step) = (Vec3::from(lattice.base), Vec3::from(lattice.step));
            for round in 0..500 {
                let mut on_lattice = vec![(whole, 0)];
                for k in 1..8u32 {
                    // The f32 nearest to step `q`, moved by `ulps`.
                    let at = |q: f32, ulps: i32| {
                        let v = |a: usize| {
                            let mut x = (base[a] as f64 + q as f64 * step[a] as f64) as f32;
                            for _ in 0..ulps.abs() {
                                x = if ulps > 0 { x.next_up() } else { x.next_down() };
                            }
                            x
                        };
                        Vec3::new(v(0), v(1), v(2)).clamp(whole.min, whole.max)
                    };
                    let ulps = (k + round) as i32 % 5 - 2;
                    let q0 = (next() * 255.0).floor();
                    let q1 = (next() * 255.0).floor();
                    let (lo, hi) = (at(q0.min(q1), ulps), at(q0.max(q1), -ulps));
                    on_lattice.push((
                        Aabb {
                            min: lo,
                            max: hi.max(lo),
                        },
                        k,
                    ));
                }
                check(&on_lattice);
            }
        }
    }

    /// The node over `children` contains each of them.
    fn check(children: &[(Aabb, u32)]) {
        let node = BottomNode::new(children);
        for (k, c) in children.iter().enumerate() {
            let q = node.child_bounds(k);
            for a in 0..3 {
                assert!(
                    q[0][a] <= c.0.min[a] as f64 && q[1][a] >= c.0.max[a] as f64,
                    "{q:?} {c:?}"
                );
            }
        }
    }
}
