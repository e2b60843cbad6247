//! Photons in blocks of eight, a chunk's photons in one block, and the kernels that test a
//! block against a point or a segment: the layout of the tree stores.

use super::placement::place_runs;
use super::{SegmentLanes, LANES, REACH_GROW};
use crate::geom::{segment_enters_ball, segment_enters_balls4, SegmentF64, SegmentHit};
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use wide::{f32x8, f64x4, CmpLe};

/// Eight photons in one 128-byte, cache-line-aligned block.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct PhotonBlock {
    pub x: [f32; LANES],
    pub y: [f32; LANES],
    pub z: [f32; LANES],
    pub r2: [f32; LANES],
}

impl PhotonBlock {
    /// Unused lanes: `r2 = -1` never matches.
    const EMPTY: PhotonBlock = PhotonBlock {
        x: [0.0; LANES],
        y: [0.0; LANES],
        z: [0.0; LANES],
        r2: [-1.0; LANES],
    };
}

/// Photons as blocks of eight, addressed by slot (`block * 8 + lane`): the layout of the kd
/// kinds. Runs (leaves) are packed into blocks nearly in order (`place_runs`); a run of up to
/// eight photons never straddles two blocks, so it costs two cache lines, and a longer run
/// starts a block.
#[derive(Clone, Debug, Default)]
pub struct PhotonBlocks {
    blocks: Vec<PhotonBlock>,
    /// Original id per slot (`ids[block][lane]`); `u32::MAX` in unused slots.
    ids: Vec<[u32; LANES]>,
    photons: usize,
}

/// `n` copies of `value`, set out in parallel where there are threads to share it: at 1M
/// photons the photon blocks are 24 MB of fresh pages that the first write faults in, one
/// thread's serial work while the other waits (two threads: the 1M uniform set's build 1.02x
/// as fast, best of 16 taking turns; on one thread a parallel fill made the captures' builds
/// 1.01-1.03x slower than `vec!`). The builds' other large preset lists use it too.
pub(crate) fn filled<T: Clone + Send + Sync>(n: usize, value: T) -> Vec<T> {
    if rayon::current_num_threads() == 1 {
        return vec![value; n];
    }
    (0..n).into_par_iter().map(|_| value.clone()).collect()
}

/// Lane mask of slots `lo .. hi` within one block (`0 <= lo < hi <= 8`).
#[inline(always)]
fn lane_mask(lo: usize, hi: usize) -> u32 {
    ((1u32 << hi) - 1) & !((1u32 << lo) - 1)
}

impl PhotonBlocks {
    /// Lays out `order[start .. start + len]` for every run; returns the first slot of each.
    pub fn from_runs(
        centers: &[[f32; 3]],
        radii: &[f32],
        order: &[u32],
        runs: &[(u32, u32)],
    ) -> (Self, Vec<u32>) {
        let gathered: Vec<([f32; 3], f32)> = order
            .iter()
            .map(|&i| (centers[i as usize], radii[i as usize]))
            .collect();
        Self::from_gathered(&gathered, |k| order[k], runs)
    }

    /// [`PhotonBlocks::from_runs`] for photons already gathered in order: `gathered[k]` is the
    /// centre and radius of photon `id(k)`.
    pub fn from_gathered(
        gathered: &[([f32; 3], f32)],
        id: impl Fn(usize) -> u32 + Sync,
        runs: &[(u32, u32)],
    ) -> (Self, Vec<u32>) {
        let (firsts, source) = place_runs(runs);
        let blocks = source.len() / LANES;
        let mut pb = PhotonBlocks {
            blocks: filled(blocks, PhotonBlock::EMPTY),
            ids: filled(blocks, [u32::MAX; LANES]),
            photons: gathered.len(),
        };
        // Each block is made whole by one task, lane by lane from its slots' sources. (Blocks
        // returned by value and collected into the lists took 1.2-1.4x as long on the captured
        // phases; walking the runs that touch each block, listed per block, 1.4x as long.)
        const GROUP: usize = 256;
        pb.blocks
            .par_chunks_mut(GROUP)
            .zip(pb.ids.par_chunks_mut(GROUP))
            .zip(source.par_chunks(GROUP * LANES))
            .for_each(|((bs, is), from)| {
                for ((block, ids), from) in bs.iter_mut().zip(is).zip(from.chunks_exact(LANES)) {
                    for (lane, &k) in from.iter().enumerate() {
                        if k == u32::MAX {
                            continue;
                        }
                        let (c, rad) = gathered[k as usize];
                        block.x[lane] = c[0];
                        block.y[lane] = c[1];
                        block.z[lane] = c[2];
                        block.r2[lane] = rad * rad;
                        ids[lane] = id(k as usize);
                    }
                }
            });
        (pb, firsts)
    }

    pub fn len(&self) -> usize {
        self.photons
    }

    pub fn is_empty(&self) -> bool {
        self.photons == 0
    }

    /// Slots, used and unused.
    pub fn slots(&self) -> usize {
        self.ids.len() * LANES
    }

    /// Original id per slot.
    pub fn ids(&self) -> impl Iterator<Item = u32> + '_ {
        self.ids.iter().flatten().copied()
    }

    pub fn bytes(&self) -> usize {
        crate::store::vec_bytes(&self.blocks) + crate::store::vec_bytes(&self.ids)
    }

    /// Hints the cache to fetch the block and the ids of the chunk at `slot` (a run of at most
    /// eight photons, which `place_runs` puts in one block). By address, without a bounds
    /// check: a prefetch never faults.
    #[inline(always)]
    pub fn prefetch_chunk(&self, slot: usize) {
        let block = slot / LANES;
        let at = self.blocks.as_ptr() as usize + block * std::mem::size_of::<PhotonBlock>();
        crate::store::prefetch_address(at);
        crate::store::prefetch_address(at + 64);
        crate::store::prefetch_address(
            self.ids.as_ptr() as usize + block * std::mem::size_of::<[u32; LANES]>(),
        );
    }

    /// The block and lane mask of the chunk at `slot .. slot + len` (a run of at most eight
    /// photons, which `place_runs` puts in one block).
    #[inline(always)]
    fn chunk_lanes(slot: usize, len: usize) -> (usize, u32) {
        let lane = slot % LANES;
        debug_assert!(lane + len <= LANES, "a chunk straddles two blocks");
        (slot / LANES, lane_mask(lane, lane + len))
    }

    /// Calls `f(block, lane mask)` for each block that slots `slot .. slot + len` touch.
    #[inline(always)]
    fn for_blocks(slot: usize, len: usize, mut f: impl FnMut(usize, u32)) {
        let end = slot + len;
        let mut s = slot;
        while s < end {
            let b = s / LANES;
            let hi = end.min((b + 1) * LANES);
            f(b, lane_mask(s - b * LANES, hi - b * LANES));
            s = hi;
        }
    }

    /// Appends the ids of slots `slot .. slot + len` whose balls contain `p`.
    #[inline]
    pub fn collect_point(&self, slot: usize, len: usize, p: Vec3, out: &mut Vec<u32>) {
        let ps = p.to_array().map(f32x8::splat);
        Self::for_blocks(slot, len, |bi, lanes| self.point_block(bi, lanes, ps, out));
    }

    /// [`PhotonBlocks::collect_point`] for a chunk (a run of at most eight photons, which lies
    /// in one block).
    #[inline(always)]
    pub fn collect_point_chunk(&self, slot: usize, len: usize, p: Vec3, out: &mut Vec<u32>) {
        let (block, lanes) = Self::chunk_lanes(slot, len);
        self.point_block(block, lanes, p.to_array().map(f32x8::splat), out);
    }

    /// The point test of the lanes of block `bi` set in `lanes`, for the point in eight lanes.
    #[inline(always)]
    fn point_block(&self, bi: usize, lanes: u32, [px, py, pz]: [f32x8; 3], out: &mut Vec<u32>) {
        let (b, ids) = (&self.blocks[bi], &self.ids[bi]);
        // Same operations, same order as `point_in_ball`: bit-identical answers.
        let dx = px - f32x8::from(b.x);
        let dy = py - f32x8::from(b.y);
        let dz = pz - f32x8::from(b.z);
        let d2 = dx * dx + dy * dy + dz * dz;
        let mut mask = d2.cmp_le(f32x8::from(b.r2)).move_mask() as u32 & lanes;
        while mask != 0 {
            let lane = mask.trailing_zeros() as usize;
            out.push(ids[lane & (LANES - 1)]);
            mask &= mask - 1;
        }
    }

    /// Appends the hits on the segment among slots `slot .. slot + len`, with the segment's
    /// lanes made once per query. Eight lanes at a time, an f32 distance test in the local
    /// frame rejects every ball the segment certainly misses; the exact f64 predicate decides
    /// the rest.
    #[inline(always)]
    pub fn collect_segment(
        &self,
        slot: usize,
        len: usize,
        seg: &SegmentF64,
        l: &SegmentLanes,
        out: &mut Vec<SegmentHit>,
    ) {
        Self::for_blocks(slot, len, |bi, lanes| {
            self.segment_block(bi, lanes, seg, l, out)
        });
    }

    /// The segment test of the lanes of block `bi` set in `lanes`.
    #[inline(always)]
    fn segment_block(
        &self,
        bi: usize,
        lanes: u32,
        seg: &SegmentF64,
        l: &SegmentLanes,
        out: &mut Vec<SegmentHit>,
    ) {
        let (b, ids) = (&self.blocks[bi], &self.ids[bi]);
        let mut mask = Self::segment_mask(b, l) & lanes;
        // The candidates four at a time through the exact predicate, in lane order.
        while mask != 0 {
            let mut lane = [0usize; 4];
            let (mut c, mut r2) = ([[0.0f64; 4]; 3], [-1.0f64; 4]);
            let mut taken = 0;
            while mask != 0 && taken < 4 {
                let l = mask.trailing_zeros() as usize & (LANES - 1);
                mask &= mask - 1;
                lane[taken] = l;
                c[0][taken] = b.x[l] as f64;
                c[1][taken] = b.y[l] as f64;
                c[2][taken] = b.z[l] as f64;
                r2[taken] = b.r2[l] as f64;
                taken += 1;
            }
            let (mut hit, t) = segment_enters_balls4(seg, c.map(f64x4::from), f64x4::from(r2));
            while hit != 0 {
                let k = hit.trailing_zeros() as usize;
                hit &= hit - 1;
                out.push(SegmentHit {
                    id: ids[lane[k]],
                    t: t[k] as f32,
                });
            }
        }
    }

    /// The f32 test of the lanes of block `bi` set in `lanes`; the candidates go into `cand`,
    /// through the exact test whenever four are there.
    #[inline(always)]
    fn segment_block_batched(
        &self,
        bi: usize,
        lanes: u32,
        seg: &SegmentF64,
        l: &SegmentLanes,
        cand: &mut Candidates,
        out: &mut Vec<SegmentHit>,
    ) {
        let (b, ids) = (&self.blocks[bi], &self.ids[bi]);
        let mut mask = Self::segment_mask(b, l) & lanes;
        while mask != 0 {
            let lane = mask.trailing_zeros() as usize & (LANES - 1);
            mask &= mask - 1;
            // Below four: a full buffer was flushed (the mask lets the bounds checks go).
            let n = cand.n & 3;
            cand.c[0][n] = b.x[lane] as f64;
            cand.c[1][n] = b.y[lane] as f64;
            cand.c[2][n] = b.z[lane] as f64;
            cand.r2[n] = b.r2[lane] as f64;
            cand.id[n] = ids[lane];
            cand.n = n + 1;
            if cand.n == 4 {
                cand.flush(seg, out);
            }
        }
    }

    /// The segment test of a chunk (a run of at most eight photons, which lies in one block),
    /// whose candidates join those waiting in `cand` for the exact test: the caller flushes
    /// `cand` once its query's chunks are tested.
    #[inline(always)]
    pub fn collect_segment_chunk(
        &self,
        slot: usize,
        len: usize,
        seg: &SegmentF64,
        l: &SegmentLanes,
        cand: &mut Candidates,
        out: &mut Vec<SegmentHit>,
    ) {
        let (bi, lanes) = Self::chunk_lanes(slot, len);
        self.segment_block_batched(bi, lanes, seg, l, cand, out);
    }

    /// The lanes of block `b` whose balls the segment may meet: an f32 distance test in the
    /// local frame that rejects every ball the segment certainly misses.
    #[inline(always)]
    fn segment_mask(b: &PhotonBlock, l: &SegmentLanes) -> u32 {
        // Centre minus frame origin first: exact or an ulp of the extent (see LocalSegment).
        let cx = (f32x8::from(b.x) - l.origin[0]) - l.start[0];
        let cy = (f32x8::from(b.y) - l.origin[1]) - l.start[1];
        let cz = (f32x8::from(b.z) - l.origin[2]) - l.start[2];
        let [dx, dy, dz] = l.dir;
        // Closest point of the segment to each centre (finite values: the clamp needs no NaN
        // handling), with fused multiply-adds where they shorten the chain: this test only
        // prunes, with a margin of `eps` that dwarfs either rounding.
        let t = (cz.mul_add(dz, cy.mul_add(dy, cx * dx)) * l.inv_len2)
            .fast_max(f32x8::ZERO)
            .fast_min(l.t_end);
        let qx = t.mul_neg_add(dx, cx);
        let qy = t.mul_neg_add(dy, cy);
        let qz = t.mul_neg_add(dz, cz);
        let d2 = qz.mul_add(qz, qy.mul_add(qy, qx * qx));
        // The reach `r + eps`, squared. (The square root-free bound `r^2 (1 + k) + eps^2 (1 +
        // 1/k)` is as tight only where `r` is near `eps / k`: with `k = 2^-10`, the caustic
        // set's small photons, a few `eps` wide, were 1.36 candidates a hit on chords, against
        // 1.02 now, and the exact tests of the others took 10% of those queries.) Unused lanes,
        // `r2 = -1`, have a NaN reach, which no distance is within.
        let reach = f32x8::from(b.r2).sqrt() + l.eps;
        let reach2 = (reach * reach) * f32x8::splat(REACH_GROW);
        d2.cmp_le(reach2).move_mask() as u32
    }

    /// Appends the hits on the segment among all photons, by the exact predicate alone (for
    /// segments whose rounding reaches beyond a store's pruning margin).
    #[allow(clippy::needless_range_loop)] // the lane indexes five arrays
    pub fn collect_segment_all(&self, seg: &SegmentF64, out: &mut Vec<SegmentHit>) {
        for (b, ids) in self.blocks.iter().zip(&self.ids) {
            for lane in 0..LANES {
                let c = DVec3::new(b.x[lane] as f64, b.y[lane] as f64, b.z[lane] as f64);
                // Unused lanes have r2 = -1 and never match.
                if let Some(t) = segment_enters_ball(seg, c, b.r2[lane] as f64) {
                    out.push(SegmentHit {
                        id: ids[lane],
                        t: t as f32,
                    });
                }
            }
        }
    }
}

/// Candidates of a segment's exact test waiting for its four lanes to fill, across the chunks
/// of one query. The blocks tested hold about two candidates each on average (on the 1M room,
/// 16.8 candidates in 8.4 blocks tested a segment), so tested block by block the four-lane
/// test ran mostly empty: its two f64 divisions and square root cost the same for one lane as for
/// four. Gathered across the hash tree's chunks, segments ran 1.03-1.10x as fast on the
/// captures, 1.05-1.16x on the 1M sets' volume segments and 1.04-1.09x on their chords, each
/// against the block-by-block test in the same process (README, "The candidates four at a time
/// across chunks"). The kd-tree, whose leaves are tested between the steps of its walk, keeps
/// the block-by-block test: gathered across its leaves, its segments ran 1.00-1.04x slower.
#[derive(Clone, Copy, Default)]
pub struct Candidates {
    c: [[f64; 4]; 3],
    r2: [f64; 4],
    id: [u32; 4],
    n: usize,
}

impl Candidates {
    /// Whether no candidate waits (so between queries).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The exact test of the candidates waiting; appends the hits.
    #[inline(always)]
    pub fn flush(&mut self, seg: &SegmentF64, out: &mut Vec<SegmentHit>) {
        if self.n == 0 {
            return;
        }
        let (hit, t) = segment_enters_balls4(seg, self.c.map(f64x4::from), f64x4::from(self.r2));
        // Lanes past `n` hold earlier candidates, already answered.
        let mut hit = hit & ((1u32 << self.n) - 1);
        while hit != 0 {
            let k = hit.trailing_zeros() as usize & 3;
            hit &= hit - 1;
            out.push(SegmentHit {
                id: self.id[k],
                t: t[k] as f32,
            });
        }
        self.n = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::super::placement::tests::some_runs;
    use super::*;

    /// The blocks hold each run's photons at the slots `place_runs` gave it.
    #[test]
    fn the_blocks_hold_each_runs_photons_at_its_slots() {
        let (runs, start) = some_runs();
        let (firsts, _) = place_runs(&runs);
        let centers: Vec<[f32; 3]> = (0..start).map(|i| [i as f32, 0.0, 0.0]).collect();
        let radii = vec![1.0; start as usize];
        let order: Vec<u32> = (0..start).collect();
        let (pb, firsts2) = PhotonBlocks::from_runs(&centers, &radii, &order, &runs);
        assert_eq!(firsts, firsts2);
        for (&(s, len), &f) in runs.iter().zip(&firsts) {
            for k in 0..len as usize {
                let slot = f as usize + k;
                assert_eq!(pb.ids[slot / LANES][slot % LANES], s + k as u32);
                assert_eq!(
                    pb.blocks[slot / LANES].x[slot % LANES],
                    (s as usize + k) as f32
                );
            }
        }
    }

    /// The block test keeps every ball that the exact predicate finds a segment entering,
    /// for radii from a thousandth of the tolerance `eps` to ten thousand of it (where the
    /// reach is most of the radius, or almost none of it), with segments passing at the
    /// radius, just inside and just outside, through stores at and far from the origin.
    #[test]
    fn the_segment_block_test_keeps_every_ball_entered() {
        use crate::geom::{
            segment_enters_ball, Aabb, ClipBox, LocalSegment, Segment, SEGMENT_EPS_REL,
        };
        let mut next = crate::test_rng::unit_f32s(0x0dd_ba11_5eed);
        let (mut entered, mut near) = (0usize, 0usize);
        for (side, shift) in [(1.0f32, 0.0f32), (1e3, 0.0), (1.0, 2e4), (3e5, -1e6)] {
            let corner = Vec3::new(0.3, -0.7, 0.1) * shift;
            let eps_of = |b: &Aabb| SEGMENT_EPS_REL * b.extent().max_element();
            let cube = Aabb {
                min: corner,
                max: corner + Vec3::splat(side),
            };
            for round in 0..300 {
                let centers: Vec<[f32; 3]> = (0..LANES)
                    .map(|_| (corner + Vec3::new(next(), next(), next()) * side).to_array())
                    .collect();
                let radii: Vec<f32> = (0..LANES)
                    .map(|_| eps_of(&cube) * 10f32.powf(next() * 7.0 - 3.0))
                    .collect();
                // The store's bounds hold every ball, as a store's do.
                let balls = centers
                    .iter()
                    .zip(&radii)
                    .map(|(c, &r)| (Vec3::from(*c), r));
                let bounds = Aabb::inflated_sphere_bounds_union(balls, 0.0).union(&cube);
                let (clip, eps) = (ClipBox::new(&bounds), eps_of(&bounds));
                let order: Vec<u32> = (0..LANES as u32).collect();
                let (pb, _) = PhotonBlocks::from_runs(&centers, &radii, &order, &[(0, 8)]);
                // Aimed past one ball at its radius times `pass` from its centre.
                let k = round % LANES;
                let c = Vec3::from(centers[k]);
                let d = Vec3::new(next() - 0.5, next() - 0.5, next() - 0.5).normalize_or(Vec3::X);
                let across = d.any_orthonormal_vector();
                let pass = [0.0, 0.5, 0.999, 1.0, 1.001, 1.5][round % 6];
                let back = side * [0.0, 0.5, 2.0][round % 3];
                let o = c + across * (radii[k] * pass) - d * back;
                let seg = Segment::new(o, d, 0.0, back + side * next()).to_f64();
                let Some(local) = LocalSegment::clip(&seg, &clip) else {
                    continue;
                };
                let (mut out, mut cand) = (Vec::new(), Candidates::default());
                let lanes = SegmentLanes::new(&local);
                pb.collect_segment_chunk(0, LANES, &seg, &lanes, &mut cand, &mut out);
                cand.flush(&seg, &mut out);
                let found: Vec<u32> = out.iter().map(|h| h.id).collect();
                for (i, (c, r)) in centers.iter().zip(&radii).enumerate() {
                    let r2 = (r * r) as f64;
                    if segment_enters_ball(&seg, Vec3::from(*c).as_dvec3(), r2).is_some() {
                        entered += 1;
                        near += (pass >= 0.999 && i == k) as usize;
                        assert!(
                            found.contains(&(i as u32)),
                            "ball {i} (r = {r}, eps {eps}) lost"
                        );
                    }
                }
            }
        }
        assert!(
            entered > 400 && near > 150,
            "{entered} balls entered, {near} at the radius"
        );
    }
}
