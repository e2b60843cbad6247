//! Per-thread mailboxes for segment queries.
//!
//! A segment crosses many cells and one leaf (or photon) is referenced from several of them; a
//! stamp per item, set to the query's generation, makes each one tested once. The array lives
//! in thread-local storage and only grows, so queries allocate nothing in steady state.

use std::cell::RefCell;

#[derive(Default)]
pub struct Mailbox {
    generation: u32,
    stamps: Vec<u32>,
}

impl Mailbox {
    /// Starts a query over `n` items.
    fn begin(&mut self, n: usize) {
        if self.stamps.len() < n {
            self.stamps.resize(n, 0);
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.stamps.iter_mut().for_each(|s| *s = 0);
            self.generation = 1;
        }
    }

    /// True the first time `item` is seen in this query.
    #[inline(always)]
    pub fn first_visit(&mut self, item: usize) -> bool {
        let s = &mut self.stamps[item];
        if *s == self.generation {
            false
        } else {
            *s = self.generation;
            true
        }
    }
}

thread_local! {
    static MAILBOX: RefCell<Mailbox> = RefCell::new(Mailbox::default());
}

/// Runs `f` with this thread's mailbox, cleared for `n` items.
pub fn with_mailbox<T>(n: usize, f: impl FnOnce(&mut Mailbox) -> T) -> T {
    MAILBOX.with(|m| match m.try_borrow_mut() {
        Ok(mut m) => {
            m.begin(n);
            f(&mut m)
        }
        // Re-entered from inside a query on this thread: use a private one.
        Err(_) => {
            let mut own = Mailbox::default();
            own.begin(n);
            f(&mut own)
        }
    })
}
