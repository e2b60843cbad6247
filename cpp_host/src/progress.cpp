#include "progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

namespace bpm_host {

Progress::Progress() : tty(isatty(STDERR_FILENO) != 0) {}

void Progress::draw(double done) {
    if (!enabled) return;
    const double elapsed = seconds_since(start);
    const double fraction = total > 0 ? double(done) / total : std::min(1.0, elapsed / budget);
    const double eta = fraction > 0.0 ? elapsed / fraction - elapsed : 0.0;
    const int tenth = static_cast<int>(fraction * 10.0);
    if (!tty && tenth == last_tenth && fraction < 1.0) return;
    last_tenth = tenth;
    constexpr int width = 30;
    const int filled = static_cast<int>(fraction * width + 0.5);
    std::string bar(static_cast<size_t>(filled), '#');
    bar.append(static_cast<size_t>(width - filled), '.');
    // Whole phases as an integer, inside a phase with one decimal (rounded down).
    char shown[32];
    if (done == std::floor(done)) {
        std::snprintf(shown, sizeof shown, "%.0f", done);
    } else {
        std::snprintf(shown, sizeof shown, "%.1f", std::floor(done * 10.0) / 10.0);
    }
    std::fprintf(stderr, "%s[%s] %s%s%s phases  %.1f s  eta %.1f s%s", tty ? "\r" : "", bar.c_str(), shown,
                 total > 0 ? "/" : "", total > 0 ? std::to_string(total).c_str() : "", elapsed, eta,
                 tty ? "   " : "\n");
    std::fflush(stderr);
}

void Progress::finish() {
    if (enabled && tty) std::fputc('\n', stderr);
}

int Progress::callback(void* user, uint32_t done, uint32_t) {
    auto* p = static_cast<Progress*>(user);
    p->finished = p->done_before + done;
    p->draw(p->finished);
    return 0;
}

int Progress::phase_callback(void* user, uint64_t done, uint64_t total) {
    auto* p = static_cast<Progress*>(user);
    const double now = seconds_since(p->start);
    if (total == 0 || done >= total || now - p->last_draw < 0.1) return 0;
    p->last_draw = now;
    p->draw(p->finished + double(done) / double(total));
    return 0;
}

}  // namespace bpm_host
