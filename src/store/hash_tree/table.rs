//! One hash table of the tree: open addressing in buckets of eight 32-bit keys, compared with
//! one SIMD operation.
//!
//! A key is a cell's local grid coordinates packed into at most 30 bits, so `-1` is free to mark
//! an empty slot. A lookup hashes to a bucket, compares its eight keys at once, and stops at the
//! first bucket that holds the key or still has an empty slot (linear probing over buckets).

use wide::{i32x8, CmpEq};

pub const EMPTY: i32 = -1;
pub const SLOTS: usize = 8;

/// Value flag: the entry is a next-level table (its index in the low 31 bits).
pub const SUBTABLE: u32 = 1 << 31;
/// Value flag: a cell list too long (or too far) to pack; its index in the long-list table.
pub const LONG_LIST: u32 = 1 << 30;
const FIRST_BITS: u32 = 26;
const MAX_PACKED_BLOCKS: u32 = 16;

/// What a table entry leads to.
pub enum Value {
    /// Blocks `first .. end` of the reference blocks.
    Blocks(usize, usize),
    Table(usize),
}

/// The value of a cell list of `count` blocks from `first`; lists that do not fit 32 bits are
/// appended to `long` and referenced by index.
pub fn cell_value(first: u32, count: u32, long: &mut Vec<(u32, u32)>) -> u32 {
    if (1..=MAX_PACKED_BLOCKS).contains(&count) && first < 1 << FIRST_BITS {
        first | (count - 1) << FIRST_BITS
    } else {
        long.push((first, count));
        LONG_LIST | (long.len() as u32 - 1)
    }
}

#[inline(always)]
pub fn decode(v: u32, long: &[(u32, u32)]) -> Value {
    if v & SUBTABLE != 0 {
        Value::Table((v & !SUBTABLE) as usize)
    } else if v & LONG_LIST != 0 {
        let (first, count) = long[(v & !LONG_LIST) as usize];
        Value::Blocks(first as usize, (first + count) as usize)
    } else {
        let first = (v & ((1 << FIRST_BITS) - 1)) as usize;
        Value::Blocks(first, first + (v >> FIRST_BITS) as usize + 1)
    }
}

/// Eight keys and their values in one cache line: a probe costs one miss.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct Bucket {
    pub keys: [i32; SLOTS],
    pub vals: [u32; SLOTS],
}

impl Bucket {
    pub const EMPTY: Bucket = Bucket {
        keys: [EMPTY; SLOTS],
        vals: [0; SLOTS],
    };
}

#[inline(always)]
pub fn home(key: u32, mask: u32) -> u32 {
    (((key as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 32) as u32) & mask
}

/// Buckets for `entries` keys at a load of at most 3/4.
pub fn bucket_count(entries: usize) -> usize {
    entries.div_ceil(SLOTS * 3 / 4).max(1).next_power_of_two()
}

/// Looks `key` up among `buckets` (a power-of-two slice) and returns its value and the number
/// of buckets probed.
#[inline(always)]
pub fn probe(buckets: &[Bucket], key: u32) -> (Option<u32>, u32) {
    let mask = buckets.len() as u32 - 1;
    let want = i32x8::splat(key as i32);
    let empty = i32x8::splat(EMPTY);
    let mut b = home(key, mask);
    let mut probes = 1;
    loop {
        let bucket = &buckets[b as usize];
        let keys = i32x8::from(bucket.keys);
        let hit = keys.cmp_eq(want).move_mask();
        if hit != 0 {
            return (Some(bucket.vals[hit.trailing_zeros() as usize]), probes);
        }
        if keys.cmp_eq(empty).move_mask() != 0 {
            return (None, probes);
        }
        b = (b + 1) & mask;
        probes += 1;
    }
}

/// Fills `buckets` (already sized, all `EMPTY`) with the entries, in order.
pub fn insert_all(buckets: &mut [Bucket], entries: &[(u32, u32)]) {
    let mask = buckets.len() as u32 - 1;
    for &(key, val) in entries {
        let mut b = home(key, mask) as usize;
        loop {
            if let Some(slot) = buckets[b].keys.iter().position(|&k| k == EMPTY) {
                buckets[b].keys[slot] = key as i32;
                buckets[b].vals[slot] = val;
                break;
            }
            b = (b + 1) & mask as usize;
        }
    }
}
