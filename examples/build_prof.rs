//! Builds one store kind many times over a captured phase's photons, for profilers and for
//! build-time ratios: `cargo run --release --example build_prof -- CAPTURE [KIND] [REPS] [THREADS]`.
use bpm::render::capture::PhaseCapture;
use bpm::*;
use std::time::Instant;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let path = a
        .get(1)
        .expect("usage: build_prof CAPTURE [KIND] [REPS] [THREADS]");
    let cap = PhaseCapture::read_from(&mut std::io::BufReader::new(
        std::fs::File::open(path).unwrap(),
    ))
    .unwrap();
    let kinds: Vec<StoreKind> = match a.get(2) {
        Some(k) => vec![StoreKind::from_name(k).expect("a store kind")],
        None => vec![
            StoreKind::HashTree,
            StoreKind::KdTree,
            StoreKind::HashedGrid,
        ],
    };
    let reps: usize = a.get(3).map(|s| s.parse().unwrap()).unwrap_or(20);
    let threads: u32 = a.get(4).map(|s| s.parse().unwrap()).unwrap_or(1);
    println!(
        "{}: {} photons, {} reps, {} build threads",
        path,
        cap.centers.len(),
        reps,
        threads
    );
    for kind in kinds {
        let params = StoreParams {
            threads,
            ..StoreParams::new(kind)
        };
        let mut best = f64::INFINITY;
        for _ in 0..reps {
            let t = Instant::now();
            let s = build_store(&cap.centers, &cap.radii, &params).unwrap();
            best = best.min(t.elapsed().as_secs_f64());
            std::hint::black_box(&s);
        }
        println!("{:<12} best build {:8.2} ms", kind.name(), best * 1e3);
    }
}
