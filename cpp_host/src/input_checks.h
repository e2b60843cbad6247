// Checks on scene input files that tinyobjloader does not make: what kind of file a path
// names and how large it is, face indices that overflow, MTL numbers outside float's range,
// polygons that are not convex, and how many warnings a run prints.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace bpm_host {

// Largest files the loader reads: an OBJ, an MTL, a camera sidecar.
constexpr uint64_t kMaxObjBytes = uint64_t(4) << 30;
constexpr uint64_t kMaxMtlBytes = uint64_t(256) << 20;
constexpr uint64_t kMaxCameraBytes = uint64_t(16) << 20;

// Warnings printed in full; the rest are counted in one last line.
constexpr size_t kMaxWarnings = 20;

// Throws SceneError unless `path` names a regular file (not a directory, a device such as
// /dev/zero, or a FIFO) of at most `max_bytes`; `what` names the kind of file in the message.
void check_input_file(const std::string& path, const std::string& what, uint64_t max_bytes);

// What a pass over an OBJ's text finds before tinyobjloader parses it.
struct ObjPrescan {
    std::vector<std::string> mtl_files;      // the `mtllib` files that exist, as opened
    std::vector<std::string> missing_mtls;   // the `mtllib` files that cannot be opened
};

// Reads the OBJ's lines: throws SceneError ("path:line: ...") for a face index that is zero
// or does not fit a 32-bit int (tinyobjloader would wrap 4294967297 to 1), and checks each
// existing `mtllib` file with check_input_file and check_mtl_numbers.
ObjPrescan prescan_obj(const std::string& path);

// Throws SceneError ("path:line: ...") for a number in an MTL statement (Kd, Ke, Ni, ...)
// that is NaN, infinite or outside float's range (tinyobjloader reads them as 0).
void check_mtl_numbers(const std::string& path);

// Triangulates a simple polygon (any winding, convex or not, in any plane) by ear clipping
// in double precision. Appends index triples into `points` to `out` and returns true, or
// returns false for a polygon that is not simple (self-intersecting) or has no area.
bool triangulate_polygon(const std::vector<std::array<double, 3>>& points,
                         std::vector<std::array<uint32_t, 3>>& out);

// True if the polygon is convex (its projection turns one way at every corner).
bool is_convex_polygon(const std::vector<std::array<double, 3>>& points);

// Keeps the first `keep` warnings and replaces the rest by one line that counts them.
void cap_warnings(std::vector<std::string>& warnings, size_t keep = kMaxWarnings);

}  // namespace bpm_host
