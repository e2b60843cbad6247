#include "bench.h"

#include "chart.h"
#include "cli.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>

namespace bpm_host {
namespace {

// The column and legend labels: the summary's stage names, the last one short.
const char* const kStageLabels[kStageCount] = {"photon search", "photon tracing", "store build",
                                               "geometry",      "luminance",      "other"};

}  // namespace

void print_tables(const std::vector<SceneResult>& results, const BenchOptions& o) {
    std::printf("\nTable 1: share of CPU time per stage (%u phases, %u light paths per phase)\n", o.phases,
                o.light_paths);
    std::printf("%-12s %-12s", "scene", "store");
    for (const char* n : kStageLabels) std::printf(" %15s", n);
    std::printf("\n");
    for (const SceneResult& r : results) {
        for (const Run& run : r.runs) {
            std::printf("%-12s %-12s", r.name.c_str(), store_name(run.store));
            for (int k = 0; k < kStageCount; ++k) std::printf(" %14.1f%%", 100.0 * run.stage_share(k));
            std::printf("\n");
        }
    }
    int table = 2;
    for (const SceneResult& r : results) {
        const Run& kd = r.runs[kKd];
        std::printf("\nTable %d: %s (%zu triangles, %ux%u)\n", table++, r.name.c_str(), r.triangles, r.width, r.height);
        std::printf("%-12s %7s %9s %9s %11s %10s %11s %10s %10s %10s %13s\n", "store", "phases", "wall s", "s/phase",
                    "vs kd-tree", "median s", "vs kd (med)", "search s", "store MiB", "build ms", "image max|d|");
        for (int s = 0; s < kStoreCount; ++s) {
            const Run& run = r.runs[s];
            const double phases = double(run.stats.phases);
            std::printf("%-12s %7llu %9.3f %9.4f %10.2fx %10.4f %10.2fx %10.3f %10.2f %10.2f %13.2e\n",
                        store_name(run.store), static_cast<unsigned long long>(run.stats.phases), run.wall,
                        run.wall / phases, kd.wall / run.wall, run.median_phase(),
                        kd.median_phase() / run.median_phase(), run.stats.photon_search_seconds,
                        double(run.stats.store.bytes) / double(1 << 20), 1e3 * run.stats.store_build_seconds / phases,
                        r.max_rel_diff[s]);
        }
    }
    std::printf("\n'vs kd-tree' is phases per second over the kd-tree's, measured side by side; 'vs kd (med)' the\n"
                "same from the median phase times. 'image max|d|' is the\n"
                "largest pixel difference from the hash tree's image, relative to its mean (same seed: equal up to\n"
                "the order of summation). Stage shares are of CPU seconds summed over worker threads; the store\n"
                "build is its wall time.\n");
}

void write_csv(const std::vector<SceneResult>& results, const std::string& path) {
    std::ofstream out(path);
    if (!out) throw std::runtime_error(path + ": cannot write");
    out << "scene,store,phases,wall_seconds,seconds_per_phase,speedup_vs_kd,photon_search_share,photon_tracing_share,"
           "store_build_share,geometry_share,luminance_share,other_share,store_bytes,store_build_ms_per_phase,"
           "median_phase_seconds,median_speedup_vs_kd,"
           "camera_photons,gathers,image_max_rel_diff\n";
    for (const SceneResult& r : results) {
        for (int s = 0; s < kStoreCount; ++s) {
            const Run& run = r.runs[s];
            const double phases = double(run.stats.phases);
            out << r.name << ',' << store_name(run.store) << ',' << run.stats.phases << ',' << run.wall << ','
                << run.wall / phases << ',' << r.runs[kKd].wall / run.wall;
            for (int k = 0; k < kStageCount; ++k) out << ',' << run.stage_share(k);
            out << ',' << run.stats.store.bytes << ',' << 1e3 * run.stats.store_build_seconds / phases << ','
                << run.median_phase() << ',' << r.runs[kKd].median_phase() / run.median_phase() << ','
                << run.stats.camera_photons << ',' << run.stats.gathers << ',' << r.max_rel_diff[s] << '\n';
        }
    }
}

void draw_chart(const std::vector<SceneResult>& results, const std::string& path) {
    const Rgb stage_colors[kStageCount] = {{214, 69, 65}, {242, 153, 74}, {155, 89, 182},
                                       {52, 152, 219}, {46, 204, 113}, {160, 160, 160}};
    const Rgb ink{30, 30, 30}, grid{220, 220, 220};
    const int bar_h = 22, gap = 8, left = 330, share_w = 520, speed_x = left + share_w + 60, speed_w = 300;
    const int rows = int(results.size()) * kStoreCount;
    const int top = 70, height = top + rows * (bar_h + gap) + int(results.size()) * 14 + 90;
    Canvas c(speed_x + speed_w + 60, height, {255, 255, 255});
    c.text(20, 14, "bpm: share of CPU time per stage, and phases per second over the kd-tree", ink, 2);
    c.text(left, top - 24, "stage shares (0..100 %)", ink, 2);
    c.text(speed_x, top - 24, "speed-up over kd-tree (times)", ink, 2);
    double max_speed = 1.0;
    for (const SceneResult& r : results) {
        for (const Run& run : r.runs) max_speed = std::max(max_speed, r.runs[kKd].wall / run.wall);
    }
    max_speed = std::ceil(max_speed * 2.0) / 2.0;
    // The kd-tree's 1.0 line first, so that bars and labels are drawn over it.
    const int one = speed_x + int(1.0 / max_speed * speed_w);
    const int bottom = top + rows * (bar_h + gap) + int(results.size()) * 14 - 14;
    c.rect(one, top - 4, one + 2, bottom, ink);
    c.rect(speed_x, top - 4, speed_x + 1, bottom, grid);
    int y = top;
    for (const SceneResult& r : results) {
        for (const Run& run : r.runs) {
            c.text(20, y + 4, r.name + " / " + store_name(run.store), ink, 2);
            int x = left;
            for (int k = 0; k < kStageCount; ++k) {
                int w = int(std::lround(run.stage_share(k) * share_w));
                c.rect(x, y, x + w, y + bar_h, stage_colors[k]);
                x += w;
            }
            const double speed = r.runs[kKd].wall / run.wall;
            c.rect(speed_x, y, speed_x + int(speed / max_speed * speed_w), y + bar_h,
                   run.store == BPM_STORE_HASH_TREE ? Rgb{214, 69, 65} : Rgb{120, 120, 120});
            char label[32];
            std::snprintf(label, sizeof label, "%.2f", speed);
            const int lx0 = speed_x + int(speed / max_speed * speed_w) + 4;
            c.rect(lx0, y + 1, lx0 + Canvas::text_width(label, 2) + 6, y + bar_h - 1, {255, 255, 255});
            c.text(lx0 + 3, y + 4, label, ink, 2);
            y += bar_h + gap;
        }
        y += 14;
    }
    int lx = 20;
    for (int k = 0; k < kStageCount; ++k) {
        c.rect(lx, y + 10, lx + 18, y + 28, stage_colors[k]);
        c.text(lx + 24, y + 12, kStageLabels[k], ink, 2);
        lx += 40 + Canvas::text_width(kStageLabels[k], 2);
    }
    c.save_png(path);
}

}  // namespace bpm_host
