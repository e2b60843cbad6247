//! One hash table of the tree: open addressing in buckets of eight 32-bit keys, compared with
//! one SIMD operation.
//!
//! A key is a cell's local grid coordinates packed into at most 30 bits, so `-1` is free to mark
//! an empty slot. A lookup hashes to a bucket, compares its eight keys at once, and stops at the
//! first bucket that holds the key or still has an empty slot (linear probing over buckets).

use wide::{i32x8, CmpEq};

pub const EMPTY: i32 = -1;
pub const SLOTS: usize = 8;

/// Value flag: the entry is a next-level table, not a cell list.
pub const SUBTABLE: u64 = 1 << 63;

/// A value: a cell list (first block, block count) or `SUBTABLE | table`.
pub fn cell_value(first_block: u32, blocks: u32) -> u64 {
    first_block as u64 | (blocks as u64) << 32
}

#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct Bucket {
    pub keys: [i32; SLOTS],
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
pub fn probe(buckets: &[Bucket], vals: &[[u64; SLOTS]], key: u32) -> (Option<u64>, u32) {
    let mask = buckets.len() as u32 - 1;
    let want = i32x8::splat(key as i32);
    let empty = i32x8::splat(EMPTY);
    let mut b = home(key, mask);
    let mut probes = 1;
    loop {
        let keys = i32x8::from(buckets[b as usize].keys);
        let hit = keys.cmp_eq(want).move_mask();
        if hit != 0 {
            return (
                Some(vals[b as usize][hit.trailing_zeros() as usize]),
                probes,
            );
        }
        if keys.cmp_eq(empty).move_mask() != 0 {
            return (None, probes);
        }
        b = (b + 1) & mask;
        probes += 1;
    }
}

/// Fills `buckets`/`vals` (already sized, all keys `EMPTY`) with the entries, in order.
pub fn insert_all(buckets: &mut [Bucket], vals: &mut [[u64; SLOTS]], entries: &[(u32, u64)]) {
    let mask = buckets.len() as u32 - 1;
    for &(key, val) in entries {
        let mut b = home(key, mask) as usize;
        loop {
            if let Some(slot) = buckets[b].keys.iter().position(|&k| k == EMPTY) {
                buckets[b].keys[slot] = key as i32;
                vals[b][slot] = val;
                break;
            }
            b = (b + 1) & mask as usize;
        }
    }
}
