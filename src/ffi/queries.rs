//! The store queries at the C boundary, one body for points and segments each: the single
//! calls (`query_single`), the batch calls with offsets and the short-buffer rule
//! (`query_batch`), and the callback walks (`for_each_hit`), over a [`Queries`] trait that
//! holds what differs between the two kinds (how a query is read and checked, how it is
//! answered, what a hit hands back). Hits go through a thread-local scratch vector, reused, so
//! steady-state queries do not allocate.

use super::error::{fail, Failure, FfiResult};
use super::ptr::{
    check_extent, check_strided, read_at, read_strided, require, require_for, write_at,
};
use super::status::BpmStatus;
use super::store::BpmStore;
use super::store_types::BpmSegment;
use crate::geom::{Segment, SegmentHit};
use crate::store::{prefetch_address, PhotonStore};
use glam::Vec3;
use std::cell::Cell;
use std::ffi::c_int;
use std::mem::size_of;
use std::thread::LocalKey;

/// The query point, or `BPM_ERROR_NON_FINITE`.
fn to_point(p: [f32; 3], index: Option<usize>) -> FfiResult<Vec3> {
    if p.iter().all(|v| v.is_finite()) {
        return Ok(Vec3::from_array(p));
    }
    let name = match index {
        Some(k) => format!("query point {k}"),
        None => "the query point".to_owned(),
    };
    Err(fail(
        BpmStatus::BPM_ERROR_NON_FINITE,
        format!("{name} {p:?} has a NaN or infinite coordinate"),
    ))
}

fn too_small(needed: usize, capacity: usize) -> Failure {
    fail(
        BpmStatus::BPM_ERROR_BUFFER_TOO_SMALL,
        format!("{needed} hits need room for {needed} entries but the capacity is {capacity}; call again with capacity >= {needed}"),
    )
}

fn too_many_hits() -> Failure {
    fail(
        BpmStatus::BPM_ERROR_COUNT_OVERFLOW,
        "the total number of hits does not fit in size_t",
    )
}

thread_local! {
    static POINT_HITS: Cell<Vec<u32>> = const { Cell::new(Vec::new()) };
    static SEGMENT_HITS: Cell<Vec<SegmentHit>> = const { Cell::new(Vec::new()) };
    static QUERY_ENDS: Cell<Vec<usize>> = const { Cell::new(Vec::new()) };
}

/// Runs `f` with this thread's scratch vector, empty. The vector is taken out of its slot for
/// the call, so a callback that queries again on the same thread gets a slot of its own; the
/// larger of the two is kept afterwards, so the scratch only grows.
fn with_scratch<T: 'static, R>(
    key: &'static LocalKey<Cell<Vec<T>>>,
    f: impl FnOnce(&mut Vec<T>) -> R,
) -> R {
    let mut v = key.try_with(Cell::take).unwrap_or_default();
    v.clear();
    let result = f(&mut v);
    let _ = key.try_with(move |slot| {
        let other = slot.take();
        slot.set(if other.capacity() > v.capacity() {
            other
        } else {
            v
        });
    });
    result
}

/// The store behind a handle.
///
/// # Safety
/// `store` is NULL or a live handle from `bpm_store_build`.
pub(super) unsafe fn store_ref<'a>(store: *const BpmStore) -> FfiResult<&'a dyn PhotonStore> {
    // SAFETY: by the caller's guarantee a non-null `store` points to a live `BpmStore`, which
    // is immutable while queries run.
    match unsafe { store.as_ref() } {
        Some(s) => Ok(s.store.as_ref()),
        None => Err(fail(BpmStatus::BPM_ERROR_NULL_POINTER, "`store` is NULL")),
    }
}

/// Checks an output array of `capacity` elements that may be NULL only when `capacity` is 0.
fn check_output<T>(p: *mut T, capacity: usize, name: &str) -> FfiResult<()> {
    require_for(p.cast_const(), capacity, name)?;
    check_extent(capacity, size_of::<T>(), name)
}

/// Checks an `offsets` array of `n + 1` entries.
fn check_offsets(offsets: *mut usize, n: usize) -> FfiResult<()> {
    require(offsets.cast_const(), "offsets")?;
    let entries = n.checked_add(1).ok_or_else(|| {
        fail(
            BpmStatus::BPM_ERROR_COUNT_OVERFLOW,
            format!("{n} queries need {n} + 1 offsets, more than size_t holds"),
        )
    })?;
    check_extent(entries, size_of::<usize>(), "offsets")
}

/// The caller's queries of one kind, points or segments: everything that differs between the
/// two at the C boundary. The single, batch and callback calls of both kinds share one body
/// each ([`query_single`], [`query_batch`], [`for_each_hit`]).
pub(super) trait Queries {
    /// What the store returns per hit.
    type Hit: Copy + 'static;
    /// This thread's scratch vector for the hits.
    fn scratch() -> &'static LocalKey<Cell<Vec<Self::Hit>>>;
    /// The hit's photon id and, for segments, its entry parameter (NaN for points).
    fn id_and_t(hit: &Self::Hit) -> (u32, f32);
    fn len(&self) -> usize;
    /// Checks the array and every query in it, before anything is run or written.
    ///
    /// # Safety
    /// The array is NULL or readable for its queries.
    unsafe fn check(&self) -> FfiResult<()>;
    /// Answers query `k` (checked, `k < len`) into `hits`.
    ///
    /// # Safety
    /// As for `check`, which has accepted the array.
    unsafe fn answer(
        &self,
        store: &dyn PhotonStore,
        k: usize,
        hits: &mut Vec<Self::Hit>,
    ) -> FfiResult<()>;
    /// One query as the store takes it.
    type Query: Copy + Default;
    /// Reads query `k` (`k < len`) for a batch.
    ///
    /// # Safety
    /// As for `check`, which has accepted the array.
    unsafe fn read_for_batch(&self, k: usize) -> FfiResult<Self::Query>;
    /// Hints the cache to fetch queries `range` (`range.end <= len`): the next batch's, while
    /// this one is answered. The check pass read them long before, so a batch's first reads
    /// were its misses (8% of the time of the fog captures' segment batches).
    fn prefetch(&self, range: std::ops::Range<usize>);
    /// The store's batch query of this kind: the hits of each query in turn, then its end.
    fn ask_many(
        store: &dyn PhotonStore,
        queries: &[Self::Query],
        hits: &mut Vec<Self::Hit>,
        ends: &mut Vec<usize>,
    );
    /// Answers queries `range` in order into `hits`, pushing `hits.len()` onto `ends` after
    /// each: [`BATCH`] at a time to the store, which may overlap their memory accesses.
    ///
    /// # Safety
    /// As for `answer`.
    unsafe fn answer_many(
        &self,
        store: &dyn PhotonStore,
        range: std::ops::Range<usize>,
        hits: &mut Vec<Self::Hit>,
        ends: &mut Vec<usize>,
    ) -> FfiResult<()> {
        let mut batch = [Self::Query::default(); BATCH];
        for first in range.clone().step_by(BATCH) {
            let count = (range.end - first).min(BATCH);
            for (slot, k) in batch.iter_mut().zip(first..first + count) {
                // SAFETY: `k` lies in `range`; forwarded to the caller.
                *slot = unsafe { self.read_for_batch(k) }?;
            }
            Self::ask_many(store, &batch[..count], hits, ends);
        }
        Ok(())
    }
}

/// Hints the cache to fetch records `range` of an array at `base`, `stride` bytes apart (whose
/// addresses the check found in the address space): a line at a time where records share
/// lines, a record at a time where they do not.
fn prefetch_records(base: usize, stride: usize, range: std::ops::Range<usize>) {
    let (first, end) = (
        range.start.wrapping_mul(stride),
        range.end.wrapping_mul(stride),
    );
    for at in (first..end).step_by(stride.max(64)) {
        prefetch_address(base.wrapping_add(at));
    }
}

/// Queries a batch call hands to the store at once.
const BATCH: usize = 64;

/// Point queries: `n` points at `stride` bytes (`single`: the one point of a single call,
/// named without an index in messages).
pub(super) struct Points {
    pub(super) points: *const f32,
    pub(super) stride: usize,
    pub(super) n: usize,
    pub(super) single: bool,
}

impl Points {
    /// Reads point `k`, refusing NaN and infinity.
    ///
    /// # Safety
    /// The array is readable for more than `k` points at the stride.
    unsafe fn point(&self, k: usize) -> FfiResult<Vec3> {
        // SAFETY: forwarded to the caller.
        let p = unsafe { read_strided(self.points.cast(), k, self.stride) };
        to_point(p, (!self.single).then_some(k))
    }
}

impl Queries for Points {
    type Hit = u32;
    fn scratch() -> &'static LocalKey<Cell<Vec<u32>>> {
        &POINT_HITS
    }
    fn id_and_t(hit: &u32) -> (u32, f32) {
        (*hit, f32::NAN)
    }
    fn len(&self) -> usize {
        self.n
    }
    unsafe fn check(&self) -> FfiResult<()> {
        check_strided(self.n, self.stride, 3 * size_of::<f32>(), false, "points")?;
        require_for(self.points, self.n, "points")?;
        for k in 0..self.n {
            // SAFETY: non-null (n > 0) and readable for `n` points at the checked stride.
            unsafe { self.point(k) }?;
        }
        Ok(())
    }
    unsafe fn answer(
        &self,
        store: &dyn PhotonStore,
        k: usize,
        hits: &mut Vec<u32>,
    ) -> FfiResult<()> {
        // SAFETY: `k < n` and the array was checked.
        store.query_point(unsafe { self.point(k) }?, hits);
        Ok(())
    }
    type Query = Vec3;
    fn prefetch(&self, range: std::ops::Range<usize>) {
        prefetch_records(self.points as usize, self.stride, range);
    }
    unsafe fn read_for_batch(&self, k: usize) -> FfiResult<Vec3> {
        // SAFETY: `k < n` and the array was checked.
        unsafe { self.point(k) }
    }
    fn ask_many(
        store: &dyn PhotonStore,
        points: &[Vec3],
        hits: &mut Vec<u32>,
        ends: &mut Vec<usize>,
    ) {
        store.query_points(points, hits, ends);
    }
}

/// Segment queries: `n` segments (`single`: the one segment of a single call).
pub(super) struct Segments {
    pub(super) segments: *const BpmSegment,
    pub(super) n: usize,
    pub(super) single: bool,
}

impl Segments {
    /// Reads segment `k`, refusing non-finite components and `tmin > tmax`.
    ///
    /// # Safety
    /// The array is readable for more than `k` segments.
    unsafe fn segment(&self, k: usize) -> FfiResult<Segment> {
        // SAFETY: forwarded to the caller.
        unsafe { self.raw(k) }.to_segment((!self.single).then_some(k))
    }

    /// Reads segment `k`, which `check` has accepted, without checking it again (a store
    /// answers nothing for an invalid segment in any case).
    ///
    /// # Safety
    /// As for [`Segments::segment`].
    unsafe fn checked_segment(&self, k: usize) -> Segment {
        // SAFETY: forwarded to the caller.
        let s = unsafe { self.raw(k) };
        Segment::new(s.origin.into(), s.dir.into(), s.tmin, s.tmax)
    }

    /// Segment `k` as the caller wrote it.
    ///
    /// # Safety
    /// As for [`Segments::segment`].
    unsafe fn raw(&self, k: usize) -> BpmSegment {
        // SAFETY: forwarded to the caller; the array was checked to fit the address space.
        unsafe { read_at(self.segments.cast(), k * size_of::<BpmSegment>()) }
    }
}

impl Queries for Segments {
    type Hit = SegmentHit;
    fn scratch() -> &'static LocalKey<Cell<Vec<SegmentHit>>> {
        &SEGMENT_HITS
    }
    fn id_and_t(hit: &SegmentHit) -> (u32, f32) {
        (hit.id, hit.t)
    }
    fn len(&self) -> usize {
        self.n
    }
    unsafe fn check(&self) -> FfiResult<()> {
        check_extent(self.n, size_of::<BpmSegment>(), "segments")?;
        require_for(self.segments, self.n, "segments")?;
        for k in 0..self.n {
            // SAFETY: non-null (n > 0) and readable for `n` segments.
            unsafe { self.segment(k) }?;
        }
        Ok(())
    }
    unsafe fn answer(
        &self,
        store: &dyn PhotonStore,
        k: usize,
        hits: &mut Vec<SegmentHit>,
    ) -> FfiResult<()> {
        // SAFETY: `k < n` and the array was checked.
        store.query_segment(&unsafe { self.segment(k) }?, hits);
        Ok(())
    }
    type Query = Segment;
    fn prefetch(&self, range: std::ops::Range<usize>) {
        prefetch_records(self.segments as usize, size_of::<BpmSegment>(), range);
    }
    unsafe fn read_for_batch(&self, k: usize) -> FfiResult<Segment> {
        // SAFETY: `k < n` and the array was checked.
        Ok(unsafe { self.checked_segment(k) })
    }
    fn ask_many(
        store: &dyn PhotonStore,
        segments: &[Segment],
        hits: &mut Vec<SegmentHit>,
        ends: &mut Vec<usize>,
    ) {
        store.query_segments(segments, hits, ends);
    }
}

/// Where the hits of a single or batch call go: `capacity` ids, and their entry parameters
/// unless `ts` is NULL (always NULL for points).
pub(super) struct HitBuffer {
    pub(super) ids: *mut u32,
    pub(super) ts: *mut f32,
    pub(super) capacity: usize,
}

impl HitBuffer {
    fn check(&self) -> FfiResult<()> {
        check_output(self.ids, self.capacity, "ids")?;
        let ts_capacity = if self.ts.is_null() { 0 } else { self.capacity };
        check_output(self.ts, ts_capacity, "ts")
    }

    /// Copies `hits` to positions `first..` as far as the capacity allows.
    ///
    /// # Safety
    /// `ids`, and `ts` unless NULL, are writable for `capacity` elements (checked by `check`).
    unsafe fn write<Q: Queries>(&self, first: usize, hits: &[Q::Hit]) {
        let room = self.capacity.saturating_sub(first);
        let hits = &hits[..hits.len().min(room)];
        for (k, h) in hits.iter().enumerate() {
            // SAFETY: `first + k < capacity`, and `ids` is writable for `capacity`.
            unsafe { write_at(self.ids, first + k, Q::id_and_t(h).0) };
        }
        if !self.ts.is_null() {
            for (k, h) in hits.iter().enumerate() {
                // SAFETY: as for `ids`; `ts` is not NULL.
                unsafe { write_at(self.ts, first + k, Q::id_and_t(h).1) };
            }
        }
    }
}

/// The body of the single query calls: the count to `*out_count`, the first hits to `out`.
///
/// # Safety
/// `store` is NULL or live; the query array is NULL or readable for one query; `out` is
/// writable for its capacity; `out_count` is NULL or writable.
pub(super) unsafe fn query_single<Q: Queries>(
    store: *const BpmStore,
    query: &Q,
    query_ptr: *const u8,
    query_name: &str,
    out: HitBuffer,
    out_count: *mut usize,
) -> FfiResult<()> {
    // SAFETY: `store` is NULL or live by the contract.
    let store = unsafe { store_ref(store) }?;
    require(query_ptr, query_name)?;
    require(out_count.cast_const(), "out_count")?;
    out.check()?;
    // SAFETY: the query is readable by the contract.
    unsafe { query.check() }?;
    let count = with_scratch(Q::scratch(), |hits| -> FfiResult<usize> {
        // SAFETY: the query was checked above.
        unsafe { query.answer(store, 0, hits) }?;
        // SAFETY: `out` was checked above.
        unsafe { out.write::<Q>(0, hits) };
        Ok(hits.len())
    })?;
    // SAFETY: `out_count` is non-null and writable by the contract.
    unsafe { write_at(out_count, 0, count) };
    if count > out.capacity {
        return Err(too_small(count, out.capacity));
    }
    Ok(())
}

/// The body of the batch calls: query `k`'s hits at `offsets[k] .. offsets[k + 1]` of `out`,
/// the total to `*out_total`, and the short-buffer rule.
///
/// # Safety
/// `store` is NULL or live; the queries are NULL or readable; `offsets` is NULL or writable
/// for `n + 1` entries; `out` is writable for its capacity; `out_total` is NULL or writable.
pub(super) unsafe fn query_batch<Q: Queries>(
    store: *const BpmStore,
    queries: &Q,
    offsets: *mut usize,
    out: HitBuffer,
    out_total: *mut usize,
) -> FfiResult<()> {
    // SAFETY: `store` is NULL or live by the contract.
    let store = unsafe { store_ref(store) }?;
    let n = queries.len();
    check_offsets(offsets, n)?;
    require(out_total.cast_const(), "out_total")?;
    out.check()?;
    // SAFETY: the queries are NULL or readable by the contract.
    unsafe { queries.check() }?;
    let total = with_scratch(Q::scratch(), |hits| -> FfiResult<usize> {
        with_scratch(&QUERY_ENDS, |ends| {
            let mut total = 0usize;
            // SAFETY: `offsets` is writable for `n + 1` entries (checked above).
            unsafe { write_at(offsets, 0, 0) };
            for first in (0..n).step_by(BATCH) {
                let end = (first + BATCH).min(n);
                queries.prefetch(end..(end + BATCH).min(n));
                hits.clear();
                ends.clear();
                // SAFETY: `first .. end` lies within `0 .. n`; the queries were checked above.
                unsafe { queries.answer_many(store, first..end, hits, ends) }?;
                // The batch's hits at once (they follow one another), then its offsets.
                // SAFETY: `out` was checked above.
                unsafe { out.write::<Q>(total, hits) };
                let after = total.checked_add(hits.len()).ok_or_else(too_many_hits)?;
                for (k, &to) in (first..end).zip(ends.iter()) {
                    // SAFETY: `k + 1 <= n` and `offsets` is writable for `n + 1` entries.
                    unsafe { write_at(offsets, k + 1, total + to) };
                }
                total = after;
            }
            Ok(total)
        })
    })?;
    // SAFETY: `out_total` is non-null and writable by the contract.
    unsafe { write_at(out_total, 0, total) };
    if total > out.capacity {
        return Err(too_small(total, out.capacity));
    }
    Ok(())
}

/// The body of the callback calls: `call(k, hit)` for every hit of query `k`, queries in
/// order; a nonzero return stops the walk with `BPM_ERROR_CANCELLED`.
///
/// # Safety
/// `store` is NULL or live; the queries are NULL or readable.
pub(super) unsafe fn for_each_hit<Q: Queries>(
    store: *const BpmStore,
    queries: &Q,
    what: &str,
    mut call: impl FnMut(usize, &Q::Hit) -> c_int,
) -> FfiResult<()> {
    // SAFETY: `store` is NULL or live by the contract.
    let store = unsafe { store_ref(store) }?;
    // SAFETY: the queries are NULL or readable by the contract.
    unsafe { queries.check() }?;
    with_scratch(Q::scratch(), |hits| {
        for k in 0..queries.len() {
            hits.clear();
            // SAFETY: `k < n`; the queries were checked above.
            unsafe { queries.answer(store, k, hits) }?;
            for h in hits.iter() {
                let r = call(k, h);
                if r != 0 {
                    return Err(fail(
                        BpmStatus::BPM_ERROR_CANCELLED,
                        format!("the callback returned {r} at {what} {k}; the walk stopped"),
                    ));
                }
            }
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scratch_is_reused_and_reentrant() {
        let cap = with_scratch(&POINT_HITS, |v| {
            v.extend(0..1000);
            // A nested use gets a vector of its own.
            with_scratch(&POINT_HITS, |inner| {
                assert!(inner.is_empty());
                inner.push(1);
            });
            v.capacity()
        });
        with_scratch(&POINT_HITS, |v| {
            assert!(v.is_empty());
            assert_eq!(v.capacity(), cap);
        });
    }
}
