//! The paper's photon store: a kd-tree split at cell centres, overlaid with a tree of hash tables.
//!
//! # Structure
//! The kd-tree splits every cell at its centre along its longest axis (as far as the photons'
//! centres spread along it), so each depth is a regular grid ([`levels`]). Hash tables are laid
//! on chosen depths: the root table addresses the cells of one depth directly; a table cell
//! holds either a list of leaves or a next-level table for the kd node at that cell, with its
//! own depth ([`build`] explains the choice). A point query normalises the point once, hashes
//! its cell at the root table's depth, probes eight keys at a time ([`table`]), descends into a
//! next-level table if it finds one, and tests the photons of the listed leaves eight lanes at
//! a time.
//!
//! # Spheres that cross cell borders
//! Integration spheres reach beyond their leaf's cell. Every table cell therefore lists every
//! leaf whose *sphere bounds* (the box of its photons' balls, grown by the pruning margin)
//! overlap the cell, not only the leaf that lies inside it: per-cell references to overlapping
//! leaves, 4 bytes each, with the photons themselves stored once. A query reads one list and is
//! complete, however large the spheres. A leaf whose bounds would cover more than
//! `overflow_cells` cells of a table (a huge sphere) is put once on that table's overflow list
//! instead, which every query reaching the table tests. We chose leaf references over
//! duplicating photons into cells because a leaf is one contiguous 8-lane block: a reference
//! costs 4 bytes instead of 20 per photon, at the price of testing whole leaves. `StoreStats`
//! reports the cost as `refs_per_photon` (photon tests a full scan of all cell lists would do,
//! per photon); the benchmark prints bytes per photon beside the kd-tree's.
//!
//! # Segments
//! The paper walks a segment through the tables with 3D-DDA. Measured here, that loses to a
//! binary kd-tree (0.6-0.9x on volume and chord segments at 1M photons): every crossed cell's
//! list is scanned, and long segments meet the same leaves from many cells. Segments therefore
//! use a second index over the same leaf chunks, the kd-tree collapsed into eight-wide nodes
//! ([`bvh`]), which tests eight child bounds per step and prunes whole subtrees; it wins even on
//! segments shorter than a cell. A segment is clipped to the bounds and pruned in a local f32
//! frame ([`crate::geom::LocalSegment`]) before the exact f64 predicate decides.

mod build;
mod bvh;
mod fill;
mod kd;
pub(crate) mod kept;
mod laps;
mod levels;
mod planner;
mod radii;
mod refs;
mod sort;
mod table;

use super::{
    digest_words, vec_bytes, Input, PhotonBlocks, PhotonStore, StoreKind, StoreParams, StoreStats,
};
use crate::geom::{per_axis, Aabb, Segment, SegmentHit};
use glam::Vec3;
use levels::Levels;
use refs::{lanes, unpack, Frame, RefBlock, NO_LEAF};
use table::{Bucket, Value};
use wide::u8x16;

/// One table of the tree, as queries read it.
#[derive(Clone, Copy, Debug)]
struct Table {
    /// `2^bits` per axis at this table's depth: cell = floor(u * scale).
    scale: [f32; 3],
    /// The table's first and last cell per axis (in f32: below 2^24, so exact). A point
    /// beyond them (in the parent's cell, but outside a table laid over a smaller region, see
    /// `planner::Planner::frame_node`) takes the nearest cell, where the fill put the chunks
    /// that reach it.
    first_cell: [f32; 3],
    last_cell: [f32; 3],
    /// Global coordinates of this table's local cell (0, 0, 0).
    origin: [u32; 3],
    /// Cells per axis of this table (`2^delta`), minus one.
    span: [u32; 3],
    /// Bit offsets of the local y and z coordinates in a key.
    shift_y: u32,
    shift_z: u32,
    /// Buckets `bucket_start .. bucket_start + bucket_count`.
    bucket_start: u32,
    bucket_count: u32,
    /// Overflow leaves: blocks `overflow.0 .. overflow.1`.
    overflow: (u32, u32),
    /// Level in the tree of tables (0 = root).
    level: u8,
}

pub struct HashTree {
    levels: Levels,
    bounds: Aabb,
    tables: Vec<Table>,
    buckets: Vec<Bucket>,
    /// Cell lists too long to pack into a table value: (first block, blocks).
    long_lists: Vec<(u32, u32)>,
    /// Every cell list and overflow list, each a run of blocks.
    blocks: Vec<RefBlock>,
    photons: PhotonBlocks,
    /// The segment index: the kd-tree collapsed into eight-wide nodes.
    wide: bvh::WideTree,
    guard: super::SegmentGuard,
    leaves: usize,
    max_depth: u32,
    planning: TablePlanning,
    /// The queries it has an index for; the others test every photon.
    queries: super::Queries,
}

/// How a build's tables came about: under the cost model, tables that outgrow the memory cap
/// are planned again and may be filled twice (see [`HashTree::planning`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TablePlanning {
    /// Fills of the tables: 1, or 2 where a second plan differed from the first.
    pub fills: u32,
    /// Bytes of the tables and their lists as first filled, and as kept.
    pub first_fill_bytes: usize,
    pub bytes: usize,
}

impl HashTree {
    /// Appends the hits of segment `seg`, walked by `walker`.
    #[inline(always)]
    fn walk_segment(&self, seg: &Segment, walker: &mut bvh::Walker, out: &mut Vec<SegmentHit>) {
        if self.photons.is_empty() {
            return;
        }
        if !self.queries.segments() {
            // Built without the segment index: every photon by the exact predicate.
            if seg.is_valid() {
                self.photons.collect_segment_all(&seg.to_f64(), out);
            }
            return;
        }
        if let Some((s, local)) = self.guard.open_segment(seg, &self.photons, out) {
            walker.query(&self.wide, self.levels.min, &self.photons, &s, &local, out);
        }
    }

    pub(crate) fn build(input: &Input, params: &StoreParams) -> Self {
        build::build(input, params)
    }

    /// The quantisation frame of a cell list.
    #[inline(always)]
    fn cell_frame(t: &Table, cell: [u32; 3]) -> Frame {
        Frame {
            scale: t.scale,
            origin: cell.map(|c| c as f32),
            inv_cells: [1.0; 3],
        }
    }

    /// The quantisation frame of a table's overflow list: the whole table.
    #[inline(always)]
    fn table_frame(t: &Table) -> Frame {
        Frame {
            scale: t.scale,
            origin: t.origin.map(|c| c as f32),
            inv_cells: t.span.map(|s| 1.0 / (s as f32 + 1.0)),
        }
    }

    #[inline(always)]
    fn local_key(&self, t: &Table, cell: [u32; 3]) -> u32 {
        let l = per_axis(|a| cell[a].wrapping_sub(t.origin[a]));
        l[0] | l[1] << t.shift_y | l[2] << t.shift_z
    }

    #[inline(always)]
    fn lookup(&self, t: &Table, key: u32) -> Option<Value> {
        let range = t.bucket_start as usize..(t.bucket_start + t.bucket_count) as usize;
        let (v, _) = table::probe(&self.buckets[range], key);
        v.map(|v| table::decode(v, &self.long_lists))
    }

    /// Tests the photons of every listed leaf whose bounds contain `p`. The leaves that pass the
    /// bounds test are gathered first and their photon blocks prefetched, so that their cache
    /// misses overlap instead of queueing one after another.
    #[inline(always)]
    fn collect_blocks_point(
        &self,
        first: usize,
        end: usize,
        frame: &Frame,
        u: Vec3,
        p: Vec3,
        out: &mut Vec<u32>,
    ) {
        const BATCH: usize = 32;
        let q = frame.quantise(u);
        let ps = q.map(u8x16::splat);
        let mut open = [0u32; BATCH];
        let mut count = 0;
        // The first block's references too: their line follows the bounds' (half the blocks
        // start mid-line), and the lane that passes is known only when the bounds arrive.
        if let Some(block) = self.blocks.get(first) {
            crate::store::prefetch_all(block);
        }
        for block in &self.blocks[first..end] {
            let mut mask = block.containing(&ps);
            while mask != 0 {
                let lane = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let r = block.leaf[lane];
                // The ids too: with few hits per query their load was the other miss.
                self.photons.prefetch_chunk(unpack(r).0);
                open[count] = r;
                count += 1;
                if count == BATCH {
                    self.open_leaves(&open, p, out);
                    count = 0;
                }
            }
        }
        self.open_leaves(&open[..count], p, out);
    }

    /// Point queries in groups of [`GROUP`], each stage for all of a group before the next:
    /// the root buckets (prefetched), the cell lists (prefetched), the photon runs the lists
    /// pass (prefetched), the photon tests. A query's misses are a chain, bucket, list, photons;
    /// walked one query at a time they queue, and in stages they overlap with the group's.
    fn query_points_grouped(&self, points: &[Vec3], out: &mut Vec<u32>, ends: &mut Vec<usize>) {
        for group in points.chunks(GROUP) {
            let mut state = [Staged::Done; GROUP];
            let mut u = [Vec3::ZERO; GROUP];
            let mut root_cell = [[0u32; 3]; GROUP];
            // 1. Root buckets.
            for (k, &p) in group.iter().enumerate() {
                if self.tables.is_empty() || !self.bounds.contains(p) {
                    continue;
                }
                u[k] = self.levels.normalise(p);
                let tab = &self.tables[0];
                root_cell[k] = self.cell_of(tab, u[k]);
                let b = table::home(self.local_key(tab, root_cell[k]), tab.bucket_count - 1);
                crate::store::prefetch_line(&self.buckets[(tab.bucket_start + b) as usize]);
                state[k] = Staged::Walk;
            }
            // 2. Tables down to the cell list, noting those with an overflow list on the way.
            let mut overflows = [[0u32; MAX_LEVELS]; GROUP];
            let mut passed = [0usize; GROUP];
            for k in 0..group.len() {
                if matches!(state[k], Staged::Done) {
                    continue;
                }
                let mut t = 0;
                state[k] = loop {
                    let tab = &self.tables[t];
                    if tab.overflow.0 != tab.overflow.1 {
                        crate::store::prefetch_all(&self.blocks[tab.overflow.0 as usize]);
                        overflows[k][passed[k]] = t as u32;
                        passed[k] += 1;
                    }
                    // The root's cell is the one stage 1 found.
                    let cell = if t == 0 {
                        root_cell[k]
                    } else {
                        self.cell_of(tab, u[k])
                    };
                    match self.lookup(tab, self.local_key(tab, cell)) {
                        // An empty cell: the overflow lists passed, if any, are all to read.
                        None if passed[k] == 0 => break Staged::Done,
                        None => break Staged::List(t as u32, cell, 0, 0),
                        Some(Value::Blocks(first, end)) => {
                            crate::store::prefetch_all(&self.blocks[first]);
                            break Staged::List(t as u32, cell, first as u32, end as u32);
                        }
                        Some(Value::Table(sub)) => t = sub,
                    }
                };
            }
            // 3. The overflow lists' blocks and then the cell list's (the order of
            // `query_point`): the runs they pass, prefetched.
            let mut open = [[0u32; OPEN]; GROUP];
            let mut opened = [0usize; GROUP];
            for k in 0..group.len() {
                let Staged::List(t, cell, first, end) = state[k] else {
                    continue;
                };
                let overflow_lists = overflows[k][..passed[k]].iter().map(|&o| {
                    let tab = &self.tables[o as usize];
                    let range = tab.overflow.0 as usize..tab.overflow.1 as usize;
                    (Self::table_frame(tab), range)
                });
                let cell_list = (
                    Self::cell_frame(&self.tables[t as usize], cell),
                    first as usize..end as usize,
                );
                'lists: for (frame, range) in overflow_lists.chain(std::iter::once(cell_list)) {
                    let ps = frame.quantise(u[k]).map(u8x16::splat);
                    for block in &self.blocks[range] {
                        let mut mask = block.containing(&ps);
                        while mask != 0 {
                            let lane = mask.trailing_zeros() as usize;
                            mask &= mask - 1;
                            if opened[k] == OPEN {
                                state[k] = Staged::Plain;
                                break 'lists;
                            }
                            let r = block.leaf[lane];
                            self.photons.prefetch_chunk(unpack(r).0);
                            open[k][opened[k]] = r;
                            opened[k] += 1;
                        }
                    }
                }
            }
            // 4. Photon tests.
            for (k, &p) in group.iter().enumerate() {
                match state[k] {
                    Staged::Plain => self.query_point(p, out),
                    Staged::List(..) => self.open_leaves(&open[k][..opened[k]], p, out),
                    _ => {}
                }
                ends.push(out.len());
            }
        }
    }

    /// The tables a point at normalised `u` passes on its way down, each handed to
    /// `at_table` (for its overflow list), and then its cell's list: the table, the cell and
    /// the list's blocks `first .. end`; `None` where the cell is empty.
    #[inline(always)]
    fn descend(
        &self,
        u: Vec3,
        mut at_table: impl FnMut(&Table),
    ) -> Option<(&Table, [u32; 3], usize, usize)> {
        let mut t = 0;
        loop {
            let tab = &self.tables[t];
            at_table(tab);
            let cell = self.cell_of(tab, u);
            match self.lookup(tab, self.local_key(tab, cell))? {
                Value::Blocks(first, end) => return Some((tab, cell, first, end)),
                Value::Table(sub) => t = sub,
            }
        }
    }

    #[inline(always)]
    fn cell_of(&self, tab: &Table, u: Vec3) -> [u32; 3] {
        // `u` lies in the store's bounds (the caller tested them), so it is finite: clamped in
        // f32 (cell numbers below 2^24 are exact) and truncated, four lanes at once, it is
        // `floor(u * scale)` within the table, as the per-axis float-to-int casts gave it.
        let g = lanes(u.to_array()) * lanes(tab.scale);
        let c = g
            .fast_max(lanes(tab.first_cell))
            .fast_min(lanes(tab.last_cell));
        let c = c.fast_trunc_int().to_array();
        [c[0] as u32, c[1] as u32, c[2] as u32]
    }

    #[inline(always)]
    fn open_leaves(&self, refs: &[u32], p: Vec3, out: &mut Vec<u32>) {
        for &r in refs {
            let (slot, len) = unpack(r);
            self.photons.collect_point_chunk(slot, len, p, out);
        }
    }
}

/// Point queries walked together, stage by stage.
const GROUP: usize = 8;
/// Photon runs a grouped query holds; a query that passes more is answered on its own.
const OPEN: usize = 32;
/// Tables a point passes on its way down, at most.
const MAX_LEVELS: usize = crate::store::MAX_TABLE_LEVELS as usize;

/// Where a grouped point query stands between stages.
#[derive(Clone, Copy)]
enum Staged {
    Done,
    Walk,
    /// Answered on its own (many runs).
    Plain,
    /// Its cell list: table, cell, blocks `first .. end` (none where the cell is empty but an
    /// overflow list lies on the way).
    List(u32, [u32; 3], u32, u32),
}

impl PhotonStore for HashTree {
    fn kind(&self) -> StoreKind {
        StoreKind::HashTree
    }

    fn len(&self) -> usize {
        self.photons.len()
    }

    fn query_points(&self, points: &[Vec3], out: &mut Vec<u32>, ends: &mut Vec<usize>) {
        if !self.queries.points() {
            for &p in points {
                self.query_point(p, out);
                ends.push(out.len());
            }
            return;
        }
        self.query_points_grouped(points, out, ends)
    }

    fn query_point(&self, p: Vec3, out: &mut Vec<u32>) {
        if !self.queries.points() {
            // Built without the tables: every photon (unused slots never match).
            if self.bounds.contains(p) {
                self.photons.collect_point(0, self.photons.slots(), p, out);
            }
            return;
        }
        if self.tables.is_empty() || !self.bounds.contains(p) {
            return;
        }
        let u = self.levels.normalise(p);
        let list = self.descend(u, |tab| {
            if tab.overflow.0 != tab.overflow.1 {
                self.collect_blocks_point(
                    tab.overflow.0 as usize,
                    tab.overflow.1 as usize,
                    &Self::table_frame(tab),
                    u,
                    p,
                    out,
                );
            }
        });
        if let Some((tab, cell, first, end)) = list {
            self.collect_blocks_point(first, end, &Self::cell_frame(tab, cell), u, p, out);
        }
    }

    fn query_segment(&self, seg: &Segment, out: &mut Vec<SegmentHit>) {
        self.walk_segment(seg, &mut bvh::Walker::default(), out);
    }

    fn query_segments(
        &self,
        segments: &[Segment],
        out: &mut Vec<SegmentHit>,
        ends: &mut Vec<usize>,
    ) {
        // One walk for all the segments (see `bvh::Walker`).
        let mut walker = bvh::Walker::default();
        for seg in segments {
            self.walk_segment(seg, &mut walker, out);
            ends.push(out.len());
        }
    }

    fn stats(&self) -> StoreStats {
        let n = self.photons.len();
        let mut per_level = [0u32; 4];
        let (mut probes, mut keys, mut max_probe) = (0u64, 0u64, 0u32);
        for tab in &self.tables {
            per_level[tab.level as usize] += 1;
            let range = tab.bucket_start as usize..(tab.bucket_start + tab.bucket_count) as usize;
            for b in &self.buckets[range.clone()] {
                for &k in b.keys.iter().filter(|&&k| k != table::EMPTY) {
                    let (_, p) = table::probe(&self.buckets[range.clone()], k as u32);
                    probes += p as u64;
                    keys += 1;
                    max_probe = max_probe.max(p);
                }
            }
        }
        let photon_refs: u64 = self
            .blocks
            .iter()
            .flat_map(|b| b.leaf)
            .filter(|&r| r != NO_LEAF)
            .map(|r| unpack(r).1 as u64)
            .sum();
        StoreStats {
            bytes: vec_bytes(&self.tables)
                + vec_bytes(&self.buckets)
                + vec_bytes(&self.long_lists)
                + vec_bytes(&self.blocks)
                + self.wide.bytes()
                + self.photons.bytes(),
            photons: n,
            leaves: self.leaves,
            max_depth: self.max_depth,
            tables_per_level: per_level,
            mean_probe: if keys > 0 {
                probes as f32 / keys as f32
            } else {
                0.0
            },
            max_probe,
            refs_per_photon: if n > 0 {
                photon_refs as f32 / n as f32
            } else {
                0.0
            },
            digest: digest_words(
                0,
                self.buckets
                    .iter()
                    .flat_map(|b| b.keys.map(|k| k as u32 as u64))
                    .chain(self.buckets.iter().flat_map(|b| b.vals.map(u64::from)))
                    .chain(self.blocks.iter().flat_map(|b| b.leaf.map(|l| l as u64)))
                    .chain(self.photons.ids().map(u64::from))
                    .chain(self.wide.words()),
            ),
        }
    }
}

/// Most photons a hash tree holds: references address photon slots with 29 bits, and packing
/// leaves into blocks leaves at most one unused slot per used one.
pub const MAX_PHOTONS: usize = refs::MAX_SLOTS / 2 - 1;

impl HashTree {
    /// Builds a hash tree directly (the same as [`crate::build_store`] with `StoreKind::HashTree`).
    pub fn new(
        centers: &[[f32; 3]],
        radii: &[f32],
        params: &StoreParams,
    ) -> Result<HashTree, super::BuildError> {
        super::checked_build(centers, radii, params, |input| {
            HashTree::build(input, params)
        })
    }

    /// How the tables were planned and filled.
    pub fn planning(&self) -> TablePlanning {
        self.planning
    }

    /// Depths of the tables, one per table, root first.
    pub fn table_depths(&self) -> Vec<u32> {
        self.tables
            .iter()
            .map(|t| t.scale.iter().map(|s| (*s as u32).trailing_zeros()).sum())
            .collect()
    }

    /// The chosen table depths in short: the root's, and the range and mean of the subtables'.
    pub fn level_summary(&self) -> String {
        let d = self.table_depths();
        let Some((&root, subs)) = d.split_first() else {
            return "no tables".into();
        };
        if subs.is_empty() {
            return format!("root {root}");
        }
        let (lo, hi) = subs
            .iter()
            .fold((u32::MAX, 0), |(l, h), &x| (l.min(x), h.max(x)));
        let mean = subs.iter().map(|&x| x as f64).sum::<f64>() / subs.len() as f64;
        format!("root {root}, {} sub {lo}-{hi} (mean {mean:.1})", subs.len())
    }

    /// Blocks of references a point query at `p` reads: the overflow lists of the tables it
    /// passes and the list of its cell (16 references a block).
    pub fn blocks_read(&self, p: Vec3) -> usize {
        if self.tables.is_empty() || !self.bounds.contains(p) {
            return 0;
        }
        let mut blocks = 0;
        let list = self.descend(self.levels.normalise(p), |tab| {
            blocks += (tab.overflow.1 - tab.overflow.0) as usize
        });
        blocks + list.map_or(0, |(_, _, first, end)| end - first)
    }

    /// Coordinates along `axis` of the cell faces at `depth` (at most `limit` of them): the
    /// split planes of that level, for boundary tests.
    pub fn cell_faces(&self, axis: usize, depth: usize, limit: usize) -> Vec<f32> {
        let cells = 1u64 << self.levels.bits[depth.min(levels::MAX_DEPTH)][axis];
        let ext = 1.0 / self.levels.inv_ext[axis];
        let step = (cells as usize / limit.max(1)).max(1);
        (0..=cells as usize)
            .step_by(step)
            .map(|k| self.levels.min[axis] + ext * (k as f32 / cells as f32))
            .collect()
    }
}
