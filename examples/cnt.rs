#[path = "../tests/common/datasets.rs"]
mod datasets;
use bpm::*;
use std::sync::atomic::Ordering::Relaxed;
fn main() {
    let leaf: u32 = std::env::args().nth(1).unwrap().parse().unwrap();
    for ph in [datasets::room(1000000, 1), datasets::caustic(1000000, 1)] {
        let probe = if ph.name == "room" {
            datasets::room(20000, 2)
        } else {
            datasets::caustic(20000, 2)
        };
        for kind in [
            StoreKind::HashTree,
            StoreKind::KdTree,
            StoreKind::HashedGrid,
        ] {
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
            for c in &bpm::store::CNT {
                c.store(0, Relaxed);
            }
            let mut out = vec![];
            let mut hits = 0;
            for c in &probe.centers {
                out.clear();
                s.query_point(glam::Vec3::from(*c), &mut out);
                hits += out.len();
            }
            let q = probe.centers.len() as f64;
            println!(
                "{} {:10} leaves/q {:.1} iters/q {:.1} nodes/q {:.1} hits/q {:.1} B/ph {:.1}",
                ph.name,
                kind.name(),
                bpm::store::CNT[0].load(Relaxed) as f64 / q,
                bpm::store::CNT[1].load(Relaxed) as f64 / q,
                bpm::store::CNT[2].load(Relaxed) as f64 / q,
                hits as f64 / q,
                s.stats().bytes as f64 / 1e6
            );
        }
    }
}
