//! The plain data of the store's C ABI: build parameters, query segments and stats, the hit
//! callbacks' types, and their conversions to and from the Rust types (with the checks that
//! refuse bad values).

use super::error::{fail, FfiResult};
use super::status::BpmStatus;
use crate::geom::Segment;
use crate::store::{StoreKind, StoreParams, StoreStats};
use glam::Vec3;
use std::ffi::{c_int, c_void};

/// Build parameters of a store. Get the defaults for a kind from `bpm_store_params_default`,
/// then change what you need; each kind reads the fields that concern it.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BpmStoreParams {
    /// One of the `BPM_STORE_*` constants.
    pub kind: u32,
    /// Hash tree and kd-tree: a node with at most this many photons becomes a leaf (1..=65536).
    pub leaf_size: u32,
    /// Hash tree: how many levels of tables at most (1..=4; 1 = a single table).
    pub max_table_levels: u32,
    /// Hash tree: the deepest kd level, relative to its node, that a table may be laid on
    /// (1..=30).
    pub max_table_depth: u32,
    /// Hash tree: a table level is admissible while its estimated cell entries stay within this
    /// many per leaf of the subtree (1..=1024).
    pub table_entry_budget: f32,
    /// Hash tree: a leaf whose sphere bounds cover more cells of a table than this goes into
    /// the table's overflow list instead (1..=65536).
    pub overflow_cells: u32,
    /// Hashed grid: cell edge as a multiple of the largest radius (0.5..=1e6; pbrt uses 1).
    pub grid_cell_scale: f32,
    /// Build threads (0..=1024); 0 uses the global pool. Another count runs on a pool of that
    /// many threads that the calling thread keeps for its later builds with the same count (two
    /// counts at most; `bpm_store_release_build_scratch` drops the calling thread's). The built
    /// structure does not depend on it.
    pub threads: u32,
}

/// A query segment: the points `origin + t * dir` for `t` in `[tmin, tmax]`. `dir` need not be
/// normalised; the `t` reported for a hit is in the same parameter.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BpmSegment {
    /// Origin of the line.
    pub origin: [f32; 3],
    /// Direction of the line (any length, zero included).
    pub dir: [f32; 3],
    /// First parameter of the segment.
    pub tmin: f32,
    /// Last parameter of the segment (`tmin <= tmax`).
    pub tmax: f32,
}

/// What a store reports about itself.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BpmStoreStats {
    /// Heap bytes held by the store.
    pub bytes: u64,
    /// Photons held.
    pub photons: u64,
    /// Leaves (kd kinds), non-empty cells (hashed grid), 1 (brute force, when not empty).
    pub leaves: u64,
    /// Deepest kd level.
    pub max_depth: u32,
    /// Hash tree: tables per level (index 0 = the root table). Hashed grid: 1 table at level 0.
    pub tables_per_level: [u32; 4],
    /// Mean probe length, in buckets, over the keys stored in the hash tables.
    pub mean_probe: f32,
    /// Longest probe, in buckets.
    pub max_probe: u32,
    /// Cell-to-photon references per photon.
    pub refs_per_photon: f32,
    /// Fingerprint of the built structure: equal for equal input and parameters, whatever the
    /// number of build threads.
    pub digest: u64,
    /// The store's kind, one of the `BPM_STORE_*` constants.
    pub kind: u32,
}

/// Called by `bpm_store_for_each_point` once per hit, with `user` as given, the index of the
/// query point and the photon id. Return 0 to go on, nonzero to stop the walk. It must not
/// unwind (throw or `longjmp`) out of the call, nor release the store.
pub type BpmPointHitFn =
    Option<unsafe extern "C" fn(user: *mut c_void, query_index: usize, id: u32) -> c_int>;

/// Called by `bpm_store_for_each_segment` once per hit, with `user` as given, the index of the
/// segment, the photon id and the parameter `t` where the segment enters the photon's ball.
/// Return 0 to go on, nonzero to stop the walk. It must not unwind (throw or `longjmp`) out of
/// the call, nor release the store.
pub type BpmSegmentHitFn =
    Option<unsafe extern "C" fn(user: *mut c_void, query_index: usize, id: u32, t: f32) -> c_int>;

impl BpmStoreParams {
    /// The C form of Rust parameters.
    pub fn from_params(p: &StoreParams) -> BpmStoreParams {
        BpmStoreParams {
            kind: p.kind as u32,
            leaf_size: p.leaf_size,
            max_table_levels: p.max_table_levels,
            max_table_depth: p.max_table_depth,
            table_entry_budget: p.table_entry_budget,
            overflow_cells: p.overflow_cells,
            grid_cell_scale: p.grid_cell_scale,
            threads: p.threads,
        }
    }

    /// The Rust parameters, or `BPM_ERROR_UNKNOWN_KIND` for an unknown kind and
    /// `BPM_ERROR_INVALID_ARGUMENT` for a field outside its documented range.
    pub(crate) fn to_params(self) -> FfiResult<StoreParams> {
        let kind = kind_from_u32(self.kind)?;
        // Every field in the range its comment documents: a tiny `grid_cell_scale` would make
        // each photon cover billions of cells, a huge thread count start thousands of threads.
        let range_u = |name: &str, v: u32, lo: u32, hi: u32| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(fail(
                    BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                    format!("store parameter {name} {v} must be in {lo}..={hi}"),
                ))
            }
        };
        let range_f = |name: &str, v: f32, lo: f32, hi: f32| {
            if v >= lo && v <= hi {
                Ok(())
            } else {
                Err(fail(
                    BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                    format!("store parameter {name} {v} must be in {lo}..={hi:e}"),
                ))
            }
        };
        range_u("leaf_size", self.leaf_size, 1, 65_536)?;
        range_u(
            "max_table_levels",
            self.max_table_levels,
            1,
            crate::store::MAX_TABLE_LEVELS,
        )?;
        range_u("max_table_depth", self.max_table_depth, 1, 30)?;
        range_f("table_entry_budget", self.table_entry_budget, 1.0, 1024.0)?;
        range_u("overflow_cells", self.overflow_cells, 1, 65_536)?;
        range_f("grid_cell_scale", self.grid_cell_scale, 0.5, 1e6)?;
        range_u("threads", self.threads, 0, 1024)?;
        // Rust-only parameters keep their defaults.
        Ok(StoreParams {
            kind,
            leaf_size: self.leaf_size,
            max_table_levels: self.max_table_levels,
            max_table_depth: self.max_table_depth,
            table_entry_budget: self.table_entry_budget,
            overflow_cells: self.overflow_cells,
            grid_cell_scale: self.grid_cell_scale,
            threads: self.threads,
            ..StoreParams::new(kind)
        })
    }
}

impl BpmStoreStats {
    /// The C form of a store's stats.
    pub fn from_stats(s: &StoreStats, kind: StoreKind) -> BpmStoreStats {
        BpmStoreStats {
            bytes: s.bytes as u64,
            photons: s.photons as u64,
            leaves: s.leaves as u64,
            max_depth: s.max_depth,
            tables_per_level: s.tables_per_level,
            mean_probe: s.mean_probe,
            max_probe: s.max_probe,
            refs_per_photon: s.refs_per_photon,
            digest: s.digest,
            kind: kind as u32,
        }
    }
}

impl BpmSegment {
    /// The segment from `origin + t * dir`, `t` in `[tmin, tmax]`.
    pub fn new(origin: [f32; 3], dir: [f32; 3], tmin: f32, tmax: f32) -> BpmSegment {
        BpmSegment {
            origin,
            dir,
            tmin,
            tmax,
        }
    }

    /// The Rust segment, or why this one is refused (`index` names it in the message).
    pub(super) fn to_segment(self, index: Option<usize>) -> FfiResult<Segment> {
        // Named only on failure: formatting on every call took a third of the time of a batch
        // of the Light Guide's segment queries.
        let name = || match index {
            Some(k) => format!("segment {k}"),
            None => "the segment".to_owned(),
        };
        let [o0, o1, o2] = self.origin;
        let [d0, d1, d2] = self.dir;
        // Without short cuts: eight tests and no branch but the last.
        let finite = [o0, o1, o2, d0, d1, d2, self.tmin, self.tmax]
            .iter()
            .fold(true, |all, v| all & v.is_finite());
        if !finite {
            return Err(fail(
                BpmStatus::BPM_ERROR_NON_FINITE,
                format!("{} has a NaN or infinite component ({self:?})", name()),
            ));
        }
        if self.tmin > self.tmax {
            return Err(fail(
                BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                format!("{} has tmin {} > tmax {}", name(), self.tmin, self.tmax),
            ));
        }
        let seg = Segment::new(
            Vec3::from_array(self.origin),
            Vec3::from_array(self.dir),
            self.tmin,
            self.tmax,
        );
        debug_assert!(seg.is_valid());
        Ok(seg)
    }
}

pub(super) fn kind_from_u32(kind: u32) -> FfiResult<StoreKind> {
    StoreKind::try_from(kind).map_err(|k| {
        fail(
            BpmStatus::BPM_ERROR_UNKNOWN_KIND,
            format!("unknown store kind {k}; the kinds are BPM_STORE_HASH_TREE (0), BPM_STORE_KD_TREE (1), BPM_STORE_HASHED_GRID (2) and BPM_STORE_BRUTE_FORCE (3)"),
        )
    })
}
