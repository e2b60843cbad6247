// bpm-bench: the paper's end-to-end comparison on our three scenes. Each scene is rendered
// with every store kind, the same seed and the same number of phases; the renderers take turns
// phase by phase (in rotating order) so that the machine's drift hits them alike. Prints the
// tables (stage shares; phases, seconds per phase and speed-up over the kd-tree; store memory
// and build time; image agreement), writes them as CSV, draws a chart, saves each scene's image,
// and can capture one phase per scene for bpm-store-peer.
#include "bench.h"
#include "cli.h"

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

namespace bpm_host {
namespace {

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
    std::printf("\nplots with axes and labels (matplotlib): python3 cpp_host/apps/bpm-bench/plot.py %s/bench.csv\n",
                o.out_dir.c_str());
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
    return bpm_host::run_main("bpm-bench", [&] { return bpm_host::run(argc, argv); });
}
