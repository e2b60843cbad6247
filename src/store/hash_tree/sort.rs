//! Sorting the build's (key, payload) pairs by a most-significant-digit radix sort.
//!
//! The build sorts two lists of about a million pairs: photons by split path, and cell
//! entries by (table, cell). A comparison sort moves every pair about log2(n) times. Here the
//! leading digit is counted and scattered in parallel into per-thread buffers, and the next
//! digit scatters every bucket from those straight back into place; deeper digits (in small
//! buckets, in cache) go through a buffer and back. A million uniform keys need two or three
//! passes. Digits come from the bits below the keys'
//! common prefix, so clustered keys spread too.
//!
//! The sort is stable, so pairs made in payload order (photon index, leaf index) come out as a
//! comparison sort of the whole pairs would give them, for any thread count.

use super::kept::{Pair, SCRATCH};
use rayon::prelude::*;

/// Widest digit: more write streams than 2^11 thrash the caches while scattering.
const MAX_BITS: u32 = 11;
/// Pairs per group of buckets that one task refines.
const GROUP: usize = 1 << 14;
/// Below this many pairs an insertion sort (or, where small classes may stay unsorted, a
/// partition bit by bit) beats counting.
const INSERTION: usize = 24;

/// Sorts `v` stably by key, most significant digits first.
pub fn sort_pairs(v: &mut [Pair]) {
    sort_pairs_but_small_classes(v, 1);
}

/// Where the sort's leading digit's buckets end: the keys of bucket `b` are those whose bits
/// `shift .. shift + bits` (the first below all keys' common prefix) are `b`, and they end at
/// position `ends[b]` of the sorted pairs.
pub struct LeadingDigit {
    shift: u32,
    bits: u32,
    ends: Vec<u32>,
}

impl LeadingDigit {
    /// For a class of sorted keys that share the bits above `bit`, whose first key `first` has
    /// the bit clear and whose last has it set: the position of its first key with the bit
    /// set, if the leading digit holds that bit. (The keys before the class have smaller
    /// digits, those with the bit clear digits below the one with it set: the count of keys
    /// below that digit is the position.)
    pub fn split(&self, first: u64, bit: u32) -> Option<usize> {
        if bit < self.shift || bit >= self.shift + self.bits {
            return None;
        }
        let below = bit - self.shift;
        let digit = (first >> self.shift) as usize & ((1 << self.bits) - 1);
        let set = (digit >> below | 1) << below;
        Some(self.ends[set - 1] as usize)
    }
}

/// [`sort_pairs`], except that a class of pairs whose keys share a prefix, holding at most
/// `small` pairs (and inside no larger such class), is left in input order: contiguous and in
/// its place, but not sorted within. The kd split needs no more where a node of `small`
/// photons is always a leaf, and small classes are most of a radix sort's calls. Returns the
/// leading digit's buckets (none where there was no digit to sort by).
pub fn sort_pairs_but_small_classes(v: &mut [Pair], small: usize) -> Option<LeadingDigit> {
    let small = small.max(1);
    if v.len() <= small {
        return None;
    }
    let (lo, hi) = v
        .par_iter()
        .map(|p| p.0)
        .fold(|| (u64::MAX, 0), |(a, b), k| (a.min(k), b.max(k)))
        .reduce(|| (u64::MAX, 0), |(a, b), (c, d)| (a.min(c), b.max(d)));
    // Digits are bits of the key below the common prefix, so that every bucket is a class of
    // keys sharing a prefix (for split paths: a kd node's photons).
    let top = 64 - (lo ^ hi).leading_zeros();
    if top == 0 {
        return None;
    }
    let bits = top.min(MAX_BITS).min(v.len().ilog2().max(1));
    let shift = top - bits;
    let buckets = 1usize << bits;

    // Each chunk (one per thread: more would cut every bucket into shorter runs to copy)
    // scatters itself by leading digit into a local buffer. The buffers' old contents are
    // overwritten, so kept ones are taken as they are.
    let chunk = v.len().div_ceil(rayon::current_num_threads());
    let local: Vec<(Vec<Pair>, Vec<u32>)> = v
        .par_chunks(chunk)
        .map(|c| {
            let mut out = SCRATCH.take_any(c.len());
            let mut ends = vec![0u32; buckets];
            scatter(std::iter::once(c), &mut out, shift, &mut ends);
            (out, ends)
        })
        .collect();
    let start = |ends: &[u32], b: usize| if b == 0 { 0 } else { ends[b - 1] as usize };

    // Bucket b of the result is bucket b of every chunk in turn: its end is the sum of the
    // chunks' buckets up to it. Buckets go out in groups of about GROUP pairs, each a disjoint
    // slice of `v`, and each is refined there.
    let mut end = 0;
    let leading = LeadingDigit {
        shift,
        bits,
        ends: (0..buckets)
            .map(|b| {
                end += local
                    .iter()
                    .map(|(_, e)| e[b] - start(e, b) as u32)
                    .sum::<u32>();
                end
            })
            .collect(),
    };
    let size = |b: usize| leading.ends[b] as usize - start(&leading.ends, b);
    split_groups(v, buckets, size, GROUP)
        .into_par_iter()
        .for_each(|(first, end, group)| {
            let mut tmp = Vec::new();
            let mut at = 0;
            for b in first..end {
                let pieces = local
                    .iter()
                    .map(|(pairs, e)| &pairs[start(e, b)..e[b] as usize]);
                let len = size(b);
                refine_from(pieces, &mut group[at..at + len], &mut tmp, shift, small);
                at += len;
            }
        });
    local.into_iter().for_each(|(pairs, _)| SCRATCH.give(pairs));
    Some(leading)
}

/// The pairs of `parts`, in turn, sorted stably by key into `out` (as long as they are
/// together), for keys below `keys`: every key counted, then every pair written at its key's
/// next place. Two passes over the pairs, where the radix sort takes four or five; for keys
/// few enough to count (see [`counting_sort_fits`]). Threads share the writing by ranges of
/// keys: each reads every pair and writes those of its range, without a data-dependent branch,
/// into its own slice of `out`.
pub fn counting_sort_pairs(parts: &[&[Pair]], keys: usize, out: &mut [Pair]) {
    let threads = rayon::current_num_threads();
    let counts = parts
        .par_chunks(parts.len().div_ceil(threads).max(1))
        .map(|group| {
            let mut counts = vec![0u32; keys];
            for part in group {
                for p in part.iter() {
                    debug_assert!((p.0 as usize) < keys, "a key beyond the counted ones");
                    counts[p.0 as usize] += 1;
                }
            }
            counts
        })
        .reduce_with(|mut a, b| {
            a.iter_mut().zip(&b).for_each(|(a, b)| *a += b);
            a
        })
        .unwrap_or_else(|| vec![0; keys]);
    // Exclusive prefix sums in place: each key's first place (`starts[keys]`: the end).
    let mut starts = counts;
    let mut sum = 0u32;
    for s in starts.iter_mut() {
        (*s, sum) = (sum, sum + *s);
    }
    starts.push(sum);
    // Ranges of keys holding about equal shares of the pairs, one per thread.
    let n = sum as u64;
    let bounds: Vec<usize> = (0..=threads as u64)
        .map(|t| {
            let share = n * t / threads as u64;
            starts.partition_point(|&s| (s as u64) < share).min(keys)
        })
        .collect();
    let ranges: Vec<(usize, usize)> = bounds.windows(2).map(|w| (w[0], w[1])).collect();
    let lengths = ranges
        .iter()
        .map(|&(k0, k1)| (starts[k1] - starts[k0]) as usize);
    split_lengths(&mut out[..n as usize], lengths)
        .into_par_iter()
        .zip(&ranges)
        .for_each(|(slice, &(k0, k1))| {
            let base = starts[k0];
            // One more place for the keys outside the range, never advanced: their pairs are
            // written to `spare` instead of branching around them.
            let mut next: Vec<u32> = starts[k0..k1].iter().map(|&s| s - base).collect();
            next.push(0);
            let mut spare = (0, 0);
            let span = k1 - k0;
            for part in parts {
                for p in part.iter() {
                    let k = (p.0 as usize).wrapping_sub(k0);
                    let inside = k < span;
                    let slot = if inside { k } else { span };
                    let at = next[slot] as usize;
                    *(if inside { &mut slice[at] } else { &mut spare }) = *p;
                    next[slot] += inside as u32;
                }
            }
        });
}

/// Whether [`counting_sort_pairs`] is the sort for `pairs` pairs with keys below `keys` on
/// `threads` threads. Its arrays take about four bytes a key for each thread's counts, the
/// starts and the writers' places together: they must stay within a quarter of the pairs'
/// own 16 bytes each. Each thread reads every pair, so beyond four threads the radix sort,
/// whose passes split the pairs, takes over. The counts must fit 32 bits. (Measured on one
/// and two threads, where the keys are 0.01-0.18 a pair on every capture and 1M set: 0.41-0.50x
/// the copy and radix sort's time on the captures.)
pub fn counting_sort_fits(pairs: usize, keys: u64, threads: usize) -> bool {
    threads <= 4 && keys * (threads as u64 + 2) <= pairs as u64 && pairs < u32::MAX as usize
}

/// Cuts `v`, the consecutive parts `0..parts` of `size(part)` items each, into groups of whole
/// parts of about `target` items (at least one part each): (first part, end part, the group's
/// items). The groups are disjoint slices, for parallel tasks.
pub fn split_groups<T>(
    v: &mut [T],
    parts: usize,
    size: impl Fn(usize) -> usize,
    target: usize,
) -> Vec<(usize, usize, &mut [T])> {
    let mut groups = Vec::new();
    let mut rest = v;
    let mut p = 0;
    while p < parts {
        let (first, mut len) = (p, 0);
        while p < parts {
            let s = size(p);
            if p > first && len + s > target {
                break;
            }
            len += s;
            p += 1;
        }
        let (group, tail) = std::mem::take(&mut rest).split_at_mut(len);
        groups.push((first, p, group));
        rest = tail;
    }
    groups
}

/// Cuts `v` into consecutive slices of the given lengths (which sum to at most its length),
/// for parallel tasks that each fill one.
pub fn split_lengths<T>(v: &mut [T], lengths: impl IntoIterator<Item = usize>) -> Vec<&mut [T]> {
    let mut rest = v;
    lengths
        .into_iter()
        .map(|len| {
            let (part, tail) = std::mem::take(&mut rest).split_at_mut(len);
            rest = tail;
            part
        })
        .collect()
}

/// The digit of `key` at `shift`, `1 << bits` buckets (`mask = buckets - 1`).
#[inline(always)]
fn digit(key: u64, shift: u32, mask: usize) -> usize {
    (key >> shift) as usize & mask
}

/// Counting sort of the pairs of `pieces`, in turn, into `to` by the digit at `shift`
/// (stable), one bucket per entry of `ends` (a power of two, all zero); leaves there where
/// each bucket ends.
fn scatter<'a>(
    pieces: impl Iterator<Item = &'a [Pair]> + Clone,
    to: &mut [Pair],
    shift: u32,
    ends: &mut [u32],
) {
    let mask = ends.len() - 1;
    // Piece by piece (a flattened iterator costs a third more instructions here).
    for piece in pieces.clone() {
        for p in piece {
            ends[digit(p.0, shift, mask)] += 1;
        }
    }
    // Exclusive prefix sums: each bucket's first slot, advanced past it by the scatter.
    let mut sum = 0;
    for e in ends.iter_mut() {
        (*e, sum) = (sum, sum + *e);
    }
    for piece in pieces {
        for p in piece {
            let d = digit(p.0, shift, mask);
            to[ends[d] as usize] = *p;
            ends[d] += 1;
        }
    }
}

/// Refines every bucket of `a` (ending at `ends`, in order) of more than `small` pairs.
fn refine_buckets(a: &mut [Pair], ends: &[u32], tmp: &mut Vec<Pair>, shift: u32, small: usize) {
    let mut s = 0;
    for &e in ends {
        let e = e as usize;
        if e - s > small {
            refine(&mut a[s..e], tmp, shift, small);
        }
        s = e;
    }
}

/// [`refine`] of the bucket made of `pieces` in turn, into `to` (as long as they are together):
/// the first digit below `shift` scatters straight from the pieces, without a copy first.
fn refine_from<'a>(
    pieces: impl Iterator<Item = &'a [Pair]> + Clone,
    to: &mut [Pair],
    tmp: &mut Vec<Pair>,
    shift: u32,
    small: usize,
) {
    let n = to.len();
    if n <= INSERTION || shift == 0 {
        let mut at = 0;
        for piece in pieces {
            to[at..at + piece.len()].copy_from_slice(piece);
            at += piece.len();
        }
        refine(to, tmp, shift, small);
        return;
    }
    let bits = shift.min(MAX_BITS).min(n.ilog2() + 1);
    let sh = shift - bits;
    with_ends(bits, |ends| {
        scatter(pieces, to, sh, ends);
        refine_buckets(to, ends, tmp, sh, small);
    })
}

/// Runs `f` with `2^bits` bucket ends, all zero, on the stack, in an array no larger than it
/// needs (it is zeroed whole): up to 2^11 (8 KB, the widest digit; the refining recursion
/// holds a few such levels at most). On the heap, the wide ones were allocated and released
/// for every bucket of 256 pairs or more: 2.7% of the room capture's key sort instructions.
#[inline(always)]
fn with_ends<R>(bits: u32, f: impl FnOnce(&mut [u32]) -> R) -> R {
    match bits {
        0..=4 => f(&mut [0u32; 16][..1 << bits]),
        5 => f(&mut [0u32; 32]),
        6 => f(&mut [0u32; 64]),
        7..=8 => f(&mut [0u32; 256][..1 << bits]),
        9 => f(&mut [0u32; 512]),
        10 => f(&mut [0u32; 1024]),
        11 => f(&mut [0u32; 2048]),
        _ => f(&mut vec![0u32; 1 << bits]),
    }
}

/// Orders a few pairs by their keys' bits from the highest that differs down: a stable
/// partition by that bit, then the same for each side of more than `small` pairs (`ones`
/// holds at least `a.len()` pairs, for the ones while the zeros move down). Where a class of
/// `small` pairs may stay as it is, a bit or two per pair does what a sort would (0.78-0.87x
/// the key sort's time on the captures with classes of eight; sorted to single pairs it is
/// slower than the insertion sort).
fn partition_few(a: &mut [Pair], ones: &mut [Pair], small: usize) {
    if a.len() <= small {
        return;
    }
    let (lo, hi) = a
        .iter()
        .fold((u64::MAX, 0), |(lo, hi), p| (lo.min(p.0), hi.max(p.0)));
    if lo == hi {
        return;
    }
    let bit = 63 - (lo ^ hi).leading_zeros();
    // Each pair goes to both places and only one of them advances: no branch on the bit.
    let (mut zeros, mut count) = (0, 0);
    for k in 0..a.len() {
        let p = a[k];
        let one = (p.0 >> bit & 1) as usize;
        a[zeros] = p;
        ones[count] = p;
        zeros += 1 - one;
        count += one;
    }
    a[zeros..].copy_from_slice(&ones[..count]);
    let (low, high) = a.split_at_mut(zeros);
    partition_few(low, ones, small);
    partition_few(high, ones, small);
}

/// Orders a bucket whose pairs share the key bits above `shift` (all pairs with those bits),
/// one thread; buckets of at most `small` pairs stay as they are.
fn refine(a: &mut [Pair], tmp: &mut Vec<Pair>, shift: u32, small: usize) {
    if a.len() <= small || shift == 0 {
        return;
    }
    if a.len() <= INSERTION {
        if small > 1 {
            tmp.resize(tmp.len().max(a.len()), (0, 0));
            partition_few(a, tmp, small);
        } else {
            a.sort_by_key(|p| p.0);
        }
        return;
    }
    // One to two buckets per pair (as in `refine_from`): split paths on surfaces fill a small
    // share of the buckets. Half as many took 1.14-1.2x as long on the captures' surface
    // photons; with one to two instead of a half to one, the key sort took 0.85x as long on
    // the room capture and on the 1M room, 0.93x on the 1M caustic, 1.02x on the 1M uniform.
    let bits = shift.min(MAX_BITS).min(a.len().ilog2() + 1);
    let sh = shift - bits;
    with_ends(bits, |ends| refine_by(a, tmp, sh, small, ends))
}

/// [`refine`]'s counting sort by the digit at `shift` (one bucket per entry of `ends`, all
/// zero), through `tmp` and back, then its buckets in turn.
#[inline(always)]
fn refine_by(a: &mut [Pair], tmp: &mut Vec<Pair>, shift: u32, small: usize, ends: &mut [u32]) {
    tmp.resize(tmp.len().max(a.len()), (0, 0));
    scatter(std::iter::once(&a[..]), &mut tmp[..a.len()], shift, ends);
    a.copy_from_slice(&tmp[..a.len()]);
    refine_buckets(a, ends, tmp, shift, small);
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::test_rng::xorshift as keys;

    /// The result is a stable sort by key.
    fn check_sorted(v: Vec<Pair>) {
        let mut want = v.clone();
        want.sort_by_key(|p| p.0);
        let mut got = v;
        sort_pairs(&mut got);
        assert_eq!(got, want);
    }

    /// What the kd split reads from `sort_pairs_but_small_classes`: a class of more than
    /// `small` pairs sharing a prefix is in order of its next bit, and stable where all its
    /// keys are equal.
    fn check_classes(v: Vec<Pair>, small: usize) {
        let mut want = v.clone();
        want.sort_by_key(|p| p.0);
        let mut got = v;
        sort_pairs_but_small_classes(&mut got, small);
        let mut as_set = got.clone();
        as_set.sort_by_key(|p| p.0);
        assert_eq!(as_set, want, "a permutation");
        // The class of `pairs` (which share their first `d` bits): if large, ordered by bit
        // `d` (so both halves are contiguous), each half checked in turn.
        fn check(pairs: &[Pair], d: u32, small: usize) {
            if pairs.len() <= small {
                return;
            }
            if d == 64 {
                assert!(pairs.windows(2).all(|w| w[0].1 < w[1].1), "stable");
                return;
            }
            let bit = |q: &Pair| (q.0 >> (63 - d)) & 1;
            assert!(
                pairs.windows(2).all(|w| bit(&w[0]) <= bit(&w[1])),
                "{pairs:?}"
            );
            let mid = pairs.partition_point(|q| bit(q) == 0);
            check(&pairs[..mid], d + 1, small);
            check(&pairs[mid..], d + 1, small);
        }
        check(&got, 0, small);
    }

    /// Counting from several lists gives the stable sort of their concatenation, on one
    /// thread and on three (ranges of keys that are empty, single, or hold every pair).
    #[test]
    fn counting_sorts_the_lists_in_turn_stably() {
        let mut next = keys(0x9e37_79b9_7f4a_7c15);
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            for (lists, len, keys) in [
                (0, 0, 1),
                (1, 1, 1),
                (3, 50, 1),
                (5, 400, 7),
                (16, 900, 5000),
            ] {
                let mut id = 0u32;
                let parts: Vec<Vec<Pair>> = (0..lists)
                    .map(|_| {
                        (0..len)
                            .map(|_| {
                                id += 1;
                                // Clustered keys too, so that some ranges are empty.
                                let k = if next() % 3 == 0 {
                                    next() % 3
                                } else {
                                    next() % keys
                                };
                                (k.min(keys - 1), id)
                            })
                            .collect()
                    })
                    .collect();
                let mut want: Vec<Pair> = parts.concat();
                want.sort_by_key(|p| p.0);
                let mut got = vec![(u64::MAX, 0); want.len() + 2];
                let slices: Vec<&[Pair]> = parts.iter().map(|p| &p[..]).collect();
                pool.install(|| counting_sort_pairs(&slices, keys as usize, &mut got));
                assert_eq!(
                    &got[..want.len()],
                    &want[..],
                    "{lists} lists of {len}, {keys} keys"
                );
                assert!(
                    got[want.len()..].iter().all(|&p| p == (u64::MAX, 0)),
                    "past the pairs"
                );
            }
        }
    }

    /// The counting sort is chosen for few keys on few threads only: its arrays grow with the
    /// keys and the threads, and every thread reads every pair.
    #[test]
    fn counting_is_chosen_for_few_keys_on_few_threads() {
        assert!(counting_sort_fits(1000, 100, 1));
        assert!(counting_sort_fits(1000, 250, 2));
        assert!(
            !counting_sort_fits(1000, 251, 2),
            "past a quarter of the pairs' bytes"
        );
        assert!(
            !counting_sort_fits(1000, 100, 8),
            "every thread reads every pair"
        );
        assert!(counting_sort_fits(0, 0, 1));
        assert!(
            !counting_sort_fits(u32::MAX as usize, 1, 1),
            "counts beyond 32 bits"
        );
    }

    #[test]
    fn small_classes_stay_whole_and_in_place() {
        let mut next = keys(0x2545_f491_4f6c_dd1d);
        for small in [1, 2, 8, 33] {
            for n in [0, 1, 7, 8, 9, 300, 3_000] {
                check_classes((0..n).map(|i| (next(), i as u32)).collect(), small);
                check_classes((0..n).map(|i| (next() % 5, i as u32)).collect(), small);
                check_classes(
                    (0..n)
                        .map(|i| ((1 << 40) + ((next() % 64) << 8), i as u32))
                        .collect(),
                    small,
                );
            }
        }
    }

    /// With several threads the leading digit's buckets are pieces of several buffers, which
    /// the next digit scatters from in turn: still a stable sort.
    #[test]
    fn sorts_stably_from_the_pieces_of_any_thread_count() {
        let mut next = keys(0x1234_5678_9abc_def1);
        for threads in [1, 3, 5] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            for n in [30, 1_000, 70_000] {
                let v: Vec<Pair> = (0..n).map(|i| (next() % 5_000, i as u32)).collect();
                pool.install(|| check_sorted(v.clone()));
                pool.install(|| check_classes(v, 8));
            }
        }
    }

    #[test]
    fn sorts_stably_for_any_spread_of_keys() {
        let mut next = keys(0x9e37_79b9_7f4a_7c15);
        for n in [0, 1, 2, 100, 5_000, 200_000] {
            check_sorted((0..n).map(|i| (next(), i as u32)).collect());
            // Few distinct keys: stability decides the payload order.
            check_sorted((0..n).map(|i| (next() % 3, (n - i) as u32)).collect());
            check_sorted((0..n).map(|i| (42, (i * 7 % 13) as u32)).collect());
            // A dense cluster with outliers at both ends of the range.
            check_sorted(
                (0..n)
                    .map(|i| match i % 100 {
                        0 => (0, i as u32),
                        1 => (u64::MAX, i as u32),
                        _ => ((1 << 40) + next() % 1000, i as u32),
                    })
                    .collect(),
            );
            // Keys in the low bits only.
            check_sorted((0..n).map(|i| (next() >> 50, i as u32)).collect());
        }
    }
}
