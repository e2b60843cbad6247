#include "input_checks.h"

#include "scene.h"

#include <sys/stat.h>

#include <cerrno>
#include <cfloat>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace bpm_host {
namespace {

using P3 = std::array<double, 3>;

std::string where(const std::string& path, size_t line) { return path + ":" + std::to_string(line) + ": "; }

std::string directory_of(const std::string& path) {
    size_t slash = path.find_last_of('/');
    return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

// The face index part `s` (one of v, vt, vn), or a SceneError.
void check_index(const std::string& s, const std::string& at) {
    errno = 0;
    char* end = nullptr;
    long long v = std::strtoll(s.c_str(), &end, 10);
    if (end == s.c_str() || *end != '\0') throw SceneError(at + "face index '" + s + "' is not an integer");
    if (errno == ERANGE || v == 0 || v > INT_MAX || v < -static_cast<long long>(INT_MAX)) {
        throw SceneError(at + "face index " + s + " is out of range (1.." + std::to_string(INT_MAX) +
                         ", or negative for relative indices)");
    }
}

// The polygon in 2D: dropping the axis along which its (Newell) normal is largest.
std::vector<std::array<double, 2>> project(const std::vector<P3>& p, double& area2) {
    P3 n{0.0, 0.0, 0.0};
    for (size_t i = 0; i < p.size(); ++i) {
        const P3& a = p[i];
        const P3& b = p[(i + 1) % p.size()];
        n[0] += (a[1] - b[1]) * (a[2] + b[2]);
        n[1] += (a[2] - b[2]) * (a[0] + b[0]);
        n[2] += (a[0] - b[0]) * (a[1] + b[1]);
    }
    int axis = 0;
    for (int k = 1; k < 3; ++k) {
        if (std::fabs(n[k]) > std::fabs(n[axis])) axis = k;
    }
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    std::vector<std::array<double, 2>> q(p.size());
    area2 = 0.0;
    for (size_t i = 0; i < p.size(); ++i) {
        q[i] = {p[i][u], p[i][v]};
    }
    for (size_t i = 0; i < q.size(); ++i) {
        const auto& a = q[i];
        const auto& b = q[(i + 1) % q.size()];
        area2 += a[0] * b[1] - b[0] * a[1];
    }
    return q;
}

double cross2(const std::array<double, 2>& o, const std::array<double, 2>& a, const std::array<double, 2>& b) {
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
}

// Whether `p` lies inside or on triangle abc of orientation `sign`.
bool in_triangle(const std::array<double, 2>& p, const std::array<double, 2>& a, const std::array<double, 2>& b,
                 const std::array<double, 2>& c, double sign) {
    return sign * cross2(a, b, p) >= 0.0 && sign * cross2(b, c, p) >= 0.0 && sign * cross2(c, a, p) >= 0.0;
}

// Whether segments ab and cd cross at a point inside both.
bool proper_cross(const std::array<double, 2>& a, const std::array<double, 2>& b, const std::array<double, 2>& c,
                  const std::array<double, 2>& d) {
    double d1 = cross2(a, b, c), d2 = cross2(a, b, d), d3 = cross2(c, d, a), d4 = cross2(c, d, b);
    return ((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0));
}

}  // namespace

void check_input_file(const std::string& path, const std::string& what, uint64_t max_bytes) {
    struct stat st {};
    if (stat(path.c_str(), &st) != 0) throw SceneError(path + ": cannot open the " + what);
    if (S_ISDIR(st.st_mode)) throw SceneError(path + ": is a directory, not " + what);
    if (!S_ISREG(st.st_mode)) {
        throw SceneError(path + ": is not a regular file (a device, a pipe or a socket), not " + what);
    }
    if (static_cast<uint64_t>(st.st_size) > max_bytes) {
        throw SceneError(path + ": " + std::to_string(st.st_size) + " bytes is larger than the " +
                         std::to_string(max_bytes) + " bytes read at most for " + what);
    }
}

ObjPrescan prescan_obj(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw SceneError(path + ": cannot open the file");
    ObjPrescan out;
    size_t line_no = 0;
    for (std::string line; std::getline(in, line);) {
        ++line_no;
        size_t a = line.find_first_not_of(" \t");
        if (a == std::string::npos) continue;
        const char c0 = line[a];
        if (c0 != 'f' && c0 != 'm' && c0 != 'l' && c0 != 'p') continue;
        std::istringstream ss(line.substr(a, line.find('#', a) - a));
        std::string key;
        ss >> key;
        if (key == "f" || key == "l" || key == "p") {
            const std::string at = where(path, line_no);
            for (std::string tok; ss >> tok;) {
                size_t start = 0;
                while (start <= tok.size()) {
                    size_t slash = tok.find('/', start);
                    std::string part = tok.substr(start, slash == std::string::npos ? std::string::npos : slash - start);
                    if (!part.empty()) check_index(part, at);
                    if (slash == std::string::npos) break;
                    start = slash + 1;
                }
            }
        } else if (key == "mtllib") {
            for (std::string name; ss >> name;) {
                const std::string mtl = name.front() == '/' ? name : directory_of(path) + name;
                std::ifstream probe(mtl);
                if (!probe) {
                    out.missing_mtls.push_back(mtl);
                    continue;
                }
                check_input_file(mtl, "an MTL file", kMaxMtlBytes);
                check_mtl_numbers(mtl);
                out.mtl_files.push_back(mtl);
            }
        }
    }
    if (in.bad()) throw SceneError(path + ": read error");
    return out;
}

void check_mtl_numbers(const std::string& path) {
    static const char* const numeric[] = {"Ka", "Kd", "Ks", "Ke", "Kt", "Tf", "Ns", "Ni", "d", "Tr",
                                          "Pr", "Pm", "Ps", "Pc", "Pcr", "aniso", "anisor", "illum"};
    std::ifstream in(path);
    if (!in) throw SceneError(path + ": cannot open the MTL file");
    size_t line_no = 0;
    for (std::string line; std::getline(in, line);) {
        ++line_no;
        std::istringstream ss(line.substr(0, line.find('#')));
        std::string key;
        if (!(ss >> key)) continue;
        bool is_numeric = false;
        for (const char* k : numeric) is_numeric |= key == k;
        if (!is_numeric) continue;
        for (std::string tok; ss >> tok;) {
            errno = 0;
            char* end = nullptr;
            double v = std::strtod(tok.c_str(), &end);
            if (end == tok.c_str()) continue;  // a word (Tf xyz, spectral file names)
            if (!std::isfinite(v) || std::fabs(v) > FLT_MAX || (errno == ERANGE && std::fabs(v) > 1.0)) {
                throw SceneError(where(path, line_no) + "'" + key + "' value '" + tok +
                                 "' is not a finite number in float's range");
            }
        }
    }
}

bool is_convex_polygon(const std::vector<P3>& points) {
    double area2 = 0.0;
    auto q = project(points, area2);
    const double sign = area2 >= 0.0 ? 1.0 : -1.0;
    const size_t n = q.size();
    for (size_t i = 0; i < n; ++i) {
        if (sign * cross2(q[i], q[(i + 1) % n], q[(i + 2) % n]) < 0.0) return false;
    }
    return true;
}

bool triangulate_polygon(const std::vector<P3>& points, std::vector<std::array<uint32_t, 3>>& out) {
    const size_t n = points.size();
    if (n < 3) return false;
    double area2 = 0.0;
    auto q = project(points, area2);
    if (!(std::fabs(area2) > 0.0) || !std::isfinite(area2)) return false;
    // A simple polygon's edges cross nowhere but at shared corners.
    for (size_t i = 0; i < n; ++i) {
        for (size_t j = i + 2; j < n; ++j) {
            if (i == 0 && j == n - 1) continue;
            if (proper_cross(q[i], q[(i + 1) % n], q[j], q[(j + 1) % n])) return false;
        }
    }
    const double sign = area2 > 0.0 ? 1.0 : -1.0;
    std::vector<uint32_t> ring(n);
    for (size_t i = 0; i < n; ++i) ring[i] = static_cast<uint32_t>(i);
    std::vector<std::array<uint32_t, 3>> tris;
    size_t guard = 0;
    while (ring.size() > 3) {
        const size_t m = ring.size();
        bool clipped = false;
        for (size_t i = 0; i < m && !clipped; ++i) {
            const uint32_t a = ring[(i + m - 1) % m], b = ring[i], c = ring[(i + 1) % m];
            const double turn = sign * cross2(q[a], q[b], q[c]);
            if (turn < 0.0) continue;  // a reflex corner
            bool empty = true;
            if (turn > 0.0) {
                for (size_t k = 0; k < m && empty; ++k) {
                    const uint32_t p = ring[k];
                    if (p == a || p == b || p == c) continue;
                    if (q[p] == q[a] || q[p] == q[b] || q[p] == q[c]) continue;
                    empty = !in_triangle(q[p], q[a], q[b], q[c], sign);
                }
            }
            if (!empty) continue;
            if (turn > 0.0) tris.push_back({a, b, c});  // collinear corners are removed without a triangle
            ring.erase(ring.begin() + static_cast<std::ptrdiff_t>(i));
            clipped = true;
        }
        if (!clipped || ++guard > 4 * n) return false;
    }
    if (sign * cross2(q[ring[0]], q[ring[1]], q[ring[2]]) > 0.0) tris.push_back({ring[0], ring[1], ring[2]});
    out.insert(out.end(), tris.begin(), tris.end());
    return true;
}

void cap_warnings(std::vector<std::string>& warnings, size_t keep) {
    if (warnings.size() <= keep + 1) return;
    const size_t rest = warnings.size() - keep;
    warnings.resize(keep);
    warnings.push_back(std::to_string(rest) + " more warnings not shown");
}

}  // namespace bpm_host
