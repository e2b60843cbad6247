//! The regular grids that the kd levels form.
//!
//! Every split passes through the centre of its cell and the axis is the longest one of the cell
//! as far as the photons' centres spread along it (ties: x, then y, then z): the cell's side or
//! the centres' extent, whichever is smaller. A split along an axis the centres barely spread
//! along separates nothing, and on a plane of centres (a floor, open ground) whose balls make
//! the bounds tall, it would lay a cell face through the plane itself: the spheres would spill
//! into the empty cells beyond, whose lists then hold every chunk of the plane near them.
//!
//! All cells of one depth have the same shape, and depth `d` is the regular grid of
//! `2^bits[d][a]` cells along axis `a`. A point's cell at any depth comes from one normalised
//! coordinate `u = (p - min) / extent`: `floor(u * 2^bits)`, clamped. Since scaling by a power
//! of two is exact, the cell at a deeper level always lies inside the cell at a shallower one,
//! bit for bit.

use crate::geom::{per_axis, Aabb};
use glam::Vec3;
use wide::f64x4;

/// Deepest kd level (the split path of a photon is a 60-bit key).
pub const MAX_DEPTH: usize = 60;
/// No axis is split more often than this, so cell coordinates and `2^bits` are exact in f32
/// (finer cells would be below the resolution of the normalised f32 coordinate anyway).
pub const MAX_AXIS_BITS: u8 = 24;

#[derive(Clone, Debug)]
pub struct Levels {
    pub min: Vec3,
    /// `1 / extent` per axis, in f32: the point mapping of queries and of insertion.
    pub inv_ext: Vec3,
    /// Axis split at each depth (`MAX_DEPTH` entries; 3 = no axis left to split).
    pub axis: [u8; MAX_DEPTH],
    /// Splits per axis above each depth (`MAX_DEPTH + 1` entries).
    pub bits: [[u8; 3]; MAX_DEPTH + 1],
    /// `spread[a][k][v]`: the split-path bits set by byte `k` = `v` of axis `a`'s deepest cell
    /// coordinate, so that a key is nine table lookups instead of a walk over 60 depths.
    spread: Box<[[[u64; 256]; 3]; 3]>,
    /// `min`, `inv_ext * 2^bits` and `2^bits - 1` at the deepest level, in f64: the
    /// centre's deepest cell is `clamp((c - min) * scale, 0, max)` with no per-axis lookups.
    deep_min: [f64; 3],
    deep_scale: [f64; 3],
    deep_max: [f64; 3],
    /// Per axis, the key bits its deepest coordinate's bits go to, lowest first (a bit's key
    /// position grows with the bit: higher bits are split nearer the root): one bit deposit
    /// per axis makes a key where the CPU deposits bits fast.
    deposit: [u64; 3],
}

/// Whether this CPU deposits bits (BMI2's `pdep`) in a few cycles: every x86-64 CPU with BMI2
/// but AMD's before Zen 3 (family 0x19), which run it in microcode at tens to hundreds of
/// cycles. Found once per process.
#[cfg(target_arch = "x86_64")]
pub fn deposits_fast() -> bool {
    static FAST: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *FAST.get_or_init(|| {
        use std::arch::x86_64::__cpuid;
        if !std::arch::is_x86_feature_detected!("bmi2") {
            return false;
        }
        let vendor = __cpuid(0);
        let amd = (vendor.ebx, vendor.edx, vendor.ecx) == (0x6874_7541, 0x6974_6e65, 0x444d_4163);
        let signature = __cpuid(1).eax;
        let base = (signature >> 8) & 0xf;
        let family = if base == 0xf {
            base + ((signature >> 20) & 0xff)
        } else {
            base
        };
        !amd || family >= 0x19
    })
}

/// `floor(g)` clamped to `0 ..= max` (NaN to 0; `max` a whole number below 2^32), without a
/// float-to-integer conversion and its saturation branches: the floored value is read from the
/// low bits of the mantissa of `g + 2^52`, exact for whole numbers below 2^52. The split paths'
/// `Levels::deepest_cell` does the same in four lanes (0.6x the keys' time); the leaf cells'
/// `Levels::deep_cell` keeps this scalar form, which ran there in half the time of four lanes.
#[inline(always)]
fn whole_clamped(g: f64, max: f64) -> u64 {
    (g.max(0.0).min(max).floor() + TWO_52).to_bits() & ((1 << 32) - 1)
}

/// Added to a whole number below 2^32, it leaves the number in the low mantissa bits.
const TWO_52: f64 = (1u64 << 52) as f64;

impl Levels {
    /// The grids over `bounds`, split as if the centres spread over all of it.
    pub fn new(bounds: &Aabb) -> Levels {
        Levels::over(bounds, bounds.extent())
    }

    /// The grids over `bounds` for centres that spread `spread` along each axis.
    pub fn over(bounds: &Aabb, spread: Vec3) -> Levels {
        let ext = bounds.extent().max(Vec3::splat(f32::MIN_POSITIVE));
        let spread = spread.as_dvec3();
        let mut lv = Levels {
            min: bounds.min,
            inv_ext: ext.recip(),
            axis: [3; MAX_DEPTH],
            bits: [[0; 3]; MAX_DEPTH + 1],
            spread: Box::new([[[0; 256]; 3]; 3]),
            deep_min: [0.0; 3],
            deep_scale: [0.0; 3],
            deep_max: [0.0; 3],
            deposit: [0; 3],
        };
        let mut cell = ext.as_dvec3();
        for d in 0..MAX_DEPTH {
            let mut bits = lv.bits[d];
            let mut best = 3;
            let reach = |a: usize| cell[a].min(spread[a]);
            for (a, &b) in bits.iter().enumerate() {
                if b < MAX_AXIS_BITS && (best == 3 || reach(a) > reach(best)) {
                    best = a;
                }
            }
            if best < 3 {
                bits[best] += 1;
                cell[best] *= 0.5;
            }
            lv.axis[d] = best as u8;
            lv.bits[d + 1] = bits;
        }
        // Bit j (from the bottom) of axis a's deepest coordinate is the split at the depth where
        // that axis gets its (full - j)-th bit; it lands on key bit 63 - depth.
        let full = lv.bits[MAX_DEPTH];
        // Scaling by a power of two is exact: `(c - min) * scale` is `u * 2^bits` bit for bit.
        lv.deep_min = lv.min.as_dvec3().to_array();
        lv.deep_scale = per_axis(|a| lv.inv_ext[a] as f64 * (1u64 << full[a]) as f64);
        lv.deep_max = per_axis(|a| ((1u64 << full[a]) - 1) as f64);
        let mut key_bit = [[0u64; MAX_AXIS_BITS as usize]; 3];
        for d in 0..MAX_DEPTH {
            let a = lv.axis[d] as usize;
            if a == 3 {
                break;
            }
            let j = (full[a] - lv.bits[d + 1][a]) as usize;
            key_bit[a][j] = 1u64 << (63 - d);
            lv.deposit[a] |= 1u64 << (63 - d);
        }
        // Each byte value's bits: those of the value without its lowest one bit, and that bit's
        // (a table built bit by bit per value took 1.5% of a 34k-photon build).
        for (table, bits) in lv.spread.iter_mut().zip(&key_bit) {
            for (k, row) in table.iter_mut().enumerate() {
                for v in 1..256 {
                    row[v] = row[v & (v - 1)] | bits[8 * k + v.trailing_zeros() as usize];
                }
            }
        }
        lv
    }

    /// Normalised coordinates of a point (f32: the mapping every lookup uses).
    #[inline(always)]
    pub fn normalise(&self, p: Vec3) -> Vec3 {
        (p - self.min) * self.inv_ext
    }

    /// Normalised coordinates of a point given relative to `min` (the same mapping as
    /// [`Levels::normalise`] after its subtraction).
    #[inline(always)]
    pub fn normalise_local(&self, d: Vec3) -> Vec3 {
        d * self.inv_ext
    }

    /// Cell of normalised `u` at `depth`, per axis (the definition; the build uses
    /// [`Levels::deep_cell`]).
    #[cfg(test)]
    pub fn cell(&self, u: Vec3, depth: usize) -> [u32; 3] {
        let b = self.bits[depth];
        per_axis(|a| {
            let g = u[a] * (1u32 << b[a]) as f32;
            (g.max(0.0) as u32).min((1u32 << b[a]) - 1)
        })
    }

    /// Cell of normalised `u` at the deepest level, per axis: the cell at any depth is a shift
    /// of it (`Levels::cell_of_deep`, for tests). Scaling by a power of two is exact, and
    /// `floor(x / 2^k) = floor(floor(x) / 2^k)`, so the shifted cells equal `Levels::cell`.
    /// Cells past the box (bounds grown beyond it, or huge) count as `u32::MAX`, which every
    /// depth's clamp to its last cell treats as they would be.
    #[inline(always)]
    pub fn deep_cell(&self, u: Vec3) -> [u64; 3] {
        let b = self.bits[MAX_DEPTH];
        per_axis(|a| whole_clamped(u[a] as f64 * (1u64 << b[a]) as f64, u32::MAX as f64))
    }

    /// [`Levels::cell`] at `depth` of a [`Levels::deep_cell`].
    #[inline(always)]
    #[cfg(test)]
    pub fn cell_of_deep(&self, deep: [u64; 3], depth: usize) -> [u32; 3] {
        let (full, b) = (self.bits[MAX_DEPTH], self.bits[depth]);
        per_axis(|a| (deep[a] >> (full[a] - b[a])).min((1u64 << b[a]) - 1) as u32)
    }

    /// The photon's split path: bit `63 - d` says on which side of the split at depth `d` the
    /// centre lies. Computed in f64; only the tree's shape depends on it, never a query's answer.
    #[inline]
    pub fn path_key(&self, c: Vec3) -> u64 {
        let q = self.deepest_cell(c);
        let mut key = 0u64;
        for (a, &qa) in q.iter().enumerate() {
            for k in 0..3 {
                key |= self.spread[a][k][(qa >> (8 * k)) as usize & 0xff];
            }
        }
        key
    }

    /// The centre's cell at the deepest level, per axis (f64, so only the tree's shape depends
    /// on it).
    #[inline(always)]
    fn deepest_cell(&self, c: Vec3) -> [u64; 3] {
        // Cells stay below 2^24. The three axes in one four-lane register, lane for lane the
        // operations of `whole_clamped` (the same values for the finite centres a build
        // checked; the fast clamps leave NaN unspecified; 0.6x the keys' time on the captures).
        let four = |v: [f64; 3]| f64x4::from([v[0], v[1], v[2], 0.0]);
        let g = (four(c.as_dvec3().to_array()) - four(self.deep_min)) * four(self.deep_scale);
        let w = g
            .fast_max(f64x4::ZERO)
            .fast_min(four(self.deep_max))
            .floor()
            + f64x4::splat(TWO_52);
        let w = w.to_array();
        per_axis(|a| w[a].to_bits() & ((1 << 32) - 1))
    }

    /// [`Levels::path_key`] the slow way, one depth at a time (the definition; for tests).
    #[cfg(test)]
    fn path_key_by_depth(&self, c: Vec3) -> u64 {
        let full = self.bits[MAX_DEPTH];
        let q = self.deepest_cell(c);
        let mut key = 0u64;
        for d in 0..MAX_DEPTH {
            let a = self.axis[d] as usize;
            if a == 3 {
                break;
            }
            // The split at depth d decides bit number bits[d+1][a] of axis a, counted from the top.
            let bit = (q[a] >> (full[a] - self.bits[d + 1][a])) & 1;
            key |= bit << (63 - d);
        }
        key
    }

    /// The split paths of `centers[first..]`, one per entry of `out`, each with its index: by
    /// bit deposits where the CPU has them fast ([`deposits_fast`]; 0.6-0.7x the time of the
    /// table lookups on the captures), else by [`Levels::path_key`]. The same keys either way.
    pub fn path_keys(&self, centers: &[[f32; 3]], first: usize, out: &mut [(u64, u32)]) {
        #[cfg(target_arch = "x86_64")]
        if deposits_fast() {
            // SAFETY: `deposits_fast` found BMI2 on this CPU.
            unsafe { self.path_keys_by_deposit(centers, first, out) };
            return;
        }
        for (k, o) in out.iter_mut().enumerate() {
            let i = first + k;
            *o = (self.path_key(Vec3::from_array(centers[i])), i as u32);
        }
    }

    /// [`Levels::path_keys`] by one bit deposit (`pdep`) per axis.
    ///
    /// # Safety
    /// The CPU has BMI2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "bmi2")]
    unsafe fn path_keys_by_deposit(
        &self,
        centers: &[[f32; 3]],
        first: usize,
        out: &mut [(u64, u32)],
    ) {
        use std::arch::x86_64::_pdep_u64;
        let [dx, dy, dz] = self.deposit;
        for (k, o) in out.iter_mut().enumerate() {
            let i = first + k;
            let [x, y, z] = self.deepest_cell(Vec3::from_array(centers[i]));
            *o = (
                _pdep_u64(x, dx) | _pdep_u64(y, dy) | _pdep_u64(z, dz),
                i as u32,
            );
        }
    }

    /// Cell coordinates at `depth` of a node whose photons share `key`'s first `depth` bits.
    pub fn node_cell(&self, key: u64, depth: usize) -> [u32; 3] {
        let mut c = [0u32; 3];
        for d in 0..depth {
            let a = self.axis[d] as usize;
            if a < 3 {
                c[a] = (c[a] << 1) | ((key >> (63 - d)) & 1) as u32;
            }
        }
        c
    }

    /// Extra splits per axis from `from` down to `to`.
    pub fn delta(&self, from: usize, to: usize) -> [u8; 3] {
        per_axis(|a| self.bits[to][a] - self.bits[from][a])
    }
}

/// What the build counts at one depth below a table's node (relative depth `rel`).
#[derive(Clone, Copy, Debug, Default)]
pub struct DepthCounters {
    /// Kd nodes at this depth (non-empty cells of the grid there).
    pub nodes: u64,
    /// Of them, leaves.
    pub leaf_nodes: u64,
    /// Cell references the chunks' sphere bounds need at this depth.
    pub refs: f64,
    /// Chunks that would cover too many cells and go to the overflow list.
    pub overflow: f64,
}

/// The paper's rule: the depth with the most leaves (ties: the deeper one) among the depths
/// `1..=max_rel` that `admissible` accepts; admissibility only shrinks with depth, so the
/// deepest admissible depth is found by bisection, and depth 1 is always allowed.
pub fn paper_rule(leaves_at: &[u64], max_rel: usize, admissible: impl Fn(usize) -> bool) -> usize {
    let (mut lo, mut hi) = (max_rel.min(1), max_rel);
    while lo < hi {
        let mid = (lo + hi).div_ceil(2);
        if admissible(mid) {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    let mut best = 0;
    let mut best_leaves = 0;
    for (rel, &l) in leaves_at.iter().enumerate().take(lo + 1).skip(1) {
        if l >= best_leaves {
            best = rel;
            best_leaves = l;
        }
    }
    best
}

/// Cost of reading one cache line at random (a bucket probe), in the model's unit.
const LINE: f64 = 1.0;
/// A block of 16 references: 96 bytes of quantised bounds compared in a few instructions, the
/// blocks of a list consecutive, so that the hardware prefetcher streams them behind the first.
/// What that costs against a random line depends on where the store lives (see
/// [`CostWeights::for_store`]): in a store that stays in the last-level cache a random line is
/// a cache hit, and a block costs `BLOCK_CACHED` of it; in one far larger a random line goes to
/// memory, and a block costs `BLOCK_UNCACHED`.
const BLOCK_CACHED: f64 = 0.4 * LINE;
const BLOCK_UNCACHED: f64 = 0.1 * LINE;
/// Stores up to this footprint count as cached, from this one on as uncached (a last-level
/// cache of a few to a few tens of megabytes, shared by the cores).
const CACHED_BYTES: f64 = 4.0 * (1 << 20) as f64;
const UNCACHED_BYTES: f64 = 32.0 * (1 << 20) as f64;
/// A hash tree's bytes per photon, about (photons, ids, lists and tables): for its footprint.
const STORE_BYTES_PER_PHOTON: f64 = 30.0;

/// The cost model's weights for one store.
#[derive(Clone, Copy, Debug)]
pub struct CostWeights {
    /// The cost of scanning one more block of a cell list, in lines read at random.
    pub block: f64,
}

impl CostWeights {
    /// For a store of `photons` photons: the block's cost falls from `BLOCK_CACHED` to
    /// `BLOCK_UNCACHED` as the footprint grows from `CACHED_BYTES` to `UNCACHED_BYTES`, linearly
    /// in its logarithm. (Measured: on 1M-photon sets, tables one to four levels shallower than
    /// the cached weight chooses answer points up to 1.15x faster in less memory; on captures
    /// of 34k-150k photons the uncached weight's choice was up to 1.06x slower.)
    pub fn for_store(photons: u64) -> CostWeights {
        let bytes = photons as f64 * STORE_BYTES_PER_PHOTON;
        let t = ((bytes / CACHED_BYTES).log2() / (UNCACHED_BYTES / CACHED_BYTES).log2())
            .clamp(0.0, 1.0);
        CostWeights {
            block: BLOCK_CACHED * (BLOCK_UNCACHED / BLOCK_CACHED).powf(t),
        }
    }
}
/// Bytes of one block of 16 references in a cell list: a list takes whole blocks.
const BLOCK_BYTES: f64 = 160.0;
/// Bytes of one table entry: 64-byte buckets of 8 slots at a load of at most 3/4.
const ENTRY_BYTES: f64 = 64.0 / 6.0;
/// What one byte per photon of memory is worth in query cost (lines per query).
const BYTE_WEIGHT: f64 = 0.2;
/// The most a table may cost in bytes per photon of its subtree, as [`point_cost`] counts
/// them, unless no depth is within it. The photons take about 21 bytes each and the wide tree
/// about 4.5, so this keeps the model's estimate of a store within about 1.5x the kd-tree's
/// 25 (the build checks the tables as built, see `Tables::build`). Without it, spheres
/// that cover many cells (radii over a 1000x range) make the weight above, small beside a
/// query's long lists, buy a 1.14x faster point with 3.2x the memory (118 bytes a photon).
pub const TABLE_BYTES_CAP: f64 = 12.0;

/// Expected cost of a point query that reaches this table, in cache lines, if it is laid
/// `rel` levels down, and the memory it costs per photon (whole blocks per cell list). A query
/// probes one bucket (the load keeps probes at about one), scans the cell list of its cell, and
/// scans the overflow list. Lists are estimated as the references over the non-empty cells,
/// where a leaf above the depth covers all of its sub-cells (`shallow`, carried from the depths
/// above). Photon tests (chunks whose bounds hold the point) hardly depend on the depth, and
/// segments use the wide tree whatever the tables, so neither moves the choice.
pub fn point_cost(
    c: &DepthCounters,
    shallow: f64,
    photons: u64,
    weights: CostWeights,
) -> (f64, f64) {
    let cells = (c.nodes as f64 + shallow).max(1.0);
    let list = c.refs / cells;
    let block = weights.block;
    let query = LINE + block * (list / 16.0).max(1.0) + block * (c.overflow / 16.0).ceil();
    let bytes = cells * ((list / 16.0).ceil().max(1.0) * BLOCK_BYTES + ENTRY_BYTES)
        + (c.overflow / 16.0).ceil() * BLOCK_BYTES;
    (query, bytes / photons.max(1) as f64)
}

/// Costs within this fraction of the least count as equal.
const TOLERANCE: f64 = 0.03;

/// A table depth the cost model chose: `rel` levels below the table's node, and its cost (query
/// lines plus memory, as [`cost_model`] weighs them) for a query that reaches the table.
#[derive(Clone, Copy, Debug)]
pub struct Choice {
    pub rel: usize,
    pub cost: f64,
    /// Its memory, bytes per photon.
    pub bytes: f64,
}

/// The depth in `1..=max_rel` with the least expected query cost plus memory
/// (`BYTE_WEIGHT` lines per byte per photon), from the counters of each depth, among the depths
/// within `TABLE_BYTES_CAP` (the one with the least memory if none is). The optimum is
/// often flat over two or three depths, so among the depths within `TOLERANCE` of the least
/// cost the one with the least memory wins: the choice stays put when the input changes a
/// little. Depths are visited from the top; once the cost has stayed above twice the least
/// for three depths in a row (memory mostly grows further down), the rest are not counted.
pub fn cost_model(
    counters: impl Fn(usize) -> DepthCounters,
    photons: u64,
    max_rel: usize,
    weights: CostWeights,
    cap: f64,
) -> Choice {
    let mut costs: Vec<(f64, f64)> = Vec::with_capacity(max_rel);
    let mut shallow = 0.0;
    let mut least = f64::INFINITY;
    let mut above = 0;
    for rel in 1..=max_rel {
        let c = counters(rel);
        let (query, bytes) = point_cost(&c, shallow, photons, weights);
        let cost = query + BYTE_WEIGHT * bytes;
        costs.push((cost, bytes));
        shallow = 2.0 * (shallow + c.leaf_nodes as f64);
        if bytes <= cap {
            least = least.min(cost);
        }
        above = if cost > 2.0 * least { above + 1 } else { 0 };
        if above == 3 {
            break;
        }
    }
    // Within the cap and near the least cost, the least memory; if no depth is within the
    // cap, the least memory outright.
    let within = least < f64::INFINITY;
    costs
        .iter()
        .enumerate()
        .filter(|(_, c)| !within || (c.1 <= cap && c.0 <= least * (1.0 + TOLERANCE)))
        .min_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
        .map_or(
            Choice {
                rel: max_rel.min(1),
                cost: f64::INFINITY,
                bytes: 0.0,
            },
            |(k, c)| Choice {
                rel: k + 1,
                cost: c.0,
                bytes: c.1,
            },
        )
}

/// A lower bound of every table's cost as [`cost_model`] weighs it: one probe and one block
/// of its cell list (memory costs more, never less). A node whose chunks listed cost no more
/// than this keeps them listed without planning a table for it.
pub fn least_table_cost(weights: CostWeights) -> f64 {
    LINE + weights.block
}

/// The cost (as [`cost_model`] weighs it) of listing `chunks` chunks of `photons` photons in one
/// cell instead of giving them a next-level table: the list's blocks to scan and keep.
pub fn listed_cost(chunks: u64, photons: u64, weights: CostWeights) -> f64 {
    let blocks = (chunks as f64 / 16.0).ceil().max(1.0);
    weights.block * blocks + BYTE_WEIGHT * blocks * BLOCK_BYTES / photons.max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_from_the_deepest_level_equal_the_cells_of_each_depth() {
        let levels = Levels::new(&Aabb {
            min: Vec3::new(-5.0, 0.0, 1.0),
            max: Vec3::new(300.0, 0.01, 2.0),
        });
        let mut rng = crate::test_rng::xorshift(0x853c_49e6_748f_ea9b);
        let mut next = move || {
            let state = rng();
            // Inside [0, 1], with the ends and a little beyond them now and then.
            match state % 50 {
                0 => 0.0,
                1 => 1.0,
                2 => -1e-3,
                3 => 1.0 + 1e-3,
                _ => (state >> 40) as f32 / (1u64 << 24) as f32,
            }
        };
        for _ in 0..20_000 {
            let u = Vec3::new(next(), next(), next());
            let deep = levels.deep_cell(u);
            for depth in 0..=30 {
                assert_eq!(
                    levels.cell_of_deep(deep, depth),
                    levels.cell(u, depth),
                    "{u} at {depth}"
                );
            }
        }
    }

    #[test]
    fn a_block_weighs_less_as_the_store_outgrows_the_cache() {
        let block = |n: u64| CostWeights::for_store(n).block;
        assert_eq!(block(0), BLOCK_CACHED);
        assert_eq!(block(10_000), BLOCK_CACHED);
        assert!((block(1 << 30) - BLOCK_UNCACHED).abs() < 1e-12);
        let mut last = block(1);
        let mut n = 1_000.0f64;
        while n < 1e10 {
            let b = block(n as u64);
            assert!(b <= last && b >= BLOCK_UNCACHED, "{n}: {b} after {last}");
            last = b;
            n *= 1.3;
        }
        // Listing chunks costs more the more blocks they fill, and never less than one block.
        let w = CostWeights::for_store(1_000_000);
        assert_eq!(listed_cost(1, 100, w), listed_cost(16, 100, w));
        assert!(listed_cost(17, 100, w) > listed_cost(16, 100, w));
        assert!(listed_cost(0, 100, w) > 0.0);
    }

    /// Spheres far larger than the cells: each depth down halves the lists and quadruples the
    /// references. Uncapped, the model takes the depth whose memory is past the cap; capped, the
    /// cheapest depth within it; with every depth past the cap, the least memory.
    #[test]
    fn the_cost_model_keeps_tables_within_their_memory_cap() {
        let photons = 100_000;
        let w = CostWeights::for_store(photons);
        let counters = |rel: usize| DepthCounters {
            nodes: 8u64.pow(rel as u32),
            leaf_nodes: 0,
            refs: 2500.0 * 4f64.powi(rel as i32),
            overflow: 0.0,
        };
        let bytes = |rel: usize| point_cost(&counters(rel), 0.0, photons, w).1;
        let uncapped = cost_model(counters, photons, 6, w, f64::INFINITY);
        assert!(bytes(uncapped.rel) > TABLE_BYTES_CAP, "{uncapped:?}");
        let capped = cost_model(counters, photons, 6, w, TABLE_BYTES_CAP);
        assert!(
            capped.rel < uncapped.rel && capped.bytes <= TABLE_BYTES_CAP,
            "{capped:?}"
        );
        assert_eq!(capped.bytes, bytes(capped.rel));
        // No depth within the cap costs less by more than the tolerance.
        for rel in 1..=6 {
            let c = point_cost(&counters(rel), 0.0, photons, w);
            let cost = c.0 + BYTE_WEIGHT * c.1;
            assert!(
                c.1 > TABLE_BYTES_CAP || cost * (1.0 + TOLERANCE) >= capped.cost,
                "depth {rel}: {c:?}"
            );
        }
        // Every depth past the cap: the least memory, here the deepest (lists shorten faster
        // than the cells multiply), not the first.
        let shrinking = |rel: usize| DepthCounters {
            nodes: 1 << rel,
            leaf_nodes: 0,
            refs: 1e7 / 4f64.powi(rel as i32),
            overflow: 0.0,
        };
        let memory = |rel: usize| point_cost(&shrinking(rel), 0.0, photons, w).1;
        assert!((1..6).all(|r| memory(r) > memory(6)));
        let tight = cost_model(shrinking, photons, 6, w, 1e-3);
        assert_eq!(tight.rel, 6, "{tight:?}");
    }

    #[test]
    fn table_keys_equal_the_split_path() {
        // Flat, long and cubic bounds give different axis orders and bit counts per axis.
        let boxes = [
            Aabb {
                min: Vec3::ZERO,
                max: Vec3::ONE,
            },
            Aabb {
                min: Vec3::new(-5.0, 0.0, 1.0),
                max: Vec3::new(300.0, 0.01, 2.0),
            },
            Aabb {
                min: Vec3::splat(-1e5),
                max: Vec3::new(1e5, -99_999.0, 1e5),
            },
        ];
        let mut next = crate::test_rng::unit_f32s(0x9e37_79b9_7f4a_7c15);
        for b in &boxes {
            let lv = Levels::new(b);
            let e = b.extent();
            for _ in 0..20_000 {
                // Inside, on the faces, and a little outside (clamped).
                let u = Vec3::new(next(), next(), next()) * 1.2 - Vec3::splat(0.1);
                let c = b.min + u * e;
                assert_eq!(lv.path_key(c), lv.path_key_by_depth(c), "{c:?} in {b:?}");
                let mut by_batch = [(0, 0)];
                lv.path_keys(&[c.to_array()], 0, &mut by_batch);
                assert_eq!(by_batch[0], (lv.path_key_by_depth(c), 0), "{c:?} in {b:?}");
            }
            // The deepest cells against their definition, clamps included.
            for _ in 0..5_000 {
                let u = Vec3::new(next(), next(), next()) * 3.0 - Vec3::splat(1.0);
                let c = b.min + u * e;
                let cells = per_axis(|a| {
                    let g = (c[a] as f64 - lv.deep_min[a]) * lv.deep_scale[a];
                    g.clamp(0.0, lv.deep_max[a]).floor() as u64
                });
                assert_eq!(lv.deepest_cell(c), cells, "{c:?} in {b:?}");
            }
            assert_eq!(lv.path_key(b.max), lv.path_key_by_depth(b.max));
            assert_eq!(lv.path_key(b.min), lv.path_key_by_depth(b.min));
        }
    }

    fn splits(lv: &Levels) -> Vec<u8> {
        lv.axis.to_vec()
    }

    /// Centres on a plane whose balls make the bounds tall: the plane's axis is split only
    /// once the others are exhausted, so no cell face of the tables' depths lies on the plane.
    #[test]
    fn an_axis_the_centres_do_not_spread_along_is_split_last() {
        let bounds = Aabb {
            min: Vec3::new(-1e4, -2e3, -1e4),
            max: Vec3::new(1e4, 2e3, 1e4),
        };
        let flat = Levels::over(&bounds, Vec3::new(2e4, 0.0, 2e4));
        let first_y = flat.axis.iter().position(|&a| a == 1).unwrap();
        assert_eq!(first_y, 2 * MAX_AXIS_BITS as usize, "{:?}", splits(&flat));
        assert_eq!(flat.bits[first_y], [MAX_AXIS_BITS, 0, MAX_AXIS_BITS]);
        // As far as the bounds go, y would have been split seventh, through the plane.
        let tall = Levels::new(&bounds);
        assert_eq!(&splits(&tall)[..7], &[0, 2, 0, 2, 0, 2, 1]);
    }

    /// Where the centres spread over the whole bounds, or over all but the balls' reach past
    /// them on a cube-like box, the order is that of the bounds alone.
    #[test]
    fn centres_spread_over_the_bounds_split_as_the_bounds() {
        let bounds = Aabb {
            min: Vec3::new(-0.05, -0.05, -0.05),
            max: Vec3::new(4.05, 2.65, 5.05),
        };
        let by_bounds = Levels::new(&bounds);
        let by_centres = Levels::over(&bounds, Vec3::new(4.0, 2.6, 5.0));
        assert_eq!(splits(&by_bounds), splits(&by_centres));
        assert_eq!(by_bounds.bits, by_centres.bits);
    }
}
