// bpm-store-peer's two ways of answering a capture's queries: bpm's stores through their batch
// calls, and Embree 3 over the same spheres. Both give sorted id sets per query.
#pragma once

#include "bpm.h"
#include "capture.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace bpm_host {

// Answers as sorted id lists per query, in CSR form.
struct Answers {
    std::vector<size_t> offsets{0};
    std::vector<uint32_t> ids;

    void close_query(size_t from) {
        std::sort(ids.begin() + std::ptrdiff_t(from), ids.end());
        offsets.push_back(ids.size());
    }
    bool operator==(const Answers& o) const { return offsets == o.offsets && ids == o.ids; }
};

// The capture's spheres as Embree user geometry (one thread, high build quality).
struct EmbreeSpheres {
    const Capture* cap;
    RTCDevice device = nullptr;
    RTCScene scene = nullptr;
};

EmbreeSpheres build_embree(const Capture& cap);
// rtcPointQuery with radius 0 per light hit, testing d^2 <= r^2 as bpm does.
Answers embree_points(const EmbreeSpheres& e, const Capture& cap);
// rtcIntersect1 per segment, with a callback that records and rejects every sphere it meets.
Answers embree_segments(const EmbreeSpheres& e, const Capture& cap);

// A store of `kind` over the capture's photons, built on one thread for `queries` (one of
// BPM_QUERIES_*; it answers both kinds either way).
BpmStore* build_bpm(uint32_t kind, const Capture& cap, uint32_t queries = BPM_QUERIES_POINTS_AND_SEGMENTS);
// The batch queries; `ids`, `ts` and `offsets` are reused buffers (grown when too small).
Answers bpm_points(const BpmStore* s, const Capture& cap, std::vector<uint32_t>& ids, std::vector<size_t>& offsets);
Answers bpm_segments(const BpmStore* s, const Capture& cap, std::vector<uint32_t>& ids, std::vector<float>& ts,
                     std::vector<size_t>& offsets);

}  // namespace bpm_host
