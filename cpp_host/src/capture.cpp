#include "capture.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <stdexcept>

namespace bpm_host {

Capture read_capture(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path + ": cannot open");
    char magic[8];
    uint64_t n[3];  // photons, points, segments
    in.read(magic, 8);
    in.read(reinterpret_cast<char*>(n), sizeof n);
    if (!in || std::memcmp(magic, "BPMCAPT1", 8) != 0) throw std::runtime_error(path + ": not a bpm capture");
    if (n[0] > (1ull << 28) || n[1] > (1ull << 30) || n[2] > (1ull << 30)) throw std::runtime_error(path + ": too large");
    Capture c;
    std::vector<float> photons(4 * n[0]), segments(8 * n[2]);
    c.points.resize(3 * n[1]);
    in.read(reinterpret_cast<char*>(photons.data()), std::streamsize(photons.size() * 4));
    in.read(reinterpret_cast<char*>(c.points.data()), std::streamsize(c.points.size() * 4));
    in.read(reinterpret_cast<char*>(segments.data()), std::streamsize(segments.size() * 4));
    if (!in) throw std::runtime_error(path + ": truncated");
    for (size_t k = 0; k < n[0]; ++k) {
        c.centers.insert(c.centers.end(), &photons[4 * k], &photons[4 * k + 3]);
        c.radii.push_back(photons[4 * k + 3]);
    }
    for (size_t k = 0; k < n[2]; ++k) {
        const float* s = &segments[8 * k];
        BpmSegment seg{};
        std::copy(s, s + 3, seg.origin);
        std::copy(s + 3, s + 6, seg.dir);
        seg.tmin = s[6];
        seg.tmax = s[7];
        c.segments.push_back(seg);
    }
    return c;
}

}  // namespace bpm_host
