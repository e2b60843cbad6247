//! Binary kd-tree over the photon centres: the baseline the paper measured against.
//!
//! Split by count (median along the longest axis of the node's centres), so the tree is balanced;
//! each node keeps the bounds of its photons' spheres, and a query descends into every child
//! whose bounds it meets, with an explicit stack. Nodes are 32 bytes, in depth-first order with
//! the left child next to its parent.

use super::photons::SegmentLanes;
use super::{
    digest_words, vec_bytes, Input, PhotonBlocks, PhotonStore, StoreKind, StoreParams, StoreStats,
};
use crate::geom::{Aabb, Segment, SegmentHit};
use glam::Vec3;

#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
struct Node {
    min: [f32; 3],
    /// Leaf: first photon slot. Inner: index of the right child (the left is the next node).
    a: u32,
    max: [f32; 3],
    /// Leaf: photon count (> 0). Inner: 0.
    count: u32,
}

impl Node {
    #[inline(always)]
    fn contains(&self, p: Vec3) -> bool {
        p.x >= self.min[0]
            && p.x <= self.max[0]
            && p.y >= self.min[1]
            && p.y <= self.max[1]
            && p.z >= self.min[2]
            && p.z <= self.max[2]
    }

    fn bounds(&self) -> Aabb {
        Aabb {
            min: self.min.into(),
            max: self.max.into(),
        }
    }
}

pub struct KdTree {
    nodes: Vec<Node>,
    photons: PhotonBlocks,
    max_depth: u32,
    leaves: usize,
    guard: super::SegmentGuard,
}

/// Stack depth for traversal: a balanced tree over < 2^32 photons is at most 33 levels deep.
const STACK: usize = 64;

impl KdTree {
    pub(crate) fn build(input: &Input, params: &StoreParams) -> Self {
        let n = input.centers.len();
        let mut order: Vec<u32> = (0..n as u32).collect();
        partition(input, &mut order, params.leaf_size as usize);
        let mut tree = KdTree {
            nodes: Vec::with_capacity(2 * n / params.leaf_size.max(1) as usize + 1),
            photons: PhotonBlocks::default(),
            max_depth: 0,
            leaves: 0,
            guard: super::SegmentGuard::new(&Aabb::EMPTY),
        };
        if n > 0 {
            tree.emit(input, &order, 0, n, 0, params.leaf_size as usize);
        }
        // Photons in blocks of eight, leaves packed without straddling blocks (as in the hash tree).
        let leaves: Vec<usize> = (0..tree.nodes.len())
            .filter(|&i| tree.nodes[i].count > 0)
            .collect();
        let runs: Vec<(u32, u32)> = leaves
            .iter()
            .map(|&i| (tree.nodes[i].a, tree.nodes[i].count))
            .collect();
        let (photons, first_slots) =
            PhotonBlocks::from_runs(input.centers, input.radii, &order, &runs);
        for (&i, &b) in leaves.iter().zip(&first_slots) {
            tree.nodes[i].a = b;
        }
        tree.photons = photons;
        if let Some(root) = tree.nodes.first() {
            tree.guard = super::SegmentGuard::new(&root.bounds());
        }
        tree
    }

    /// Appends the node over slots `start..start+len` and its subtree; returns its index.
    fn emit(
        &mut self,
        input: &Input,
        order: &[u32],
        start: usize,
        len: usize,
        depth: u32,
        leaf_size: usize,
    ) -> usize {
        let index = self.nodes.len();
        self.nodes.push(Node {
            min: [0.0; 3],
            a: 0,
            max: [0.0; 3],
            count: 0,
        });
        self.max_depth = self.max_depth.max(depth);
        let bounds = if len <= leaf_size {
            self.leaves += 1;
            self.nodes[index].a = start as u32;
            self.nodes[index].count = len as u32;
            (start..start + len).fold(Aabb::EMPTY, |b, s| {
                b.union(&input.sphere_bounds(order[s] as usize))
            })
        } else {
            let half = len / 2;
            let left = self.emit(input, order, start, half, depth + 1, leaf_size);
            let right = self.emit(input, order, start + half, len - half, depth + 1, leaf_size);
            self.nodes[index].a = right as u32;
            self.nodes[left].bounds().union(&self.nodes[right].bounds())
        };
        self.nodes[index].min = bounds.min.to_array();
        self.nodes[index].max = bounds.max.to_array();
        index
    }
}

impl KdTree {
    /// Depth-first walk with an explicit stack over the nodes that `meets` accepts, calling
    /// `leaf(first slot, count)` for each accepted leaf.
    #[inline(always)]
    fn walk(&self, meets: impl Fn(&Node) -> bool, mut leaf: impl FnMut(usize, usize)) {
        if self.nodes.is_empty() || !meets(&self.nodes[0]) {
            return;
        }
        let mut stack = [0u32; STACK];
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let i = stack[sp] as usize;
            let node = &self.nodes[i];
            if node.count > 0 {
                leaf(node.a as usize, node.count as usize);
                continue;
            }
            for child in [i + 1, node.a as usize] {
                if meets(&self.nodes[child]) {
                    stack[sp] = child as u32;
                    sp += 1;
                }
            }
        }
    }
}

/// Reorders `order` so that every node's photons are contiguous, halves split at the median.
fn partition(input: &Input, order: &mut [u32], leaf_size: usize) {
    if order.len() <= leaf_size {
        return;
    }
    let b = order.iter().fold(Aabb::EMPTY, |b, &i| {
        let c = input.center(i as usize);
        b.union(&Aabb { min: c, max: c })
    });
    let e = b.extent();
    let axis = if e.x >= e.y && e.x >= e.z {
        0
    } else if e.y >= e.z {
        1
    } else {
        2
    };
    let half = order.len() / 2;
    // Ties broken by id: the order, hence the tree, depends on the input only.
    order.select_nth_unstable_by(half, |&i, &j| {
        input.centers[i as usize][axis]
            .total_cmp(&input.centers[j as usize][axis])
            .then(i.cmp(&j))
    });
    let (lo, hi) = order.split_at_mut(half);
    if lo.len() > 4096 {
        rayon::join(
            || partition(input, lo, leaf_size),
            || partition(input, hi, leaf_size),
        );
    } else {
        partition(input, lo, leaf_size);
        partition(input, hi, leaf_size);
    }
}

impl PhotonStore for KdTree {
    fn kind(&self) -> StoreKind {
        StoreKind::KdTree
    }

    fn len(&self) -> usize {
        self.photons.len()
    }

    fn query_point(&self, p: Vec3, out: &mut Vec<u32>) {
        self.walk(
            |n| n.contains(p),
            |start, len| self.photons.collect_point(start, len, p, out),
        );
    }

    fn query_segment(&self, seg: &Segment, out: &mut Vec<SegmentHit>) {
        if self.nodes.is_empty() {
            return;
        }
        let Some((s, local)) = self.guard.open_segment(seg, &self.photons, out) else {
            return;
        };
        // The lanes once per query, not once per leaf.
        let lanes = SegmentLanes::new(&local);
        self.walk(
            |n| local.may_meet(&n.bounds()),
            |start, len| self.photons.collect_segment(start, len, &s, &lanes, out),
        );
    }

    fn stats(&self) -> StoreStats {
        let n = self.photons.len();
        StoreStats {
            bytes: vec_bytes(&self.nodes) + self.photons.bytes(),
            photons: n,
            leaves: self.leaves,
            max_depth: self.max_depth,
            refs_per_photon: if n > 0 { 1.0 } else { 0.0 },
            digest: digest_words(
                1,
                self.nodes
                    .iter()
                    .flat_map(|nd| {
                        [
                            nd.a as u64,
                            nd.count as u64,
                            nd.min[0].to_bits() as u64,
                            nd.max[2].to_bits() as u64,
                        ]
                    })
                    .chain(self.photons.ids().map(u64::from)),
            ),
            ..Default::default()
        }
    }
}
