#include "cli.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <limits>

namespace bpm_host {
namespace {

struct Named {
    const char* name;
    uint32_t value;
};
const Named kStores[] = {{"hash-tree", BPM_STORE_HASH_TREE},
                         {"kd-tree", BPM_STORE_KD_TREE},
                         {"hashed-grid", BPM_STORE_HASHED_GRID},
                         {"brute-force", BPM_STORE_BRUTE_FORCE}};
const Named kIntegrators[] = {{"photon", BPM_INTEGRATOR_PHOTON}, {"path", BPM_INTEGRATOR_PATH}};

template <size_t N>
uint32_t pick(const std::string& flag, const std::string& v, const Named (&names)[N]) {
    std::string known;
    for (const Named& n : names) {
        if (v == n.name) return n.value;
        known += known.empty() ? n.name : std::string("|") + n.name;
    }
    throw UsageError(flag + ": unknown value '" + v + "' (expected " + known + ")");
}

uint64_t parse_uint(const std::string& flag, const std::string& v, uint64_t lo, uint64_t hi) {
    errno = 0;
    char* end = nullptr;
    const bool digits = !v.empty() && v.find_first_not_of("0123456789") == std::string::npos;
    unsigned long long x = digits ? std::strtoull(v.c_str(), &end, 10) : 0;
    if (!digits || errno == ERANGE || x < lo || x > hi) {
        throw UsageError(flag + ": expected an integer in " + std::to_string(lo) + ".." + std::to_string(hi) +
                         ", got '" + v + "'");
    }
    return x;
}

double parse_real(const std::string& flag, const std::string& v, double lo, double hi) {
    char* end = nullptr;
    errno = 0;
    double x = v.empty() ? NAN : std::strtod(v.c_str(), &end);
    if (v.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(x) || x < lo || x > hi) {
        throw UsageError(flag + ": expected a number in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                         "], got '" + v + "'");
    }
    return x;
}

}  // namespace

const char* store_name(uint32_t kind) {
    for (const Named& n : kStores) {
        if (n.value == kind) return n.name;
    }
    return "unknown";
}

int run_main(const char* program, const std::function<int()>& body) {
    try {
        return body();
    } catch (const UsageError& e) {
        std::fprintf(stderr, "%s: %s\n", program, e.what());
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s: %s\n", program, e.what());
        return 1;
    }
}

std::string usage() {
    return "usage: bpm-render SCENE.obj|SCENE.gltf|SCENE.glb [-o out.png] [options]\n"
           "\n"
           "Renders a Wavefront OBJ or glTF 2.0 scene with backward photon mapping (bpm) on Embree 3.\n"
           "Writes the image as a tone-mapped sRGB PNG and as linear RGB in a PFM or EXR file.\n"
           "\n"
           "  -o, --output FILE       PNG to write (default out.png); FILE.exr: only the linear EXR\n"
           "      --hdr FILE          linear image to write, EXR for .exr, else PFM (default: the\n"
           "                          PNG's path with .pfm)\n"
           "      --phases N          phases to render (default 32)\n"
           "      --time S            render phases until S seconds have passed (instead of --phases)\n"
           "      --store KIND        hash-tree | kd-tree | hashed-grid | brute-force (default hash-tree)\n"
           "      --integrator KIND   photon | path (path: a reference path tracer, one pass per phase)\n"
           "      --width W           image width (default: the camera file's, else 512)\n"
           "      --height H          image height (default: the camera file's, else 512)\n"
           "      --camera FILE       camera file (default: SCENE.camera beside the OBJ)\n"
           "      --threads T         worker threads, 0 = all cores (default 0)\n"
           "      --seed S            random seed (default 1)\n"
           "      --light-paths N     light paths per phase (default: one per camera sample,\n"
           "                          width x height x spp x 2, or x 1 in a\n"
           "                          scattering medium)\n"
           "      --spp N             camera samples per pixel per phase that leave photons\n"
           "                          (default 1); photon mapping traces as many again that\n"
           "                          add only direct light and what specular chains see\n"
           "      --max-depth N       most bounces of a path, a safety net: Russian roulette ends\n"
           "                          paths (default 1024; the summary says if it cut any)\n"
           "      --radius-scale F    initial photon radius in pixel footprints (default 1)\n"
           "      --adaptive-hits N   light hits a photon's kernel needs in a phase to shrink\n"
           "                          to a half or a quarter radius; 0 = never (default 4)\n"
           "      --memory-limit GIB  refuse a render whose phase needs more (default 8; 0: none)\n"
           "      --group-by-material one photon store per material\n"
           "      --exposure EV       PNG exposure in stops (default 0)\n"
           "  -q, --quiet             no progress bar and no summary\n"
           "  -h, --help              this text\n"
           "\n"
           "Camera file: lines 'position X Y Z', 'look_at X Y Z', 'up X Y Z', 'vfov DEGREES',\n"
           "'resolution W H'; '#' starts a comment.\n";
}

Options parse_args(const std::vector<std::string>& args) {
    Options o;
    bool have_phases = false, have_time = false;
    for (size_t i = 0; i < args.size(); ++i) {
        const std::string& a = args[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= args.size()) throw UsageError(a + ": needs a value");
            return args[++i];
        };
        if (a == "-h" || a == "--help") {
            o.help = true;
        } else if (a == "-q" || a == "--quiet") {
            o.quiet = true;
        } else if (a == "-o" || a == "--output") {
            o.output = value();
        } else if (a == "--hdr") {
            o.hdr_output = value();
        } else if (a == "--camera") {
            o.camera_file = value();
        } else if (a == "--phases") {
            o.phases = static_cast<uint32_t>(parse_uint(a, value(), 1, 1u << 24));
            have_phases = true;
        } else if (a == "--time") {
            o.time_seconds = parse_real(a, value(), 1e-3, 1e7);
            have_time = true;
        } else if (a == "--store") {
            o.store = pick(a, value(), kStores);
        } else if (a == "--integrator") {
            o.integrator = pick(a, value(), kIntegrators);
        } else if (a == "--width") {
            o.width = static_cast<uint32_t>(parse_uint(a, value(), 1, 32768));
        } else if (a == "--height") {
            o.height = static_cast<uint32_t>(parse_uint(a, value(), 1, 32768));
        } else if (a == "--threads") {
            o.threads = static_cast<uint32_t>(parse_uint(a, value(), 0, 1024));
        } else if (a == "--seed") {
            o.seed = parse_uint(a, value(), 0, std::numeric_limits<uint64_t>::max());
        } else if (a == "--light-paths") {
            o.light_paths = static_cast<uint32_t>(parse_uint(a, value(), 1, 1u << 28));
        } else if (a == "--spp") {
            o.samples_per_pixel = static_cast<uint32_t>(parse_uint(a, value(), 1, 1u << 16));
        } else if (a == "--max-depth") {
            o.max_depth = static_cast<uint32_t>(parse_uint(a, value(), 1, 1u << 20));
        } else if (a == "--adaptive-hits") {
            o.adaptive_hits = static_cast<uint32_t>(parse_uint(a, value(), 0, 1u << 30));
        } else if (a == "--radius-scale") {
            o.radius_scale = static_cast<float>(parse_real(a, value(), 1e-3, 1e3));
        } else if (a == "--memory-limit") {
            o.memory_limit_gib = parse_real(a, value(), 0.0, 1e6);
        } else if (a == "--group-by-material") {
            o.group_by_material = true;
        } else if (a == "--exposure") {
            o.exposure = static_cast<float>(parse_real(a, value(), -64.0, 64.0));
        } else if (!a.empty() && a[0] == '-') {
            throw UsageError("unknown option '" + a + "' (see --help)");
        } else if (o.scene.empty()) {
            o.scene = a;
        } else {
            throw UsageError("unexpected argument '" + a + "': only one scene file is rendered");
        }
    }
    if (o.help) return o;
    if (have_phases && have_time) throw UsageError("--phases and --time: give one of them, not both");
    if (o.scene.empty()) throw UsageError("no scene file given (see --help)");
    if (!have_phases && !have_time) o.phases = kDefaultPhases;
    return o;
}

}  // namespace bpm_host
