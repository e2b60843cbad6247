// bpm-render across processes with MPI (when built with it), and the pieces of a render that
// the single-process and the distributed runs share.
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

// Loads the scene and camera file and creates the renderer for the options.
RenderJob prepare_job(const Options& o);

// Writes the PNG and the PFM; returns the PFM's path.
std::string write_images(const Options& o, const Image& image);

// Whether this process was started by mpirun (Open MPI, or a PMI launcher) in a build with
// MPI; a plain start runs as one process, without MPI.
bool mpi_launched();

// The distributed run: phase indices handed out on demand from a counter on rank 0, frames
// and stats reduced to rank 0, which writes the one image. Returns the exit status.
int run_distributed(const Options& o);

}  // namespace bpm_host
