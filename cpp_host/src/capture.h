// Reading a phase capture: the camera photons of one phase and the store queries of its light
// pass, as bpm_renderer_write_capture and bpm_renderer_write_volume_capture write them. The
// file format is documented once, at bpm_renderer_write_capture in bpm.h (src/render/capture.rs
// writes it); this is the host's only reader.
#pragma once

#include "bpm.h"

#include <cstddef>
#include <string>
#include <vector>

namespace bpm_host {

struct Capture {
    std::vector<float> centers;   // 3 per photon
    std::vector<float> radii;     // 1 per photon
    std::vector<float> points;    // 3 per light hit
    std::vector<BpmSegment> segments;

    size_t photons() const { return radii.size(); }
};

// Throws std::runtime_error naming the file when it cannot be opened, is not a capture, is
// implausibly large or is truncated.
Capture read_capture(const std::string& path);

}  // namespace bpm_host
