//! The kd-tree of the hash tree's build: photons sorted by split path ([`super::levels`]),
//! every node a run of them sharing a key prefix, split where the next bit turns to 1. Nodes
//! are in depth-first order (a node, its low subtree, its high one), so a subtree is a range of
//! nodes and its leaves a range of leaves, which the planner and the segment index read as
//! such.

use super::levels::MAX_DEPTH;
use super::refs::MAX_LEAF;
use super::sort::LeadingDigit;
use crate::geom::{morton_code, Aabb, MORTON_CELLS};
use glam::Vec3;
use rayon::prelude::*;

/// No child, or no leaf (an inner node).
pub(super) const NONE: u32 = u32::MAX;

/// Nodes of at most this many photons find their split by counting (32, 64, 128 and 256:
/// 128 split the captures fastest).
const COUNTED: usize = 128;

/// Kd nodes of at least this many photons may split their halves as parallel tasks.
const PARALLEL_SPLIT: usize = 1 << 16;

/// Room for the nodes of a tree over `photons` photons with leaves of at most `leaf` photons,
/// reserved so that the list does not grow by copies: 0.125 a photon at leaf size 32, where
/// the captures and the 1M sets have 0.09-0.12 (little headroom: a list that outgrows it still
/// doubles, once).
pub(super) fn nodes_for(photons: usize, leaf: usize) -> usize {
    4 * photons / leaf.max(1) + 1
}

/// Room for the leaves (chunks of at most eight photons) of the same tree: 0.14-0.15 a photon
/// at leaf size 32.
pub(super) fn leaves_for(photons: usize, leaf: usize) -> usize {
    4 * photons / (3 * leaf.clamp(1, MAX_LEAF as usize)) + 1
}

/// The smallest node that splits its halves as parallel tasks, for `photons` on the current
/// thread pool. A task's subtree is copied into its parent's lists once per parallel level
/// above it, so there are only as many levels as keep the threads busy (about eight tasks a
/// thread), and none on one thread.
pub(super) fn parallel_split(photons: usize) -> usize {
    match rayon::current_num_threads() {
        1 => usize::MAX,
        t => PARALLEL_SPLIT.max(photons / (8 * t)),
    }
}

#[cfg_attr(test, derive(Debug, PartialEq))]
pub(super) struct KdNode {
    pub(super) depth: u8,
    pub(super) start: u32,
    pub(super) children: [u32; 2],
    /// First leaf id (a leaf node may be several chunks), or `NONE` for an inner node.
    pub(super) leaf: u32,
    /// The first leaf of the subtree: its leaves are `first_leaf .. first_leaf + leaves`.
    pub(super) first_leaf: u32,
    /// Leaves (chunks) in this subtree.
    pub(super) leaves: u32,
    /// Photons in this subtree.
    pub(super) photons: u32,
    /// Nodes in this subtree, itself included: nodes are in depth-first order (a node, then
    /// its low subtree, then its high one), so a subtree is the nodes `id .. id + nodes`.
    pub(super) nodes: u32,
}

pub(super) struct Kd<'a> {
    /// (split path, photon index) of every photon, sorted by split path.
    pub(super) sorted: &'a [(u64, u32)],
    pub(super) leaf_size: usize,
    pub(super) nodes: Vec<KdNode>,
    pub(super) leaves: Vec<(u32, u32)>,
    pub(super) max_depth: usize,
    /// The photon ranges (start, end) of the leaves at `MAX_DEPTH` longer than a chunk, in
    /// order: their photons share a split path, see [`order_deep_leaves`].
    pub(super) deep_leaves: Vec<(u32, u32)>,
    /// Nodes of at least this many photons split their halves in parallel.
    pub(super) parallel_split: usize,
    /// The sort's leading digit, which gives the split of the nodes at its depths without a
    /// search (a binary search over the large nodes' photons was half the split's time).
    pub(super) leading: Option<&'a LeadingDigit>,
}

/// A kd-tree's lists without the photons it was split over, so that the photons can be
/// reordered inside leaves (which changes no key prefix that the tree reads).
pub(super) struct KdLists {
    leaf_size: usize,
    nodes: Vec<KdNode>,
    leaves: Vec<(u32, u32)>,
    max_depth: usize,
    deep_leaves: Vec<(u32, u32)>,
    parallel_split: usize,
}

impl KdLists {
    pub(super) fn nodes(&self) -> &[KdNode] {
        &self.nodes
    }

    pub(super) fn deep_leaves(&self) -> &[(u32, u32)] {
        &self.deep_leaves
    }

    /// The tree again, over `sorted` (the photons it was split over, reordered inside leaves).
    pub(super) fn over<'a>(
        self,
        sorted: &'a [(u64, u32)],
        leading: Option<&'a LeadingDigit>,
    ) -> Kd<'a> {
        Kd {
            sorted,
            leaf_size: self.leaf_size,
            nodes: self.nodes,
            leaves: self.leaves,
            max_depth: self.max_depth,
            deep_leaves: self.deep_leaves,
            parallel_split: self.parallel_split,
            leading,
        }
    }
}

impl<'a> Kd<'a> {
    /// The tree's lists, letting go of its photons.
    pub(super) fn into_lists(self) -> KdLists {
        KdLists {
            leaf_size: self.leaf_size,
            nodes: self.nodes,
            leaves: self.leaves,
            max_depth: self.max_depth,
            deep_leaves: self.deep_leaves,
            parallel_split: self.parallel_split,
        }
    }

    /// Appends the node of the photons `start .. end` (their keys sorted) at `depth` and then
    /// its subtree, depth-first; returns the node's id.
    pub(super) fn split(&mut self, start: usize, end: usize, depth: usize) -> u32 {
        let id = self.nodes.len() as u32;
        self.max_depth = self.max_depth.max(depth);
        let len = end - start;
        self.nodes.push(KdNode {
            depth: depth as u8,
            start: start as u32,
            children: [NONE; 2],
            leaf: NONE,
            first_leaf: self.leaves.len() as u32,
            leaves: 1,
            photons: len as u32,
            nodes: 1,
        });
        if len <= self.leaf_size || depth == MAX_DEPTH {
            if depth == MAX_DEPTH && len > MAX_LEAF as usize {
                self.deep_leaves.push((start as u32, end as u32));
            }
            // Leaves longer than a reference can describe (only at the deepest level, or with a
            // large `leaf_size`) become several chunks, each a leaf of its own.
            self.nodes[id as usize].leaf = self.leaves.len() as u32;
            let mut s = start;
            while s < end {
                let l = (end - s).min(MAX_LEAF as usize);
                self.leaves.push((s as u32, l as u32));
                s += l;
            }
            self.nodes[id as usize].leaves =
                (self.leaves.len() - self.nodes[id as usize].leaf as usize) as u32;
            return id;
        }
        let bit = 1u64 << (63 - depth);
        // The keys are sorted: when the first and the last agree on the bit, all do (a node
        // with one child, common in clusters), and no search is needed.
        let (first, last) = (self.sorted[start].0, self.sorted[end - 1].0);
        let mid = if (first ^ last) & bit == 0 {
            if first & bit == 0 {
                end
            } else {
                start
            }
        } else {
            // The keys are sorted, so the keys with the bit clear come first: a few are counted
            // (no chain of dependent loads, as a binary search's), more are searched.
            let search = || {
                let keys = &self.sorted[start..end];
                start
                    + if keys.len() <= COUNTED {
                        keys.iter().map(|k| (k.0 & bit == 0) as usize).sum()
                    } else {
                        keys.partition_point(|k| k.0 & bit == 0)
                    }
            };
            match self.leading.and_then(|l| l.split(first, 63 - depth as u32)) {
                Some(mid) => {
                    debug_assert_eq!(mid, search());
                    mid
                }
                None => search(),
            }
        };
        let before = self.leaves.len();
        // Both halves as parallel tasks when both are large (a lopsided split would copy the
        // large half for little gain): the low half in place, the high one apart and then
        // appended, in the order the serial recursion makes them (the same tree for any
        // thread count).
        if len >= self.parallel_split && (mid - start).min(end - mid) >= self.parallel_split / 4 {
            let mut high = self.empty(end - mid);
            let (low_root, _) = rayon::join(
                || self.split(start, mid, depth + 1),
                || high.split(mid, end, depth + 1),
            );
            self.nodes[id as usize].children = [low_root, self.append(high)];
        } else {
            if mid > start {
                let c = self.split(start, mid, depth + 1);
                self.nodes[id as usize].children[0] = c;
            }
            if end > mid {
                let c = self.split(mid, end, depth + 1);
                self.nodes[id as usize].children[1] = c;
            }
        }
        self.nodes[id as usize].leaves = (self.leaves.len() - before) as u32;
        self.nodes[id as usize].nodes = self.nodes.len() as u32 - id;
        id
    }

    /// The split path of the photon in sorted position `i`.
    pub(super) fn key(&self, i: u32) -> u64 {
        self.sorted[i as usize].0
    }

    /// A tree with the same keys and parameters and no nodes yet.
    pub(super) fn empty(&self, photons: usize) -> Kd<'a> {
        Kd {
            nodes: Vec::with_capacity(nodes_for(photons, self.leaf_size)),
            leaves: Vec::with_capacity(leaves_for(photons, self.leaf_size)),
            max_depth: 0,
            deep_leaves: Vec::new(),
            ..*self
        }
    }

    /// Appends a subtree built on its own (its root is its node 0); returns the root's id here.
    fn append(&mut self, sub: Kd) -> u32 {
        let (node0, leaf0) = (self.nodes.len() as u32, self.leaves.len() as u32);
        self.max_depth = self.max_depth.max(sub.max_depth);
        self.nodes.extend(sub.nodes.into_iter().map(|mut nd| {
            for c in nd.children.iter_mut().filter(|c| **c != NONE) {
                *c += node0;
            }
            if nd.leaf != NONE {
                nd.leaf += leaf0;
            }
            nd.first_leaf += leaf0;
            nd
        }));
        self.leaves.extend(sub.leaves);
        self.deep_leaves.extend(sub.deep_leaves);
        node0
    }
}

/// Orders the photons of each leaf in `deep_leaves` (ranges of `sorted`, in order) along a
/// split path of its own, taken in the bounds of the leaf's centres: such a leaf's photons
/// share the deepest cell (crowded finer than the deepest level, 2^-20 of the extent on a
/// cube, or duplicates), so their keys give no order, and chunks cut from them in arrival
/// order each spanned the whole leaf: every point and segment in the cell opened all of them.
/// Ordered, the chunks are small boxes that the lists' bounds and the segment index prune. The
/// keys stay as they are (the leaf's photons share theirs), and so does every node.
pub(super) fn order_deep_leaves(
    sorted: &mut [(u64, u32)],
    deep_leaves: &[(u32, u32)],
    centers: &[[f32; 3]],
) {
    let mut leaves = Vec::with_capacity(deep_leaves.len());
    let mut rest = sorted;
    let mut at = 0;
    for &(start, end) in deep_leaves {
        let (_, tail) = rest.split_at_mut(start as usize - at);
        let (leaf, tail) = tail.split_at_mut((end - start) as usize);
        leaves.push(leaf);
        rest = tail;
        at = end as usize;
    }
    leaves.into_par_iter().for_each(|leaf| {
        let bounds = Aabb::of_points(leaf.iter().map(|&(_, i)| Vec3::from(centers[i as usize])));
        let (lo, side) = (bounds.min, bounds.extent().max_element());
        if side <= 0.0 {
            return; // duplicates: no order to find
        }
        // Cubic cells, `MORTON_CELLS` on the longest side: a thin axis has its high bits
        // clear, so the order splits the longest axis first, as the kd levels do.
        let scale = Vec3::splat(MORTON_CELLS / side);
        let key = |i: u32| morton_code(Vec3::from(centers[i as usize]), lo, scale);
        // The leaf's own keys in place of the shared one while the build's radix sort orders
        // them (a comparison sort computing a key per comparison made the one-thread build of
        // 1M photons in bounds 1e7 wide 17x as long); runs of a chunk or less stay unsorted.
        let shared = leaf[0].0;
        for pair in leaf.iter_mut() {
            pair.0 = key(pair.1) as u64;
        }
        super::sort::sort_pairs_but_small_classes(leaf, MAX_LEAF as usize);
        for pair in leaf.iter_mut() {
            pair.0 = shared;
        }
    });
}

/// Kd nodes of at least this many nodes in their subtree get their bounds as parallel tasks.
const PARALLEL_BOUNDS: u32 = 1 << 14;

/// The sphere bounds of every node of the subtree `nodes` (its root first, in depth-first
/// order; the root is node `base` of the tree) into `out`, from the bounds of the chunks,
/// `leaves`. Large subtrees split into their two children's as parallel tasks; below that,
/// one pass from the last node back (children follow their parent).
pub(super) fn subtree_bounds(nodes: &[KdNode], base: u32, leaves: &[Aabb], out: &mut [Aabb]) {
    let root = &nodes[0];
    if root.leaf == NONE && root.nodes >= PARALLEL_BOUNDS {
        // The first child is node 1 here, and the second, if any, follows its subtree.
        let low = nodes[1].nodes as usize;
        let (nodes_low, nodes_high) = nodes[1..].split_at(low);
        let (out_low, out_high) = out[1..].split_at_mut(low);
        let high_base = base + 1 + low as u32;
        rayon::join(
            || subtree_bounds(nodes_low, base + 1, leaves, out_low),
            || {
                if !nodes_high.is_empty() {
                    subtree_bounds(nodes_high, high_base, leaves, out_high)
                }
            },
        );
        out[0] = out[1].union(&out.get(1 + low).copied().unwrap_or(Aabb::EMPTY));
        return;
    }
    for i in (0..nodes.len()).rev() {
        let nd = &nodes[i];
        out[i] = if nd.leaf != NONE {
            leaves[nd.leaf as usize..(nd.leaf + nd.leaves) as usize]
                .iter()
                .fold(Aabb::EMPTY, |a, b| a.union(b))
        } else {
            nd.children
                .iter()
                .filter(|&&c| c != NONE)
                .fold(Aabb::EMPTY, |a, &c| a.union(&out[(c - base) as usize]))
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// Ordered along a split path of their own, the chunks of a deepest leaf are small boxes
    /// (cut in arrival order, each spans most of the leaf); photons outside the leaves keep
    /// their places, and a leaf of duplicates stays as it came.
    #[test]
    fn deep_leaves_are_ordered_into_small_chunks() {
        let mut next = crate::test_rng::unit_f32s(0x6a09_e667_f3bc_c908);
        let n = 1200u32;
        let centers: Vec<[f32; 3]> = (0..n)
            .map(|i| match i {
                1000.. => [0.5; 3],
                _ => [next(), next(), 0.3 * next()],
            })
            .collect();
        let arrival: Vec<(u64, u32)> = (0..n).map(|i| (7, i)).collect();
        let mut sorted = arrival.clone();
        let spread = 100..612;
        order_deep_leaves(&mut sorted, &[(100, 612), (1000, 1200)], &centers);
        assert_eq!(sorted[..100], arrival[..100]);
        assert_eq!(sorted[612..], arrival[612..]);
        let mut ids: Vec<u32> = sorted[spread.clone()].iter().map(|p| p.1).collect();
        ids.sort_unstable();
        assert_eq!(ids, (100..612).collect::<Vec<u32>>());
        // Mean volume of the chunks' boxes of centres, as a share of the leaf's.
        let share = |leaf: &[(u64, u32)]| {
            let volume = |run: &[(u64, u32)]| {
                let e = Aabb::of_points(run.iter().map(|&(_, i)| Vec3::from(centers[i as usize])))
                    .extent();
                e.x * e.y * e.z
            };
            let chunks = leaf.chunks(MAX_LEAF as usize);
            let sum: f32 = leaf.chunks(MAX_LEAF as usize).map(volume).sum();
            sum / chunks.len() as f32 / volume(leaf)
        };
        let (before, after) = (share(&arrival[spread.clone()]), share(&sorted[spread]));
        assert!(before > 0.3, "{before}");
        assert!(after < 0.1, "{after} (before {before})");
    }

    /// Split in parallel, the kd-tree is node for node the serial recursion's.
    #[test]
    fn the_parallel_split_builds_the_serial_tree() {
        let mut rng = crate::test_rng::xorshift(0x2545_f491_4f6c_dd1d);
        let mut keys: Vec<u64> = (0..300_000)
            .map(|i| {
                let state = rng();
                // Clusters, duplicates and a spread: uneven halves at every depth.
                match i % 5 {
                    0 => state & !0xffff_ffff,
                    1 => 42 << 40,
                    _ => state,
                }
            })
            .collect();
        keys.sort_unstable();
        let mut sorted: Vec<(u64, u32)> = keys.iter().map(|&k| (k, 0)).collect();
        // The sort's leading digit, for splits without a search (the keys are in order
        // already, so the sort keeps them).
        let leading = super::super::sort::sort_pairs_but_small_classes(&mut sorted, 1);
        assert!(leading.is_some());
        fn kd<'a>(
            sorted: &'a [(u64, u32)],
            parallel_split: usize,
            leading: Option<&'a LeadingDigit>,
        ) -> Kd<'a> {
            let mut kd = Kd {
                sorted,
                leaf_size: 32,
                nodes: Vec::new(),
                leaves: Vec::new(),
                max_depth: 0,
                deep_leaves: Vec::new(),
                parallel_split,
                leading,
            };
            kd.split(0, sorted.len(), 0);
            kd
        }
        let serial = kd(&sorted, usize::MAX, None);
        for other in [
            kd(&sorted, 1000, None),
            kd(&sorted, usize::MAX, leading.as_ref()),
            kd(&sorted, 1000, leading.as_ref()),
        ] {
            assert_eq!(serial.nodes, other.nodes);
            assert_eq!(serial.leaves, other.leaves);
            assert_eq!(serial.max_depth, other.max_depth);
        }
        let parallel = kd(&sorted, 1000, leading.as_ref());

        // Every subtree is the range of nodes and of leaves its counts say, and the bounds
        // found by splitting large subtrees into tasks are those of one pass over all nodes.
        let nodes = &parallel.nodes;
        for (i, nd) in nodes.iter().enumerate() {
            let range = &nodes[i..i + nd.nodes as usize];
            assert!(range
                .iter()
                .all(|n| n.depth > nd.depth || std::ptr::eq(n, nd)));
            let leaves: u32 = range
                .iter()
                .filter(|n| n.leaf != NONE)
                .map(|n| n.leaves)
                .sum();
            assert_eq!(leaves, nd.leaves);
            let first = range.iter().find(|n| n.leaf != NONE).unwrap().leaf;
            assert_eq!(first, nd.first_leaf);
        }
        let boxes: Vec<Aabb> = parallel
            .leaves
            .iter()
            .map(|&(start, len)| {
                let at = Vec3::splat(start as f32);
                Aabb {
                    min: at,
                    max: at + Vec3::new(len as f32, 1.0, (start % 7) as f32),
                }
            })
            .collect();
        assert!(
            nodes[0].nodes > PARALLEL_BOUNDS,
            "the root splits into tasks"
        );
        let mut split = vec![Aabb::EMPTY; nodes.len()];
        subtree_bounds(nodes, 0, &boxes, &mut split);
        for (i, nd) in nodes.iter().enumerate() {
            let leaves = &boxes[nd.first_leaf as usize..(nd.first_leaf + nd.leaves) as usize];
            let want = leaves.iter().fold(Aabb::EMPTY, |a, b| a.union(b));
            assert_eq!(
                (split[i].min, split[i].max),
                (want.min, want.max),
                "node {i}"
            );
        }
    }
}
