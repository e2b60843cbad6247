/* The renderer's C API from C: a tiny exhaustive triangle tracer as the host, a closed
 * diffuse box that emits everywhere (radiance inside: Le / (1 - albedo) = 2), both
 * integrators, and the refused inputs. Prints "N passed, M failed". */
#include "bpm.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static int passed = 0, failed = 0;

#define CHECK(cond, ...)                                                   \
    do {                                                                   \
        if (cond) {                                                        \
            passed++;                                                      \
        } else {                                                           \
            failed++;                                                      \
            fprintf(stderr, "%s:%d: ", __FILE__, __LINE__);                \
            fprintf(stderr, __VA_ARGS__);                                  \
            fprintf(stderr, " (last error: %s)\n", bpm_last_error_message()); \
        }                                                                  \
    } while (0)

typedef struct { float v[3][3]; } Triangle;

typedef struct {
    Triangle tris[12];
    int count;
    int fail_with;
} Host;

static void sub(const float *a, const float *b, float *o) { o[0] = a[0] - b[0]; o[1] = a[1] - b[1]; o[2] = a[2] - b[2]; }
static void cross(const float *a, const float *b, float *o) {
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}
static float dot(const float *a, const float *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/* Moller-Trumbore; returns t in (tmin, tmax) or -1. */
static float hit_triangle(const BpmRay *r, const Triangle *t) {
    float e1[3], e2[3], p[3], s[3], q[3];
    sub(t->v[1], t->v[0], e1);
    sub(t->v[2], t->v[0], e2);
    cross(r->dir, e2, p);
    float det = dot(e1, p);
    if (fabsf(det) < 1e-12f) return -1.0f;
    float inv = 1.0f / det;
    sub(r->origin, t->v[0], s);
    float u = dot(s, p) * inv;
    if (u < 0.0f || u > 1.0f) return -1.0f;
    cross(s, e1, q);
    float v = dot(r->dir, q) * inv;
    if (v < 0.0f || u + v > 1.0f) return -1.0f;
    float tt = dot(e2, q) * inv;
    return (tt > r->tmin && tt < r->tmax) ? tt : -1.0f;
}

static int intersect(void *ctx, const BpmRay *rays, BpmHit *hits, size_t n) {
    const Host *h = ctx;
    if (h->fail_with) return h->fail_with;
    for (size_t k = 0; k < n; k++) {
        BpmHit best;
        memset(&best, 0, sizeof best);
        best.material = BPM_MISS;
        float tmax = rays[k].tmax;
        for (int i = 0; i < h->count; i++) {
            BpmRay r = rays[k];
            r.tmax = tmax;
            float t = hit_triangle(&r, &h->tris[i]);
            if (t > 0.0f) {
                float e1[3], e2[3], nrm[3];
                sub(h->tris[i].v[1], h->tris[i].v[0], e1);
                sub(h->tris[i].v[2], h->tris[i].v[0], e2);
                cross(e1, e2, nrm);
                float len = sqrtf(dot(nrm, nrm));
                tmax = t;
                best.t = t;
                best.material = 0;
                for (int a = 0; a < 3; a++) {
                    best.position[a] = rays[k].origin[a] + rays[k].dir[a] * t;
                    best.geometric_normal[a] = nrm[a] / len;
                    best.shading_normal[a] = nrm[a] / len;
                }
            }
        }
        hits[k] = best;
    }
    return 0;
}

static int occluded(void *ctx, const BpmRay *rays, uint8_t *flags, size_t n) {
    const Host *h = ctx;
    if (h->fail_with) return h->fail_with;
    for (size_t k = 0; k < n; k++) {
        flags[k] = 0;
        for (int i = 0; i < h->count; i++) {
            if (hit_triangle(&rays[k], &h->tris[i]) > 0.0f) {
                flags[k] = 1;
                break;
            }
        }
    }
    return 0;
}

/* The six inward-facing faces of [-1, 1]^3 as twelve triangles. */
static void build_box(Host *h) {
    static const int faces[6][4][3] = {
        {{-1, -1, -1}, {-1, -1, 1}, {-1, 1, 1}, {-1, 1, -1}},
        {{1, -1, -1}, {1, 1, -1}, {1, 1, 1}, {1, -1, 1}},
        {{-1, -1, -1}, {1, -1, -1}, {1, -1, 1}, {-1, -1, 1}},
        {{-1, 1, -1}, {-1, 1, 1}, {1, 1, 1}, {1, 1, -1}},
        {{-1, -1, -1}, {-1, 1, -1}, {1, 1, -1}, {1, -1, -1}},
        {{-1, -1, 1}, {1, -1, 1}, {1, 1, 1}, {-1, 1, 1}},
    };
    h->count = 0;
    for (int f = 0; f < 6; f++) {
        const int idx[2][3] = {{0, 1, 2}, {0, 2, 3}};
        for (int t = 0; t < 2; t++) {
            Triangle *tri = &h->tris[h->count++];
            for (int c = 0; c < 3; c++)
                for (int a = 0; a < 3; a++) tri->v[c][a] = (float)faces[f][idx[t][c]][a];
            /* Turn the normal inwards (towards the origin). */
            float e1[3], e2[3], nrm[3];
            sub(tri->v[1], tri->v[0], e1);
            sub(tri->v[2], tri->v[0], e2);
            cross(e1, e2, nrm);
            if (dot(nrm, tri->v[0]) > 0.0f) {
                float tmp[3];
                memcpy(tmp, tri->v[1], sizeof tmp);
                memcpy(tri->v[1], tri->v[2], sizeof tmp);
                memcpy(tri->v[2], tmp, sizeof tmp);
            }
        }
    }
}

int main(void) {
    Host host;
    memset(&host, 0, sizeof host);
    build_box(&host);
    BpmEmitter emitters[12];
    for (int i = 0; i < 12; i++) {
        emitters[i].kind = BPM_EMITTER_TRIANGLE;
        emitters[i].material = 0;
        memcpy(emitters[i].vertices, host.tris[i].v, sizeof emitters[i].vertices);
        for (int a = 0; a < 3; a++) emitters[i].radiance[a] = 1.0f;
    }
    BpmMaterial material = {BPM_MATERIAL_DIFFUSE, {0.5f, 0.5f, 0.5f}, 1.5f, 0.5f, {1.0f, 1.0f, 1.0f}, 0, BPM_VACUUM};
    BpmScene scene;
    memset(&scene, 0, sizeof scene);
    BpmCamera camera = {{0, 0, 0}, {0, 0, 1}, {0, 1, 0}, 60.0f, 16, 16};
    scene.camera = camera;
    scene.materials = &material;
    scene.material_count = 1;
    scene.emitters = emitters;
    scene.emitter_count = 12;
    BpmTracer tracer = {&host, intersect, occluded};

    for (uint32_t integrator = BPM_INTEGRATOR_PHOTON; integrator <= BPM_INTEGRATOR_PATH; integrator++) {
        BpmRenderParams params;
        CHECK(bpm_render_params_default(&params) == BPM_OK, "params default");
        params.integrator = integrator;
        params.light_paths = 20000;
        params.max_depth = 40;
        params.radius_scale = 1.5f;
        params.samples_per_pixel = integrator == BPM_INTEGRATOR_PATH ? 16 : 1;
        BpmRenderer *r = NULL;
        CHECK(bpm_renderer_create(&scene, &params, &tracer, &r) == BPM_OK && r != NULL, "create");
        if (!r) continue;
        CHECK(bpm_renderer_run_phases(r, 3, NULL, NULL) == BPM_OK, "run");
        static float rgb[16 * 16 * 3];
        CHECK(bpm_renderer_image(r, rgb, 16 * 16 * 3) == BPM_OK, "image");
        double sum = 0;
        for (int i = 0; i < 16 * 16 * 3; i++) sum += rgb[i];
        double mean = sum / (16 * 16 * 3);
        CHECK(fabs(mean - 2.0) < 0.08, "integrator %u: mean radiance %f, expected 2", (unsigned)integrator, mean);
        BpmRenderStats stats;
        CHECK(bpm_renderer_stats(r, &stats) == BPM_OK && stats.phases == 3, "stats");
        CHECK(bpm_renderer_image(r, rgb, 10) == BPM_ERROR_BUFFER_TOO_SMALL, "short image buffer");
        bpm_renderer_release(r);
    }

    /* Refused inputs, each with its status and a message. */
    BpmRenderParams params;
    bpm_render_params_default(&params);
    BpmRenderer *r = NULL;
    CHECK(bpm_renderer_create(NULL, &params, &tracer, &r) == BPM_ERROR_NULL_POINTER && r == NULL, "NULL scene");
    CHECK(strlen(bpm_last_error_message()) > 0, "a message");
    BpmScene bad = scene;
    bad.camera.width = 0;
    CHECK(bpm_renderer_create(&bad, &params, &tracer, &r) == BPM_ERROR_INVALID_ARGUMENT, "zero-size image");
    BpmMaterial unknown = material;
    unknown.kind = 77;
    bad = scene;
    bad.materials = &unknown;
    CHECK(bpm_renderer_create(&bad, &params, &tracer, &r) == BPM_ERROR_UNKNOWN_KIND, "unknown material");
    BpmEmitter nan_emitter = emitters[0];
    nan_emitter.vertices[1][2] = NAN;
    bad = scene;
    bad.emitters = &nan_emitter;
    bad.emitter_count = 1;
    CHECK(bpm_renderer_create(&bad, &params, &tracer, &r) == BPM_ERROR_NON_FINITE, "NaN vertex");

    /* Phases by index: NULL and index 0 refused; a given index runs. */
    CHECK(bpm_renderer_run_phase_index(NULL, 1) == BPM_ERROR_NULL_POINTER, "run_phase_index NULL");
    CHECK(bpm_renderer_create(&scene, &params, &tracer, &r) == BPM_OK, "create for indices");
    CHECK(bpm_renderer_run_phase_index(r, 0) == BPM_ERROR_INVALID_ARGUMENT, "index 0");
    CHECK(bpm_renderer_run_phase_index(r, 5) == BPM_OK, "index 5");
    {
        BpmRenderStats stats;
        CHECK(bpm_renderer_stats(r, &stats) == BPM_OK && stats.phases == 1, "one phase by index");
    }
    bpm_renderer_release(r);
    r = NULL;

    /* Media: the box filled with fog renders; bad media are refused. */
    BpmMedium fog = {{0.05f, 0.05f, 0.05f}, {0.2f, 0.2f, 0.2f}, 0.3f};
    BpmScene foggy = scene;
    foggy.media = &fog;
    foggy.medium_count = 1;
    foggy.ambient_medium = 1;
    params.light_paths = 5000;
    CHECK(bpm_renderer_create(&foggy, &params, &tracer, &r) == BPM_OK, "create in fog");
    CHECK(bpm_renderer_run_phases(r, 2, NULL, NULL) == BPM_OK, "phases in fog");
    {
        float rgb[16 * 16 * 3];
        BpmRenderStats stats;
        CHECK(bpm_renderer_image(r, rgb, 16 * 16 * 3) == BPM_OK && isfinite(rgb[0]) && rgb[0] > 0.0f, "fog image");
        CHECK(bpm_renderer_stats(r, &stats) == BPM_OK && stats.volume_photons > 0, "volume photons");
    }
    CHECK(bpm_renderer_write_volume_capture(r, "/nonexistent-dir/v.capture") == BPM_ERROR_INVALID_ARGUMENT,
          "no volume capture without capture on");
    CHECK(bpm_renderer_set_capture(r, 1) == BPM_OK && bpm_renderer_run_phases(r, 1, NULL, NULL) == BPM_OK, "capture");
    CHECK(bpm_renderer_write_volume_capture(r, "/nonexistent-dir/v.capture") == BPM_ERROR_IO, "volume capture: IO error");
    bpm_renderer_release(r);
    r = NULL;
    BpmMedium bad_medium = fog;
    bad_medium.sigma_s[1] = -1.0f;
    bad = foggy;
    bad.media = &bad_medium;
    CHECK(bpm_renderer_create(&bad, &params, &tracer, &r) == BPM_ERROR_INVALID_ARGUMENT && r == NULL, "negative sigma_s");
    bad_medium = fog;
    bad_medium.g = NAN;
    CHECK(bpm_renderer_create(&bad, &params, &tracer, &r) == BPM_ERROR_NON_FINITE, "NaN g");
    bad_medium.g = 1.0f;
    CHECK(bpm_renderer_create(&bad, &params, &tracer, &r) == BPM_ERROR_INVALID_ARGUMENT, "g = 1");
    bad = foggy;
    bad.ambient_medium = 2;
    CHECK(bpm_renderer_create(&bad, &params, &tracer, &r) == BPM_ERROR_INVALID_ARGUMENT, "ambient id out of range");
    bad.ambient_medium = 1;
    bad.media = NULL;
    CHECK(bpm_renderer_create(&bad, &params, &tracer, &r) == BPM_ERROR_NULL_POINTER, "NULL media");
    BpmMaterial boundary = material;
    boundary.medium_boundary = 1;
    boundary.interior_medium = 5;
    bad = foggy;
    bad.materials = &boundary;
    CHECK(bpm_renderer_create(&bad, &params, &tracer, &r) == BPM_ERROR_INVALID_ARGUMENT, "interior id out of range");

    /* A failing host callback stops the phase. */
    host.fail_with = 3;
    params.light_paths = 100;
    CHECK(bpm_renderer_create(&scene, &params, &tracer, &r) == BPM_OK, "create");
    CHECK(bpm_renderer_run_phases(r, 1, NULL, NULL) == BPM_ERROR_CALLBACK_FAILED, "callback failure");
    CHECK(strstr(bpm_last_error_message(), "status 3") != NULL, "message names the status");
    bpm_renderer_release(r);
    bpm_renderer_release(NULL);

    printf("%d passed, %d failed\n", passed, failed);
    return failed != 0;
}
