// bpm.h from C++17: stores owned by unique_ptr and checked against the brute-force store,
// batch queries that grow their buffers, callbacks through a lambda, refused inputs, and a
// renderer on a C++ tracer (a closed emitting box, whose radiance is known). Prints
// "N passed, M failed".
#include "bpm.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <random>
#include <string_view>
#include <vector>

namespace {

int passed = 0, failed = 0;

void check(bool ok, const char* what) {
    if (ok) {
        ++passed;
    } else {
        ++failed;
        std::fprintf(stderr, "FAILED: %s (last error: %s)\n", what, bpm_last_error_message());
    }
}

using StorePtr = std::unique_ptr<BpmStore, decltype(&bpm_store_release)>;
using RendererPtr = std::unique_ptr<BpmRenderer, decltype(&bpm_renderer_release)>;

struct Photons {
    std::vector<std::array<float, 3>> centers;
    std::vector<float> radii;
};

Photons random_photons(size_t n, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    Photons p;
    for (size_t k = 0; k < n; ++k) {
        // Half on a plane (like surface photons), half in the volume; radii over a decade.
        float y = k % 2 ? 0.25f : u(rng);
        p.centers.push_back({u(rng), y, u(rng)});
        p.radii.push_back(0.005f + 0.05f * u(rng) * u(rng));
    }
    return p;
}

StorePtr build(uint32_t kind, const Photons& p) {
    BpmStoreParams params;
    bpm_store_params_default(kind, &params);
    BpmStore* raw = nullptr;
    BpmStatus s = bpm_store_build(p.centers.data()->data(), sizeof(p.centers[0]), p.radii.data(), sizeof(float),
                                  p.centers.size(), &params, &raw);
    check(s == BPM_OK, "bpm_store_build");
    return StorePtr(raw, &bpm_store_release);
}

// Batch point queries, growing the id buffer when the store says it is too small.
std::vector<std::vector<uint32_t>> query_points(const BpmStore* store, const std::vector<std::array<float, 3>>& pts) {
    std::vector<size_t> offsets(pts.size() + 1);
    std::vector<uint32_t> ids(16);
    size_t total = 0;
    BpmStatus s = bpm_store_query_points(store, pts.data()->data(), sizeof(pts[0]), pts.size(), offsets.data(),
                                         ids.data(), ids.size(), &total);
    if (s == BPM_ERROR_BUFFER_TOO_SMALL) {
        ids.resize(total);
        s = bpm_store_query_points(store, pts.data()->data(), sizeof(pts[0]), pts.size(), offsets.data(), ids.data(),
                                   ids.size(), &total);
    }
    check(s == BPM_OK, "bpm_store_query_points");
    std::vector<std::vector<uint32_t>> out(pts.size());
    for (size_t q = 0; q < pts.size() && s == BPM_OK; ++q) {
        out[q].assign(ids.begin() + static_cast<std::ptrdiff_t>(offsets[q]),
                      ids.begin() + static_cast<std::ptrdiff_t>(offsets[q + 1]));
        std::sort(out[q].begin(), out[q].end());
    }
    return out;
}

void test_stores() {
    Photons p = random_photons(4000, 7);
    std::mt19937 rng(9);
    std::uniform_real_distribution<float> u(-0.05f, 1.05f);
    std::vector<std::array<float, 3>> pts;
    for (int k = 0; k < 2000; ++k) pts.push_back({u(rng), k % 3 ? 0.25f : u(rng), u(rng)});
    // Also every photon centre: each query finds at least its own photon.
    for (size_t k = 0; k < p.centers.size(); k += 7) pts.push_back(p.centers[k]);

    StorePtr reference = build(BPM_STORE_BRUTE_FORCE, p);
    const auto expected = query_points(reference.get(), pts);
    size_t found = 0;
    for (const auto& ids : expected) found += ids.size();
    check(found > pts.size(), "the query set finds photons");
    for (uint32_t kind : {BPM_STORE_HASH_TREE, BPM_STORE_KD_TREE, BPM_STORE_HASHED_GRID}) {
        StorePtr store = build(kind, p);
        check(query_points(store.get(), pts) == expected, "a store's answers equal the brute-force store's");
        BpmStoreStats stats{};
        check(bpm_store_stats(store.get(), &stats) == BPM_OK && stats.photons == p.centers.size() && stats.kind == kind,
              "stats");
    }

    // A callback through a C++ lambda: the trampoline turns the user pointer back into it.
    StorePtr store = build(BPM_STORE_HASH_TREE, p);
    size_t seen = 0;
    std::function<int(size_t, uint32_t)> on_hit = [&](size_t, uint32_t) { return ++seen >= 3 ? 1 : 0; };
    auto trampoline = [](void* user, size_t q, uint32_t id) -> int {
        return (*static_cast<std::function<int(size_t, uint32_t)>*>(user))(q, id);
    };
    BpmStatus s = bpm_store_for_each_point(store.get(), pts.data()->data(), sizeof(pts[0]), pts.size(), trampoline,
                                           &on_hit);
    check(s == BPM_ERROR_CANCELLED && seen == 3, "a callback's nonzero return cancels");

    // Refused inputs, each with its own status and a message.
    const float nan_center[3] = {NAN, 0.0f, 0.0f};
    const float radius = 1.0f, negative = -1.0f;
    BpmStoreParams params;
    bpm_store_params_default(BPM_STORE_HASH_TREE, &params);
    BpmStore* raw = nullptr;
    check(bpm_store_build(nan_center, 12, &radius, 0, 1, &params, &raw) == BPM_ERROR_NON_FINITE && raw == nullptr,
          "NaN centre -> BPM_ERROR_NON_FINITE");
    check(std::string_view(bpm_last_error_message()).size() > 0, "with a message");
    const float zero[3] = {0, 0, 0};
    check(bpm_store_build(zero, 12, &negative, 0, 1, &params, &raw) == BPM_ERROR_INVALID_RADIUS, "negative radius");
    check(bpm_store_build(nullptr, 12, &radius, 0, 1, &params, &raw) == BPM_ERROR_NULL_POINTER, "NULL centres");
    check(bpm_store_params_default(99, &params) == BPM_ERROR_UNKNOWN_KIND, "unknown kind");
    check(std::string_view(bpm_status_name(BPM_ERROR_BUFFER_TOO_SMALL)) == "BPM_ERROR_BUFFER_TOO_SMALL", "status names");
}

// A closed cube [-1, 1]^3 of twelve triangles wound inwards, every face diffuse with albedo 0.5
// and emitting 1: the radiance everywhere inside is Le / (1 - albedo) = 2.
struct CubeTracer {
    std::vector<std::array<std::array<float, 3>, 3>> tris;

    CubeTracer() {
        for (int axis = 0; axis < 3; ++axis) {
            for (float side : {-1.0f, 1.0f}) {
                int a = (axis + 1) % 3, b = (axis + 2) % 3;
                auto corner = [&](float s, float t) {
                    std::array<float, 3> v{};
                    v[axis] = side;
                    v[a] = s;
                    v[b] = t;
                    return v;
                };
                std::array<float, 3> q[4] = {corner(-1, -1), corner(1, -1), corner(1, 1), corner(-1, 1)};
                // (a, b, axis) is right-handed, so this order faces +axis; inwards on the -1 side.
                if (side < 0.0f) {
                    tris.push_back({q[0], q[1], q[2]});
                    tris.push_back({q[0], q[2], q[3]});
                } else {
                    tris.push_back({q[0], q[2], q[1]});
                    tris.push_back({q[0], q[3], q[2]});
                }
            }
        }
    }

    static std::array<float, 3> sub(const std::array<float, 3>& x, const std::array<float, 3>& y) {
        return {x[0] - y[0], x[1] - y[1], x[2] - y[2]};
    }
    static std::array<float, 3> cross(const std::array<float, 3>& x, const std::array<float, 3>& y) {
        return {x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]};
    }
    static float dot(const std::array<float, 3>& x, const std::array<float, 3>& y) {
        return x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    }

    BpmHit closest(const BpmRay& r) const {
        BpmHit best{};
        best.material = BPM_MISS;
        float tmax = r.tmax;
        const std::array<float, 3> o = {r.origin[0], r.origin[1], r.origin[2]}, d = {r.dir[0], r.dir[1], r.dir[2]};
        for (const auto& t : tris) {
            auto e1 = sub(t[1], t[0]), e2 = sub(t[2], t[0]);
            auto p = cross(d, e2);
            float det = dot(e1, p);
            if (std::fabs(det) < 1e-12f) continue;
            auto s = sub(o, t[0]);
            float u = dot(s, p) / det;
            auto q = cross(s, e1);
            float v = dot(d, q) / det;
            float dist = dot(e2, q) / det;
            if (u < 0 || v < 0 || u + v > 1 || !(dist > r.tmin && dist < tmax)) continue;
            tmax = dist;
            auto n = cross(e1, e2);
            float len = std::sqrt(dot(n, n));
            best.t = dist;
            for (int k = 0; k < 3; ++k) {
                best.position[k] = o[k] + dist * d[k];
                best.geometric_normal[k] = best.shading_normal[k] = n[k] / len;
            }
            best.material = 0;
        }
        return best;
    }

    static int intersect(void* ctx, const BpmRay* rays, BpmHit* hits, size_t n) noexcept {
        const auto* self = static_cast<const CubeTracer*>(ctx);
        for (size_t k = 0; k < n; ++k) hits[k] = self->closest(rays[k]);
        return 0;
    }
    static int occluded(void* ctx, const BpmRay* rays, uint8_t* flags, size_t n) noexcept {
        const auto* self = static_cast<const CubeTracer*>(ctx);
        for (size_t k = 0; k < n; ++k) flags[k] = self->closest(rays[k]).material != BPM_MISS;
        return 0;
    }
};

void test_renderer() {
    CubeTracer cube;
    BpmMaterial material{};
    material.kind = BPM_MATERIAL_DIFFUSE;
    material.color[0] = material.color[1] = material.color[2] = 0.5f;
    material.emission[0] = material.emission[1] = material.emission[2] = 1.0f;
    std::vector<BpmEmitter> emitters;
    for (const auto& t : cube.tris) {
        BpmEmitter e{};
        e.kind = BPM_EMITTER_TRIANGLE;
        for (int v = 0; v < 3; ++v) {
            for (int k = 0; k < 3; ++k) e.vertices[v][k] = t[v][k];
            e.radiance[v] = 1.0f;
        }
        emitters.push_back(e);
    }
    BpmScene scene{};
    scene.camera = BpmCamera{{0, 0, 0}, {0, 0, 1}, {0, 1, 0}, 60.0f, 8, 8};
    scene.materials = &material;
    scene.material_count = 1;
    scene.emitters = emitters.data();
    scene.emitter_count = emitters.size();
    BpmTracer tracer{&cube, &CubeTracer::intersect, &CubeTracer::occluded};

    for (uint32_t integrator : {BPM_INTEGRATOR_PHOTON, BPM_INTEGRATOR_PATH}) {
        BpmRenderParams params;
        bpm_render_params_default(&params);
        params.integrator = integrator;
        params.light_paths = 20000;
        params.samples_per_pixel = 16;
        params.max_depth = 64;
        params.rr_depth = 64;  // no roulette: the estimate's noise stays small
        BpmRenderer* raw = nullptr;
        check(bpm_renderer_create(&scene, &params, &tracer, &raw) == BPM_OK, "bpm_renderer_create");
        RendererPtr renderer(raw, &bpm_renderer_release);
        check(bpm_renderer_run_phases(renderer.get(), 8, nullptr, nullptr) == BPM_OK, "run phases");
        std::vector<float> rgb(3 * 8 * 8);
        check(bpm_renderer_image(renderer.get(), rgb.data(), 10) == BPM_ERROR_BUFFER_TOO_SMALL, "short image buffer");
        check(bpm_renderer_image(renderer.get(), rgb.data(), rgb.size()) == BPM_OK, "image");
        double mean = 0.0;
        for (float v : rgb) mean += v;
        mean /= double(rgb.size());
        std::printf("closed box, integrator %u: mean radiance %.4f (expected 2)\n", integrator, mean);
        check(std::fabs(mean - 2.0) < 0.06, "the closed emitting box has radiance 2");
    }

    // Bad input at create: a camera looking along its up vector.
    BpmScene bad = scene;
    bad.camera.look_at[0] = 0.0f;
    bad.camera.look_at[1] = 1.0f;
    bad.camera.look_at[2] = 0.0f;
    BpmRenderParams params;
    bpm_render_params_default(&params);
    BpmRenderer* raw = nullptr;
    check(bpm_renderer_create(&bad, &params, &tracer, &raw) == BPM_ERROR_INVALID_ARGUMENT && raw == nullptr,
          "a degenerate camera is refused");
    BpmTracer no_callbacks{&cube, nullptr, nullptr};
    check(bpm_renderer_create(&scene, &params, &no_callbacks, &raw) == BPM_ERROR_NULL_POINTER, "NULL callbacks");
}

}  // namespace

int main() {
    test_stores();
    test_renderer();
    std::printf("%d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
