//! One uniform grid stored as a hash table: pbrt's SPPM grid, done with flat arrays.
//!
//! Cell edge = `grid_cell_scale` times the largest radius (pbrt's rule, applied to the inflated
//! sphere bounds), so a ball overlaps at most 3 cells per axis. Each photon is referenced from every cell its (inflated) sphere bounds
//! overlap; a cell's references are one contiguous run of photon slots (CSR). Photon slots are
//! sorted by the cell of their centre, so a cell's references are mostly near each other.
//! Only non-empty cells are stored, in an open-addressing table of 64-bit cell keys.

use super::dda::{Dda, Grid};
use super::scratch::with_mailbox;
use super::{
    digest_words, vec_bytes, Input, PhotonSoa, PhotonStore, StoreKind, StoreParams, StoreStats,
};
use crate::geom::{per_axis, Aabb, Segment, SegmentHit};
use glam::Vec3;
use rayon::prelude::*;

const EMPTY_KEY: u64 = u64::MAX;
const AXIS_BITS: u32 = 21;
const MAX_RES: u32 = 1 << 20;
/// The grid's pruning margin, relative to the extent of the spheres' bounds: 20 times the
/// rounding that the segment guard lets a walked segment have (see `SEGMENT_REACH_REL`).
pub(crate) const GRID_MARGIN_REL: f32 = 1e-5;

pub struct HashedGrid {
    photons: PhotonSoa,
    bounds: Aabb,
    inv_cell: Vec3,
    res: [u32; 3],
    /// Open-addressing table: key per slot, and the cell's index into `cell_start`.
    keys: Vec<u64>,
    vals: Vec<u32>,
    shift: u32,
    /// CSR: cell `c` references slots `refs[cell_start[c]..cell_start[c + 1]]`.
    cell_start: Vec<u32>,
    refs: Vec<u32>,
    max_probe: u32,
    mean_probe: f32,
}

#[inline(always)]
fn hash(key: u64, shift: u32) -> usize {
    (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> shift) as usize
}

fn pack(c: [u32; 3]) -> u64 {
    c[0] as u64 | (c[1] as u64) << AXIS_BITS | (c[2] as u64) << (2 * AXIS_BITS)
}

impl HashedGrid {
    pub(crate) fn build(input: &Input, params: &StoreParams) -> Self {
        // Its own margin: the walk over the cells in f64 reaches a ball that a segment accepts
        // only through the cells of its bounds, so they must hold the rounding the segment
        // guard lets through.
        let input = &input.with_margin_rel(GRID_MARGIN_REL);
        let n = input.centers.len();
        // pbrt's rule on the radius a photon is inserted with: its bounds, grown by the margin
        // and by rounding (which dominates for tiny radii far from the origin), so that a
        // photon never covers more than 3 cells per axis at scale 1.
        let reach = (0..n)
            .into_par_iter()
            .map(|i| input.sphere_bounds(i).extent().max_element() * 0.5)
            .reduce(|| 0.0, f32::max);
        let cell = (reach * params.grid_cell_scale).max(input.margin);
        let ext = if n > 0 {
            input.bounds.extent()
        } else {
            Vec3::ONE
        };
        let res = ext
            .to_array()
            .map(|e| ((e / cell).ceil() as u32).clamp(1, MAX_RES));
        let inv_cell = Vec3::new(
            res[0] as f32 / ext.x,
            res[1] as f32 / ext.y,
            res[2] as f32 / ext.z,
        );
        let mut grid = HashedGrid {
            photons: PhotonSoa::default(),
            bounds: input.bounds,
            inv_cell,
            res,
            keys: Vec::new(),
            vals: Vec::new(),
            shift: 63,
            cell_start: vec![0],
            refs: Vec::new(),
            max_probe: 0,
            mean_probe: 0.0,
        };
        // Slots in order of the centre's cell, ties by id.
        let mut order: Vec<(u64, u32)> = (0..n as u32)
            .into_par_iter()
            .map(|i| (pack(grid.cell_of(input.center(i as usize))), i))
            .collect();
        order.par_sort_unstable();
        let order: Vec<u32> = order.into_iter().map(|(_, i)| i).collect();
        grid.photons = PhotonSoa::gather(input.centers, input.radii, &order);

        // (cell key, slot) for every cell each sphere overlaps, grouped by cell.
        let mut pairs: Vec<(u64, u32)> = order
            .par_iter()
            .enumerate()
            .flat_map_iter(|(slot, &id)| {
                let b = input.sphere_bounds(id as usize);
                let (lo, hi) = (grid.cell_of(b.min), grid.cell_of(b.max));
                (lo[2]..=hi[2]).flat_map(move |z| {
                    (lo[1]..=hi[1]).flat_map(move |y| {
                        (lo[0]..=hi[0]).map(move |x| (pack([x, y, z]), slot as u32))
                    })
                })
            })
            .collect();
        pairs.par_sort_unstable();
        grid.refs = pairs.iter().map(|p| p.1).collect();
        let mut cell_keys = Vec::new();
        for (k, p) in pairs.iter().enumerate() {
            if k == 0 || pairs[k - 1].0 != p.0 {
                if k > 0 {
                    grid.cell_start.push(k as u32);
                }
                cell_keys.push(p.0);
            }
        }
        if !pairs.is_empty() {
            grid.cell_start.push(pairs.len() as u32);
        }
        grid.fill_table(&cell_keys);
        grid
    }

    fn fill_table(&mut self, cell_keys: &[u64]) {
        let cap = (cell_keys.len() * 2).next_power_of_two().max(2);
        self.shift = 64 - cap.trailing_zeros();
        self.keys = vec![EMPTY_KEY; cap];
        self.vals = vec![0; cap];
        let mut total = 0u64;
        for (c, &key) in cell_keys.iter().enumerate() {
            let mut h = hash(key, self.shift);
            let mut probe = 1;
            while self.keys[h] != EMPTY_KEY {
                h = (h + 1) & (cap - 1);
                probe += 1;
            }
            self.keys[h] = key;
            self.vals[h] = c as u32;
            total += probe as u64;
            self.max_probe = self.max_probe.max(probe);
        }
        self.mean_probe = if cell_keys.is_empty() {
            0.0
        } else {
            total as f32 / cell_keys.len() as f32
        };
    }

    #[inline(always)]
    fn cell_of(&self, p: Vec3) -> [u32; 3] {
        let g = (p - self.bounds.min) * self.inv_cell;
        per_axis(|a| (g[a].max(0.0) as u32).min(self.res[a] - 1))
    }

    #[inline(always)]
    fn lookup(&self, key: u64) -> Option<usize> {
        let mask = self.keys.len() - 1;
        let mut h = hash(key, self.shift);
        loop {
            let k = self.keys[h];
            if k == key {
                return Some(self.vals[h] as usize);
            }
            if k == EMPTY_KEY {
                return None;
            }
            h = (h + 1) & mask;
        }
    }

    fn cell_refs(&self, cell: usize) -> &[u32] {
        &self.refs[self.cell_start[cell] as usize..self.cell_start[cell + 1] as usize]
    }
}

impl PhotonStore for HashedGrid {
    fn kind(&self) -> StoreKind {
        StoreKind::HashedGrid
    }

    fn len(&self) -> usize {
        self.photons.len()
    }

    fn query_point(&self, p: Vec3, out: &mut Vec<u32>) {
        if self.refs.is_empty() || !self.bounds.contains(p) {
            return;
        }
        if let Some(cell) = self.lookup(pack(self.cell_of(p))) {
            for &slot in self.cell_refs(cell) {
                if self.photons.slot_contains(slot as usize, p) {
                    out.push(self.photons.ids[slot as usize]);
                }
            }
        }
    }

    fn query_segment(&self, seg: &Segment, out: &mut Vec<SegmentHit>) {
        if self.refs.is_empty() || !seg.is_valid() {
            return;
        }
        let s = seg.to_f64();
        if super::SegmentGuard::new(&self.bounds).exceeded(&s) {
            return self.photons.collect_segment(0, self.photons.len(), &s, out);
        }
        let Some((t0, t1)) = self.bounds.clip_segment(&s, 0.0) else {
            return;
        };
        let grid = Grid {
            origin: self.bounds.min.as_dvec3().to_array(),
            scale: self.inv_cell.as_dvec3().to_array(),
            lo: [0; 3],
            hi: self.res.map(|r| r as i64 - 1),
        };
        with_mailbox(self.photons.len(), |mail| {
            for step in Dda::new(&grid, &s, t0, t1) {
                let key = pack(step.cell.map(|c| c as u32));
                if let Some(cell) = self.lookup(key) {
                    for &slot in self.cell_refs(cell) {
                        if mail.first_visit(slot as usize) {
                            if let Some(h) = self.photons.slot_segment(slot as usize, &s) {
                                out.push(h);
                            }
                        }
                    }
                }
            }
        });
    }

    fn stats(&self) -> StoreStats {
        let n = self.photons.len();
        let cells = self.cell_start.len() - 1;
        StoreStats {
            bytes: self.photons.bytes()
                + vec_bytes(&self.keys)
                + vec_bytes(&self.vals)
                + vec_bytes(&self.cell_start)
                + vec_bytes(&self.refs),
            photons: n,
            leaves: cells,
            max_depth: 0,
            tables_per_level: [u32::from(cells > 0), 0, 0, 0],
            mean_probe: self.mean_probe,
            max_probe: self.max_probe,
            refs_per_photon: if n > 0 {
                self.refs.len() as f32 / n as f32
            } else {
                0.0
            },
            digest: digest_words(
                2,
                self.keys
                    .iter()
                    .copied()
                    .chain(self.refs.iter().map(|&r| r as u64))
                    .chain(self.photons.ids.iter().map(|&i| i as u64)),
            ),
        }
    }
}
