//! The store's C ABI, called from Rust as C would call it: every bad input gets its own status
//! and a message, out-parameters stay untouched on failure, and batch, callback, strided and
//! multi-threaded forms agree with single queries and with the brute-force store.

use bpm::ffi::*;
use std::ffi::{c_int, c_void, CStr};
use std::ptr::{null, null_mut};

const KINDS: [u32; 4] = [
    BPM_STORE_HASH_TREE,
    BPM_STORE_KD_TREE,
    BPM_STORE_HASHED_GRID,
    BPM_STORE_BRUTE_FORCE,
];

/// A small seeded generator (64-bit LCG, high bits), so the data is the same on every run.
struct Lcg(u64);

impl Lcg {
    fn next_u32(&mut self) -> u32 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 33) as u32
    }

    fn f32(&mut self) -> f32 {
        (self.next_u32() >> 7) as f32 / (1u32 << 24) as f32
    }

    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }
}

struct Photons {
    centers: Vec<[f32; 3]>,
    radii: Vec<f32>,
}

fn photons(n: usize, seed: u64) -> Photons {
    let mut rng = Lcg(seed);
    let mut centers = Vec::with_capacity(n);
    let mut radii = Vec::with_capacity(n);
    for i in 0..n {
        // A few exact duplicates, the rest uniform in a 10^3 box.
        if i % 17 == 5 {
            centers.push(centers[i - 1]);
        } else {
            centers.push([
                rng.range(0.0, 10.0),
                rng.range(0.0, 10.0),
                rng.range(0.0, 10.0),
            ]);
        }
        radii.push(rng.range(0.2, 1.2));
    }
    Photons { centers, radii }
}

fn query_points(ph: &Photons, count: usize, seed: u64) -> Vec<[f32; 3]> {
    let mut rng = Lcg(seed);
    let mut pts: Vec<[f32; 3]> = (0..count)
        .map(|_| {
            [
                rng.range(-1.0, 11.0),
                rng.range(-1.0, 11.0),
                rng.range(-1.0, 11.0),
            ]
        })
        .collect();
    // Centres, and points on the sphere surfaces along the axes.
    for i in (0..ph.centers.len()).step_by(7) {
        let c = ph.centers[i];
        pts.push(c);
        pts.push([c[0] + ph.radii[i], c[1], c[2]]);
        pts.push([c[0], c[1] - ph.radii[i], c[2]]);
    }
    pts
}

fn segments(count: usize, seed: u64) -> Vec<BpmSegment> {
    let mut rng = Lcg(seed);
    let mut segs: Vec<BpmSegment> = (0..count)
        .map(|_| {
            let o = [
                rng.range(-2.0, 12.0),
                rng.range(-2.0, 12.0),
                rng.range(-2.0, 12.0),
            ];
            let d = [
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            ];
            let tmin = rng.range(0.0, 2.0);
            BpmSegment::new(o, d, tmin, tmin + rng.range(0.0, 15.0))
        })
        .collect();
    segs.push(BpmSegment::new([5.0, 5.0, 5.0], [0.0, 0.0, 0.0], 0.0, 1.0));
    segs.push(BpmSegment::new(
        [-5.0, 5.0, 5.0],
        [1.0, 0.0, 0.0],
        0.0,
        20.0,
    ));
    segs.push(BpmSegment::new([5.0, 5.0, 5.0], [0.0, 1.0, 0.0], 3.0, 3.0));
    segs
}

fn params(kind: u32) -> BpmStoreParams {
    let mut p = BpmStoreParams::from_params(&bpm::StoreParams::default());
    // SAFETY: `p` is a valid out-parameter.
    let st = unsafe { bpm_store_params_default(kind, &mut p) };
    assert_eq!(st, BpmStatus::BPM_OK, "{}", last_error());
    p
}

/// Owns a store handle for a test.
struct Store(*mut BpmStore);

impl Drop for Store {
    fn drop(&mut self) {
        // SAFETY: the handle came from `bpm_store_build` and is released once.
        unsafe { bpm_store_release(self.0) };
    }
}

fn build(kind: u32, ph: &Photons) -> Store {
    let p = params(kind);
    let mut out = null_mut();
    // SAFETY: packed arrays of `len` elements; valid out-parameter.
    let st = unsafe {
        bpm_store_build(
            ph.centers.as_ptr().cast(),
            12,
            ph.radii.as_ptr(),
            4,
            ph.centers.len(),
            &p,
            &mut out,
        )
    };
    assert_eq!(st, BpmStatus::BPM_OK, "{}", last_error());
    assert!(!out.is_null());
    Store(out)
}

fn message() -> String {
    // SAFETY: never NULL, NUL-terminated, copied at once.
    unsafe { CStr::from_ptr(bpm_last_error_message()) }
        .to_str()
        .unwrap()
        .to_owned()
}

/// Asserts the status and a non-empty message that contains `needle`.
#[track_caller]
fn expect_failure(st: BpmStatus, want: BpmStatus, needle: &str) {
    let msg = message();
    assert_eq!(st, want, "message: {msg}");
    assert!(!msg.is_empty(), "{want} without a message");
    assert!(
        msg.contains(needle),
        "{want}: message {msg:?} lacks {needle:?}"
    );
}

fn point_hits(store: &Store, p: [f32; 3]) -> Vec<u32> {
    let mut count = 0;
    // SAFETY: capacity 0 with NULL ids asks for the size.
    let st = unsafe { bpm_store_query_point(store.0, p.as_ptr(), null_mut(), 0, &mut count) };
    assert!(
        st == BpmStatus::BPM_OK || st == BpmStatus::BPM_ERROR_BUFFER_TOO_SMALL,
        "{st}"
    );
    let mut ids = vec![0u32; count];
    let mut again = 0;
    // SAFETY: `ids` holds `count` elements.
    let st =
        unsafe { bpm_store_query_point(store.0, p.as_ptr(), ids.as_mut_ptr(), count, &mut again) };
    assert_eq!(st, BpmStatus::BPM_OK);
    assert_eq!(again, count);
    ids
}

fn segment_hits(store: &Store, s: &BpmSegment) -> Vec<(u32, f32)> {
    let mut count = 0;
    // SAFETY: capacity 0 with NULL ids and ts asks for the size.
    let st = unsafe { bpm_store_query_segment(store.0, s, null_mut(), null_mut(), 0, &mut count) };
    assert!(
        st == BpmStatus::BPM_OK || st == BpmStatus::BPM_ERROR_BUFFER_TOO_SMALL,
        "{st}"
    );
    let mut ids = vec![0u32; count];
    let mut ts = vec![0f32; count];
    let mut again = 0;
    // SAFETY: both buffers hold `count` elements.
    let st = unsafe {
        bpm_store_query_segment(
            store.0,
            s,
            ids.as_mut_ptr(),
            ts.as_mut_ptr(),
            count,
            &mut again,
        )
    };
    assert_eq!(st, BpmStatus::BPM_OK);
    assert_eq!(again, count);
    ids.into_iter().zip(ts).collect()
}

fn sorted<T: PartialOrd>(mut v: Vec<T>) -> Vec<T> {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v
}

/// Runs `bpm_store_query_points` with room for everything; returns (offsets, ids).
fn batch_points(store: *const BpmStore, pts: &[[f32; 3]]) -> (Vec<usize>, Vec<u32>) {
    let mut offsets = vec![usize::MAX; pts.len() + 1];
    let mut total = 0;
    // SAFETY: `pts` is packed, `offsets` has n + 1 entries, capacity 0 with NULL ids.
    let st = unsafe {
        bpm_store_query_points(
            store,
            pts.as_ptr().cast(),
            12,
            pts.len(),
            offsets.as_mut_ptr(),
            null_mut(),
            0,
            &mut total,
        )
    };
    assert!(
        st == BpmStatus::BPM_OK || st == BpmStatus::BPM_ERROR_BUFFER_TOO_SMALL,
        "{st}: {}",
        last_error()
    );
    assert_eq!(offsets[pts.len()], total);
    let mut ids = vec![0u32; total];
    // SAFETY: as above, with `ids` of `total` elements.
    let st = unsafe {
        bpm_store_query_points(
            store,
            pts.as_ptr().cast(),
            12,
            pts.len(),
            offsets.as_mut_ptr(),
            ids.as_mut_ptr(),
            total,
            &mut total,
        )
    };
    assert_eq!(st, BpmStatus::BPM_OK, "{}", last_error());
    (offsets, ids)
}

#[test]
fn every_kind_matches_brute_force_through_the_c_abi() {
    let ph = photons(600, 1);
    let pts = query_points(&ph, 300, 2);
    let segs = segments(150, 3);
    let reference = build(BPM_STORE_BRUTE_FORCE, &ph);
    let want_points: Vec<Vec<u32>> = pts
        .iter()
        .map(|&p| sorted(point_hits(&reference, p)))
        .collect();
    let want_segs: Vec<Vec<(u32, f32)>> = segs
        .iter()
        .map(|s| sorted(segment_hits(&reference, s)))
        .collect();
    assert!(want_points.iter().map(Vec::len).sum::<usize>() > 300);
    assert!(want_segs.iter().map(Vec::len).sum::<usize>() > 300);
    for kind in KINDS {
        let store = build(kind, &ph);
        for (k, &p) in pts.iter().enumerate() {
            assert_eq!(
                sorted(point_hits(&store, p)),
                want_points[k],
                "kind {kind}, point {k} {p:?}"
            );
        }
        for (k, s) in segs.iter().enumerate() {
            assert_eq!(
                sorted(segment_hits(&store, s)),
                want_segs[k],
                "kind {kind}, segment {k} {s:?}"
            );
        }
        let mut stats = BpmStoreStats::default();
        // SAFETY: valid handle and out-parameter.
        assert_eq!(
            unsafe { bpm_store_stats(store.0, &mut stats) },
            BpmStatus::BPM_OK
        );
        assert_eq!(stats.kind, kind);
        assert_eq!(stats.photons, ph.centers.len() as u64);
        assert!(stats.bytes > 0);
    }
}

/// `bpm_store_build_for`: `queries` as built (`None` for an unknown value, to see it refused).
fn build_for(kind: u32, ph: &Photons, queries: u32) -> Result<Store, BpmStatus> {
    let p = params(kind);
    let mut out = null_mut();
    // SAFETY: packed arrays of `len` elements; valid out-parameter.
    let st = unsafe {
        bpm_store_build_for(
            ph.centers.as_ptr().cast(),
            12,
            ph.radii.as_ptr(),
            4,
            ph.centers.len(),
            &p,
            queries,
            &mut out,
        )
    };
    if st != BpmStatus::BPM_OK {
        assert!(out.is_null(), "out_store written on failure");
        return Err(st);
    }
    Ok(Store(out))
}

fn stats_of(store: &Store) -> BpmStoreStats {
    let mut stats = BpmStoreStats::default();
    // SAFETY: valid handle and out-parameter.
    assert_eq!(
        unsafe { bpm_store_stats(store.0, &mut stats) },
        BpmStatus::BPM_OK
    );
    stats
}

#[test]
fn stores_built_for_one_query_kind_answer_both_exactly() {
    let ph = photons(2000, 4);
    let pts = query_points(&ph, 300, 5);
    let segs = segments(150, 6);
    let reference = build(BPM_STORE_BRUTE_FORCE, &ph);
    for kind in KINDS {
        let full = stats_of(&build(kind, &ph));
        for queries in [
            BPM_QUERIES_POINTS_AND_SEGMENTS,
            BPM_QUERIES_POINTS,
            BPM_QUERIES_SEGMENTS,
        ] {
            let store = build_for(kind, &ph, queries).expect("built");
            for (k, &p) in pts.iter().enumerate() {
                assert_eq!(
                    sorted(point_hits(&store, p)),
                    sorted(point_hits(&reference, p)),
                    "kind {kind}, queries {queries}, point {k} {p:?}"
                );
            }
            for (k, s) in segs.iter().enumerate() {
                assert_eq!(
                    sorted(segment_hits(&store, s)),
                    sorted(segment_hits(&reference, s)),
                    "kind {kind}, queries {queries}, segment {k} {s:?}"
                );
            }
            let stats = stats_of(&store);
            // Only the hash tree has two indexes: built for one kind, it holds less.
            let skips = kind == BPM_STORE_HASH_TREE && queries != BPM_QUERIES_POINTS_AND_SEGMENTS;
            assert_eq!(
                stats.bytes < full.bytes,
                skips,
                "kind {kind}, queries {queries}"
            );
            let tables = stats.tables_per_level.iter().sum::<u32>();
            if skips && queries == BPM_QUERIES_SEGMENTS {
                assert_eq!(tables, 0, "a segment store without tables");
            } else {
                assert_eq!(stats.tables_per_level, full.tables_per_level);
            }
        }
    }
    // Unknown queries: refused, with the values named.
    for queries in [3, u32::MAX] {
        let st = build_for(BPM_STORE_HASH_TREE, &ph, queries).err();
        expect_failure(
            st.expect("refused"),
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
            "BPM_QUERIES_POINTS",
        );
        assert!(
            message().starts_with("bpm_store_build_for"),
            "{}",
            message()
        );
    }
}

#[test]
fn build_rejects_each_bad_input_with_its_own_status() {
    let ph = photons(10, 4);
    let c = ph.centers.as_ptr().cast::<f32>();
    let r = ph.radii.as_ptr();
    let n = ph.centers.len();
    let p = params(BPM_STORE_HASH_TREE);
    let sentinel = std::ptr::NonNull::<BpmStore>::dangling().as_ptr();

    let run = |centers: *const f32,
               cs: usize,
               radii: *const f32,
               rs: usize,
               count: usize,
               params: *const BpmStoreParams| {
        bpm_clear_error();
        let mut out = sentinel;
        // SAFETY: every pointer is NULL or valid for what the call may read; the call
        // validates sizes before reading.
        let st = unsafe { bpm_store_build(centers, cs, radii, rs, count, params, &mut out) };
        assert_eq!(out, sentinel, "out_store written on failure ({st})");
        st
    };

    // NULL pointers.
    bpm_clear_error();
    // SAFETY: NULL out_store is checked.
    let st = unsafe { bpm_store_build(c, 12, r, 4, n, &p, null_mut()) };
    expect_failure(st, BpmStatus::BPM_ERROR_NULL_POINTER, "out_store");
    expect_failure(
        run(c, 12, r, 4, n, null()),
        BpmStatus::BPM_ERROR_NULL_POINTER,
        "params",
    );
    expect_failure(
        run(null(), 12, r, 4, n, &p),
        BpmStatus::BPM_ERROR_NULL_POINTER,
        "centers",
    );
    expect_failure(
        run(c, 12, null(), 4, n, &p),
        BpmStatus::BPM_ERROR_NULL_POINTER,
        "radii",
    );

    // Bad centres name the photon.
    for (bad, what) in [
        (f32::NAN, "NaN"),
        (f32::INFINITY, "+inf"),
        (f32::NEG_INFINITY, "-inf"),
        (2e18, "2e18"),
    ] {
        let mut centers = ph.centers.clone();
        centers[3][1] = bad;
        let st = run(centers.as_ptr().cast(), 12, r, 4, n, &p);
        assert_eq!(st, BpmStatus::BPM_ERROR_NON_FINITE, "{what}");
        expect_failure(st, BpmStatus::BPM_ERROR_NON_FINITE, "photon 3");
    }

    // Bad radii name the photon.
    for (bad, what) in [
        (0.0, "zero"),
        (-1.0, "negative"),
        (f32::NAN, "NaN"),
        (f32::INFINITY, "inf"),
        (2e18, "huge"),
    ] {
        let mut radii = ph.radii.clone();
        radii[7] = bad;
        let st = run(c, 12, radii.as_ptr(), 4, n, &p);
        assert_eq!(st, BpmStatus::BPM_ERROR_INVALID_RADIUS, "{what}");
        expect_failure(st, BpmStatus::BPM_ERROR_INVALID_RADIUS, "photon 7");
    }
    // With a shared radius (stride 0), a bad one is reported at photon 0.
    let zero = 0.0f32;
    expect_failure(
        run(c, 12, &zero, 0, n, &p),
        BpmStatus::BPM_ERROR_INVALID_RADIUS,
        "photon 0",
    );

    // Strides.
    for stride in [0, 4, 5, 8, 13, 14] {
        expect_failure(
            run(c, stride, r, 4, n, &p),
            BpmStatus::BPM_ERROR_INVALID_STRIDE,
            "centers",
        );
    }
    for stride in [1, 2, 3, 6] {
        expect_failure(
            run(c, 12, r, stride, n, &p),
            BpmStatus::BPM_ERROR_INVALID_STRIDE,
            "radii",
        );
    }

    // Counts: the size checks come before any read.
    expect_failure(
        run(c, 12, r, 4, usize::MAX, &p),
        BpmStatus::BPM_ERROR_COUNT_OVERFLOW,
        "address space",
    );
    expect_failure(
        run(c, 12, r, 0, usize::MAX / 12 + 1, &p),
        BpmStatus::BPM_ERROR_COUNT_OVERFLOW,
        "centers",
    );
    expect_failure(
        run(c, 12, r, 0, BPM_MAX_PHOTONS as usize + 1, &p),
        BpmStatus::BPM_ERROR_COUNT_OVERFLOW,
        "BPM_MAX_PHOTONS",
    );

    // Kinds and parameters.
    let mut unknown = p;
    unknown.kind = 99;
    expect_failure(
        run(c, 12, r, 4, n, &unknown),
        BpmStatus::BPM_ERROR_UNKNOWN_KIND,
        "99",
    );
    let mut out_params = p;
    out_params.leaf_size = 12345;
    bpm_clear_error();
    // SAFETY: valid out-parameter.
    let st = unsafe { bpm_store_params_default(99, &mut out_params) };
    expect_failure(st, BpmStatus::BPM_ERROR_UNKNOWN_KIND, "99");
    assert_eq!(out_params.leaf_size, 12345, "written on failure");
    bpm_clear_error();
    // SAFETY: NULL out-parameter is checked.
    let st = unsafe { bpm_store_params_default(BPM_STORE_KD_TREE, null_mut()) };
    expect_failure(st, BpmStatus::BPM_ERROR_NULL_POINTER, "out_params");
    let mut bad = p;
    bad.leaf_size = 0;
    expect_failure(
        run(c, 12, r, 4, n, &bad),
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        "leaf_size",
    );
    let mut bad = p;
    bad.grid_cell_scale = f32::NAN;
    expect_failure(
        run(c, 12, r, 4, n, &bad),
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        "grid_cell_scale",
    );
}

#[test]
fn params_default_mirrors_the_rust_defaults() {
    for kind in KINDS {
        let p = params(kind);
        let want = bpm::StoreParams::new(bpm::StoreKind::try_from(kind).unwrap());
        assert_eq!(p, BpmStoreParams::from_params(&want));
        assert_eq!(p.kind, kind);
    }
}

#[test]
fn empty_store_and_null_release() {
    // SAFETY: NULL is accepted.
    unsafe { bpm_store_release(null_mut()) };
    for kind in KINDS {
        let p = params(kind);
        let mut out = null_mut();
        // SAFETY: count 0 with NULL arrays is valid.
        let st = unsafe { bpm_store_build(null(), 12, null(), 0, 0, &p, &mut out) };
        assert_eq!(st, BpmStatus::BPM_OK, "{}", last_error());
        let store = Store(out);
        assert!(point_hits(&store, [0.0, 0.0, 0.0]).is_empty());
        assert!(segment_hits(
            &store,
            &BpmSegment::new([0.0; 3], [1.0, 0.0, 0.0], 0.0, 1.0)
        )
        .is_empty());
        let (offsets, ids) = batch_points(store.0, &[[1.0, 2.0, 3.0], [0.0; 3]]);
        assert_eq!(offsets, vec![0, 0, 0]);
        assert!(ids.is_empty());
        let mut stats = BpmStoreStats::default();
        // SAFETY: valid handle and out-parameter.
        assert_eq!(
            unsafe { bpm_store_stats(store.0, &mut stats) },
            BpmStatus::BPM_OK
        );
        assert_eq!(stats.photons, 0);
        assert_eq!(stats.kind, kind);
    }
}

#[test]
fn queries_reject_bad_input_and_report_short_buffers() {
    let ph = photons(300, 5);
    let store = build(BPM_STORE_HASH_TREE, &ph);
    let s = store.0.cast_const();
    // Photon 5 has the centre of photon 4, so this point lies in at least two balls.
    let p = ph.centers[5];
    let all = point_hits(&store, p);
    assert!(all.len() >= 2, "{}", all.len());

    let mut ids = vec![u32::MAX; 64];
    let mut count = usize::MAX;
    // SAFETY (all calls below): pointers are NULL or valid for the sizes passed.
    unsafe {
        bpm_clear_error();
        let st = bpm_store_query_point(null(), p.as_ptr(), ids.as_mut_ptr(), 64, &mut count);
        expect_failure(st, BpmStatus::BPM_ERROR_NULL_POINTER, "store");
        let st = bpm_store_query_point(s, null(), ids.as_mut_ptr(), 64, &mut count);
        expect_failure(st, BpmStatus::BPM_ERROR_NULL_POINTER, "point");
        let st = bpm_store_query_point(s, p.as_ptr(), ids.as_mut_ptr(), 64, null_mut());
        expect_failure(st, BpmStatus::BPM_ERROR_NULL_POINTER, "out_count");
        let st = bpm_store_query_point(s, p.as_ptr(), null_mut(), 64, &mut count);
        expect_failure(st, BpmStatus::BPM_ERROR_NULL_POINTER, "ids");
        assert_eq!(count, usize::MAX, "out_count written on failure");

        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            bpm_clear_error();
            let q = [1.0, bad, 2.0];
            let st = bpm_store_query_point(s, q.as_ptr(), ids.as_mut_ptr(), 64, &mut count);
            expect_failure(st, BpmStatus::BPM_ERROR_NON_FINITE, "query point");
            assert_eq!(count, usize::MAX, "out_count written on failure");
        }

        // Short buffer: the count needed, and as many ids as fit.
        bpm_clear_error();
        let cap = all.len() - 1;
        let st = bpm_store_query_point(s, p.as_ptr(), ids.as_mut_ptr(), cap, &mut count);
        expect_failure(
            st,
            BpmStatus::BPM_ERROR_BUFFER_TOO_SMALL,
            &format!("{}", all.len()),
        );
        assert_eq!(count, all.len());
        assert_eq!(&ids[..cap], &all[..cap]);
        assert_eq!(ids[cap], u32::MAX, "wrote past the capacity");

        // Segments.
        let seg = BpmSegment::new(p, [1.0, 0.5, 0.0], 0.0, 3.0);
        let all_seg = segment_hits(&store, &seg);
        assert!(all_seg.len() >= 2);
        let mut ts = vec![-1.0f32; 64];
        count = usize::MAX;
        bpm_clear_error();
        let st =
            bpm_store_query_segment(s, null(), ids.as_mut_ptr(), ts.as_mut_ptr(), 64, &mut count);
        expect_failure(st, BpmStatus::BPM_ERROR_NULL_POINTER, "segment");
        let backwards = BpmSegment::new(p, [1.0, 0.0, 0.0], 2.0, 1.0);
        let st = bpm_store_query_segment(
            s,
            &backwards,
            ids.as_mut_ptr(),
            ts.as_mut_ptr(),
            64,
            &mut count,
        );
        expect_failure(st, BpmStatus::BPM_ERROR_INVALID_ARGUMENT, "tmin");
        for k in 0..8 {
            let mut bad = seg;
            match k {
                0..=2 => bad.origin[k] = f32::NAN,
                3..=5 => bad.dir[k - 3] = f32::INFINITY,
                6 => bad.tmin = f32::NEG_INFINITY,
                _ => bad.tmax = f32::NAN,
            }
            bpm_clear_error();
            let st =
                bpm_store_query_segment(s, &bad, ids.as_mut_ptr(), ts.as_mut_ptr(), 64, &mut count);
            expect_failure(st, BpmStatus::BPM_ERROR_NON_FINITE, "NaN or infinite");
        }
        assert_eq!(count, usize::MAX, "out_count written on failure");
        bpm_clear_error();
        ids.fill(u32::MAX);
        let cap = all_seg.len() - 1;
        let st =
            bpm_store_query_segment(s, &seg, ids.as_mut_ptr(), ts.as_mut_ptr(), cap, &mut count);
        expect_failure(
            st,
            BpmStatus::BPM_ERROR_BUFFER_TOO_SMALL,
            &format!("capacity >= {}", all_seg.len()),
        );
        assert_eq!(count, all_seg.len());
        for k in 0..cap {
            assert_eq!((ids[k], ts[k]), all_seg[k]);
        }
        assert_eq!(ids[cap], u32::MAX);
        // `ts` may be NULL.
        let st = bpm_store_query_segment(s, &seg, ids.as_mut_ptr(), null_mut(), 64, &mut count);
        assert_eq!(st, BpmStatus::BPM_OK);
        assert_eq!(
            ids[..count],
            all_seg.iter().map(|h| h.0).collect::<Vec<_>>()[..]
        );

        // Stats.
        bpm_clear_error();
        expect_failure(
            bpm_store_stats(s, null_mut()),
            BpmStatus::BPM_ERROR_NULL_POINTER,
            "out_stats",
        );
        let mut stats = BpmStoreStats::default();
        expect_failure(
            bpm_store_stats(null(), &mut stats),
            BpmStatus::BPM_ERROR_NULL_POINTER,
            "store",
        );
    }
}

#[test]
fn batches_equal_single_queries_and_report_short_buffers() {
    let ph = photons(500, 6);
    let pts = query_points(&ph, 200, 7);
    let segs = segments(120, 8);
    for kind in KINDS {
        let store = build(kind, &ph);
        let (offsets, ids) = batch_points(store.0, &pts);
        assert_eq!(offsets[0], 0);
        for (k, &p) in pts.iter().enumerate() {
            assert_eq!(
                ids[offsets[k]..offsets[k + 1]],
                point_hits(&store, p)[..],
                "kind {kind} point {k}"
            );
        }
        let total = ids.len();
        assert!(total > 100);

        // Too small: the needed total, complete offsets, and the first `cap` ids.
        let cap = total / 3;
        let mut short_offsets = vec![usize::MAX; pts.len() + 1];
        let mut short_ids = vec![u32::MAX; total];
        let mut got = 0;
        bpm_clear_error();
        // SAFETY: `short_ids` holds `total >= cap` elements; `short_offsets` n + 1.
        let st = unsafe {
            bpm_store_query_points(
                store.0,
                pts.as_ptr().cast(),
                12,
                pts.len(),
                short_offsets.as_mut_ptr(),
                short_ids.as_mut_ptr(),
                cap,
                &mut got,
            )
        };
        expect_failure(
            st,
            BpmStatus::BPM_ERROR_BUFFER_TOO_SMALL,
            &format!("capacity >= {total}"),
        );
        assert_eq!(got, total);
        assert_eq!(short_offsets, offsets);
        assert_eq!(short_ids[..cap], ids[..cap]);
        assert!(
            short_ids[cap..].iter().all(|&v| v == u32::MAX),
            "wrote past the capacity"
        );

        // Segments, with and without `ts`.
        let n = segs.len();
        let mut seg_offsets = vec![usize::MAX; n + 1];
        let mut seg_total = 0;
        // SAFETY: size query: capacity 0, NULL ids and ts.
        let st = unsafe {
            bpm_store_query_segments(
                store.0,
                segs.as_ptr(),
                n,
                seg_offsets.as_mut_ptr(),
                null_mut(),
                null_mut(),
                0,
                &mut seg_total,
            )
        };
        assert_eq!(st, BpmStatus::BPM_ERROR_BUFFER_TOO_SMALL);
        assert_eq!(seg_offsets[n], seg_total);
        let mut seg_ids = vec![0u32; seg_total];
        let mut seg_ts = vec![0f32; seg_total];
        // SAFETY: buffers of `seg_total` elements.
        let st = unsafe {
            bpm_store_query_segments(
                store.0,
                segs.as_ptr(),
                n,
                seg_offsets.as_mut_ptr(),
                seg_ids.as_mut_ptr(),
                seg_ts.as_mut_ptr(),
                seg_total,
                &mut seg_total,
            )
        };
        assert_eq!(st, BpmStatus::BPM_OK, "{}", last_error());
        for (k, s) in segs.iter().enumerate() {
            let got: Vec<(u32, f32)> = (seg_offsets[k]..seg_offsets[k + 1])
                .map(|j| (seg_ids[j], seg_ts[j]))
                .collect();
            assert_eq!(got, segment_hits(&store, s), "kind {kind} segment {k}");
        }
        let cap = seg_total / 2;
        let mut short_ids = vec![u32::MAX; seg_total];
        let mut short_offsets = vec![usize::MAX; n + 1];
        let mut got = 0;
        // SAFETY: `short_ids` holds at least `cap` elements; NULL ts.
        let st = unsafe {
            bpm_store_query_segments(
                store.0,
                segs.as_ptr(),
                n,
                short_offsets.as_mut_ptr(),
                short_ids.as_mut_ptr(),
                null_mut(),
                cap,
                &mut got,
            )
        };
        assert_eq!(st, BpmStatus::BPM_ERROR_BUFFER_TOO_SMALL);
        assert_eq!(got, seg_total);
        assert_eq!(short_offsets, seg_offsets);
        assert_eq!(short_ids[..cap], seg_ids[..cap]);
        assert!(short_ids[cap..].iter().all(|&v| v == u32::MAX));
    }
}

#[test]
fn batches_validate_every_query_before_writing() {
    let ph = photons(100, 9);
    let store = build(BPM_STORE_KD_TREE, &ph);
    let mut pts = query_points(&ph, 20, 10);
    pts[13][2] = f32::NAN;
    let mut offsets = vec![usize::MAX; pts.len() + 1];
    let mut ids = vec![u32::MAX; 1000];
    let mut total = usize::MAX;
    // SAFETY (all calls below): pointers are NULL or valid for the sizes passed.
    unsafe {
        bpm_clear_error();
        let st = bpm_store_query_points(
            store.0,
            pts.as_ptr().cast(),
            12,
            pts.len(),
            offsets.as_mut_ptr(),
            ids.as_mut_ptr(),
            1000,
            &mut total,
        );
        expect_failure(st, BpmStatus::BPM_ERROR_NON_FINITE, "query point 13");
        assert!(
            offsets.iter().all(|&o| o == usize::MAX)
                && total == usize::MAX
                && ids.iter().all(|&v| v == u32::MAX)
        );

        let st = bpm_store_query_points(
            store.0,
            pts.as_ptr().cast(),
            12,
            pts.len(),
            null_mut(),
            ids.as_mut_ptr(),
            1000,
            &mut total,
        );
        expect_failure(st, BpmStatus::BPM_ERROR_NULL_POINTER, "offsets");
        let st = bpm_store_query_points(
            store.0,
            pts.as_ptr().cast(),
            12,
            pts.len(),
            offsets.as_mut_ptr(),
            ids.as_mut_ptr(),
            1000,
            null_mut(),
        );
        expect_failure(st, BpmStatus::BPM_ERROR_NULL_POINTER, "out_total");
        let st = bpm_store_query_points(
            store.0,
            null(),
            12,
            pts.len(),
            offsets.as_mut_ptr(),
            ids.as_mut_ptr(),
            1000,
            &mut total,
        );
        expect_failure(st, BpmStatus::BPM_ERROR_NULL_POINTER, "points");
        let st = bpm_store_query_points(
            store.0,
            pts.as_ptr().cast(),
            12,
            pts.len(),
            offsets.as_mut_ptr(),
            null_mut(),
            1000,
            &mut total,
        );
        expect_failure(st, BpmStatus::BPM_ERROR_NULL_POINTER, "ids");
        let st = bpm_store_query_points(
            store.0,
            pts.as_ptr().cast(),
            10,
            pts.len(),
            offsets.as_mut_ptr(),
            ids.as_mut_ptr(),
            1000,
            &mut total,
        );
        expect_failure(st, BpmStatus::BPM_ERROR_INVALID_STRIDE, "points");
        let st = bpm_store_query_points(
            store.0,
            pts.as_ptr().cast(),
            12,
            usize::MAX,
            offsets.as_mut_ptr(),
            ids.as_mut_ptr(),
            1000,
            &mut total,
        );
        expect_failure(st, BpmStatus::BPM_ERROR_COUNT_OVERFLOW, "");
        assert!(offsets.iter().all(|&o| o == usize::MAX) && total == usize::MAX);

        // n = 0 with NULL points is fine and writes offsets[0].
        let st = bpm_store_query_points(
            store.0,
            null(),
            12,
            0,
            offsets.as_mut_ptr(),
            null_mut(),
            0,
            &mut total,
        );
        assert_eq!(st, BpmStatus::BPM_OK);
        assert_eq!((offsets[0], total), (0, 0));

        let mut segs = segments(10, 11);
        segs[4].tmin = segs[4].tmax + 1.0;
        offsets.fill(usize::MAX);
        total = usize::MAX;
        bpm_clear_error();
        let st = bpm_store_query_segments(
            store.0,
            segs.as_ptr(),
            segs.len(),
            offsets.as_mut_ptr(),
            ids.as_mut_ptr(),
            null_mut(),
            1000,
            &mut total,
        );
        expect_failure(st, BpmStatus::BPM_ERROR_INVALID_ARGUMENT, "segment 4");
        segs[4] = segs[3];
        segs[7].dir[0] = f32::NAN;
        let st = bpm_store_query_segments(
            store.0,
            segs.as_ptr(),
            segs.len(),
            offsets.as_mut_ptr(),
            ids.as_mut_ptr(),
            null_mut(),
            1000,
            &mut total,
        );
        expect_failure(st, BpmStatus::BPM_ERROR_NON_FINITE, "segment 7");
        assert!(offsets.iter().all(|&o| o == usize::MAX) && total == usize::MAX);
    }
}

struct Counter {
    calls: usize,
    stop_after: usize,
    hits: Vec<(usize, u32, f32)>,
}

unsafe extern "C" fn on_point(user: *mut c_void, k: usize, id: u32) -> c_int {
    // SAFETY: `user` is the `Counter` the test passed.
    let c = unsafe { &mut *user.cast::<Counter>() };
    c.calls += 1;
    c.hits.push((k, id, 0.0));
    c_int::from(c.calls >= c.stop_after) * 7
}

unsafe extern "C" fn on_segment(user: *mut c_void, k: usize, id: u32, t: f32) -> c_int {
    // SAFETY: `user` is the `Counter` the test passed.
    let c = unsafe { &mut *user.cast::<Counter>() };
    c.calls += 1;
    c.hits.push((k, id, t));
    c_int::from(c.calls >= c.stop_after)
}

#[test]
fn callbacks_visit_every_hit_and_cancel() {
    let ph = photons(400, 12);
    let pts = query_points(&ph, 100, 13);
    let segs = segments(60, 14);
    let store = build(BPM_STORE_HASHED_GRID, &ph);
    let (offsets, ids) = batch_points(store.0, &pts);
    let mut want = Vec::new();
    for k in 0..pts.len() {
        for &id in &ids[offsets[k]..offsets[k + 1]] {
            want.push((k, id, 0.0));
        }
    }
    // SAFETY (all calls below): pointers valid; the callbacks get a live `Counter`.
    unsafe {
        let mut c = Counter {
            calls: 0,
            stop_after: usize::MAX,
            hits: Vec::new(),
        };
        let user = std::ptr::addr_of_mut!(c).cast::<c_void>();
        let st = bpm_store_for_each_point(
            store.0,
            pts.as_ptr().cast(),
            12,
            pts.len(),
            Some(on_point),
            user,
        );
        assert_eq!(st, BpmStatus::BPM_OK);
        assert_eq!(c.hits, want);

        let mut c = Counter {
            calls: 0,
            stop_after: 5,
            hits: Vec::new(),
        };
        let user = std::ptr::addr_of_mut!(c).cast::<c_void>();
        bpm_clear_error();
        let st = bpm_store_for_each_point(
            store.0,
            pts.as_ptr().cast(),
            12,
            pts.len(),
            Some(on_point),
            user,
        );
        expect_failure(st, BpmStatus::BPM_ERROR_CANCELLED, "returned 7");
        assert_eq!(c.calls, 5);
        assert_eq!(c.hits[..], want[..5]);

        bpm_clear_error();
        let st = bpm_store_for_each_point(store.0, pts.as_ptr().cast(), 12, pts.len(), None, user);
        expect_failure(st, BpmStatus::BPM_ERROR_NULL_POINTER, "callback");
        let mut bad = pts.clone();
        bad[50][0] = f32::INFINITY;
        let mut c = Counter {
            calls: 0,
            stop_after: usize::MAX,
            hits: Vec::new(),
        };
        let user = std::ptr::addr_of_mut!(c).cast::<c_void>();
        let st = bpm_store_for_each_point(
            store.0,
            bad.as_ptr().cast(),
            12,
            bad.len(),
            Some(on_point),
            user,
        );
        expect_failure(st, BpmStatus::BPM_ERROR_NON_FINITE, "query point 50");
        assert_eq!(c.calls, 0, "called before the input was checked");

        // Segments.
        let mut want = Vec::new();
        for (k, s) in segs.iter().enumerate() {
            want.extend(
                segment_hits(&store, s)
                    .into_iter()
                    .map(|(id, t)| (k, id, t)),
            );
        }
        assert!(want.len() > 10);
        let mut c = Counter {
            calls: 0,
            stop_after: usize::MAX,
            hits: Vec::new(),
        };
        let user = std::ptr::addr_of_mut!(c).cast::<c_void>();
        let st =
            bpm_store_for_each_segment(store.0, segs.as_ptr(), segs.len(), Some(on_segment), user);
        assert_eq!(st, BpmStatus::BPM_OK);
        assert_eq!(c.hits, want);
        let mut c = Counter {
            calls: 0,
            stop_after: 3,
            hits: Vec::new(),
        };
        let user = std::ptr::addr_of_mut!(c).cast::<c_void>();
        let st =
            bpm_store_for_each_segment(store.0, segs.as_ptr(), segs.len(), Some(on_segment), user);
        expect_failure(st, BpmStatus::BPM_ERROR_CANCELLED, "stopped");
        assert_eq!(c.hits[..], want[..3]);
        let st = bpm_store_for_each_segment(store.0, segs.as_ptr(), segs.len(), None, user);
        expect_failure(st, BpmStatus::BPM_ERROR_NULL_POINTER, "callback");
        let st =
            bpm_store_for_each_segment(null(), segs.as_ptr(), segs.len(), Some(on_segment), user);
        expect_failure(st, BpmStatus::BPM_ERROR_NULL_POINTER, "store");
    }
}

struct Nested {
    store: *const BpmStore,
    outer: Vec<(usize, u32)>,
    inner_total: usize,
}

unsafe extern "C" fn nested_query(user: *mut c_void, k: usize, id: u32) -> c_int {
    // SAFETY: `user` is the `Nested` the test passed.
    let n = unsafe { &mut *user.cast::<Nested>() };
    n.outer.push((k, id));
    // Query the same store from inside the walk, on the same thread.
    let p = [5.0f32, 5.0, 5.0];
    let mut ids = [0u32; 256];
    let mut count = 0;
    // SAFETY: live store, buffers of the sizes passed.
    let st = unsafe {
        bpm_store_query_point(n.store, p.as_ptr(), ids.as_mut_ptr(), ids.len(), &mut count)
    };
    if st != BpmStatus::BPM_OK {
        return 1;
    }
    n.inner_total += count;
    0
}

#[test]
fn callbacks_may_query_again() {
    let ph = photons(300, 15);
    let pts = query_points(&ph, 40, 16);
    let store = build(BPM_STORE_HASH_TREE, &ph);
    let (offsets, ids) = batch_points(store.0, &pts);
    let inner = point_hits(&store, [5.0, 5.0, 5.0]).len();
    let mut n = Nested {
        store: store.0,
        outer: Vec::new(),
        inner_total: 0,
    };
    // SAFETY: live store; the callback gets a live `Nested`.
    let st = unsafe {
        bpm_store_for_each_point(
            store.0,
            pts.as_ptr().cast(),
            12,
            pts.len(),
            Some(nested_query),
            std::ptr::addr_of_mut!(n).cast(),
        )
    };
    assert_eq!(st, BpmStatus::BPM_OK, "{}", last_error());
    let want: Vec<(usize, u32)> = (0..pts.len())
        .flat_map(|k| {
            ids[offsets[k]..offsets[k + 1]]
                .iter()
                .map(move |&id| (k, id))
        })
        .collect();
    assert_eq!(n.outer, want);
    assert_eq!(n.inner_total, inner * want.len());
}

#[test]
fn eight_threads_get_the_answers_of_one() {
    let ph = photons(2000, 17);
    let pts = query_points(&ph, 1500, 18);
    let segs = segments(400, 19);
    for kind in [BPM_STORE_HASH_TREE, BPM_STORE_HASHED_GRID] {
        let store = build(kind, &ph);
        let single_points = batch_points(store.0, &pts);
        let single_segs: Vec<Vec<(u32, f32)>> =
            segs.iter().map(|s| segment_hits(&store, s)).collect();
        // A shared reference to the handle: `BpmStore` is `Sync`.
        // SAFETY: the handle is live for the whole scope.
        let shared: &BpmStore = unsafe { &*store.0 };
        std::thread::scope(|scope| {
            let workers: Vec<_> = (0..8)
                .map(|t| {
                    let (pts, segs) = (&pts, &segs);
                    scope.spawn(move || {
                        let handle: *const BpmStore = shared;
                        let mut results = Vec::new();
                        for round in 0..3 {
                            // Rotate the work so that threads run different queries at once.
                            let start = (t * 97 + round * 31) % pts.len();
                            let rotated: Vec<[f32; 3]> =
                                pts[start..].iter().chain(&pts[..start]).copied().collect();
                            results.push((start, batch_points(handle, &rotated)));
                        }
                        let mut seg_results = Vec::new();
                        for s in segs.iter() {
                            let mut ids = [0u32; 512];
                            let mut ts = [0f32; 512];
                            let mut count = 0;
                            // SAFETY: live handle; buffers of 512.
                            let st = unsafe {
                                bpm_store_query_segment(
                                    handle,
                                    s,
                                    ids.as_mut_ptr(),
                                    ts.as_mut_ptr(),
                                    512,
                                    &mut count,
                                )
                            };
                            assert_eq!(st, BpmStatus::BPM_OK);
                            seg_results.push(
                                ids[..count]
                                    .iter()
                                    .copied()
                                    .zip(ts[..count].iter().copied())
                                    .collect::<Vec<_>>(),
                            );
                        }
                        (results, seg_results)
                    })
                })
                .collect();
            let (offsets, ids) = &single_points;
            for w in workers {
                let (results, seg_results) = w.join().unwrap();
                for (start, (o, i)) in results {
                    for k in 0..pts.len() {
                        let orig = (start + k) % pts.len();
                        assert_eq!(
                            i[o[k]..o[k + 1]],
                            ids[offsets[orig]..offsets[orig + 1]],
                            "kind {kind} point {orig}"
                        );
                    }
                }
                assert_eq!(seg_results, single_segs);
            }
        });
    }
}

#[test]
fn strided_input_builds_the_same_store() {
    /// Photons embedded in a caller's 32-byte struct.
    #[repr(C)]
    #[derive(Clone, Copy)]
    struct CameraPhoton {
        pixel: u32,
        weight: f32,
        center: [f32; 3],
        normal: [f32; 3],
    }
    assert_eq!(std::mem::size_of::<CameraPhoton>(), 32);
    let ph = photons(700, 20);
    let radius = 0.6f32;
    let embedded: Vec<CameraPhoton> = ph
        .centers
        .iter()
        .enumerate()
        .map(|(i, &c)| CameraPhoton {
            pixel: i as u32,
            weight: 1.0,
            center: c,
            normal: [0.0, 0.0, 1.0],
        })
        .collect();
    let uniform = Photons {
        centers: ph.centers.clone(),
        radii: vec![radius; ph.centers.len()],
    };
    let pts = query_points(&uniform, 300, 21);
    // The centres inside the structs, with provenance over the whole array.
    let embedded_centers = embedded
        .as_ptr()
        .cast::<u8>()
        .wrapping_add(std::mem::offset_of!(CameraPhoton, center))
        .cast::<f32>();
    for kind in KINDS {
        let packed = build(kind, &uniform);
        let p = params(kind);
        let mut out = null_mut();
        // SAFETY: centres at offset 8 of each 32-byte element; one shared radius.
        let st = unsafe {
            bpm_store_build(
                embedded_centers,
                std::mem::size_of::<CameraPhoton>(),
                &radius,
                0,
                embedded.len(),
                &p,
                &mut out,
            )
        };
        assert_eq!(st, BpmStatus::BPM_OK, "{}", last_error());
        let strided = Store(out);
        assert_eq!(
            batch_points(packed.0, &pts),
            batch_points(strided.0, &pts),
            "kind {kind}"
        );
        let (mut a, mut b) = (BpmStoreStats::default(), BpmStoreStats::default());
        // SAFETY: live handles, valid out-parameters.
        unsafe {
            assert_eq!(bpm_store_stats(packed.0, &mut a), BpmStatus::BPM_OK);
            assert_eq!(bpm_store_stats(strided.0, &mut b), BpmStatus::BPM_OK);
        }
        assert_eq!(a, b, "kind {kind}");

        // Query points may be strided too: the centres inside the structs.
        let mut offsets = vec![0usize; embedded.len() + 1];
        let mut total = 0;
        // SAFETY: size query over 32-byte strided points.
        let st = unsafe {
            bpm_store_query_points(
                strided.0,
                embedded_centers,
                32,
                embedded.len(),
                offsets.as_mut_ptr(),
                null_mut(),
                0,
                &mut total,
            )
        };
        assert_eq!(st, BpmStatus::BPM_ERROR_BUFFER_TOO_SMALL);
        let (want_offsets, _) = batch_points(strided.0, &uniform.centers);
        assert_eq!(offsets, want_offsets);
    }
}

#[test]
fn last_error_is_per_thread() {
    bpm_clear_error();
    // SAFETY: NULL out-parameter is checked.
    let st = unsafe { bpm_store_params_default(BPM_STORE_HASH_TREE, null_mut()) };
    assert_eq!(st, BpmStatus::BPM_ERROR_NULL_POINTER);
    let mine = message();
    assert!(mine.starts_with("bpm_store_params_default: "), "{mine}");
    let theirs = std::thread::spawn(|| {
        let before = message();
        // SAFETY: NULL out-parameter is checked.
        let st = unsafe { bpm_store_params_default(42, null_mut()) };
        (before, st, message())
    })
    .join()
    .unwrap();
    assert_eq!(theirs.0, "");
    assert_eq!(theirs.1, BpmStatus::BPM_ERROR_NULL_POINTER);
    assert!(!theirs.2.is_empty());
    assert_eq!(
        message(),
        mine,
        "another thread's failure changed this thread's message"
    );
    // Success leaves the message; clearing empties it.
    params(BPM_STORE_KD_TREE);
    assert_eq!(message(), mine);
    bpm_clear_error();
    assert_eq!(message(), "");
}

#[test]
fn version_and_status_names() {
    assert_eq!(
        bpm_version(),
        BPM_VERSION_MAJOR << 16 | BPM_VERSION_MINOR << 8 | BPM_VERSION_PATCH
    );
    for st in BpmStatus::ALL {
        // SAFETY: static NUL-terminated strings.
        let name = unsafe { CStr::from_ptr(bpm_status_name(st as c_int)) };
        assert_eq!(name.to_str().unwrap(), st.name());
    }
}

#[test]
fn build_scratch_is_kept_between_builds_and_released_on_request() {
    // Large enough for the build to keep its arrays; other tests in this process build and
    // take kept arrays too, so a release that finds them taken is tried again.
    let ph = photons(100_000, 77);
    let reference = build(BPM_STORE_BRUTE_FORCE, &photons(100_000, 77));
    let mut released = 0;
    for _ in 0..20 {
        let store = build(BPM_STORE_HASH_TREE, &ph);
        released = bpm_store_release_build_scratch();
        // The store owns its own memory: it answers as before after the release.
        for p in [[5.0, 5.0, 5.0], [1.0, 9.0, 3.0]] {
            assert_eq!(
                sorted(point_hits(&store, p)),
                sorted(point_hits(&reference, p))
            );
        }
        if released > 0 {
            break;
        }
    }
    // About four arrays of 16 bytes per photon or per cell entry.
    assert!(released >= 16 * 100_000, "{released} bytes released");
    let again = build(BPM_STORE_HASH_TREE, &ph);
    let p = [5.0, 5.0, 5.0];
    assert_eq!(
        sorted(point_hits(&again, p)),
        sorted(point_hits(&reference, p))
    );
}
