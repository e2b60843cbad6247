// bpm-render: renders an OBJ scene with bpm's photon pipeline, tracing rays with Embree 3.
// Started by mpirun in a build with MPI, it spreads the phases over the ranks (distributed.h).
#include "cli.h"
#include "distributed.h"
#include "job.h"
#include "progress.h"
#include "summary.h"
#include "timing.h"

#include <cstdio>
#include <string>
#include <vector>

namespace bpm_host {
namespace {

// The single-process run: the phases (or phases until the time budget is spent) with the
// progress bar, then the images and the summary.
int run(const Options& o) {
    check_outputs(o);
    RenderJob job = prepare_job(o);
    Renderer& renderer = *job.renderer;

    Progress progress;
    progress.enabled = !o.quiet;
    progress.total = o.phases;
    progress.budget = o.time_seconds;
    if (progress.enabled) renderer.set_phase_progress(&Progress::phase_callback, &progress);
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
    if (const uint64_t cut = renderer.paths_cut(); cut > 0 && !o.quiet) {
        std::fprintf(stderr, "bpm-render: warning: --max-depth cut %llu paths; the image is darker than it should be\n",
                     static_cast<unsigned long long>(cut));
    }
    if (!o.quiet) print_summary(stdout, o, job.scene, job.camera, renderer.stats(), wall, hdr_path);
    return 0;
}

}  // namespace
}  // namespace bpm_host

int main(int argc, char** argv) {
    using namespace bpm_host;
    return run_main("bpm-render", [&] {
        const Options o = parse_args(std::vector<std::string>(argv + 1, argv + argc));
        if (o.help) {
            std::fputs(usage().c_str(), stdout);
            return 0;
        }
        return mpi_launched() ? run_distributed(o) : run(o);
    });
}
