// The MPI driver of bpm-render (compiled only in a build with MPI; see distributed.h).
#include "distributed.h"

#include "job.h"
#include "summary.h"
#include "timing.h"

#include <mpi.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <sched.h>
#include <unistd.h>

namespace bpm_host {

bool mpi_launched() {
    return std::getenv("OMPI_COMM_WORLD_SIZE") != nullptr || std::getenv("PMI_SIZE") != nullptr ||
           std::getenv("PMIX_RANK") != nullptr;
}

namespace {

// A failure message of fixed size, gathered to rank 0.
constexpr int kMessage = 512;

// Phase indices handed out on demand: one counter in a window on rank 0, advanced atomically
// by every rank (passive target), so fast ranks take more phases and none waits for another.
class PhaseCounter {
public:
    PhaseCounter() {
        MPI_Win_allocate(sizeof(int64_t), sizeof(int64_t), MPI_INFO_NULL, MPI_COMM_WORLD, &base_, &win_);
        int rank = 0;
        MPI_Comm_rank(MPI_COMM_WORLD, &rank);
        if (rank == 0) {
            // A local store into the window, made visible inside an access epoch.
            MPI_Win_lock(MPI_LOCK_EXCLUSIVE, 0, 0, win_);
            *base_ = 0;
            MPI_Win_sync(win_);
            MPI_Win_unlock(0, win_);
        }
        MPI_Barrier(MPI_COMM_WORLD);
    }
    ~PhaseCounter() { MPI_Win_free(&win_); }
    PhaseCounter(const PhaseCounter&) = delete;
    PhaseCounter& operator=(const PhaseCounter&) = delete;

    // The next index (from 0) of the whole run; `kStopped` or more once a rank has failed.
    int64_t take() { return add(1); }

    // Tells every rank to stop taking phases (a rank failed): no one renders on in vain.
    void stop() { add(kStopped); }

    static constexpr int64_t kStopped = int64_t(1) << 60;

private:
    int64_t add(int64_t n) {
        int64_t got = 0;
        MPI_Win_lock(MPI_LOCK_SHARED, 0, 0, win_);
        MPI_Fetch_and_op(&n, &got, MPI_INT64_T, 0, 0, MPI_SUM, win_);
        MPI_Win_unlock(0, win_);
        return got;
    }

    int64_t* base_ = nullptr;
    MPI_Win win_ = MPI_WIN_NULL;
};

struct RankResult {
    double phases = 0.0;
    double seconds = 0.0;  // this rank's rendering time
    std::vector<double> sum;  // the sum of its frames, per pixel channel
    BpmRenderStats stats{};
    bool failed = false;
    char message[kMessage] = {};
};

void fail_with(RankResult& r, const std::string& what) {
    r.failed = true;
    std::snprintf(r.message, sizeof r.message, "%s", what.c_str());
}

int distributed(const Options& given) {
    int rank = 0, size = 1;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    // Threads per rank: this machine's cores shared among the ranks placed on it.
    MPI_Comm local;
    MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, rank, MPI_INFO_NULL, &local);
    int local_size = 1;
    MPI_Comm_size(local, &local_size);
    MPI_Comm_free(&local);
    Options o = given;
    if (o.threads == 0) {
        // Never more threads than the cores this rank may run on: mpirun binds ranks to cores
        // by default (one core each when there are at most two), and oversubscribing a core
        // only costs.
        const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
        cpu_set_t set;
        CPU_ZERO(&set);
        const unsigned allowed = sched_getaffinity(0, sizeof set, &set) == 0 ? unsigned(CPU_COUNT(&set)) : cores;
        o.threads = std::max(1u, std::min(allowed, cores / unsigned(local_size)));
    }
    if (rank != 0) o.quiet = true;

    RankResult r;
    uint32_t width = 0, height = 0;
    std::unique_ptr<RenderJob> job;
    PhaseCounter counter;
    auto t0 = Clock::now();
    try {
        if (rank == 0) check_outputs(o);
        job = std::make_unique<RenderJob>(prepare_job(o));
        width = job->camera.width;
        height = job->camera.height;
        t0 = Clock::now();
        uint64_t done = 0;
        for (;;) {
            // A time budget: every rank renders at least one phase, then until the time is up.
            if (o.phases == 0 && done > 0 && seconds_since(t0) >= o.time_seconds) break;
            const int64_t k = counter.take();
            if (k >= PhaseCounter::kStopped) break;  // another rank failed
            if (o.phases > 0 && k >= int64_t(o.phases)) break;
            job->renderer->run_index(uint64_t(k) + 1);
            ++done;
            if (rank == 0 && !o.quiet && isatty(2)) {
                std::fprintf(stderr, "\r%lld phases taken, %.1f s   ", (long long)(k + 1), seconds_since(t0));
            }
        }
        r.seconds = seconds_since(t0);
        r.stats = job->renderer->stats();
        r.phases = double(r.stats.phases);
        const Image mean = job->renderer->image();
        r.sum.resize(mean.rgb.size());
        for (size_t i = 0; i < mean.rgb.size(); ++i) r.sum[i] = double(mean.rgb[i]) * r.phases;
    } catch (const std::exception& e) {
        fail_with(r, e.what());
        counter.stop();
    }
    if (rank == 0 && !o.quiet && isatty(2)) std::fputc('\n', stderr);

    // Any failure fails the run, with a line per failed rank; no image is written.
    int any_failed = r.failed ? 1 : 0, failed_somewhere = 0;
    MPI_Allreduce(&any_failed, &failed_somewhere, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
    if (failed_somewhere) {
        std::vector<char> messages(rank == 0 ? size_t(size) * kMessage : 0);
        MPI_Gather(r.message, kMessage, MPI_CHAR, messages.data(), kMessage, MPI_CHAR, 0, MPI_COMM_WORLD);
        if (rank == 0) {
            for (int k = 0; k < size; ++k) {
                const char* m = &messages[size_t(k) * kMessage];
                if (m[0] != '\0') std::fprintf(stderr, "bpm-render: rank %d of %d: %s\n", k, size, m);
            }
        }
        return 1;
    }

    // Every rank's image must have the same size (MPMD runs may give ranks other arguments).
    long long size_range[2] = {(long long)r.sum.size(), -(long long)r.sum.size()}, all_range[2] = {0, 0};
    MPI_Allreduce(size_range, all_range, 2, MPI_LONG_LONG, MPI_MAX, MPI_COMM_WORLD);
    if (all_range[0] != -all_range[1]) {
        if (rank == 0) {
            std::fprintf(stderr, "bpm-render: the ranks' images differ in size (from %lld to %lld floats): give every rank the same --width and --height\n",
                         -all_range[1], all_range[0]);
        }
        return 1;
    }

    // The frames' sums and the stats, reduced to rank 0.
    const auto tr = Clock::now();
    std::vector<double> total(rank == 0 ? r.sum.size() : 0);
    MPI_Reduce(r.sum.data(), total.data(), int(r.sum.size()), MPI_DOUBLE, MPI_SUM, 0, MPI_COMM_WORLD);
    double counts[2] = {r.phases, double(r.stats.volume_photons)};
    double all_counts[2] = {0, 0};
    MPI_Reduce(counts, all_counts, 2, MPI_DOUBLE, MPI_SUM, 0, MPI_COMM_WORLD);
    const StageSeconds stage = stage_seconds(r.stats);
    StageSeconds all_stage{};
    MPI_Reduce(stage.data(), all_stage.data(), kStageCount, MPI_DOUBLE, MPI_SUM, 0, MPI_COMM_WORLD);
    const double mine[2] = {r.phases, r.seconds};
    std::vector<double> per_rank(rank == 0 ? 2 * size_t(size) : 0);
    MPI_Gather(mine, 2, MPI_DOUBLE, per_rank.data(), 2, MPI_DOUBLE, 0, MPI_COMM_WORLD);
    const double reduce_seconds = seconds_since(tr);
    if (rank != 0) return 0;

    const double phases = all_counts[0];
    Image image;
    image.width = width;
    image.height = height;
    image.rgb.resize(total.size());
    for (size_t i = 0; i < total.size(); ++i) image.rgb[i] = float(total[i] / std::max(phases, 1.0));
    const std::string hdr = write_images(o, image);
    if (!o.quiet) {
        DistributedSummary d;
        d.triangles = job->scene.mesh.triangle_count();
        d.width = width;
        d.height = height;
        d.hdr_path = hdr;
        d.ranks = size;
        d.threads = o.threads;
        d.local_ranks = local_size;
        d.phases = phases;
        d.wall = seconds_since(t0);
        for (int k = 0; k < size; ++k) {
            d.rank_phases.push_back(per_rank[2 * size_t(k)]);
            d.rank_seconds.push_back(per_rank[2 * size_t(k) + 1]);
        }
        d.reduce_seconds = reduce_seconds;
        d.floats = total.size();
        d.stages = all_stage;
        print_distributed_summary(stdout, o, d);
    }
    return 0;
}

}  // namespace

int run_distributed(const Options& o) {
    int provided = 0;
    if (MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided) != MPI_SUCCESS) {
        std::fprintf(stderr, "bpm-render: MPI_Init failed\n");
        return 1;
    }
    int status = 1;
    try {
        status = distributed(o);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bpm-render: %s\n", e.what());
    }
    MPI_Finalize();
    return status;
}

}  // namespace bpm_host
