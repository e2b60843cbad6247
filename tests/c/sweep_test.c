/* A seeded random sweep of the store's C ABI against the brute-force store (issue 13): photon
 * sets at scales from 1e-6 to BPM_MAX_COORD (duplicates, photons on one point, radii up to
 * BPM_MAX_COORD), queried with points and segments around the photons and with extreme
 * coordinates (up to FLT_MAX), by every store kind; every answer must be the brute force's (ids,
 * and for segments the entry parameter, bit for bit). Hostile arguments between the queries
 * must be refused with their own status. Built plain and under ASan + UBSan.
 *
 * BPM_SWEEP_SEED picks another seed; BPM_SWEEP_ROUNDS more rounds (default 64). */
#include <bpm.h>

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static uint64_t rng_state;

static uint64_t next_u64(void) {
    /* splitmix64 */
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double uniform(void) { return (double)(next_u64() >> 11) / 9007199254740992.0; }
static float range(double lo, double hi) { return (float)(lo + (hi - lo) * uniform()); }
static size_t below(size_t n) { return n ? (size_t)(next_u64() % n) : 0; }

/* A coordinate of any magnitude up to `limit`, log-uniform, either sign. */
static float wild(double limit) {
    double e = -6.0 + (log10(limit) + 6.0) * uniform();
    double v = pow(10.0, e);
    if (v > limit) v = limit;
    return (float)(uniform() < 0.5 ? -v : v);
}

static int failures = 0;

#define EXPECT(cond, ...)                                  \
    do {                                                   \
        if (!(cond)) {                                     \
            ++failures;                                    \
            fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__); \
            fprintf(stderr, __VA_ARGS__);                  \
            fprintf(stderr, " (%s)\n", bpm_last_error_message()); \
        }                                                  \
    } while (0)

static int cmp_u32(const void* a, const void* b) {
    uint32_t x = *(const uint32_t*)a, y = *(const uint32_t*)b;
    return x < y ? -1 : x > y;
}

typedef struct {
    uint32_t id;
    float t;
} Hit;

static int cmp_hit(const void* a, const void* b) {
    const Hit* x = (const Hit*)a;
    const Hit* y = (const Hit*)b;
    return x->id < y->id ? -1 : x->id > y->id;
}

enum { MAX_PHOTONS = 400, MAX_HITS = MAX_PHOTONS };

/* The sorted ids a point query returns. */
static size_t point_ids(const BpmStore* s, const float p[3], uint32_t* ids) {
    size_t n = 0;
    BpmStatus st = bpm_store_query_point(s, p, ids, MAX_HITS, &n);
    EXPECT(st == BPM_OK, "point query status %d", (int)st);
    if (st != BPM_OK) return 0;
    qsort(ids, n, sizeof *ids, cmp_u32);
    return n;
}

static size_t segment_hits(const BpmStore* s, const BpmSegment* seg, Hit* hits) {
    uint32_t ids[MAX_HITS];
    float ts[MAX_HITS];
    size_t n = 0;
    BpmStatus st = bpm_store_query_segment(s, seg, ids, ts, MAX_HITS, &n);
    EXPECT(st == BPM_OK, "segment query status %d", (int)st);
    if (st != BPM_OK) return 0;
    for (size_t k = 0; k < n; ++k) {
        hits[k].id = ids[k];
        hits[k].t = ts[k];
    }
    qsort(hits, n, sizeof *hits, cmp_hit);
    return n;
}

/* One photon set at `scale`. */
static size_t photons(float* centers, float* radii, double scale) {
    size_t n = below(MAX_PHOTONS + 1);
    const int shape = (int)below(4);
    for (size_t i = 0; i < n; ++i) {
        for (int k = 0; k < 3; ++k) {
            float c = range(-scale, scale);
            if (shape == 1) c = (float)(scale * 0.25); /* all on one point */
            if (shape == 2 && k == 1) c = 0.0f;         /* on one plane */
            centers[3 * i + k] = c;
        }
        if (shape == 3 && i > 0 && below(3) == 0) memcpy(&centers[3 * i], &centers[3 * (i - 1)], 12); /* duplicates */
        double r = scale * (1e-3 + 0.3 * uniform());
        if (below(50) == 0) r = scale * 10.0;
        if (r > BPM_MAX_COORD) r = BPM_MAX_COORD;
        radii[i] = (float)r;
        if (!(radii[i] > 0.0f)) radii[i] = FLT_MIN;
    }
    if (n > 0 && scale >= 1e17) { /* the extremes that are still accepted */
        centers[0] = (float)BPM_MAX_COORD;
        radii[n - 1] = (float)BPM_MAX_COORD;
    }
    return n;
}

/* A query point: near a photon (inside, on or just outside its sphere), anywhere in the
 * set's box, or extreme. */
static void query_point(const float* centers, const float* radii, size_t n, double scale, float p[3]) {
    const int kind = (int)below(4);
    if (kind == 0 && n > 0) {
        size_t i = below(n);
        float d[3] = {range(-1, 1), range(-1, 1), range(-1, 1)};
        float len = sqrtf(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        if (!(len > 0.0f)) len = 1.0f, d[0] = 1.0f;
        float f = radii[i] * (below(2) ? 1.0f : range(0.9, 1.1)) / len;
        for (int k = 0; k < 3; ++k) p[k] = centers[3 * i + k] + d[k] * f;
    } else if (kind == 3) {
        for (int k = 0; k < 3; ++k) p[k] = below(4) == 0 ? (below(2) ? FLT_MAX : -FLT_MAX) : wild(FLT_MAX);
    } else {
        for (int k = 0; k < 3; ++k) p[k] = range(-1.5 * scale, 1.5 * scale);
    }
}

static void query_segment(const float* centers, size_t n, double scale, BpmSegment* s) {
    const int kind = (int)below(4);
    for (int k = 0; k < 3; ++k) {
        s->origin[k] = range(-2 * scale, 2 * scale);
        s->dir[k] = range(-1, 1);
    }
    s->tmin = 0.0f;
    s->tmax = (float)(4 * scale);
    if (kind == 0 && n > 0) { /* through a photon's centre */
        size_t i = below(n);
        for (int k = 0; k < 3; ++k) s->dir[k] = centers[3 * i + k] - s->origin[k];
        s->tmax = range(0.5, 2.0);
    } else if (kind == 1) { /* extreme origins and lengths within the photon range */
        for (int k = 0; k < 3; ++k) {
            s->origin[k] = wild(BPM_MAX_COORD);
            s->dir[k] = wild(1e6);
        }
        s->tmin = 0.0f;
        s->tmax = wild(1e12);
        if (s->tmax < 0) s->tmax = -s->tmax;
    } else if (kind == 2) { /* zero direction or zero length */
        if (below(2)) memset(s->dir, 0, sizeof s->dir);
        else s->tmax = s->tmin;
    }
}

static void hostile_calls(const BpmStore* s) {
    uint32_t ids[4];
    size_t n = 0;
    const float nan_point[3] = {NAN, 0, 0}, inf_point[3] = {0, INFINITY, 0};
    EXPECT(bpm_store_query_point(s, nan_point, ids, 4, &n) == BPM_ERROR_NON_FINITE, "NaN point");
    EXPECT(bpm_store_query_point(s, inf_point, ids, 4, &n) == BPM_ERROR_NON_FINITE, "infinite point");
    EXPECT(bpm_store_query_point(s, NULL, ids, 4, &n) == BPM_ERROR_NULL_POINTER, "NULL point");
    BpmSegment bad = {{0, 0, 0}, {1, 0, 0}, 2.0f, 1.0f};
    float ts[4];
    EXPECT(bpm_store_query_segment(s, &bad, ids, ts, 4, &n) == BPM_ERROR_INVALID_ARGUMENT, "tmin > tmax");
    bad.tmin = 0.0f;
    bad.tmax = INFINITY;
    EXPECT(bpm_store_query_segment(s, &bad, ids, ts, 4, &n) == BPM_ERROR_NON_FINITE, "infinite tmax");
}

int main(void) {
    const char* env = getenv("BPM_SWEEP_SEED");
    const uint64_t seed = env ? strtoull(env, NULL, 10) : 20261215u;
    const char* rounds_env = getenv("BPM_SWEEP_ROUNDS");
    const int rounds = rounds_env ? atoi(rounds_env) : 64;
    rng_state = seed;
    static float centers[3 * MAX_PHOTONS], radii[MAX_PHOTONS];
    static const uint32_t kinds[] = {BPM_STORE_HASH_TREE, BPM_STORE_KD_TREE, BPM_STORE_HASHED_GRID};
    static const double scales[] = {1e-6, 1e-2, 1.0, 300.0, 1e6, 1e12, 1e17, BPM_MAX_COORD};
    size_t points = 0, segments = 0;
    for (int round = 0; round < rounds; ++round) {
        const double scale = scales[round % (int)(sizeof scales / sizeof *scales)];
        const size_t n = photons(centers, radii, scale);
        BpmStoreParams params;
        BpmStore* brute = NULL;
        BpmStore* stores[3] = {NULL, NULL, NULL};
        bpm_store_params_default(BPM_STORE_BRUTE_FORCE, &params);
        BpmStatus st = bpm_store_build(centers, 12, radii, 4, n, &params, &brute);
        EXPECT(st == BPM_OK, "round %d: brute-force build status %d (scale %g)", round, (int)st, scale);
        if (st != BPM_OK) continue;
        for (int k = 0; k < 3; ++k) {
            bpm_store_params_default(kinds[k], &params);
            params.threads = (uint32_t)below(3);
            st = bpm_store_build(centers, 12, radii, 4, n, &params, &stores[k]);
            EXPECT(st == BPM_OK, "round %d: kind %u build status %d", round, kinds[k], (int)st);
        }
        for (int q = 0; q < 300; ++q) {
            float p[3];
            uint32_t want[MAX_HITS], got[MAX_HITS];
            query_point(centers, radii, n, scale, p);
            const size_t nw = point_ids(brute, p, want);
            for (int k = 0; k < 3; ++k) {
                if (!stores[k]) continue;
                const size_t ng = point_ids(stores[k], p, got);
                EXPECT(ng == nw && memcmp(got, want, nw * sizeof *got) == 0,
                       "round %d (seed %llu, scale %g): kind %u finds %zu photons at (%g, %g, %g), brute force %zu",
                       round, (unsigned long long)seed, scale, kinds[k], ng, p[0], p[1], p[2], nw);
            }
            ++points;
        }
        for (int q = 0; q < 150; ++q) {
            BpmSegment s;
            Hit want[MAX_HITS], got[MAX_HITS];
            query_segment(centers, n, scale, &s);
            const size_t nw = segment_hits(brute, &s, want);
            for (int k = 0; k < 3; ++k) {
                if (!stores[k]) continue;
                const size_t ng = segment_hits(stores[k], &s, got);
                int same = ng == nw;
                for (size_t j = 0; same && j < nw; ++j) {
                    same = got[j].id == want[j].id && memcmp(&got[j].t, &want[j].t, sizeof(float)) == 0;
                }
                EXPECT(same,
                       "round %d (seed %llu, scale %g): kind %u meets %zu photons on the segment (%g %g %g) + t (%g %g %g), "
                       "t in [%g, %g]; brute force %zu",
                       round, (unsigned long long)seed, scale, kinds[k], ng, s.origin[0], s.origin[1], s.origin[2],
                       s.dir[0], s.dir[1], s.dir[2], s.tmin, s.tmax, nw);
            }
            ++segments;
        }
        hostile_calls(brute);
        for (int k = 0; k < 3; ++k) {
            if (stores[k]) hostile_calls(stores[k]);
            bpm_store_release(stores[k]);
        }
        bpm_store_release(brute);
    }
    /* Photons beyond the accepted range are refused, not stored. */
    {
        float c[3] = {2e18f, 0, 0}, r = 1.0f;
        BpmStoreParams params;
        BpmStore* s = NULL;
        bpm_store_params_default(BPM_STORE_HASH_TREE, &params);
        EXPECT(bpm_store_build(c, 12, &r, 4, 1, &params, &s) == BPM_ERROR_NON_FINITE && !s, "centre beyond 1e18");
        c[0] = 0.0f;
        r = 2e18f;
        EXPECT(bpm_store_build(c, 12, &r, 4, 1, &params, &s) == BPM_ERROR_INVALID_RADIUS && !s, "radius beyond 1e18");
        params.grid_cell_scale = 0.001f;
        r = 1.0f;
        EXPECT(bpm_store_build(c, 12, &r, 4, 1, &params, &s) == BPM_ERROR_INVALID_ARGUMENT && !s, "grid_cell_scale");
    }
    printf("sweep: seed %llu, %d rounds, %zu points and %zu segments per kind, %d failures\n",
           (unsigned long long)seed, rounds, points, segments, failures);
    return failures == 0 ? 0 : 1;
}
