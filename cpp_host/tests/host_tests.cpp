// Tests of the host: the Embree tracer, OBJ/MTL and camera loading, image files, and an
// end-to-end Cornell Box render against the path tracer; the render job's, the summary's and
// the capture files' tests are in job_tests.cpp. Run one by name (as ctest does) or all
// without arguments; prints "N passed, M failed".
#include "embree_tracer.h"
#include "image_io.h"
#include "renderer.h"
#include "scene.h"

#include "host_tests.h"
#include "test_support.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <functional>
#include <map>
#include <random>
#include <string>
#include <thread>
#include <vector>

using namespace bpm_host;
using namespace bpm_host_tests;

namespace {

BpmRay make_ray(float ox, float oy, float oz, float dx, float dy, float dz, float tmin = 0.0f,
                float tmax = INFINITY) {
    float len = std::sqrt(dx * dx + dy * dy + dz * dz);
    return BpmRay{{ox, oy, oz}, tmin, {dx / len, dy / len, dz / len}, tmax};
}

// A unit quad at z = 0 (material 2, winding +z) and a smooth triangle at z = 5 (material 7).
Mesh test_mesh() {
    Mesh m;
    m.positions = {-1, -1, 0, 1, -1, 0, 1, 1, 0, -1, 1, 0, -1, -1, 5, 1, -1, 5, 0, 1, 5};
    m.indices = {0, 1, 2, 0, 2, 3, 4, 5, 6};
    const float s = 1.0f / std::sqrt(2.0f);
    m.corner_normals = {0, 0, 1, 0, 0, 1, 0, 0, 1,  //
                        0, 0, 1, 0, 0, 1, 0, 0, 1,  //
                        0, 0, 1, s, 0, s, 0, 0, 1};
    m.materials = {2, 2, 7};
    m.has_vertex_normals = true;
    return m;
}

// Random rays from inside the Cornell Box in random directions.
std::vector<BpmRay> cornell_rays(size_t n, uint32_t seed, bool random_tmax) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::vector<BpmRay> rays;
    for (size_t k = 0; k < n; ++k) {
        float d[3];
        float len2;
        do {
            for (float& c : d) c = 2.0f * u(rng) - 1.0f;
            len2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        } while (len2 > 1.0f || len2 < 1e-4f);
        float tmax = random_tmax ? 1000.0f * u(rng) : INFINITY;
        rays.push_back(make_ray(10 + 530 * u(rng), 10 + 530 * u(rng), 10 + 540 * u(rng), d[0], d[1], d[2], 0.0f, tmax));
    }
    return rays;
}

bool same_hit(const BpmHit& a, const BpmHit& b) {
    if (a.material != b.material) return false;
    if (a.material == BPM_MISS) return true;
    return std::memcmp(&a, &b, sizeof(BpmHit)) == 0;
}

void tracer_known_rays() {
    EmbreeTracer tracer(test_mesh());
    CHECK(tracer.triangle_count() == 3, "triangles %zu", tracer.triangle_count());
    std::vector<BpmRay> rays = {
        make_ray(0.5f, 0.5f, -3, 0, 0, 1),             // quad from below, t = 3
        make_ray(0.5f, 0.5f, -3, 0, 0, 1, 0.0f, 2.9f), // stops short: miss
        make_ray(0, 0, 10, 0, 0, -1),                  // smooth triangle first, t = 5
        make_ray(0, 0, 10, 0, 0, -1, 6.0f),            // tmin skips it: the quad at t = 10
        make_ray(0, 0, 2, 1, 0, 0),                    // parallel to both: miss
        make_ray(3, 3, 10, 0, 0, -1),                  // outside everything: miss
    };
    std::vector<BpmHit> hits(rays.size());
    tracer.intersect(rays.data(), hits.data(), rays.size());

    CHECK(hits[0].material == 2 && near(hits[0].t, 3.0f, 1e-5f), "quad from below: material %u t %g", hits[0].material,
          double(hits[0].t));
    CHECK(near(hits[0].position[0], 0.5f, 1e-5f) && near(hits[0].position[1], 0.5f, 1e-5f) &&
              hits[0].position[2] == 0.0f,
          "position (%g %g %g)", double(hits[0].position[0]), double(hits[0].position[1]), double(hits[0].position[2]));
    CHECK(hits[0].geometric_normal[2] == 1.0f && hits[0].shading_normal[2] == 1.0f,
          "the normal follows the winding, not the ray");
    CHECK(hits[1].material == BPM_MISS, "tmax 2.9 should miss, got material %u", hits[1].material);

    CHECK(hits[2].material == 7 && near(hits[2].t, 5.0f, 1e-5f), "triangle: material %u t %g", hits[2].material,
          double(hits[2].t));
    // (0, 0, 5) has barycentrics (w, u, v) = (1/4, 1/4, 1/2): the blend of the corner normals.
    const float s = 1.0f / std::sqrt(2.0f);
    float n[3] = {0.25f * s, 0.0f, 0.25f + 0.25f * s + 0.5f};
    float len = std::sqrt(n[0] * n[0] + n[2] * n[2]);
    CHECK(near(hits[2].shading_normal[0], n[0] / len, 1e-5f) && near(hits[2].shading_normal[2], n[2] / len, 1e-5f),
          "shading normal (%g %g %g)", double(hits[2].shading_normal[0]), double(hits[2].shading_normal[1]),
          double(hits[2].shading_normal[2]));
    CHECK(hits[2].geometric_normal[0] == 0.0f && hits[2].geometric_normal[2] == 1.0f, "geometric normal stays flat");

    CHECK(hits[3].material == 2 && near(hits[3].t, 10.0f, 1e-5f), "tmin 6: material %u t %g", hits[3].material,
          double(hits[3].t));
    CHECK(hits[4].material == BPM_MISS && hits[5].material == BPM_MISS, "misses: %u %u", hits[4].material,
          hits[5].material);

    std::vector<uint8_t> occ(rays.size(), 7);
    tracer.occluded(rays.data(), occ.data(), rays.size());
    const uint8_t expect[] = {1, 0, 1, 1, 0, 0};
    for (size_t k = 0; k < rays.size(); ++k) CHECK(occ[k] == expect[k], "occluded[%zu] = %u", k, occ[k]);
}

void tracer_batch_equals_single() {
    Scene scene = load_obj(scene_path("cornell_box.obj"));
    EmbreeTracer tracer(scene.mesh);
    std::vector<BpmRay> rays = cornell_rays(20000, 1, false);
    std::vector<BpmHit> batch(rays.size()), single(rays.size());
    tracer.intersect(rays.data(), batch.data(), rays.size());
    size_t mismatches = 0, misses = 0;
    for (size_t k = 0; k < rays.size(); ++k) {
        tracer.intersect(&rays[k], &single[k], 1);
        mismatches += !same_hit(batch[k], single[k]);
        misses += batch[k].material == BPM_MISS;
    }
    CHECK(mismatches == 0, "%zu of %zu batch hits differ from single-ray hits", mismatches, rays.size());
    // Rays start inside the box, so only those leaving through its open front side miss.
    CHECK(misses < rays.size() / 4, "%zu misses", misses);
    for (size_t k = 0; k < rays.size(); ++k) {
        if (batch[k].material == BPM_MISS) continue;
        const BpmHit& h = batch[k];
        float len = std::sqrt(h.geometric_normal[0] * h.geometric_normal[0] + h.geometric_normal[1] * h.geometric_normal[1] +
                              h.geometric_normal[2] * h.geometric_normal[2]);
        if (!(h.t > 0.0f && near(len, 1.0f, 1e-4f) && h.material < scene.materials.size())) {
            CHECK(false, "ray %zu: t %g |n| %g material %u", k, double(h.t), double(len), h.material);
            break;
        }
    }
}

void tracer_occlusion_agrees() {
    Scene scene = load_obj(scene_path("cornell_box.obj"));
    EmbreeTracer tracer(scene.mesh);
    std::vector<BpmRay> rays = cornell_rays(20000, 2, true);
    std::vector<BpmHit> hits(rays.size());
    std::vector<uint8_t> occ(rays.size());
    tracer.intersect(rays.data(), hits.data(), rays.size());
    tracer.occluded(rays.data(), occ.data(), rays.size());
    size_t disagree = 0, blocked = 0;
    for (size_t k = 0; k < rays.size(); ++k) {
        const bool hit = hits[k].material != BPM_MISS;
        // Rays that end right at a surface can go either way; they are rare and skipped.
        if (hit && std::fabs(hits[k].t - rays[k].tmax) < 1e-3f) continue;
        disagree += (occ[k] != 0) != hit;
        blocked += occ[k] != 0;
    }
    CHECK(disagree == 0, "%zu rays: occlusion and intersection disagree", disagree);
    CHECK(blocked > 1000 && blocked < rays.size() - 1000, "the test needs both outcomes: %zu blocked", blocked);
}

void tracer_threads() {
    Scene scene = load_obj(scene_path("cornell_box.obj"));
    EmbreeTracer tracer(scene.mesh);
    const BpmTracer table = tracer.callbacks();
    std::vector<BpmRay> rays = cornell_rays(4000, 3, true);
    std::vector<BpmHit> ref(rays.size());
    std::vector<uint8_t> ref_occ(rays.size());
    CHECK(table.intersect(table.ctx, rays.data(), ref.data(), rays.size()) == 0, "intersect callback failed");
    CHECK(table.occluded(table.ctx, rays.data(), ref_occ.data(), rays.size()) == 0, "occluded callback failed");
    std::atomic<int> bad{0};
    std::vector<std::thread> threads;
    for (int t = 0; t < 8; ++t) {
        threads.emplace_back([&, t] {
            std::vector<BpmHit> hits(rays.size());
            std::vector<uint8_t> occ(rays.size());
            for (int round = 0; round < 20; ++round) {
                // Batches of varied size, as the renderer's workers send them.
                size_t batch = 1 + static_cast<size_t>(97 * (t + 1) + 31 * round) % 700;
                for (size_t s = 0; s < rays.size(); s += batch) {
                    size_t n = std::min(batch, rays.size() - s);
                    if (table.intersect(table.ctx, &rays[s], &hits[s], n) != 0) bad++;
                    if (table.occluded(table.ctx, &rays[s], &occ[s], n) != 0) bad++;
                }
                for (size_t k = 0; k < rays.size(); ++k) {
                    if (!same_hit(hits[k], ref[k]) || occ[k] != ref_occ[k]) bad++;
                }
            }
        });
    }
    for (auto& th : threads) th.join();
    CHECK(bad.load() == 0, "%d answers from 8 threads differ from one thread's", bad.load());
}

// The Embree callbacks wrapped to fail after a number of calls.
struct FailingTracer {
    BpmTracer inner;
    std::atomic<int> calls_left;
    static int intersect(void* ctx, const BpmRay* r, BpmHit* h, size_t n) {
        auto* self = static_cast<FailingTracer*>(ctx);
        if (self->calls_left.fetch_sub(1) <= 0) return 42;
        return self->inner.intersect(self->inner.ctx, r, h, n);
    }
    static int occluded(void* ctx, const BpmRay* r, uint8_t* o, size_t n) {
        auto* self = static_cast<FailingTracer*>(ctx);
        return self->inner.occluded(self->inner.ctx, r, o, n);
    }
};

void tracer_callback_failure() {
    Scene scene = load_obj(scene_path("cornell_box.obj"));
    EmbreeTracer tracer(scene.mesh);
    BpmTracer table = tracer.callbacks();
    BpmHit hit;
    uint8_t flag;
    BpmRay ray = make_ray(278, 273, 100, 0, 0, 1);
    CHECK(table.intersect(table.ctx, nullptr, &hit, 1) != 0, "NULL rays must fail, not crash");
    CHECK(table.intersect(table.ctx, &ray, nullptr, 1) != 0, "NULL hits must fail");
    CHECK(table.occluded(table.ctx, &ray, nullptr, 1) != 0, "NULL flags must fail");
    CHECK(table.intersect(nullptr, &ray, &hit, 1) != 0, "NULL context must fail");
    CHECK(table.intersect(table.ctx, nullptr, nullptr, 0) == 0, "an empty batch is fine");
    CHECK(table.occluded(table.ctx, &ray, &flag, 1) == 0, "a good call succeeds");

    // A failing callback stops the phase with BPM_ERROR_CALLBACK_FAILED; the renderer survives.
    FailingTracer failing{table, {3}};
    BpmTracer wrapped{&failing, &FailingTracer::intersect, &FailingTracer::occluded};
    BpmRenderParams params;
    bpm_render_params_default(&params);
    params.light_paths = 2000;
    Renderer renderer(scene, small_camera(scene, 16, 16), params, wrapped);
    BpmStatus status = BPM_OK;
    try {
        renderer.run(2);
    } catch (const BpmError& e) {
        status = e.status();
    }
    CHECK(status == BPM_ERROR_CALLBACK_FAILED, "status %s", bpm_status_name(status));
    CHECK(renderer.stats().phases == 0, "the failed phase is not counted");
}

void scene_materials() {
    TempDir dir;
    dir.write("m.mtl",
              "newmtl matte\nKd 0.5 0.25 0.125\n"
              "newmtl mirror\nillum 3\nKs 0.9 0.9 0.9\n"
              "newmtl glass\nillum 7\nNi 1.49\nTf 0.9 1 1\n"
              "newmtl rough\nKd 0.1 0.1 0.1\nKs 0.8 0.6 0.4\nPr 0.3\n"
              "newmtl phong\nillum 2\nKd 0.1 0.1 0.1\nKs 0.7 0.7 0.7\nNs 98\n"
              "newmtl lamp\nKd 0 0 0\nKe 5 4 3\n"
              "newmtl hot\nKd 2 0.5 -1\n");
    std::string obj = dir.write("m.obj",
                                "mtllib m.mtl\n"
                                "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 2 0 0\n"
                                "vn 0 0 1\nvn 0 0.6 0.8\n"
                                "usemtl matte\nf 1 2 3\n"
                                "usemtl mirror\nf 1 2 3\n"
                                "usemtl glass\nf 1 2 3\n"
                                "usemtl rough\nf 1 2 3\n"
                                "usemtl phong\nf 1//1 2//1 3//2\n"
                                "usemtl lamp\nf 1 2 4 3\n"
                                "usemtl hot\nf 1 2 5\n"  // degenerate: dropped
                                "usemtl nosuch\nf 2 4 3\n");
    Scene s = load_obj(obj);
    CHECK(s.materials.size() == 8, "7 materials and the default one, got %zu", s.materials.size());
    if (s.materials.size() != 8) return;
    CHECK(s.materials[0].kind == BPM_MATERIAL_DIFFUSE && s.materials[0].color[1] == 0.25f, "matte");
    CHECK(s.materials[1].kind == BPM_MATERIAL_MIRROR && near(s.materials[1].color[0], 0.9f, 1e-6f), "mirror");
    CHECK(s.materials[2].kind == BPM_MATERIAL_DIELECTRIC && near(s.materials[2].ior, 1.49f, 1e-6f) &&
              near(s.materials[2].color[0], 0.9f, 1e-6f),
          "glass: kind %u ior %g", s.materials[2].kind, double(s.materials[2].ior));
    CHECK(s.materials[3].kind == BPM_MATERIAL_GLOSSY && near(s.materials[3].roughness, 0.3f, 1e-6f) &&
              near(s.materials[3].color[2], 0.4f, 1e-6f),
          "Pr glossy: kind %u roughness %g", s.materials[3].kind, double(s.materials[3].roughness));
    CHECK(s.materials[4].kind == BPM_MATERIAL_GLOSSY && near(s.materials[4].roughness, std::sqrt(0.02f), 1e-5f),
          "Ns glossy: kind %u roughness %g", s.materials[4].kind, double(s.materials[4].roughness));
    CHECK(s.materials[5].emission[0] == 5.0f && s.materials[5].emission[2] == 3.0f, "Ke is the emission");
    CHECK(s.materials[6].color[0] == 1.0f && s.materials[6].color[2] == 0.0f, "out-of-range Kd is clamped");
    CHECK(s.materials[7].kind == BPM_MATERIAL_DIFFUSE && s.materials[7].color[0] == 0.8f, "default material");
    // 5 single faces + a quad (2 triangles) + the unknown-material face; the degenerate one dropped.
    CHECK(s.mesh.triangle_count() == 8, "triangles %zu", s.mesh.triangle_count());
    CHECK(s.mesh.materials.back() == 7, "unknown material -> default, got %u", s.mesh.materials.back());
    CHECK(s.emitters.size() == 2, "the lamp quad gives two emitters, got %zu", s.emitters.size());
    for (const BpmEmitter& e : s.emitters) {
        CHECK(e.kind == BPM_EMITTER_TRIANGLE && e.material == 5 && e.radiance[1] == 4.0f, "emitter");
    }
    CHECK(s.mesh.has_vertex_normals, "vertex normals are read");
    const float* cn = &s.mesh.corner_normals[9 * 4];
    CHECK(cn[2] == 1.0f && near(cn[7], 0.6f, 1e-6f) && near(cn[8], 0.8f, 1e-6f), "corner normals of the smooth face");
    const float* flat = &s.mesh.corner_normals[0];
    CHECK(flat[2] == 1.0f && flat[5] == 1.0f, "faces without normals get the geometric one");
    bool warned_clamp = false, warned_default = false, warned_degenerate = false;
    for (const std::string& w : s.warnings) {
        warned_clamp |= w.find("clamped") != std::string::npos;
        warned_default |= w.find("without a known material") != std::string::npos;
        warned_degenerate |= w.find("degenerate") != std::string::npos;
    }
    CHECK(warned_clamp && warned_default && warned_degenerate, "warnings name what was changed");
}

template <typename F>
std::string error_of(F f) {
    try {
        f();
    } catch (const SceneError& e) {
        return e.what();
    }
    return "";
}

void scene_errors() {
    TempDir dir;
    CHECK(error_of([&] { load_obj(dir.path + "/none.obj"); }).find("cannot open") != std::string::npos,
          "missing file");
    std::string bad = dir.write("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    CHECK(!error_of([&] { load_obj(bad); }).empty(), "a face index out of range is refused");
    std::string empty = dir.write("empty.obj", "# nothing\nv 0 0 0\n");
    CHECK(error_of([&] { load_obj(empty); }).find("no triangles") != std::string::npos, "no triangles");
    std::string inf = dir.write("inf.obj", "v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n");
    CHECK(!error_of([&] { load_obj(inf); }).empty(), "a non-finite vertex is refused");
}

// The area of a mesh's triangles (in double).
double mesh_area(const Mesh& m) {
    double area = 0.0;
    for (size_t t = 0; t < m.triangle_count(); ++t) {
        const float* p[3];
        for (int k = 0; k < 3; ++k) p[k] = &m.positions[3 * m.indices[3 * t + k]];
        double e1[3], e2[3];
        for (int a = 0; a < 3; ++a) e1[a] = double(p[1][a]) - p[0][a], e2[a] = double(p[2][a]) - p[0][a];
        double c[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
        area += 0.5 * std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
    }
    return area;
}

// Issue 13, item 8: non-convex polygons are triangulated to cover exactly their area (a
// 10-point star, an L, a dart quad), convex quads split as tinyobjloader split them, and a
// self-intersecting polygon is dropped with a warning.
void scene_polygons() {
    TempDir dir;
    // A 10-point star in the plane y = 1 (outer radius 100, inner 40), in both windings.
    std::string star;
    const int n = 20;
    std::vector<std::pair<double, double>> pts;
    for (int k = 0; k < n; ++k) {
        const double r = k % 2 ? 40.0 : 100.0, a = 2.0 * M_PI * k / n;
        pts.push_back({r * std::cos(a), r * std::sin(a)});
        star += "v " + std::to_string(pts.back().first) + " 1 " + std::to_string(pts.back().second) + "\n";
    }
    std::string fwd = "f", bwd = "f";
    for (int k = 1; k <= n; ++k) fwd += " " + std::to_string(k), bwd += " " + std::to_string(n + 1 - k);
    const Scene s1 = load_obj(dir.write("star.obj", star + fwd + "\n"));
    const Scene s2 = load_obj(dir.write("star_rev.obj", star + bwd + "\n"));
    // The star's exact area: 20 triangles centre-outer-inner, 0.5 * 100 * 40 * sin(18 deg) each.
    const double want = n * 0.5 * 100.0 * 40.0 * std::sin(M_PI / 10.0);
    CHECK(s1.mesh.triangle_count() == n - 2, "a 20-corner polygon gives 18 triangles, got %zu", s1.mesh.triangle_count());
    CHECK(std::fabs(mesh_area(s1.mesh) - want) < 1e-3 * want, "star area %f, want %f", mesh_area(s1.mesh), want);
    CHECK(std::fabs(mesh_area(s2.mesh) - want) < 1e-3 * want, "reversed star area %f, want %f", mesh_area(s2.mesh), want);
    // Every triangle of the star winds like the polygon (its normal along +-y, one sign).
    for (const Scene* s : {&s1, &s2}) {
        const float sign = s == &s1 ? 1.0f : -1.0f;
        bool same = true;
        for (size_t t = 0; t < s->mesh.triangle_count(); ++t) same &= s->mesh.corner_normals[9 * t + 1] * sign < 0.0f;
        CHECK(same, "triangles keep the polygon's winding");
    }
    // An L-shaped hexagon (area 3) and a dart quad (area 1): the dart's shorter diagonal is
    // outside it, where tinyobjloader's split would put a triangle.
    const Scene l = load_obj(dir.write("l.obj", "v 0 0 0\nv 2 0 0\nv 2 0 1\nv 1 0 1\nv 1 0 2\nv 0 0 2\nf 1 2 3 4 5 6\n"));
    CHECK(std::fabs(mesh_area(l.mesh) - 3.0) < 1e-9, "L area %f", mesh_area(l.mesh));
    const Scene dart = load_obj(dir.write("dart.obj", "v 0 0 0\nv 2 0 1\nv 0 0 0.5\nv -2 0 1\nf 1 2 3 4\n"));
    CHECK(std::fabs(mesh_area(dart.mesh) - 1.0) < 1e-6, "dart area %f", mesh_area(dart.mesh));
    // A convex quad splits along its shorter diagonal, as before.
    const Scene quad = load_obj(dir.write("quad.obj", "v 0 0 0\nv 3 0 0\nv 3 0 1\nv 0 0 1\nf 1 2 3 4\n"));
    CHECK(quad.mesh.indices == std::vector<uint32_t>({0, 1, 3, 1, 2, 3}) ||
              quad.mesh.indices == std::vector<uint32_t>({0, 1, 2, 0, 2, 3}),
          "convex quad split");
    // A bow tie (self-intersecting) is dropped with a warning, beside a good triangle.
    const Scene bow = load_obj(dir.write("bow.obj", "v 0 0 0\nv 1 0 1\nv 1 0 0\nv 0 0 1\nv 5 0 5\nf 1 2 3 4 5\nf 1 3 2\n"));
    CHECK(bow.mesh.triangle_count() == 1, "bow tie dropped, got %zu triangles", bow.mesh.triangle_count());
    bool warned = false;
    for (const std::string& w : bow.warnings) warned |= w.find("not simple") != std::string::npos;
    CHECK(warned, "a warning for the dropped polygon");
    // A triangle at +-1e10 is kept, with a unit normal.
    const Scene big = load_obj(dir.write("big.obj", "v -1e10 0 -1e10\nv 1e10 0 -1e10\nv 0 0 1e10\nf 1 3 2\n"));
    CHECK(big.mesh.triangle_count() == 1 && std::fabs(big.mesh.corner_normals[1] - 1.0f) < 1e-6f,
          "a large triangle is not degenerate");
}

void camera_file() {
    TempDir dir;
    std::string good = dir.write("c.camera",
                                 "# comment\nposition 1 2 3\nlook_at 0 0 0 # trailing\nup 0 0 1\nvfov 30\nresolution 64 32\n");
    CameraSpec c = load_camera(good);
    CHECK(c.position[2] == 3.0f && c.up[2] == 1.0f && c.vfov_degrees == 30.0f && c.width == 64 && c.height == 32,
          "parsed camera");
    const char* bad[] = {"position 1 2 3\n",                                   // no look_at
                         "position 1 2 3\nlook_at 0 0 0\nzoom 2\n",            // unknown key
                         "position 1 2\nlook_at 0 0 0\n",                      // two numbers
                         "position 1 2 3\nlook_at 0 0 0\nvfov 180\n",          // vfov out of range
                         "position 1 2 3\nlook_at 0 0 0\nresolution 0 10\n",   // zero width
                         "position 1 2 3 4\nlook_at 0 0 0\n"};                 // extra token
    for (const char* text : bad) {
        std::string p = dir.write("bad.camera", text);
        CHECK(!error_of([&] { load_camera(p); }).empty(), "camera file should be refused: %s", text);
    }
    CHECK(camera_path_for("a/b/scene.obj") == "a/b/scene.camera", "sidecar path");

    // Media in the sidecar, named by materials (bpm_interior) and as the ambient medium.
    std::string fog = dir.write("fog.camera",
                                "position 0 0 -5\nlook_at 0 0 0\n"
                                "medium fog sigma_a 0.1 0.2 0.3 sigma_s 0.5 0.5 0.5 g 0.25\n"
                                "medium smoke sigma_a 1 1 1 sigma_s 0 0 0 g 0\nambient fog\n");
    CameraSpec fc = load_camera(fog);
    CHECK(fc.media.size() == 2 && fc.media[0].name == "fog" && fc.media[0].medium.sigma_a[2] == 0.3f &&
              fc.media[0].medium.g == 0.25f && fc.ambient == "fog",
          "media parsed");
    dir.write("m.mtl", "newmtl glass\nillum 7\nNi 1.5\nbpm_interior vacuum\nnewmtl box\nKd 0.5 0.5 0.5\nbpm_interior smoke\n"
                       "newmtl plain\nKd 0.5 0.5 0.5\n");
    std::string obj = dir.write("m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl glass\nf 1 2 3\n"
                                         "usemtl box\nf 1 2 3\nusemtl plain\nf 1 2 3\n");
    Scene sc = load_obj(obj);
    uint32_t ambient = 99;
    std::vector<BpmMedium> media = resolve_media(sc, fc, ambient);
    CHECK(media.size() == 2 && ambient == 1, "ambient id %u", ambient);
    CHECK(sc.materials[0].medium_boundary == 1 && sc.materials[0].interior_medium == BPM_VACUUM, "glass: vacuum inside");
    CHECK(sc.materials[1].medium_boundary == 1 && sc.materials[1].interior_medium == 2, "box: smoke inside");
    CHECK(sc.materials[2].medium_boundary == 0, "plain: no boundary");
    CameraSpec no_media = load_camera(good);
    Scene sc2 = load_obj(obj);
    CHECK(!error_of([&] { resolve_media(sc2, no_media, ambient); }).empty(), "an unknown medium name is refused");
    const char* bad_media[] = {
        "position 0 0 1\nlook_at 0 0 0\nmedium fog sigma_a 0.1 0.1 sigma_s 0 0 0 g 0\n",       // two numbers
        "position 0 0 1\nlook_at 0 0 0\nmedium fog sigma_a 0 0 0 sigma_s -1 0 0 g 0\n",       // negative
        "position 0 0 1\nlook_at 0 0 0\nmedium fog sigma_a 0 0 0 sigma_s 0 0 0 g 1\n",        // g = 1
        "position 0 0 1\nlook_at 0 0 0\nmedium vacuum sigma_a 0 0 0 sigma_s 0 0 0 g 0\n",     // reserved
        "position 0 0 1\nlook_at 0 0 0\nmedium a sigma_a 0 0 0 sigma_s 0 0 0 g 0\n"
        "medium a sigma_a 0 0 0 sigma_s 0 0 0 g 0\n"};                                          // twice
    for (const char* text : bad_media) {
        std::string p = dir.write("badm.camera", text);
        CHECK(!error_of([&] { load_camera(p); }).empty(), "medium line should be refused: %s", text);
    }
}

void image_files() {
    TempDir dir;
    Image img;
    img.width = 3;
    img.height = 2;
    img.rgb = {0.0f, 0.5f, 1.0f, 2.0f, 1e-3f, 7.0f, 0.25f, 0.125f, 3.5f, 100.0f, 0.0f, 1e-6f, 0.3f, 0.2f, 0.1f, 9.0f, 8.0f, 7.0f};
    write_pfm(dir.path + "/x.pfm", img);
    Image back = read_pfm(dir.path + "/x.pfm");
    CHECK(back.width == 3 && back.height == 2 && back.rgb == img.rgb, "PFM round trip");
    write_png(dir.path + "/x.png", img, 0.0f);
    std::ifstream png(dir.path + "/x.png", std::ios::binary);
    char sig[8] = {};
    png.read(sig, 8);
    CHECK(std::memcmp(sig, "\x89PNG\r\n\x1a\n", 8) == 0, "PNG signature");
    CHECK(to_srgb8(0.0f, 1.0f) == 0 && to_srgb8(1.0f, 1.0f) == 255 && to_srgb8(5.0f, 1.0f) == 255, "clamp");
    CHECK(to_srgb8(0.5f, 1.0f) == 188 && to_srgb8(0.25f, 2.0f) == 188, "sRGB of 0.5 is 188, exposure scales");
    CHECK(to_srgb8(NAN, 1.0f) == 0 && to_srgb8(-1.0f, 1.0f) == 0, "NaN and negatives are black");
}

void cornell_box_scene() {
    Scene s = load_obj(scene_path("cornell_box.obj"));
    CHECK(s.mesh.triangle_count() == 32, "5 walls, the light and two blocks: 32 triangles, got %zu",
          s.mesh.triangle_count());
    CHECK(s.emitters.size() == 2, "the light quad is two emitters, got %zu", s.emitters.size());
    for (const BpmEmitter& e : s.emitters) {
        CHECK(e.radiance[0] == 17.0f && e.radiance[1] == 12.0f && e.radiance[2] == 4.0f, "light radiance");
        float ax = e.vertices[1][0] - e.vertices[0][0], az = e.vertices[1][2] - e.vertices[0][2];
        float bx = e.vertices[2][0] - e.vertices[0][0], bz = e.vertices[2][2] - e.vertices[0][2];
        CHECK(az * bx - ax * bz < 0.0f, "the light faces down (-y)");
        CHECK(e.vertices[0][1] == 548.7f, "the light sits below the ceiling");
    }
    CameraSpec cam = load_camera(scene_path("cornell_box.camera"));
    CHECK(cam.position[2] == -800.0f && near(cam.vfov_degrees, 39.3077f, 1e-4f), "published camera");
    // Straight up from the floor's middle: the light, then (past it) nothing below the ceiling.
    EmbreeTracer tracer(s.mesh);
    BpmRay up = make_ray(278, 1, 280, 0, 1, 0);
    BpmHit hit;
    tracer.intersect(&up, &hit, 1);
    CHECK(hit.material < s.materials.size() && s.material_names[hit.material] == "light" && near(hit.t, 547.7f, 1e-3f),
          "floor to light: material %u t %g", hit.material, double(hit.t));
    CHECK(hit.geometric_normal[1] == -1.0f, "the light's normal is -y");
    BpmRay left = make_ray(278, 273, 100, 1, 0, 0);
    tracer.intersect(&left, &hit, 1);
    CHECK(hit.material < s.materials.size() && s.material_names[hit.material] == "red", "+x is the red wall");
}

struct Mean {
    double rgb[3] = {0, 0, 0};
};

Mean mean_of(const Image& img, uint32_t x0, uint32_t x1) {
    Mean m;
    size_t n = 0;
    for (uint32_t y = 0; y < img.height; ++y) {
        for (uint32_t x = x0; x < x1; ++x) {
            for (int c = 0; c < 3; ++c) m.rgb[c] += img.rgb[3 * (size_t(y) * img.width + x) + c];
            ++n;
        }
    }
    for (double& v : m.rgb) v /= double(n);
    return m;
}

void cornell_render_matches_path_tracer() {
    Scene scene = load_obj(scene_path("cornell_box.obj"));
    EmbreeTracer tracer(scene.mesh);
    const BpmTracer table = tracer.callbacks();
    CameraSpec cam = small_camera(scene, 48, 48);

    BpmRenderParams photon;
    bpm_render_params_default(&photon);
    photon.light_paths = 60000;
    photon.samples_per_pixel = 4;
    Renderer pm(scene, cam, photon, table);
    pm.run(24);
    Image a = pm.image();

    BpmRenderParams path = photon;
    path.integrator = BPM_INTEGRATOR_PATH;
    path.samples_per_pixel = 128;
    Renderer pt(scene, cam, path, table);
    pt.run(8);
    Image b = pt.image();

    bool finite = true;
    for (float v : a.rgb) finite &= std::isfinite(v) && v >= 0.0f;
    CHECK(finite, "the photon-mapped image is finite and non-negative");
    Mean ma = mean_of(a, 0, a.width), mb = mean_of(b, 0, b.width);
    for (int c = 0; c < 3; ++c) {
        double rel = std::fabs(ma.rgb[c] - mb.rgb[c]) / mb.rgb[c];
        std::printf("channel %d: photon %.4f path %.4f (%.1f %%)\n", c, ma.rgb[c], mb.rgb[c], 100.0 * rel);
        CHECK(rel < 0.05, "channel %d: photon mean %.4f vs path %.4f", c, ma.rgb[c], mb.rgb[c]);
    }
    // The red wall on the image's left, the green one on its right.
    Mean left = mean_of(a, 0, a.width / 8), right = mean_of(a, a.width - a.width / 8, a.width);
    CHECK(left.rgb[0] > 3.0 * left.rgb[1] && right.rgb[1] > 1.3 * right.rgb[0], "red left (%.3f %.3f), green right (%.3f %.3f)",
          left.rgb[0], left.rgb[1], right.rgb[0], right.rgb[1]);
}

const Tests& all_tests() {
    static const Tests tests = [] {
        Tests t = {
            {"tracer_known_rays", tracer_known_rays},
            {"tracer_batch_equals_single", tracer_batch_equals_single},
            {"tracer_occlusion_agrees", tracer_occlusion_agrees},
            {"tracer_threads", tracer_threads},
            {"tracer_callback_failure", tracer_callback_failure},
            {"scene_materials", scene_materials},
            {"scene_errors", scene_errors},
            {"scene_polygons", scene_polygons},
            {"camera_file", camera_file},
            {"image_files", image_files},
            {"cornell_box_scene", cornell_box_scene},
            {"cornell_render_matches_path_tracer", cornell_render_matches_path_tracer},
        };
        add_job_tests(t);
        return t;
    }();
    return tests;
}

}  // namespace

// `--compare-pfm A B TOL`: exit 0 when the two images have the same size and every value
// differs by at most TOL relative to the larger magnitude (or TOL absolutely below 1).
int compare_pfm(const char* a, const char* b, double tol) {
    Image x = read_pfm(a), y = read_pfm(b);
    if (x.width != y.width || x.height != y.height) {
        std::printf("sizes differ: %ux%u vs %ux%u\n", x.width, x.height, y.width, y.height);
        return 1;
    }
    double worst = 0.0;
    for (size_t k = 0; k < x.rgb.size(); ++k) {
        const double d = std::fabs(double(x.rgb[k]) - double(y.rgb[k]));
        const double scale = std::max({1.0, std::fabs(double(x.rgb[k])), std::fabs(double(y.rgb[k]))});
        worst = std::max(worst, d / scale);
    }
    std::printf("largest relative difference %.3g (tolerance %.3g)\n", worst, tol);
    return worst <= tol ? 0 : 1;
}

int main(int argc, char** argv) {
    if (argc == 5 && std::string(argv[1]) == "--compare-pfm") return compare_pfm(argv[2], argv[3], std::atof(argv[4]));
    const auto& tests = all_tests();
    std::vector<std::string> names;
    for (int i = 1; i < argc; ++i) names.push_back(argv[i]);
    if (names.empty()) {
        for (const auto& t : tests) names.push_back(t.first);
    }
    int passed = 0, failed = 0;
    for (const std::string& name : names) {
        auto it = tests.find(name);
        if (it == tests.end()) {
            std::fprintf(stderr, "unknown test '%s'\n", name.c_str());
            return 2;
        }
        const int before = g_failures;
        try {
            it->second();
        } catch (const std::exception& e) {
            ++g_failures;
            std::fprintf(stderr, "%s: unexpected exception: %s\n", name.c_str(), e.what());
        }
        (g_failures == before ? passed : failed)++;
        std::printf("%s %s\n", g_failures == before ? "ok  " : "FAIL", name.c_str());
    }
    std::printf("%d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
