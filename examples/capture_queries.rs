//! Point or segment queries of a captured phase on one store kind, for profilers:
//! `cargo run --release --example capture_queries -- CAPTURE KIND point|segment [REPS [BATCH]]`
//! (BATCH > 0: the queries go to the store BATCH at a time, through its batch query).
//! `LEAF`, `LEVELS` and `DEPTH` in the environment set the leaf size, the most table levels
//! and the deepest table depth.
use bpm::render::capture::PhaseCapture;
use bpm::*;
use glam::Vec3;
use std::time::Instant;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let usage = "usage: capture_queries CAPTURE KIND point|segment [REPS]";
    let cap = PhaseCapture::read_from(&mut std::io::BufReader::new(
        std::fs::File::open(a.get(1).expect(usage)).unwrap(),
    ))
    .unwrap();
    let kind = StoreKind::from_name(a.get(2).expect(usage)).expect("a store kind");
    let segments = a.get(3).map(|s| s == "segment").unwrap_or(false);
    let reps: usize = a.get(4).map(|s| s.parse().unwrap()).unwrap_or(10);
    let batch: usize = a.get(5).map(|s| s.parse().unwrap()).unwrap_or(0);
    let points: Vec<Vec3> = cap.points.iter().map(|p| Vec3::from(*p)).collect();
    let mut params = StoreParams::new(kind);
    if let Ok(l) = std::env::var("LEAF") {
        params.leaf_size = l.parse().unwrap();
    }
    if let Ok(l) = std::env::var("LEVELS") {
        params.max_table_levels = l.parse().unwrap();
    }
    if let Ok(d) = std::env::var("DEPTH") {
        params.max_table_depth = d.parse().unwrap();
    }
    let store = build_store(&cap.centers, &cap.radii, &params).unwrap();
    let (mut ids, mut hits, mut ends) = (Vec::new(), Vec::new(), Vec::new());
    let n = if segments {
        cap.segments.len()
    } else {
        cap.points.len()
    };
    let mut best = f64::INFINITY;
    let mut found = 0;
    for _ in 0..reps {
        let t = Instant::now();
        found = 0;
        if batch > 0 {
            for k in (0..n).step_by(batch) {
                let r = k..(k + batch).min(n);
                ends.clear();
                if segments {
                    hits.clear();
                    store.query_segments(&cap.segments[r], &mut hits, &mut ends);
                    found += hits.len();
                } else {
                    ids.clear();
                    store.query_points(&points[r], &mut ids, &mut ends);
                    found += ids.len();
                }
            }
        } else if segments {
            for s in &cap.segments {
                hits.clear();
                store.query_segment(s, &mut hits);
                found += hits.len();
            }
        } else {
            for p in &points {
                ids.clear();
                store.query_point(*p, &mut ids);
                found += ids.len();
            }
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    println!(
        "{} {}: {} queries, {} found, {:.0} q/s (best of {reps}, batch {batch}), {:.1} bytes a photon",
        kind.name(),
        if segments { "segment" } else { "point" },
        n,
        found,
        n as f64 / best,
        store.stats().bytes as f64 / cap.centers.len().max(1) as f64
    );
}
