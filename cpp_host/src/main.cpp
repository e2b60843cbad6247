// bpm-render: renders an OBJ scene with bpm's photon pipeline, tracing rays with Embree 3.
#include "cli.h"
#include "distributed.h"
#include "embree_tracer.h"
#include "image_io.h"
#include "renderer.h"
#include "scene.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

namespace bpm_host {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
}

// The progress bar on stderr: redrawn in place on a terminal, a line per tenth otherwise.
struct Progress {
    Clock::time_point start = Clock::now();
    bool enabled = true;
    bool tty = isatty(STDERR_FILENO) != 0;
    uint32_t done_before = 0;  // phases of earlier run() calls (the --time loop)
    uint32_t total = 0;        // 0: a time budget
    double budget = 0.0;
    int last_tenth = -1;

    void draw(uint32_t done) {
        if (!enabled) return;
        const double elapsed = seconds_since(start);
        const double fraction = total > 0 ? double(done) / total : std::min(1.0, elapsed / budget);
        const double eta = fraction > 0.0 ? elapsed / fraction - elapsed : 0.0;
        const int tenth = static_cast<int>(fraction * 10.0);
        if (!tty && tenth == last_tenth && fraction < 1.0) return;
        last_tenth = tenth;
        constexpr int width = 30;
        const int filled = static_cast<int>(fraction * width + 0.5);
        std::string bar(static_cast<size_t>(filled), '#');
        bar.append(static_cast<size_t>(width - filled), '.');
        std::fprintf(stderr, "%s[%s] %u%s%s phases  %.1f s  eta %.1f s%s", tty ? "\r" : "", bar.c_str(), done,
                     total > 0 ? "/" : "", total > 0 ? std::to_string(total).c_str() : "", elapsed, eta,
                     tty ? "   " : "\n");
        std::fflush(stderr);
    }
    void finish() {
        if (enabled && tty) std::fputc('\n', stderr);
    }
    static int callback(void* user, uint32_t done, uint32_t) {
        auto* p = static_cast<Progress*>(user);
        p->draw(p->done_before + done);
        return 0;
    }
};

std::string with_extension(const std::string& path, const std::string& ext) {
    size_t slash = path.find_last_of('/');
    size_t dot = path.find_last_of('.');
    if (dot != std::string::npos && (slash == std::string::npos || dot > slash)) return path.substr(0, dot) + ext;
    return path + ext;
}

std::string human_bytes(uint64_t b) {
    char buf[32];
    if (b >= (1ull << 20)) {
        std::snprintf(buf, sizeof buf, "%.1f MiB", double(b) / double(1ull << 20));
    } else {
        std::snprintf(buf, sizeof buf, "%.1f KiB", double(b) / 1024.0);
    }
    return buf;
}

void print_summary(const Options& o, const Scene& scene, const CameraSpec& cam, const BpmRenderStats& s,
                   double wall, const std::string& hdr_path) {
    std::printf("scene       %s: %zu triangles, %zu materials, %zu emitters\n", o.scene.c_str(),
                scene.mesh.triangle_count(), scene.materials.size(), scene.emitters.size());
    std::printf("image       %ux%u -> %s, %s\n", cam.width, cam.height, o.output.c_str(), hdr_path.c_str());
    if (!cam.media.empty()) {
        std::printf("media       %zu, ambient %s\n", cam.media.size(), cam.ambient.empty() ? "vacuum" : cam.ambient.c_str());
    }
    std::printf("integrator  %s, store %s, seed %llu\n", o.integrator == BPM_INTEGRATOR_PATH ? "path" : "photon",
                store_name(o.store), static_cast<unsigned long long>(o.seed));
    const double per_phase = s.phases > 0 ? wall / double(s.phases) : 0.0;
    std::printf("phases      %llu in %.2f s, %.4f s/phase\n", static_cast<unsigned long long>(s.phases), wall,
                per_phase);
    if (o.integrator == BPM_INTEGRATOR_PATH) return;
    std::printf("work        %llu camera photons, %llu volume photons, %llu light paths, %llu gathers\n",
                static_cast<unsigned long long>(s.camera_photons), static_cast<unsigned long long>(s.volume_photons),
                static_cast<unsigned long long>(s.light_paths), static_cast<unsigned long long>(s.gathers));
    const double stages[] = {s.photon_search_seconds, s.photon_tracing_seconds, s.store_build_seconds,
                             s.geometry_seconds,      s.luminance_seconds,      s.camera_pass_seconds};
    const char* names[] = {"photon search", "photon tracing", "store build",
                           "geometry",      "luminance",      "camera pass (other)"};
    double sum = 0.0;
    for (double t : stages) sum += t;
    std::printf("stages      share of CPU time (%.2f CPU s):\n", sum);
    for (int k = 0; k < 6; ++k) {
        std::printf("              %-20s %5.1f %%\n", names[k], sum > 0.0 ? 100.0 * stages[k] / sum : 0.0);
    }
    const BpmStoreStats& st = s.store;
    std::printf("store       last phase: %llu photons, %s (%.1f B/photon), %llu leaves, depth %u\n",
                static_cast<unsigned long long>(st.photons), human_bytes(st.bytes).c_str(),
                st.photons > 0 ? double(st.bytes) / double(st.photons) : 0.0,
                static_cast<unsigned long long>(st.leaves), st.max_depth);
    std::printf("            tables per level %u/%u/%u/%u, probe mean %.2f max %u, %.2f refs/photon\n",
                st.tables_per_level[0], st.tables_per_level[1], st.tables_per_level[2], st.tables_per_level[3],
                double(st.mean_probe), st.max_probe, double(st.refs_per_photon));
}

int run(const Options& o) {
    RenderJob job = prepare_job(o);
    Scene& scene = job.scene;
    CameraSpec& cam = job.camera;
    Renderer& renderer = *job.renderer;

    Progress progress;
    progress.enabled = !o.quiet;
    progress.total = o.phases;
    progress.budget = o.time_seconds;
    const auto t0 = Clock::now();
    if (o.phases > 0) {
        renderer.run(o.phases, &Progress::callback, &progress);
    } else {
        // A time budget: one phase at a time until it is spent (at least one phase).
        do {
            renderer.run(1, &Progress::callback, &progress);
            ++progress.done_before;
        } while (seconds_since(t0) < o.time_seconds);
    }
    const double wall = seconds_since(t0);
    progress.finish();

    const std::string hdr_path = write_images(o, renderer.image());
    if (!o.quiet) print_summary(o, scene, cam, renderer.stats(), wall, hdr_path);
    return 0;
}

}  // namespace

RenderJob prepare_job(const Options& o) {
    RenderJob job;
    job.scene = load_obj(o.scene);
    for (const std::string& w : job.scene.warnings) {
        if (!o.quiet) std::fprintf(stderr, "bpm-render: warning: %s\n", w.c_str());
    }
    if (job.scene.emitters.empty()) throw SceneError(o.scene + ": no emissive faces (give a material Ke > 0)");
    const std::string camera_file = o.camera_file.empty() ? camera_path_for(o.scene) : o.camera_file;
    job.camera = load_camera(camera_file);
    if (o.width) job.camera.width = *o.width;
    if (o.height) job.camera.height = *o.height;

    BpmRenderParams& params = job.params;
    BpmStatus st = bpm_render_params_default(&params);
    if (st != BPM_OK) throw BpmError("bpm_render_params_default", st);
    st = bpm_store_params_default(o.store, &params.store);
    if (st != BPM_OK) throw BpmError("bpm_store_params_default", st);
    params.integrator = o.integrator;
    params.seed = o.seed;
    params.threads = o.threads;
    params.group_by_material = o.group_by_material ? 1 : 0;
    if (o.light_paths) params.light_paths = *o.light_paths;
    if (o.samples_per_pixel) params.samples_per_pixel = *o.samples_per_pixel;
    if (o.max_depth) params.max_depth = *o.max_depth;
    if (o.radius_scale) params.radius_scale = *o.radius_scale;

    job.tracer = std::make_unique<EmbreeTracer>(job.scene.mesh);
    job.renderer = std::make_unique<Renderer>(job.scene, job.camera, params, job.tracer->callbacks());
    return job;
}

std::string write_images(const Options& o, const Image& image) {
    const std::string hdr_path = o.hdr_output.empty() ? with_extension(o.output, ".pfm") : o.hdr_output;
    write_png(o.output, image, o.exposure);
    write_pfm(hdr_path, image);
    return hdr_path;
}

}  // namespace bpm_host

int main(int argc, char** argv) {
    using namespace bpm_host;
    try {
        Options o = parse_args(std::vector<std::string>(argv + 1, argv + argc));
        if (o.help) {
            std::fputs(usage().c_str(), stdout);
            return 0;
        }
        if (mpi_launched()) return run_distributed(o);
        return run(o);
    } catch (const UsageError& e) {
        std::fprintf(stderr, "bpm-render: %s\n", e.what());
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bpm-render: %s\n", e.what());
        return 1;
    }
}
