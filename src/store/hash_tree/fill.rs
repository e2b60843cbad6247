//! Steps 4 to 6 of the hash tree's build ([`super::build`]): the table levels planned
//! ([`super::planner`]), every chunk filled into each table cell its sphere bounds overlap, and
//! the cells' reference lists, overflow lists and buckets ([`super::table`]).

use super::kd::Kd;
use super::kept::SCRATCH;
use super::laps::Laps;
use super::levels::{self, CostWeights, Levels, MAX_DEPTH};
use super::planner::{DeepBox, Plan, Planner};
use super::refs::{Frame, RefBlock, REFS};
use super::sort;
use super::table::{self, Bucket, SUBTABLE};
use super::{Table, TablePlanning};
use crate::geom::{per_axis, Aabb};
use crate::store::photons::filled;
use crate::store::{LevelRule, StoreParams};
use glam::Vec3;
use rayon::prelude::*;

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

/// Largest table whose next-level cells are marked in a bit set for the fill (128 KB).
const BITSET_CELLS: u64 = 1 << 20;

/// The most fills of the tables under the cost model's memory cap (see [`Tables::build`]): the
/// 3M `wide-radii` set's second fill, planned under a cap smaller by the first's overshoot,
/// still took 13.0 bytes a photon against the cap's 12.
const MAX_FILLS: u32 = 3;

/// Where one leaf goes: cell entries `(rank, leaf)` (see [`Region::first_cell`]) and overflow
/// entries `(table, leaf)`.
#[derive(Default)]
struct Placement {
    cells: Vec<(u64, u32)>,
    overflow: Vec<(u32, u32)>,
}

/// What the fill needs of a table, worked out once: a box's cells at the table's depth are its
/// deepest cells shifted right by `shift` (at most `last_cell`, the depth's last), the table
/// covers `first ..= last` of those per axis, and a cell's key is `x | y << key_y | z <<
/// key_z` relative to `first`.
struct Region {
    shift: [u32; 3],
    last_cell: [u64; 3],
    first: [u32; 3],
    last: [u32; 3],
    key_y: u32,
    key_z: u32,
    /// Cells of all tables before this one: a cell's rank, `first_cell + key`, orders cells by
    /// (table, key), and spreads a radix sort's leading digit over the root table's cells too.
    first_cell: u64,
    /// Whether any of its cells is a next-level table.
    has_subs: bool,
}

impl Region {
    fn of(plan: &Plan, levels: &Levels, first_cell: u64) -> Region {
        let [key_y, key_z] = plan.key_shifts();
        let (full, bits) = (levels.bits[MAX_DEPTH], levels.bits[plan.depth]);
        Region {
            shift: per_axis(|a| (full[a] - bits[a]) as u32),
            last_cell: per_axis(|a| (1u64 << bits[a]) - 1),
            first: plan.origin,
            last: per_axis(|a| plan.origin[a] + ((1u32 << plan.delta[a]) - 1)),
            key_y,
            key_z,
            first_cell,
            has_subs: !plan.subs.is_empty(),
        }
    }

    /// The cells of this table that the box `b` reaches, and how many: its cells at the
    /// table's depth, clamped into the table's region as a query's cell is. A box is placed in
    /// a next-level table only where it reaches the parent's cell that the table answers for,
    /// and that cell's sub-cells are the region, or hold it where the table lies over a node
    /// further down (`Planner::frame_node`). So the clamp is the overlap with the region where
    /// the box reaches it, and otherwise the cells nearest to the box, which is where the
    /// queries beyond the region look.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // the axis indexes the box, the region and the range
    fn covered(&self, b: DeepBox) -> ([(u32, u32); 3], u64) {
        let cell = |deep: u64, a: usize| {
            ((deep >> self.shift[a]).min(self.last_cell[a]) as u32)
                .clamp(self.first[a], self.last[a])
        };
        let mut range = [(0u32, 0u32); 3];
        let mut count = 1u64;
        for a in 0..3 {
            let (first, last) = (cell(b.0[a], a), cell(b.1[a], a));
            range[a] = (first, last);
            count *= (last - first + 1) as u64;
        }
        (range, count)
    }
}

/// Inserts chunks into the planned tables.
struct Filler<'a> {
    plans: &'a [Plan],
    regions: Vec<Region>,
    overflow_cells: u64,
    /// Per table with next-level tables and at most `BITSET_CELLS` cells, a bit per cell that
    /// is one, 64 to a word, each word with the count of ones before it (empty otherwise):
    /// most cells are not, a bit says so, and for one that is, the count and the bits below
    /// it give its place in the table's sorted list without a search.
    sub_cells: Vec<Vec<(u64, u32)>>,
}

impl Filler<'_> {
    /// The next-level table at cell `key` of table `t`, if there is one.
    #[inline(always)]
    fn subtable(&self, t: u32, key: u32) -> Option<u32> {
        let subs = &self.plans[t as usize].subs;
        let bits = &self.sub_cells[t as usize];
        if bits.is_empty() {
            return subs
                .binary_search_by_key(&key, |s| s.0)
                .ok()
                .map(|i| subs[i].1);
        }
        let (word, before) = bits[key as usize / 64];
        let bit = key % 64;
        (word >> bit & 1 == 1).then(|| {
            let below = (word & ((1u64 << bit) - 1)).count_ones();
            subs[(before + below) as usize].1
        })
    }

    /// Inserts chunk `leaf` (sphere bounds `b`) into table `t`, descending into its next-level
    /// tables.
    fn place(&self, t: u32, b: DeepBox, leaf: u32, out: &mut Placement) {
        let r = &self.regions[t as usize];
        let (range, count) = r.covered(b);
        if count > self.overflow_cells {
            out.overflow.push((t, leaf));
            return;
        }
        // Half-open ranges (`..=` iterates with an extra test per step), and the key's parts
        // per plane and row computed once.
        let [(x0, x1), (y0, y1), (z0, z1)] = range;
        for z in z0..z1 + 1 {
            let plane = (z - r.first[2]) << r.key_z;
            for y in y0..y1 + 1 {
                let row = plane | (y - r.first[1]) << r.key_y;
                for x in x0..x1 + 1 {
                    let key = row | (x - r.first[0]);
                    match r.has_subs.then(|| self.subtable(t, key)).flatten() {
                        Some(sub) => self.place(sub, b, leaf, out),
                        None => out.cells.push((r.first_cell + key as u64, leaf)),
                    }
                }
            }
        }
    }
}

/// Where each run of equal keys in `sorted` starts, found in parallel blocks. (A parallel
/// filter over all indices collected its results through lists of vectors: 4.3 ns an entry on
/// one thread, 9% of the room capture's build.)
fn run_starts(sorted: &[(u64, u32)]) -> Vec<usize> {
    const BLOCK: usize = 1 << 14;
    let parts: Vec<Vec<usize>> = sorted
        .par_chunks(BLOCK)
        .enumerate()
        .map(|(b, part)| {
            let first = b * BLOCK;
            (first..first + part.len())
                .filter(|&k| k == 0 || sorted[k].0 != sorted[k - 1].0)
                .collect()
        })
        .collect();
    parts.concat()
}

/// Steps 4 to 6: the hash tables, their cell and overflow lists, and the long lists.
pub(super) struct Tables {
    pub(super) tables: Vec<Table>,
    pub(super) buckets: Vec<Bucket>,
    pub(super) long_lists: Vec<(u32, u32)>,
    pub(super) blocks: Vec<RefBlock>,
}

impl Tables {
    /// The tables over the chunks of `kd` (`leaves`: their bounds, `packed`: their photon
    /// references), and how they came about.
    ///
    /// Under the cost model, its memory cap is checked on the tables as built: the model
    /// does not see every chunk that a next-level table's lists hold (those from beyond its node
    /// that reach into it), so where the built tables outgrow the cap, the levels are planned
    /// again under a cap smaller by the same factor, and filled again if that plan differs,
    /// up to [`MAX_FILLS`] fills; the smallest is kept. (Where spheres cover many cells, and in
    /// stores of a few dozen photons, whose fixed overhead is a large share; none of the
    /// shipped sets or captures of 20k photons and more outgrows it.)
    pub(super) fn build(
        kd: &Kd,
        leaves: &[Aabb],
        packed: &[u32],
        levels: &Levels,
        params: &StoreParams,
    ) -> (Tables, TablePlanning) {
        let mut laps = Laps::start();
        // 4. Which depths get tables.
        let leaf_u: Vec<(Vec3, Vec3)> = leaves
            .par_iter()
            .map(|l| (levels.normalise_local(l.min), levels.normalise_local(l.max)))
            .collect();
        let leaf_cells: Vec<DeepBox> = leaf_u
            .par_iter()
            .map(|&(lo, hi)| (levels.deep_cell(lo), levels.deep_cell(hi)))
            .collect();
        laps.lap("leaf cells");
        let plan = |cap: f64| {
            let mut planner = Planner {
                kd,
                leaf_cells: &leaf_cells,
                levels,
                params,
                weights: CostWeights::for_store(kd.nodes[0].photons as u64),
                bytes_cap: cap,
                plans: Vec::new(),
            };
            planner.plan(0, 0);
            planner.plans
        };
        let cap = levels::TABLE_BYTES_CAP;
        let plans = plan(cap);
        laps.lap("plan");
        let cells = (&leaf_u[..], &leaf_cells[..]);
        let tables = Tables::fill(packed, levels, params, cells, &plans);
        let bytes = tables.bytes();
        let once = TablePlanning {
            fills: 1,
            first_fill_bytes: bytes,
            bytes,
        };
        if params.level_rule != LevelRule::CostModel {
            return (tables, once);
        }
        let (mut tables, mut plans, mut planning) = (tables, plans, once);
        let mut planned_cap = cap;
        while planning.fills < MAX_FILLS {
            let per_photon = planning.bytes as f64 / kd.nodes[0].photons.max(1) as f64;
            if per_photon <= cap {
                break;
            }
            // The model's estimate fell short by `per_photon / cap` at least: plan for that
            // much less.
            planned_cap *= cap / per_photon;
            let tighter = plan(planned_cap);
            if tighter == plans {
                break;
            }
            let refilled = Tables::fill(packed, levels, params, cells, &tighter);
            let refilled_bytes = refilled.bytes();
            planning.fills += 1;
            if refilled_bytes >= planning.bytes {
                break;
            }
            (tables, plans, planning.bytes) = (refilled, tighter, refilled_bytes);
        }
        (tables, planning)
    }

    /// The bytes of the tables and their lists by their lengths: a vector's capacity can
    /// depend on the thread count that collected it, and the structure must not.
    fn bytes(&self) -> usize {
        fn len_bytes<T>(v: &[T]) -> usize {
            std::mem::size_of_val(v)
        }
        len_bytes(&self.tables)
            + len_bytes(&self.buckets)
            + len_bytes(&self.long_lists)
            + len_bytes(&self.blocks)
    }

    /// Steps 5 and 6 for the tables `plans`, with the chunks' bounds in the root cell's unit
    /// frame and as deepest cells (`leaf_u`, `leaf_cells`).
    fn fill(
        packed: &[u32],
        levels: &Levels,
        params: &StoreParams,
        (leaf_u, leaf_cells): (&[(Vec3, Vec3)], &[DeepBox]),
        plans: &[Plan],
    ) -> Tables {
        let mut laps = Laps::start();
        // 5. Every leaf into every cell its sphere bounds overlap.
        let mut first_cell = Vec::with_capacity(plans.len());
        let mut cells_before = 0u64;
        for p in plans {
            first_cell.push(cells_before);
            cells_before += p.cells();
        }
        let sub_cells = plans
            .iter()
            .map(|p| {
                let mut bits = Vec::new();
                if !p.subs.is_empty() && p.cells() <= BITSET_CELLS {
                    bits.resize(p.cells().div_ceil(64) as usize, (0u64, 0u32));
                    for &(key, _) in &p.subs {
                        bits[key as usize / 64].0 |= 1 << (key % 64);
                    }
                    let mut ones = 0;
                    for w in bits.iter_mut() {
                        w.1 = ones;
                        ones += w.0.count_ones();
                    }
                }
                bits
            })
            .collect();
        let filler = Filler {
            plans,
            regions: (plans.iter().zip(&first_cell))
                .map(|(p, &f)| Region::of(p, levels, f))
                .collect(),
            overflow_cells: params.overflow_cells as u64,
            sub_cells,
        };
        let placements: Vec<Placement> = leaf_cells
            .par_chunks(1024)
            .enumerate()
            .map(|(chunk, bounds)| {
                // Two to five cell entries a chunk (leaf) on the captures and the 1M sets: room
                // for four a chunk avoids most doublings (whose copies were a tenth of the fill).
                let mut out = Placement {
                    cells: Vec::with_capacity(4 * bounds.len()),
                    overflow: Vec::new(),
                };
                for (k, &b) in bounds.iter().enumerate() {
                    filler.place(0, b, (chunk * 1024 + k) as u32, &mut out);
                }
                out
            })
            .collect();
        laps.lap("fill");
        // All cell entries by (table, key), stably: a cell's leaves stay in leaf order. Where
        // the cells are few enough to count (on every capture and 1M set, 0.01-0.18 a cell
        // entry) and the threads few, counted straight from the groups' lists; else copied
        // into one list in leaf order, in parallel (tens of megabytes at 1M photons), and
        // radix-sorted there.
        let total = placements.iter().map(|p| p.cells.len()).sum();
        let mut cells = SCRATCH.take_any(total);
        let mut overflow: Vec<(u32, u32)> = placements
            .iter()
            .flat_map(|p| p.overflow.iter().copied())
            .collect();
        if sort::counting_sort_fits(total, cells_before, rayon::current_num_threads()) {
            let parts: Vec<&[(u64, u32)]> = placements.iter().map(|p| &p.cells[..]).collect();
            sort::counting_sort_pairs(&parts, cells_before as usize, &mut cells);
            drop(placements);
        } else {
            sort::split_lengths(&mut cells, placements.iter().map(|p| p.cells.len()))
                .into_par_iter()
                .zip(&placements)
                .for_each(|(part, p)| part.copy_from_slice(&p.cells));
            // The groups' lists go before the sort takes its buffers.
            drop(placements);
            sort::sort_pairs(&mut cells);
        }
        overflow.sort_unstable();
        laps.lap("entry sort");

        // 6. Cell lists and overflow lists as runs of blocks, and the bucketed tables.
        let mut entries: Vec<Vec<(u32, u32)>> = plans
            .iter()
            .map(|p| p.subs.iter().map(|&(k, s)| (k, s | SUBTABLE)).collect())
            .collect();
        // Runs of one cell, and the first block of each: then every run fills its own blocks, in
        // parallel, in disjoint slices of the block list.
        let run_starts = run_starts(&cells);
        // Each run's (table, key), from its rank.
        let run_cells: Vec<(usize, u32)> = run_starts
            .par_iter()
            .map(|&k| {
                let rank = cells[k].0;
                let t = first_cell.partition_point(|&f| f <= rank) - 1;
                (t, (rank - first_cell[t]) as u32)
            })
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
                &overflow
                    [overflow.partition_point(|o| o.0 < t)..overflow.partition_point(|o| o.0 <= t)]
            })
            .collect();
        let mut overflow_first = Vec::with_capacity(plans.len() + 1);
        let mut blocks_total = total;
        for l in &listed {
            overflow_first.push(blocks_total as u32);
            blocks_total += l.len().div_ceil(REFS);
        }
        overflow_first.push(blocks_total as u32);
        let mut blocks: Vec<RefBlock> = filled(blocks_total, RefBlock::EMPTY);
        let fill_run = |r: usize, out: &mut [RefBlock]| {
            let (t, key) = run_cells[r];
            let frame = plans[t].cell_frame(levels, key);
            let leaves = cells[run_starts[r]..run_end(r)].iter().map(|c| c.1);
            fill_blocks(out, &frame, leaf_u, packed, leaves);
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
        laps.lap("cell lists");
        let mut long_lists = Vec::new();
        for (r, &(t, key)) in run_cells.iter().enumerate() {
            let (first, end) = (first_block[r], first_block[r + 1]);
            entries[t].push((key, table::cell_value(first, end - first, &mut long_lists)));
        }
        for (t, plan) in plans.iter().enumerate() {
            let (first, end) = (overflow_first[t] as usize, overflow_first[t + 1] as usize);
            fill_blocks(
                &mut blocks[first..end],
                &plan.table_frame(levels),
                leaf_u,
                packed,
                listed[t].iter().map(|o| o.1),
            );
        }
        laps.lap("overflow lists");
        // The hash tables, each in its own slice of one bucket list, in parallel. A table's
        // entries are two sorted runs (its subtables, its cells): the stable sort merges them.
        let counts: Vec<usize> = entries
            .iter()
            .map(|e| table::bucket_count(e.len()))
            .collect();
        let mut buckets: Vec<Bucket> = filled(counts.iter().sum(), Bucket::EMPTY);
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
            let [shift_y, shift_z] = plan.key_shifts();
            tables.push(Table {
                scale: bits.map(|b| (1u32 << b) as f32),
                first_cell: plan.origin.map(|c| c as f32),
                last_cell: per_axis(|a| (plan.origin[a] + (1u32 << plan.delta[a]) - 1) as f32),
                origin: plan.origin,
                span: plan.delta.map(|d| (1u32 << d) - 1),
                shift_y,
                shift_z,
                bucket_start: start as u32,
                bucket_count: counts[t] as u32,
                overflow: (overflow_first[t], overflow_first[t + 1]),
                level: plan.level,
            });
            start += counts[t];
        }
        laps.lap("buckets");
        // The long lists grew by pushing: give back what doubling left unused.
        long_lists.shrink_to_fit();
        SCRATCH.give(cells);
        Tables {
            tables,
            buckets,
            long_lists,
            blocks,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::hash_tree::planner::covered_range;

    /// The fill's regions cover what the planner's `covered_range` does where a box reaches
    /// them, and the nearest cells where it does not, for tables at any depth and boxes
    /// inside, across, outside and far beyond the root cell.
    #[test]
    fn regions_cover_the_covered_ranges() {
        let levels = Levels::new(&Aabb {
            min: Vec3::new(-3.0, 0.0, 10.0),
            max: Vec3::new(5.0, 0.5, 12.0),
        });
        let mut next = crate::test_rng::xorshift(0x2545_f491_4f6c_dd1d);
        let full = levels.bits[MAX_DEPTH];
        for _ in 0..2000 {
            let dn = (next() % 24) as usize;
            let depth = (dn + 1 + (next() % 12) as usize).min(MAX_DEPTH);
            let mut inside = [0u64; 3];
            for a in 0..3 {
                inside[a] = next() % (1u64 << full[a]);
            }
            let origin_cell = levels.cell_of_deep(inside, dn);
            let delta = levels.delta(dn, depth);
            let plan = Plan {
                depth,
                level: 0,
                origin: per_axis(|a| origin_cell[a] << delta[a]),
                delta,
                subs: Vec::new(),
            };
            let region = Region::of(&plan, &levels, 0);
            for _ in 0..20 {
                let mut b = ([0u64; 3], [0u64; 3]);
                for a in 0..3 {
                    let mut corner = || match next() % 4 {
                        0 => inside[a],
                        1 => next() % (1u64 << full[a]),
                        2 => (1u64 << full[a]) - 1 + next() % 3,
                        _ => next() % (1u64 << 40),
                    };
                    let (p, q) = (corner(), corner());
                    b.0[a] = p.min(q);
                    b.1[a] = p.max(q);
                }
                // Where the box reaches the region, the overlap; elsewhere the cells nearest
                // to it (see `Region::covered`).
                let (lo, hi) = (
                    levels.cell_of_deep(b.0, depth),
                    levels.cell_of_deep(b.1, depth),
                );
                let last = per_axis(|a| plan.origin[a] + ((1u32 << plan.delta[a]) - 1));
                let clamped: [(u32, u32); 3] = per_axis(|a| {
                    (
                        lo[a].clamp(plan.origin[a], last[a]),
                        hi[a].clamp(plan.origin[a], last[a]),
                    )
                });
                let cells = clamped.iter().map(|r| (r.1 - r.0 + 1) as u64).product();
                let got = region.covered(b);
                assert_eq!(got, (clamped, cells), "{b:?} at depth {depth}");
                if let Some(overlap) = covered_range(&levels, b, depth, plan.origin, plan.delta) {
                    assert_eq!(got, overlap, "{b:?} at depth {depth}");
                }
            }
        }
    }
}
