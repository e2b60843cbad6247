//! Builds store kinds many times over a captured phase's photons or a benchmark set, for
//! profilers and for build-time ratios, with the thread counts interleaved round by round:
//! `cargo run --release --example build_prof -- CAPTURE|room:1000000 [KINDS] [REPS] [THREADS]`
//! (KINDS and THREADS are comma-separated lists, e.g. `hash-tree,kd-tree` and `1,2`; a kind
//! may name the queries its store is built for, `hash-tree/points` or `hash-tree/segments`).
//!
//! With more than one thread count, each round also times two jobs with no serial part on the
//! same thread counts, a compute loop and a pass over 64 MB of memory, and prints their
//! speed-ups beside the builds': on a shared machine the second core is not always there,
//! and those say how much of it was.
#[path = "../tests/common/datasets.rs"]
mod datasets;
use bpm::render::capture::PhaseCapture;
use bpm::store::hash_tree::HashTree;
use bpm::*;
use std::time::Instant;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let usage = "usage: build_prof CAPTURE|SET:N [KINDS] [REPS] [THREADS]";
    let src = a.get(1).expect(usage);
    let (centers, radii) = match src.split_once(':') {
        Some((set, n)) => {
            let n: usize = n.parse().expect(usage);
            let ph = datasets::by_name(set, n, 1).expect(usage);
            (ph.centers, ph.radii)
        }
        None => {
            let cap = PhaseCapture::read_from(&mut std::io::BufReader::new(
                std::fs::File::open(src).unwrap(),
            ))
            .unwrap();
            (cap.centers, cap.radii)
        }
    };
    // A kind may name the queries its store is built for: `hash-tree/points`.
    let kinds: Vec<(StoreKind, Queries)> = a
        .get(2)
        .map(|s| s.as_str())
        .unwrap_or("hash-tree,kd-tree,hashed-grid")
        .split(',')
        .map(|k| {
            let (kind, queries) = k.split_once('/').unwrap_or((k, "points-and-segments"));
            (
                StoreKind::from_name(kind).expect("a store kind"),
                Queries::from_name(queries).expect("points, segments or points-and-segments"),
            )
        })
        .collect();
    let reps: usize = a.get(3).map(|s| s.parse().unwrap()).unwrap_or(20);
    let threads: Vec<u32> = a
        .get(4)
        .map(|s| s.as_str())
        .unwrap_or("1")
        .split(',')
        .map(|t| t.parse().unwrap())
        .collect();
    println!("{src}: {} photons, best of {reps}", centers.len());
    let mut best = vec![f64::INFINITY; kinds.len() * threads.len()];
    // CPU seconds (user + sys) of the process: on a shared machine they count the work, not
    // the time other tenants took.
    let mut best_cpu = vec![f64::INFINITY; kinds.len() * threads.len()];
    // The structure's fingerprint, to check that a faster build builds the same store.
    let mut digest = vec![0u64; kinds.len()];
    let mut bytes = vec![0.0f64; kinds.len()];
    // How the hash tree's tables came about: tables past the memory cap are planned again and
    // may be filled twice.
    let mut planning = None;
    let calibrate = threads.len() > 1;
    let pools: Vec<rayon::ThreadPool> = threads
        .iter()
        .filter(|_| calibrate)
        .map(|&t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t.max(1) as usize)
                .build()
                .unwrap()
        })
        .collect();
    let mut memory = if calibrate {
        vec![1u64; 8 << 20]
    } else {
        Vec::new()
    };
    let mut best_job = [
        vec![f64::INFINITY; threads.len()],
        vec![f64::INFINITY; threads.len()],
    ];
    for _ in 0..reps {
        if calibrate {
            for (j, pool) in pools.iter().enumerate() {
                let t = Instant::now();
                std::hint::black_box(pool.install(compute_job));
                best_job[0][j] = best_job[0][j].min(t.elapsed().as_secs_f64());
                let t = Instant::now();
                std::hint::black_box(pool.install(|| memory_job(&mut memory)));
                best_job[1][j] = best_job[1][j].min(t.elapsed().as_secs_f64());
            }
        }
        for (k, &(kind, queries)) in kinds.iter().enumerate() {
            for (j, &t) in threads.iter().enumerate() {
                let params = StoreParams {
                    threads: t,
                    queries,
                    ..StoreParams::new(kind)
                };
                let (start, cpu0) = (Instant::now(), cpu_seconds());
                // The hash tree built as such (the same build as `build_store`'s), for its
                // planning record.
                let s: Box<dyn PhotonStore> = if kind == StoreKind::HashTree {
                    let tree = HashTree::new(&centers, &radii, &params).unwrap();
                    planning = Some(tree.planning());
                    Box::new(tree)
                } else {
                    build_store(&centers, &radii, &params).unwrap()
                };
                let (e, c) = (start.elapsed().as_secs_f64(), cpu_seconds() - cpu0);
                let st = s.stats();
                digest[k] = st.digest;
                bytes[k] = st.bytes as f64 / centers.len().max(1) as f64;
                let b = &mut best[k * threads.len() + j];
                *b = b.min(e);
                let b = &mut best_cpu[k * threads.len() + j];
                *b = b.min(c);
            }
        }
    }
    if calibrate {
        for (j, &t) in threads.iter().enumerate().skip(1) {
            println!(
                "{:<12} {t} threads: compute loop {:.2}x, memory pass {:.2}x the first thread count (jobs with no serial part, timed in the same rounds)",
                "machine",
                best_job[0][0] / best_job[0][j],
                best_job[1][0] / best_job[1][j]
            );
        }
    }
    for (k, &(kind, queries)) in kinds.iter().enumerate() {
        let name = match queries {
            Queries::PointsAndSegments => kind.name().to_string(),
            q => format!("{}/{}", kind.name(), q.name()),
        };
        let one = best[k * threads.len()];
        for (j, &t) in threads.iter().enumerate() {
            let b = best[k * threads.len() + j];
            println!(
                "{:<12} {t} threads: best build {:8.2} ms ({:.2}x the first thread count), CPU {:8.2} ms, {:.1} bytes a photon, digest {:016x}",
                name,
                b * 1e3,
                one / b,
                best_cpu[k * threads.len() + j] * 1e3,
                bytes[k],
                digest[k]
            );
        }
        if let Some(p) = planning.filter(|_| kind == StoreKind::HashTree && queries.points()) {
            let per = |b: usize| b as f64 / centers.len().max(1) as f64;
            println!(
                "{:<12} tables filled {}x: {:.1} bytes a photon as first filled, {:.1} kept",
                name,
                p.fills,
                per(p.first_fill_bytes),
                per(p.bytes)
            );
        }
    }
}

/// 64 independent tasks of a dependent integer chain: no memory, no serial part.
fn compute_job() -> u64 {
    use rayon::prelude::*;
    (0..64u64)
        .into_par_iter()
        .map(|i| {
            let mut x = i | 1;
            for _ in 0..200_000 {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
            }
            x
        })
        .sum()
}

/// One read and write of every word of `memory` (64 MB, beyond the caches), in parallel
/// chunks: what a build's passes over its photons ask of memory.
fn memory_job(memory: &mut [u64]) -> u64 {
    use rayon::prelude::*;
    memory
        .par_chunks_mut(1 << 16)
        .map(|c| {
            let mut s = 0u64;
            for w in c.iter_mut() {
                *w = w.wrapping_mul(3).wrapping_add(1);
                s = s.wrapping_add(*w);
            }
            s
        })
        .sum()
}

fn cpu_seconds() -> f64 {
    // SAFETY: getrusage writes the struct it is given; RUSAGE_SELF is valid.
    let u = unsafe {
        let mut u: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_SELF, &mut u);
        u
    };
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}
