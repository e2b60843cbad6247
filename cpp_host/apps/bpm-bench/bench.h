// bpm-bench's parts: the options, the side-by-side runs of one scene with every store kind,
// and the report (tables, CSV, chart).
#pragma once

#include "image_io.h"
#include "summary.h"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace bpm_host {

struct BenchOptions {
    std::string scenes_dir = "cpp_host/scenes";
    std::string out_dir = "build/bench";
    std::vector<std::string> scenes = {"cornell_box", "room", "light_guide"};
    uint32_t phases = 8;
    uint32_t width = 384;
    uint32_t light_paths = 100000;
    uint32_t threads = 0;
    bool capture = true;
};

constexpr int kStoreCount = 3;
extern const uint32_t kStores[kStoreCount];  // the store kinds compared, in this order
constexpr int kKd = 1;  // index of the kd-tree in kStores, the baseline of the speed-ups

struct Run {
    uint32_t store = 0;
    double wall = 0.0;                 // seconds inside run(1), summed over phases
    std::vector<double> phase_seconds;  // each phase's
    BpmRenderStats stats{};

    // The median phase: robust against the spikes of a shared machine.
    double median_phase() const {
        std::vector<double> v = phase_seconds;
        if (v.empty()) return 0.0;
        std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
        return v[v.size() / 2];
    }
    Image image;

    double stage(int k) const { return stage_seconds(stats)[size_t(k)]; }
    double stage_share(int k) const {
        double sum = 0.0;
        for (int i = 0; i < kStageCount; ++i) sum += stage(i);
        return sum > 0.0 ? stage(k) / sum : 0.0;
    }
};

struct SceneResult {
    std::string name;
    size_t triangles = 0;
    uint32_t width = 0, height = 0;
    Run runs[kStoreCount];
    double max_rel_diff[kStoreCount] = {};  // against the hash tree's image
};

// Renders scene `name` with every store kind, phase by phase in turn (bench.cpp).
SceneResult bench_scene(const std::string& name, const BenchOptions& o);

// Table 1 (stage shares) and one table per scene on stdout, the CSV and the chart (report.cpp).
void print_tables(const std::vector<SceneResult>& results, const BenchOptions& o);
void write_csv(const std::vector<SceneResult>& results, const std::string& path);
void draw_chart(const std::vector<SceneResult>& results, const std::string& path);

}  // namespace bpm_host
