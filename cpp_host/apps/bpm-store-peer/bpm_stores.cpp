#include "queries.h"

#include <stdexcept>
#include <string>

namespace bpm_host {
namespace {

// A batch call's output (ids in offset ranges, in no order) as sorted per-query sets.
Answers sorted_answers(const std::vector<uint32_t>& ids, const std::vector<size_t>& offsets, size_t n) {
    Answers a;
    for (size_t q = 0; q < n; ++q) {
        const size_t from = a.ids.size();
        a.ids.insert(a.ids.end(), ids.begin() + std::ptrdiff_t(offsets[q]), ids.begin() + std::ptrdiff_t(offsets[q + 1]));
        a.close_query(from);
    }
    return a;
}

}  // namespace

BpmStore* build_bpm(uint32_t kind, const Capture& cap, uint32_t queries) {
    BpmStoreParams params;
    bpm_store_params_default(kind, &params);
    params.threads = 1;
    BpmStore* s = nullptr;
    BpmStatus st =
        bpm_store_build_for(cap.centers.data(), 12, cap.radii.data(), 4, cap.photons(), &params, queries, &s);
    if (st != BPM_OK) throw std::runtime_error(std::string("bpm_store_build_for: ") + bpm_last_error_message());
    return s;
}

Answers bpm_points(const BpmStore* s, const Capture& cap, std::vector<uint32_t>& ids, std::vector<size_t>& offsets) {
    const size_t n = cap.points.size() / 3;
    offsets.resize(n + 1);
    size_t total = 0;
    BpmStatus st = bpm_store_query_points(s, cap.points.data(), 12, n, offsets.data(), ids.data(), ids.size(), &total);
    if (st == BPM_ERROR_BUFFER_TOO_SMALL) {
        ids.resize(total);
        st = bpm_store_query_points(s, cap.points.data(), 12, n, offsets.data(), ids.data(), ids.size(), &total);
    }
    if (st != BPM_OK) throw std::runtime_error(std::string("bpm_store_query_points: ") + bpm_last_error_message());
    return sorted_answers(ids, offsets, n);
}

Answers bpm_segments(const BpmStore* s, const Capture& cap, std::vector<uint32_t>& ids, std::vector<float>& ts,
                     std::vector<size_t>& offsets) {
    const size_t n = cap.segments.size();
    offsets.resize(n + 1);
    ts.resize(ids.size());  // one capacity for both buffers
    size_t total = 0;
    BpmStatus st = bpm_store_query_segments(s, cap.segments.data(), n, offsets.data(), ids.data(), ts.data(), ids.size(),
                                            &total);
    if (st == BPM_ERROR_BUFFER_TOO_SMALL) {
        ids.resize(total);
        ts.resize(total);
        st = bpm_store_query_segments(s, cap.segments.data(), n, offsets.data(), ids.data(), ts.data(), ids.size(),
                                      &total);
    }
    if (st != BPM_OK) throw std::runtime_error(std::string("bpm_store_query_segments: ") + bpm_last_error_message());
    return sorted_answers(ids, offsets, n);
}

}  // namespace bpm_host
