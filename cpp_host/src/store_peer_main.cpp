// bpm-store-peer: our photon stores against Embree 3 on real photon sets. It reads captures
// (one phase's camera photons, light hits and light path segments, from bpm-bench or
// bpm_renderer_write_capture), answers the same queries with every store kind and with Embree
// over the same spheres (user geometry; rtcPointQuery with radius 0 testing d^2 <= r^2 for the
// light hits; rtcIntersect1 with a callback that records and rejects every sphere the segment
// meets), checks that all answers are equal, and prints single-threaded queries per second.
#include "bpm.h"
#include "cli.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;

struct Capture {
    std::vector<float> centers;   // 3 per photon
    std::vector<float> radii;     // 1 per photon
    std::vector<float> points;    // 3 per light hit
    std::vector<BpmSegment> segments;

    size_t photons() const { return radii.size(); }
};

Capture read_capture(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path + ": cannot open");
    char magic[8];
    uint64_t n[3];
    in.read(magic, 8);
    in.read(reinterpret_cast<char*>(n), sizeof n);
    if (!in || std::memcmp(magic, "BPMCAPT1", 8) != 0) throw std::runtime_error(path + ": not a bpm capture");
    if (n[0] > (1ull << 28) || n[1] > (1ull << 30) || n[2] > (1ull << 30)) throw std::runtime_error(path + ": too large");
    Capture c;
    std::vector<float> photons(4 * n[0]), segments(8 * n[2]);
    c.points.resize(3 * n[1]);
    in.read(reinterpret_cast<char*>(photons.data()), std::streamsize(photons.size() * 4));
    in.read(reinterpret_cast<char*>(c.points.data()), std::streamsize(c.points.size() * 4));
    in.read(reinterpret_cast<char*>(segments.data()), std::streamsize(segments.size() * 4));
    if (!in) throw std::runtime_error(path + ": truncated");
    for (size_t k = 0; k < n[0]; ++k) {
        c.centers.insert(c.centers.end(), &photons[4 * k], &photons[4 * k + 3]);
        c.radii.push_back(photons[4 * k + 3]);
    }
    for (size_t k = 0; k < n[2]; ++k) {
        const float* s = &segments[8 * k];
        BpmSegment seg{};
        std::copy(s, s + 3, seg.origin);
        std::copy(s + 3, s + 6, seg.dir);
        seg.tmin = s[6];
        seg.tmax = s[7];
        c.segments.push_back(seg);
    }
    return c;
}

// Answers as sorted id lists per query, in CSR form.
struct Answers {
    std::vector<size_t> offsets{0};
    std::vector<uint32_t> ids;

    void close_query(size_t from) {
        std::sort(ids.begin() + std::ptrdiff_t(from), ids.end());
        offsets.push_back(ids.size());
    }
    bool operator==(const Answers& o) const { return offsets == o.offsets && ids == o.ids; }
};

// bpm's membership tests, in the same operations (see src/geom.rs): f32 for points, f64 closest
// approach then the entry root for segments.
bool point_in_ball(const float* p, const float* c, float r) {
    const float dx = p[0] - c[0], dy = p[1] - c[1], dz = p[2] - c[2];
    return dx * dx + dy * dy + dz * dz <= r * r;
}

bool segment_meets_ball(const BpmSegment& s, const float* cf, float r) {
    const double r2 = double(r * r);
    const double oc[3] = {double(s.origin[0]) - cf[0], double(s.origin[1]) - cf[1], double(s.origin[2]) - cf[2]};
    const double d[3] = {s.dir[0], s.dir[1], s.dir[2]};
    const double tmin = s.tmin, tmax = s.tmax;
    double q0[3] = {oc[0] + d[0] * tmin, oc[1] + d[1] * tmin, oc[2] + d[2] * tmin};
    if (q0[0] * q0[0] + q0[1] * q0[1] + q0[2] * q0[2] <= r2) return true;
    const double a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    if (a == 0.0) return false;
    const double tc = -(d[0] * oc[0] + d[1] * oc[1] + d[2] * oc[2]) / a;
    const double q[3] = {oc[0] + d[0] * tc, oc[1] + d[1] * tc, oc[2] + d[2] * tc};
    const double h2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
    if (h2 > r2) return false;
    const double te = tc - std::sqrt((r2 - h2) / a);
    return te >= tmin && te <= tmax;
}

// --- Embree over the same spheres -----------------------------------------------------------

struct EmbreeSpheres {
    const Capture* cap;
    RTCDevice device = nullptr;
    RTCScene scene = nullptr;
};

// Per-query context: Embree passes our extended context to the intersect callback.
struct SegmentContext {
    RTCIntersectContext base;
    const BpmSegment* segment;
    std::vector<uint32_t>* out;
    const Capture* cap;
};

struct PointContext {
    const float* point;
    std::vector<uint32_t>* out;
    const Capture* cap;
};

void sphere_bounds(const RTCBoundsFunctionArguments* args) {
    const auto* cap = static_cast<const Capture*>(args->geometryUserPtr);
    const float* c = &cap->centers[3 * args->primID];
    const float r = cap->radii[args->primID];
    // One ulp outwards beyond c +- r, so that f32 rounding never cuts a sphere's surface off.
    args->bounds_o->lower_x = std::nextafter(c[0] - r, -INFINITY);
    args->bounds_o->lower_y = std::nextafter(c[1] - r, -INFINITY);
    args->bounds_o->lower_z = std::nextafter(c[2] - r, -INFINITY);
    args->bounds_o->upper_x = std::nextafter(c[0] + r, INFINITY);
    args->bounds_o->upper_y = std::nextafter(c[1] + r, INFINITY);
    args->bounds_o->upper_z = std::nextafter(c[2] + r, INFINITY);
}

void sphere_intersect(const RTCIntersectFunctionNArguments* args) {
    if (!args->valid[0]) return;
    const auto* ctx = reinterpret_cast<const SegmentContext*>(args->context);
    const float* c = &ctx->cap->centers[3 * args->primID];
    // Record and reject: the ray's tfar stays, so every sphere on the segment is visited.
    if (segment_meets_ball(*ctx->segment, c, ctx->cap->radii[args->primID])) ctx->out->push_back(args->primID);
}

void sphere_occluded(const RTCOccludedFunctionNArguments*) {}

bool point_query(RTCPointQueryFunctionArguments* args) {
    const auto* ctx = static_cast<const PointContext*>(args->userPtr);
    const float* c = &ctx->cap->centers[3 * args->primID];
    if (point_in_ball(ctx->point, c, ctx->cap->radii[args->primID])) ctx->out->push_back(args->primID);
    return false;  // the query radius stays 0
}

EmbreeSpheres build_embree(const Capture& cap) {
    EmbreeSpheres e;
    e.cap = &cap;
    e.device = rtcNewDevice("threads=1");
    e.scene = rtcNewScene(e.device);
    rtcSetSceneBuildQuality(e.scene, RTC_BUILD_QUALITY_HIGH);
    RTCGeometry g = rtcNewGeometry(e.device, RTC_GEOMETRY_TYPE_USER);
    rtcSetGeometryUserPrimitiveCount(g, unsigned(cap.photons()));
    rtcSetGeometryUserData(g, const_cast<Capture*>(&cap));
    rtcSetGeometryBoundsFunction(g, sphere_bounds, const_cast<Capture*>(&cap));
    rtcSetGeometryIntersectFunction(g, sphere_intersect);
    rtcSetGeometryOccludedFunction(g, sphere_occluded);
    rtcCommitGeometry(g);
    rtcAttachGeometry(e.scene, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(e.scene);
    if (rtcGetDeviceError(e.device) != RTC_ERROR_NONE) throw std::runtime_error("Embree: building the spheres failed");
    return e;
}

Answers embree_points(const EmbreeSpheres& e, const Capture& cap) {
    Answers a;
    a.ids.reserve(cap.points.size() * 4);
    for (size_t q = 0; q < cap.points.size() / 3; ++q) {
        const size_t from = a.ids.size();
        PointContext ctx{&cap.points[3 * q], &a.ids, &cap};
        RTCPointQuery query;
        query.x = cap.points[3 * q];
        query.y = cap.points[3 * q + 1];
        query.z = cap.points[3 * q + 2];
        query.time = 0.0f;
        query.radius = 0.0f;
        RTCPointQueryContext pq;
        rtcInitPointQueryContext(&pq);
        rtcPointQuery(e.scene, &query, &pq, point_query, &ctx);
        a.close_query(from);
    }
    return a;
}

Answers embree_segments(const EmbreeSpheres& e, const Capture& cap) {
    Answers a;
    for (const BpmSegment& s : cap.segments) {
        const size_t from = a.ids.size();
        SegmentContext ctx;
        rtcInitIntersectContext(&ctx.base);
        ctx.segment = &s;
        ctx.out = &a.ids;
        ctx.cap = &cap;
        RTCRayHit rh;
        rh.ray.org_x = s.origin[0];
        rh.ray.org_y = s.origin[1];
        rh.ray.org_z = s.origin[2];
        rh.ray.dir_x = s.dir[0];
        rh.ray.dir_y = s.dir[1];
        rh.ray.dir_z = s.dir[2];
        rh.ray.tnear = s.tmin;
        rh.ray.tfar = s.tmax;
        rh.ray.time = 0.0f;
        rh.ray.mask = 0xFFFFFFFFu;
        rh.ray.id = 0;
        rh.ray.flags = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(e.scene, &ctx.base, &rh);
        a.close_query(from);
    }
    return a;
}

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

// --- bpm's stores ---------------------------------------------------------------------------

// A batch call's output (ids in offset ranges, in no order) as sorted per-query sets.
Answers sorted_answers(const std::vector<uint32_t>& ids, const std::vector<size_t>& offsets, size_t n) {
    Answers a;
    for (size_t q = 0; q < n; ++q) {
        const size_t from = a.ids.size();
        a.ids.insert(a.ids.end(), ids.begin() + std::ptrdiff_t(offsets[q]), ids.begin() + std::ptrdiff_t(offsets[q + 1]));
        a.close_query(from);
    }
    return a;
}

BpmStore* build_bpm(uint32_t kind, const Capture& cap) {
    BpmStoreParams params;
    bpm_store_params_default(kind, &params);
    params.threads = 1;
    BpmStore* s = nullptr;
    BpmStatus st = bpm_store_build(cap.centers.data(), 12, cap.radii.data(), 4, cap.photons(), &params, &s);
    if (st != BPM_OK) throw std::runtime_error(std::string("bpm_store_build: ") + bpm_last_error_message());
    return s;
}

Answers bpm_points(const BpmStore* s, const Capture& cap, std::vector<uint32_t>& ids, std::vector<size_t>& offsets) {
    const size_t n = cap.points.size() / 3;
    offsets.resize(n + 1);
    size_t total = 0;
    BpmStatus st = bpm_store_query_points(s, cap.points.data(), 12, n, offsets.data(), ids.data(), ids.size(), &total);
    if (st == BPM_ERROR_BUFFER_TOO_SMALL) {
        ids.resize(total);
        st = bpm_store_query_points(s, cap.points.data(), 12, n, offsets.data(), ids.data(), ids.size(), &total);
    }
    if (st != BPM_OK) throw std::runtime_error(std::string("bpm_store_query_points: ") + bpm_last_error_message());
    return sorted_answers(ids, offsets, n);
}

Answers bpm_segments(const BpmStore* s, const Capture& cap, std::vector<uint32_t>& ids, std::vector<float>& ts,
                     std::vector<size_t>& offsets) {
    const size_t n = cap.segments.size();
    offsets.resize(n + 1);
    ts.resize(ids.size());  // one capacity for both buffers
    size_t total = 0;
    BpmStatus st = bpm_store_query_segments(s, cap.segments.data(), n, offsets.data(), ids.data(), ts.data(), ids.size(),
                                            &total);
    if (st == BPM_ERROR_BUFFER_TOO_SMALL) {
        ids.resize(total);
        ts.resize(total);
        st = bpm_store_query_segments(s, cap.segments.data(), n, offsets.data(), ids.data(), ts.data(), ids.size(),
                                      &total);
    }
    if (st != BPM_OK) throw std::runtime_error(std::string("bpm_store_query_segments: ") + bpm_last_error_message());
    return sorted_answers(ids, offsets, n);
}

// The best of `reps` timed calls of f (the machine is shared: the fastest run is the least disturbed).
template <typename F>
double best_seconds(int reps, F f) {
    double best = INFINITY;
    for (int r = 0; r < reps; ++r) {
        const auto t0 = Clock::now();
        f();
        best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
    }
    return best;
}

struct Row {
    std::string name;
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
                        "and prints single-threaded queries per second (best of N runs, default 3).\n");
            return 0;
        } else if (!a.empty() && a[0] == '-') {
            throw bpm_host::UsageError("unknown option '" + a + "' (see --help)");
        } else {
            files.push_back(a);
        }
    }
    if (files.empty()) throw bpm_host::UsageError("no capture files given (see --help)");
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

        std::vector<Row> rows;
        for (uint32_t kind : {BPM_STORE_HASH_TREE, BPM_STORE_KD_TREE, BPM_STORE_HASHED_GRID}) {
            Row row;
            row.name = bpm_host::store_name(kind);
            BpmStore* s = nullptr;
            row.build = best_seconds(reps, [&] {
                bpm_store_release(s);
                s = build_bpm(kind, cap);
            });
            row.points_equal = bpm_points(s, cap, ids, offsets) == want_points;
            row.segments_equal = bpm_segments(s, cap, ids, ts, offsets) == want_segments;
            // Timed: the batch calls alone, into buffers already large enough.
            size_t total = 0;
            offsets.resize(std::max(np, ns) + 1);
            ts.resize(ids.size());
            row.point_s = best_seconds(reps, [&] {
                bpm_store_query_points(s, cap.points.data(), 12, np, offsets.data(), ids.data(), ids.size(), &total);
            });
            row.segment_s = best_seconds(reps, [&] {
                bpm_store_query_segments(s, cap.segments.data(), ns, offsets.data(), ids.data(), ts.data(), ids.size(),
                                         &total);
            });
            bpm_store_release(s);
            rows.push_back(row);
        }
        {
            Row row;
            row.name = "embree";
            EmbreeSpheres e;
            row.build = best_seconds(reps, [&] {
                if (e.scene) {
                    rtcReleaseScene(e.scene);
                    rtcReleaseDevice(e.device);
                }
                e = build_embree(cap);
            });
            row.points_equal = embree_points(e, cap) == want_points;
            row.segments_equal = embree_segments(e, cap) == want_segments;
            row.point_s = best_seconds(reps, [&] { embree_points(e, cap); });
            row.segment_s = best_seconds(reps, [&] { embree_segments(e, cap); });
            rtcReleaseScene(e.scene);
            rtcReleaseDevice(e.device);
            rows.push_back(row);
        }
        std::printf("%-12s %10s %14s %10s %14s %10s %8s\n", "store", "build ms", "points q/s", "ht / this",
                    "segments q/s", "ht / this", "equal");
        const Row& ht = rows[0];
        auto rate = [](size_t n, double s) { return n > 0 && s > 0.0 ? double(n) / s : 0.0; };
        auto ratio = [](size_t n, double s, double ht_s) { return n > 0 && ht_s > 0.0 ? s / ht_s : 0.0; };
        for (const Row& r : rows) {
            const bool equal = r.points_equal && r.segments_equal;
            all_equal &= equal;
            std::printf("%-12s %10.2f %14.0f %9.2fx %14.0f %9.2fx %8s\n", r.name.c_str(), 1e3 * r.build,
                        rate(np, r.point_s), ratio(np, r.point_s, ht.point_s), rate(ns, r.segment_s),
                        ratio(ns, r.segment_s, ht.segment_s), equal ? "yes" : "NO");
        }
    }
    std::printf("\nSingle-threaded, best of %d runs; 'ht / this' is the hash tree's rate over this row's. 'equal':\n"
                "every query's set equals the reference's. The queries of bpm go through its batch calls,\n"
                "Embree's through rtcPointQuery and rtcIntersect1 per query.\n",
                reps);
    return all_equal ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        return run(argc, argv);
    } catch (const bpm_host::UsageError& e) {
        std::fprintf(stderr, "bpm-store-peer: %s\n", e.what());
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bpm-store-peer: %s\n", e.what());
        return 1;
    }
}
