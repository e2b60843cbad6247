#include "queries.h"

#include <cmath>
#include <stdexcept>

namespace bpm_host {
namespace {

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

}  // namespace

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

}  // namespace bpm_host
