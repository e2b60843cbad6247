// bpm-bench: the paper's end-to-end comparison on our three scenes. Each scene is rendered
// with every store kind, the same seed and the same number of phases; the renderers take turns
// phase by phase (in rotating order) so that the machine's drift hits them alike. Prints the
// tables (stage shares; phases, seconds per phase and speed-up over the kd-tree; store memory
// and build time; image agreement), writes them as CSV, draws a chart, saves each scene's image,
// and can capture one phase per scene for bpm-store-peer.
#include "chart.h"
#include "cli.h"
#include "embree_tracer.h"
#include "image_io.h"
#include "renderer.h"
#include "scene.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace bpm_host {
namespace {

using Clock = std::chrono::steady_clock;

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

const uint32_t kStores[] = {BPM_STORE_HASH_TREE, BPM_STORE_KD_TREE, BPM_STORE_HASHED_GRID};
constexpr int kStoreCount = 3;
constexpr int kKd = 1;  // index of the kd-tree in kStores, the baseline of the speed-ups

const char* kStageNames[] = {"photon search", "photon tracing", "store build", "geometry", "luminance", "other"};
constexpr int kStages = 6;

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

    double stage(int k) const {
        const double s[kStages] = {stats.photon_search_seconds, stats.photon_tracing_seconds, stats.store_build_seconds,
                                   stats.geometry_seconds,      stats.luminance_seconds,      stats.camera_pass_seconds};
        return s[k];
    }
    double stage_share(int k) const {
        double sum = 0.0;
        for (int i = 0; i < kStages; ++i) sum += stage(i);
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

uint32_t parse_u32(const std::string& flag, const std::string& v) {
    char* end = nullptr;
    unsigned long x = std::strtoul(v.c_str(), &end, 10);
    if (v.empty() || *end != '\0' || v[0] == '-' || x == 0 || x > (1ul << 28)) {
        throw UsageError(flag + ": expected a positive integer, got '" + v + "'");
    }
    return static_cast<uint32_t>(x);
}

BenchOptions parse(int argc, char** argv) {
    BenchOptions o;
    bool scenes_given = false;
    for (int i = 1; i < argc; ++i) {
        std::string a = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) throw UsageError(a + ": needs a value");
            return argv[++i];
        };
        if (a == "--scenes-dir") {
            o.scenes_dir = value();
        } else if (a == "--out") {
            o.out_dir = value();
        } else if (a == "--scene") {
            if (!scenes_given) o.scenes.clear();
            scenes_given = true;
            o.scenes.push_back(value());
        } else if (a == "--phases") {
            o.phases = parse_u32(a, value());
        } else if (a == "--width") {
            o.width = parse_u32(a, value());
        } else if (a == "--light-paths") {
            o.light_paths = parse_u32(a, value());
        } else if (a == "--threads") {
            o.threads = parse_u32(a, value());
        } else if (a == "--no-capture") {
            o.capture = false;
        } else if (a == "-h" || a == "--help") {
            std::printf(
                "usage: bpm-bench [--scene NAME]... [--phases N] [--width W] [--light-paths N] [--threads T]\n"
                "                 [--scenes-dir DIR] [--out DIR] [--no-capture]\n"
                "Renders each scene (default: cornell_box room light_guide) with the hash tree, the kd-tree and\n"
                "the hashed grid, phase by phase in turn, and prints the paper's tables. Writes DIR/bench.csv,\n"
                "DIR/bench_chart.png, DIR/<scene>.png and (unless --no-capture) DIR/<scene>.capture, one\n"
                "phase's photons and queries for bpm-store-peer (and DIR/<scene>.volume.capture, its volume\n"
                "photons and light segments, for scenes with media). Defaults: 8 phases, width 384, 100000 light\n"
                "paths, all cores, out build/bench.\n");
            std::exit(0);
        } else {
            throw UsageError("unknown option '" + a + "' (see --help)");
        }
    }
    return o;
}

BpmRenderParams params_for(uint32_t store, const BenchOptions& o) {
    BpmRenderParams p;
    BpmStatus st = bpm_render_params_default(&p);
    if (st != BPM_OK) throw BpmError("bpm_render_params_default", st);
    st = bpm_store_params_default(store, &p.store);
    if (st != BPM_OK) throw BpmError("bpm_store_params_default", st);
    p.light_paths = o.light_paths;
    p.threads = o.threads;
    p.seed = 1;
    return p;
}

// The largest per-pixel difference between two images, relative to the first one's mean.
double max_rel_diff(const Image& a, const Image& b) {
    double mean = 0.0, worst = 0.0;
    for (float v : a.rgb) mean += v;
    mean /= double(std::max<size_t>(a.rgb.size(), 1));
    for (size_t k = 0; k < a.rgb.size(); ++k) worst = std::max(worst, double(std::fabs(a.rgb[k] - b.rgb[k])));
    return mean > 0.0 ? worst / mean : worst;
}

SceneResult bench_scene(const std::string& name, const BenchOptions& o) {
    const std::string obj = o.scenes_dir + "/" + name + ".obj";
    Scene scene = load_obj(obj);
    CameraSpec cam = load_camera(camera_path_for(obj));
    cam.height = std::max<uint32_t>(1, uint32_t(std::lround(double(o.width) * cam.height / cam.width)));
    cam.width = o.width;
    EmbreeTracer tracer(scene.mesh);
    const BpmTracer table = tracer.callbacks();

    SceneResult r;
    r.name = name;
    r.triangles = scene.mesh.triangle_count();
    r.width = cam.width;
    r.height = cam.height;

    if (o.capture) {
        // One phase of the hash-tree renderer, kept apart from the timed runs.
        Renderer capture(scene, cam, params_for(BPM_STORE_HASH_TREE, o), table);
        capture.set_capture(true);
        capture.run(1);
        capture.write_capture(o.out_dir + "/" + name + ".capture");
        capture.write_volume_capture(o.out_dir + "/" + name + ".volume.capture");
    }

    std::vector<std::unique_ptr<Renderer>> renderers;
    for (int s = 0; s < kStoreCount; ++s) {
        r.runs[s].store = kStores[s];
        renderers.push_back(std::make_unique<Renderer>(scene, cam, params_for(kStores[s], o), table));
    }
    for (uint32_t phase = 0; phase < o.phases; ++phase) {
        for (int k = 0; k < kStoreCount; ++k) {
            const int s = int((phase + k) % kStoreCount);  // rotate who goes first
            const auto t0 = Clock::now();
            renderers[s]->run(1);
            const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
            r.runs[s].wall += dt;
            r.runs[s].phase_seconds.push_back(dt);
        }
        if (isatty(STDERR_FILENO)) std::fprintf(stderr, "\r%s: phase %u/%u", name.c_str(), phase + 1, o.phases);
    }
    if (isatty(STDERR_FILENO)) std::fputc('\n', stderr);
    for (int s = 0; s < kStoreCount; ++s) {
        r.runs[s].stats = renderers[s]->stats();
        r.runs[s].image = renderers[s]->image();
    }
    for (int s = 0; s < kStoreCount; ++s) r.max_rel_diff[s] = max_rel_diff(r.runs[0].image, r.runs[s].image);
    write_png(o.out_dir + "/" + name + ".png", r.runs[0].image, 0.0f);
    return r;
}

void print_tables(const std::vector<SceneResult>& results, const BenchOptions& o) {
    std::printf("\nTable 1: share of CPU time per stage (%u phases, %u light paths per phase)\n", o.phases,
                o.light_paths);
    std::printf("%-12s %-12s", "scene", "store");
    for (const char* n : kStageNames) std::printf(" %15s", n);
    std::printf("\n");
    for (const SceneResult& r : results) {
        for (const Run& run : r.runs) {
            std::printf("%-12s %-12s", r.name.c_str(), store_name(run.store));
            for (int k = 0; k < kStages; ++k) std::printf(" %14.1f%%", 100.0 * run.stage_share(k));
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
            for (int k = 0; k < kStages; ++k) out << ',' << run.stage_share(k);
            out << ',' << run.stats.store.bytes << ',' << 1e3 * run.stats.store_build_seconds / phases << ','
                << run.median_phase() << ',' << r.runs[kKd].median_phase() / run.median_phase() << ','
                << run.stats.camera_photons << ',' << run.stats.gathers << ',' << r.max_rel_diff[s] << '\n';
        }
    }
}

void draw_chart(const std::vector<SceneResult>& results, const std::string& path) {
    const Rgb stage_colors[kStages] = {{214, 69, 65}, {242, 153, 74}, {155, 89, 182},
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
            for (int k = 0; k < kStages; ++k) {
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
    for (int k = 0; k < kStages; ++k) {
        c.rect(lx, y + 10, lx + 18, y + 28, stage_colors[k]);
        c.text(lx + 24, y + 12, kStageNames[k], ink, 2);
        lx += 40 + Canvas::text_width(kStageNames[k], 2);
    }
    c.save_png(path);
}

int run(int argc, char** argv) {
    BenchOptions o = parse(argc, argv);
    if (std::system(("mkdir -p '" + o.out_dir + "'").c_str()) != 0) {
        throw std::runtime_error(o.out_dir + ": cannot create the directory");
    }
    std::vector<SceneResult> results;
    for (const std::string& name : o.scenes) results.push_back(bench_scene(name, o));
    print_tables(results, o);
    write_csv(results, o.out_dir + "/bench.csv");
    draw_chart(results, o.out_dir + "/bench_chart.png");
    std::printf("\nwrote %s/bench.csv, %s/bench_chart.png", o.out_dir.c_str(), o.out_dir.c_str());
    for (const std::string& name : o.scenes) std::printf(", %s/%s.png", o.out_dir.c_str(), name.c_str());
    if (o.capture) std::printf(" and the captures %s/*.capture", o.out_dir.c_str());
    std::printf("\n");
    // Same seed, same photons: the store kind may only change the order of summation.
    bool agree = true;
    for (const SceneResult& r : results) {
        for (double d : r.max_rel_diff) agree &= d <= 1e-3;
    }
    if (!agree) std::fprintf(stderr, "bpm-bench: the store kinds' images disagree (see 'image max|d|')\n");
    return agree ? 0 : 1;
}

}  // namespace
}  // namespace bpm_host

int main(int argc, char** argv) {
    try {
        return bpm_host::run(argc, argv);
    } catch (const bpm_host::UsageError& e) {
        std::fprintf(stderr, "bpm-bench: %s\n", e.what());
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bpm-bench: %s\n", e.what());
        return 1;
    }
}
