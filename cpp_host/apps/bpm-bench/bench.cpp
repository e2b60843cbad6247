#include "bench.h"

#include "embree_tracer.h"
#include "renderer.h"
#include "scene.h"
#include "timing.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

namespace bpm_host {

const uint32_t kStores[kStoreCount] = {BPM_STORE_HASH_TREE, BPM_STORE_KD_TREE, BPM_STORE_HASHED_GRID};

namespace {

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

}  // namespace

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

}  // namespace bpm_host
