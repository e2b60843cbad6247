//! The build's stage times, for profiling it: a build compiled with `--cfg bpm_laps` (see the
//! README, "Profiling the build") prints each stage's microseconds to stderr; otherwise
//! [`Laps`] is empty and its calls compile to nothing.

/// The time since the last lap (or the start), per named stage.
pub struct Laps {
    #[cfg(bpm_laps)]
    last: std::time::Instant,
}

impl Laps {
    #[inline(always)]
    pub fn start() -> Laps {
        Laps {
            #[cfg(bpm_laps)]
            last: std::time::Instant::now(),
        }
    }

    /// Ends the stage `name`.
    #[inline(always)]
    pub fn lap(&mut self, _name: &str) {
        #[cfg(bpm_laps)]
        {
            let now = std::time::Instant::now();
            eprintln!("lap {_name} {:.1}", (now - self.last).as_secs_f64() * 1e6);
            self.last = now;
        }
    }
}
