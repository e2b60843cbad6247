// bpm-store-peer: our photon stores against Embree 3 on real photon sets. It reads captures
// (one phase's camera photons, light hits and light path segments, from bpm-bench or
// bpm_renderer_write_capture), answers the same queries with every store kind and with Embree
// over the same spheres (user geometry; rtcPointQuery with radius 0 testing d^2 <= r^2 for the
// light hits; rtcIntersect1 with a callback that records and rejects every sphere the segment
// meets), checks that all answers are equal, and prints single-threaded queries per second.
#include "capture.h"
#include "cli.h"
#include "queries.h"
#include "timing.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace bpm_host {
namespace {

// The same photons with every `step`-th query of each kind, at most `max_queries` of each.
Capture sample_of(const Capture& cap, size_t max_queries) {
    Capture s;
    s.centers = cap.centers;
    s.radii = cap.radii;
    const size_t np = cap.points.size() / 3, ns = cap.segments.size();
    const size_t pstep = std::max<size_t>(1, np / max_queries), sstep = std::max<size_t>(1, ns / max_queries);
    for (size_t q = 0; q < np; q += pstep) {
        s.points.insert(s.points.end(), cap.points.data() + 3 * q, cap.points.data() + 3 * q + 3);
    }
    for (size_t q = 0; q < ns; q += sstep) s.segments.push_back(cap.segments[q]);
    return s;
}

// The best of `reps` timed calls of f (the machine is shared: the fastest run is the least disturbed).
template <typename F>
double best_seconds(int reps, F f) {
    double best = INFINITY;
    for (int r = 0; r < reps; ++r) {
        const auto t0 = Clock::now();
        f();
        best = std::min(best, seconds_since(t0));
    }
    return best;
}

struct Row {
    std::string name;
    uint32_t kind = UINT32_MAX;  // a BPM_STORE_* kind; none for Embree
    BpmStore* store = nullptr;   // null for Embree
    double build = 0.0, point_s = 0.0, segment_s = 0.0;
    bool points_equal = true, segments_equal = true;
};

int run(int argc, char** argv) {
    int reps = 3;
    std::vector<std::string> files;
    for (int i = 1; i < argc; ++i) {
        std::string a = argv[i];
        if (a == "--reps" && i + 1 < argc) {
            reps = std::max(1, std::atoi(argv[++i]));
        } else if (a == "-h" || a == "--help") {
            std::printf("usage: bpm-store-peer [--reps N] CAPTURE...\n"
                        "Answers each capture's light hits (point queries) and light path segments with bpm's\n"
                        "hash tree, kd-tree and hashed grid and with Embree 3, checks that the answers are equal,\n"
                        "and prints single-threaded queries per second (best of N rounds, each timing every store in\n"
                        "turn; default 3).\n");
            return 0;
        } else if (!a.empty() && a[0] == '-') {
            throw UsageError("unknown option '" + a + "' (see --help)");
        } else {
            files.push_back(a);
        }
    }
    if (files.empty()) throw UsageError("no capture files given (see --help)");
    bool all_equal = true;
    for (const std::string& file : files) {
        Capture cap = read_capture(file);
        const size_t np = cap.points.size() / 3, ns = cap.segments.size();
        std::printf("\n%s: %zu photons, %zu point queries (light hits), %zu segment queries (light path segments)\n",
                    file.c_str(), cap.photons(), np, ns);
        std::vector<uint32_t> ids(1 << 20);
        std::vector<float> ts(1 << 20);
        std::vector<size_t> offsets;

        // The reference: brute force on a sample of the queries (it is O(photons) per query), and
        // the kd-tree, checked against that sample, for all of them.
        const Capture sample = sample_of(cap, 2000);
        BpmStore* brute = build_bpm(BPM_STORE_BRUTE_FORCE, sample);
        const Answers sample_points = bpm_points(brute, sample, ids, offsets);
        const Answers sample_segments = bpm_segments(brute, sample, ids, ts, offsets);
        bpm_store_release(brute);
        BpmStore* kd = build_bpm(BPM_STORE_KD_TREE, sample);
        const bool kd_ok = bpm_points(kd, sample, ids, offsets) == sample_points &&
                           bpm_segments(kd, sample, ids, ts, offsets) == sample_segments;
        bpm_store_release(kd);
        kd = build_bpm(BPM_STORE_KD_TREE, cap);
        const Answers want_points = bpm_points(kd, cap, ids, offsets);
        const Answers want_segments = bpm_segments(kd, cap, ids, ts, offsets);
        bpm_store_release(kd);
        std::printf("reference: the kd-tree, which equals brute force on a sample of 2000 queries of each kind: %s\n",
                    kd_ok ? "yes" : "NO");
        all_equal &= kd_ok;

        // Every store built (best of `reps` builds each) and checked first; then their queries are
        // timed in `reps` rounds, each round timing every store in turn, so that a slow spell of
        // the shared machine falls on all of them alike rather than on one store's runs.
        std::vector<Row> rows;
        for (uint32_t kind : {BPM_STORE_HASH_TREE, BPM_STORE_KD_TREE, BPM_STORE_HASHED_GRID}) {
            Row row;
            row.name = store_name(kind);
            row.kind = kind;
            BpmStore* s = nullptr;
            row.build = best_seconds(reps, [&] {
                bpm_store_release(s);
                s = build_bpm(kind, cap);
            });
            row.points_equal = bpm_points(s, cap, ids, offsets) == want_points;
            row.segments_equal = bpm_segments(s, cap, ids, ts, offsets) == want_segments;
            row.store = s;
            rows.push_back(row);
        }
        Row embree_row;
        embree_row.name = "embree";
        EmbreeSpheres e;
        embree_row.build = best_seconds(reps, [&] {
            if (e.scene) {
                rtcReleaseScene(e.scene);
                rtcReleaseDevice(e.device);
            }
            e = build_embree(cap);
        });
        // The hash tree built for one kind of query, as the renderer builds its stores (the
        // surface photons for points, the volume photons for segments): best of `reps` builds,
        // and the answers to that kind checked.
        double build_for[2] = {0.0, 0.0};
        bool built_for_equal = true;
        const uint32_t one_kind[2] = {BPM_QUERIES_POINTS, BPM_QUERIES_SEGMENTS};
        for (int q = 0; q < 2; ++q) {
            BpmStore* s = nullptr;
            build_for[q] = best_seconds(reps, [&] {
                bpm_store_release(s);
                s = build_bpm(BPM_STORE_HASH_TREE, cap, one_kind[q]);
            });
            built_for_equal &= q == 0 ? bpm_points(s, cap, ids, offsets) == want_points
                                      : bpm_segments(s, cap, ids, ts, offsets) == want_segments;
            bpm_store_release(s);
        }
        embree_row.points_equal = embree_points(e, cap) == want_points;
        embree_row.segments_equal = embree_segments(e, cap) == want_segments;
        rows.push_back(embree_row);
        // Timed: bpm's batch calls alone, into buffers already large enough.
        size_t total = 0;
        offsets.resize(std::max(np, ns) + 1);
        ts.resize(ids.size());
        for (Row& r : rows) r.point_s = r.segment_s = INFINITY;
        for (int round = 0; round < reps; ++round) {
            for (Row& row : rows) {
                const bool is_embree = row.store == nullptr;
                row.point_s = std::min(row.point_s, best_seconds(1, [&] {
                    if (is_embree) {
                        embree_points(e, cap);
                    } else {
                        bpm_store_query_points(row.store, cap.points.data(), 12, np, offsets.data(), ids.data(),
                                               ids.size(), &total);
                    }
                }));
                row.segment_s = std::min(row.segment_s, best_seconds(1, [&] {
                    if (is_embree) {
                        embree_segments(e, cap);
                    } else {
                        bpm_store_query_segments(row.store, cap.segments.data(), ns, offsets.data(), ids.data(),
                                                 ts.data(), ids.size(), &total);
                    }
                }));
            }
        }
        for (Row& r : rows) bpm_store_release(r.store);
        rtcReleaseScene(e.scene);
        rtcReleaseDevice(e.device);
        std::printf("%-12s %10s %14s %10s %14s %10s %8s\n", "store", "build ms", "points q/s", "ht / this",
                    "segments q/s", "ht / this", "equal");
        // Every kind in the list above has its row.
        auto row_of = [&](uint32_t kind) -> const Row& {
            const auto it = std::find_if(rows.begin(), rows.end(), [&](const Row& r) { return r.kind == kind; });
            if (it == rows.end()) std::abort();
            return *it;
        };
        const Row& ht = row_of(BPM_STORE_HASH_TREE);
        auto rate = [](size_t n, double s) { return n > 0 && s > 0.0 ? double(n) / s : 0.0; };
        auto ratio = [](size_t n, double s, double ht_s) { return n > 0 && ht_s > 0.0 ? s / ht_s : 0.0; };
        for (const Row& r : rows) {
            const bool equal = r.points_equal && r.segments_equal;
            all_equal &= equal;
            std::printf("%-12s %10.2f %14.0f %9.2fx %14.0f %9.2fx %8s\n", r.name.c_str(), 1e3 * r.build,
                        rate(np, r.point_s), ratio(np, r.point_s, ht.point_s), rate(ns, r.segment_s),
                        ratio(ns, r.segment_s, ht.segment_s), equal ? "yes" : "NO");
        }
        all_equal &= built_for_equal;
        const double kd_build = row_of(BPM_STORE_KD_TREE).build;
        std::printf("hash-tree built for points only %.2f ms (%.2fx the full build, %.2fx the kd-tree's), for segments "
                    "only %.2f ms (%.2fx, %.2fx); their answers equal: %s\n",
                    1e3 * build_for[0], build_for[0] / ht.build, build_for[0] / kd_build, 1e3 * build_for[1],
                    build_for[1] / ht.build, build_for[1] / kd_build, built_for_equal ? "yes" : "NO");
    }
    std::printf("\nSingle-threaded, best of %d rounds, each timing every store in turn; 'ht / this' is the hash\n"
                "tree's rate over this row's. 'equal':\n"
                "every query's set equals the reference's. The build column is bpm_store_build_for with both\n"
                "query kinds; the line under each table, with one. The queries of bpm go through its batch calls,\n"
                "Embree's through rtcPointQuery and rtcIntersect1 per query.\n",
                reps);
    return all_equal ? 0 : 1;
}

}  // namespace
}  // namespace bpm_host

int main(int argc, char** argv) {
    return bpm_host::run_main("bpm-store-peer", [&] { return bpm_host::run(argc, argv); });
}
