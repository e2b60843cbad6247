//! Where each run (a kd leaf's photons) goes among the blocks of eight.

use super::LANES;

/// Blocks that a run of at most one block's length may still go into.
const OPEN_BLOCKS: usize = 4;

/// First slots of the runs, and where each slot's photon comes from: `source[slot]` is the
/// index `start + i` of a run's `i`-th photon, `u32::MAX` for an unused slot, and the blocks
/// taken are `source.len() / LANES`. A run of at most eight photons goes into one block: the
/// first of the few most recently opened blocks with room for it (so that runs that follow one
/// another stay close), else a new one. A longer run starts a block and fills consecutive
/// ones; the room left in its last block stays open for short runs.
pub(super) fn place_runs(runs: &[(u32, u32)]) -> (Vec<u32>, Vec<u32>) {
    let mut firsts = Vec::with_capacity(runs.len());
    let photons: usize = runs.iter().map(|r| r.1 as usize).sum();
    let mut source = Vec::with_capacity(photons + photons / 4 + LANES);
    // (block, lanes used) of the blocks still open, oldest first: at most `OPEN_BLOCKS` between
    // runs, one more while a run is placed.
    let mut open = [(0usize, 0usize); OPEN_BLOCKS + 1];
    let mut n_open = 0;
    for &(start, len) in runs {
        let len = len as usize;
        // The open block the run went into or opened, if any: the only one that can fill up.
        let (first, touched) = if len > LANES {
            let first = source.len();
            source.resize(first + len.next_multiple_of(LANES), u32::MAX);
            if len % LANES != 0 {
                open[n_open] = (source.len() / LANES - 1, len % LANES);
                n_open += 1;
            }
            (first, None)
        } else if let Some(k) = open[..n_open].iter().position(|o| o.1 + len <= LANES) {
            open[k].1 += len;
            (open[k].0 * LANES + open[k].1 - len, Some(k))
        } else {
            let first = source.len();
            source.resize(first + LANES, u32::MAX);
            open[n_open] = (first / LANES, len);
            n_open += 1;
            (first, Some(n_open - 1))
        };
        for (s, k) in source[first..first + len].iter_mut().zip(start..) {
            *s = k;
        }
        firsts.push(first as u32);
        // A full block closes; beyond `OPEN_BLOCKS`, the oldest.
        if let Some(k) = touched.filter(|&k| open[k].1 == LANES) {
            close_open(&mut open, &mut n_open, k);
        }
        if n_open > OPEN_BLOCKS {
            close_open(&mut open, &mut n_open, 0);
        }
    }
    (firsts, source)
}

/// Removes open block `k` of the first `n_open`, the later ones moved down one by one
/// (`copy_within` of these few entries was a call).
#[inline(always)]
fn close_open(open: &mut [(usize, usize)], n_open: &mut usize, k: usize) {
    for i in k..*n_open - 1 {
        open[i] = open[i + 1];
    }
    *n_open -= 1;
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// Mostly short runs of any length, some longer than a block; and how many photons they hold.
    pub(in crate::store::photons) fn some_runs() -> (Vec<(u32, u32)>, u32) {
        let mut rng = crate::test_rng::xorshift(0x2545_f491_4f6c_dd1d);
        let mut next = move |n: u32| (rng() % n as u64) as u32 + 1;
        let mut runs = Vec::new();
        let mut start = 0;
        for k in 0..5000 {
            let len = if k % 17 == 0 { next(40) } else { next(8) };
            runs.push((start, len));
            start += len;
        }
        (runs, start)
    }

    #[test]
    fn runs_are_placed_whole_without_overlap_and_with_little_room_left() {
        let (runs, start) = some_runs();
        let (firsts, source) = place_runs(&runs);
        let blocks = source.len() / LANES;
        let mut used = vec![false; blocks * LANES];
        for (&(start, len), &f) in runs.iter().zip(&firsts) {
            let (f, len) = (f as usize, len as usize);
            let from: Vec<u32> = (start..start + len as u32).collect();
            assert_eq!(source[f..f + len], from[..], "the slots' sources");
            if len <= LANES {
                assert_eq!(f / LANES, (f + len - 1) / LANES, "a short run straddles");
            } else {
                assert_eq!(f % LANES, 0, "a long run starts a block");
            }
            for s in &mut used[f..f + len] {
                assert!(!*s, "slots overlap");
                *s = true;
            }
        }
        // Against packing in order, where a run that does not fit the current block starts a
        // new one.
        let mut in_order = 0usize;
        for &(_, len) in &runs {
            let lane = in_order % LANES;
            if lane != 0 && lane + len as usize > LANES {
                in_order += LANES - lane;
            }
            in_order += len as usize;
        }
        let per_photon = |slots: usize| slots as f64 / start as f64;
        let (now, before) = (
            per_photon(blocks * LANES),
            per_photon(in_order.div_ceil(LANES) * LANES),
        );
        assert!(
            now < 1.1 && now < before - 0.1,
            "{now} slots per photon, {before} in order"
        );
    }
}
