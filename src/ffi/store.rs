//! Photon stores through the C ABI: the `BpmStore` handle, its build, and its point, segment,
//! batch and callback queries (the plain data they take and give is in [`super::store_types`]).
//!
//! Every function checks its pointers and sizes before it touches anything, reads caller memory
//! with unaligned loads at the caller's strides, and writes out-parameters only on success (the
//! count of a too-small buffer excepted). Queries run the store's own Rust query into a
//! thread-local scratch vector, which is cleared and reused, so that steady-state queries do not
//! allocate.

use super::error::{fail, status_of, Failure};
use super::panic::ffi_guard;
use super::ptr::{check_strided, read_at, read_strided, require, require_for, write_at};
use super::queries::{
    for_each_hit, query_batch, query_single, store_ref, HitBuffer, Points, Segments,
};
use super::status::BpmStatus;
use super::store_types::{
    kind_from_u32, BpmPointHitFn, BpmSegment, BpmSegmentHitFn, BpmStoreParams, BpmStoreStats,
};
use crate::store::{build_store, BuildError, PhotonStore, Queries, StoreParams, MAX_PHOTONS};
use std::ffi::c_void;
use std::mem::size_of;

/// Store kind: the tree of hash tables of Zhdanov et al. (the default).
pub const BPM_STORE_HASH_TREE: u32 = 0;
/// Store kind: a binary kd-tree over the centres with sphere bounds per node.
pub const BPM_STORE_KD_TREE: u32 = 1;
/// Store kind: one uniform grid stored as a hash table (pbrt's SPPM grid).
pub const BPM_STORE_HASHED_GRID: u32 = 2;
/// Store kind: every photon tested on every query (the reference answer).
pub const BPM_STORE_BRUTE_FORCE: u32 = 3;

/// Queries for `bpm_store_build_for`: an index for point and for segment queries (what
/// `bpm_store_build` builds).
pub const BPM_QUERIES_POINTS_AND_SEGMENTS: u32 = 0;
/// Queries for `bpm_store_build_for`: an index for point queries only.
pub const BPM_QUERIES_POINTS: u32 = 1;
/// Queries for `bpm_store_build_for`: an index for segment queries only.
pub const BPM_QUERIES_SEGMENTS: u32 = 2;

/// Most photons any store holds (ids are `uint32_t` and one value is kept free). A kind may hold
/// fewer (the hash tree holds at most 2^28 - 1); `bpm_store_build` reports a count
/// above the kind's limit as `BPM_ERROR_COUNT_OVERFLOW`, with the limit in the message.
pub const BPM_MAX_PHOTONS: u32 = 4_294_967_294;
/// Largest accepted absolute photon coordinate and radius.
pub const BPM_MAX_COORD: f32 = 1e18;

/// A built photon store: `count` camera photons, each a centre and a radius, with id = index.
///
/// Created by `bpm_store_build`, destroyed by `bpm_store_release`. A store never changes after
/// it is built, so any number of threads may query one store at the same time.
pub struct BpmStore {
    pub(super) store: Box<dyn PhotonStore>,
}

fn build_failure(e: BuildError, centers: &[[f32; 3]], radii: &[f32]) -> Failure {
    match e {
        BuildError::NonFiniteCenter(i) => fail(
            BpmStatus::BPM_ERROR_NON_FINITE,
            format!(
                "{e} (centre {:?})",
                centers.get(i).copied().unwrap_or_default()
            ),
        ),
        BuildError::InvalidRadius(i) => fail(
            BpmStatus::BPM_ERROR_INVALID_RADIUS,
            format!("{e} (radius {})", radii.get(i).copied().unwrap_or_default()),
        ),
        BuildError::InvalidParams(_) => fail(BpmStatus::BPM_ERROR_INVALID_ARGUMENT, e.to_string()),
        BuildError::TooManyPhotons { .. } => {
            fail(BpmStatus::BPM_ERROR_COUNT_OVERFLOW, e.to_string())
        }
        BuildError::LengthMismatch { .. } => fail(BpmStatus::BPM_ERROR_INTERNAL, e.to_string()),
    }
}

fn out_of_memory(count: usize, what: &str) -> Failure {
    fail(
        BpmStatus::BPM_ERROR_OUT_OF_MEMORY,
        format!("could not allocate a copy of {count} {what}"),
    )
}

/// Fills `*out_params` with the default build parameters of `kind` (one of the `BPM_STORE_*`
/// constants).
///
/// Returns `BPM_OK`; `BPM_ERROR_UNKNOWN_KIND` for another kind; `BPM_ERROR_NULL_POINTER` when
/// `out_params` is NULL. `*out_params` is written only on success.
///
/// Thread safety: may be called from any thread at any time.
///
/// # Safety
/// `out_params` is NULL or points to writable memory for one `BpmStoreParams`.
#[no_mangle]
pub unsafe extern "C" fn bpm_store_params_default(
    kind: u32,
    out_params: *mut BpmStoreParams,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_store_params_default", || {
            require(out_params.cast_const(), "out_params")?;
            let params = StoreParams::new(kind_from_u32(kind)?);
            // SAFETY: `out_params` is non-null and writable by the contract.
            unsafe { write_at(out_params, 0, BpmStoreParams::from_params(&params)) };
            Ok(())
        })
    })
}

/// Builds a store of `count` photons; photon `i` (its id) has the centre
/// `(const float *)((const char *)centers + i * center_stride_bytes)` (three floats: x, y, z)
/// and the radius `*(const float *)((const char *)radii + i * radius_stride_bytes)`.
///
/// - `center_stride_bytes`: a multiple of 4, at least 12 (12 for packed `float[3]`), so centres
///   may sit inside larger structs.
/// - `radius_stride_bytes`: 0 (every photon has the radius `radii[0]`), or a multiple of 4 that
///   is at least 4.
/// - `count` may be 0 (an empty store; `centers` and `radii` may then be NULL), and at most
///   `BPM_MAX_PHOTONS` (or the kind's own, lower, limit).
/// - Every coordinate must be finite with absolute value at most `BPM_MAX_COORD`; every radius
///   finite, > 0 and at most `BPM_MAX_COORD`.
/// - `params`: from `bpm_store_params_default`, possibly changed.
///
/// The input is copied: the arrays may be freed or reused as soon as the call returns. The
/// build runs in parallel. A hash-tree build keeps up to four of its large scratch arrays
/// (about 16 bytes per photon each) for the next build, which then need not fault its pages
/// in again; `bpm_store_release_build_scratch` frees them.
///
/// Returns `BPM_OK` and stores the new handle in `*out_store` (release it with
/// `bpm_store_release`). Otherwise `*out_store` is left as it was and the status says why:
/// `BPM_ERROR_NULL_POINTER` (`out_store`, `params`, or `centers`/`radii` with `count > 0`),
/// `BPM_ERROR_UNKNOWN_KIND`, `BPM_ERROR_INVALID_STRIDE`, `BPM_ERROR_COUNT_OVERFLOW`,
/// `BPM_ERROR_NON_FINITE` (a bad centre), `BPM_ERROR_INVALID_RADIUS`,
/// `BPM_ERROR_INVALID_ARGUMENT` (a parameter out of range), `BPM_ERROR_OUT_OF_MEMORY` (the copy
/// of the input). The message names the offending photon index.
///
/// Thread safety: may be called from any number of threads at once; each call builds its own
/// store.
///
/// # Safety
/// `centers` and `radii` are NULL or readable for `count` elements at their strides; `params`
/// is NULL or points to a `BpmStoreParams`; `out_store` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn bpm_store_build(
    centers: *const f32,
    center_stride_bytes: usize,
    radii: *const f32,
    radius_stride_bytes: usize,
    count: usize,
    params: *const BpmStoreParams,
    out_store: *mut *mut BpmStore,
) -> BpmStatus {
    let input = (
        centers,
        center_stride_bytes,
        radii,
        radius_stride_bytes,
        count,
    );
    let queries = BPM_QUERIES_POINTS_AND_SEGMENTS;
    // SAFETY: the contract above is the helper's.
    unsafe { build_from_c("bpm_store_build", input, params, queries, out_store) }
}

/// `bpm_store_build` for a store that is asked only the queries `queries` (one of the
/// `BPM_QUERIES_*` constants). The hash tree answers points from its tables and segments from
/// a second index over the same photons; built for one kind it skips the other's index (on
/// the captured phases of the shipped scenes, 12-17% of the build time and 14-16% of the bytes
/// for points, 28-33% and 23% for segments): for a renderer's surface photons, asked at light
/// hits, and its volume photons, asked by beams. The other kind of query is
/// still answered exactly, by testing every photon (in time linear in the photons). Other store
/// kinds have one structure for both and build it whatever `queries` says.
///
/// Returns what `bpm_store_build` returns, and `BPM_ERROR_INVALID_ARGUMENT` for an unknown
/// `queries`.
///
/// Thread safety: as `bpm_store_build`.
///
/// # Safety
/// As `bpm_store_build`.
#[no_mangle]
#[allow(clippy::too_many_arguments)] // bpm_store_build's, and the queries
pub unsafe extern "C" fn bpm_store_build_for(
    centers: *const f32,
    center_stride_bytes: usize,
    radii: *const f32,
    radius_stride_bytes: usize,
    count: usize,
    params: *const BpmStoreParams,
    queries: u32,
    out_store: *mut *mut BpmStore,
) -> BpmStatus {
    let input = (
        centers,
        center_stride_bytes,
        radii,
        radius_stride_bytes,
        count,
    );
    // SAFETY: the contract above is the helper's.
    unsafe { build_from_c("bpm_store_build_for", input, params, queries, out_store) }
}

/// Centres, their stride, radii, their stride and the count, as the build calls take them.
type PhotonArrays = (*const f32, usize, *const f32, usize, usize);

/// The body of `bpm_store_build` and `bpm_store_build_for`, whose messages name `function`.
///
/// # Safety
/// As `bpm_store_build`.
unsafe fn build_from_c(
    function: &str,
    (centers, center_stride_bytes, radii, radius_stride_bytes, count): PhotonArrays,
    params: *const BpmStoreParams,
    queries: u32,
    out_store: *mut *mut BpmStore,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of(function, || {
            require(out_store.cast_const(), "out_store")?;
            require(params, "params")?;
            // SAFETY: `params` is non-null and points to a `BpmStoreParams` by the contract;
            // every bit pattern of its plain fields is a valid value.
            let params = unsafe { read_at::<BpmStoreParams>(params.cast(), 0) }.to_params()?;
            let queries = Queries::try_from(queries).map_err(|q| {
                fail(
                    BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
                    format!("unknown queries {q}; they are BPM_QUERIES_POINTS_AND_SEGMENTS (0), BPM_QUERIES_POINTS (1) and BPM_QUERIES_SEGMENTS (2)"),
                )
            })?;
            let params = params.for_queries(queries);
            check_strided(
                count,
                center_stride_bytes,
                3 * size_of::<f32>(),
                false,
                "centers",
            )?;
            check_strided(count, radius_stride_bytes, size_of::<f32>(), true, "radii")?;
            if count > MAX_PHOTONS {
                return Err(fail(
                    BpmStatus::BPM_ERROR_COUNT_OVERFLOW,
                    format!("{count} photons exceed the limit of BPM_MAX_PHOTONS ({MAX_PHOTONS})"),
                ));
            }
            require_for(centers, count, "centers")?;
            require_for(radii, count, "radii")?;

            let mut c: Vec<[f32; 3]> = Vec::new();
            c.try_reserve_exact(count)
                .map_err(|_| out_of_memory(count, "centres"))?;
            let mut r: Vec<f32> = Vec::new();
            r.try_reserve_exact(count)
                .map_err(|_| out_of_memory(count, "radii"))?;
            for i in 0..count {
                // SAFETY: both arrays are non-null (count > 0) and readable for `count`
                // elements at the checked strides; any bit pattern is a valid f32.
                unsafe {
                    c.push(read_strided(centers.cast(), i, center_stride_bytes));
                    r.push(read_strided(radii.cast(), i, radius_stride_bytes));
                }
            }
            let store = build_store(&c, &r, &params).map_err(|e| build_failure(e, &c, &r))?;
            drop((c, r));
            let handle = Box::into_raw(Box::new(BpmStore { store }));
            // SAFETY: `out_store` is non-null and writable by the contract.
            unsafe { write_at(out_store, 0, handle) };
            Ok(())
        })
    })
}

/// Destroys a store and frees its memory. NULL is accepted and does nothing.
///
/// Thread safety: must not run while any other call uses the same store; after it, the handle
/// is invalid. Different stores may be released from different threads at once.
///
/// # Safety
/// `store` is NULL or a live handle from `bpm_store_build`, not used again afterwards.
#[no_mangle]
pub unsafe extern "C" fn bpm_store_release(store: *mut BpmStore) {
    ffi_guard!((), {
        if !store.is_null() {
            // SAFETY: a non-null `store` came from `Box::into_raw` in `bpm_store_build` and is
            // released once, by the contract.
            drop(unsafe { Box::from_raw(store) });
        }
    })
}

/// Frees the scratch arrays that hash-tree builds keep for the next build (see
/// `bpm_store_build`), and returns how many bytes they held; also drops the build thread pools
/// that the calling thread keeps (see `BpmStoreParams::threads`). Builds after it allocate
/// afresh.
///
/// Thread safety: any thread, at any time, also while other threads build.
#[no_mangle]
pub extern "C" fn bpm_store_release_build_scratch() -> usize {
    ffi_guard!(0, {
        let bytes = crate::store::build_scratch_bytes();
        crate::store::release_build_scratch();
        bytes
    })
}

/// Finds every photon whose closed ball contains `point`: `|point - c_i|^2 <= r_i^2`, summed as
/// `dx*dx + dy*dy + dz*dz` in single precision.
///
/// Writes the number of hits to `*out_count` and the first `min(hits, capacity)` ids, in no
/// particular order, to `ids`. `ids` may be NULL when `capacity` is 0, to ask for the size.
///
/// Returns `BPM_OK` when every hit fit; `BPM_ERROR_BUFFER_TOO_SMALL` when `*out_count >
/// capacity` (call again with a buffer of `*out_count`); `BPM_ERROR_NON_FINITE` for a NaN or
/// infinite coordinate; `BPM_ERROR_NULL_POINTER` (`store`, `point`, `out_count`, or `ids` with
/// `capacity > 0`). On the last two nothing is written.
///
/// Thread safety: any number of threads may query the same store at once. Steady-state calls
/// do not allocate.
///
/// # Safety
/// `store` is NULL or a live handle; `point` is NULL or readable for 3 floats; `ids` is
/// writable for `capacity` elements; `out_count` is NULL or writable.
/// cbindgen:ptrs-as-arrays=[[point;3]]
#[no_mangle]
pub unsafe extern "C" fn bpm_store_query_point(
    store: *const BpmStore,
    point: *const f32,
    ids: *mut u32,
    capacity: usize,
    out_count: *mut usize,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_store_query_point", || {
            let query = Points {
                points: point,
                stride: 3 * size_of::<f32>(),
                n: 1,
                single: true,
            };
            let out = HitBuffer {
                ids,
                ts: std::ptr::null_mut(),
                capacity,
            };
            // SAFETY: the caller's pointers, as the contract above states.
            unsafe { query_single(store, &query, point.cast(), "point", out, out_count) }
        })
    })
}

/// Finds every photon whose ball the segment meets, and the parameter `t` where the segment
/// enters it (`tmin` when it starts inside).
///
/// Writes the number of hits to `*out_count`, the first `min(hits, capacity)` ids, in no
/// particular order, to `ids`, and their parameters to the same positions of `ts` unless `ts`
/// is NULL. `ids` may be NULL when `capacity` is 0, to ask for the size.
///
/// Returns `BPM_OK` when every hit fit; `BPM_ERROR_BUFFER_TOO_SMALL` when `*out_count >
/// capacity`; `BPM_ERROR_NON_FINITE` for a NaN or infinite component;
/// `BPM_ERROR_INVALID_ARGUMENT` for `tmin > tmax`; `BPM_ERROR_NULL_POINTER` (`store`, `segment`,
/// `out_count`, or `ids` with `capacity > 0`). On the last three nothing is written.
///
/// Thread safety: any number of threads may query the same store at once. Steady-state calls
/// do not allocate.
///
/// # Safety
/// `store` is NULL or a live handle; `segment` is NULL or readable; `ids`, and `ts` unless
/// NULL, are writable for `capacity` elements; `out_count` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn bpm_store_query_segment(
    store: *const BpmStore,
    segment: *const BpmSegment,
    ids: *mut u32,
    ts: *mut f32,
    capacity: usize,
    out_count: *mut usize,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_store_query_segment", || {
            let query = Segments {
                segments: segment,
                n: 1,
                single: true,
            };
            let out = HitBuffer { ids, ts, capacity };
            // SAFETY: the caller's pointers, as the contract above states.
            unsafe { query_single(store, &query, segment.cast(), "segment", out, out_count) }
        })
    })
}

/// Runs `n` point queries in one call. Point `k` is the three floats at
/// `(const char *)points + k * point_stride_bytes` (a multiple of 4, at least 12).
///
/// The hits of query `k` are `ids[offsets[k] .. offsets[k + 1]]`, in no particular order;
/// `offsets` has `n + 1` entries and `offsets[0] = 0`. `*out_total = offsets[n]` is the total
/// number of hits. When it exceeds `capacity`, `ids` holds the first `capacity` of them (the
/// queries whose range ends at or before `capacity` are complete), `offsets` and `*out_total`
/// are still complete, and the call returns `BPM_ERROR_BUFFER_TOO_SMALL`: call again with a
/// buffer of `*out_total`. `ids` may be NULL when `capacity` is 0. `points` may be NULL when `n`
/// is 0.
///
/// Every point is checked before anything is written: `BPM_ERROR_NON_FINITE` names the first bad
/// query. Other failures: `BPM_ERROR_NULL_POINTER`, `BPM_ERROR_INVALID_STRIDE`,
/// `BPM_ERROR_COUNT_OVERFLOW`.
///
/// The store receives the points 64 at a time: the hash tree walks several queries together,
/// so that their cache misses overlap (at a million photons up to about twice the rate of
/// single calls, most where a query finds few photons), with the same sets.
///
/// Thread safety: any number of threads may query the same store at once. Steady-state calls
/// do not allocate.
///
/// # Safety
/// `store` is NULL or a live handle; `points` is NULL or readable for `n` points at the stride;
/// `offsets` is NULL or writable for `n + 1` entries; `ids` is writable for `capacity`
/// elements; `out_total` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn bpm_store_query_points(
    store: *const BpmStore,
    points: *const f32,
    point_stride_bytes: usize,
    n: usize,
    offsets: *mut usize,
    ids: *mut u32,
    capacity: usize,
    out_total: *mut usize,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_store_query_points", || {
            let queries = Points {
                points,
                stride: point_stride_bytes,
                n,
                single: false,
            };
            let out = HitBuffer {
                ids,
                ts: std::ptr::null_mut(),
                capacity,
            };
            // SAFETY: the caller's pointers, as the contract above states.
            unsafe { query_batch(store, &queries, offsets, out, out_total) }
        })
    })
}

/// Runs `n` segment queries in one call; `segments` is an array of `n` segments (NULL allowed
/// when `n` is 0).
///
/// The hits of segment `k` are `ids[offsets[k] .. offsets[k + 1]]`, with their entry parameters
/// at the same positions of `ts` unless `ts` is NULL; `offsets` has `n + 1` entries. Buffer
/// rules as for `bpm_store_query_points`: `*out_total` is the total number of hits, and when it
/// exceeds `capacity` the call returns `BPM_ERROR_BUFFER_TOO_SMALL` with `offsets` and
/// `*out_total` complete and the first `capacity` hits written.
///
/// Every segment is checked before anything is written: `BPM_ERROR_NON_FINITE` or
/// `BPM_ERROR_INVALID_ARGUMENT` (`tmin > tmax`) names the first bad one. Other failures:
/// `BPM_ERROR_NULL_POINTER`, `BPM_ERROR_COUNT_OVERFLOW`.
///
/// Thread safety: any number of threads may query the same store at once. Steady-state calls
/// do not allocate.
///
/// # Safety
/// `store` is NULL or a live handle; `segments` is NULL or readable for `n` segments; `offsets`
/// is NULL or writable for `n + 1` entries; `ids`, and `ts` unless NULL, are writable for
/// `capacity` elements; `out_total` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn bpm_store_query_segments(
    store: *const BpmStore,
    segments: *const BpmSegment,
    n: usize,
    offsets: *mut usize,
    ids: *mut u32,
    ts: *mut f32,
    capacity: usize,
    out_total: *mut usize,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_store_query_segments", || {
            let queries = Segments {
                segments,
                n,
                single: false,
            };
            let out = HitBuffer { ids, ts, capacity };
            // SAFETY: the caller's pointers, as the contract above states.
            unsafe { query_batch(store, &queries, offsets, out, out_total) }
        })
    })
}

/// Runs `n` point queries (points as for `bpm_store_query_points`) and calls
/// `callback(user, k, id)` for every hit of query `k`, queries in order, hits of one query in no
/// particular order. No buffer is needed.
///
/// Returns `BPM_OK` after the last hit; `BPM_ERROR_CANCELLED` as soon as the callback returns
/// nonzero (no further calls are made); `BPM_ERROR_NULL_POINTER` for a NULL `store` or
/// `callback` (or `points` with `n > 0`); `BPM_ERROR_INVALID_STRIDE`, `BPM_ERROR_COUNT_OVERFLOW`;
/// `BPM_ERROR_NON_FINITE` for a bad point, found before the first call of the callback.
///
/// The callback runs on the calling thread and may call bpm functions itself, queries of this
/// store included, but must not release the store.
///
/// Thread safety: any number of threads may query the same store at once.
///
/// # Safety
/// `store` is NULL or a live handle; `points` is NULL or readable for `n` points at the stride;
/// `callback` is NULL or a function of this signature, to which `user` is passed unchanged.
#[no_mangle]
pub unsafe extern "C" fn bpm_store_for_each_point(
    store: *const BpmStore,
    points: *const f32,
    point_stride_bytes: usize,
    n: usize,
    callback: BpmPointHitFn,
    user: *mut c_void,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_store_for_each_point", || {
            let callback = callback
                .ok_or_else(|| fail(BpmStatus::BPM_ERROR_NULL_POINTER, "`callback` is NULL"));
            let queries = Points {
                points,
                stride: point_stride_bytes,
                n,
                single: false,
            };
            // SAFETY: the caller's pointers, as the contract above states; `callback` is a
            // function of this signature, and `user` is passed through untouched.
            unsafe {
                store_ref(store)?;
                let callback = callback?;
                for_each_hit(store, &queries, "query", |k, &id| callback(user, k, id))
            }
        })
    })
}

/// Runs `n` segment queries and calls `callback(user, k, id, t)` for every hit of segment `k`,
/// segments in order, hits of one segment in no particular order. No buffer is needed.
///
/// Returns `BPM_OK` after the last hit; `BPM_ERROR_CANCELLED` as soon as the callback returns
/// nonzero (no further calls are made); `BPM_ERROR_NULL_POINTER` for a NULL `store` or
/// `callback` (or `segments` with `n > 0`); `BPM_ERROR_COUNT_OVERFLOW`; `BPM_ERROR_NON_FINITE` or
/// `BPM_ERROR_INVALID_ARGUMENT` for a bad segment, found before the first call of the callback.
///
/// The callback runs on the calling thread and may call bpm functions itself, queries of this
/// store included, but must not release the store.
///
/// Thread safety: any number of threads may query the same store at once.
///
/// # Safety
/// `store` is NULL or a live handle; `segments` is NULL or readable for `n` segments;
/// `callback` is NULL or a function of this signature, to which `user` is passed unchanged.
#[no_mangle]
pub unsafe extern "C" fn bpm_store_for_each_segment(
    store: *const BpmStore,
    segments: *const BpmSegment,
    n: usize,
    callback: BpmSegmentHitFn,
    user: *mut c_void,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_store_for_each_segment", || {
            let callback = callback
                .ok_or_else(|| fail(BpmStatus::BPM_ERROR_NULL_POINTER, "`callback` is NULL"));
            let queries = Segments {
                segments,
                n,
                single: false,
            };
            // SAFETY: the caller's pointers, as the contract above states; `callback` is a
            // function of this signature, and `user` is passed through untouched.
            unsafe {
                store_ref(store)?;
                let callback = callback?;
                for_each_hit(store, &queries, "segment", |k, h| {
                    callback(user, k, h.id, h.t)
                })
            }
        })
    })
}

/// Fills `*out_stats` with what the store reports about itself (memory, shape, probe lengths,
/// digest, kind).
///
/// Returns `BPM_OK`, or `BPM_ERROR_NULL_POINTER` for a NULL `store` or `out_stats`.
///
/// Thread safety: may run while other threads query the same store.
///
/// # Safety
/// `store` is NULL or a live handle; `out_stats` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn bpm_store_stats(
    store: *const BpmStore,
    out_stats: *mut BpmStoreStats,
) -> BpmStatus {
    ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
        status_of("bpm_store_stats", || {
            // SAFETY: `store` is NULL or live by the contract.
            let store = unsafe { store_ref(store) }?;
            require(out_stats.cast_const(), "out_stats")?;
            let stats = BpmStoreStats::from_stats(&store.stats(), store.kind());
            // SAFETY: `out_stats` is non-null and writable by the contract.
            unsafe { write_at(out_stats, 0, stats) };
            Ok(())
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::{StoreKind, MAX_COORD};

    #[test]
    fn constants_match_the_rust_api() {
        assert_eq!(BPM_STORE_HASH_TREE, StoreKind::HashTree as u32);
        assert_eq!(BPM_STORE_KD_TREE, StoreKind::KdTree as u32);
        assert_eq!(BPM_STORE_HASHED_GRID, StoreKind::HashedGrid as u32);
        assert_eq!(BPM_STORE_BRUTE_FORCE, StoreKind::BruteForce as u32);
        assert_eq!(
            BPM_QUERIES_POINTS_AND_SEGMENTS,
            Queries::PointsAndSegments as u32
        );
        assert_eq!(BPM_QUERIES_POINTS, Queries::Points as u32);
        assert_eq!(BPM_QUERIES_SEGMENTS, Queries::Segments as u32);
        assert_eq!(BPM_MAX_PHOTONS as usize, MAX_PHOTONS);
        assert_eq!(BPM_MAX_COORD, MAX_COORD);
        for kind in StoreKind::ALL {
            let p = StoreParams::new(kind);
            assert_eq!(BpmStoreParams::from_params(&p).to_params().unwrap(), p);
        }
    }

    #[test]
    fn layouts() {
        assert_eq!(size_of::<BpmStoreParams>(), 32);
        assert_eq!(size_of::<BpmSegment>(), 32);
        assert_eq!(size_of::<BpmStoreStats>(), 72);
    }
}
