// Wall-clock timing for the programs: one steady clock and seconds since a point on it.
#pragma once

#include <chrono>

namespace bpm_host {

using Clock = std::chrono::steady_clock;

inline double seconds_since(Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace bpm_host
