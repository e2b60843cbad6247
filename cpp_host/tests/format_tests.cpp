// Tests of the host's file formats: glTF 2.0 scenes (geometry, node transforms, materials,
// lights, camera), base-colour textures seen through the camera, EXR files against PFM, and
// the one-line errors of bad files. Run one by name (as ctest does) or all without arguments.
#include "cli.h"
#include "embree_tracer.h"
#include "exr_io.h"
#include "gltf_scene.h"
#include "image_io.h"
#include "job.h"
#include "scene.h"
#include "texture.h"

#include "test_support.h"

#include <stb_image_write.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <random>
#include <string>
#include <vector>

using namespace bpm_host;

namespace {

void write_file(const std::string& path, const std::string& text) {
    std::ofstream out(path, std::ios::binary);
    out << text;
}

bool one_line(const std::string& m) { return !m.empty() && m.find('\n') == std::string::npos; }

std::string base64(const std::vector<unsigned char>& bytes) {
    static const char* abc = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    for (size_t i = 0; i < bytes.size(); i += 3) {
        uint32_t v = uint32_t(bytes[i]) << 16;
        if (i + 1 < bytes.size()) v |= uint32_t(bytes[i + 1]) << 8;
        if (i + 2 < bytes.size()) v |= bytes[i + 2];
        out += abc[(v >> 18) & 63];
        out += abc[(v >> 12) & 63];
        out += i + 1 < bytes.size() ? abc[(v >> 6) & 63] : '=';
        out += i + 2 < bytes.size() ? abc[v & 63] : '=';
    }
    return out;
}

// One square (0,0,0)-(1,1,0) facing +z, as a glTF buffer: accessors 0 positions, 1 normals,
// 2 texture coordinates (the image's top-left corner at the square's top-left), 3 indices.
// `size` scales it and `offset` moves it in x and y. The buffer is a data URI, or with `glb`
// the binary chunk of a .glb, whose bytes go to `bin`.
std::string square_buffer(float size = 1.0f, float offset = 0.0f, std::vector<unsigned char>* bin = nullptr) {
    std::vector<float> floats;
    const float corners[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    for (const auto& c : corners) floats.insert(floats.end(), {offset + size * c[0], offset + size * c[1], 0.0f});
    for (int k = 0; k < 4; ++k) floats.insert(floats.end(), {0.0f, 0.0f, 1.0f});
    for (const auto& c : corners) floats.insert(floats.end(), {c[0], 1.0f - c[1]});
    std::vector<unsigned char> bytes(floats.size() * 4 + 6 * 4);
    std::memcpy(bytes.data(), floats.data(), floats.size() * 4);
    const uint32_t idx[6] = {0, 1, 2, 0, 2, 3};
    std::memcpy(bytes.data() + floats.size() * 4, idx, sizeof idx);
    const std::string lo = std::to_string(offset), hi = std::to_string(offset + size);
    std::string uri;
    if (bin) {
        *bin = bytes;
    } else {
        uri = R"(, "uri": "data:application/octet-stream;base64,)" + base64(bytes) + "\"";
    }
    return R"("buffers": [{"byteLength": )" + std::to_string(bytes.size()) + uri + R"(}],
  "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 48},
                  {"buffer": 0, "byteOffset": 96, "byteLength": 32}, {"buffer": 0, "byteOffset": 128, "byteLength": 24}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [)" +
           lo + "," + lo + R"(, 0], "max": [)" + hi + "," + hi + R"(, 0]},
                {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
                {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"},
                {"bufferView": 3, "componentType": 5125, "count": 6, "type": "SCALAR"}])";
}

std::string prim(int material) {
    return R"({"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3, "material": )" +
           std::to_string(material) + "}]}";
}

// A scene of five squares with the five kinds of material, nested node transforms, a point
// light and a camera.
std::string five_squares_gltf(std::vector<unsigned char>* bin = nullptr) {
    return R"({
  "asset": {"version": "2.0"},
  "extensionsUsed": ["KHR_materials_emissive_strength", "KHR_materials_transmission", "KHR_materials_ior", "KHR_lights_punctual"],
  "scene": 0,
  "scenes": [{"nodes": [0, 1, 3, 4, 5, 6, 7]}],
  "nodes": [
    {"name": "diffuse", "mesh": 0, "translation": [10, 0, 0], "scale": [2, 2, 2]},
    {"name": "parent", "translation": [0, 5, 0], "children": [2]},
    {"name": "metal", "mesh": 1, "rotation": [0, 0, 0.7071067811865476, 0.7071067811865476]},
    {"name": "mirror", "mesh": 2, "translation": [0, 0, -3]},
    {"name": "glass", "mesh": 3, "translation": [0, 0, -6]},
    {"name": "lamp", "mesh": 4, "translation": [0, 0, -9]},
    {"name": "bulb", "translation": [0, 3, 0], "extensions": {"KHR_lights_punctual": {"light": 0}}},
    {"name": "eye", "camera": 0, "translation": [1, 2, 10], "rotation": [0, 0.7071067811865476, 0, 0.7071067811865476]}
  ],
  "meshes": [)" + prim(0) + "," + prim(1) + "," + prim(2) + "," + prim(3) + "," + prim(4) + R"(],
  "materials": [
    {"name": "paint", "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.4, 0.6, 1], "metallicFactor": 0}},
    {"name": "brushed", "pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.8, 0.7, 1], "metallicFactor": 1, "roughnessFactor": 0.4}},
    {"name": "chrome", "pbrMetallicRoughness": {"metallicFactor": 1, "roughnessFactor": 0}},
    {"name": "water", "pbrMetallicRoughness": {"metallicFactor": 0, "roughnessFactor": 0},
     "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1}, "KHR_materials_ior": {"ior": 1.33}}},
    {"name": "panel", "pbrMetallicRoughness": {"metallicFactor": 0}, "emissiveFactor": [1, 0.5, 0.25],
     "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4}}}
  ],
  "cameras": [{"type": "perspective", "perspective": {"yfov": 0.5, "aspectRatio": 2.0, "znear": 0.1}}],
  "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "color": [1, 0.5, 1], "intensity": 3}]}},
  )" + square_buffer(1.0f, 0.0f, bin) + "\n}\n";
}

// The material named `name` (its index), or -1.
int material_named(const Scene& s, const std::string& name) {
    for (size_t i = 0; i < s.material_names.size(); ++i) {
        if (s.material_names[i] == name) return static_cast<int>(i);
    }
    return -1;
}

// Whether the mesh has a vertex (of a kept triangle) at p.
bool has_vertex(const Mesh& m, float x, float y, float z) {
    for (uint32_t i : m.indices) {
        const float* p = &m.positions[3 * i];
        if (near(p[0], x, 1e-5f) && near(p[1], y, 1e-5f) && near(p[2], z, 1e-5f)) return true;
    }
    return false;
}

void gltf_loads() {
    TempDir dir;
    const std::string path = dir.path + "/five.gltf";
    write_file(path, five_squares_gltf());
    const Scene s = load_gltf(path);
    CHECK(s.mesh.triangle_count() == 10, "five squares are 10 triangles, not %zu", s.mesh.triangle_count());
    // Node transforms: scaled and moved; rotated under a moved parent.
    CHECK(has_vertex(s.mesh, 12, 2, 0), "the diffuse square's (1, 1, 0) corner is at (12, 2, 0)");
    CHECK(has_vertex(s.mesh, 0, 6, 0), "the metal square's (1, 0, 0) corner turns to (0, 6, 0)");
    CHECK(has_vertex(s.mesh, -1, 6, 0), "the metal square's (1, 1, 0) corner turns to (-1, 6, 0)");
    CHECK(has_vertex(s.mesh, 1, 1, -9), "the lamp square is moved to z = -9");
    // Materials.
    const int paint = material_named(s, "paint"), brushed = material_named(s, "brushed"),
              chrome = material_named(s, "chrome"), water = material_named(s, "water"),
              panel = material_named(s, "panel");
    CHECK(paint >= 0 && brushed >= 0 && chrome >= 0 && water >= 0 && panel >= 0, "every material is loaded");
    if (paint < 0 || brushed < 0 || chrome < 0 || water < 0 || panel < 0) return;
    const BpmMaterial &d = s.materials[paint], &g = s.materials[brushed], &m = s.materials[chrome],
                      &w = s.materials[water], &e = s.materials[panel];
    CHECK(d.kind == BPM_MATERIAL_DIFFUSE && near(d.color[0], 0.2f, 1e-6f) && near(d.color[2], 0.6f, 1e-6f),
          "base colour -> diffuse (kind %u)", d.kind);
    CHECK(g.kind == BPM_MATERIAL_GLOSSY && near(g.roughness, 0.4f, 1e-6f) && near(g.color[1], 0.8f, 1e-6f),
          "metallic -> glossy with the roughness (kind %u, roughness %g)", g.kind, g.roughness);
    CHECK(m.kind == BPM_MATERIAL_MIRROR && near(m.color[0], 1.0f, 1e-6f), "smooth metal -> mirror (kind %u)", m.kind);
    CHECK(w.kind == BPM_MATERIAL_DIELECTRIC && near(w.ior, 1.33f, 1e-6f), "transmission -> dielectric, ior %g", w.ior);
    CHECK(near(e.emission[0], 4.0f, 1e-6f) && near(e.emission[1], 2.0f, 1e-6f) && near(e.emission[2], 1.0f, 1e-6f),
          "emissive x strength = (4, 2, 1), not (%g, %g, %g)", e.emission[0], e.emission[1], e.emission[2]);
    // The triangles carry their node's material.
    size_t on_panel = 0;
    for (uint32_t mat : s.mesh.materials) on_panel += mat == static_cast<uint32_t>(panel);
    CHECK(on_panel == 2, "two triangles are the panel's, not %zu", on_panel);
    // Emitters: the panel's two triangles and the point light.
    size_t triangles = 0, points = 0;
    for (const BpmEmitter& em : s.emitters) {
        if (em.kind == BPM_EMITTER_TRIANGLE) {
            ++triangles;
            CHECK(em.material == static_cast<uint32_t>(panel) && near(em.radiance[0], 4.0f, 1e-6f), "panel emitter");
        } else {
            ++points;
            CHECK(near(em.vertices[0][1], 3.0f, 1e-6f) && near(em.radiance[0], 3.0f, 1e-6f) &&
                      near(em.radiance[1], 1.5f, 1e-6f),
                  "point light at (0, 3, 0), colour x intensity (3, 1.5, 3): %g %g", em.vertices[0][1], em.radiance[1]);
        }
    }
    CHECK(triangles == 2 && points == 1, "2 triangle emitters and 1 point light, not %zu and %zu", triangles, points);
    // The camera: at (1, 2, 10), turned 90 degrees about y, so looking down -x.
    CHECK(s.has_camera, "the file's camera is used");
    const CameraSpec& c = s.camera;
    CHECK(near(c.position[0], 1, 1e-5f) && near(c.position[1], 2, 1e-5f) && near(c.position[2], 10, 1e-5f),
          "camera position (%g, %g, %g)", c.position[0], c.position[1], c.position[2]);
    CHECK(near(c.look_at[0] - c.position[0], -1, 1e-5f) && near(c.look_at[2] - c.position[2], 0, 1e-5f),
          "camera looks down -x: (%g, %g, %g)", c.look_at[0], c.look_at[1], c.look_at[2]);
    CHECK(near(c.up[1], 1, 1e-5f), "camera up is +y");
    CHECK(near(c.vfov_degrees, 0.5f * 180.0f / static_cast<float>(M_PI), 1e-4f), "vfov %g", c.vfov_degrees);
    CHECK(c.width == 1024 && c.height == 512, "aspect ratio 2 at height 512: %ux%u", c.width, c.height);
    CHECK(s.mesh.corner_uvs.empty(), "no texture, no texture coordinates kept");
    for (const std::string& w : s.warnings) CHECK(false, "unexpected warning: %s", w.c_str());
    // An extension bpm-render does not map is named in a warning.
    std::string with_transform = five_squares_gltf();
    const std::string used = R"("KHR_lights_punctual"])";
    with_transform.replace(with_transform.find(used), used.size(), R"("KHR_lights_punctual", "KHR_texture_transform"])");
    write_file(dir.path + "/transform.gltf", with_transform);
    const Scene t = load_gltf(dir.path + "/transform.gltf");
    CHECK(t.warnings.size() == 1 && t.warnings[0].find("extension KHR_texture_transform is ignored") != std::string::npos,
          "a warning for KHR_texture_transform (%zu warnings)", t.warnings.size());

    // The same scene as a .glb: a JSON chunk, and the buffer in the binary chunk.
    std::vector<unsigned char> bin;
    std::string text = five_squares_gltf(&bin);
    while (text.size() % 4) text += ' ';
    while (bin.size() % 4) bin.push_back(0);
    std::string glb = "glTF";
    auto put32 = [&](uint32_t v) {
        for (int k = 0; k < 4; ++k) glb += static_cast<char>((v >> (8 * k)) & 0xff);
    };
    put32(2);
    put32(static_cast<uint32_t>(12 + 8 + text.size() + 8 + bin.size()));
    put32(static_cast<uint32_t>(text.size()));
    put32(0x4E4F534Au);  // JSON
    glb += text;
    put32(static_cast<uint32_t>(bin.size()));
    put32(0x004E4942u);  // BIN
    glb.append(bin.begin(), bin.end());
    write_file(dir.path + "/five.glb", glb);
    const Scene b = load_gltf(dir.path + "/five.glb");
    CHECK(b.mesh.triangle_count() == 10 && b.emitters.size() == 3 && b.has_camera, "the .glb loads the same");
}

// A square of side 2 about the origin facing +z, textured with `image`, a point light at the
// camera and the camera at z = 3 looking at it.
std::string textured_square_gltf(const std::string& image, std::vector<unsigned char>* bin = nullptr) {
    return R"({
  "asset": {"version": "2.0"},
  "extensionsUsed": ["KHR_lights_punctual"],
  "scenes": [{"nodes": [0, 1, 2]}],
  "nodes": [{"mesh": 0}, {"camera": 0, "translation": [0, 0, 3]},
            {"translation": [0, 0, 3], "extensions": {"KHR_lights_punctual": {"light": 0}}}],
  "meshes": [)" + prim(0) + R"(],
  "materials": [{"name": "checker", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0}}],
  "textures": [{"source": 0}],
  "images": [)" + (bin ? image : R"({"uri": ")" + image + R"("})") + R"(],
  "cameras": [{"type": "perspective", "perspective": {"yfov": 0.5235987755982988, "aspectRatio": 1.0, "znear": 0.1}}],
  "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "color": [1, 1, 1], "intensity": 30}]}},
  )" + square_buffer(2.0f, -1.0f, bin) + "\n}\n";
}

// Four 8 x 8 quadrants: red top left, green top right, blue bottom left, white bottom right.
void write_quadrants_png(const std::string& path) {
    std::vector<unsigned char> px(16 * 16 * 3);
    for (int y = 0; y < 16; ++y) {
        for (int x = 0; x < 16; ++x) {
            unsigned char* p = &px[3 * (y * 16 + x)];
            const bool right = x >= 8, bottom = y >= 8;
            p[0] = (!right && !bottom) || (right && bottom) ? 255 : 0;
            p[1] = (right && !bottom) || (right && bottom) ? 255 : 0;
            p[2] = (!right && bottom) || (right && bottom) ? 255 : 0;
        }
    }
    stbi_write_png(path.c_str(), 16, 16, 3, px.data(), 16 * 3);
}

// A .glb of the textured square with the PNG in its binary chunk (an image in a bufferView).
std::string textured_square_glb(const std::string& png_path) {
    std::ifstream in(png_path, std::ios::binary);
    std::vector<unsigned char> png((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::vector<unsigned char> bin;
    std::string text = textured_square_gltf(R"({"bufferView": 4, "mimeType": "image/png"})", &bin);
    const size_t image_at = bin.size();
    bin.insert(bin.end(), png.begin(), png.end());
    const std::string last_view = R"("byteOffset": 128, "byteLength": 24}])";
    text.replace(text.find(last_view), last_view.size(),
                 R"("byteOffset": 128, "byteLength": 24}, {"buffer": 0, "byteOffset": )" + std::to_string(image_at) +
                     R"(, "byteLength": )" + std::to_string(png.size()) + "}]");
    const std::string length = R"("byteLength": )" + std::to_string(image_at) + "}]";
    text.replace(text.find(length), length.size(), R"("byteLength": )" + std::to_string(bin.size()) + "}]");
    while (text.size() % 4) text += ' ';
    while (bin.size() % 4) bin.push_back(0);
    std::string glb = "glTF";
    auto put32 = [&](uint32_t v) {
        for (int k = 0; k < 4; ++k) glb += static_cast<char>((v >> (8 * k)) & 0xff);
    };
    put32(2);
    put32(static_cast<uint32_t>(12 + 8 + text.size() + 8 + bin.size()));
    put32(static_cast<uint32_t>(text.size()));
    put32(0x4E4F534Au);
    glb += text;
    put32(static_cast<uint32_t>(bin.size()));
    put32(0x004E4942u);
    glb.append(bin.begin(), bin.end());
    return glb;
}

void texture_lookup() {
    Texture t;
    t.width = 2;
    t.height = 1;
    t.rgb = {0, 0, 0, 1, 1, 1};
    float c[3];
    t.sample(0.25f, 0.5f, c);
    CHECK(near(c[0], 0.0f, 1e-6f), "the left texel's centre is its own colour: %g", c[0]);
    t.sample(0.5f, 0.5f, c);
    CHECK(near(c[0], 0.5f, 1e-6f), "bilinear halfway between the centres: %g", c[0]);
    t.sample(1.25f, 0.5f, c);
    CHECK(near(c[0], 0.0f, 1e-6f), "repeats past 1: %g", c[0]);
    CHECK(near(srgb8_to_linear(255), 1.0f, 1e-6f) && near(srgb8_to_linear(0), 0.0f, 0.0f) &&
              near(srgb8_to_linear(188), 0.5029f, 1e-3f),
          "sRGB decoding: 188 -> %g", srgb8_to_linear(188));
}

void gltf_texture_renders() {
    TempDir dir;
    write_quadrants_png(dir.path + "/quadrants.png");
    const std::string path = dir.path + "/square.gltf";
    write_file(path, textured_square_gltf("quadrants.png"));
    const int size = 32;
    Options o = parse_args({path, "--width", std::to_string(size), "--height", std::to_string(size), "--integrator",
                            "path", "--phases", "2", "-q", "-o", dir.path + "/out.png"});
    RenderJob job = prepare_job(o);
    CHECK(job.scene.textures.textures.size() == 1 && job.scene.mesh.corner_uvs.size() == 12,
          "one texture, texture coordinates for two triangles");
    // The tracer's hits through pixel centres carry the texel colours.
    const BpmCamera cam = job.camera.to_bpm();
    const float half = std::tan(cam.vfov_degrees * static_cast<float>(M_PI) / 360.0f);
    std::map<std::string, std::vector<float>> want = {
        {"top left", {1, 0, 0}}, {"top right", {0, 1, 0}}, {"bottom left", {0, 0, 1}}, {"bottom right", {1, 1, 1}}};
    const int pick[4][2] = {{8, 8}, {24, 8}, {8, 24}, {24, 24}};  // (column, row) from the top left
    const char* names[4] = {"top left", "top right", "bottom left", "bottom right"};
    for (int q = 0; q < 4; ++q) {
        const float sx = (2.0f * (pick[q][0] + 0.5f) / size - 1.0f) * half;
        const float sy = (1.0f - 2.0f * (pick[q][1] + 0.5f) / size) * half;
        const float len = std::sqrt(sx * sx + sy * sy + 1.0f);
        BpmRay ray{{0, 0, 3}, 0.0f, {sx / len, sy / len, -1.0f / len}, INFINITY};
        BpmHit hit{};
        job.tracer->intersect(&ray, &hit, 1);
        const std::vector<float>& c = want[names[q]];
        CHECK(hit.material == 0 && hit.has_albedo == 1 && near(hit.albedo[0], c[0], 1e-6f) &&
                  near(hit.albedo[1], c[1], 1e-6f) && near(hit.albedo[2], c[2], 1e-6f),
              "%s: hit albedo (%g, %g, %g)", names[q], hit.albedo[0], hit.albedo[1], hit.albedo[2]);
    }
    // The same square as a .glb with the texture embedded.
    write_file(dir.path + "/square.glb", textured_square_glb(dir.path + "/quadrants.png"));
    const Scene glb = load_gltf(dir.path + "/square.glb");
    CHECK(glb.textures.textures.size() == 1 && glb.textures.textures[0].width == 16 &&
              glb.textures.textures[0].rgb == job.scene.textures.textures[0].rgb,
          "the embedded texture is the file's");
    // The rendered image: each quadrant's colour in its pixels, nothing of the others'.
    job.renderer->run(2);
    const Image img = job.renderer->image();
    for (int q = 0; q < 4; ++q) {
        const int x0 = pick[q][0] - 4, y0 = pick[q][1] - 4;
        float sum[3] = {0, 0, 0};
        for (int y = y0; y < y0 + 8; ++y) {
            for (int x = x0; x < x0 + 8; ++x) {
                for (int k = 0; k < 3; ++k) sum[k] += img.rgb[3 * (static_cast<size_t>(y) * size + x) + k];
            }
        }
        const std::vector<float>& c = want[names[q]];
        bool ok = true;
        for (int k = 0; k < 3; ++k) ok &= c[k] > 0.0f ? sum[k] > 1.0f : sum[k] == 0.0f;
        if (c[0] > 0 && c[1] > 0) ok &= near(sum[0], sum[1], 1e-3f * sum[0]) && near(sum[1], sum[2], 1e-3f * sum[0]);
        CHECK(ok, "%s quadrant renders (%g, %g, %g)", names[q], sum[0], sum[1], sum[2]);
    }
}

// An OBJ square with vt coordinates and an MTL map_Kd: the same texture through the tracer.
void obj_map_kd() {
    TempDir dir;
    write_quadrants_png(dir.path + "/quadrants.png");
    write_file(dir.path + "/square.mtl", "newmtl checker\nKd 1 1 1\nmap_Kd quadrants.png\nnewmtl lamp\nKe 1 1 1\n");
    write_file(dir.path + "/square.obj",
               "mtllib square.mtl\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\n"
               "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl checker\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n"
               "v 0 0 5\nv 1 0 5\nv 0 1 5\nusemtl lamp\nf 5 7 6\n");
    const Scene s = load_obj(dir.path + "/square.obj");
    CHECK(s.textures.textures.size() == 1 && s.textures.of(0) && !s.textures.of(1), "map_Kd is material 0's texture");
    CHECK(s.mesh.corner_uvs.size() == 6 * s.mesh.triangle_count(), "texture coordinates for every triangle");
    EmbreeTracer tracer(s.mesh, &s.textures);
    // OBJ's vt has v up: (-0.5, 0.5) is the image's top-left quadrant (red), (0.5, -0.5) the
    // bottom-right one (white).
    const float at[2][2] = {{-0.5f, 0.5f}, {0.5f, -0.5f}};
    const float want[2][3] = {{1, 0, 0}, {1, 1, 1}};
    for (int k = 0; k < 2; ++k) {
        BpmRay ray{{at[k][0], at[k][1], 2.0f}, 0.0f, {0, 0, -1}, INFINITY};
        BpmHit hit{};
        tracer.intersect(&ray, &hit, 1);
        CHECK(hit.has_albedo == 1 && near(hit.albedo[0], want[k][0], 1e-6f) && near(hit.albedo[1], want[k][1], 1e-6f) &&
                  near(hit.albedo[2], want[k][2], 1e-6f),
              "map_Kd at (%g, %g): (%g, %g, %g)", at[k][0], at[k][1], hit.albedo[0], hit.albedo[1], hit.albedo[2]);
    }
    // The lamp is untextured.
    BpmRay up{{0.2f, 0.2f, 4.0f}, 0.0f, {0, 0, 1}, INFINITY};
    BpmHit hit{};
    tracer.intersect(&up, &hit, 1);
    CHECK(hit.material == 1 && hit.has_albedo == 0, "an untextured material reports no albedo");
    // A map_Kd file that is not there: one line naming it and the material.
    write_file(dir.path + "/square.mtl", "newmtl checker\nKd 1 1 1\nmap_Kd gone.png\n");
    const std::string m = what_of([&] { load_obj(dir.path + "/square.obj"); });
    CHECK(one_line(m) && m.find("gone.png: cannot open the texture file") != std::string::npos &&
              m.find("'checker'") != std::string::npos,
          "a missing map_Kd: '%s'", m.c_str());
}

void exr_round_trip() {
    TempDir dir;
    Image img;
    img.width = 7;
    img.height = 5;
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(0.0f, 40.0f);
    for (size_t i = 0; i < 3 * 35; ++i) img.rgb.push_back(u(rng));
    img.rgb[4] = 0.0f;
    img.rgb[5] = 1e-30f;
    write_exr(dir.path + "/a.exr", img);
    write_pfm(dir.path + "/a.pfm", img);
    const Image e = read_exr(dir.path + "/a.exr"), p = read_pfm(dir.path + "/a.pfm");
    CHECK(e.width == 7 && e.height == 5 && e.rgb == img.rgb, "the EXR holds the image bit for bit");
    CHECK(e.rgb == p.rgb && e.width == p.width && e.height == p.height, "the EXR equals the PFM");
    // bpm-render's file names: -o X.exr is the linear image; --hdr X.exr beside a PNG.
    Options o = parse_args({"s.gltf", "-o", dir.path + "/r.exr"});
    CHECK(hdr_path_for(o) == dir.path + "/r.exr", "-o X.exr is the linear file: %s", hdr_path_for(o).c_str());
    CHECK(write_images(o, img) == dir.path + "/r.exr" && read_exr(dir.path + "/r.exr").rgb == img.rgb,
          "-o X.exr writes the EXR");
    CHECK(!std::ifstream(dir.path + "/r.pfm") && !std::ifstream(dir.path + "/r.png"), "and nothing else");
    o = parse_args({"s.gltf", "-o", dir.path + "/b.png", "--hdr", dir.path + "/b.exr"});
    CHECK(write_images(o, img) == dir.path + "/b.exr", "--hdr X.exr is the linear file");
    CHECK(read_linear(dir.path + "/b.exr").rgb == img.rgb && std::ifstream(dir.path + "/b.png"),
          "--hdr X.exr beside the PNG");
    CHECK(is_exr_path("x.EXR") && !is_exr_path("x.pfm") && !is_exr_path("exr"), "EXR paths by extension");
}

void bad_files() {
    TempDir dir;
    auto expect_line = [&](const std::function<void()>& f, const std::string& must_contain, const char* what) {
        const std::string m = what_of(f);
        CHECK(one_line(m) && m.find(must_contain) != std::string::npos, "%s: '%s'", what, m.c_str());
    };
    write_file(dir.path + "/garbage.gltf", "{ \"asset\": { \"version\": \"2.0\" }, \"nodes\": [ oops ");
    expect_line([&] { load_gltf(dir.path + "/garbage.gltf"); }, "garbage.gltf", "JSON that does not parse");
    write_file(dir.path + "/old.gltf", "{\"asset\": {\"version\": \"1.0\"}}");
    expect_line([&] { load_gltf(dir.path + "/old.gltf"); }, "glTF 2.0", "a glTF 1.0 file");
    write_file(dir.path + "/nobin.gltf",
               R"({"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
                   "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
                   "buffers": [{"byteLength": 36, "uri": "missing.bin"}],
                   "bufferViews": [{"buffer": 0, "byteLength": 36}],
                   "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}]})");
    expect_line([&] { load_gltf(dir.path + "/nobin.gltf"); }, "nobin.gltf", "a missing buffer file");
    expect_line([&] { load_gltf(dir.path + "/absent.glb"); }, "cannot open", "a missing file");
    write_file(dir.path + "/short.glb", std::string("glTF\x02\0\0\0", 8));
    expect_line([&] { load_gltf(dir.path + "/short.glb"); }, "short.glb", "a truncated .glb");
    // A texture file that is not there: the file and the material are named.
    write_file(dir.path + "/untextured.gltf", textured_square_gltf("no_such_texture.png"));
    const std::string m = what_of([&] { load_gltf(dir.path + "/untextured.gltf"); });
    CHECK(one_line(m) && m.find("no_such_texture.png") != std::string::npos && m.find("checker") != std::string::npos,
          "a missing texture: '%s'", m.c_str());
    write_file(dir.path + "/fake.png", "not a png at all");
    expect_line([&] { load_texture(dir.path + "/fake.png"); }, "fake.png", "a texture that is not an image");
    // EXR files: corrupt, missing, unwritable.
    write_file(dir.path + "/corrupt.exr", "v/1\x01 this is not an OpenEXR file");
    expect_line([&] { read_exr(dir.path + "/corrupt.exr"); }, "corrupt.exr", "a corrupt EXR");
    expect_line([&] { read_exr(dir.path + "/none.exr"); }, "none.exr", "a missing EXR");
    Image img;
    img.width = img.height = 1;
    img.rgb = {1, 2, 3};
    expect_line([&] { write_exr(dir.path + "/no/such/dir/x.exr", img); }, "x.exr", "an unwritable EXR path");
}

}  // namespace

int main(int argc, char** argv) {
    const std::vector<std::pair<std::string, std::function<void()>>> tests = {
        {"gltf_loads", gltf_loads},
        {"texture_lookup", texture_lookup},
        {"gltf_texture_renders", gltf_texture_renders},
        {"obj_map_kd", obj_map_kd},
        {"exr_round_trip", exr_round_trip},
        {"bad_files", bad_files},
    };
    int ran = 0;
    for (const auto& t : tests) {
        if (argc > 1 && t.first != argv[1]) continue;
        ++ran;
        const int before = g_failures;
        try {
            t.second();
        } catch (const std::exception& e) {
            ++g_failures;
            std::fprintf(stderr, "%s: unexpected exception: %s\n", t.first.c_str(), e.what());
        }
        std::printf("%s: %s\n", t.first.c_str(), g_failures == before ? "ok" : "FAILED");
    }
    if (ran == 0) {
        std::fprintf(stderr, "no test named %s\n", argc > 1 ? argv[1] : "");
        return 2;
    }
    std::printf("%d checks, %d failed\n", g_checks, g_failures);
    return g_failures == 0 ? 0 : 1;
}
