#include "embree_tracer.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

namespace bpm_host {
namespace {

// Rays go to Embree in chunks of this many: the per-thread scratch stays in cache.
constexpr size_t kChunk = 256;

// Status a callback returns when it cannot answer (bpm stops the phase with
// BPM_ERROR_CALLBACK_FAILED and keeps this value out of the image).
constexpr int kCallbackFailed = 1;

void throw_device_error(RTCDevice device, const char* what) {
    RTCError e = rtcGetDeviceError(device);
    throw std::runtime_error(std::string("Embree: ") + what + " failed (error " + std::to_string(e) + ")");
}

RTCRay to_rtc(const BpmRay& r) {
    RTCRay out;
    out.org_x = r.origin[0];
    out.org_y = r.origin[1];
    out.org_z = r.origin[2];
    out.tnear = r.tmin;
    out.dir_x = r.dir[0];
    out.dir_y = r.dir[1];
    out.dir_z = r.dir[2];
    out.time = 0.0f;
    out.tfar = r.tmax;
    out.mask = 0xFFFFFFFFu;
    out.id = 0;
    out.flags = 0;
    return out;
}

}  // namespace

EmbreeTracer::EmbreeTracer(const Mesh& mesh, const SurfaceTextures* textures)
    : positions_(mesh.positions),
      indices_(mesh.indices),
      corner_normals_(mesh.corner_normals),
      materials_(mesh.materials),
      smooth_(mesh.has_vertex_normals) {
    const size_t tris = mesh.triangle_count();
    if (materials_.size() != tris || corner_normals_.size() != 9 * tris ||
        (!mesh.corner_uvs.empty() && mesh.corner_uvs.size() != 6 * tris)) {
        throw std::runtime_error("EmbreeTracer: the mesh's per-triangle arrays disagree in length");
    }
    if (textures && !textures->empty() && !mesh.corner_uvs.empty()) {
        textures_ = *textures;
        corner_uvs_ = mesh.corner_uvs;
    }
    if (tris > std::numeric_limits<unsigned>::max() / 3) throw std::runtime_error("EmbreeTracer: too many triangles");
    face_normals_.resize(3 * tris);
    for (size_t t = 0; t < tris; ++t) {
        const float* v[3];
        for (int k = 0; k < 3; ++k) v[k] = &positions_[3 * indices_[3 * t + k]];
        float e1[3], e2[3];
        for (int a = 0; a < 3; ++a) {
            e1[a] = v[1][a] - v[0][a];
            e2[a] = v[2][a] - v[0][a];
        }
        float n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
        float len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (std::isfinite(len) && len > 0.0f) {
            for (int a = 0; a < 3; ++a) face_normals_[3 * t + a] = n[a] / len;
        } else {
            // Large triangles (vertices at 1e10) overflow float's squared length: in double.
            double d[3], l2 = 0.0;
            for (int a = 0; a < 3; ++a) {
                const int b = (a + 1) % 3, c = (a + 2) % 3;
                d[a] = double(e1[b]) * e2[c] - double(e1[c]) * e2[b];
                l2 += d[a] * d[a];
            }
            const double l = std::sqrt(l2);
            for (int a = 0; a < 3; ++a) face_normals_[3 * t + a] = l > 0.0 ? static_cast<float>(d[a] / l) : 0.0f;
        }
    }

    // An Embree device configuration from the environment (for instance "isa=avx2"), or its
    // defaults. The ISA Embree picks decides the last bits of hit distances, so the tests that
    // compare images with recorded ones pin it.
    device_ = rtcNewDevice(std::getenv("BPM_EMBREE_CONFIG"));
    if (!device_) throw std::runtime_error("Embree: rtcNewDevice failed");
    scene_ = rtcNewScene(device_);
    if (!scene_) {
        rtcReleaseDevice(device_);
        throw std::runtime_error("Embree: rtcNewScene failed");
    }
    try {
        rtcSetSceneFlags(scene_, RTC_SCENE_FLAG_ROBUST);
        rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_HIGH);
        RTCGeometry geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
        if (!geom) throw_device_error(device_, "rtcNewGeometry");
        const size_t vertex_count = positions_.size() / 3;
        // New (Embree-owned) buffers: Embree pads them as its SIMD loads need.
        auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0,
                                                               RTC_FORMAT_FLOAT3, 3 * sizeof(float), vertex_count));
        auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0,
                                                                  RTC_FORMAT_UINT3, 3 * sizeof(unsigned), tris));
        if (!vb || !ib) {
            rtcReleaseGeometry(geom);
            throw_device_error(device_, "rtcSetNewGeometryBuffer");
        }
        std::memcpy(vb, positions_.data(), positions_.size() * sizeof(float));
        std::memcpy(ib, indices_.data(), indices_.size() * sizeof(unsigned));
        rtcCommitGeometry(geom);
        rtcAttachGeometry(scene_, geom);
        rtcReleaseGeometry(geom);
        rtcCommitScene(scene_);
        if (rtcGetDeviceError(device_) != RTC_ERROR_NONE) throw_device_error(device_, "rtcCommitScene");
    } catch (...) {
        rtcReleaseScene(scene_);
        rtcReleaseDevice(device_);
        throw;
    }
}

EmbreeTracer::~EmbreeTracer() {
    rtcReleaseScene(scene_);
    rtcReleaseDevice(device_);
}

void EmbreeTracer::fill_hit(const RTCRayHit& rh, BpmHit& hit) const {
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) {
        hit = BpmHit{};
        hit.t = std::numeric_limits<float>::infinity();
        hit.material = BPM_MISS;
        return;
    }
    const unsigned prim = rh.hit.primID;
    const float u = rh.hit.u, v = rh.hit.v, w = 1.0f - u - v;
    const float* p0 = &positions_[3 * indices_[3 * prim + 0]];
    const float* p1 = &positions_[3 * indices_[3 * prim + 1]];
    const float* p2 = &positions_[3 * indices_[3 * prim + 2]];
    const float* ng = &face_normals_[3 * prim];
    hit.t = rh.ray.tfar;
    // The point from the barycentrics lies on the triangle, unlike origin + t * dir.
    for (int a = 0; a < 3; ++a) {
        hit.position[a] = w * p0[a] + u * p1[a] + v * p2[a];
        hit.geometric_normal[a] = ng[a];
    }
    if (smooth_) {
        const float* cn = &corner_normals_[9 * prim];
        float n[3], len2 = 0.0f;
        for (int a = 0; a < 3; ++a) {
            n[a] = w * cn[a] + u * cn[3 + a] + v * cn[6 + a];
            len2 += n[a] * n[a];
        }
        // Shading normals live on the geometric normal's side; a zero blend falls back to it.
        float sign = (n[0] * ng[0] + n[1] * ng[1] + n[2] * ng[2]) < 0.0f ? -1.0f : 1.0f;
        float inv = len2 > 0.0f ? sign / std::sqrt(len2) : 0.0f;
        for (int a = 0; a < 3; ++a) hit.shading_normal[a] = len2 > 0.0f ? n[a] * inv : ng[a];
    } else {
        std::copy(ng, ng + 3, hit.shading_normal);
    }
    hit.material = materials_[prim];
    // A textured material: its texture at the interpolated texture coordinates.
    hit.albedo[0] = hit.albedo[1] = hit.albedo[2] = 1.0f;
    hit.has_albedo = 0;
    if (const Texture* tex = corner_uvs_.empty() ? nullptr : textures_.of(hit.material)) {
        const float* uv = &corner_uvs_[6 * prim];
        tex->sample(w * uv[0] + u * uv[2] + v * uv[4], w * uv[1] + u * uv[3] + v * uv[5], hit.albedo);
        hit.has_albedo = 1;
    }
}

void EmbreeTracer::intersect(const BpmRay* rays, BpmHit* hits, size_t n) const {
    thread_local std::vector<RTCRayHit> scratch(kChunk);
    for (size_t start = 0; start < n; start += kChunk) {
        const size_t m = std::min(kChunk, n - start);
        for (size_t k = 0; k < m; ++k) {
            RTCRayHit& rh = scratch[k];
            rh.ray = to_rtc(rays[start + k]);
            rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
            rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        }
        RTCIntersectContext context;
        rtcInitIntersectContext(&context);
        rtcIntersect1M(scene_, &context, scratch.data(), static_cast<unsigned>(m), sizeof(RTCRayHit));
        for (size_t k = 0; k < m; ++k) fill_hit(scratch[k], hits[start + k]);
    }
}

void EmbreeTracer::occluded(const BpmRay* rays, uint8_t* flags, size_t n) const {
    thread_local std::vector<RTCRay> scratch(kChunk);
    for (size_t start = 0; start < n; start += kChunk) {
        const size_t m = std::min(kChunk, n - start);
        for (size_t k = 0; k < m; ++k) scratch[k] = to_rtc(rays[start + k]);
        RTCIntersectContext context;
        rtcInitIntersectContext(&context);
        rtcOccluded1M(scene_, &context, scratch.data(), static_cast<unsigned>(m), sizeof(RTCRay));
        // Embree sets tfar to -inf for an occluded ray.
        for (size_t k = 0; k < m; ++k) flags[start + k] = scratch[k].tfar < 0.0f ? 1 : 0;
    }
}

namespace {

// The body of both callbacks: an empty batch succeeds; a NULL pointer or an exception fails
// the batch (bpm then stops the phase with BPM_ERROR_CALLBACK_FAILED).
template <typename Out, typename Trace>
int guarded_batch(void* ctx, const BpmRay* rays, Out* out, size_t n, Trace trace) noexcept {
    if (n == 0) return 0;
    if (!ctx || !rays || !out) return kCallbackFailed;
    try {
        trace(*static_cast<const EmbreeTracer*>(ctx));
        return 0;
    } catch (...) {
        return kCallbackFailed;
    }
}

}  // namespace

int EmbreeTracer::intersect_callback(void* ctx, const BpmRay* rays, BpmHit* hits, size_t n) noexcept {
    return guarded_batch(ctx, rays, hits, n, [&](const EmbreeTracer& t) { t.intersect(rays, hits, n); });
}

int EmbreeTracer::occluded_callback(void* ctx, const BpmRay* rays, uint8_t* flags, size_t n) noexcept {
    return guarded_batch(ctx, rays, flags, n, [&](const EmbreeTracer& t) { t.occluded(rays, flags, n); });
}

BpmTracer EmbreeTracer::callbacks() const {
    BpmTracer t{};
    t.ctx = const_cast<EmbreeTracer*>(this);
    t.intersect = &EmbreeTracer::intersect_callback;
    t.occluded = &EmbreeTracer::occluded_callback;
    return t;
}

}  // namespace bpm_host
