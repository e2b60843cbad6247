// A render of bpm-render: the scene, camera, tracer and renderer that the options ask for, and
// the image files it writes. The single-process run and the MPI driver share these.
#pragma once

#include "cli.h"
#include "embree_tracer.h"
#include "image_io.h"
#include "renderer.h"
#include "scene.h"

#include <memory>
#include <string>

namespace bpm_host {

// A loaded scene with its tracer and renderer (the tracer outlives the renderer).
struct RenderJob {
    Scene scene;
    CameraSpec camera;
    BpmRenderParams params{};
    std::unique_ptr<EmbreeTracer> tracer;
    std::unique_ptr<Renderer> renderer;
};

// Loads the scene and camera file and creates the renderer for the options. The loader's
// warnings go to stderr unless quiet. Throws SceneError for a scene that cannot be used (also
// one without emitters) and BpmError for what bpm refuses (such as a degenerate camera).
RenderJob prepare_job(const Options& o);

// Refuses, before any work, outputs that cannot be written: the PNG and the PFM on the same
// path, a path that is a directory, or a folder that does not exist or is not writable.
// Throws std::runtime_error with one line.
void check_outputs(const Options& o);

// The linear image's path: --hdr, else the output itself when it is an EXR, else the PNG's path
// with its extension replaced by .pfm.
std::string hdr_path_for(const Options& o);

// Writes the PNG (or, for `-o X.exr`, the EXR) and the linear image (an EXR where its path ends
// in .exr, else a PFM); returns the linear image's path.
std::string write_images(const Options& o, const Image& image);

}  // namespace bpm_host
