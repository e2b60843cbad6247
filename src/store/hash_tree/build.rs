//! Building the tree of hash tables (paper, section 3).
//!
//! 1. Bounds: the union of all sphere bounds is the root cell, so every ball lies inside it.
//! 2. Split: each photon's split path is a 60-bit key ([`Levels::path_key`]); sorted by it
//!    with a parallel radix sort ([`super::sort`]), every kd node is a run of photons sharing
//!    a key prefix, and a node splits where the next bit turns to 1. A node with at most
//!    `leaf_size` photons (or at the deepest level) is a leaf, cut into chunks of up to 8
//!    consecutive photons. Consecutive photons follow the split path, so each chunk is
//!    spatially tight. Empty halves are simply absent (the paper's case 1). Leaf counters per
//!    depth come out of this pass.
//! 3. Chunk bounds: the box of the chunk photons' balls, grown by the pruning margin (parallel).
//! 4. Levels: a table for node `N` is laid on a depth below `N`, no deeper than
//!    `max_table_depth`, chosen by `level_rule` from counters per depth of `N`'s subtree: kd
//!    nodes, leaves, and the cell references (and overflow entries) that the chunks' sphere bounds
//!    would need there, counted from their bounds (from a sample of the chunks in large subtrees).
//!    - The cost model (default, [`levels::cost_model`]): the least expected point-query cost
//!      (bucket probes, cell-list blocks, overflow blocks) plus memory, with a tolerance that
//!      prefers less memory when the optimum is flat.
//!    - The paper's rule ([`levels::paper_rule`]): the depth with the most leaves, capped by a
//!      bound the paper does not have: the cell references must stay within
//!      `table_entry_budget` per chunk (spheres much larger than the cells, or a shallow leaf
//!      covering `2^k` cells, would multiply them otherwise).
//!
//!    Inner nodes at the table's depth with at least `SUBTABLE_MIN_LEAVES` chunks get
//!    next-level tables while `max_table_levels` allows (case 2); otherwise their chunks are
//!    listed in their cell. Segments do not read the tables (they use the wide tree), so the
//!    levels are a matter of point queries and memory.
//! 5. Fill: every chunk is inserted into each table cell that its sphere bounds overlap,
//!    descending into next-level tables. This covers cases 3 and 4, plus the spill-over of
//!    spheres into neighbouring cells. A chunk that would cover too many cells goes onto the
//!    table's overflow list instead.
//! 6. Tables: entries sorted by (table, key), radix again, become cell lists of quantised
//!    reference blocks and bucketed hash tables.
//!
//! Every step is a pure function of the input, so the structure is the same for any thread count.

use super::bvh;
use super::levels::{self, Levels, MAX_DEPTH};
use super::refs::{self, Frame, RefBlock, MAX_LEAF, REFS};
use super::sort;
use super::table::{self, Bucket, SUBTABLE};
use super::{HashTree, Table};
use crate::geom::{per_axis, Aabb};
use crate::store::{Input, LevelRule, PhotonBlocks, StoreParams};
use glam::Vec3;
use rayon::prelude::*;

const NONE: u32 = u32::MAX;

/// A kd node at a table's depth gets a next-level table only if its subtree has at least this
/// many leaves; smaller ones are cheaper listed in their cell than probed a second time.
const SUBTABLE_MIN_LEAVES: u32 = 32;

/// Kd nodes of at least this many photons split their halves as parallel tasks.
const PARALLEL_SPLIT: usize = 1 << 16;

#[cfg_attr(test, derive(Debug, PartialEq))]
struct KdNode {
    depth: u8,
    start: u32,
    children: [u32; 2],
    /// First leaf id (a leaf node may be several chunks), or `NONE` for an inner node.
    leaf: u32,
    /// The first leaf of the subtree: its leaves are `first_leaf .. first_leaf + leaves`.
    first_leaf: u32,
    /// Leaves (chunks) in this subtree.
    leaves: u32,
    /// Photons in this subtree.
    photons: u32,
    /// Nodes in this subtree, itself included: nodes are in depth-first order (a node, then
    /// its low subtree, then its high one), so a subtree is the nodes `id .. id + nodes`.
    nodes: u32,
}

struct Kd<'a> {
    keys: &'a [u64],
    leaf_size: usize,
    nodes: Vec<KdNode>,
    leaves: Vec<(u32, u32)>,
    max_depth: usize,
    /// Nodes of at least this many photons split their halves in parallel.
    parallel_split: usize,
}

impl<'a> Kd<'a> {
    fn split(&mut self, start: usize, end: usize, depth: usize) -> u32 {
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
        let mid = start + self.keys[start..end].partition_point(|k| k & bit == 0);
        let before = self.leaves.len();
        if len >= self.parallel_split && mid > start && end > mid {
            // Both halves as parallel tasks, appended in the order the serial recursion
            // would have made them: the same tree for any thread count.
            let sub = |s: usize, e: usize| {
                let mut kd = self.empty();
                kd.split(s, e, depth + 1);
                kd
            };
            let (low, high) = rayon::join(|| sub(start, mid), || sub(mid, end));
            self.nodes[id as usize].children = [self.append(low), self.append(high)];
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

    /// A tree with the same keys and parameters and no nodes yet.
    fn empty(&self) -> Kd<'a> {
        Kd {
            nodes: Vec::new(),
            leaves: Vec::new(),
            max_depth: 0,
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
        node0
    }
}

/// Kd nodes per task when a subtree's depth counters are counted in parallel.
const PARALLEL_COUNT: usize = 1 << 14;

/// Counters per depth below a node, of the nodes of its subtree.
struct DepthHistogram {
    nodes: Vec<u64>,
    /// Chunks of the leaves at each depth.
    leaves: Vec<u64>,
    leaf_nodes: Vec<u64>,
}

impl DepthHistogram {
    fn zero() -> DepthHistogram {
        DepthHistogram {
            nodes: vec![0; MAX_DEPTH + 1],
            leaves: vec![0; MAX_DEPTH + 1],
            leaf_nodes: vec![0; MAX_DEPTH + 1],
        }
    }

    /// The counters of `nodes`, at depths relative to `top`.
    fn of(nodes: &[KdNode], top: usize) -> DepthHistogram {
        let mut h = DepthHistogram::zero();
        for nd in nodes {
            let d = nd.depth as usize - top;
            h.nodes[d] += 1;
            if nd.leaf != NONE {
                h.leaves[d] += nd.leaves as u64;
                h.leaf_nodes[d] += 1;
            }
        }
        h
    }

    fn sum(mut self, other: DepthHistogram) -> DepthHistogram {
        let add = |a: &mut Vec<u64>, b: &[u64]| a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        add(&mut self.nodes, &other.nodes);
        add(&mut self.leaves, &other.leaves);
        add(&mut self.leaf_nodes, &other.leaf_nodes);
        self
    }
}

/// Kd nodes of at least this many nodes in their subtree get their bounds as parallel tasks.
const PARALLEL_BOUNDS: u32 = 1 << 14;

/// The sphere bounds of every node of the subtree `nodes` (its root first, in depth-first
/// order; the root is node `base` of the tree) into `out`, from the bounds of the chunks,
/// `leaves`. Large subtrees split into their two children's as parallel tasks; below that,
/// one pass from the last node back (children follow their parent).
fn subtree_bounds(nodes: &[KdNode], base: u32, leaves: &[Aabb], out: &mut [Aabb]) {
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

/// A table while it is being planned.
struct Plan {
    depth: usize,
    level: u8,
    origin: [u32; 3],
    delta: [u8; 3],
    /// (local key, table) of the cells that are next-level tables, sorted by key.
    subs: Vec<(u32, u32)>,
}

impl Plan {
    fn scale(&self, levels: &Levels) -> [f32; 3] {
        levels.bits[self.depth].map(|b| (1u32 << b) as f32)
    }

    /// The quantisation frame of the cell with local `key` (as the query forms it).
    fn cell_frame(&self, levels: &Levels, key: u32) -> Frame {
        let d = self.delta.map(u32::from);
        let local = [
            key & ((1 << d[0]) - 1),
            (key >> d[0]) & ((1 << d[1]) - 1),
            key >> (d[0] + d[1]),
        ];
        Frame {
            scale: self.scale(levels),
            origin: per_axis(|a| (self.origin[a] + local[a]) as f32),
            inv_cells: [1.0; 3],
        }
    }

    /// The quantisation frame of the whole table (for its overflow list).
    fn table_frame(&self, levels: &Levels) -> Frame {
        Frame {
            scale: self.scale(levels),
            origin: self.origin.map(|o| o as f32),
            inv_cells: self.delta.map(|d| 1.0 / ((1u32 << d) as f32)),
        }
    }

    fn key(&self, cell: [u32; 3]) -> u32 {
        let l = per_axis(|a| cell[a] - self.origin[a]);
        l[0] | l[1] << self.delta[0] | l[2] << (self.delta[0] + self.delta[1])
    }
}

struct Planner<'a> {
    kd: &'a Kd<'a>,
    /// Sphere bounds of every leaf as cells of the deepest level.
    leaf_cells: &'a [DeepBox],
    levels: &'a Levels,
    params: &'a StoreParams,
    plans: Vec<Plan>,
}

impl Planner<'_> {
    /// Plans the table for kd node `node` (an inner node, or the root) and its subtables.
    #[allow(clippy::needless_range_loop)] // the relative depth indexes and computes
    fn plan(&mut self, node: u32, level: u8) -> u32 {
        let top = &self.kd.nodes[node as usize];
        let dn = top.depth as usize;
        // Counters per relative depth in this subtree (a range of nodes, counted in parallel
        // when large), and its chunks (consecutive too).
        let subtree = &self.kd.nodes[node as usize..(node + top.nodes) as usize];
        let DepthHistogram {
            nodes: nodes_at,
            leaves: leaves_at,
            leaf_nodes: leaf_nodes_at,
        } = if subtree.len() >= PARALLEL_COUNT {
            subtree
                .par_chunks(PARALLEL_COUNT)
                .map(|c| DepthHistogram::of(c, dn))
                .reduce(DepthHistogram::zero, DepthHistogram::sum)
        } else {
            DepthHistogram::of(subtree, dn)
        };
        let subtree_leaves = top.first_leaf..top.first_leaf + top.leaves;
        // Every `stride`-th chunk, in the order of a depth-first walk that takes the high child
        // first: leaf nodes from the last back, each one's chunks in order.
        let sample = |stride: usize| -> Vec<u32> {
            subtree
                .iter()
                .rev()
                .filter(|nd| nd.leaf != NONE)
                .flat_map(|nd| nd.leaf..nd.leaf + nd.leaves)
                .step_by(stride)
                .collect()
        };
        let deepest = leaves_at.iter().rposition(|&c| c > 0).unwrap_or(0);
        let max_rel = (self.params.max_table_depth as usize)
            .min(deepest)
            .min(MAX_DEPTH - dn);
        let origin_cell = self.levels.node_cell(self.kd.keys[top.start as usize], dn);
        // Cell references the subtree's leaves would need `rel` levels down, and how many of
        // them would go to the overflow list instead.
        let refs_at = |rel: usize, chunks: &[u32]| -> (u64, u64) {
            let delta = self.levels.delta(dn, dn + rel);
            let origin = per_axis(|a| origin_cell[a] << delta[a]);
            chunks
                .iter()
                .map(|&l| {
                    let c = covered_range(
                        self.levels,
                        self.leaf_cells[l as usize],
                        dn + rel,
                        origin,
                        delta,
                    )
                    .map_or(0, |r| r.1);
                    if c > self.params.overflow_cells as u64 {
                        (0, 1)
                    } else {
                        (c, 0)
                    }
                })
                .fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
        };
        let best = match self.params.level_rule {
            LevelRule::Paper => {
                let budget = self.params.table_entry_budget as f64 * subtree_leaves.len() as f64;
                let all: Vec<u32> = subtree_leaves.collect();
                levels::paper_rule(&leaves_at, max_rel, |rel| {
                    let (r, o) = refs_at(rel, &all);
                    (r + o) as f64 <= budget
                })
            }
            LevelRule::CostModel => {
                // A sample of the chunks is enough for the counters of a large subtree.
                let stride = (subtree_leaves.len() / 1024).max(1);
                let chunks = sample(stride);
                let counters = |rel: usize| {
                    let (r, o) = refs_at(rel, &chunks);
                    levels::DepthCounters {
                        nodes: nodes_at[rel],
                        leaf_nodes: leaf_nodes_at[rel],
                        refs: (r * stride as u64) as f64,
                        overflow: (o * stride as u64) as f64,
                    }
                };
                levels::cost_model(counters, top.photons as u64, max_rel)
            }
        };
        let depth = dn + best;
        let delta = self.levels.delta(dn, depth);
        let origin = per_axis(|a| origin_cell[a] << delta[a]);
        let id = self.plans.len() as u32;
        self.plans.push(Plan {
            depth,
            level,
            origin,
            delta,
            subs: Vec::new(),
        });
        if level as u32 + 1 < self.params.max_table_levels {
            // Inner nodes at the table's depth become next-level tables.
            let mut frontier = vec![node];
            let mut inner = Vec::new();
            while let Some(i) = frontier.pop() {
                let nd = &self.kd.nodes[i as usize];
                if nd.leaf != NONE {
                    continue;
                }
                if nd.depth as usize == depth {
                    if nd.leaves >= SUBTABLE_MIN_LEAVES {
                        inner.push(i);
                    }
                } else {
                    frontier.extend(nd.children.iter().copied().filter(|&c| c != NONE));
                }
            }
            // The subtables are planned as parallel tasks, each into its own list, appended
            // in the order the serial recursion would have made them.
            let planned: Vec<Vec<Plan>> = inner
                .par_iter()
                .map(|&i| {
                    let mut sub = Planner {
                        plans: Vec::new(),
                        ..*self
                    };
                    sub.plan(i, level + 1);
                    sub.plans
                })
                .collect();
            let mut subs = Vec::with_capacity(inner.len());
            for (&i, plans) in inner.iter().zip(planned) {
                let cell = self.levels.node_cell(
                    self.kd.keys[self.kd.nodes[i as usize].start as usize],
                    depth,
                );
                let key = self.plans[id as usize].key(cell);
                let first = self.plans.len() as u32;
                self.plans.extend(plans.into_iter().map(|mut p| {
                    p.subs.iter_mut().for_each(|s| s.1 += first);
                    p
                }));
                subs.push((key, first));
            }
            subs.sort_unstable();
            self.plans[id as usize].subs = subs;
        }
        id
    }
}

/// A box as the cells of its corners at the deepest level ([`Levels::deep_cell`]): the cells
/// at every depth the planning and the fill ask for are shifts of them.
type DeepBox = ([u64; 3], [u64; 3]);

/// The cell range, per axis, of the table at `depth` (local region `origin`, `2^delta` cells per
/// axis) that the box `b` overlaps, and the number of cells in it; `None` if none.
fn covered_range(
    levels: &Levels,
    b: DeepBox,
    depth: usize,
    origin: [u32; 3],
    delta: [u8; 3],
) -> Option<([(u32, u32); 3], u64)> {
    let lo = levels.cell_of_deep(b.0, depth);
    let hi = levels.cell_of_deep(b.1, depth);
    let mut range = [(0u32, 0u32); 3];
    let mut count = 1u64;
    for a in 0..3 {
        let first = lo[a].max(origin[a]);
        let last = hi[a].min(origin[a] + ((1u32 << delta[a]) - 1));
        if first > last {
            return None;
        }
        range[a] = (first, last);
        count *= (last - first + 1) as u64;
    }
    Some((range, count))
}

/// Writes the leaves into `out`, `REFS` to a block (the last one padded with empty lanes):
/// `out` holds `ceil(leaves / REFS)` empty blocks.
fn fill_blocks(
    out: &mut [RefBlock],
    frame: &Frame,
    leaf_u: &[(Vec3, Vec3)],
    refs: &[u32],
    ids: impl Iterator<Item = u32>,
) {
    for (k, id) in ids.enumerate() {
        let (lo, hi) = leaf_u[id as usize];
        out[k / REFS].set(k % REFS, refs[id as usize], frame, lo, hi);
    }
}

/// Where one leaf goes: cell entries `(table << 32 | key, leaf)` and overflow entries
/// `(table, leaf)`.
#[derive(Default)]
struct Placement {
    cells: Vec<(u64, u32)>,
    overflow: Vec<(u32, u32)>,
}

/// Inserts chunks into the planned tables.
struct Filler<'a> {
    plans: &'a [Plan],
    levels: &'a Levels,
    overflow_cells: u64,
}

impl Filler<'_> {
    /// Inserts chunk `leaf` (sphere bounds `b`) into table `t`, descending into its next-level
    /// tables.
    fn place(&self, t: u32, b: DeepBox, leaf: u32, out: &mut Placement) {
        let plan = &self.plans[t as usize];
        let Some((range, count)) =
            covered_range(self.levels, b, plan.depth, plan.origin, plan.delta)
        else {
            return;
        };
        if count > self.overflow_cells {
            out.overflow.push((t, leaf));
            return;
        }
        for z in range[2].0..=range[2].1 {
            for y in range[1].0..=range[1].1 {
                for x in range[0].0..=range[0].1 {
                    let key = plan.key([x, y, z]);
                    match plan.subs.binary_search_by_key(&key, |s| s.0) {
                        Ok(i) => self.place(plan.subs[i].1, b, leaf, out),
                        Err(_) => out.cells.push(((t as u64) << 32 | key as u64, leaf)),
                    }
                }
            }
        }
    }
}

pub(super) fn build(input: &Input, params: &StoreParams) -> HashTree {
    let n = input.centers.len();
    let levels = Levels::new(if n > 0 {
        &input.bounds
    } else {
        &Aabb {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        }
    });
    let mut tree = HashTree {
        levels,
        bounds: input.bounds,
        tables: Vec::new(),
        buckets: Vec::new(),
        long_lists: Vec::new(),
        blocks: Vec::new(),
        wide: Vec::new(),
        guard: crate::store::SegmentGuard::new(&input.bounds),
        leaves: 0,
        photons: PhotonBlocks::default(),
        max_depth: 0,
    };
    if n == 0 {
        return tree;
    }
    let levels = &tree.levels;

    // 2. Split paths, sorted; the kd-tree over them.
    let mut keyed: Vec<(u64, u32)> = (0..n as u32)
        .into_par_iter()
        .map(|i| (levels.path_key(input.center(i as usize)), i))
        .collect();
    sort::sort_pairs(&mut keyed, |k| k);
    let (keys, order): (Vec<u64>, Vec<u32>) = keyed.par_iter().copied().unzip();
    drop(keyed);
    let mut kd = Kd {
        keys: &keys,
        leaf_size: params.leaf_size as usize,
        nodes: Vec::new(),
        leaves: Vec::new(),
        max_depth: 0,
        parallel_split: PARALLEL_SPLIT,
    };
    kd.split(0, n, 0);
    // The photons in split-path order, gathered once in parallel: every later pass over them
    // reads consecutive memory instead of jumping through `order`.
    let gathered: Vec<([f32; 3], f32)> = order
        .par_iter()
        .map(|&i| (input.centers[i as usize], input.radii[i as usize]))
        .collect();
    let (photons, first_slots) = PhotonBlocks::from_gathered(&gathered, &order, &kd.leaves);
    let packed: Vec<u32> = kd
        .leaves
        .iter()
        .zip(&first_slots)
        .map(|(&(_, len), &b)| refs::pack(b, len))
        .collect();

    // 3. Chunk sphere bounds, relative to the root cell's corner `levels.min`: differences of
    // nearby f32 coordinates are exact or round by an ulp of the extent, so the bounds stay as
    // tight far from the origin as at it (in world coordinates they would round to the ulps
    // of the coordinates, which can exceed the radii). Grown by the margin, rounded outwards.
    let leaves: Vec<Aabb> = kd
        .leaves
        .par_iter()
        .map(|&(start, len)| {
            let balls = gathered[start as usize..(start + len) as usize]
                .iter()
                .map(|&(c, r)| (Vec3::from(c) - levels.min, r));
            Aabb::inflated_sphere_bounds_union(balls, input.margin)
        })
        .collect();
    drop(gathered);

    // 3b. The segment index: kd node bounds (children come after their parent), collapsed.
    let mut node_bounds = vec![Aabb::EMPTY; kd.nodes.len()];
    subtree_bounds(&kd.nodes, 0, &leaves, &mut node_bounds);
    let children = |i: u32| {
        let nd = &kd.nodes[i as usize];
        (nd.leaf == NONE).then(|| nd.children.map(|c| (c != NONE).then_some(c)))
    };
    let chunks = |i: u32| {
        let nd = &kd.nodes[i as usize];
        (nd.first_leaf, nd.leaves)
    };
    let wide_nodes = bvh::build(
        &bvh::KdView {
            children: &children,
            chunks: &chunks,
            node_bounds: &node_bounds,
            chunk_bounds: &leaves,
            chunk_refs: &packed,
        },
        0,
    );
    drop(node_bounds);

    // 4. Which depths get tables.
    let leaf_u: Vec<(Vec3, Vec3)> = leaves
        .par_iter()
        .map(|l| (levels.normalise_local(l.min), levels.normalise_local(l.max)))
        .collect();
    let leaf_cells: Vec<DeepBox> = leaf_u
        .par_iter()
        .map(|&(lo, hi)| (levels.deep_cell(lo), levels.deep_cell(hi)))
        .collect();
    let mut planner = Planner {
        kd: &kd,
        leaf_cells: &leaf_cells,
        levels,
        params,
        plans: Vec::new(),
    };
    planner.plan(0, 0);
    let plans = planner.plans;

    // 5. Every leaf into every cell its sphere bounds overlap.
    let filler = Filler {
        plans: &plans,
        levels,
        overflow_cells: params.overflow_cells as u64,
    };
    let placements: Vec<Placement> = leaf_cells
        .par_chunks(1024)
        .enumerate()
        .map(|(chunk, bounds)| {
            let mut out = Placement::default();
            for (k, &b) in bounds.iter().enumerate() {
                filler.place(0, b, (chunk * 1024 + k) as u32, &mut out);
            }
            out
        })
        .collect();
    // All cell entries in leaf order, copied in parallel: tens of megabytes at 1M photons.
    let total = placements.iter().map(|p| p.cells.len()).sum();
    let mut cells: Vec<(u64, u32)> = (0..total).into_par_iter().map(|_| (0, 0)).collect();
    sort::split_lengths(&mut cells, placements.iter().map(|p| p.cells.len()))
        .into_par_iter()
        .zip(&placements)
        .for_each(|(part, p)| part.copy_from_slice(&p.cells));
    let mut overflow: Vec<(u32, u32)> = placements
        .iter()
        .flat_map(|p| p.overflow.iter().copied())
        .collect();
    drop(placements);
    // By (table, key), stably: a cell's leaves stay in leaf order. Ranked by the position of
    // the cell among all tables' cells, so that the leading digit spreads over the root
    // table's cells too.
    let mut first_cell = Vec::with_capacity(plans.len());
    let mut cells_before = 0u64;
    for p in &plans {
        first_cell.push(cells_before);
        cells_before += 1u64 << p.delta.iter().map(|&d| d as u32).sum::<u32>();
    }
    sort::sort_pairs(&mut cells, |k| {
        first_cell[(k >> 32) as usize] + (k & 0xffff_ffff)
    });
    overflow.sort_unstable();

    // 6. Cell lists and overflow lists as runs of blocks, and the bucketed tables.
    let mut entries: Vec<Vec<(u32, u32)>> = plans
        .iter()
        .map(|p| p.subs.iter().map(|&(k, s)| (k, s | SUBTABLE)).collect())
        .collect();
    // Runs of one cell, and the first block of each: then every run fills its own blocks, in
    // parallel, in disjoint slices of the block list.
    let run_starts: Vec<usize> = (0..cells.len())
        .into_par_iter()
        .filter(|&k| k == 0 || cells[k].0 != cells[k - 1].0)
        .collect();
    let run_end = |r: usize| run_starts.get(r + 1).copied().unwrap_or(cells.len());
    let mut first_block = Vec::with_capacity(run_starts.len() + 1);
    let mut total = 0usize;
    for (r, &start) in run_starts.iter().enumerate() {
        first_block.push(total as u32);
        total += (run_end(r) - start).div_ceil(REFS);
    }
    first_block.push(total as u32);
    // Each table's overflow list follows the cell lists, table by table (`overflow` is
    // sorted by table), so that the block list is allocated once at its final size.
    let listed: Vec<&[(u32, u32)]> = (0..plans.len() as u32)
        .map(|t| {
            &overflow[overflow.partition_point(|o| o.0 < t)..overflow.partition_point(|o| o.0 <= t)]
        })
        .collect();
    let mut overflow_first = Vec::with_capacity(plans.len() + 1);
    let mut blocks_total = total;
    for l in &listed {
        overflow_first.push(blocks_total as u32);
        blocks_total += l.len().div_ceil(REFS);
    }
    overflow_first.push(blocks_total as u32);
    let mut blocks: Vec<RefBlock> = (0..blocks_total)
        .into_par_iter()
        .map(|_| RefBlock::EMPTY)
        .collect();
    let fill_run = |r: usize, out: &mut [RefBlock]| {
        let cell = cells[run_starts[r]].0;
        let frame = plans[(cell >> 32) as usize].cell_frame(levels, cell as u32);
        let leaves = cells[run_starts[r]..run_end(r)].iter().map(|c| c.1);
        fill_blocks(out, &frame, &leaf_u, &packed, leaves);
    };
    // Groups of runs of about 4096 blocks each.
    let run_blocks = |r: usize| (first_block[r + 1] - first_block[r]) as usize;
    let groups = sort::split_groups(&mut blocks[..total], run_starts.len(), run_blocks, 4096);
    groups.into_par_iter().for_each(|(first, end, group)| {
        let base = first_block[first];
        for r in first..end {
            let (a, b) = (first_block[r] - base, first_block[r + 1] - base);
            fill_run(r, &mut group[a as usize..b as usize]);
        }
    });
    let mut long_lists = Vec::new();
    for (r, &k) in run_starts.iter().enumerate() {
        let cell = cells[k].0;
        let (first, end) = (first_block[r], first_block[r + 1]);
        entries[(cell >> 32) as usize].push((
            cell as u32,
            table::cell_value(first, end - first, &mut long_lists),
        ));
    }
    for (t, plan) in plans.iter().enumerate() {
        let (first, end) = (overflow_first[t] as usize, overflow_first[t + 1] as usize);
        fill_blocks(
            &mut blocks[first..end],
            &plan.table_frame(levels),
            &leaf_u,
            &packed,
            listed[t].iter().map(|o| o.1),
        );
    }
    // The hash tables, each in its own slice of one bucket list, in parallel. A table's
    // entries are two sorted runs (its subtables, its cells): the stable sort merges them.
    let counts: Vec<usize> = entries
        .iter()
        .map(|e| table::bucket_count(e.len()))
        .collect();
    let mut buckets: Vec<Bucket> = (0..counts.iter().sum::<usize>())
        .into_par_iter()
        .map(|_| Bucket::EMPTY)
        .collect();
    sort::split_lengths(&mut buckets, counts.iter().copied())
        .into_par_iter()
        .zip(entries.par_iter_mut())
        .for_each(|(table, e)| {
            e.sort();
            table::insert_all(table, e);
        });
    let mut tables = Vec::with_capacity(plans.len());
    let mut start = 0;
    for (t, plan) in plans.iter().enumerate() {
        let bits = levels.bits[plan.depth];
        tables.push(Table {
            scale: bits.map(|b| (1u32 << b) as f32),
            max_cell: bits.map(|b| (1u32 << b) - 1),
            origin: plan.origin,
            span: plan.delta.map(|d| (1u32 << d) - 1),
            shift_y: plan.delta[0] as u32,
            shift_z: (plan.delta[0] + plan.delta[1]) as u32,
            bucket_start: start as u32,
            bucket_count: counts[t] as u32,
            overflow: (overflow_first[t], overflow_first[t + 1]),
            level: plan.level,
        });
        start += counts[t];
    }
    // The long lists grew by pushing: give back what doubling left unused.
    long_lists.shrink_to_fit();
    tree.max_depth = kd.max_depth as u32;
    tree.leaves = leaves.len();
    tree.photons = photons;
    tree.tables = tables;
    tree.buckets = buckets;
    tree.long_lists = long_lists;
    tree.blocks = blocks;
    tree.wide = wide_nodes;
    tree
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Split in parallel, the kd-tree is node for node the serial recursion's.
    #[test]
    fn the_parallel_split_builds_the_serial_tree() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut keys: Vec<u64> = (0..300_000)
            .map(|i| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                // Clusters, duplicates and a spread: uneven halves at every depth.
                match i % 5 {
                    0 => state & !0xffff_ffff,
                    1 => 42 << 40,
                    _ => state,
                }
            })
            .collect();
        keys.sort_unstable();
        let kd = |parallel_split: usize| {
            let mut kd = Kd {
                keys: &keys,
                leaf_size: 32,
                nodes: Vec::new(),
                leaves: Vec::new(),
                max_depth: 0,
                parallel_split,
            };
            kd.split(0, keys.len(), 0);
            kd
        };
        let (serial, parallel) = (kd(usize::MAX), kd(1000));
        assert_eq!(serial.nodes, parallel.nodes);
        assert_eq!(serial.leaves, parallel.leaves);
        assert_eq!(serial.max_depth, parallel.max_depth);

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
