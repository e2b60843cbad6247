//! Where the integrators' work runs: a renderer's own worker pool (or rayon's global one), and
//! work items split into fixed chunks, each traced as one wavefront.

use rayon::prelude::*;
use std::sync::Arc;

/// Work items (pixel samples or light paths) per chunk: one batch of rays per bounce.
pub(crate) const CHUNK: usize = 1024;

/// A pool of `threads` workers, or none for rayon's global pool.
pub(crate) fn worker_pool(threads: u32) -> Option<Arc<rayon::ThreadPool>> {
    (threads > 0)
        .then(|| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads as usize)
                .build()
                .ok()
                .map(Arc::new)
        })
        .flatten()
}

/// Runs `f` in `pool`, or in rayon's global pool for none.
pub(crate) fn in_pool<R: Send>(
    pool: Option<Arc<rayon::ThreadPool>>,
    f: impl FnOnce() -> R + Send,
) -> R {
    match pool {
        Some(pool) => pool.install(f),
        None => f(),
    }
}

/// `f` over the items `0..n` in chunks of [`CHUNK`], in parallel; the results in chunk order,
/// so that merging them does not depend on the thread count.
pub(crate) fn in_chunks<T: Send, E: Send>(
    n: usize,
    f: impl Fn(&[usize]) -> Result<T, E> + Sync + Send,
) -> Result<Vec<T>, E> {
    (0..n)
        .into_par_iter()
        .chunks(CHUNK)
        .map(|items| f(&items))
        .collect()
}
