//! Scratch arrays that outlive a build, for the next one.
//!
//! A build needs a few arrays of (key, index) pairs as long as its photon set or its cell
//! entries, and drops them when done. Freed arrays that large go back to the kernel, and the
//! next build's arrays come from it again a page at a time: at a million photons a quarter of
//! a one-thread build was page faults and page clearing. Renderers build a store every phase,
//! so the build hands its scratch arrays back here and the next build takes them up again.
//! At most [`KEPT`] arrays are kept, the largest; [`Kept::release`] frees them.

use std::sync::Mutex;

pub type Pair = (u64, u32);

/// Arrays kept between builds: a build uses four at most at once.
const KEPT: usize = 4;
/// Arrays shorter than this are left to the allocator.
const SHORTEST: usize = 1 << 14;

/// A set of kept arrays.
pub struct Kept {
    arrays: Mutex<Vec<Vec<Pair>>>,
}

/// The arrays of the hash tree's builds.
pub static SCRATCH: Kept = Kept::new();

impl Kept {
    pub const fn new() -> Kept {
        Kept {
            arrays: Mutex::new(Vec::new()),
        }
    }

    fn arrays(&self) -> std::sync::MutexGuard<'_, Vec<Vec<Pair>>> {
        // A panic while holding the lock leaves a valid list.
        self.arrays.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A kept array with room for `len` pairs, contents as they were, or a new empty one.
    fn take_kept(&self, len: usize) -> Vec<Pair> {
        if len >= SHORTEST {
            let mut kept = self.arrays();
            // The smallest kept array that fits.
            let fit = (0..kept.len())
                .filter(|&k| kept[k].capacity() >= len)
                .min_by_key(|&k| kept[k].capacity());
            if let Some(k) = fit {
                let mut v = kept.swap_remove(k);
                v.truncate(len);
                return v;
            }
        }
        Vec::with_capacity(len)
    }

    /// An array of `len` pairs whose values are left over from earlier use (zero where it
    /// grew), for callers that overwrite every pair: a kept array is not cleared first.
    pub fn take_any(&self, len: usize) -> Vec<Pair> {
        let mut v = self.take_kept(len);
        v.resize(len, (0, 0));
        v
    }

    /// Keeps `v` for a later build if it is among the largest [`KEPT`].
    pub fn give(&self, v: Vec<Pair>) {
        if v.capacity() < SHORTEST {
            return;
        }
        let mut kept = self.arrays();
        kept.push(v);
        if kept.len() > KEPT {
            let smallest = (0..kept.len())
                .min_by_key(|&k| kept[k].capacity())
                .expect("not empty");
            kept.swap_remove(smallest);
        }
    }

    /// Frees every kept array.
    pub fn release(&self) {
        self.arrays().clear();
    }

    /// Bytes held by kept arrays.
    pub fn bytes(&self) -> usize {
        self.arrays()
            .iter()
            .map(|v| v.capacity() * std::mem::size_of::<Pair>())
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_largest_arrays_and_hands_them_back() {
        let kept = Kept::new();
        let sizes = [1, 9, 3, 7, 5].map(|k| SHORTEST * k);
        for &n in &sizes {
            kept.give(Vec::with_capacity(n));
        }
        kept.give(Vec::with_capacity(SHORTEST - 1));
        // The four largest are kept; a request takes the smallest that fits.
        let bytes = |ns: &[usize]| ns.iter().sum::<usize>() * std::mem::size_of::<Pair>();
        assert!(kept.bytes() >= bytes(&sizes[1..]) && kept.bytes() < bytes(&sizes));
        let v = kept.take_any(SHORTEST * 4);
        assert!(v.capacity() >= SHORTEST * 5 && v.capacity() < SHORTEST * 7);
        assert_eq!(v.len(), SHORTEST * 4);
        assert!(
            kept.take_any(SHORTEST * 10).capacity() >= SHORTEST * 10,
            "a new one"
        );
        let any = kept.take_any(SHORTEST + 3);
        assert_eq!(any.len(), SHORTEST + 3);
        kept.give(any);
        let mut used = kept.take_any(SHORTEST * 5);
        used.fill((7, 7));
        kept.give(used);
        // Taken as it is: what was written stays, and only the growth is zero.
        let any = kept.take_any(SHORTEST * 5 + 1);
        assert!(any[..SHORTEST * 5].iter().all(|&p| p == (7, 7)));
        assert_eq!(any[SHORTEST * 5], (0, 0));
        kept.release();
        assert_eq!(kept.bytes(), 0);
    }
}
