// Links the installed bpm from C++17: a store owned by a unique_ptr, a segment query.
#include <bpm.h>

#include <cstdio>
#include <memory>
#include <vector>

int main() {
    std::vector<float> centers = {0, 0, 0, 2, 0, 0, 4, 0, 0, 0, 9, 0};
    const float radius = 0.5f;
    BpmStoreParams params;
    bpm_store_params_default(BPM_STORE_KD_TREE, &params);
    BpmStore* raw = nullptr;
    if (bpm_store_build(centers.data(), 3 * sizeof(float), &radius, 0, 4, &params, &raw) != BPM_OK) return 1;
    std::unique_ptr<BpmStore, decltype(&bpm_store_release)> store(raw, &bpm_store_release);
    BpmSegment seg{};
    seg.origin[0] = -1.0f;
    seg.dir[0] = 1.0f;
    seg.tmin = 0.0f;
    seg.tmax = 10.0f;
    std::vector<uint32_t> ids(8);
    std::vector<float> ts(8);
    size_t count = 0;
    if (bpm_store_query_segment(store.get(), &seg, ids.data(), ts.data(), ids.size(), &count) != BPM_OK) return 1;
    std::printf("segment meets %zu photons\n", count);
    return count == 3 ? 0 : 1;
}
