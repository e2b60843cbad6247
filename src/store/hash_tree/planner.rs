//! Which depths of the kd-tree get hash tables (step 4 of [`super::build`]): for a table's kd
//! node, counters per depth of its subtree (kd nodes, leaves, and the cell references its
//! chunks' sphere bounds would need there) go to the level rule, and inner nodes at the chosen
//! depth with enough chunks get next-level tables, planned as parallel tasks.

use super::kd::{Kd, KdNode, NONE};
use super::levels::{self, Levels, MAX_DEPTH};
use super::refs::Frame;
use crate::geom::per_axis;
use crate::store::{LevelRule, StoreParams};
use rayon::prelude::*;
use wide::u32x8;

/// A kd node at a table's depth gets a next-level table only if its subtree has at least this
/// many leaves; smaller ones are cheaper listed in their cell than probed a second time. Under
/// the cost model a larger one gets it only where the model finds it cheaper than its list.
const SUBTABLE_MIN_LEAVES: u32 = 32;
/// A table may lie over the cell of a node below its own that holds all but this share of its
/// own node's photons.
const FRAME_SHARE: u32 = 32;

/// Kd nodes per task when a subtree's depth counters are counted in parallel.
const PARALLEL_COUNT: usize = 1 << 14;

/// Counters per depth below a node, of the nodes of its subtree.
struct DepthHistogram {
    nodes: [u64; MAX_DEPTH + 1],
    /// Chunks of the leaves at each depth.
    leaves: [u64; MAX_DEPTH + 1],
    leaf_nodes: [u64; MAX_DEPTH + 1],
}

impl DepthHistogram {
    fn zero() -> DepthHistogram {
        DepthHistogram {
            nodes: [0; MAX_DEPTH + 1],
            leaves: [0; MAX_DEPTH + 1],
            leaf_nodes: [0; MAX_DEPTH + 1],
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

    /// The deepest relative depth with leaves.
    fn deepest(&self) -> usize {
        self.leaves.iter().rposition(|&c| c > 0).unwrap_or(0)
    }

    fn sum(mut self, other: DepthHistogram) -> DepthHistogram {
        let add = |a: &mut [u64], b: &[u64]| a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        add(&mut self.nodes, &other.nodes);
        add(&mut self.leaves, &other.leaves);
        add(&mut self.leaf_nodes, &other.leaf_nodes);
        self
    }
}

/// A table while it is being planned.
#[derive(PartialEq)]
pub(super) struct Plan {
    pub(super) depth: usize,
    pub(super) level: u8,
    pub(super) origin: [u32; 3],
    pub(super) delta: [u8; 3],
    /// (local key, table) of the cells that are next-level tables, sorted by key.
    pub(super) subs: Vec<(u32, u32)>,
}

impl Plan {
    pub(super) fn scale(&self, levels: &Levels) -> [f32; 3] {
        levels.bits[self.depth].map(|b| (1u32 << b) as f32)
    }

    /// The quantisation frame of the cell with local `key` (as the query forms it).
    pub(super) fn cell_frame(&self, levels: &Levels, key: u32) -> Frame {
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
    pub(super) fn table_frame(&self, levels: &Levels) -> Frame {
        Frame {
            scale: self.scale(levels),
            origin: self.origin.map(|o| o as f32),
            inv_cells: self.delta.map(|d| 1.0 / ((1u32 << d) as f32)),
        }
    }

    /// Cells of the table (`2^delta` per axis).
    pub(super) fn cells(&self) -> u64 {
        1 << self.delta.iter().map(|&d| d as u32).sum::<u32>()
    }

    /// Where a local cell's y and z go in its key: `x | y << shifts[0] | z << shifts[1]`.
    pub(super) fn key_shifts(&self) -> [u32; 2] {
        [self.delta[0] as u32, (self.delta[0] + self.delta[1]) as u32]
    }

    pub(super) fn key(&self, cell: [u32; 3]) -> u32 {
        let l = per_axis(|a| cell[a] - self.origin[a]);
        let [y, z] = self.key_shifts();
        l[0] | l[1] << y | l[2] << z
    }
}

pub(super) struct Planner<'a> {
    pub(super) kd: &'a Kd<'a>,
    /// Sphere bounds of every leaf as cells of the deepest level.
    pub(super) leaf_cells: &'a [DeepBox],
    pub(super) levels: &'a Levels,
    pub(super) params: &'a StoreParams,
    /// The cost model's weights for the whole store.
    pub(super) weights: levels::CostWeights,
    /// Bytes per photon the cost model may still give this node's tables.
    pub(super) bytes_cap: f64,
    pub(super) plans: Vec<Plan>,
}

impl Planner<'_> {
    /// The node whose cell a table for `node` lies over: `node`, or the first node below it
    /// that splits its photons, found by following the child that holds all but a
    /// `FRAME_SHARE`-th of `node`'s photons (and stopping above a leaf). Each step halves the
    /// cell, so a table over the end of such a chain reaches as many levels below the photons'
    /// own extent as `max_table_depth` allows, however far above it the chain starts: in a
    /// room inside bounds that 1% of distant photons make 1000 times larger, the room's cell
    /// in the root table is the top of a chain of about 20 levels, each with a few distant
    /// photons beside the room, and a table over the chain's top spent its levels on cells
    /// that the room filled alone. The table still answers for the whole of `node`'s cell:
    /// queries and chunks outside the smaller region go to its nearest cells
    /// ([`super::fill`] clamps the chunks' cells as the queries clamp theirs).
    fn frame_node(&self, mut node: u32) -> u32 {
        // All but a share of the photons of `node` itself, not of each step's node: a slow
        // fall in density (a focus with a wide halo) sheds a little at every step, and the
        // chunks shed lie outside the smaller region, in its border cells' lists.
        let all = self.kd.nodes[node as usize].photons;
        let keep = all - all / FRAME_SHARE;
        loop {
            let nd = &self.kd.nodes[node as usize];
            if nd.leaf != NONE {
                return node;
            }
            let photons = |c: u32| {
                if c == NONE {
                    0
                } else {
                    self.kd.nodes[c as usize].photons
                }
            };
            let [a, b] = nd.children;
            let big = if photons(a) >= photons(b) { a } else { b };
            if photons(big) < keep || self.kd.nodes[big as usize].leaf != NONE {
                return node;
            }
            node = big;
        }
    }

    /// Counters per relative depth in the subtree of `node` (a range of nodes, counted in
    /// parallel when large).
    fn histogram(&self, node: u32) -> DepthHistogram {
        let top = &self.kd.nodes[node as usize];
        let subtree = &self.kd.nodes[node as usize..(node + top.nodes) as usize];
        if subtree.len() >= PARALLEL_COUNT {
            subtree
                .par_chunks(PARALLEL_COUNT)
                .map(|c| DepthHistogram::of(c, top.depth as usize))
                .reduce(DepthHistogram::zero, DepthHistogram::sum)
        } else {
            DepthHistogram::of(subtree, top.depth as usize)
        }
    }

    /// Plans the table for kd node `node` (an inner node, or the root) and its subtables; returns
    /// its index and, under the cost model, its cost for a query that reaches it (infinite
    /// under the paper's rule, which does not weigh costs).
    #[allow(clippy::needless_range_loop)] // the relative depth indexes and computes
    pub(super) fn plan(&mut self, mut node: u32, level: u8) -> (u32, f64) {
        let mut histogram = self.histogram(node);
        // Where its leaves lie deeper than a table may reach, a next-level table lies over
        // the cell of the node below that splits the photons (see [`Planner::frame_node`]).
        // The root table keeps the whole root cell: its next-level tables reach further down
        // where the photons crowd.
        if level > 0 && histogram.deepest() > self.params.max_table_depth as usize {
            let frame = self.frame_node(node);
            if frame != node {
                node = frame;
                histogram = self.histogram(node);
            }
        }
        let top = &self.kd.nodes[node as usize];
        let dn = top.depth as usize;
        let deepest = histogram.deepest();
        let DepthHistogram {
            nodes: nodes_at,
            leaves: leaves_at,
            leaf_nodes: leaf_nodes_at,
        } = histogram;
        let subtree_leaves = top.first_leaf..top.first_leaf + top.leaves;
        // Every `stride`-th chunk of the subtree (its chunks are consecutive).
        let sample =
            |stride: usize| -> Vec<u32> { subtree_leaves.clone().step_by(stride).collect() };
        let max_rel = (self.params.max_table_depth as usize)
            .min(deepest)
            .min(MAX_DEPTH - dn);
        let origin_cell = self.levels.node_cell(self.kd.key(top.start), dn);
        // Cell references the subtree's leaves would need `rel` levels down, and how many of
        // them would go to the overflow list instead.
        let refs_at = |chunks: &[u32]| {
            refs_by_depth(
                self.levels,
                chunks.iter().map(|&l| self.leaf_cells[l as usize]),
                (dn, max_rel),
                origin_cell,
                self.params.overflow_cells as u64,
            )
        };
        let (best, cost, bytes) = match self.params.level_rule {
            LevelRule::Paper => {
                let budget = self.params.table_entry_budget as f64 * subtree_leaves.len() as f64;
                let all: Vec<u32> = subtree_leaves.collect();
                let refs = refs_at(&all);
                let rel = levels::paper_rule(&leaves_at, max_rel, |rel| {
                    let (r, o) = refs[rel - 1];
                    (r + o) as f64 <= budget
                });
                (rel, f64::INFINITY, 0.0)
            }
            LevelRule::CostModel => {
                // A sample of the chunks is enough for the counters of a large subtree.
                let stride = (subtree_leaves.len() / 1024).max(1);
                let refs = refs_at(&sample(stride));
                let counters = |rel: usize| {
                    let (r, o) = refs[rel - 1];
                    levels::DepthCounters {
                        nodes: nodes_at[rel],
                        leaf_nodes: leaf_nodes_at[rel],
                        refs: (r * stride as u64) as f64,
                        overflow: (o * stride as u64) as f64,
                    }
                };
                let choice = levels::cost_model(
                    counters,
                    top.photons as u64,
                    max_rel,
                    self.weights,
                    self.bytes_cap,
                );
                (choice.rel, choice.cost, choice.bytes)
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
        // Below the root, a table gets next-level tables only where its leaves lie deeper
        // than it may reach (the photons' spacing changes by more than `max_table_depth`
        // levels across it, as on open ground from a camera's feet to the horizon). Elsewhere
        // a third level found cheaper is the model's error: it does not count the chunks from
        // beyond a node that reach into its table, which grow as the tables shrink (on
        // `wide-radii` the first fill overshot the memory cap and was filled again).
        let may_nest = level == 0 || deepest > self.params.max_table_depth as usize;
        if may_nest && level as u32 + 1 < self.params.max_table_levels {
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
            // Under the cost model, a node keeps its table only where a query in its cell pays
            // less for the second probe and the finer lists than for the node's chunks listed.
            let planned: Vec<Option<Vec<Plan>>> = inner
                .par_iter()
                .map(|&i| {
                    let nd = &self.kd.nodes[i as usize];
                    let listed = match self.params.level_rule {
                        LevelRule::Paper => None,
                        LevelRule::CostModel => Some(levels::listed_cost(
                            nd.leaves as u64,
                            nd.photons as u64,
                            self.weights,
                        )),
                    };
                    // No table could cost less (most of a 1M-photon room's candidates): the
                    // same choice as planning it, without the planning.
                    if listed.is_some_and(|l| l <= levels::least_table_cost(self.weights)) {
                        return None;
                    }
                    let mut sub = Planner {
                        plans: Vec::new(),
                        bytes_cap: (self.bytes_cap - bytes).max(0.0),
                        ..*self
                    };
                    let (_, cost) = sub.plan(i, level + 1);
                    listed.is_none_or(|l| cost < l).then_some(sub.plans)
                })
                .collect();
            let mut subs = Vec::with_capacity(inner.len());
            for (&i, plans) in inner.iter().zip(planned) {
                let Some(plans) = plans else { continue };
                let cell = self
                    .levels
                    .node_cell(self.kd.key(self.kd.nodes[i as usize].start), depth);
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
        (id, cost)
    }
}

/// For each `rel` in `1..=max_rel` (at index `rel - 1`), the cell references that boxes would need in a table
/// `rel` levels below a kd node at depth `dn` with cell `origin_cell`, and how many boxes would
/// go to its overflow list instead (covering more than `overflow_cells` cells): the counts of
/// `covered_range`, found one axis at a time, since one depth further down only the axis
/// split there changes. Eight boxes at a time (cells fit in 24 bits).
pub(super) fn refs_by_depth(
    levels: &Levels,
    boxes: impl Iterator<Item = DeepBox>,
    (dn, max_rel): (usize, usize),
    origin_cell: [u32; 3],
    overflow_cells: u64,
) -> Vec<(u64, u64)> {
    let full = levels.bits[MAX_DEPTH];
    let mut out = vec![(0u64, 0u64); max_rel];
    if max_rel == 0 {
        return out;
    }
    // Per depth and axis: the shift from the deepest cells to the depth's, its last cell, and
    // the node's region there (first and last cell).
    let frame = |a: usize, d: usize| -> [u32; 4] {
        let bits = levels.bits[d][a] as u32;
        let delta = bits - levels.bits[dn][a] as u32;
        let region = origin_cell[a] << delta;
        [
            full[a] as u32 - bits,
            (1 << bits) - 1,
            region,
            region + (1 << delta) - 1,
        ]
    };
    // A count is at most the table's cells, 2^rel with rel <= 30: it fits in 32 bits.
    debug_assert!(max_rel <= 30);
    let ovf = u32x8::splat(overflow_cells.min(u32::MAX as u64) as u32);
    let cells_along = |lo: u32x8, hi: u32x8, [shift, last_cell, region, region_end]: [u32; 4]| {
        let lo = (lo >> shift)
            .min(u32x8::splat(last_cell))
            .max(u32x8::splat(region));
        let hi = (hi >> shift)
            .min(u32x8::splat(last_cell))
            .min(u32x8::splat(region_end));
        lo.cmp_gt(hi).blend(u32x8::ZERO, hi - lo + u32x8::ONE)
    };
    let frames: Vec<[[u32; 4]; 3]> = (1..=max_rel)
        .map(|rel| per_axis(|a| frame(a, dn + rel)))
        .collect();
    let mut boxes = boxes.peekable();
    while boxes.peek().is_some() {
        let (mut lo, mut hi) = ([[0u32; 8]; 3], [[0u32; 8]; 3]);
        let mut used = [0u32; 8];
        for (k, b) in boxes.by_ref().take(8).enumerate() {
            for a in 0..3 {
                lo[a][k] = b.0[a] as u32;
                hi[a][k] = b.1[a] as u32;
            }
            used[k] = u32::MAX;
        }
        let (lo, hi, used) = (lo.map(u32x8::from), hi.map(u32x8::from), u32x8::from(used));
        let mut along = per_axis(|a| cells_along(lo[a], hi[a], frames[0][a]));
        for (i, slot) in out.iter_mut().enumerate() {
            let d = dn + 1 + i;
            let a = levels.axis[d - 1] as usize;
            if i > 0 && a < 3 {
                along[a] = cells_along(lo[a], hi[a], frames[i][a]);
            }
            let count = along[0] * along[1] * along[2];
            let over = count.cmp_gt(ovf) & used;
            let listed = count & !over & used;
            slot.0 += listed.to_array().iter().map(|&c| c as u64).sum::<u64>();
            slot.1 += over.to_array().iter().filter(|&&o| o != 0).count() as u64;
        }
    }
    out
}

/// A box as the cells of its corners at the deepest level ([`Levels::deep_cell`]): the cells
/// at every depth the planning and the fill ask for are shifts of them.
pub(super) type DeepBox = ([u64; 3], [u64; 3]);

/// The cell range, per axis, of the table at `depth` (local region `origin`, `2^delta` cells per
/// axis) that the box `b` overlaps, and the number of cells in it; `None` if none. (The fill
/// uses the same clamps, precomputed per table: `build::Region`.)
#[cfg(test)]
pub(super) fn covered_range(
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Aabb;
    use glam::Vec3;

    /// The counts found one axis at a time are [`covered_range`]'s at every depth, for nodes
    /// at any depth and boxes inside, across and outside their region, small and huge.
    #[test]
    fn references_by_depth_are_the_covered_ranges() {
        let levels = Levels::new(&Aabb {
            min: Vec3::new(-3.0, 0.0, 10.0),
            max: Vec3::new(5.0, 0.5, 12.0),
        });
        let mut next = crate::test_rng::xorshift(0x9e37_79b9_7f4a_7c15);
        let full = levels.bits[MAX_DEPTH];
        for _ in 0..200 {
            let dn = (next() % 20) as usize;
            let max_rel = ((next() % 24) as usize).min(MAX_DEPTH - dn);
            let mut inside = [0u64; 3];
            for a in 0..3 {
                inside[a] = next() % (1u64 << full[a]);
            }
            let origin_cell = levels.cell_of_deep(inside, dn);
            let boxes: Vec<DeepBox> = (0..50)
                .map(|_| {
                    let (mut lo, mut hi) = ([0u64; 3], [0u64; 3]);
                    for a in 0..3 {
                        let spread = 1u64 << (next() % (full[a] as u64 + 1));
                        lo[a] = inside[a].saturating_sub(next() % spread);
                        let spread = 1u64 << (next() % (full[a] as u64 + 1));
                        hi[a] = (lo[a] + next() % spread).min((1u64 << full[a]) - 1);
                    }
                    (lo, hi)
                })
                .collect();
            let overflow = match next() % 4 {
                0 => u32::MAX as u64,
                _ => next() % 64,
            };
            let got = refs_by_depth(
                &levels,
                boxes.iter().copied(),
                (dn, max_rel),
                origin_cell,
                overflow,
            );
            assert_eq!(got.len(), max_rel);
            for (rel, &got) in (1..).zip(&got) {
                let delta = levels.delta(dn, dn + rel);
                let origin = per_axis(|a| origin_cell[a] << delta[a]);
                let mut want = (0, 0);
                for &b in &boxes {
                    let c = covered_range(&levels, b, dn + rel, origin, delta).map_or(0, |r| r.1);
                    if c > overflow {
                        want.1 += 1;
                    } else {
                        want.0 += c;
                    }
                }
                assert_eq!(got, want, "node depth {dn}, {rel} below");
            }
        }
    }
}
