// bpm-render's progress bar on stderr: redrawn in place on a terminal, a line per tenth otherwise.
#pragma once

#include "timing.h"

#include <cstdint>

namespace bpm_host {

struct Progress {
    Clock::time_point start = Clock::now();
    bool enabled = true;
    bool tty = false;          // stderr is a terminal (set by the constructor)
    uint32_t done_before = 0;  // phases of earlier run() calls (the --time loop)
    uint32_t total = 0;        // 0: a time budget
    double budget = 0.0;
    int last_tenth = -1;
    uint32_t finished = 0;       // phases finished so far, over all run() calls
    double last_draw = -1.0;     // seconds since start of the last in-phase redraw

    Progress();
    // Draws the bar at `done` phases (a fraction inside a phase).
    void draw(double done);
    void finish();
    // A BpmProgressFn: `user` is the Progress.
    static int callback(void* user, uint32_t done, uint32_t total);
    // A BpmPhaseProgressFn, called from bpm's worker threads (one at a time) inside a phase:
    // redraws the bar with the phase's part done, at most ten times a second.
    static int phase_callback(void* user, uint64_t done, uint64_t total);
};

}  // namespace bpm_host
