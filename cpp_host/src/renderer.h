// A C++ owner for bpm's renderer handle: creation from a loaded scene, phases, image, stats.
#pragma once

#include "bpm.h"
#include "image_io.h"
#include "scene.h"

#include <stdexcept>
#include <string>

namespace bpm_host {

// A bpm call that did not return BPM_OK: the status and bpm's own message.
class BpmError : public std::runtime_error {
public:
    BpmError(const std::string& call, BpmStatus status);
    BpmStatus status() const { return status_; }

private:
    BpmStatus status_;
};

class Renderer {
public:
    // The tracer's context must outlive the renderer. The scene's media are resolved here
    // (see resolve_media), so a scene may be passed as loaded.
    Renderer(const Scene& scene, const CameraSpec& camera, const BpmRenderParams& params,
             const BpmTracer& tracer);
    ~Renderer();
    Renderer(const Renderer&) = delete;
    Renderer& operator=(const Renderer&) = delete;

    // Runs `phases` phases; `progress` (may be null) is called after each, as bpm documents.
    void run(uint32_t phases, BpmProgressFn progress = nullptr, void* user = nullptr);
    // Reports inside each phase (bpm_renderer_set_phase_progress; nullptr removes it).
    void set_phase_progress(BpmPhaseProgressFn progress, void* user);
    // Runs the phase with this index (from 1), as bpm_renderer_run_phase_index.
    void run_index(uint64_t index);
    // Keep each phase's photons and queries (bpm_renderer_set_capture), and write the last
    // captured phase to a file (bpm_renderer_write_capture).
    void set_capture(bool on);
    void write_capture(const std::string& path) const;
    // The volume photons and beams of the last captured phase; false when it had none.
    bool write_volume_capture(const std::string& path) const;
    Image image() const;
    BpmRenderStats stats() const;
    // Paths the depth limit cut (bpm_renderer_paths_cut).
    uint64_t paths_cut() const;

private:
    BpmRenderer* handle_ = nullptr;
    uint32_t width_, height_;
};

}  // namespace bpm_host
