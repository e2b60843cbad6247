// bpm-render across processes with MPI. distributed.cpp is the driver (built with MPI);
// no_mpi.cpp stands in for it in a build without MPI. bpm-render links one of the two.
#pragma once

#include "cli.h"

namespace bpm_host {

// Whether this process was started by mpirun (Open MPI, or a PMI launcher) in a build with
// MPI; a plain start runs as one process, without MPI.
bool mpi_launched();

// The distributed run: phase indices handed out on demand from a counter on rank 0, frames
// and stats reduced to rank 0, which writes the one image. Returns the exit status.
int run_distributed(const Options& o);

}  // namespace bpm_host
