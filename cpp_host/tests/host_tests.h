// What the two files of bpm_host_tests share: where the scenes are, a small Cornell Box camera,
// and the table of tests by name.
#pragma once

#include "scene.h"

#include <cstdint>
#include <functional>
#include <map>
#include <string>

namespace bpm_host_tests {

using Tests = std::map<std::string, std::function<void()>>;

inline std::string scene_path(const char* name) { return std::string(BPM_SCENES_DIR) + "/" + name; }

// The Cornell Box's camera file at `w` x `h` pixels.
inline bpm_host::CameraSpec small_camera(const bpm_host::Scene&, uint32_t w, uint32_t h) {
    bpm_host::CameraSpec cam = bpm_host::load_camera(scene_path("cornell_box.camera"));
    cam.width = w;
    cam.height = h;
    return cam;
}

// The render job's, the summary's and the capture files' tests (job_tests.cpp).
void add_job_tests(Tests& tests);

}  // namespace bpm_host_tests
