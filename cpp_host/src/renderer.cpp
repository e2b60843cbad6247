#include "renderer.h"

namespace bpm_host {

BpmError::BpmError(const std::string& call, BpmStatus status)
    : std::runtime_error(call + " failed: " + bpm_status_name(status) + ": " + bpm_last_error_message()),
      status_(status) {}

Renderer::Renderer(const Scene& scene, const CameraSpec& camera, const BpmRenderParams& params,
                   const BpmTracer& tracer)
    : width_(camera.width), height_(camera.height) {
    Scene resolved;  // the materials, with their medium fields filled in
    resolved.materials = scene.materials;
    resolved.material_names = scene.material_names;
    resolved.interiors = scene.interiors;
    uint32_t ambient = BPM_VACUUM;
    std::vector<BpmMedium> media = resolve_media(resolved, camera, ambient);
    BpmScene s{};
    s.camera = camera.to_bpm();
    s.materials = resolved.materials.data();
    s.material_count = resolved.materials.size();
    s.emitters = scene.emitters.data();
    s.emitter_count = scene.emitters.size();
    s.media = media.data();
    s.medium_count = media.size();
    s.ambient_medium = ambient;
    BpmStatus st = bpm_renderer_create(&s, &params, &tracer, &handle_);
    if (st != BPM_OK) throw BpmError("bpm_renderer_create", st);
}

Renderer::~Renderer() { bpm_renderer_release(handle_); }

void Renderer::run(uint32_t phases, BpmProgressFn progress, void* user) {
    BpmStatus st = bpm_renderer_run_phases(handle_, phases, progress, user);
    if (st != BPM_OK) throw BpmError("bpm_renderer_run_phases", st);
}

void Renderer::set_phase_progress(BpmPhaseProgressFn progress, void* user) {
    BpmStatus st = bpm_renderer_set_phase_progress(handle_, progress, user);
    if (st != BPM_OK) throw BpmError("bpm_renderer_set_phase_progress", st);
}

void Renderer::run_index(uint64_t index) {
    BpmStatus st = bpm_renderer_run_phase_index(handle_, index);
    if (st != BPM_OK) throw BpmError("bpm_renderer_run_phase_index", st);
}

void Renderer::set_capture(bool on) {
    BpmStatus st = bpm_renderer_set_capture(handle_, on ? 1u : 0u);
    if (st != BPM_OK) throw BpmError("bpm_renderer_set_capture", st);
}

void Renderer::write_capture(const std::string& path) const {
    BpmStatus st = bpm_renderer_write_capture(handle_, path.c_str());
    if (st != BPM_OK) throw BpmError("bpm_renderer_write_capture", st);
}

bool Renderer::write_volume_capture(const std::string& path) const {
    BpmStatus st = bpm_renderer_write_volume_capture(handle_, path.c_str());
    if (st == BPM_ERROR_INVALID_ARGUMENT) return false;  // no volume photons in that phase
    if (st != BPM_OK) throw BpmError("bpm_renderer_write_volume_capture", st);
    return true;
}

Image Renderer::image() const {
    Image img;
    img.width = width_;
    img.height = height_;
    img.rgb.resize(3 * static_cast<size_t>(width_) * height_);
    BpmStatus st = bpm_renderer_image(handle_, img.rgb.data(), img.rgb.size());
    if (st != BPM_OK) throw BpmError("bpm_renderer_image", st);
    return img;
}

BpmRenderStats Renderer::stats() const {
    BpmRenderStats s{};
    BpmStatus st = bpm_renderer_stats(handle_, &s);
    if (st != BPM_OK) throw BpmError("bpm_renderer_stats", st);
    return s;
}

uint64_t Renderer::paths_cut() const {
    uint64_t cut = 0;
    BpmStatus st = bpm_renderer_paths_cut(handle_, &cut);
    if (st != BPM_OK) throw BpmError("bpm_renderer_paths_cut", st);
    return cut;
}

}  // namespace bpm_host
