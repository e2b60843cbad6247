// The stand-in for the MPI driver in a build without MPI: bpm-render always runs as one process.
#include "distributed.h"

#include <cstdio>

namespace bpm_host {

bool mpi_launched() { return false; }

int run_distributed(const Options&) {
    std::fprintf(stderr, "bpm-render: this build has no MPI\n");
    return 1;
}

}  // namespace bpm_host
