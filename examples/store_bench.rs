//! Builds every store kind on the same photons and prints build time, memory, and query rates,
//! with ratios to the kd-tree measured side by side in this run (single thread for queries).
//!
//! `cargo run --release --example store_bench [-- --sizes 100000,1000000 --dists room,caustic,uniform]`

#[path = "../tests/common/datasets.rs"]
mod datasets;

use bpm::{build_store, PhotonStore, Segment, SegmentHit, StoreKind, StoreParams};
use datasets::{Photons, Rng};
use glam::Vec3;
use std::time::Instant;

struct Row {
    kind: String,
    build_ms: f64,
    bytes_per_photon: f64,
    point_qps: f64,
    seg_qps: f64,
    hits_point: f64,
    hits_seg: f64,
    check: u64,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str, default: &str| -> String {
        args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned().unwrap_or_else(|| default.to_string())
    };
    let sizes: Vec<usize> = arg("--sizes", "100000,1000000").split(',').map(|s| s.parse().expect("size")).collect();
    let dists: Vec<String> = arg("--dists", "room,caustic,uniform").split(',').map(String::from).collect();
    let points: usize = arg("--points", "200000").parse().unwrap();
    let segments: usize = arg("--segments", "20000").parse().unwrap();
    let threads: usize = arg("--build-threads", "0").parse().unwrap();

    println!("| dist | photons | store | build ms | B/photon | point q/s | segment q/s | hits/pt | hits/seg | build/kd | bytes/kd | point/kd | seg/kd |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for d in &dists {
        for &n in &sizes {
            let ph = make(d, n, 1);
            let probe = make(d, points.max(segments), 2);
            let mut rng = Rng(3);
            let pts: Vec<Vec3> = (0..points).map(|i| Vec3::from(probe.centers[i % probe.centers.len()])).collect();
            let segs: Vec<Segment> = (0..segments)
                .map(|_| {
                    let a = Vec3::from(probe.centers[rng.below(probe.centers.len())]);
                    let b = Vec3::from(probe.centers[rng.below(probe.centers.len())]);
                    Segment::new(a, b - a, 0.0, 1.0)
                })
                .collect();
            let mut rows = Vec::new();
            for kind in [StoreKind::HashTree, StoreKind::KdTree, StoreKind::HashedGrid, StoreKind::BruteForce] {
                rows.push(measure(&ph, kind, threads as u32, &pts, &segs));
            }
            rows.push(measure_kiddo(&ph, &pts));
            let kd = rows.iter().find(|r| r.kind == "kd-tree").map(|r| (r.build_ms, r.bytes_per_photon, r.point_qps, r.seg_qps)).unwrap();
            for r in &rows {
                let ratio = |a: f64, b: f64| if a.is_finite() && b > 0.0 && a > 0.0 { format!("{:.2}", a / b) } else { "-".into() };
                println!(
                    "| {d} | {n} | {} | {:.1} | {:.1} | {} | {} | {:.1} | {:.1} | {} | {} | {} | {} |",
                    r.kind,
                    r.build_ms,
                    r.bytes_per_photon,
                    fmt_rate(r.point_qps),
                    fmt_rate(r.seg_qps),
                    r.hits_point,
                    r.hits_seg,
                    ratio(r.build_ms, kd.0),
                    ratio(r.bytes_per_photon, kd.1),
                    ratio(r.point_qps, kd.2),
                    ratio(r.seg_qps, kd.3),
                );
            }
            // The answers must agree: same number of hits over the same queries.
            let reference = rows.iter().find(|r| r.kind == "kd-tree").unwrap().check;
            for r in &rows {
                if r.check != reference && r.kind != "kiddo (peer)" && r.kind != "brute-force" {
                    println!("MISMATCH: {} checksum {} != kd-tree {}", r.kind, r.check, reference);
                }
            }
        }
    }
}

fn make(d: &str, n: usize, seed: u64) -> Photons {
    match d {
        "room" => datasets::room(n, seed),
        "caustic" => datasets::caustic(n, seed),
        "uniform" => datasets::uniform(n, seed),
        "clusters" => datasets::clusters(n, seed),
        "wide-radii" => datasets::wide_radii(n, seed),
        other => panic!("unknown distribution {other}"),
    }
}

fn fmt_rate(r: f64) -> String {
    if !r.is_finite() {
        "-".into()
    } else if r >= 1e6 {
        format!("{:.2}M", r / 1e6)
    } else {
        format!("{:.1}k", r / 1e3)
    }
}

fn measure(ph: &Photons, kind: StoreKind, threads: u32, pts: &[Vec3], segs: &[Segment]) -> Row {
    let params = StoreParams { kind, threads, ..StoreParams::new(kind) };
    // Best of three builds: the machine is shared.
    let mut build_ms = f64::INFINITY;
    let mut store: Option<Box<dyn PhotonStore>> = None;
    for _ in 0..3 {
        let t = Instant::now();
        let s = build_store(&ph.centers, &ph.radii, &params).expect("build");
        build_ms = build_ms.min(t.elapsed().as_secs_f64() * 1e3);
        store = Some(s);
    }
    let store = store.unwrap();
    // The oracle is O(n) per query: give it a slice of the queries.
    let n_pts = if kind == StoreKind::BruteForce { (pts.len() / 200).max(50) } else { pts.len() };
    let n_segs = if kind == StoreKind::BruteForce { (segs.len() / 50).max(20) } else { segs.len() };
    let mut out: Vec<u32> = Vec::with_capacity(1024);
    let mut check = 0u64;
    let mut hits = 0usize;
    let t = Instant::now();
    for p in &pts[..n_pts] {
        out.clear();
        store.query_point(*p, &mut out);
        hits += out.len();
    }
    let point_qps = n_pts as f64 / t.elapsed().as_secs_f64();
    check += hits as u64;
    let hits_point = hits as f64 / n_pts as f64;
    let mut sout: Vec<SegmentHit> = Vec::with_capacity(1024);
    let mut shits = 0usize;
    let t = Instant::now();
    for s in &segs[..n_segs] {
        sout.clear();
        store.query_segment(s, &mut sout);
        shits += sout.len();
    }
    let seg_qps = n_segs as f64 / t.elapsed().as_secs_f64();
    check = check.wrapping_mul(1_000_003).wrapping_add(shits as u64);
    Row {
        kind: kind.name().into(),
        build_ms,
        bytes_per_photon: store.stats().bytes as f64 / ph.centers.len() as f64,
        point_qps,
        seg_qps,
        hits_point,
        hits_seg: shits as f64 / n_segs as f64,
        check,
    }
}

/// kiddo's kd-tree as an outside peer: centres only, queried with the largest radius, then
/// filtered by each photon's own radius.
fn measure_kiddo(ph: &Photons, pts: &[Vec3]) -> Row {
    use kiddo::SquaredEuclidean;
    let t = Instant::now();
    let tree: kiddo::ImmutableKdTree<f32, 3> = kiddo::ImmutableKdTree::new_from_slice(&ph.centers);
    let build_ms = t.elapsed().as_secs_f64() * 1e3;
    let r2: Vec<f32> = ph.radii.iter().map(|r| r * r).collect();
    let max_r2 = r2.iter().cloned().fold(0.0, f32::max);
    let mut hits = 0usize;
    let t = Instant::now();
    for p in pts {
        let found = tree.within_unsorted::<SquaredEuclidean>(&p.to_array(), max_r2);
        hits += found.iter().filter(|nb| bpm::geom::point_in_ball(*p, Vec3::from(ph.centers[nb.item as usize]), r2[nb.item as usize])).count();
    }
    let point_qps = pts.len() as f64 / t.elapsed().as_secs_f64();
    Row {
        kind: "kiddo (peer)".into(),
        build_ms,
        bytes_per_photon: f64::NAN,
        point_qps,
        seg_qps: f64::NAN,
        hits_point: hits as f64 / pts.len() as f64,
        hits_seg: f64::NAN,
        check: 0,
    }
}
