//! Leaves grouped by radius: in a leaf whose radii vary widely, chunks cut along the split
//! path each have a box the size of their largest ball; ordered by radius, the large balls
//! share a chunk and the others' boxes shrink ([`group_radii`]).

use super::kd::{KdNode, NONE};
use super::refs::MAX_LEAF;
use glam::Vec3;
use rayon::prelude::*;

/// A leaf's radii must spread by at least this factor for [`group_radii`] to try them in
/// order: balls of similar radii are best left in split-path order, since their boxes are as
/// large as their centres' spread.
const SPREAD_RADII: f32 = 2.0;

/// Leaves of at most this many photons may have their photons grouped by radius
/// ([`group_radii`]; two or more chunks: nine and more).
const GROUPED_LEAF: usize = 64;

/// Groups the photons of leaves of two or more chunks by radius where that makes their
/// chunks smaller ([`group_leaf`]), if it does so on a sample of the leaves by at least
/// [`GROUPING_GAIN`] of their chunks' box areas: elsewhere (radii that vary little inside a
/// leaf, as where they follow the photons' density) the leaves stay as they are, for the cost
/// of the sample alone. `sorted` (key and index) and `gathered` (centre and radius) are the
/// photons in split-path order; each leaf is one task.
pub(super) fn group_radii(
    nodes: &[KdNode],
    sorted: &mut [(u64, u32)],
    gathered: &mut [([f32; 3], f32)],
) {
    let leaf = |nd: &&KdNode| {
        nd.leaf != NONE && (MAX_LEAF as usize + 1..=GROUPED_LEAF).contains(&(nd.photons as usize))
    };
    // The sample: the first such leaf at or after each of evenly spaced nodes (a pass over
    // every node costs more than the sample's leaves).
    let (mut before, mut after) = (0.0, 0.0);
    let sampled = (0..GROUPING_SAMPLE).filter_map(|k| {
        let from = k * nodes.len() / GROUPING_SAMPLE;
        nodes[from..].iter().take(GROUPING_SCAN).find(leaf)
    });
    for nd in sampled {
        let balls = &gathered[nd.start as usize..(nd.start + nd.photons) as usize];
        let (spatial, grouped) = match radius_grouping(balls) {
            Some(g) => (g.spatial, g.grouped.min(g.spatial)),
            None => {
                let spatial = chunk_areas(balls.iter().copied(), balls.len());
                (spatial, spatial)
            }
        };
        (before, after) = (before + spatial, after + grouped);
    }
    if after > (1.0 - GROUPING_GAIN) * before {
        return;
    }
    let mut leaves = Vec::new();
    let (mut rest_s, mut rest_g, mut at) = (sorted, gathered, 0usize);
    for nd in nodes.iter().filter(leaf) {
        let (skip, len) = (nd.start as usize - at, nd.photons as usize);
        let (leaf_s, tail_s) = std::mem::take(&mut rest_s)[skip..].split_at_mut(len);
        let (leaf_g, tail_g) = std::mem::take(&mut rest_g)[skip..].split_at_mut(len);
        leaves.push((leaf_s, leaf_g));
        (rest_s, rest_g, at) = (tail_s, tail_g, nd.start as usize + len);
    }
    leaves
        .into_par_iter()
        .for_each(|(leaf_s, leaf_g)| group_leaf(leaf_s, leaf_g));
}

/// Leaves sampled to decide whether [`group_radii`] groups any.
const GROUPING_SAMPLE: usize = 64;
/// Nodes looked through from each sampled place for a leaf to sample.
const GROUPING_SCAN: usize = 16;

/// How much smaller the sampled leaves' chunks must be in sum, in box area, for
/// [`group_radii`] to group the leaves. The captures, whose radii follow the photons' density,
/// sample 0-2% smaller, and grouped they took 0.5-0.6 ms more of a 4.4-5 ms build for queries
/// 1.00-1.05x as fast; `wide-radii` (radii over a 1000x range) samples 43% smaller, and its
/// queries ran 1.25-1.57x as fast.
const GROUPING_GAIN: f64 = 0.1;

/// A leaf's photons in order of radius, and the sums of its chunks' box areas in that order
/// and in split-path order.
struct RadiusGrouping {
    /// Places in the leaf (the first `len` of them), largest radius first and in split-path
    /// order among equal radii.
    order: [u8; GROUPED_LEAF],
    grouped: f64,
    spatial: f64,
}

/// The leaf's photons (at most [`GROUPED_LEAF`]) ordered by radius, with the chunk areas of both
/// orders; `None` if its radii spread by less than [`SPREAD_RADII`].
fn radius_grouping(balls: &[([f32; 3], f32)]) -> Option<RadiusGrouping> {
    let len = balls.len();
    let (least, most) = balls.iter().fold((f32::INFINITY, 0.0f32), |(lo, hi), b| {
        (lo.min(b.1), hi.max(b.1))
    });
    if most < SPREAD_RADII * least {
        return None;
    }
    // A radius's bits (radii are not negative) above the photon's place, inverted.
    let mut keys = [0u64; GROUPED_LEAF];
    for (k, (key, b)) in keys.iter_mut().zip(balls).enumerate() {
        *key = !(((b.1.to_bits() as u64) << 8) | (255 - k as u64));
    }
    keys[..len].sort_unstable();
    let mut order = [0u8; GROUPED_LEAF];
    for (o, &key) in order.iter_mut().zip(&keys[..len]) {
        *o = (255 - (!key & 0xff)) as u8;
    }
    Some(RadiusGrouping {
        order,
        grouped: chunk_areas(order[..len].iter().map(|&k| balls[k as usize]), len),
        spatial: chunk_areas(balls.iter().copied(), len),
    })
}

/// Orders the photons of a leaf of two or more chunks by radius, largest first, where that
/// makes the sum of its chunks' box areas smaller: by Cauchy-Crofton, a random line meets a
/// convex body with odds in proportion to its surface, so the sum is what segments pay in
/// chunks opened (and points, through the boxes' volumes, pay likewise). The chunks are cut
/// along the split path, so a leaf whose radii vary widely gives every chunk a box the size of
/// its largest ball; grouped, the large balls share one chunk and the others' boxes shrink.
/// Only the order inside the leaf changes: its photons share the key prefix of its node, so
/// no node, key or chunk length changes. `leaf_s` and `leaf_g` are its photons (key and
/// index; centre and radius).
fn group_leaf(leaf_s: &mut [(u64, u32)], leaf_g: &mut [([f32; 3], f32)]) {
    let len = leaf_g.len();
    let Some(g) = radius_grouping(leaf_g).filter(|g| g.grouped < g.spatial) else {
        return;
    };
    let (mut was_s, mut was_g) = ([(0, 0); GROUPED_LEAF], [([0.0; 3], 0.0); GROUPED_LEAF]);
    was_s[..len].copy_from_slice(leaf_s);
    was_g[..len].copy_from_slice(leaf_g);
    for (k, &from) in g.order[..len].iter().enumerate() {
        leaf_s[k] = was_s[from as usize];
        leaf_g[k] = was_g[from as usize];
    }
}

/// The sum of the box areas of the chunks that the leaf's `len` balls, in this order, are cut
/// into (as [`Kd::split`] cuts a leaf): the extents in f32, their products summed in f64.
fn chunk_areas(balls: impl Iterator<Item = ([f32; 3], f32)>, len: usize) -> f64 {
    let mut balls = balls;
    let mut sum = 0.0;
    let mut left = len;
    while left > 0 {
        let n = left.min(MAX_LEAF as usize);
        let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
        for (c, r) in balls.by_ref().take(n) {
            lo = lo.min(Vec3::from(c) - r);
            hi = hi.max(Vec3::from(c) + r);
        }
        let e = (hi - lo).as_dvec3();
        sum += e.x * e.y + e.y * e.z + e.z * e.x;
        left -= n;
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A leaf whose chunks each hold one large ball among small ones is grouped: the large
    /// balls come first, in their split-path order, the sum of the chunks' box areas falls,
    /// and each photon's key and index move with its ball. A leaf of similar radii stays as
    /// it came, and so does one whose order by radius would make larger chunks.
    #[test]
    fn a_leaf_of_mixed_radii_groups_its_large_balls() {
        let mut next = crate::test_rng::unit_f32s(0xbb67_ae85_84ca_a73b);
        let n = 32;
        let balls: Vec<([f32; 3], f32)> = (0..n)
            .map(|k| {
                let c = [k as f32 * 0.1, next() * 0.1, next() * 0.1];
                (
                    c,
                    if k % 8 == 3 {
                        1.0
                    } else {
                        0.01 + 0.01 * next()
                    },
                )
            })
            .collect();
        let sorted: Vec<(u64, u32)> = (0..n).map(|k| (5, 100 + k as u32)).collect();
        let (mut s, mut g) = (sorted.clone(), balls.clone());
        group_leaf(&mut s, &mut g);
        let large: Vec<u32> = s[..4].iter().map(|p| p.1).collect();
        assert_eq!(
            large,
            [103, 111, 119, 127],
            "the large balls first, in order"
        );
        assert!(chunk_areas(g.iter().copied(), n) < 0.5 * chunk_areas(balls.iter().copied(), n));
        for (p, b) in s.iter().zip(&g) {
            assert_eq!(
                balls[(p.1 - 100) as usize],
                *b,
                "key and index move with the ball"
            );
            assert_eq!(p.0, 5);
        }
        let mut ids: Vec<u32> = s.iter().map(|p| p.1).collect();
        ids.sort_unstable();
        assert_eq!(ids, (100..132).collect::<Vec<u32>>());
        // Similar radii (within 2x): left as they came.
        let similar: Vec<([f32; 3], f32)> = balls
            .iter()
            .map(|&(c, _)| (c, 0.1 + 0.05 * next()))
            .collect();
        let (mut s, mut g) = (sorted.clone(), similar.clone());
        group_leaf(&mut s, &mut g);
        assert_eq!((s, g), (sorted.clone(), similar));
        // Radii that grow along the split path: in split-path order already the chunks are
        // as small as they can be, and reversed they would be no smaller.
        let growing: Vec<([f32; 3], f32)> = balls
            .iter()
            .enumerate()
            .map(|(k, &(c, _))| (c, 0.001 * 1.3f32.powi(k as i32)))
            .collect();
        let (mut s, mut g) = (sorted.clone(), growing.clone());
        group_leaf(&mut s, &mut g);
        assert_eq!((s, g), (sorted, growing), "equal areas: left as it came");
    }

    /// Over a tree's leaves: each leaf of mixed radii is grouped within its own photons, and a
    /// leaf of one chunk and the photons outside leaves of two or more stay where they are.
    #[test]
    fn radii_are_grouped_leaf_by_leaf() {
        let leaf = |start: u32, photons: u32| KdNode {
            depth: 1,
            start,
            children: [NONE; 2],
            leaf: 0,
            first_leaf: 0,
            leaves: photons.div_ceil(8),
            photons,
            nodes: 1,
        };
        let inner = KdNode {
            leaf: NONE,
            nodes: 4,
            depth: 0,
            ..leaf(0, 72)
        };
        let nodes = [inner, leaf(0, 5), leaf(5, 32), leaf(37, 35)];
        let balls: Vec<([f32; 3], f32)> = (0..72)
            .map(|k| {
                (
                    [k as f32 * 0.1, 0.0, 0.0],
                    if k % 7 == 2 { 2.0 } else { 0.01 },
                )
            })
            .collect();
        let mut sorted: Vec<(u64, u32)> = (0..72).map(|k| (k as u64 / 40, k as u32)).collect();
        let mut gathered = balls.clone();
        group_radii(&nodes, &mut sorted, &mut gathered);
        assert_eq!(&gathered[..5], &balls[..5], "a leaf of one chunk stays");
        for range in [5..37, 37..72] {
            let mut ids: Vec<u32> = sorted[range.clone()].iter().map(|p| p.1).collect();
            assert_eq!(balls[ids[0] as usize].1, 2.0, "a large ball first");
            ids.sort_unstable();
            assert_eq!(ids, range.clone().map(|k| k as u32).collect::<Vec<_>>());
        }
        for (p, b) in sorted.iter().zip(&gathered) {
            assert_eq!((balls[p.1 as usize], p.0), (*b, p.1 as u64 / 40));
        }
    }
}
