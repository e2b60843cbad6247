//! Building the tree of hash tables (paper, section 3).
//!
//! 1. Bounds: the union of all sphere bounds is the root cell, so every ball lies inside it.
//! 2. Split ([`super::kd`]): each photon's split path is a 60-bit key ([`Levels::path_keys`]);
//!    sorted by it with a parallel radix sort ([`super::sort`]; a class of at most
//!    min(`leaf_size`, 8) photons sharing a prefix is one chunk and stays unsorted inside),
//!    every kd node is a run of photons sharing a key prefix, and a node splits where the
//!    next bit turns to 1. A node with at most `leaf_size` photons (or at the deepest level)
//!    is a leaf, cut into chunks of up to 8 consecutive photons. Consecutive photons follow
//!    the split path, so each chunk is spatially tight. Empty halves are simply absent (the
//!    paper's case 1).
//!    Where a sample of the leaves shows it worth it, a leaf's photons are then ordered by
//!    radius, largest first, where that shrinks its chunks' boxes ([`super::radii`]).
//! 3. Chunk bounds: the box of the chunk photons' balls, grown by the pruning margin (parallel).
//! 4. Levels ([`super::planner`]): a table for node `N` is laid on a depth below `N`, no deeper
//!    than `max_table_depth`, chosen by `level_rule` from counters per depth of `N`'s subtree:
//!    kd nodes, leaves, and the cell references (and overflow entries) that the chunks' sphere
//!    bounds would need there, counted from their bounds (from a sample of the chunks in large
//!    subtrees).
//!    - The cost model (default, [`super::levels::cost_model`]): the least expected
//!      point-query cost (bucket probes, cell-list blocks, overflow blocks) plus memory, with a
//!      tolerance that prefers less memory when the optimum is flat. A list's further blocks
//!      stream behind its first, so they weigh less against a random line the further the
//!      store outgrows the cache ([`super::levels::CostWeights`]).
//!    - The paper's rule ([`super::levels::paper_rule`]): the depth with the most leaves,
//!      capped by a bound the paper does not have: the cell references must stay within
//!      `table_entry_budget` per chunk (spheres much larger than the cells, or a shallow leaf
//!      covering `2^k` cells, would multiply them otherwise).
//!
//!    A next-level table whose node's leaves lie deeper than `max_table_depth` below it lies
//!    over the cell of the first node below that splits its photons instead
//!    (`Planner::frame_node`): photons crowded into a corner of their bounds get tables of
//!    their own scale.
//!
//!    Inner nodes at the table's depth with at least `SUBTABLE_MIN_LEAVES` chunks get
//!    next-level tables while `max_table_levels` allows (case 2), below the root only where
//!    the table's leaves lie deeper than `max_table_depth` below it, and under the cost model
//!    only where the model finds the second probe and the finer lists cheaper than the node's
//!    chunks listed; otherwise their chunks are listed in their cell. Segments do not read the
//!    tables (they use the wide tree), so the levels are a matter of point queries and memory.
//! 5. Fill ([`super::fill`], which runs steps 4 to 6): every chunk is inserted into each table
//!    cell that its sphere bounds overlap, descending into next-level tables. This covers cases
//!    3 and 4, plus the spill-over of spheres into neighbouring cells. A chunk that would cover
//!    too many cells goes onto the table's overflow list instead.
//! 6. Tables: entries sorted by (table, key), radix again, become cell lists of quantised
//!    reference blocks and bucketed hash tables.
//!
//! Every step is a pure function of the input, so the structure is the same for any thread count.
//! The large arrays of (key, index) pairs come from and go back to [`super::kept`], so that a
//! renderer's next phase finds their pages already in memory.

use super::bvh;
use super::fill::Tables;
use super::kd::{self, subtree_bounds, Kd, NONE};
use super::kept::SCRATCH;
use super::laps::Laps;
use super::levels::Levels;
use super::radii;
use super::refs;
use super::sort;
use super::HashTree;
use crate::geom::Aabb;
use crate::store::{Input, PhotonBlocks, StoreParams};
use glam::Vec3;
use rayon::prelude::*;

/// Photons per task when their split paths are computed.
const KEY_BLOCK: usize = 1 << 14;

pub(super) fn build(input: &Input, params: &StoreParams) -> HashTree {
    let n = input.centers.len();
    let levels = if n > 0 {
        Levels::over(&input.bounds, input.centers_box.extent())
    } else {
        Levels::new(&Aabb {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        })
    };
    let mut tree = HashTree {
        levels,
        bounds: input.bounds,
        tables: Vec::new(),
        buckets: Vec::new(),
        long_lists: Vec::new(),
        blocks: Vec::new(),
        wide: bvh::WideTree::default(),
        guard: crate::store::SegmentGuard::new(&input.bounds),
        leaves: 0,
        photons: PhotonBlocks::default(),
        max_depth: 0,
        planning: Default::default(),
        queries: params.queries,
    };
    if n == 0 {
        return tree;
    }
    let levels = &tree.levels;
    let mut laps = Laps::start();

    // 2. Split paths, sorted; the kd-tree over them.
    // Written in place in blocks (rayon's `par_extend` took 1.4x as long on one thread).
    let mut keyed = SCRATCH.take_any(n);
    keyed
        .par_chunks_mut(KEY_BLOCK)
        .enumerate()
        .for_each(|(b, out)| levels.path_keys(input.centers, b * KEY_BLOCK, out));
    // A node of at most min(leaf size, 8) photons is one chunk of one leaf: the order inside
    // it is never read, so the sort leaves such groups as they come.
    let small = (params.leaf_size as usize).min(8);
    laps.lap("keys");
    let leading = sort::sort_pairs_but_small_classes(&mut keyed, small);
    laps.lap("key sort");
    let mut kd = Kd {
        sorted: &keyed,
        leaf_size: params.leaf_size as usize,
        nodes: Vec::with_capacity(kd::nodes_for(n, params.leaf_size as usize)),
        leaves: Vec::with_capacity(kd::leaves_for(n, params.leaf_size as usize)),
        max_depth: 0,
        deep_leaves: Vec::new(),
        parallel_split: kd::parallel_split(n),
        leading: leading.as_ref(),
    };
    kd.split(0, n, 0);
    if !kd.deep_leaves.is_empty() {
        // The order inside the deepest leaves changes no key: the tree is the same over the
        // reordered photons.
        let lists = kd.into_lists();
        kd::order_deep_leaves(&mut keyed, lists.deep_leaves(), input.centers);
        kd = lists.over(&keyed, leading.as_ref());
    }
    laps.lap("split");
    // The photons in split-path order, gathered once in parallel: every later pass over them
    // reads consecutive memory instead of jumping through the sorted indices.
    let mut gathered: Vec<([f32; 3], f32)> = keyed
        .par_iter()
        .map(|&(_, i)| (input.centers[i as usize], input.radii[i as usize]))
        .collect();
    laps.lap("gather");
    // Leaves' photons grouped by radius where that shrinks their chunks (the order inside a
    // leaf changes no key: the tree is the same over the reordered photons).
    let lists = kd.into_lists();
    radii::group_radii(lists.nodes(), &mut keyed, &mut gathered);
    kd = lists.over(&keyed, leading.as_ref());
    laps.lap("radii grouped");

    // 3. Chunk sphere bounds, relative to the root cell's corner `levels.min`: differences of
    // nearby f32 coordinates are exact or round by an ulp of the extent, so the bounds stay as
    // tight far from the origin as at it (in world coordinates they would round to the ulps
    // of the coordinates, which can exceed the radii). Grown by the margin, rounded outwards.
    // Side by side with the photon blocks, whose layout is worked out on one thread.
    let chunk_bounds = || -> Vec<Aabb> {
        kd.leaves
            .par_iter()
            .map(|&(start, len)| {
                let balls = gathered[start as usize..(start + len) as usize]
                    .iter()
                    .map(|&(c, r)| (Vec3::from(c) - levels.min, r));
                Aabb::inflated_sphere_bounds_union(balls, input.margin)
            })
            .collect()
    };
    let ((photons, first_slots), leaves) = rayon::join(
        || PhotonBlocks::from_gathered(&gathered, |k| keyed[k].1, &kd.leaves),
        chunk_bounds,
    );
    let packed: Vec<u32> = kd
        .leaves
        .iter()
        .zip(&first_slots)
        .map(|(&(_, len), &b)| refs::pack(b, len))
        .collect();
    drop(gathered);
    laps.lap("photon blocks, chunk bounds");

    // The segment index and the tables read the same chunks and build apart: side by side,
    // so that the parts of each that run on one thread overlap with the other's. Each only
    // where its queries are asked.
    let queries = params.queries;
    let (wide_nodes, tables) = rayon::join(
        || {
            queries.segments().then(|| {
                let mut laps = Laps::start();
                let wide = segment_index(&kd, &leaves, &packed);
                laps.lap("segment index");
                wide
            })
        },
        || {
            queries
                .points()
                .then(|| Tables::build(&kd, &leaves, &packed, levels, params))
        },
    );
    tree.max_depth = kd.max_depth as u32;
    tree.leaves = leaves.len();
    tree.photons = photons;
    if let Some((tables, planning)) = tables {
        tree.tables = tables.tables;
        tree.buckets = tables.buckets;
        tree.long_lists = tables.long_lists;
        tree.blocks = tables.blocks;
        tree.planning = planning;
    }
    tree.wide = wide_nodes.unwrap_or_default();
    SCRATCH.give(keyed);
    tree
}

/// Kd subtrees of at most this many chunks (about one upper node over four bottom ones) keep
/// their kd grouping in the segment index, and the levels above them are regrouped
/// ([`bvh::regroup`]): regrouped all the way down, `light_guide`'s segments ran 0.94x as fast
/// as on the kd grouping, since below this size the kd subtrees are tight already (README,
/// "The wide tree's upper levels regrouped").
const KD_GROUPED_CHUNKS: u32 = 32;

/// 3b. The segment index: the kd nodes' sphere bounds (children come after their parent), and
/// the tree collapsed into eight-wide nodes over the chunks (`leaves`: their bounds,
/// `packed`: their photon references). The collapse reads a binary tree: the kd subtrees of
/// at most [`KD_GROUPED_CHUNKS`] chunks (or a single kd leaf of any size, as the deepest
/// level's leaves of coinciding photons are) as they are, under a tree built over their bounds
/// by the surface area heuristic, each subtree's chunks moved to lie together in that tree's
/// order.
fn segment_index(kd: &Kd, leaves: &[Aabb], packed: &[u32]) -> bvh::WideTree {
    let nodes = &kd.nodes;
    let mut node_bounds = vec![Aabb::EMPTY; nodes.len()];
    subtree_bounds(nodes, 0, leaves, &mut node_bounds);
    // The kd subtrees kept whole, in depth-first order: the nodes are in that order, so a kept
    // subtree is skipped over whole, and any other node is followed by its first child.
    let mut kept = Vec::new();
    let mut i = 0;
    while i < nodes.len() {
        let nd = &nodes[i];
        if nd.leaves <= KD_GROUPED_CHUNKS || nd.leaf != NONE {
            kept.push(i as u32);
            i += nd.nodes as usize;
        } else {
            i += 1;
        }
    }
    let mut laps = Laps::start();
    let kept_bounds: Vec<Aabb> = kept.iter().map(|&k| node_bounds[k as usize]).collect();
    let upper = bvh::regroup::build(&kept_bounds);
    laps.lap("segment index: regrouping");
    // The chunks in the new order, and by how much each kept subtree's chunks moved (the kd
    // nodes above the kept subtrees are never read: the regrouped tree stands in their place).
    let mut chunk_bounds = Vec::with_capacity(leaves.len());
    let mut chunk_refs = Vec::with_capacity(leaves.len());
    const ABOVE_KEPT: i64 = i64::MIN;
    let mut shift = vec![ABOVE_KEPT; nodes.len()];
    let mut first_chunk = Vec::with_capacity(upper.order.len() + 1);
    for &item in &upper.order {
        let root = kept[item as usize] as usize;
        let nd = &nodes[root];
        let (from, count) = (nd.first_leaf as usize, nd.leaves as usize);
        first_chunk.push(chunk_bounds.len() as u32);
        shift[root..root + nd.nodes as usize].fill(chunk_bounds.len() as i64 - from as i64);
        chunk_bounds.extend_from_slice(&leaves[from..from + count]);
        chunk_refs.extend_from_slice(&packed[from..from + count]);
    }
    first_chunk.push(chunk_bounds.len() as u32);
    // Ids: the kd nodes as they are, then the regrouped nodes; a regrouped leaf is its kd
    // subtree's root.
    let base = nodes.len() as u32;
    let id_of = |u: u32| match upper.children[u as usize] {
        None => kept[upper.order[upper.range[u as usize].0 as usize] as usize],
        Some(_) => base + u,
    };
    let children = |i: u32| match i.checked_sub(base) {
        Some(u) => upper.children[u as usize].map(|c| c.map(|c| Some(id_of(c)))),
        None => {
            let nd = &nodes[i as usize];
            (nd.leaf == NONE).then(|| nd.children.map(|c| (c != NONE).then_some(c)))
        }
    };
    let chunks = |i: u32| match i.checked_sub(base) {
        Some(u) => {
            let (f, n) = upper.range[u as usize];
            let first = first_chunk[f as usize];
            (first, first_chunk[(f + n) as usize] - first)
        }
        None => {
            let nd = &nodes[i as usize];
            debug_assert_ne!(
                shift[i as usize], ABOVE_KEPT,
                "kd node {i} above the kept ones"
            );
            ((nd.first_leaf as i64 + shift[i as usize]) as u32, nd.leaves)
        }
    };
    // Bounds by id, as the chunk ranges: the kd nodes', then the regrouped nodes' (those of
    // its leaves, which stand for kd subtree roots, are never read).
    node_bounds.extend_from_slice(&upper.bounds);
    laps.lap("segment index: chunks reordered");
    let view = bvh::KdView {
        children: &children,
        chunks: &chunks,
        node_bounds: &node_bounds,
        chunk_bounds: &chunk_bounds,
        chunk_refs: &chunk_refs,
    };
    #[cfg(test)]
    check_view(&view, id_of(0), base, kd, packed);
    bvh::build(&view, id_of(0))
}

/// Checks the tree that [`segment_index`] hands the collapse (in test builds, on every hash
/// tree they build): its chunks are `packed` reordered, every node reached covers its
/// children's runs side by side and has the exact union of its chunks' bounds, and a kd leaf
/// finds its own chunks at their new place.
#[cfg(test)]
fn check_view<C: bvh::Children, K: bvh::ChunkRange>(
    view: &bvh::KdView<C, K>,
    root: u32,
    base: u32,
    kd: &Kd,
    packed: &[u32],
) {
    let mut moved = view.chunk_refs.to_vec();
    let mut given = packed.to_vec();
    moved.sort_unstable();
    given.sort_unstable();
    assert_eq!(moved, given, "the chunks reordered");
    assert_eq!((view.chunks)(root), (0, packed.len() as u32));
    let mut stack = vec![root];
    while let Some(i) = stack.pop() {
        let (first, count) = (view.chunks)(i);
        let run = &view.chunk_bounds[first as usize..(first + count) as usize];
        let union = run.iter().fold(Aabb::EMPTY, |a, b| a.union(b));
        assert_eq!(union, view.node_bounds[i as usize], "node {i}'s bounds");
        match (view.children)(i) {
            Some(children) => {
                let mut at = first;
                for c in children.into_iter().flatten() {
                    let (f, n) = (view.chunks)(c);
                    assert!(f == at && n > 0, "node {i}'s child {c} at {f}, not {at}");
                    at += n;
                    stack.push(c);
                }
                assert_eq!(at, first + count, "node {i}'s children cover it");
            }
            None => {
                assert!(i < base, "a regrouped leaf ({i}) stands for its kd subtree");
                let leaf = kd.nodes[i as usize].first_leaf as usize;
                let own = &packed[leaf..leaf + count as usize];
                assert_eq!(
                    &view.chunk_refs[first as usize..(first + count) as usize],
                    own
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::store::{build_store, StoreKind, StoreParams};

    /// The segment index's regrouped tree passes [`super::check_view`] on sets that stress it:
    /// few photons, coinciding ones (one deep leaf, and one more beside it), a geometric
    /// spread over 40 octaves, a plane, a line and two clusters far apart, at several leaf
    /// sizes.
    #[test]
    fn the_regrouped_tree_covers_its_chunks_in_order() {
        let mut next = crate::test_rng::unit_f32s(0x1234_5678_9abc_def1);
        let mut sets: Vec<Vec<[f32; 3]>> = [1usize, 5, 8, 9, 33, 300, 20_000]
            .iter()
            .map(|&n| (0..n).map(|_| [next(), next(), next()]).collect())
            .collect();
        let same = vec![[0.3, 0.3, 0.3]; 3000];
        let mut beside = same.clone();
        beside.push([0.9, 0.1, 0.5]);
        sets.extend([same, beside]);
        let geometric = (0..20_000)
            .map(|_| {
                let r = 2f32.powf(-next() * 40.0);
                [r * next(), r * next(), r * next()]
            })
            .collect();
        let plane = (0..20_000).map(|_| [next(), 0.5, next()]).collect();
        let line = (0..20_000).map(|_| [next(), 0.5, 0.5]).collect();
        let apart = (0..20_000)
            .map(|k| [if k % 2 == 0 { 0.0 } else { 1e6 } + next(), next(), next()])
            .collect();
        sets.extend([geometric, plane, line, apart]);
        for centers in &sets {
            let radii: Vec<f32> = centers.iter().map(|_| 0.001 + 0.01 * next()).collect();
            for leaf_size in [1, 4, 8, 32] {
                let params = StoreParams {
                    leaf_size,
                    ..StoreParams::new(StoreKind::HashTree)
                };
                // The check runs inside the build.
                build_store(centers, &radii, &params).unwrap();
            }
        }
    }
}
