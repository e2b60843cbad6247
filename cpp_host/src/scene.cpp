#include "scene.h"

#include "input_checks.h"

#include <tiny_obj_loader.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

namespace bpm_host {
namespace {

struct V3 {
    float x, y, z;
};
V3 sub(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
V3 cross(V3 a, V3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
float length(V3 a) { return std::sqrt(a.x * a.x + a.y * a.y + a.z * a.z); }

float max3(const float* c) { return std::max({c[0], c[1], c[2]}); }
bool is_black(const float* c) { return max3(c) <= 0.0f; }

// Copies an MTL colour, clamping to [0, 1] with a warning (bpm refuses values outside).
void set_color(float* out, const float* in, const std::string& what, const std::string& name,
               std::vector<std::string>& warnings) {
    bool clamped = false;
    for (int k = 0; k < 3; ++k) {
        float v = std::isfinite(in[k]) ? in[k] : 0.0f;
        float c = std::min(std::max(v, 0.0f), 1.0f);
        clamped |= c != in[k];
        out[k] = c;
    }
    if (clamped) warnings.push_back("material '" + name + "': " + what + " clamped to [0, 1]");
}

BpmMaterial to_bpm(const tinyobj::material_t& m, std::vector<std::string>& warnings) {
    BpmMaterial out{};
    out.kind = BPM_MATERIAL_DIFFUSE;
    out.ior = 1.5f;
    out.roughness = 0.5f;
    const float white[3] = {1.0f, 1.0f, 1.0f};
    const bool mirror = m.illum == 3 || m.illum == 5;
    const bool glass = m.illum == 4 || m.illum == 6 || m.illum == 7;
    const bool glossy = m.roughness > 0.0f || (m.illum == 2 && max3(m.specular) > max3(m.diffuse));
    if (mirror) {
        out.kind = BPM_MATERIAL_MIRROR;
        set_color(out.color, is_black(m.specular) ? white : m.specular, "Ks", m.name, warnings);
    } else if (glass) {
        out.kind = BPM_MATERIAL_DIELECTRIC;
        set_color(out.color, is_black(m.transmittance) ? white : m.transmittance, "Tf", m.name,
                  warnings);
        if (m.ior > 0.0f && std::isfinite(m.ior)) {
            out.ior = m.ior;
        } else {
            warnings.push_back("material '" + m.name + "': Ni must be > 0; using 1.5");
        }
    } else if (glossy) {
        out.kind = BPM_MATERIAL_GLOSSY;
        set_color(out.color, is_black(m.specular) ? m.diffuse : m.specular, "Ks", m.name, warnings);
        float r = m.roughness > 0.0f ? m.roughness : std::sqrt(2.0f / (std::max(m.shininess, 0.0f) + 2.0f));
        out.roughness = std::min(std::max(r, 0.0f), 1.0f);
    } else {
        set_color(out.color, m.diffuse, "Kd", m.name, warnings);
    }
    for (int k = 0; k < 3; ++k) {
        float e = m.emission[k];
        out.emission[k] = std::isfinite(e) && e > 0.0f ? e : 0.0f;
    }
    return out;
}

std::string trim(const std::string& s) {
    size_t a = s.find_first_not_of(" \t\r\n");
    if (a == std::string::npos) return "";
    size_t b = s.find_last_not_of(" \t\r\n");
    return s.substr(a, b - a + 1);
}

}  // namespace

BpmCamera CameraSpec::to_bpm() const {
    BpmCamera c{};
    std::copy(position, position + 3, c.position);
    std::copy(look_at, look_at + 3, c.look_at);
    std::copy(up, up + 3, c.up);
    c.vfov_degrees = vfov_degrees;
    c.width = width;
    c.height = height;
    return c;
}

std::vector<BpmMedium> resolve_media(Scene& scene, const CameraSpec& camera, uint32_t& ambient_id) {
    std::vector<BpmMedium> media;
    auto id_of = [&](const std::string& name, const std::string& where) -> uint32_t {
        if (name == "vacuum") return BPM_VACUUM;
        for (size_t k = 0; k < camera.media.size(); ++k) {
            if (camera.media[k].name == name) return static_cast<uint32_t>(k + 1);
        }
        throw SceneError(where + " names medium '" + name + "', which the camera file does not define");
    };
    for (const NamedMedium& nm : camera.media) media.push_back(nm.medium);
    ambient_id = camera.ambient.empty() ? BPM_VACUUM : id_of(camera.ambient, "'ambient'");
    for (size_t i = 0; i < scene.materials.size(); ++i) {
        const std::string& name = i < scene.interiors.size() ? scene.interiors[i] : std::string();
        if (name.empty()) continue;
        scene.materials[i].medium_boundary = 1;
        scene.materials[i].interior_medium = id_of(name, "material '" + scene.material_names[i] + "'");
    }
    return media;
}

std::string camera_path_for(const std::string& obj_path) {
    for (const std::string ext : {".obj", ".gltf", ".glb"}) {
        if (obj_path.size() >= ext.size() &&
            obj_path.compare(obj_path.size() - ext.size(), ext.size(), ext) == 0) {
            return obj_path.substr(0, obj_path.size() - ext.size()) + ".camera";
        }
    }
    return obj_path + ".camera";
}

Scene load_obj(const std::string& path) {
    {
        std::ifstream probe(path);
        if (!probe) throw SceneError(path + ": cannot open the file");
    }
    check_input_file(path, "an OBJ file", kMaxObjBytes);
    const ObjPrescan prescan = prescan_obj(path);
    tinyobj::ObjReaderConfig config;
    // Polygons are triangulated below: quads as tinyobjloader splits them (along the shorter
    // diagonal) when they are convex, everything else by ear clipping.
    config.triangulate = false;
    config.vertex_color = false;
    tinyobj::ObjReader reader;
    if (!reader.ParseFromFile(path, config)) {
        throw SceneError(path + ": not a readable OBJ file: " + trim(reader.Error()));
    }
    Scene scene;
    for (const std::string& mtl : prescan.missing_mtls) {
        scene.warnings.push_back(path + ": cannot open its MTL file " + mtl +
                                 "; faces with its materials are white diffuse (0.8)");
    }
    std::istringstream warn(reader.Warning());
    for (std::string line; std::getline(warn, line);) {
        line = trim(line);
        if (line.empty() || line == ".") continue;
        // A missing MTL file is reported once above, not once per material it would define.
        const bool about_missing_mtl = line.find("Material file [") != std::string::npos ||
                                       line.find("Failed to load material file") != std::string::npos ||
                                       line.find("not found in .mtl") != std::string::npos;
        if (about_missing_mtl && !prescan.missing_mtls.empty()) continue;
        scene.warnings.push_back(path + ": " + line);
    }

    const auto& attrib = reader.GetAttrib();
    const size_t slash = path.find_last_of('/');
    const std::string dir = slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
    std::map<std::string, int32_t> texture_ids;  // each file loaded once
    for (const auto& m : reader.GetMaterials()) {
        scene.materials.push_back(to_bpm(m, scene.warnings));
        scene.material_names.push_back(m.name);
        // map_Kd: a base-colour texture, beside the OBJ unless its path is absolute.
        int32_t texture = -1;
        if (!m.diffuse_texname.empty()) {
            const std::string file = m.diffuse_texname[0] == '/' ? m.diffuse_texname : dir + m.diffuse_texname;
            auto known = texture_ids.find(file);
            if (known != texture_ids.end()) {
                texture = known->second;
            } else {
                try {
                    scene.textures.textures.push_back(load_texture(file));
                } catch (const SceneError& e) {
                    throw SceneError(path + ": material '" + m.name + "': " + e.what());
                }
                texture = texture_ids[file] = static_cast<int32_t>(scene.textures.textures.size() - 1);
            }
        }
        scene.textures.base_color.push_back(texture);
        auto interior = m.unknown_parameter.find("bpm_interior");
        scene.interiors.push_back(interior == m.unknown_parameter.end() ? "" : trim(interior->second));
    }
    const uint32_t fallback = static_cast<uint32_t>(scene.materials.size());
    bool fallback_used = false;

    const size_t vertex_count = attrib.vertices.size() / 3;
    const size_t normal_count = attrib.normals.size() / 3;
    Mesh& mesh = scene.mesh;
    mesh.positions.assign(attrib.vertices.begin(), attrib.vertices.end());
    for (float v : mesh.positions) {
        if (!std::isfinite(v)) throw SceneError(path + ": a vertex coordinate is not finite");
    }
    size_t faces = 0, degenerate = 0, not_simple = 0;
    std::vector<std::array<uint32_t, 3>> corners;  // one face's triangles, as corner numbers
    std::vector<std::array<double, 3>> polygon;
    for (const auto& shape : reader.GetShapes()) {
        const auto& idx = shape.mesh.indices;
        size_t offset = 0;
        for (size_t f = 0; f < shape.mesh.num_face_vertices.size(); ++f) {
            const size_t count = shape.mesh.num_face_vertices[f];
            const tinyobj::index_t* face = &idx[offset];
            offset += count;
            ++faces;
            std::vector<uint32_t> face_vi(count);
            for (size_t k = 0; k < count; ++k) {
                if (face[k].vertex_index < 0 || static_cast<size_t>(face[k].vertex_index) >= vertex_count) {
                    throw SceneError(path + ": shape '" + shape.name + "', face " + std::to_string(f + 1) +
                                     ": vertex index out of range");
                }
                face_vi[k] = static_cast<uint32_t>(face[k].vertex_index);
            }
            auto point = [&](uint32_t vi) {
                const float* q = &mesh.positions[3 * vi];
                return std::array<double, 3>{q[0], q[1], q[2]};
            };
            corners.clear();
            if (count == 3) {
                corners.push_back({0, 1, 2});
            } else if (count > 3) {
                polygon.clear();
                for (uint32_t vi : face_vi) polygon.push_back(point(vi));
                if (count == 4 && is_convex_polygon(polygon)) {
                    // tinyobjloader's split: along the shorter diagonal, in float.
                    auto sq = [&](uint32_t a, uint32_t b) {
                        const float* p = &mesh.positions[3 * face_vi[a]];
                        const float* q = &mesh.positions[3 * face_vi[b]];
                        float dx = q[0] - p[0], dy = q[1] - p[1], dz = q[2] - p[2];
                        return dx * dx + dy * dy + dz * dz;
                    };
                    if (sq(0, 2) < sq(1, 3)) {
                        corners.push_back({0, 1, 2});
                        corners.push_back({0, 2, 3});
                    } else {
                        corners.push_back({0, 1, 3});
                        corners.push_back({1, 2, 3});
                    }
                } else if (!triangulate_polygon(polygon, corners)) {
                    ++not_simple;
                    continue;
                }
            }
            for (const auto& tri : corners) {
                const tinyobj::index_t c[3] = {face[tri[0]], face[tri[1]], face[tri[2]]};
                const uint32_t vi[3] = {face_vi[tri[0]], face_vi[tri[1]], face_vi[tri[2]]};
                auto vertex = [&](int k) {
                    const float* p = &mesh.positions[3 * vi[k]];
                    return V3{p[0], p[1], p[2]};
                };
                // Degenerate in double precision: the float cross product of vertices at 1e10
                // overflows.
                auto p0 = point(vi[0]), p1 = point(vi[1]), p2 = point(vi[2]);
                double e1[3] = {p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]};
                double e2[3] = {p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]};
                double nd[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                                e1[0] * e2[1] - e1[1] * e2[0]};
                double lend = std::sqrt(nd[0] * nd[0] + nd[1] * nd[1] + nd[2] * nd[2]);
                if (!(lend > 0.0) || !std::isfinite(lend)) {
                    ++degenerate;
                    continue;
                }
                V3 n = cross(sub(vertex(1), vertex(0)), sub(vertex(2), vertex(0)));
                float len = length(n);
                if (len > 0.0f && std::isfinite(len)) {
                    n = {n.x / len, n.y / len, n.z / len};
                } else {
                    n = {static_cast<float>(nd[0] / lend), static_cast<float>(nd[1] / lend),
                         static_cast<float>(nd[2] / lend)};
                }
                for (int k = 0; k < 3; ++k) {
                    mesh.indices.push_back(vi[k]);
                    V3 cn = n;
                    int ni = c[k].normal_index;
                    if (ni >= 0 && static_cast<size_t>(ni) < normal_count) {
                        const float* a = &attrib.normals[3 * ni];
                        V3 v{a[0], a[1], a[2]};
                        float l = length(v);
                        if (l > 0.0f && std::isfinite(l)) {
                            cn = {v.x / l, v.y / l, v.z / l};
                            mesh.has_vertex_normals = true;
                        }
                    }
                    mesh.corner_normals.insert(mesh.corner_normals.end(), {cn.x, cn.y, cn.z});
                    const int ti = c[k].texcoord_index;
                    const bool has_uv = ti >= 0 && 2 * static_cast<size_t>(ti) + 1 < attrib.texcoords.size();
                    mesh.corner_uvs.push_back(has_uv ? attrib.texcoords[2 * ti] : 0.0f);
                    mesh.corner_uvs.push_back(has_uv ? attrib.texcoords[2 * ti + 1] : 0.0f);
                }
                int mid = shape.mesh.material_ids.empty() ? -1 : shape.mesh.material_ids[f];
                uint32_t material = fallback;
                if (mid >= 0 && static_cast<size_t>(mid) < fallback) {
                    material = static_cast<uint32_t>(mid);
                } else {
                    fallback_used = true;
                }
                mesh.materials.push_back(material);

                const BpmMaterial& m = material < fallback ? scene.materials[material] : BpmMaterial{};
                if (material < fallback && !is_black(m.emission)) {
                    BpmEmitter e{};
                    e.kind = BPM_EMITTER_TRIANGLE;
                    for (int k = 0; k < 3; ++k) {
                        V3 p = vertex(k);
                        e.vertices[k][0] = p.x;
                        e.vertices[k][1] = p.y;
                        e.vertices[k][2] = p.z;
                        e.radiance[k] = m.emission[k];
                    }
                    e.material = material;
                    scene.emitters.push_back(e);
                }
            }
        }
    }
    if (fallback_used) {
        BpmMaterial white{};
        white.kind = BPM_MATERIAL_DIFFUSE;
        white.color[0] = white.color[1] = white.color[2] = 0.8f;
        white.ior = 1.5f;
        white.roughness = 0.5f;
        scene.materials.push_back(white);
        scene.material_names.push_back("(default white)");
        scene.interiors.push_back("");
        scene.textures.base_color.push_back(-1);
        scene.warnings.push_back(path + ": faces without a known material are white diffuse (0.8)");
    }
    if (degenerate > 0) {
        scene.warnings.push_back(path + ": dropped " + std::to_string(degenerate) + " degenerate faces");
    }
    if (not_simple > 0) {
        scene.warnings.push_back(path + ": dropped " + std::to_string(not_simple) +
                                 " polygons that are not simple (self-intersecting or without area)");
    }
    if (mesh.triangle_count() == 0) {
        std::string why = faces == 0 ? "the file has no faces ('f' lines)"
                                     : "all " + std::to_string(faces) + " faces were dropped (" +
                                           std::to_string(degenerate) + " degenerate triangles, " +
                                           std::to_string(not_simple) + " polygons that are not simple)";
        throw SceneError(path + ": no triangles: " + why);
    }
    if (scene.emitters.empty() && !prescan.missing_mtls.empty()) {
        throw SceneError(path + ": no emissive faces: its MTL file " + prescan.missing_mtls.front() +
                         " cannot be opened");
    }
    cap_warnings(scene.warnings);
    if (scene.textures.empty()) std::vector<float>().swap(mesh.corner_uvs);
    return scene;
}

CameraSpec load_camera(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw SceneError(path + ": cannot open the camera file");
    check_input_file(path, "a camera file", kMaxCameraBytes);
    CameraSpec cam;
    std::vector<std::pair<std::string, int>> seen;  // each key but 'medium' once, with its line
    bool have_position = false, have_look_at = false;
    int line_no = 0;
    for (std::string line; std::getline(in, line);) {
        ++line_no;
        line = trim(line.substr(0, line.find('#')));
        if (line.empty()) continue;
        std::istringstream ss(line);
        std::string key;
        ss >> key;
        auto fail = [&](const std::string& why) {
            throw SceneError(path + ":" + std::to_string(line_no) + ": " + why);
        };
        if (key != "medium") {
            for (const auto& [k, at] : seen) {
                if (k == key) fail("'" + key + "' is given twice (first on line " + std::to_string(at) + ")");
            }
            seen.emplace_back(key, line_no);
        }
        auto read3 = [&](float* out) {
            for (int k = 0; k < 3; ++k) {
                if (!(ss >> out[k]) || !std::isfinite(out[k])) fail("'" + key + "' needs three numbers");
            }
        };
        if (key == "position") {
            read3(cam.position);
            have_position = true;
        } else if (key == "look_at") {
            read3(cam.look_at);
            have_look_at = true;
        } else if (key == "up") {
            read3(cam.up);
        } else if (key == "vfov") {
            if (!(ss >> cam.vfov_degrees) || !(cam.vfov_degrees > 0.0f && cam.vfov_degrees < 180.0f)) {
                fail("'vfov' needs an angle in degrees in (0, 180)");
            }
        } else if (key == "medium") {
            NamedMedium nm;
            if (!(ss >> nm.name) || nm.name == "vacuum") fail("'medium' needs a name (not 'vacuum')");
            std::string k1, k2, k3;
            float* targets[2] = {nm.medium.sigma_a, nm.medium.sigma_s};
            if (!(ss >> k1) || k1 != "sigma_a") fail("'medium " + nm.name + "': expected 'sigma_a R G B'");
            for (int c = 0; c < 3; ++c) {
                if (!(ss >> targets[0][c]) || !std::isfinite(targets[0][c]) || targets[0][c] < 0.0f) {
                    fail("'medium " + nm.name + "': sigma_a needs three numbers >= 0");
                }
            }
            if (!(ss >> k2) || k2 != "sigma_s") fail("'medium " + nm.name + "': expected 'sigma_s R G B'");
            for (int c = 0; c < 3; ++c) {
                if (!(ss >> targets[1][c]) || !std::isfinite(targets[1][c]) || targets[1][c] < 0.0f) {
                    fail("'medium " + nm.name + "': sigma_s needs three numbers >= 0");
                }
            }
            if (!(ss >> k3) || k3 != "g" || !(ss >> nm.medium.g) || !(nm.medium.g > -1.0f && nm.medium.g < 1.0f)) {
                fail("'medium " + nm.name + "': expected 'g G' with G in (-1, 1)");
            }
            for (const NamedMedium& other : cam.media) {
                if (other.name == nm.name) fail("medium '" + nm.name + "' is defined twice");
            }
            cam.media.push_back(nm);
        } else if (key == "ambient") {
            if (!(ss >> cam.ambient)) fail("'ambient' needs a medium name");
        } else if (key == "resolution") {
            long long w = 0, h = 0;
            if (!(ss >> w >> h) || w <= 0 || h <= 0 || w > 32768 || h > 32768) {
                fail("'resolution' needs a width and a height in 1..32768");
            }
            cam.width = static_cast<uint32_t>(w);
            cam.height = static_cast<uint32_t>(h);
        } else {
            fail("unknown key '" + key + "' (expected position, look_at, up, vfov, resolution, medium or ambient)");
        }
        std::string extra;
        if (ss >> extra) fail("unexpected '" + extra + "' after '" + key + "'");
    }
    if (!have_position || !have_look_at) throw SceneError(path + ": needs 'position' and 'look_at'");
    return cam;
}

}  // namespace bpm_host
