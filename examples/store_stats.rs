//! Prints each store's stats on the benchmark distributions.
#[path = "../tests/common/datasets.rs"]
mod datasets;
use bpm::{build_store, StoreKind, StoreParams};

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(100_000);
    for ph in [
        datasets::room(n, 1),
        datasets::caustic(n, 1),
        datasets::uniform(n, 1),
        datasets::clusters(n, 1),
        datasets::wide_radii(n, 1),
    ] {
        for kind in [
            StoreKind::HashTree,
            StoreKind::KdTree,
            StoreKind::HashedGrid,
        ] {
            let s = build_store(&ph.centers, &ph.radii, &StoreParams::new(kind)).unwrap();
            println!("{:8} {:12} {:?}", ph.name, kind.name(), s.stats());
        }
        let t =
            bpm::store::hash_tree::HashTree::new(&ph.centers, &ph.radii, &StoreParams::default())
                .unwrap();
        let d = t.table_depths();
        println!(
            "  table depths: root {} sub {:?}",
            d[0],
            &d[1..d.len().min(8)]
        );
    }
}
