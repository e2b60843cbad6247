/*
 * The store's C API used from C99: every kind against a brute-force loop written here, the
 * batch and callback forms, stats, version, and bad input. Compiled and run by
 * tests/c_program.rs; prints "N passed, M failed" and exits non-zero on any failure.
 */

#include "bpm.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int passed = 0;
static int failed = 0;

#define CHECK(cond, ...)                                                                        \
    do {                                                                                        \
        if (cond) {                                                                             \
            passed++;                                                                           \
        } else {                                                                                \
            failed++;                                                                           \
            fprintf(stderr, "%s:%d: check failed: %s: ", __FILE__, __LINE__, #cond);           \
            fprintf(stderr, __VA_ARGS__);                                                       \
            fprintf(stderr, "\n");                                                              \
        }                                                                                       \
    } while (0)

/* The status is `want`, and a failure left a non-empty message. */
#define CHECK_STATUS(st, want)                                                                  \
    do {                                                                                        \
        BpmStatus st_ = (st);                                                                   \
        CHECK(st_ == (want), "got %s, want %s (%s)", bpm_status_name((int)st_),                 \
              bpm_status_name((int)(want)), bpm_last_error_message());                          \
        if ((want) != BPM_OK) {                                                                 \
            CHECK(strlen(bpm_last_error_message()) > 0, "%s without a message",                 \
                  bpm_status_name((int)(want)));                                                \
        }                                                                                       \
    } while (0)

/* A small seeded generator (32-bit LCG, high 24 bits as a float in [0, 1)). */
static uint32_t rng_state = 12345u;

static float rnd(void) {
    rng_state = rng_state * 1664525u + 1013904223u;
    return (float)(rng_state >> 8) * (1.0f / 16777216.0f);
}

static float rnd_range(float lo, float hi) { return lo + (hi - lo) * rnd(); }

#define N_PHOTONS 400
#define N_POINTS 300
#define N_SEGMENTS 120
#define MAX_HITS 4096

static float centers[N_PHOTONS][3];
static float radii[N_PHOTONS];
static float points[N_POINTS][3];
static BpmSegment segments[N_SEGMENTS];

static void make_data(void) {
    int i;
    for (i = 0; i < N_PHOTONS; i++) {
        int a;
        for (a = 0; a < 3; a++) {
            centers[i][a] = rnd_range(0.0f, 10.0f);
        }
        radii[i] = rnd_range(0.3f, 1.3f);
    }
    /* Random points, photon centres, and points on sphere surfaces along an axis. */
    for (i = 0; i < N_POINTS; i++) {
        int a;
        if (i % 3 == 0) {
            for (a = 0; a < 3; a++) {
                points[i][a] = rnd_range(-1.0f, 11.0f);
            }
        } else {
            int j = (i * 7) % N_PHOTONS;
            for (a = 0; a < 3; a++) {
                points[i][a] = centers[j][a];
            }
            if (i % 3 == 2) {
                points[i][i % 2] += radii[j];
            }
        }
    }
    for (i = 0; i < N_SEGMENTS; i++) {
        int a;
        for (a = 0; a < 3; a++) {
            segments[i].origin[a] = rnd_range(-2.0f, 12.0f);
            segments[i].dir[a] = rnd_range(-1.0f, 1.0f);
        }
        segments[i].tmin = rnd_range(0.0f, 1.0f);
        segments[i].tmax = segments[i].tmin + rnd_range(0.0f, 12.0f);
    }
    /* A zero-length direction and an empty parameter range. */
    memset(segments[0].dir, 0, sizeof segments[0].dir);
    segments[1].tmax = segments[1].tmin;
}

/* The closed-ball predicate, evaluated as the library documents it. */
static int in_ball(const float p[3], int i) {
    float dx = p[0] - centers[i][0];
    float dy = p[1] - centers[i][1];
    float dz = p[2] - centers[i][2];
    float r2 = radii[i] * radii[i];
    return dx * dx + dy * dy + dz * dz <= r2;
}

static int cmp_u32(const void *a, const void *b) {
    uint32_t x = *(const uint32_t *)a;
    uint32_t y = *(const uint32_t *)b;
    return (x > y) - (x < y);
}

/* Sorted hits of point k, from the brute-force loop. */
static size_t brute_point(const float p[3], uint32_t *out) {
    size_t n = 0;
    int i;
    for (i = 0; i < N_PHOTONS; i++) {
        if (in_ball(p, i)) {
            out[n++] = (uint32_t)i;
        }
    }
    return n;
}

static int same_ids(const uint32_t *a, size_t na, const uint32_t *b, size_t nb) {
    return na == nb && (na == 0 || memcmp(a, b, na * sizeof *a) == 0);
}

static BpmStore *build(uint32_t kind) {
    BpmStoreParams params;
    BpmStore *store = NULL;
    CHECK_STATUS(bpm_store_params_default(kind, &params), BPM_OK);
    CHECK_STATUS(bpm_store_build(&centers[0][0], sizeof centers[0], radii, sizeof radii[0],
                                 N_PHOTONS, &params, &store),
                 BPM_OK);
    CHECK(store != NULL, "kind %u", (unsigned)kind);
    return store;
}

static void test_points(BpmStore *store, uint32_t kind) {
    static uint32_t got[MAX_HITS], want[MAX_HITS];
    int k;
    for (k = 0; k < N_POINTS; k++) {
        size_t n = 0;
        size_t nwant = brute_point(points[k], want);
        CHECK_STATUS(bpm_store_query_point(store, points[k], got, MAX_HITS, &n), BPM_OK);
        qsort(got, n, sizeof got[0], cmp_u32);
        CHECK(same_ids(got, n, want, nwant), "kind %u point %d: %zu hits, brute force %zu",
              (unsigned)kind, k, n, nwant);
    }
}

/* Sorted (id, t) pairs of one segment query. */
typedef struct {
    uint32_t id;
    float t;
} Hit;

static int cmp_hit(const void *a, const void *b) {
    return cmp_u32(&((const Hit *)a)->id, &((const Hit *)b)->id);
}

static size_t segment_hits(BpmStore *store, const BpmSegment *s, Hit *out) {
    static uint32_t ids[MAX_HITS];
    static float ts[MAX_HITS];
    size_t n = 0, i;
    CHECK_STATUS(bpm_store_query_segment(store, s, ids, ts, MAX_HITS, &n), BPM_OK);
    for (i = 0; i < n; i++) {
        out[i].id = ids[i];
        out[i].t = ts[i];
    }
    qsort(out, n, sizeof out[0], cmp_hit);
    return n;
}

static void test_segments(BpmStore *store, BpmStore *reference, uint32_t kind) {
    static Hit got[MAX_HITS], want[MAX_HITS];
    int k;
    for (k = 0; k < N_SEGMENTS; k++) {
        size_t n = segment_hits(store, &segments[k], got);
        size_t nwant = segment_hits(reference, &segments[k], want);
        int same = n == nwant;
        size_t i;
        for (i = 0; same && i < n; i++) {
            same = got[i].id == want[i].id && got[i].t == want[i].t;
        }
        CHECK(same, "kind %u segment %d: %zu hits, brute-force store %zu", (unsigned)kind, k, n,
              nwant);
    }
}

/* Batch point queries: a size query, a too-small buffer, then a buffer of the right size. */
static void test_batch(BpmStore *store, uint32_t kind) {
    /* The query points embedded in 16-byte records: x, y, z, and a tag. */
    static float records[N_POINTS][4];
    static size_t offsets[N_POINTS + 1], offsets2[N_POINTS + 1];
    static uint32_t ids[N_POINTS * 64], single[MAX_HITS];
    size_t total = 0, total2 = 0, cap;
    int k;
    for (k = 0; k < N_POINTS; k++) {
        memcpy(records[k], points[k], sizeof points[k]);
        records[k][3] = -1.0f;
    }
    CHECK_STATUS(bpm_store_query_points(store, &records[0][0], sizeof records[0], N_POINTS,
                                        offsets, NULL, 0, &total),
                 BPM_ERROR_BUFFER_TOO_SMALL);
    CHECK(total > 0 && total <= N_POINTS * 64, "kind %u: total %zu", (unsigned)kind, total);
    CHECK(offsets[0] == 0 && offsets[N_POINTS] == total, "offsets [0] %zu [n] %zu", offsets[0],
          offsets[N_POINTS]);
    if (total == 0 || total > N_POINTS * 64) {
        return;
    }

    cap = total / 2;
    memset(ids, 0xff, sizeof ids);
    CHECK_STATUS(bpm_store_query_points(store, &records[0][0], sizeof records[0], N_POINTS,
                                        offsets2, ids, cap, &total2),
                 BPM_ERROR_BUFFER_TOO_SMALL);
    CHECK(total2 == total, "needed %zu, want %zu", total2, total);
    CHECK(memcmp(offsets, offsets2, sizeof offsets) == 0, "offsets of a short buffer differ");
    CHECK(ids[cap] == UINT32_MAX, "wrote past the capacity");

    CHECK_STATUS(bpm_store_query_points(store, &records[0][0], sizeof records[0], N_POINTS,
                                        offsets2, ids, total, &total2),
                 BPM_OK);
    CHECK(total2 == total, "total %zu, want %zu", total2, total);
    for (k = 0; k < N_POINTS; k++) {
        size_t n = 0;
        size_t len = offsets2[k + 1] - offsets2[k];
        CHECK_STATUS(bpm_store_query_point(store, points[k], single, MAX_HITS, &n), BPM_OK);
        CHECK(same_ids(ids + offsets2[k], len, single, n), "kind %u batch query %d differs",
              (unsigned)kind, k);
    }

    /* Segments in one call, with their parameters. */
    {
        static size_t seg_offsets[N_SEGMENTS + 1];
        static uint32_t seg_ids[N_SEGMENTS * 64];
        static float seg_ts[N_SEGMENTS * 64];
        static Hit one[MAX_HITS];
        size_t seg_total = 0;
        BpmStatus st = bpm_store_query_segments(store, segments, N_SEGMENTS, seg_offsets, seg_ids,
                                                seg_ts, N_SEGMENTS * 64, &seg_total);
        CHECK_STATUS(st, BPM_OK);
        if (st == BPM_OK) {
            for (k = 0; k < N_SEGMENTS; k++) {
                size_t n = segment_hits(store, &segments[k], one);
                size_t len = seg_offsets[k + 1] - seg_offsets[k];
                size_t i, found = 0;
                for (i = 0; i < len; i++) {
                    size_t j;
                    for (j = 0; j < n; j++) {
                        if (one[j].id == seg_ids[seg_offsets[k] + i] &&
                            one[j].t == seg_ts[seg_offsets[k] + i]) {
                            found++;
                            break;
                        }
                    }
                }
                CHECK(len == n && found == n, "kind %u batch segment %d differs", (unsigned)kind,
                      k);
            }
        }
    }
}

typedef struct {
    size_t calls;
    size_t stop_after;
    size_t last_query;
    int ordered;
} Walk;

static int on_point(void *user, size_t query_index, uint32_t id) {
    Walk *w = (Walk *)user;
    (void)id;
    if (query_index < w->last_query) {
        w->ordered = 0;
    }
    w->last_query = query_index;
    w->calls++;
    return w->calls >= w->stop_after ? 3 : 0;
}

static int on_segment(void *user, size_t query_index, uint32_t id, float t) {
    Walk *w = (Walk *)user;
    (void)id;
    if (query_index < w->last_query || !(t >= 0.0f)) {
        w->ordered = 0;
    }
    w->last_query = query_index;
    w->calls++;
    return w->calls >= w->stop_after;
}

static void test_callbacks(BpmStore *store) {
    static size_t offsets[N_POINTS + 1], seg_offsets[N_SEGMENTS + 1];
    size_t total = 0, seg_total = 0;
    Walk w;
    (void)bpm_store_query_points(store, &points[0][0], sizeof points[0], N_POINTS, offsets, NULL,
                                 0, &total);
    (void)bpm_store_query_segments(store, segments, N_SEGMENTS, seg_offsets, NULL, NULL, 0,
                                   &seg_total);

    memset(&w, 0, sizeof w);
    w.stop_after = (size_t)-1;
    w.ordered = 1;
    CHECK_STATUS(bpm_store_for_each_point(store, &points[0][0], sizeof points[0], N_POINTS,
                                          on_point, &w),
                 BPM_OK);
    CHECK(w.calls == total && w.ordered, "%zu calls, %zu hits", w.calls, total);

    memset(&w, 0, sizeof w);
    w.stop_after = 4;
    w.ordered = 1;
    CHECK_STATUS(bpm_store_for_each_point(store, &points[0][0], sizeof points[0], N_POINTS,
                                          on_point, &w),
                 BPM_ERROR_CANCELLED);
    CHECK(w.calls == 4, "%zu calls after cancelling at 4", w.calls);

    memset(&w, 0, sizeof w);
    w.stop_after = (size_t)-1;
    w.ordered = 1;
    CHECK_STATUS(bpm_store_for_each_segment(store, segments, N_SEGMENTS, on_segment, &w), BPM_OK);
    CHECK(w.calls == seg_total && w.ordered, "%zu calls, %zu hits", w.calls, seg_total);

    memset(&w, 0, sizeof w);
    w.stop_after = 2;
    w.ordered = 1;
    CHECK_STATUS(bpm_store_for_each_segment(store, segments, N_SEGMENTS, on_segment, &w),
                 BPM_ERROR_CANCELLED);
    CHECK(w.calls == 2, "%zu calls after cancelling at 2", w.calls);

    CHECK_STATUS(bpm_store_for_each_point(store, &points[0][0], sizeof points[0], N_POINTS, NULL,
                                          &w),
                 BPM_ERROR_NULL_POINTER);
}

static void test_stats(BpmStore *store, uint32_t kind) {
    BpmStoreStats stats;
    CHECK_STATUS(bpm_store_stats(store, &stats), BPM_OK);
    CHECK(stats.kind == kind, "kind %u, want %u", (unsigned)stats.kind, (unsigned)kind);
    CHECK(stats.photons == N_PHOTONS, "photons %llu", (unsigned long long)stats.photons);
    CHECK(stats.bytes >= (uint64_t)N_PHOTONS * 16, "bytes %llu", (unsigned long long)stats.bytes);
    CHECK_STATUS(bpm_store_stats(store, NULL), BPM_ERROR_NULL_POINTER);
}

static void test_bad_input(void) {
    static float bad_centers[N_PHOTONS][3];
    static float bad_radii[N_PHOTONS];
    BpmStoreParams params;
    BpmStore *store = NULL;
    const float nan_point[3] = {1.0f, NAN, 2.0f};
    BpmSegment backwards = {{0.0f, 0.0f, 0.0f}, {1.0f, 0.0f, 0.0f}, 2.0f, 1.0f};
    uint32_t ids[8];
    size_t n = 0;

    CHECK_STATUS(bpm_store_params_default(BPM_STORE_HASH_TREE, &params), BPM_OK);
    bpm_clear_error();
    CHECK(strcmp(bpm_last_error_message(), "") == 0, "message after clearing");

    CHECK_STATUS(bpm_store_build(&centers[0][0], 12, radii, 4, N_PHOTONS, &params, NULL),
                 BPM_ERROR_NULL_POINTER);
    CHECK_STATUS(bpm_store_build(NULL, 12, radii, 4, N_PHOTONS, &params, &store),
                 BPM_ERROR_NULL_POINTER);
    CHECK_STATUS(bpm_store_build(&centers[0][0], 12, radii, 4, N_PHOTONS, NULL, &store),
                 BPM_ERROR_NULL_POINTER);

    memcpy(bad_centers, centers, sizeof centers);
    bad_centers[17][2] = NAN;
    CHECK_STATUS(bpm_store_build(&bad_centers[0][0], 12, radii, 4, N_PHOTONS, &params, &store),
                 BPM_ERROR_NON_FINITE);
    CHECK(strstr(bpm_last_error_message(), "17") != NULL, "message %s",
          bpm_last_error_message());
    bad_centers[17][2] = INFINITY;
    CHECK_STATUS(bpm_store_build(&bad_centers[0][0], 12, radii, 4, N_PHOTONS, &params, &store),
                 BPM_ERROR_NON_FINITE);

    memcpy(bad_radii, radii, sizeof radii);
    bad_radii[3] = 0.0f;
    CHECK_STATUS(bpm_store_build(&centers[0][0], 12, bad_radii, 4, N_PHOTONS, &params, &store),
                 BPM_ERROR_INVALID_RADIUS);
    bad_radii[3] = -1.0f;
    CHECK_STATUS(bpm_store_build(&centers[0][0], 12, bad_radii, 4, N_PHOTONS, &params, &store),
                 BPM_ERROR_INVALID_RADIUS);

    CHECK_STATUS(bpm_store_build(&centers[0][0], 10, radii, 4, N_PHOTONS, &params, &store),
                 BPM_ERROR_INVALID_STRIDE);
    CHECK_STATUS(bpm_store_build(&centers[0][0], 12, radii, 2, N_PHOTONS, &params, &store),
                 BPM_ERROR_INVALID_STRIDE);
    CHECK_STATUS(bpm_store_build(&centers[0][0], 12, radii, 4, (size_t)-1, &params, &store),
                 BPM_ERROR_COUNT_OVERFLOW);

    CHECK_STATUS(bpm_store_params_default(99, &params), BPM_ERROR_UNKNOWN_KIND);
    params.kind = 99;
    CHECK_STATUS(bpm_store_build(&centers[0][0], 12, radii, 4, N_PHOTONS, &params, &store),
                 BPM_ERROR_UNKNOWN_KIND);
    CHECK(store == NULL, "out_store written on failure");

    /* An empty store is valid, with NULL arrays. */
    CHECK_STATUS(bpm_store_params_default(BPM_STORE_KD_TREE, &params), BPM_OK);
    CHECK_STATUS(bpm_store_build(NULL, 12, NULL, 0, 0, &params, &store), BPM_OK);
    CHECK_STATUS(bpm_store_query_point(store, nan_point, ids, 8, &n), BPM_ERROR_NON_FINITE);
    CHECK_STATUS(bpm_store_query_segment(store, &backwards, ids, NULL, 8, &n),
                 BPM_ERROR_INVALID_ARGUMENT);
    CHECK_STATUS(bpm_store_query_point(store, centers[0], ids, 8, &n), BPM_OK);
    CHECK(n == 0, "%zu hits in an empty store", n);
    CHECK_STATUS(bpm_store_query_point(NULL, centers[0], ids, 8, &n), BPM_ERROR_NULL_POINTER);
    CHECK_STATUS(bpm_store_query_point(store, centers[0], NULL, 8, &n), BPM_ERROR_NULL_POINTER);
    bpm_store_release(store);
    bpm_store_release(NULL);
}

static void test_short_single_buffer(BpmStore *store) {
    /* Photon 0's centre lies in its own ball at least. */
    uint32_t ids[MAX_HITS];
    size_t n = 0, m = 0;
    CHECK_STATUS(bpm_store_query_point(store, centers[0], NULL, 0, &n), BPM_ERROR_BUFFER_TOO_SMALL);
    CHECK(n >= 1, "%zu hits at a photon centre", n);
    CHECK(strstr(bpm_last_error_message(), "capacity") != NULL, "message %s",
          bpm_last_error_message());
    CHECK_STATUS(bpm_store_query_point(store, centers[0], ids, n, &m), BPM_OK);
    CHECK(m == n, "%zu hits, then %zu", n, m);
}

/* A hash tree built for one kind of query answers both, exactly; an unknown kind is refused. */
static void test_built_for_queries(BpmStore *reference) {
    static const uint32_t queries[2] = {BPM_QUERIES_POINTS, BPM_QUERIES_SEGMENTS};
    BpmStoreParams params;
    BpmStoreStats full, one;
    BpmStore *store = NULL;
    int q;
    CHECK_STATUS(bpm_store_params_default(BPM_STORE_HASH_TREE, &params), BPM_OK);
    store = build(BPM_STORE_HASH_TREE);
    CHECK_STATUS(bpm_store_stats(store, &full), BPM_OK);
    bpm_store_release(store);
    for (q = 0; q < 2; q++) {
        store = NULL;
        CHECK_STATUS(bpm_store_build_for(&centers[0][0], sizeof centers[0], radii, sizeof radii[0],
                                         N_PHOTONS, &params, queries[q], &store),
                     BPM_OK);
        CHECK(store != NULL, "queries %u", (unsigned)queries[q]);
        if (store == NULL) {
            continue;
        }
        test_points(store, BPM_STORE_HASH_TREE);
        test_segments(store, reference, BPM_STORE_HASH_TREE);
        CHECK_STATUS(bpm_store_stats(store, &one), BPM_OK);
        CHECK(one.bytes < full.bytes, "queries %u: %llu bytes, both kinds %llu",
              (unsigned)queries[q], (unsigned long long)one.bytes,
              (unsigned long long)full.bytes);
        bpm_store_release(store);
    }
    store = NULL;
    CHECK_STATUS(bpm_store_build_for(&centers[0][0], 12, radii, 4, N_PHOTONS, &params, 3, &store),
                 BPM_ERROR_INVALID_ARGUMENT);
    CHECK(store == NULL, "a refused build writes no store");
    CHECK(strstr(bpm_last_error_message(), "BPM_QUERIES_POINTS") != NULL, "%s",
          bpm_last_error_message());
}

int main(void) {
    static const uint32_t kinds[4] = {BPM_STORE_HASH_TREE, BPM_STORE_KD_TREE,
                                      BPM_STORE_HASHED_GRID, BPM_STORE_BRUTE_FORCE};
    BpmStore *reference;
    int k;
    uint32_t v = bpm_version();

    CHECK(v == ((uint32_t)BPM_VERSION_MAJOR << 16 | (uint32_t)BPM_VERSION_MINOR << 8 |
                (uint32_t)BPM_VERSION_PATCH),
          "bpm_version() = 0x%06x", (unsigned)v);
    CHECK(strcmp(bpm_status_name(BPM_ERROR_CANCELLED), "BPM_ERROR_CANCELLED") == 0, "%s",
          bpm_status_name(BPM_ERROR_CANCELLED));

    make_data();
    reference = build(BPM_STORE_BRUTE_FORCE);
    for (k = 0; k < 4; k++) {
        BpmStore *store = build(kinds[k]);
        if (store == NULL) {
            continue;
        }
        test_points(store, kinds[k]);
        test_segments(store, reference, kinds[k]);
        test_batch(store, kinds[k]);
        test_callbacks(store);
        test_stats(store, kinds[k]);
        test_short_single_buffer(store);
        bpm_store_release(store);
    }
    test_built_for_queries(reference);
    bpm_store_release(reference);
    test_bad_input();

    printf("%d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
