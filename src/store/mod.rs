//! Photon stores: one trait, four kinds.
//!
//! A store holds `n` camera photons, each a centre and an integration radius; a photon's id is its
//! index in the input. It answers two queries exactly (the same set as [`brute::BruteForce`]):
//! every ball that contains a point, and every ball that a segment meets, with the entry
//! parameter. Stores are immutable after build, `Send + Sync`, and allocate nothing per query
//! once the caller's output vectors and the thread's scratch have grown to size.

pub mod brute;
mod dda;
mod guard;
pub mod hash_tree;
pub mod hashed_grid;
pub mod kd_tree;
mod params;
pub(crate) mod photons;
mod scratch;

use crate::geom::{Aabb, Segment, SegmentHit, PRUNE_MARGIN_REL};
use glam::Vec3;
pub(crate) use guard::SegmentGuard;
pub use params::{LevelRule, Queries, StoreKind, StoreParams};
pub use photons::{PhotonBlocks, PhotonSoa};

/// What a store reports about itself.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StoreStats {
    /// Heap bytes held by the store.
    pub bytes: usize,
    pub photons: usize,
    /// Leaves (kd kinds), non-empty cells (grid), 1 (brute force).
    pub leaves: usize,
    pub max_depth: u32,
    /// Hash tree: tables per level (index 0 = the root table). Grid: 1 table at level 0.
    pub tables_per_level: [u32; 4],
    /// Mean and longest probe, in buckets, over the stored keys of the hash tables.
    pub mean_probe: f32,
    pub max_probe: u32,
    /// Cell-to-photon references per photon (a photon counted once per cell list it is on,
    /// through its chunk for the hash tree).
    pub refs_per_photon: f32,
    /// Fingerprint of the built structure: equal for equal input, whatever the thread count.
    pub digest: u64,
}

/// A photon store. Output vectors are appended to, never cleared, so one vector can collect
/// several queries; results come in no particular order.
pub trait PhotonStore: Send + Sync {
    fn kind(&self) -> StoreKind;
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Appends every id with `|p - c_i|^2 <= r_i^2`.
    fn query_point(&self, p: Vec3, out: &mut Vec<u32>);
    /// Appends every id whose ball the segment meets, with the entry parameter.
    /// The segment must satisfy [`Segment::is_valid`]; otherwise nothing is appended.
    fn query_segment(&self, seg: &Segment, out: &mut Vec<SegmentHit>);
    /// [`PhotonStore::query_point`] for every point in turn: appends the hits of point `k`
    /// and then pushes `out.len()` onto `ends`. A store may overlap the memory accesses of
    /// several queries; the sets are those of single queries.
    fn query_points(&self, points: &[Vec3], out: &mut Vec<u32>, ends: &mut Vec<usize>) {
        for &p in points {
            self.query_point(p, out);
            ends.push(out.len());
        }
    }
    /// [`PhotonStore::query_segment`] for every segment in turn: appends the hits of segment
    /// `k` and then pushes `out.len()` onto `ends`.
    fn query_segments(
        &self,
        segments: &[Segment],
        out: &mut Vec<SegmentHit>,
        ends: &mut Vec<usize>,
    ) {
        for s in segments {
            self.query_segment(s, out);
            ends.push(out.len());
        }
    }
    fn stats(&self) -> StoreStats;
}

/// Hints the cache to fetch the line that holds the start of `r`.
#[inline(always)]
pub(crate) fn prefetch_line<T>(r: &T) {
    prefetch_bytes(r, 1);
}

/// Hints the cache to fetch every 64-byte line of `r` (for a line-aligned `T`).
#[inline(always)]
pub(crate) fn prefetch_all<T>(r: &T) {
    prefetch_bytes(r, std::mem::size_of::<T>());
}

/// Prefetches the lines at `r`, `r + 64`, ... below `r + bytes`.
#[inline(always)]
fn prefetch_bytes<T>(r: &T, bytes: usize) {
    let at = r as *const T as usize;
    for offset in (0..bytes.max(1)).step_by(64) {
        prefetch_address(at + offset);
    }
}

/// Hints the cache to fetch the line holding byte address `at`, which need not lie in any
/// allocation (callers skip the bounds checks this way).
#[inline(always)]
pub(crate) fn prefetch_address(at: usize) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch has no architectural effect and never faults, whatever the address.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(at as *const i8);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = at;
}

/// Why a build was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum BuildError {
    LengthMismatch { centers: usize, radii: usize },
    TooManyPhotons { count: usize, limit: usize },
    NonFiniteCenter(usize),
    InvalidRadius(usize),
    InvalidParams(&'static str),
}

impl std::fmt::Display for BuildError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BuildError::LengthMismatch { centers, radii } => write!(f, "{centers} centres but {radii} radii"),
            BuildError::TooManyPhotons { count, limit } => write!(f, "{count} photons exceed this store's limit of {limit}"),
            BuildError::NonFiniteCenter(i) => write!(f, "photon {i} has a centre coordinate that is NaN, infinite or beyond +-{MAX_COORD:e}"),
            BuildError::InvalidRadius(i) => write!(f, "photon {i} has a radius that is NaN, <= 0 or above {MAX_COORD:e}"),
            BuildError::InvalidParams(why) => write!(f, "invalid store parameters: {why}"),
        }
    }
}

impl std::error::Error for BuildError {}

/// Largest accepted |coordinate| and radius: squared distances of accepted photons stay finite
/// in f32, so the predicates agree with the geometry that stores prune by.
pub const MAX_COORD: f32 = 1e18;

/// Most levels of tables a hash tree may have (`StoreParams::max_table_levels`).
pub const MAX_TABLE_LEVELS: u32 = 4;

/// Ids are u32 and one id value is kept free.
pub const MAX_PHOTONS: usize = u32::MAX as usize - 1;

/// Validated photons, shared by every builder.
pub(crate) struct Input<'a> {
    pub centers: &'a [[f32; 3]],
    pub radii: &'a [f32],
    /// Union of the inflated sphere bounds; `EMPTY` for no photons.
    pub bounds: Aabb,
    /// The pruning margin in absolute units (see [`PRUNE_MARGIN_REL`]).
    pub margin: f32,
    /// The union of the spheres' bounds without margin.
    raw: Aabb,
    /// The box of the centres alone, exact.
    pub centers_box: Aabb,
}

impl<'a> Input<'a> {
    /// The same photons with a margin of `rel` times their bounds' extent, and the bounds
    /// grown by two of it.
    pub fn with_margin_rel(&self, rel: f32) -> Input<'a> {
        let raw = self.raw;
        if raw.is_empty() {
            return Input {
                margin: 0.0,
                bounds: raw,
                ..*self
            };
        }
        let margin = (raw.extent().max_element() * rel).max(f32::MIN_POSITIVE);
        Input {
            margin,
            bounds: Aabb {
                min: raw.min - Vec3::splat(margin * 2.0),
                max: raw.max + Vec3::splat(margin * 2.0),
            },
            ..*self
        }
    }

    pub fn center(&self, i: usize) -> Vec3 {
        Vec3::from_array(self.centers[i])
    }

    pub fn sphere_bounds(&self, i: usize) -> Aabb {
        Aabb::inflated_sphere_bounds(self.center(i), self.radii[i], self.margin)
    }
}

/// The checks of a build's counts and parameters: cheap, so they run before the build takes
/// up its threads (a refused call starts no pool).
fn check_params(
    centers: &[[f32; 3]],
    radii: &[f32],
    params: &StoreParams,
) -> Result<(), BuildError> {
    if centers.len() != radii.len() {
        return Err(BuildError::LengthMismatch {
            centers: centers.len(),
            radii: radii.len(),
        });
    }
    let limit = if params.kind == StoreKind::HashTree {
        hash_tree::MAX_PHOTONS
    } else {
        MAX_PHOTONS
    };
    if centers.len() > limit {
        return Err(BuildError::TooManyPhotons {
            count: centers.len(),
            limit,
        });
    }
    if params.leaf_size == 0 || params.leaf_size > 65_536 {
        return Err(BuildError::InvalidParams("leaf_size must be in 1..=65536"));
    }
    if params.max_table_levels == 0 || params.max_table_levels > MAX_TABLE_LEVELS {
        return Err(BuildError::InvalidParams(
            "max_table_levels must be in 1..=4",
        ));
    }
    if params.max_table_depth == 0 || params.max_table_depth > 30 {
        return Err(BuildError::InvalidParams(
            "max_table_depth must be in 1..=30",
        ));
    }
    if !(params.table_entry_budget.is_finite() && params.table_entry_budget >= 1.0) {
        return Err(BuildError::InvalidParams(
            "table_entry_budget must be finite and >= 1",
        ));
    }
    if params.overflow_cells == 0 {
        return Err(BuildError::InvalidParams("overflow_cells must be >= 1"));
    }
    if !(params.grid_cell_scale.is_finite() && params.grid_cell_scale > 0.0) {
        return Err(BuildError::InvalidParams(
            "grid_cell_scale must be finite and > 0",
        ));
    }
    Ok(())
}

/// The per-photon pass of the input check (after [`check_params`]), on the build's threads:
/// every centre and radius valid, and the bounds.
fn validate<'a>(centers: &'a [[f32; 3]], radii: &'a [f32]) -> Result<Input<'a>, BuildError> {
    use rayon::prelude::*;
    // One pass, in parallel chunks: validity without a branch per photon, and the bounds
    // without margin (the margin is relative to their extent). Only an invalid input looks
    // again, for the first photon at fault.
    const CHUNK: usize = 4096;
    // `<=` is false for NaN and for infinities beyond the limit; `&` rather than `&&`, so that
    // the pass has no branch per photon.
    let center_ok = |c: &[f32; 3]| {
        (c[0].abs() <= MAX_COORD) & (c[1].abs() <= MAX_COORD) & (c[2].abs() <= MAX_COORD)
    };
    let radius_ok = |r: &f32| (*r > 0.0) & (*r <= MAX_COORD);
    let (valid, raw, centers_box) = centers
        .par_chunks(CHUNK)
        .zip(radii.par_chunks(CHUNK))
        .map(|(c, r)| {
            let valid = c
                .iter()
                .zip(r)
                .fold(true, |ok, (c, r)| ok & center_ok(c) & radius_ok(r));
            let balls = c.iter().zip(r).map(|(&c, &r)| (Vec3::from_array(c), r));
            (
                valid,
                Aabb::inflated_sphere_bounds_union(balls, 0.0),
                // Exact: the hash tree's split reads a plane's extent of 0 across it.
                Aabb::of_points(c.iter().map(|&c| Vec3::from_array(c))),
            )
        })
        .reduce(
            || (true, Aabb::EMPTY, Aabb::EMPTY),
            |a, b| (a.0 & b.0, a.1.union(&b.1), a.2.union(&b.2)),
        );
    if !valid {
        if let Some(i) = first_failing(centers, |c| !center_ok(c)) {
            return Err(BuildError::NonFiniteCenter(i));
        }
        if let Some(i) = first_failing(radii, |r| !radius_ok(r)) {
            return Err(BuildError::InvalidRadius(i));
        }
    }
    let unset = Input {
        centers,
        radii,
        bounds: raw,
        margin: 0.0,
        raw,
        centers_box,
    };
    Ok(unset.with_margin_rel(PRUNE_MARGIN_REL))
}

/// The first index where `bad` holds, checked in parallel chunks. Rayon's `position_first`
/// synchronises per item, which cost the builds a sixth of their time at phase sizes; a valid
/// input (the usual case) is read once either way.
fn first_failing<T: Sync>(v: &[T], bad: impl Fn(&T) -> bool + Sync) -> Option<usize> {
    use rayon::prelude::*;
    const CHUNK: usize = 4096;
    v.par_chunks(CHUNK)
        .enumerate()
        .filter_map(|(k, c)| c.iter().position(&bad).map(|i| k * CHUNK + i))
        .min()
}

/// Pools kept per calling thread and thread count.
const KEPT_POOLS: usize = 2;

thread_local! {
    /// The pools of builds with a set thread count, per calling thread, so that its next build
    /// runs on the same threads: a new pool per build started threads every phase, and the
    /// new threads' allocations came from the kernel again, page by page (the kd-tree's 1M
    /// build took 10.5k page faults a build that way, 2.9k on a kept pool). Per calling
    /// thread, so that builds from several threads at once still run apart.
    static POOLS: std::cell::RefCell<Vec<(u32, std::sync::Arc<rayon::ThreadPool>)>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

/// Runs `f` on a pool of `threads` threads, or on the current pool for 0. A thread outside
/// any rayon pool keeps its pools for its later builds; a pool's worker (a renderer building
/// per-material stores in parallel) makes one per build, so that workers keep no idle threads.
pub(crate) fn with_threads<T: Send>(threads: u32, f: impl FnOnce() -> T + Send) -> T {
    if threads == 0 {
        return f();
    }
    let one_off = || {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads as usize)
            .build()
            .ok()
            .map(std::sync::Arc::new)
    };
    let pool = if rayon::current_thread_index().is_some() {
        one_off()
    } else {
        POOLS.with(|pools| {
            let mut pools = pools.borrow_mut();
            if let Some((_, pool)) = pools.iter().find(|p| p.0 == threads) {
                return Some(pool.clone());
            }
            let pool = one_off()?;
            if pools.len() == KEPT_POOLS {
                pools.remove(0);
            }
            pools.push((threads, pool.clone()));
            Some(pool)
        })
    };
    match pool {
        Some(pool) => pool.install(f),
        None => f(),
    }
}

/// Bytes of the scratch arrays that hash-tree builds keep for the next build: a renderer builds
/// a store every phase, and arrays that large would otherwise come back from the kernel a page
/// at a time (at most four arrays, about 16 bytes per photon each).
pub fn build_scratch_bytes() -> usize {
    hash_tree::kept::SCRATCH.bytes()
}

/// Frees the arrays counted by [`build_scratch_bytes`], and drops the build pools the calling
/// thread keeps (see [`StoreParams::threads`]); later builds allocate afresh.
pub fn release_build_scratch() {
    hash_tree::kept::SCRATCH.release();
    POOLS.with(|pools| pools.borrow_mut().clear());
}

/// Builds a store of `params.kind` over the photons (centres, radii; id = index).
pub fn build_store(
    centers: &[[f32; 3]],
    radii: &[f32],
    params: &StoreParams,
) -> Result<Box<dyn PhotonStore>, BuildError> {
    let params = *params;
    checked_build(
        centers,
        radii,
        &params,
        move |input| -> Box<dyn PhotonStore> {
            match params.kind {
                StoreKind::HashTree => Box::new(hash_tree::HashTree::build(input, &params)),
                StoreKind::KdTree => Box::new(kd_tree::KdTree::build(input, &params)),
                StoreKind::HashedGrid => Box::new(hashed_grid::HashedGrid::build(input, &params)),
                StoreKind::BruteForce => Box::new(brute::BruteForce::build(input)),
            }
        },
    )
}

/// `build` of the checked input on `params.threads` threads. The counts and parameters are
/// checked first, so a refused call starts no pool; the per-photon check is part of the build
/// and runs on the build's threads (on the caller's pool, a one-thread build checked its input
/// on every thread there).
pub(crate) fn checked_build<T: Send>(
    centers: &[[f32; 3]],
    radii: &[f32],
    params: &StoreParams,
    build: impl FnOnce(&Input) -> T + Send,
) -> Result<T, BuildError> {
    check_params(centers, radii, params)?;
    with_threads(params.threads, move || {
        Ok(build(&validate(centers, radii)?))
    })
}

/// FNV-1a over a sequence of words, for structure digests.
pub(crate) fn digest_words(seed: u64, words: impl IntoIterator<Item = u64>) -> u64 {
    let mut h = seed ^ 0xcbf2_9ce4_8422_2325;
    for w in words {
        h ^= w;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

pub(crate) fn vec_bytes<T>(v: &Vec<T>) -> usize {
    v.capacity() * std::mem::size_of::<T>()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The centres' box is exact: centres on one plane far from the origin keep no extent
    /// across it (the hash tree's split reads it), while the sphere bounds are rounded out.
    #[test]
    fn the_centres_box_of_a_plane_has_no_height() {
        let centers: Vec<[f32; 3]> = (0..1000)
            .map(|i| [i as f32 * 0.37 - 100.0, 4e6, (i % 17) as f32 * 1.3])
            .collect();
        let radii = vec![0.5f32; 1000];
        let input = validate(&centers, &radii).unwrap();
        assert_eq!(input.centers_box.min.y, 4e6);
        assert_eq!(input.centers_box.max.y, 4e6);
        assert_eq!(input.centers_box.min.x, -100.0);
        assert!(input.bounds.min.y < 4e6 - 0.5 && input.bounds.max.y > 4e6 + 0.5);
    }

    /// A build refused for its counts or parameters starts no pool of its thread count; one
    /// refused for a photon does, since that check runs on the build's threads.
    #[test]
    fn a_refused_build_starts_no_pool() {
        let kept = |threads: u32| POOLS.with(|p| p.borrow().iter().any(|(t, _)| *t == threads));
        let centers = [[0.0f32; 3]; 3];
        let radii = [1.0f32; 3];
        for kind in [StoreKind::HashTree, StoreKind::KdTree] {
            let params = StoreParams {
                threads: 7,
                leaf_size: 0,
                ..StoreParams::new(kind)
            };
            assert!(matches!(
                build_store(&centers, &radii, &params),
                Err(BuildError::InvalidParams(_))
            ));
            assert!(matches!(
                build_store(
                    &centers,
                    &radii[..2],
                    &StoreParams {
                        leaf_size: 8,
                        ..params
                    }
                ),
                Err(BuildError::LengthMismatch { .. })
            ));
            assert!(!kept(7), "{kind:?}");
        }
        if let Err(e) = hash_tree::HashTree::new(
            &centers,
            &radii,
            &StoreParams {
                threads: 7,
                leaf_size: 0,
                ..StoreParams::default()
            },
        ) {
            assert!(matches!(e, BuildError::InvalidParams(_)));
        } else {
            panic!("refused");
        }
        assert!(!kept(7));
        let bad = [1.0, f32::NAN, 1.0];
        let params = StoreParams {
            threads: 7,
            ..StoreParams::default()
        };
        assert!(matches!(
            build_store(&centers, &bad, &params),
            Err(BuildError::InvalidRadius(1))
        ));
        assert!(kept(7), "the per-photon check ran on the build's pool");
        release_build_scratch();
    }

    /// A build with a thread count runs on a pool of that many threads, the same threads for
    /// the calling thread's next build with that count, and its own for another calling
    /// thread; releasing the scratch drops the calling thread's pools.
    #[test]
    fn build_pools_are_kept_per_calling_thread() {
        let worker = |threads| with_threads(threads, || std::thread::current().id());
        assert_eq!(with_threads(3, rayon::current_num_threads), 3);
        let first = worker(1);
        assert_ne!(first, std::thread::current().id(), "on a pool thread");
        assert_eq!(worker(1), first, "the same pool again");
        assert_eq!(with_threads(2, rayon::current_num_threads), 2);
        // Two counts are kept: a third one drops the oldest (3), not 1 or 2.
        assert_eq!(worker(1), first);
        let elsewhere = std::thread::spawn(move || worker(1)).join().unwrap();
        assert_ne!(elsewhere, first, "another calling thread has its own pool");
        // A pool's worker makes a pool per build.
        let nested = with_threads(1, || (worker(1), worker(1)));
        assert_ne!(nested.0, nested.1);
        release_build_scratch();
        assert_ne!(worker(1), first, "a new pool after the release");
    }
}
