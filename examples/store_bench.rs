//! Builds every store kind on the same photons and prints build time, memory, and query rates,
//! with ratios to the kd-tree measured side by side in this run (single thread for queries).
//!
//! `cargo run --release --example store_bench [-- --sizes 100000,1000000 --dists room,caustic,uniform]`
//! (sets: room, caustic, uniform, clusters, wide-radii, plane, lattice, far-outliers, one-point)

#[path = "../tests/common/datasets.rs"]
mod datasets;

use bpm::store::hash_tree::HashTree;
use bpm::store::LevelRule;
use bpm::{build_store, PhotonStore, Segment, SegmentHit, StoreKind, StoreParams};
use datasets::{Photons, Rng, VolumeBox};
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

/// How many of each kind of query every store was timed on, where the slowest store would have
/// taken too long for all of them (see `--query-seconds`); `usize::MAX`: all.
#[derive(Clone, Copy)]
struct Timed {
    points: usize,
    segments: usize,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sizes: Vec<usize> = arg("--sizes", "100000,1000000")
        .split(',')
        .map(|s| s.parse().expect("size"))
        .collect();
    let dists: Vec<String> = arg("--dists", "room,caustic,uniform")
        .split(',')
        .map(String::from)
        .collect();
    let points: usize = arg("--points", "200000").parse().unwrap();
    let segments: usize = arg("--segments", "20000").parse().unwrap();
    let threads: usize = arg("--build-threads", "0").parse().unwrap();
    let kinds: Vec<StoreKind> = arg("--kinds", "hash-tree,kd-tree,hashed-grid,brute-force")
        .split(',')
        .map(|k| StoreKind::from_name(k).expect("kind"))
        .collect();
    let mut base = StoreParams::default();
    base.leaf_size = arg("--leaf-size", &base.leaf_size.to_string())
        .parse()
        .unwrap();
    base.max_table_depth = arg("--table-depth", &base.max_table_depth.to_string())
        .parse()
        .unwrap();
    base.max_table_levels = arg("--table-levels", &base.max_table_levels.to_string())
        .parse()
        .unwrap();
    base.table_entry_budget = arg("--entry-budget", "4").parse().unwrap();
    base.level_rule = LevelRule::from_name(&arg("--level-rule", "cost-model")).expect("level rule");
    // Moves every set by this many times its extent (along (1, -0.3, 0.7)), and scales radii.
    let shift_extents: f32 = arg("--shift-extents", "0").parse().unwrap();
    let radius_scale: f32 = arg("--radius-scale", "1").parse().unwrap();
    base.threads = threads as u32;
    let peer = !args.iter().any(|a| a == "--no-peer");
    let seg_kind = arg("--segment-kind", "volume");
    println!("{}", points_line());
    print_warm_line();
    println!("segments: {seg_kind} (volume: random origin and direction in the photons' box, as light paths in a medium; chord: between two photons, often along a wall; short: from a photon, up to 4 mean radii long)");
    println!();

    let mut levels: Vec<String> = Vec::new();
    let captures = arg("--captures", "");
    if !captures.is_empty() {
        return bench_captures(&captures, base, &kinds);
    }
    println!("| dist | photons | store | build ms | B/photon | point q/s | segment q/s | hits/pt | hits/seg | build/kd | bytes/kd | point/kd | seg/kd | seg/kd8 |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for d in &dists {
        for &n in &sizes {
            let ph = datasets::moved(make(d, n, 1), shift_extents, radius_scale);
            let probe = datasets::moved(
                make(d, points.max(segments), 2),
                shift_extents,
                radius_scale,
            );
            let mut rng = Rng(3);
            let pts: Vec<Vec3> = (0..points)
                .map(|i| Vec3::from(probe.centers[i % probe.centers.len()]))
                .collect();
            let segs = make_segments(&seg_kind, &probe, segments, &mut rng);
            let configs = configs_for(&kinds, base);
            for (label, p) in &configs {
                if p.kind == StoreKind::HashTree {
                    let t = HashTree::new(&ph.centers, &ph.radii, p).expect("build");
                    levels.push(format!(
                        "{d} {n}: {label}: {} rule, tables at {}",
                        p.level_rule.name(),
                        t.level_summary()
                    ));
                }
            }
            let (mut rows, timed) = measure_all(&ph, &configs, &pts, &segs);
            if peer {
                rows.push(measure_kiddo(&ph, &pts));
            }
            print_rows(d, n, &rows);
            // The answers must agree: same number of hits over the same queries.
            let reference = rows
                .iter()
                .find(|r| r.kind == "kd-tree")
                .map(|r| r.check)
                .unwrap_or(rows[0].check);
            if timed.points != usize::MAX || timed.segments != usize::MAX {
                let part = |limit: usize, all: usize| {
                    if limit == usize::MAX {
                        format!("all {all}")
                    } else {
                        format!("the first {limit} of {all}")
                    }
                };
                println!(
                    "(timed on {} points and {} segments, as many as the slowest store answers in --query-seconds)",
                    part(timed.points, pts.len()),
                    part(timed.segments, segs.len())
                );
            }
            for r in &rows {
                if r.check != reference && r.kind != "kiddo (peer)" && r.kind != "brute-force" {
                    println!(
                        "MISMATCH: {} checksum {} != kd-tree {}",
                        r.kind, r.check, reference
                    );
                }
            }
        }
    }
    println!();
    println!("Table depths chosen by each level rule (the query rates are the rows above):");
    for l in &levels {
        println!("- {l}");
    }
}

/// The hash tree once per level rule (the default rule's row is named plainly), the kd-tree at
/// leaf size 8 besides the default, then the other kinds.
fn configs_for(kinds: &[StoreKind], base: StoreParams) -> Vec<(String, StoreParams)> {
    let mut configs = Vec::new();
    for &kind in kinds {
        let p = StoreParams { kind, ..base };
        match kind {
            StoreKind::HashTree => {
                for rule in [LevelRule::CostModel, LevelRule::Paper] {
                    let label = if rule == base.level_rule {
                        kind.name().to_string()
                    } else {
                        format!("hash-tree ({})", rule.name())
                    };
                    configs.push((
                        label,
                        StoreParams {
                            level_rule: rule,
                            ..p
                        },
                    ));
                }
            }
            StoreKind::KdTree => {
                configs.push((kind.name().to_string(), p));
                if p.leaf_size != 8 {
                    configs.push(("kd-tree (leaf 8)".into(), StoreParams { leaf_size: 8, ..p }));
                }
            }
            _ => configs.push((kind.name().to_string(), p)),
        }
    }
    configs
}

/// The table depths each hash-tree configuration chooses on `ph`.
fn level_lines(what: &str, ph: &Photons, configs: &[(String, StoreParams)]) -> Vec<String> {
    configs
        .iter()
        .filter(|(_, p)| p.kind == StoreKind::HashTree)
        .map(|(label, p)| {
            let t = HashTree::new(&ph.centers, &ph.radii, p).expect("build");
            format!(
                "{what}: {label}: {} rule, tables at {}",
                p.level_rule.name(),
                t.level_summary()
            )
        })
        .collect()
}

/// The same table for captured phases (`bpm-bench` writes them): their photons, light hits and
/// light path segments.
fn bench_captures(list: &str, base: StoreParams, kinds: &[StoreKind]) {
    use bpm::render::capture::PhaseCapture;
    println!("{}", points_line());
    print_warm_line();
    println!();
    println!("| capture | photons | store | build ms | B/photon | point q/s | segment q/s | hits/pt | hits/seg | build/kd | bytes/kd | point/kd | seg/kd | seg/kd8 |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut levels = Vec::new();
    for path in list.split(',') {
        let file = std::fs::File::open(path).expect("capture file");
        let cap = PhaseCapture::read_from(&mut std::io::BufReader::new(file)).expect("capture");
        let name = std::path::Path::new(path)
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        let ph = Photons {
            name: "capture",
            centers: cap.centers,
            radii: cap.radii,
        };
        let pts: Vec<Vec3> = cap.points.iter().map(|p| Vec3::from(*p)).collect();
        let configs = configs_for(
            &kinds
                .iter()
                .copied()
                .filter(|k| *k != StoreKind::BruteForce)
                .collect::<Vec<_>>(),
            base,
        );
        levels.extend(level_lines(&name, &ph, &configs));
        let (rows, _) = measure_all(&ph, &configs, &pts, &cap.segments);
        print_rows(&name, ph.centers.len(), &rows);
    }
    println!();
    println!("Table depths chosen by each level rule (the query rates are the rows above):");
    for l in &levels {
        println!("- {l}");
    }
}

/// One table row per store, with its ratios to the kd-tree rows of the same set.
fn print_rows(d: &str, n: usize, rows: &[Row]) {
    let kd = rows
        .iter()
        .find(|r| r.kind == "kd-tree")
        .map(|r| (r.build_ms, r.bytes_per_photon, r.point_qps, r.seg_qps))
        .unwrap_or((1.0, 1.0, 1.0, 1.0));
    let kd8 = rows
        .iter()
        .find(|r| r.kind == "kd-tree (leaf 8)")
        .map(|r| r.seg_qps)
        .unwrap_or(f64::NAN);
    for r in rows {
        let ratio = |a: f64, b: f64| {
            if a.is_finite() && b > 0.0 && a > 0.0 {
                format!("{:.2}", a / b)
            } else {
                "-".into()
            }
        };
        println!(
            "| {d} | {n} | {} | {:.1} | {:.1} | {} | {} | {:.1} | {:.1} | {} | {} | {} | {} | {} |",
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
            ratio(r.seg_qps, kd8),
        );
    }
}

fn make_segments(kind: &str, probe: &Photons, count: usize, rng: &mut Rng) -> Vec<Segment> {
    let volume = VolumeBox::of(&probe.centers);
    let mean_r = probe.radii.iter().sum::<f32>() / probe.radii.len().max(1) as f32;
    (0..count)
        .map(|_| match kind {
            "short" => {
                let a = Vec3::from(probe.centers[rng.below(probe.centers.len())]);
                Segment::new(a, Vec3::from(rng.unit_vec()), 0.0, rng.f32() * 4.0 * mean_r)
            }
            "chord" => datasets::chord(&probe.centers, rng),
            _ => volume.segment(rng),
        })
        .collect()
}

/// A distribution by name (`datasets::by_name`: `NAME@F` moved, `NAME~S` radii scaled).
fn make(d: &str, n: usize, seed: u64) -> Photons {
    datasets::by_name(d, n, seed).unwrap_or_else(|| panic!("unknown distribution {d}"))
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

/// The value after `name` on the command line, or `default`.
fn arg(name: &str, default: &str) -> String {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .cloned()
        .unwrap_or_else(|| default.to_string())
}

/// Best of `--rounds` runs (default 5) over the same queries; the rounds of all kinds are
/// interleaved so that load from elsewhere on this shared machine hits every kind alike.
fn rounds() -> usize {
    arg("--rounds", "5").parse().unwrap_or(5)
}

/// `--point-batch N`: point queries go to `query_points` N at a time (default 256), as the
/// renderer's light pass and the C ABI's batch call ask them (a store may overlap their
/// memory accesses: the hash tree and the hashed grid do; the kd kinds and brute force answer
/// them one by one); 0 asks `query_point` once per point.
fn point_batch() -> usize {
    arg("--point-batch", "256").parse().unwrap_or(256)
}

/// `--segment-batch N`: segment queries go to `query_segments` N at a time, as the C ABI's
/// batch call asks them (the hash tree walks a batch with one walk's arrays); 0 (the default)
/// asks `query_segment` once per segment.
fn segment_batch() -> usize {
    arg("--segment-batch", "0").parse().unwrap_or(0)
}

/// `--query-seconds S` (default 10): where a store would take longer than about S seconds a
/// round for all of a kind of query (judged from its first queries), every store is timed on
/// the first ones, as many as the slowest answers in S seconds.
fn query_seconds() -> f64 {
    arg("--query-seconds", "10").parse().unwrap_or(10.0)
}

/// How many of `n` queries fit in `--query-seconds`, from the time of the first ones
/// (`ask(k)` asks query `k`); `usize::MAX` when all do.
fn query_limit(n: usize, mut ask: impl FnMut(usize)) -> usize {
    let budget = query_seconds();
    let probe = n.min(64);
    let t = Instant::now();
    for k in 0..probe {
        ask(k);
        if t.elapsed().as_secs_f64() > budget {
            return (k + 1).max(1);
        }
    }
    let per_query = t.elapsed().as_secs_f64() / probe.max(1) as f64;
    if per_query * n as f64 <= budget {
        usize::MAX
    } else {
        ((budget / per_query) as usize).clamp(probe.max(1), n)
    }
}

/// `--warm-segments N`: each round runs the first N segments untimed before timing them all
/// (default 0).
fn warm_segments() -> usize {
    arg("--warm-segments", "0").parse().unwrap_or(0)
}

/// The warm-up, for the tables' preamble, if there is one.
fn print_warm_line() {
    if warm_segments() > 0 {
        println!(
            "segments timed after {} untimed ones per round (--warm-segments)",
            warm_segments()
        );
    }
}

/// How the point and segment queries are asked, for the tables' preamble.
fn points_line() -> String {
    let points = match point_batch() {
        0 => "points: query_point, one at a time (--point-batch 0)".to_string(),
        n => format!(
            "points: query_points, {n} at a time (--point-batch N; 0: one query_point each)"
        ),
    };
    let segments = match segment_batch() {
        0 => "segments: query_segment, one at a time (--segment-batch N: query_segments, N at a time)".to_string(),
        n => format!("segments: query_segments, {n} at a time (--segment-batch N; 0: one query_segment each)"),
    };
    format!("{points}\n{segments}")
}

fn measure_all(
    ph: &Photons,
    configs: &[(String, StoreParams)],
    pts: &[Vec3],
    segs: &[Segment],
) -> (Vec<Row>, Timed) {
    let mut stores = Vec::new();
    let mut rows = Vec::new();
    for (label, params) in configs {
        let params = *params;
        let mut build_ms = f64::INFINITY;
        let mut store: Option<Box<dyn PhotonStore>> = None;
        for _ in 0..rounds().min(5) {
            let t = Instant::now();
            let s = build_store(&ph.centers, &ph.radii, &params).expect("build");
            build_ms = build_ms.min(t.elapsed().as_secs_f64() * 1e3);
            store = Some(s);
        }
        let store = store.unwrap();
        rows.push(Row {
            kind: label.clone(),
            build_ms,
            bytes_per_photon: store.stats().bytes as f64 / ph.centers.len() as f64,
            point_qps: 0.0,
            seg_qps: 0.0,
            hits_point: 0.0,
            hits_seg: 0.0,
            check: 0,
        });
        stores.push(store);
    }
    let mut out: Vec<u32> = Vec::with_capacity(4096);
    let mut sout: Vec<SegmentHit> = Vec::with_capacity(4096);
    let point_batch = point_batch();
    let segment_batch = segment_batch();
    // Where a store would take longer than `--query-seconds` for all of a kind of query (the
    // kd-tree on spheres of very mixed radii, whose node bounds hold most points), every store
    // is timed on the first queries only, as many as the slowest answers in that time.
    let mut timed = Timed {
        points: usize::MAX,
        segments: usize::MAX,
    };
    for store in stores.iter().filter(|s| s.kind() != StoreKind::BruteForce) {
        timed.points = timed.points.min(query_limit(pts.len(), |k| {
            out.clear();
            store.query_point(pts[k], &mut out);
        }));
        timed.segments = timed.segments.min(query_limit(segs.len(), |k| {
            sout.clear();
            store.query_segment(&segs[k], &mut sout);
        }));
    }
    for _ in 0..rounds() {
        for (store, row) in stores.iter().zip(rows.iter_mut()) {
            // The oracle is O(n) per query: give it a slice of the queries.
            let brute = store.kind() == StoreKind::BruteForce;
            let pts = if brute {
                &pts[..(pts.len() / 200).max(50)]
            } else {
                pts
            };
            let segs = if brute {
                &segs[..(segs.len() / 50).max(20)]
            } else {
                segs
            };
            let (pts, segs) = if brute {
                (pts, segs)
            } else {
                (
                    &pts[..pts.len().min(timed.points)],
                    &segs[..segs.len().min(timed.segments)],
                )
            };
            let t = Instant::now();
            let mut hits = 0usize;
            if point_batch > 0 {
                let mut ends = Vec::new();
                for batch in pts.chunks(point_batch) {
                    out.clear();
                    ends.clear();
                    store.query_points(batch, &mut out, &mut ends);
                    hits += out.len();
                }
            } else {
                for p in pts {
                    out.clear();
                    store.query_point(*p, &mut out);
                    hits += out.len();
                }
            }
            row.point_qps = row
                .point_qps
                .max(pts.len() as f64 / t.elapsed().as_secs_f64());
            row.hits_point = hits as f64 / pts.len() as f64;
            // Untimed segments first, if asked: every round's point queries run before its
            // segments, and a store whose segments walk a structure of their own finds it
            // cold; this tells that start apart from the steady rate.
            for s in segs.iter().take(warm_segments()) {
                sout.clear();
                store.query_segment(s, &mut sout);
            }
            let t = Instant::now();
            let mut shits = 0usize;
            if segment_batch > 0 {
                let mut ends = Vec::new();
                for batch in segs.chunks(segment_batch) {
                    sout.clear();
                    ends.clear();
                    store.query_segments(batch, &mut sout, &mut ends);
                    shits += sout.len();
                }
            } else {
                for s in segs {
                    sout.clear();
                    store.query_segment(s, &mut sout);
                    shits += sout.len();
                }
            }
            row.seg_qps = row
                .seg_qps
                .max(segs.len() as f64 / t.elapsed().as_secs_f64());
            row.hits_seg = shits as f64 / segs.len() as f64;
            row.check = (hits as u64)
                .wrapping_mul(1_000_003)
                .wrapping_add(shits as u64);
        }
    }
    (rows, timed)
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
    // Its radius query returns every centre within the largest radius, which is slow where radii
    // vary widely: a slice of the queries is enough for a rate, and no more than it answers in
    // `--query-seconds`.
    let pts = &pts[..(pts.len() / 10).max(pts.len().min(1000))];
    let limit = query_limit(pts.len(), |k| {
        tree.within_unsorted::<SquaredEuclidean>(&pts[k].to_array(), max_r2);
    });
    let pts = &pts[..pts.len().min(limit)];
    let mut hits = 0usize;
    let mut point_qps = 0.0f64;
    for _ in 0..rounds() {
        hits = 0;
        let t = Instant::now();
        for p in pts {
            let found = tree.within_unsorted::<SquaredEuclidean>(&p.to_array(), max_r2);
            hits += found
                .iter()
                .filter(|nb| {
                    bpm::geom::point_in_ball(
                        *p,
                        Vec3::from(ph.centers[nb.item as usize]),
                        r2[nb.item as usize],
                    )
                })
                .count();
        }
        point_qps = point_qps.max(pts.len() as f64 / t.elapsed().as_secs_f64());
    }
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
