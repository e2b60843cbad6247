#include "summary.h"

namespace bpm_host {
namespace {

std::string human_bytes(uint64_t b) {
    char buf[32];
    if (b >= (1ull << 20)) {
        std::snprintf(buf, sizeof buf, "%.1f MiB", double(b) / double(1ull << 20));
    } else {
        std::snprintf(buf, sizeof buf, "%.1f KiB", double(b) / 1024.0);
    }
    return buf;
}

}  // namespace

const char* const kStageNames[kStageCount] = {"photon search", "photon tracing", "store build",
                                              "geometry",      "luminance",      "camera pass (other)"};

StageSeconds stage_seconds(const BpmRenderStats& s) {
    return {s.photon_search_seconds, s.photon_tracing_seconds, s.store_build_seconds,
            s.geometry_seconds,      s.luminance_seconds,      s.camera_pass_seconds};
}

void print_stage_shares(std::FILE* out, const StageSeconds& seconds, const char* over) {
    double sum = 0.0;
    for (double t : seconds) sum += t;
    std::fprintf(out, "stages      share of CPU time%s (%.2f CPU s):\n", over, sum);
    for (int k = 0; k < kStageCount; ++k) {
        std::fprintf(out, "              %-20s %5.1f %%\n", kStageNames[k], sum > 0.0 ? 100.0 * seconds[k] / sum : 0.0);
    }
}

void print_summary(std::FILE* out, const Options& o, const Scene& scene, const CameraSpec& cam,
                   const BpmRenderStats& s, double wall, const std::string& hdr_path) {
    std::fprintf(out, "scene       %s: %zu triangles, %zu materials, %zu emitters\n", o.scene.c_str(),
                 scene.mesh.triangle_count(), scene.materials.size(), scene.emitters.size());
    std::fprintf(out, "image       %ux%u -> %s, %s\n", cam.width, cam.height, o.output.c_str(), hdr_path.c_str());
    if (!cam.media.empty()) {
        std::fprintf(out, "media       %zu, ambient %s\n", cam.media.size(),
                     cam.ambient.empty() ? "vacuum" : cam.ambient.c_str());
    }
    std::fprintf(out, "integrator  %s, store %s, seed %llu\n", o.integrator == BPM_INTEGRATOR_PATH ? "path" : "photon",
                 store_name(o.store), static_cast<unsigned long long>(o.seed));
    const double per_phase = s.phases > 0 ? wall / double(s.phases) : 0.0;
    std::fprintf(out, "phases      %llu in %.2f s, %.4f s/phase\n", static_cast<unsigned long long>(s.phases), wall,
                 per_phase);
    if (o.integrator == BPM_INTEGRATOR_PATH) return;
    std::fprintf(out, "work        %llu camera photons, %llu volume photons, %llu light paths, %llu gathers\n",
                 static_cast<unsigned long long>(s.camera_photons), static_cast<unsigned long long>(s.volume_photons),
                 static_cast<unsigned long long>(s.light_paths), static_cast<unsigned long long>(s.gathers));
    print_stage_shares(out, stage_seconds(s), "");
    const BpmStoreStats& st = s.store;
    std::fprintf(out, "store       last phase: %llu photons, %s (%.1f B/photon), %llu leaves, depth %u\n",
                 static_cast<unsigned long long>(st.photons), human_bytes(st.bytes).c_str(),
                 st.photons > 0 ? double(st.bytes) / double(st.photons) : 0.0,
                 static_cast<unsigned long long>(st.leaves), st.max_depth);
    std::fprintf(out, "            tables per level %u/%u/%u/%u, probe mean %.2f max %u, %.2f refs/photon\n",
                 st.tables_per_level[0], st.tables_per_level[1], st.tables_per_level[2], st.tables_per_level[3],
                 double(st.mean_probe), st.max_probe, double(st.refs_per_photon));
}

void print_distributed_summary(std::FILE* out, const Options& o, const DistributedSummary& d) {
    std::fprintf(out, "scene       %s: %zu triangles\n", o.scene.c_str(), d.triangles);
    std::fprintf(out, "image       %ux%u -> %s, %s\n", d.width, d.height, o.output.c_str(), d.hdr_path.c_str());
    std::fprintf(out, "ranks       %d; rank 0 runs %u threads (%d ranks on its machine)\n", d.ranks, d.threads,
                 d.local_ranks);
    std::fprintf(out, "phases      %.0f in %.2f s: %.2f phases/s in all\n", d.phases, d.wall, d.phases / d.wall);
    for (size_t k = 0; k < d.rank_phases.size(); ++k) {
        const double p = d.rank_phases[k], t = d.rank_seconds[k];
        std::fprintf(out, "              rank %zu: %.0f phases, %.2f phases/s\n", k, p, t > 0.0 ? p / t : 0.0);
    }
    std::fprintf(out, "reduction   %.4f s for %zu floats\n", d.reduce_seconds, d.floats);
    print_stage_shares(out, d.stages, " over all ranks");
}

}  // namespace bpm_host
