// The one-screen summary that bpm-render prints at the end, for a single process and for an
// MPI run, and the time per stage that both (and bpm-bench) report.
#pragma once

#include "bpm.h"
#include "cli.h"
#include "scene.h"

#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace bpm_host {

// The stages of a phase in the paper's Table 1 categories, then the rest of the camera pass.
constexpr int kStageCount = 6;
using StageSeconds = std::array<double, kStageCount>;
extern const char* const kStageNames[kStageCount];

// The CPU seconds of each stage, in kStageNames' order.
StageSeconds stage_seconds(const BpmRenderStats& s);

// The `stages` block: each stage's share of the summed seconds. `over` follows "share of CPU
// time" in its heading (such as " over all ranks"; "" for none).
void print_stage_shares(std::FILE* out, const StageSeconds& seconds, const char* over);

// The summary of a single-process render of `wall` seconds.
void print_summary(std::FILE* out, const Options& o, const Scene& scene, const CameraSpec& cam,
                   const BpmRenderStats& s, double wall, const std::string& hdr_path);

// What an MPI run's rank 0 knows at the end.
struct DistributedSummary {
    size_t triangles = 0;
    uint32_t width = 0, height = 0;
    std::string hdr_path;
    int ranks = 1;
    uint32_t threads = 0;      // rank 0's worker threads
    int local_ranks = 1;       // ranks on rank 0's machine
    double phases = 0.0;       // of all ranks
    double wall = 0.0;
    std::vector<double> rank_phases, rank_seconds;  // per rank
    double reduce_seconds = 0.0;
    size_t floats = 0;         // the reduced image's
    StageSeconds stages{};     // summed over all ranks
};

// The summary of an MPI run, printed by rank 0.
void print_distributed_summary(std::FILE* out, const Options& o, const DistributedSummary& d);

}  // namespace bpm_host
