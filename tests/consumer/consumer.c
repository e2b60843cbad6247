/* Links the installed bpm from C: builds a store and finds the photons around a point. */
#include <bpm.h>
#include <stdio.h>

int main(void) {
    const float centers[] = {0, 0, 0, 1, 0, 0, 5, 5, 5};
    const float radius = 1.5f;
    BpmStoreParams params;
    BpmStore *store = NULL;
    uint32_t ids[8];
    size_t count = 0;
    if (bpm_store_params_default(BPM_STORE_HASH_TREE, &params) != BPM_OK) return 1;
    if (bpm_store_build(centers, 3 * sizeof(float), &radius, 0, 3, &params, &store) != BPM_OK) {
        fprintf(stderr, "build: %s\n", bpm_last_error_message());
        return 1;
    }
    {
        const float p[3] = {0.5f, 0, 0};
        if (bpm_store_query_point(store, p, ids, 8, &count) != BPM_OK) return 1;
    }
    bpm_store_release(store);
    printf("bpm %u.%u: %zu photons contain the point\n", bpm_version() >> 16, (bpm_version() >> 8) & 0xff, count);
    return count == 2 ? 0 : 1;
}
