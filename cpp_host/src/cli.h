// bpm-render's command line.
#pragma once

#include "bpm.h"

#include <cstdint>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace bpm_host {

struct Options {
    std::string scene;             // the OBJ or glTF file
    std::string output = "out.png";
    std::string hdr_output;        // empty: the PNG's path with .pfm
    std::string camera_file;       // empty: the scene's .camera sidecar
    uint32_t phases = 0;           // 0 with time_seconds == 0: the default phase count
    double time_seconds = 0.0;
    uint32_t store = BPM_STORE_HASH_TREE;
    uint32_t integrator = BPM_INTEGRATOR_PHOTON;
    std::optional<uint32_t> width, height;
    uint32_t threads = 0;
    uint64_t seed = 1;
    std::optional<uint32_t> light_paths, samples_per_pixel, max_depth, adaptive_hits;
    std::optional<float> radius_scale;
    std::optional<double> memory_limit_gib;  // --memory-limit: a phase's memory, GiB (0: none)
    float exposure = 0.0f;
    bool group_by_material = false;
    bool quiet = false;
    bool help = false;
};

constexpr uint32_t kDefaultPhases = 32;

// A command line that cannot be used; the message is one line naming the flag and the reason.
class UsageError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

Options parse_args(const std::vector<std::string>& args);
std::string usage();

const char* store_name(uint32_t kind);

// A program's main around `body`: its status, or for an exception one line "PROGRAM: what" on
// stderr and the status 2 (a UsageError) or 1 (anything else).
int run_main(const char* program, const std::function<int()>& body);

}  // namespace bpm_host
