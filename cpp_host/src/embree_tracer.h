// The pipeline's ray tracer on Embree 3: one scene of triangles, batch callbacks for bpm.
#pragma once

#include "bpm.h"
#include "scene.h"

#include <embree3/rtcore.h>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace bpm_host {

class EmbreeTracer {
public:
    // Copies the mesh into one Embree scene (high build quality, robust traversal). Throws
    // std::runtime_error with Embree's message when the device or the scene fails. With
    // `textures`, hits on a material with a base-colour texture report its colour at the
    // mesh's texture coordinates in BpmHit.albedo (bilinear; the mesh needs corner_uvs).
    explicit EmbreeTracer(const Mesh& mesh, const SurfaceTextures* textures = nullptr);
    ~EmbreeTracer();
    EmbreeTracer(const EmbreeTracer&) = delete;
    EmbreeTracer& operator=(const EmbreeTracer&) = delete;

    // Closest hits of `n` rays (rtcIntersect1M in chunks). Thread-safe.
    void intersect(const BpmRay* rays, BpmHit* hits, size_t n) const;
    // occluded[k] = 1 when anything lies on ray k within (tmin, tmax) (rtcOccluded1M). Thread-safe.
    void occluded(const BpmRay* rays, uint8_t* flags, size_t n) const;

    // The callback table for bpm_renderer_create; valid while this tracer lives.
    BpmTracer callbacks() const;

    size_t triangle_count() const { return materials_.size(); }

private:
    static int intersect_callback(void* ctx, const BpmRay* rays, BpmHit* hits, size_t n) noexcept;
    static int occluded_callback(void* ctx, const BpmRay* rays, uint8_t* flags, size_t n) noexcept;

    void fill_hit(const RTCRayHit& rh, BpmHit& hit) const;

    RTCDevice device_ = nullptr;
    RTCScene scene_ = nullptr;
    std::vector<float> positions_;       // xyz per vertex
    std::vector<uint32_t> indices_;      // three per triangle
    std::vector<float> face_normals_;    // unit geometric normal per triangle, as it winds
    std::vector<float> corner_normals_;  // nine per triangle
    std::vector<uint32_t> materials_;    // per triangle
    std::vector<float> corner_uvs_;      // six per triangle, or empty
    SurfaceTextures textures_;
    bool smooth_ = false;
};

}  // namespace bpm_host
