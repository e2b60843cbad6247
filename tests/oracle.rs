//! Every store against the brute-force oracle, as sets, on seeded distributions and edge cases.

mod common;
use common::datasets::{self, Photons, Rng};

use bpm::store::hash_tree::HashTree;
use bpm::store::LevelRule;
use bpm::{build_store, PhotonStore, Queries, Segment, SegmentHit, StoreKind, StoreParams};
use glam::Vec3;

const KINDS: [StoreKind; 3] = [
    StoreKind::HashTree,
    StoreKind::KdTree,
    StoreKind::HashedGrid,
];

fn sorted_ids(store: &dyn PhotonStore, p: Vec3) -> Vec<u32> {
    let mut v = Vec::new();
    store.query_point(p, &mut v);
    v.sort_unstable();
    v
}

fn sorted_hits(store: &dyn PhotonStore, s: &Segment) -> Vec<(u32, u32)> {
    let mut v: Vec<SegmentHit> = Vec::new();
    store.query_segment(s, &mut v);
    let mut v: Vec<(u32, u32)> = v.iter().map(|h| (h.id, h.t.to_bits())).collect();
    v.sort_unstable();
    v
}

/// Query points: random in and around the bounds, photon centres, points on sphere surfaces
/// along the axes, and points on the hash tree's cell faces.
fn query_points(ph: &Photons, tree: &HashTree, rng: &mut Rng, count: usize) -> Vec<Vec3> {
    let n = ph.centers.len();
    let (mut lo, mut hi) = (Vec3::splat(-1.0), Vec3::splat(1.0));
    if n > 0 {
        lo = Vec3::splat(f32::INFINITY);
        hi = Vec3::splat(f32::NEG_INFINITY);
        for (c, r) in ph.centers.iter().zip(&ph.radii) {
            lo = lo.min(Vec3::from(*c) - *r);
            hi = hi.max(Vec3::from(*c) + *r);
        }
    }
    let ext = (hi - lo).max(Vec3::splat(1e-3));
    let mut pts = Vec::new();
    for _ in 0..count {
        pts.push(lo - ext * 0.1 + ext * 1.2 * Vec3::new(rng.f32(), rng.f32(), rng.f32()));
    }
    for _ in 0..count.min(n) {
        let i = rng.below(n);
        let c = Vec3::from(ph.centers[i]);
        let r = ph.radii[i];
        pts.push(c);
        let a = rng.below(3);
        let mut e = Vec3::ZERO;
        e[a] = if rng.f32() < 0.5 { r } else { -r };
        pts.push(c + e);
    }
    let depths = tree.table_depths();
    for &d in depths.iter().take(3) {
        for a in 0..3 {
            for f in tree.cell_faces(a, d as usize, 8) {
                for _ in 0..2 {
                    let base = if n > 0 {
                        Vec3::from(ph.centers[rng.below(n)])
                    } else {
                        Vec3::ZERO
                    };
                    let mut p = base;
                    p[a] = f;
                    pts.push(p);
                }
            }
        }
    }
    pts.push(Vec3::splat(1e30));
    pts.push(Vec3::splat(-1e30));
    pts
}

fn query_segments(ph: &Photons, rng: &mut Rng, count: usize) -> Vec<Segment> {
    let n = ph.centers.len();
    let pick = |rng: &mut Rng| {
        if n > 0 {
            Vec3::from(ph.centers[rng.below(n)])
        } else {
            Vec3::ZERO
        }
    };
    let mut segs = Vec::new();
    for k in 0..count {
        let a = pick(rng);
        let b = pick(rng);
        let jitter = Vec3::from(rng.unit_vec()) * 0.05;
        match k % 6 {
            // Between two photons, slightly off.
            0 => segs.push(Segment::new(a + jitter, b - a, 0.0, 1.0)),
            // Along an axis through a photon.
            1 => {
                let mut d = Vec3::ZERO;
                d[rng.below(3)] = 1.0;
                segs.push(Segment::new(a - d * 2.0, d, 0.0, 4.0));
            }
            // Zero length, at a photon or near it.
            2 => segs.push(Segment::new(
                a + jitter * 0.1,
                Vec3::from(rng.unit_vec()),
                0.5,
                0.5,
            )),
            // Starting inside a sphere, random direction, with tmin > 0.
            3 => segs.push(Segment::new(
                a,
                Vec3::from(rng.unit_vec()),
                0.0,
                rng.range(0.0, 2.0),
            )),
            // From far outside, through the data.
            4 => {
                let d = Vec3::from(rng.unit_vec());
                segs.push(Segment::new(a - d * 1000.0, d, 990.0, 1010.0));
            }
            // Zero direction vector.
            _ => segs.push(Segment::new(a, Vec3::ZERO, 0.0, 1.0)),
        }
    }
    // Diagonals through the corners of the bounds.
    if n > 0 {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for (c, r) in ph.centers.iter().zip(&ph.radii) {
            lo = lo.min(Vec3::from(*c) - *r);
            hi = hi.max(Vec3::from(*c) + *r);
        }
        segs.push(Segment::new(lo, hi - lo, 0.0, 1.0));
        segs.push(Segment::new(hi, lo - hi, -0.5, 1.5));
        segs.push(Segment::new(
            Vec3::new(lo.x, hi.y, lo.z),
            Vec3::new(hi.x - lo.x, lo.y - hi.y, hi.z - lo.z),
            0.0,
            1.0,
        ));
    }
    // Along an axis, touching a sphere from the side (offset by the radius in one or two other
    // axes, rounded either way): the stores' boxes end about where the segment runs.
    for k in 0..count.min(n) / 8 {
        let i = rng.below(n);
        let (c, r) = (Vec3::from(ph.centers[i]), ph.radii[i]);
        let along = k % 3;
        let mut o = c;
        o[(along + 1) % 3] += if k % 2 == 0 { r } else { -r };
        if k % 4 >= 2 {
            o[(along + 2) % 3] += r * std::f32::consts::FRAC_1_SQRT_2;
        }
        let mut d = Vec3::ZERO;
        d[along] = if k % 5 == 0 { -1.0 } else { 1.0 };
        segs.push(Segment::new(o - d * (4.0 * r), d, 0.0, 8.0 * r));
        segs.push(Segment::new(o, d, 0.0, 0.0));
    }
    segs
}

/// Asks `queries` through a batch call `ask` in batches of uneven sizes (13 at a time, split
/// 2 + 11) and checks each query's answer, as `key`s sorted, against `want`.
fn check_batches<Q: std::fmt::Debug, H, K: Ord + std::fmt::Debug>(
    queries: &[Q],
    label: &str,
    what: &str,
    ask: impl Fn(&[Q], &mut Vec<H>, &mut Vec<usize>),
    key: impl Fn(&H) -> K,
    want: impl Fn(&Q) -> Vec<K>,
) {
    let (mut out, mut ends) = (Vec::new(), Vec::new());
    let mut q = 0;
    for batch in queries
        .chunks(13)
        .flat_map(|c| [&c[..c.len().min(2)], &c[c.len().min(2)..]])
    {
        out.clear();
        ends.clear();
        ask(batch, &mut out, &mut ends);
        assert_eq!(ends.len(), batch.len());
        let mut from = 0;
        for (query, &to) in batch.iter().zip(&ends) {
            let mut got: Vec<K> = out[from..to].iter().map(&key).collect();
            got.sort_unstable();
            assert_eq!(
                got,
                want(query),
                "{label}: batched {what} query {q} {query:?}"
            );
            from = to;
            q += 1;
        }
    }
}

/// Every kind, and the hash tree also built for one kind of query: the other kind is then
/// answered by testing every photon, and must still be exact.
fn variants() -> impl Iterator<Item = (StoreKind, Queries)> {
    KINDS
        .map(|kind| (kind, Queries::PointsAndSegments))
        .into_iter()
        .chain([Queries::Points, Queries::Segments].map(|q| (StoreKind::HashTree, q)))
}

fn check(ph: &Photons, params: StoreParams, seed: u64, count: usize) {
    let oracle = build_store(
        &ph.centers,
        &ph.radii,
        &StoreParams::new(StoreKind::BruteForce),
    )
    .unwrap();
    let tree = HashTree::new(&ph.centers, &ph.radii, &params).unwrap();
    let mut rng = Rng(seed);
    let pts = query_points(ph, &tree, &mut rng, count);
    let segs = query_segments(ph, &mut rng, count / 2);
    let mut found = 0usize;
    for (kind, queries) in variants() {
        let params = StoreParams {
            kind,
            queries,
            ..params
        };
        let store = build_store(&ph.centers, &ph.radii, &params).unwrap();
        assert_eq!(store.len(), ph.centers.len());
        let kind = format!("{} ({})", kind.name(), queries.name());
        for (q, p) in pts.iter().enumerate() {
            let want = sorted_ids(oracle.as_ref(), *p);
            found += want.len();
            let got = sorted_ids(store.as_ref(), *p);
            assert_eq!(got, want, "{} {}: point query {q} at {p:?}", ph.name, kind);
        }
        // The batch calls, in batches of uneven sizes: each query's set as alone.
        let label = format!("{} {kind}", ph.name);
        check_batches(
            &pts,
            &label,
            "point",
            |batch, out, ends| store.query_points(batch, out, ends),
            |h| *h,
            |p| sorted_ids(oracle.as_ref(), *p),
        );
        check_batches(
            &segs,
            &label,
            "segment",
            |batch, out, ends| store.query_segments(batch, out, ends),
            |h| (h.id, h.t.to_bits()),
            |s| sorted_hits(oracle.as_ref(), s),
        );
        for (q, s) in segs.iter().enumerate() {
            let want = sorted_hits(oracle.as_ref(), s);
            found += want.len();
            let got = sorted_hits(store.as_ref(), s);
            assert_eq!(got, want, "{} {}: segment query {q} {s:?}", ph.name, kind);
        }
    }
    if ph.centers.len() > 2 {
        assert!(
            found > 0,
            "{}: the queries found nothing, so they test nothing",
            ph.name
        );
    }
}

fn default_params() -> StoreParams {
    StoreParams::new(StoreKind::HashTree)
}

#[test]
fn uniform_cube() {
    check(&datasets::uniform(20_000, 1), default_params(), 11, 600);
}

#[test]
fn gaussian_clusters() {
    check(&datasets::clusters(20_000, 2), default_params(), 12, 600);
}

#[test]
fn room_surfaces() {
    check(&datasets::room(20_000, 3), default_params(), 13, 600);
}

#[test]
fn caustic_mix() {
    check(&datasets::caustic(20_000, 4), default_params(), 14, 600);
}

#[test]
fn radii_over_1000x() {
    check(&datasets::wide_radii(10_000, 5), default_params(), 15, 600);
}

#[test]
fn all_at_one_point() {
    check(&datasets::one_point(100, 6), default_params(), 16, 100);
}

#[test]
fn photons_on_one_plane() {
    check(&datasets::plane(5_000, 7), default_params(), 17, 400);
}

/// Photons on one line (a beam's caustic along x): two axes the centres do not spread along,
/// split only once x has its 24 bits.
#[test]
fn photons_on_one_line() {
    let mut rng = Rng(18);
    let n = 5_000;
    let ph = Photons {
        name: "line",
        centers: (0..n).map(|_| [rng.range(-2.0, 3.0), 0.0, 0.0]).collect(),
        radii: (0..n).map(|_| rng.range(0.002, 0.01)).collect(),
    };
    check(&ph, default_params(), 18, 400);
}

#[test]
fn a_corridor_24x_longer_than_wide() {
    check(&datasets::corridor(20_000, 41), default_params(), 41, 600);
}

#[test]
fn photons_along_thin_fibres() {
    check(&datasets::fibres(20_000, 42), default_params(), 42, 600);
}

#[test]
fn photons_on_a_sphere() {
    check(&datasets::shell(20_000, 43), default_params(), 43, 600);
}

#[test]
fn a_spotlight_pool_with_radii_from_its_density() {
    check(&datasets::spot(20_000, 44), default_params(), 44, 600);
}

#[test]
fn clusters_of_clusters_at_three_scales() {
    check(&datasets::multiscale(20_000, 45), default_params(), 45, 600);
}

#[test]
fn ground_fog_in_a_thin_slab() {
    check(&datasets::slab(20_000, 46), default_params(), 46, 600);
}

#[test]
fn a_small_lit_object_on_a_wide_floor() {
    check(
        &datasets::object_in_room(20_000, 47),
        default_params(),
        47,
        600,
    );
}

#[test]
fn light_through_blinds_in_stripes() {
    check(&datasets::stripes(20_000, 48), default_params(), 48, 600);
}

#[test]
fn light_falling_off_over_eight_decades_of_density() {
    check(&datasets::falloff(20_000, 49), default_params(), 49, 600);
}

#[test]
fn a_room_inside_bounds_1000x_wider() {
    let ph = datasets::far_outliers(20_000, 9);
    check(&ph, default_params(), 19, 600);
    // Around the room, out to a few times its size: points in the next-level table's cell but
    // outside the smaller region that the table lies over, which take its nearest cells.
    let oracle = build_store(
        &ph.centers,
        &ph.radii,
        &StoreParams::new(StoreKind::BruteForce),
    )
    .unwrap();
    let tree = HashTree::new(&ph.centers, &ph.radii, &default_params()).unwrap();
    let mut rng = Rng(20);
    for _ in 0..3000 {
        let p = Vec3::new(
            rng.range(-20.0, 24.0),
            rng.range(-20.0, 22.6),
            rng.range(-20.0, 25.0),
        );
        assert_eq!(sorted_ids(&tree, p), sorted_ids(oracle.as_ref(), p), "{p}");
    }
}

/// A room inside bounds 1e6 times its size, where its photons crowd finer than the split
/// paths' deepest cells: the deepest kd leaves hold hundreds of photons each, ordered within
/// along their own split path; answers stay exact, around the room too.
#[test]
fn a_room_finer_than_the_deepest_cells() {
    let ph = datasets::outliers_over(20_000, 12, 5e6);
    check(&ph, default_params(), 21, 400);
    let mut rng = Rng(22);
    let points: Vec<Vec3> = (0..2000)
        .map(|_| Vec3::from(ph.centers[rng.below(19_800)]) + Vec3::from(rng.unit_vec()) * 0.05)
        .collect();
    let segs: Vec<Segment> = points
        .iter()
        .map(|&o| Segment::new(o, Vec3::from(rng.unit_vec()), 0.0, rng.range(0.0, 3.0)))
        .collect();
    let what = "a room finer than the deepest cells";
    assert!(check_points(&ph, default_params(), &points, what) > 2000);
    assert!(check_segments(&ph, default_params(), &segs, what) > 2000);
}

/// Where the photons crowd into a small part of their bounds (a room, and 1% of its light
/// on a box 1000 times as large around it), the next-level table over the room's cell lies
/// over the cell of the node that splits the room's photons instead, whose depth is about
/// 20 levels further down: so its levels reach the room's own scale, and a point in the
/// room reads a few times the blocks it reads in the room alone. Over the node's cell, they
/// stopped 20 levels short (at most `max_table_depth` below the node), and a point read
/// 180 blocks at 20k photons and 896 at 100k, 53x and 256x the room alone.
#[test]
fn a_crowded_corner_gets_tables_of_its_own_scale() {
    for n in [20_000, 100_000] {
        let room = n - n / 100;
        let mean_blocks = |ph: &Photons| {
            let tree = HashTree::new(&ph.centers, &ph.radii, &default_params()).unwrap();
            let mut rng = Rng(3);
            let blocks: usize = (0..2000)
                .map(|_| tree.blocks_read(Vec3::from(ph.centers[rng.below(room)])))
                .sum();
            blocks as f64 / 2000.0
        };
        let (crowded, alone) = (
            mean_blocks(&datasets::far_outliers(n, 7)),
            mean_blocks(&datasets::room(room, 7)),
        );
        assert!(
            crowded <= 6.0 * alone,
            "{n} photons: {crowded:.1} blocks a point, {alone:.1} in the room alone"
        );
    }
}

/// Open ground seen from a camera 1.7 above it: the photons lie on one plane, millimetres apart
/// at the camera's feet and metres at the horizon, whose balls make the bounds a quarter as
/// tall as wide. Exact against brute force; and at 1M photons a point at the camera's feet, and
/// one beyond 4 m, reads at most 8 times the blocks of a point on an even plane, with the
/// ground at height 0 and at 4e6 (real-world coordinates). Before, the split laid a cell face
/// through the plane (its balls spilled into the empty cells above, whose lists held every
/// chunk near the camera: 8,958 blocks a point; 85.5 at height 4e6 with the centres' box
/// rounded outwards, which gave the plane an extent), and two table levels could not reach
/// millimetres from cells of 20 km (3,003 blocks a point).
#[test]
fn open_ground_seen_from_a_camera() {
    let small = datasets::ground(200_000, 45);
    check(&small, default_params(), 45, 400);
    // A third table level where the spacing changes most (this set is also built on several
    // thread counts in `same_structure_for_any_thread_count`).
    let tree = HashTree::new(&small.centers, &small.radii, &default_params()).unwrap();
    assert!(tree.stats().tables_per_level[2] > 0, "{:?}", tree.stats());
    // The reference: photons spread evenly over a plane, about 5 blocks a point.
    let plane = datasets::plane(200_000, 46);
    let even = HashTree::new(&plane.centers, &plane.radii, &default_params()).unwrap();
    let reference = plane
        .centers
        .iter()
        .step_by(100)
        .map(|c| even.blocks_read(Vec3::from(*c)));
    let reference = reference.sum::<usize>() as f64 / 2000.0;
    for height in [0.0f32, 4e6] {
        let mut ph = datasets::ground(1_000_000, 46);
        ph.centers.iter_mut().for_each(|c| c[1] += height);
        let tree = HashTree::new(&ph.centers, &ph.radii, &default_params()).unwrap();
        let (mut near, mut far) = ((0usize, 0usize), (0usize, 0usize));
        for c in ph.centers.iter().step_by(100) {
            let d = (c[0] * c[0] + c[2] * c[2]).sqrt();
            let blocks = tree.blocks_read(Vec3::from(*c));
            let tally = if d < 2.0 {
                &mut near
            } else if d > 4.0 {
                &mut far
            } else {
                continue;
            };
            *tally = (tally.0 + blocks, tally.1 + 1);
        }
        let mean = |(b, n): (usize, usize)| b as f64 / n.max(1) as f64;
        assert!(near.1 > 1000 && far.1 > 1000, "{near:?} {far:?}");
        for (what, m) in [
            ("at the camera's feet", mean(near)),
            ("beyond 4 m", mean(far)),
        ] {
            assert!(
                m <= 8.0 * reference,
                "height {height}: {m:.1} blocks a point {what}, {reference:.1} on an even plane"
            );
        }
    }
}

/// Balls too large for any table's cells (they go to its overflow list) among small ones: a
/// point in an empty cell finds them from the overflow list alone, and a batch of points reads
/// the list as a single point does.
#[test]
fn overflow_lists_are_read_in_batches_and_from_empty_cells() {
    let mut ph = datasets::room(20_000, 47);
    for i in 0..40 {
        ph.radii[i * 500] = 3.0;
    }
    let tree = HashTree::new(&ph.centers, &ph.radii, &default_params()).unwrap();
    // The room's middle holds no photon; what a point there reads is the overflow list.
    let middle = tree.blocks_read(Vec3::new(2.0, 1.3, 2.5));
    assert!(middle > 0, "no overflow list");
    let mut rng = Rng(48);
    // Inside the room's box, where most cells hold no photon, and at its photons.
    let points: Vec<Vec3> = (0..3000)
        .map(|k| {
            if k % 2 == 0 {
                Vec3::new(
                    rng.range(0.3, 3.7),
                    rng.range(0.3, 2.3),
                    rng.range(0.3, 4.7),
                )
            } else {
                Vec3::from(ph.centers[rng.below(20_000)])
            }
        })
        .collect();
    let found = check_points(&ph, default_params(), &points, "overflow lists");
    assert!(found > 3000 * 10, "{found} hits");
}

#[test]
fn lattice_on_cell_faces_with_duplicates() {
    let mut ph = datasets::lattice(4_096, 8);
    let extra: Vec<[f32; 3]> = ph.centers[..500].to_vec();
    ph.centers.extend(extra);
    ph.radii.extend(ph.radii[..500].to_vec());
    check(&ph, default_params(), 18, 400);
}

#[test]
fn zero_one_and_two_photons() {
    for n in 0..=2 {
        let ph = datasets::uniform(n, 9);
        check(&ph, default_params(), 19, 50);
    }
}

#[test]
fn huge_and_tiny_radii() {
    let mut rng = Rng(10);
    let mut ph = datasets::uniform(2_000, 10);
    for r in ph.radii.iter_mut().take(50) {
        *r = if rng.f32() < 0.5 { 1e-30 } else { 5.0 };
    }
    ph.radii[60] = 1e17;
    ph.centers[61] = [1e17, -1e17, 0.0];
    check(&ph, default_params(), 20, 300);
}

#[test]
fn out_of_range_input_is_refused() {
    let params = default_params();
    for kind in StoreKind::ALL {
        let p = StoreParams { kind, ..params };
        assert!(build_store(&[[0.0, f32::NAN, 0.0]], &[1.0], &p).is_err());
        assert!(build_store(&[[0.0, 2e18, 0.0]], &[1.0], &p).is_err());
        assert!(build_store(&[[0.0, 0.0, 0.0]], &[2e18], &p).is_err());
        assert!(build_store(&[[0.0, 0.0, 0.0]], &[0.0], &p).is_err());
        assert!(build_store(&[[0.0, 0.0, 0.0]], &[-1.0], &p).is_err());
        assert!(build_store(&[[0.0, 0.0, 0.0]], &[1.0, 2.0], &p).is_err());
        assert!(build_store(
            &[[0.0, 0.0, 0.0]],
            &[1.0],
            &StoreParams { leaf_size: 0, ..p }
        )
        .is_err());
    }
}

#[test]
fn hash_tree_knobs_keep_answers_exact() {
    let ph = datasets::caustic(8_000, 21);
    for (levels, depth, leaf, overflow) in [
        (1, 24, 8, 512),
        (1, 6, 4, 512),
        (2, 10, 16, 8),
        (3, 8, 1, 64),
        (4, 30, 32, 1),
    ] {
        for level_rule in [LevelRule::CostModel, LevelRule::Paper] {
            let params = StoreParams {
                max_table_levels: levels,
                max_table_depth: depth,
                leaf_size: leaf,
                overflow_cells: overflow,
                level_rule,
                ..default_params()
            };
            check(&ph, params, 22, 200);
        }
    }
}

#[test]
fn both_level_rules_on_every_distribution() {
    for ph in [
        datasets::uniform(20_000, 31),
        datasets::room(20_000, 32),
        datasets::wide_radii(5_000, 33),
        datasets::far_outliers(20_000, 35),
    ] {
        for level_rule in [LevelRule::CostModel, LevelRule::Paper] {
            let params = StoreParams {
                level_rule,
                ..default_params()
            };
            let tree = HashTree::new(&ph.centers, &ph.radii, &params).unwrap();
            assert!(!tree.table_depths().is_empty(), "{}", ph.name);
            check(&ph, params, 34, 300);
        }
    }
}

#[test]
fn hash_tree_uses_two_levels_on_a_caustic() {
    let ph = datasets::caustic(50_000, 23);
    let store = build_store(&ph.centers, &ph.radii, &default_params()).unwrap();
    let st = store.stats();
    assert!(
        st.tables_per_level[0] == 1 && st.tables_per_level[1] > 0,
        "{st:?}"
    );
    assert!(st.mean_probe >= 1.0 && st.max_probe >= 1, "{st:?}");
    assert!(st.refs_per_photon >= 1.0, "{st:?}");
}

/// Spheres that cover many cells make long cell lists, which finer tables shorten at a cost in
/// memory that the cost model caps: with radii over a 1000x range the store stays within 1.5x
/// the kd-tree's bytes (without the cap: 4.5x at 100k photons, 7.9x at 1M; with the cap on the
/// model's estimate alone, 1.56x at 3M, where the tables as built are planned again). The
/// paper's rule caps references instead, and takes 1.58x at 1M.
///
/// The cap is shared out down the levels: a next-level table gets what its parent left of it,
/// so that the first plan's tables already stay near the cap (12 bytes a photon). With the full
/// cap for every next-level table, the first fill took 31.7 bytes a photon at 1M and 25.1 at 3M
/// (against 12.5 and 14.3), and both were filled twice. With a third level wherever the model
/// found it cheaper it took 16.0 and 19.3, both filled twice: the model does not count the
/// chunks from beyond a node that reach into its table, and smaller tables take more of them.
/// A third level is now made only where a table's leaves lie deeper than it may reach. Since
/// the leaves' photons are grouped by radius here, the small balls' chunks are tight, the model
/// lays finer tables, and the first fill at 3M takes 15.6 bytes a photon (14.3 before): the
/// large balls' chunks, which reach far beyond their nodes, are more of the spill it does not
/// count. The fills that follow bring it under the cap (three fills, 8.8).
#[test]
fn memory_stays_near_the_kd_trees_with_radii_over_1000x() {
    for (n, seed) in [
        (20_000, 1),
        (100_000, 1),
        (100_000, 2),
        (300_000, 3),
        (1_000_000, 1),
        (3_000_000, 1),
    ] {
        let ph = datasets::wide_radii(n, seed);
        let kd = build_store(&ph.centers, &ph.radii, &StoreParams::new(StoreKind::KdTree))
            .unwrap()
            .stats()
            .bytes as f64
            / n as f64;
        let tree = HashTree::new(&ph.centers, &ph.radii, &default_params()).unwrap();
        let hash = tree.stats().bytes as f64 / n as f64;
        assert!(
            hash <= 1.5 * kd,
            "{n} photons: {hash:.1} bytes a photon, kd-tree {kd:.1}"
        );
        let first = tree.planning().first_fill_bytes as f64 / n as f64;
        assert!(
            first <= 16.0,
            "{n} photons: the first fill's tables {first:.1} bytes a photon, {:?}",
            tree.planning()
        );
    }
}

/// Under the cost model a node gets a second table only where a query pays less for the second
/// probe and the finer lists than for the node's chunks listed in one cell: on a caustic its
/// dense spots do (above); in a room of 300k photons, where the lists of the root's cells are a
/// few blocks long, none does, though hundreds of its nodes are large enough for one.
#[test]
fn hash_tree_lists_a_room_in_one_level() {
    let ph = datasets::room(300_000, 25);
    let st = build_store(&ph.centers, &ph.radii, &default_params())
        .unwrap()
        .stats();
    assert!(
        st.tables_per_level[0] == 1 && st.tables_per_level[1] == 0,
        "{st:?}"
    );
}

#[test]
fn same_structure_for_any_thread_count() {
    // The crowded room too, whose next-level tables lie over nodes below their own, one
    // crowded finer than the deepest cells, whose deepest leaves are ordered in parallel, open
    // ground, whose tables reach three levels, and radii over a 1000x range, whose leaves are
    // grouped by radius in parallel.
    for (ph, kind) in [
        datasets::room(60_000, 24),
        datasets::far_outliers(60_000, 26),
        datasets::outliers_over(60_000, 27, 1e6),
        datasets::ground(200_000, 45),
        datasets::wide_radii(60_000, 28),
    ]
    .iter()
    .flat_map(|ph| KINDS.map(|kind| (ph, kind)))
    {
        let digests: Vec<u64> = [1u32, 2, 4]
            .iter()
            .map(|&threads| {
                build_store(
                    &ph.centers,
                    &ph.radii,
                    &StoreParams {
                        kind,
                        threads,
                        ..default_params()
                    },
                )
                .unwrap()
                .stats()
                .digest
            })
            .collect();
        assert!(
            digests.windows(2).all(|w| w[0] == w[1]),
            "{} on {}: {digests:?}",
            kind.name(),
            ph.name
        );
    }
    // Small stores with short leaves, whose fixed overhead puts the tables over the cost
    // model's memory cap, so that the build measures them and plans again: the measure must
    // not depend on how many threads collected the arrays.
    for n in (8..200).step_by(3) {
        let ph = datasets::clusters(n, n as u64);
        for leaf_size in [1, 2, 5] {
            let digest = |threads| {
                let params = StoreParams {
                    threads,
                    leaf_size,
                    ..default_params()
                };
                let s = build_store(&ph.centers, &ph.radii, &params).unwrap();
                s.stats().digest
            };
            assert_eq!(digest(1), digest(2), "{n} photons, leaf size {leaf_size}");
        }
    }
}

#[test]
fn eight_threads_agree_with_one() {
    let ph = datasets::room(30_000, 25);
    let mut rng = Rng(26);
    let pts: Vec<Vec3> = (0..4_000)
        .map(|_| {
            Vec3::new(
                rng.range(0.0, 4.0),
                rng.range(0.0, 2.6),
                rng.range(0.0, 5.0),
            )
        })
        .collect();
    let segs = query_segments(&ph, &mut rng, 400);
    for kind in KINDS {
        let store = build_store(
            &ph.centers,
            &ph.radii,
            &StoreParams {
                kind,
                ..default_params()
            },
        )
        .unwrap();
        let one: Vec<Vec<u32>> = pts.iter().map(|p| sorted_ids(store.as_ref(), *p)).collect();
        let one_s: Vec<Vec<(u32, u32)>> = segs
            .iter()
            .map(|s| sorted_hits(store.as_ref(), s))
            .collect();
        std::thread::scope(|scope| {
            let handles: Vec<_> = (0..8)
                .map(|t| {
                    let store = store.as_ref();
                    let (pts, segs, one, one_s) = (&pts, &segs, &one, &one_s);
                    scope.spawn(move || {
                        // Each thread walks the queries in its own order.
                        for k in 0..pts.len() {
                            let q = (k * 7 + t * 131) % pts.len();
                            assert_eq!(sorted_ids(store, pts[q]), one[q]);
                        }
                        for k in 0..segs.len() {
                            let q = (k * 3 + t * 17) % segs.len();
                            assert_eq!(sorted_hits(store, &segs[q]), one_s[q]);
                        }
                    })
                })
                .collect();
            for h in handles {
                h.join().expect("query thread panicked");
            }
        });
    }
}

/// A long randomised sweep over distributions, sizes and hash-tree knobs. Ignored by default;
/// run with `BPM_FUZZ_SEED=<n> BPM_FUZZ_ITERS=<n> cargo test --release --test oracle -- --ignored`.
#[test]
#[ignore]
fn fuzz_sweep() {
    let seed: u64 = std::env::var("BPM_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let iters: u64 = std::env::var("BPM_FUZZ_ITERS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(50);
    let mut rng = Rng(seed);
    for it in 0..iters {
        let n = [0, 1, 2, 3, 9, 100, 1000, 5000][rng.below(8)];
        let s = rng.next_u64();
        let mut ph = match rng.below(20) {
            0 => datasets::uniform(n, s),
            1 => datasets::clusters(n, s),
            2 => datasets::room(n, s),
            3 => datasets::caustic(n, s),
            4 => datasets::wide_radii(n, s),
            5 => datasets::one_point(n, s),
            6 => datasets::plane(n, s),
            7 => datasets::far_outliers(n, s),
            // Crowded finer than the deepest cells: deepest leaves of many photons.
            8 => datasets::outliers_over(n, s, 1e7),
            9 => datasets::corridor(n, s),
            10 => datasets::fibres(n, s),
            11 => datasets::shell(n, s),
            12 => datasets::spot(n, s),
            13 => datasets::ground(n, s),
            14 => datasets::multiscale(n, s),
            15 => datasets::slab(n, s),
            16 => datasets::object_in_room(n, s),
            17 => datasets::stripes(n, s),
            18 => datasets::falloff(n, s),
            _ => datasets::lattice(n, s),
        };
        // Scale and shift the whole set: far from the origin, tiny or huge.
        let scale = [1e-4f32, 1.0, 1e4][rng.below(3)];
        let shift = [0.0f32, 1e3, -7e5][rng.below(3)];
        for c in ph.centers.iter_mut() {
            *c = c.map(|v| v * scale + shift);
        }
        for r in ph.radii.iter_mut() {
            *r *= scale;
        }
        let params = StoreParams {
            leaf_size: [1, 4, 8, 32, 100][rng.below(5)],
            max_table_levels: 1 + rng.below(4) as u32,
            max_table_depth: 1 + rng.below(30) as u32,
            table_entry_budget: [1.0, 2.0, 4.0, 16.0][rng.below(4)],
            overflow_cells: [1, 8, 512, 65536][rng.below(4)],
            level_rule: [LevelRule::CostModel, LevelRule::Paper][rng.below(2)],
            ..default_params()
        };
        eprintln!(
            "iteration {it}: {} n={n} scale={scale} shift={shift} {params:?}",
            ph.name
        );
        check(&ph, params, rng.next_u64(), 100);
    }
}

/// Every store's answers to `queries`, one at a time (`one`, as sorted keys) and in batches
/// (`batch`, each hit made a key by `key`), against brute force's; returns how many hits
/// brute force found.
#[allow(clippy::too_many_arguments)]
fn check_kinds<Q: std::fmt::Debug, H, K: Ord + std::fmt::Debug>(
    ph: &Photons,
    params: StoreParams,
    queries: &[Q],
    what: &str,
    noun: &str,
    one: impl Fn(&dyn PhotonStore, &Q) -> Vec<K>,
    batch: impl Fn(&dyn PhotonStore, &[Q], &mut Vec<H>, &mut Vec<usize>),
    key: impl Fn(&H) -> K,
) -> usize {
    let mut found = 0;
    let oracle = build_store(
        &ph.centers,
        &ph.radii,
        &StoreParams::new(StoreKind::BruteForce),
    )
    .unwrap();
    for (kind, queries_built) in variants() {
        let params = StoreParams {
            kind,
            queries: queries_built,
            ..params
        };
        let store = build_store(&ph.centers, &ph.radii, &params).unwrap();
        let kind = format!("{} ({})", kind.name(), queries_built.name());
        for (k, q) in queries.iter().enumerate() {
            let want = one(oracle.as_ref(), q);
            let got = one(store.as_ref(), q);
            assert_eq!(got, want, "{what} {kind}: {noun} {k} {q:?}");
            found += want.len();
        }
        // And in batches, where queries that need every photon tested, that miss the store
        // and that walk it come mixed.
        check_batches(
            queries,
            &format!("{what} {kind}"),
            noun,
            |qs, out, ends| batch(store.as_ref(), qs, out, ends),
            &key,
            |q| one(oracle.as_ref(), q),
        );
    }
    found
}

fn check_segments(ph: &Photons, params: StoreParams, segs: &[Segment], what: &str) -> usize {
    check_kinds(
        ph,
        params,
        segs,
        what,
        "segment",
        sorted_hits,
        |store, qs, out, ends| store.query_segments(qs, out, ends),
        |h: &SegmentHit| (h.id, h.t.to_bits()),
    )
}

fn check_points(ph: &Photons, params: StoreParams, points: &[Vec3], what: &str) -> usize {
    check_kinds(
        ph,
        params,
        points,
        what,
        "point",
        |store, &p| sorted_ids(store, p),
        |store, qs, out, ends| store.query_points(qs, out, ends),
        |&id: &u32| id,
    )
}

#[test]
fn segment_from_1e38_meets_a_unit_sphere() {
    let ph = Photons {
        name: "one unit sphere",
        centers: vec![[0.0; 3]],
        radii: vec![1.0],
    };
    let segs = [
        Segment::new(
            Vec3::new(1e38, 0.0, 0.0),
            Vec3::new(-1.0, 0.0, 0.0),
            0.0,
            2e38,
        ),
        Segment::new(
            Vec3::new(-1e38, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            0.0,
            2e38,
        ),
        Segment::new(
            Vec3::new(0.0, 1e38, 0.0),
            Vec3::new(0.0, -1.0, 0.0),
            0.0,
            3e38,
        ),
        Segment::new(
            Vec3::new(1e38, 1e38, 0.0),
            Vec3::new(-1.0, -1.0, 0.0),
            0.0,
            2e38,
        ),
        Segment::new(Vec3::ZERO, Vec3::new(1.0, 0.0, 0.0), -1e38, 1e38),
        Segment::new(
            Vec3::new(3e38, 0.0, 0.0),
            Vec3::new(-1e-30, 0.0, 0.0),
            0.0,
            3e38,
        ),
    ];
    let brute = build_store(
        &ph.centers,
        &ph.radii,
        &StoreParams::new(StoreKind::BruteForce),
    )
    .unwrap();
    assert_eq!(sorted_hits(brute.as_ref(), &segs[0]).len(), 1);
    check_segments(&ph, default_params(), &segs, "unit sphere");
    // The same segments against a set of photons around the sphere.
    let mut many = datasets::uniform(2000, 11);
    many.centers.push([0.0; 3]);
    many.radii.push(1.0);
    check_segments(&many, default_params(), &segs, "cube with a unit sphere");
}

/// Random segments and points whose coordinates reach 1e38, against sets near and far from the
/// origin, large and small.
#[test]
fn extreme_coordinates_sweep() {
    let mut rng = Rng(0x5eed_e77e);
    let mut found = 0;
    for round in 0..12 {
        let mut ph = match round % 4 {
            0 => datasets::uniform(1500, rng.next_u64()),
            1 => datasets::room(1500, rng.next_u64()),
            2 => datasets::caustic(1500, rng.next_u64()),
            _ => datasets::wide_radii(800, rng.next_u64()),
        };
        let scale = [1e-6f32, 1.0, 1e6, 1e12][rng.below(4)];
        let shift = [0.0f32, 3e4, -1e9, 1e17][rng.below(4)] * scale.min(1.0);
        for c in ph.centers.iter_mut() {
            *c = c.map(|v| v * scale + shift);
        }
        for r in ph.radii.iter_mut() {
            *r *= scale;
        }
        let n = ph.centers.len();
        let mut segs = Vec::new();
        for _ in 0..150 {
            let target = Vec3::from(ph.centers[rng.below(n)]);
            let mag = [1e3f32, 1e10, 1e20, 1e30, 1e38][rng.below(5)];
            let far = Vec3::from(rng.unit_vec()) * mag;
            let dir_scale = [1e-30f32, 1e-3, 1.0, 1e3][rng.below(4)];
            let d = (target - far) * (dir_scale / mag.max(1.0));
            let t_hit = mag / dir_scale;
            let (tmin, tmax) = match rng.below(3) {
                0 => (0.0, f32::MAX),
                1 => (-t_hit, t_hit * 2.0),
                _ => (t_hit * 0.5, t_hit * 1.5),
            };
            if d.is_finite() && tmin.is_finite() && tmax.is_finite() {
                segs.push(Segment::new(far, d, tmin, tmax));
            }
            // A huge origin and direction straight through the data.
            let d2 = Vec3::from(rng.unit_vec());
            let o2 = target - d2 * mag;
            segs.push(Segment::new(o2, d2, 0.0, 3.0 * mag));
        }
        found += check_segments(
            &ph,
            default_params(),
            &segs,
            &format!("round {round} scale {scale} shift {shift}"),
        );
    }
    assert!(found > 1000, "the sweep found only {found} hits");
}

/// Segments that graze balls, passing within a few millionths of the radius of their surface
/// on either side, so that the stores' bounds end about where the segments run: in random
/// directions from up to 1e4 away (farther, f32 cannot aim a segment that finely), and along
/// an axis from up to 1e11 away, where the line is exact and only its parameter is large.
/// Every store must agree with brute force.
#[test]
fn segments_grazing_balls_from_near_and_far() {
    let mut rng = Rng(0x9ab1_7e55);
    let mut found = 0;
    for round in 0..6 {
        let ph = match round % 3 {
            0 => datasets::room(3000, rng.next_u64()),
            1 => datasets::uniform(3000, rng.next_u64()),
            _ => datasets::caustic(3000, rng.next_u64()),
        };
        let n = ph.centers.len();
        let mut segs = Vec::new();
        for k in 0..400 {
            let i = rng.below(n);
            let (c, r) = (Vec3::from(ph.centers[i]), ph.radii[i]);
            let miss = 1.0 + [-3e-6f32, -1e-6, 0.0, 1e-6, 3e-6][rng.below(5)];
            let (d, across, far) = if k % 2 == 0 {
                let d = Vec3::from(rng.unit_vec());
                let across = d.cross(Vec3::from(rng.unit_vec())).normalize_or_zero();
                (d, across, [1e1f32, 1e2, 1e4][rng.below(3)])
            } else {
                let (a, b) = (rng.below(3), 1 + rng.below(2));
                let (mut d, mut across) = (Vec3::ZERO, Vec3::ZERO);
                d[a] = if rng.below(2) == 0 { 1.0 } else { -1.0 };
                across[(a + b) % 3] = if rng.below(2) == 0 { 1.0 } else { -1.0 };
                (d, across, [1e2f32, 1e6, 1e9, 1e11][rng.below(4)])
            };
            if across == Vec3::ZERO {
                continue;
            }
            let o = c + across * (r * miss) - d * far;
            segs.push(Segment::new(o, d, 0.0, 2.0 * far));
            // The same line from next to the ball, and from far with the range about it.
            segs.push(Segment::new(c + across * (r * miss), d, -far, far));
            segs.push(Segment::new(o, d, far - 2.0 * r, far + 2.0 * r));
        }
        found += check_segments(
            &ph,
            default_params(),
            &segs,
            &format!("grazing round {round}"),
        );
    }
    assert!(
        found > 100_000,
        "the grazing segments met only {found} balls"
    );
}

/// Segments grazing balls only a few ulps of the store's extent wide: the f32 pruning's own
/// errors, ulps of the extent, are then as large as the balls, and only the walks' tolerance
/// keeps those hits: with a tolerance of 1e-9 of the extent (and the guard's limit below it)
/// the hash tree misses some. (It passes at 1e-8: the errors met here are far below the
/// bound that `SEGMENT_EPS_REL` is chosen for.)
#[test]
fn segments_grazing_balls_a_few_ulps_of_the_extent_wide() {
    let mut rng = Rng(0x51ce_0fe9);
    let mut found = 0;
    for side in [1.0f32, 1000.0, 3e5] {
        let mut ph = datasets::uniform(2000, rng.next_u64());
        // About 4 ulps of the extent: an ulp of `side` is 2^-24 to 2^-23 of it.
        let r = side * 2.5e-7;
        for (c, rad) in ph.centers.iter_mut().zip(ph.radii.iter_mut()) {
            *c = c.map(|v| v * side);
            *rad = r;
        }
        let mut segs = Vec::new();
        for k in 0..600 {
            let c = Vec3::from(ph.centers[rng.below(ph.centers.len())]);
            let d = Vec3::from(rng.unit_vec());
            let across = d.cross(Vec3::from(rng.unit_vec())).normalize_or_zero();
            if across == Vec3::ZERO {
                continue;
            }
            let miss = [0.0f32, 0.5, 0.9, 0.99, 1.0][k % 5];
            // From inside the box a side away, or from far outside it.
            let far = side * [1.0f32, 1.7, 1e3][rng.below(3)];
            let o = c + across * (r * miss) - d * far;
            segs.push(Segment::new(o, d, 0.0, 2.0 * far));
        }
        found += check_segments(&ph, default_params(), &segs, &format!("side {side}"));
    }
    assert!(found > 2000, "the grazing segments met only {found} balls");
}

/// A set moved from the origin by 2e4 times its extent keeps its answers exact.
#[test]
fn far_from_the_origin() {
    for (k, mut ph) in [datasets::room(3000, 5), datasets::caustic(3000, 6)]
        .into_iter()
        .enumerate()
    {
        let shift = [1e5f32, -3e4, 7e4].map(|v| v * (k as f32 + 1.0) * 0.4);
        for c in ph.centers.iter_mut() {
            *c = [c[0] + shift[0], c[1] + shift[1], c[2] + shift[2]];
        }
        check(&ph, default_params(), 77 + k as u64, 400);
    }
    // The room, moved by (1e5, -3e4, 7e4): centres on an f32 grid of about 8 mm with
    // radii of a few mm.
    let mut ph = datasets::room(30_000, 9);
    for c in ph.centers.iter_mut() {
        *c = [c[0] + 1e5, c[1] - 3e4, c[2] + 7e4];
    }
    for level_rule in [LevelRule::CostModel, LevelRule::Paper] {
        let params = StoreParams {
            level_rule,
            ..default_params()
        };
        check(&ph, params, 79, 600);
    }
}
