//! Runs many point (or segment) queries on one store, for profilers.
//! `cargo run --release --example query_prof -- hash-tree room 100000 point` (any set that
//! `store_bench` knows; env: REPS,
//! SORTED, RADII=S to scale the radii, HOT=K to repeat each segment K times more, so that
//! the repeats find its nodes and photons in cache: compute apart from memory; SEG=chord for
//! segments between two photons, as `store_bench --segment-kind chord`, and COUNT=N of them
//! a pass instead of 20000)
#[path = "../tests/common/datasets.rs"]
mod datasets;
use bpm::*;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let kind = StoreKind::from_name(&a[1]).unwrap();
    let n: usize = a[3].parse().unwrap();
    // Any set `store_bench` knows (`datasets::by_name`), and probe points from another seed.
    let set = |n, seed| datasets::by_name(&a[2], n, seed).expect("unknown set");
    let (mut ph, mut probe) = (set(n, 1), set(50_000, 2));
    // RADII=S scales every radius (S < 1: few hits per query), as the set name `NAME~S` does.
    if let Ok(scale) = std::env::var("RADII") {
        let scale: f32 = scale.parse().unwrap();
        ph.radii.iter_mut().for_each(|r| *r *= scale);
    }
    if std::env::var("SORTED").is_ok() {
        probe.centers.sort_by(|a, b| {
            (a[2] * 8.0)
                .floor()
                .total_cmp(&(b[2] * 8.0).floor())
                .then((a[1] * 8.0).floor().total_cmp(&(b[1] * 8.0).floor()))
                .then(a[0].total_cmp(&b[0]))
        });
    }
    let leaf = a
        .get(5)
        .map(|s| s.parse().unwrap())
        .unwrap_or(StoreParams::default().leaf_size);
    let s = build_store(
        &ph.centers,
        &ph.radii,
        &StoreParams {
            kind,
            leaf_size: leaf,
            ..StoreParams::default()
        },
    )
    .unwrap();
    let mut out = Vec::new();
    let mut hits = 0;
    let t = std::time::Instant::now();
    if a[4] == "point" {
        for _ in 0..std::env::var("REPS")
            .map(|v| v.parse().unwrap())
            .unwrap_or(20)
        {
            for c in &probe.centers {
                out.clear();
                s.query_point(glam::Vec3::from(*c), &mut out);
                hits += out.len();
            }
        }
    } else {
        let mut sout = Vec::new();
        // Volume segments as `store_bench` makes them (`datasets::VolumeBox`), in the photons'
        // box.
        let reps: usize = std::env::var("REPS")
            .map(|v| v.parse().unwrap())
            .unwrap_or(1);
        let volume = datasets::VolumeBox::of(&ph.centers);
        let hot: usize = std::env::var("HOT")
            .map(|v| v.parse().unwrap())
            .unwrap_or(0);
        let mut rng = datasets::Rng(7);
        let chord = std::env::var("SEG").is_ok_and(|k| k == "chord");
        let count: usize = std::env::var("COUNT")
            .map(|v| v.parse().unwrap())
            .unwrap_or(20000);
        for i in 0..count * reps {
            if i % count == 0 {
                rng = datasets::Rng(7);
            }
            // SEG=chord: between two probe photons, as `store_bench --segment-kind chord`.
            let seg = if chord {
                datasets::chord(&probe.centers, &mut rng)
            } else {
                volume.segment(&mut rng)
            };
            for _ in 0..=hot {
                sout.clear();
                s.query_segment(&seg, &mut sout);
            }
            hits += sout.len();
        }
    }
    println!("{hits} hits in {:?}", t.elapsed());
}
