#include "progress.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <string>

namespace bpm_host {

Progress::Progress() : tty(isatty(STDERR_FILENO) != 0) {}

void Progress::draw(uint32_t done) {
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
    std::fprintf(stderr, "%s[%s] %u%s%s phases  %.1f s  eta %.1f s%s", tty ? "\r" : "", bar.c_str(), done,
                 total > 0 ? "/" : "", total > 0 ? std::to_string(total).c_str() : "", elapsed, eta,
                 tty ? "   " : "\n");
    std::fflush(stderr);
}

void Progress::finish() {
    if (enabled && tty) std::fputc('\n', stderr);
}

int Progress::callback(void* user, uint32_t done, uint32_t) {
    auto* p = static_cast<Progress*>(user);
    p->draw(p->done_before + done);
    return 0;
}

}  // namespace bpm_host
