//! Where the integrators' work runs: a renderer's own worker pool (or rayon's global one), and
//! work items split into fixed chunks, each traced as one wavefront.

use rayon::prelude::*;
use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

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

/// The worker threads a renderer with `threads` (0: rayon's global pool) runs.
pub(crate) fn threads(threads: u32) -> usize {
    if threads > 0 {
        threads as usize
    } else {
        rayon::current_num_threads()
    }
}

/// Runs one phase (or pass) `f` of `total` work items in `pool`, or in rayon's global pool
/// for none, with `progress` (if any) hearing inside it of the items done ([`Monitor`]).
pub(crate) fn run_phase<R: Send>(
    pool: Option<Arc<rayon::ThreadPool>>,
    progress: Option<Arc<ProgressFn>>,
    total: u64,
    f: impl FnOnce() -> R + Send,
) -> R {
    let monitored = move || Monitor::run(progress, total, f);
    match pool {
        Some(pool) => pool.install(monitored),
        None => monitored(),
    }
}

/// `f` over the items `0..n` in chunks of [`CHUNK`], in parallel; the results in chunk order,
/// so that merging them does not depend on the thread count.
pub(crate) fn in_chunks<T: Send, E: Send + From<Cancelled>>(
    n: usize,
    f: impl Fn(&[usize]) -> Result<T, E> + Sync + Send,
) -> Result<Vec<T>, E> {
    in_chunk_range(n, 0..n.div_ceil(CHUNK), f)
}

/// `f` over the chunks `chunks` of the items `0..n` (chunk `c` holds the items
/// `c * CHUNK..(c + 1) * CHUNK`, the last one fewer), in parallel; the results in chunk order.
/// Between chunks the phase's [`Monitor`], if one is set on the calling thread, hears of the
/// items done and may cancel the rest.
pub(crate) fn in_chunk_range<T: Send, E: Send + From<Cancelled>>(
    n: usize,
    chunks: std::ops::Range<usize>,
    f: impl Fn(&[usize]) -> Result<T, E> + Sync + Send,
) -> Result<Vec<T>, E> {
    let monitor = Monitor::current();
    chunks
        .into_par_iter()
        .map(|c| {
            if let Some(m) = &monitor {
                m.check()?;
            }
            let items: Vec<usize> = (c * CHUNK..((c + 1) * CHUNK).min(n)).collect();
            let result = f(&items)?;
            if let Some(m) = &monitor {
                m.done(items.len() as u64)?;
            }
            Ok(result)
        })
        .collect()
}

/// A phase (or pass) was cancelled by its progress callback.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cancelled;

/// Told of the work items (camera samples, light paths) done so far in a phase, and of the
/// phase's total; returns true to cancel the phase. Called from the renderer's worker threads,
/// one call at a time.
pub type ProgressFn = dyn Fn(u64, u64) -> bool + Send + Sync;

/// A phase's progress: items done of `total`, the caller's callback, and whether it cancelled.
pub(crate) struct Monitor {
    total: u64,
    done: Mutex<u64>,
    cancelled: AtomicBool,
    report: Arc<ProgressFn>,
}

thread_local! {
    static CURRENT: RefCell<Option<Arc<Monitor>>> = const { RefCell::new(None) };
}

impl Monitor {
    /// Runs `f` with a monitor of `total` items reporting to `report` (none: no monitor) set
    /// on this thread, so that the chunk loops `f` starts report to it.
    fn run<R>(report: Option<Arc<ProgressFn>>, total: u64, f: impl FnOnce() -> R) -> R {
        let monitor = report.map(|report| {
            Arc::new(Monitor {
                total,
                done: Mutex::new(0),
                cancelled: AtomicBool::new(false),
                report,
            })
        });
        let previous = CURRENT.with(|c| c.replace(monitor));
        let result = f();
        CURRENT.with(|c| c.replace(previous));
        result
    }

    fn current() -> Option<Arc<Monitor>> {
        CURRENT.with(|c| c.borrow().clone())
    }

    fn check(&self) -> Result<(), Cancelled> {
        if self.cancelled.load(Ordering::Relaxed) {
            Err(Cancelled)
        } else {
            Ok(())
        }
    }

    fn done(&self, items: u64) -> Result<(), Cancelled> {
        self.check()?;
        let mut done = self.done.lock().unwrap_or_else(|e| e.into_inner());
        *done += items;
        if (self.report)(*done, self.total) {
            self.cancelled.store(true, Ordering::Relaxed);
            return Err(Cancelled);
        }
        Ok(())
    }
}
