#include "gltf_scene.h"

#include <assimp/Importer.hpp>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>

namespace bpm_host {
namespace {

// --- The few glTF fields assimp 5.2 does not carry over ------------------------------------
// (KHR_materials_emissive_strength, and the camera's exact yfov and aspect ratio), read from
// the file's JSON with a small parser of our own.

struct Json {
    enum Kind { Null, Bool, Number, String, Array, Object } kind = Null;
    double number = 0.0;
    std::string text;
    std::vector<Json> items;                           // Array
    std::vector<std::pair<std::string, Json>> fields;  // Object

    const Json* get(const std::string& key) const {
        for (const auto& f : fields) {
            if (f.first == key) return &f.second;
        }
        return nullptr;
    }
    const Json* at(size_t i) const { return kind == Array && i < items.size() ? &items[i] : nullptr; }
    double number_or(double fallback) const { return kind == Number ? number : fallback; }
};

class JsonParser {
public:
    explicit JsonParser(const std::string& s) : s_(s) {}
    bool parse(Json& out) {
        if (!value(out, 0)) return false;
        space();
        return pos_ == s_.size();
    }

private:
    void space() {
        while (pos_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[pos_]))) ++pos_;
    }
    bool literal(const char* word) {
        size_t n = std::strlen(word);
        if (s_.compare(pos_, n, word) != 0) return false;
        pos_ += n;
        return true;
    }
    bool string(std::string& out) {
        if (pos_ >= s_.size() || s_[pos_] != '"') return false;
        ++pos_;
        while (pos_ < s_.size() && s_[pos_] != '"') {
            char c = s_[pos_++];
            if (c == '\\') {
                if (pos_ >= s_.size()) return false;
                char e = s_[pos_++];
                switch (e) {
                case 'n': out += '\n'; break;
                case 't': out += '\t'; break;
                case 'r': out += '\r'; break;
                case 'b': out += '\b'; break;
                case 'f': out += '\f'; break;
                case 'u':  // kept as '?': names only appear in messages
                    if (pos_ + 4 > s_.size()) return false;
                    pos_ += 4;
                    out += '?';
                    break;
                default: out += e;
                }
            } else {
                out += c;
            }
        }
        if (pos_ >= s_.size()) return false;
        ++pos_;
        return true;
    }
    bool value(Json& out, int depth) {
        if (depth > 64) return false;
        space();
        if (pos_ >= s_.size()) return false;
        const char c = s_[pos_];
        if (c == '{') {
            out.kind = Json::Object;
            ++pos_;
            space();
            if (pos_ < s_.size() && s_[pos_] == '}') return ++pos_, true;
            for (;;) {
                space();
                std::string key;
                if (!string(key)) return false;
                space();
                if (pos_ >= s_.size() || s_[pos_] != ':') return false;
                ++pos_;
                Json v;
                if (!value(v, depth + 1)) return false;
                out.fields.emplace_back(std::move(key), std::move(v));
                space();
                if (pos_ < s_.size() && s_[pos_] == ',') {
                    ++pos_;
                    continue;
                }
                if (pos_ < s_.size() && s_[pos_] == '}') return ++pos_, true;
                return false;
            }
        }
        if (c == '[') {
            out.kind = Json::Array;
            ++pos_;
            space();
            if (pos_ < s_.size() && s_[pos_] == ']') return ++pos_, true;
            for (;;) {
                Json v;
                if (!value(v, depth + 1)) return false;
                out.items.push_back(std::move(v));
                space();
                if (pos_ < s_.size() && s_[pos_] == ',') {
                    ++pos_;
                    continue;
                }
                if (pos_ < s_.size() && s_[pos_] == ']') return ++pos_, true;
                return false;
            }
        }
        if (c == '"') {
            out.kind = Json::String;
            return string(out.text);
        }
        if (literal("true")) return out.kind = Json::Bool, out.number = 1, true;
        if (literal("false")) return out.kind = Json::Bool, true;
        if (literal("null")) return out.kind = Json::Null, true;
        const char* begin = s_.c_str() + pos_;
        char* end = nullptr;
        out.number = std::strtod(begin, &end);
        if (end == begin) return false;
        out.kind = Json::Number;
        pos_ += static_cast<size_t>(end - begin);
        return true;
    }

    const std::string& s_;
    size_t pos_ = 0;
};

uint32_t le32(const unsigned char* p) {
    return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}

// The glTF JSON of a .gltf file, or of a .glb's first chunk.
Json read_gltf_json(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw SceneError(path + ": cannot open the file");
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::string text;
    if (bytes.size() >= 4 && bytes.compare(0, 4, "glTF") == 0) {
        const auto* b = reinterpret_cast<const unsigned char*>(bytes.data());
        if (bytes.size() < 20 || le32(b + 4) != 2 || le32(b + 16) != 0x4E4F534Au) {
            throw SceneError(path + ": not a glTF 2.0 binary file (bad header or first chunk)");
        }
        const uint32_t n = le32(b + 12);
        if (n > bytes.size() - 20) throw SceneError(path + ": the glTF binary file is truncated");
        text = bytes.substr(20, n);
    } else {
        text = std::move(bytes);
    }
    Json root;
    if (!JsonParser(text).parse(root) || root.kind != Json::Object) {
        throw SceneError(path + ": not a glTF file (its JSON does not parse)");
    }
    const Json* asset = root.get("asset");
    const Json* version = asset ? asset->get("version") : nullptr;
    if (!version || version->kind != Json::String || version->text.compare(0, 2, "2.") != 0) {
        throw SceneError(path + ": not a glTF 2.0 file (asset.version must be \"2.x\")");
    }
    return root;
}

// --- Small geometry on assimp's types --------------------------------------------------------

aiVector3D normalized(aiVector3D v) {
    const float l = v.Length();
    return l > 0.0f ? v / l : v;
}

std::string one_line(std::string s) {
    std::replace(s.begin(), s.end(), '\n', ' ');
    while (!s.empty() && (s.back() == ' ' || s.back() == '\r')) s.pop_back();
    return s;
}

float clamp01(float v, bool& clamped) {
    const float c = std::isfinite(v) ? std::min(std::max(v, 0.0f), 1.0f) : 0.0f;
    clamped |= c != v;
    return c;
}

std::string directory_of(const std::string& path) {
    const size_t slash = path.find_last_of('/');
    return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

// The global transform of the node named `name` (identity when there is none).
aiMatrix4x4 transform_of(const aiScene* s, const aiString& name) {
    const aiNode* node = s->mRootNode ? s->mRootNode->FindNode(name) : nullptr;
    aiMatrix4x4 m;
    for (; node; node = node->mParent) m = node->mTransformation * m;
    return m;
}

struct Loader {
    Loader(const std::string& p, const aiScene* a, const Json& j) : path(p), ai(a), json(j) {}

    const std::string& path;
    const aiScene* ai;
    const Json& json;
    Scene scene;
    std::vector<bool> emissive;    // per bpm material
    std::map<std::string, int32_t> texture_ids;
    bool any_texture = false;
    uint32_t fallback = 0;
    bool fallback_used = false;
    size_t degenerate = 0;

    void warn(const std::string& w) { scene.warnings.push_back(path + ": " + w); }

    // The texture named by a material's base-colour slot: embedded ("*N" or by name) or a
    // file beside the glTF.
    int32_t texture(const aiString& ref, const std::string& material_name) {
        const std::string key = ref.C_Str();
        auto found = texture_ids.find(key);
        if (found != texture_ids.end()) return found->second;
        Texture t;
        try {
            if (const aiTexture* embedded = ai->GetEmbeddedTexture(ref.C_Str())) {
                if (embedded->mHeight != 0) {
                    throw SceneError("an embedded texture stored as raw texels is not supported");
                }
                t = decode_texture(reinterpret_cast<const unsigned char*>(embedded->pcData), embedded->mWidth,
                                   "embedded image " + key);
            } else {
                t = load_texture(directory_of(path) + key);
            }
        } catch (const SceneError& e) {
            throw SceneError(path + ": material '" + material_name + "': " + e.what());
        }
        scene.textures.textures.push_back(std::move(t));
        const auto id = static_cast<int32_t>(scene.textures.textures.size() - 1);
        texture_ids[key] = id;
        return id;
    }

    // The file's material that assimp's material `index` came from. Assimp orders them as it
    // meets them, so named ones are matched by name, and the k-th unnamed one of assimp's to
    // the k-th unnamed one of the file's; nullptr for assimp's stand-in for primitives without
    // a material (an unnamed one past the file's own).
    const Json* json_material(const std::string& name, unsigned index) const {
        const Json* materials = json.get("materials");
        if (!materials || materials->kind != Json::Array) return nullptr;
        auto name_of = [](const Json& m) {
            const Json* n = m.get("name");
            return n && n->kind == Json::String ? n->text : std::string();
        };
        size_t k = 0;  // unnamed materials of assimp's before this one
        for (unsigned i = 0; name.empty() && i < index && i < ai->mNumMaterials; ++i) {
            aiString other;
            if (ai->mMaterials[i]->Get(AI_MATKEY_NAME, other) != AI_SUCCESS || other.length == 0) ++k;
        }
        for (const Json& m : materials->items) {
            const std::string mname = name_of(m);
            if (!name.empty() && mname == name) return &m;
            if (name.empty() && mname.empty() && k-- == 0) return &m;
        }
        return nullptr;
    }

    void material(unsigned index) {
        const aiMaterial* m = ai->mMaterials[index];
        aiString ainame;
        std::string name = m->Get(AI_MATKEY_NAME, ainame) == AI_SUCCESS ? ainame.C_Str() : "";
        if (name.empty()) name = "material " + std::to_string(index);
        const Json* jm = json_material(ainame.C_Str(), index);
        BpmMaterial out{};
        out.ior = 1.5f;
        out.roughness = 0.5f;
        if (!jm) {  // assimp's stand-in for primitives without a material
            out.kind = BPM_MATERIAL_DIFFUSE;
            out.color[0] = out.color[1] = out.color[2] = 0.8f;
            scene.materials.push_back(out);
            scene.material_names.push_back("(default white)");
            scene.interiors.push_back("");
            scene.textures.base_color.push_back(-1);
            emissive.push_back(false);
            return;
        }
        aiColor4D base(1.0f, 1.0f, 1.0f, 1.0f);
        if (m->Get(AI_MATKEY_BASE_COLOR, base) != AI_SUCCESS) m->Get(AI_MATKEY_COLOR_DIFFUSE, base);
        float metallic = 1.0f, roughness = 1.0f, transmission = 0.0f, ior = 1.5f;
        m->Get(AI_MATKEY_METALLIC_FACTOR, metallic);
        m->Get(AI_MATKEY_ROUGHNESS_FACTOR, roughness);
        m->Get(AI_MATKEY_TRANSMISSION_FACTOR, transmission);
        m->Get(AI_MATKEY_REFRACTI, ior);
        bool clamped = false;
        for (int k = 0; k < 3; ++k) out.color[k] = clamp01(base[k], clamped);
        if (clamped) warn("material '" + name + "': base colour clamped to [0, 1]");
        roughness = std::isfinite(roughness) ? std::min(std::max(roughness, 0.0f), 1.0f) : 1.0f;
        if (transmission >= 0.5f) {
            out.kind = BPM_MATERIAL_DIELECTRIC;
            if (ior > 0.0f && std::isfinite(ior)) {
                out.ior = ior;
            } else {
                warn("material '" + name + "': ior must be > 0; using 1.5");
            }
            if (roughness > 0.0f) warn("material '" + name + "': rough transmission is rendered smooth");
        } else if (metallic >= 0.5f) {
            out.kind = roughness < 0.01f ? BPM_MATERIAL_MIRROR : BPM_MATERIAL_GLOSSY;
            out.roughness = roughness;
        } else {
            out.kind = BPM_MATERIAL_DIFFUSE;
        }
        // Emission: emissiveFactor times KHR_materials_emissive_strength.
        aiColor3D emission(0.0f, 0.0f, 0.0f);
        m->Get(AI_MATKEY_COLOR_EMISSIVE, emission);
        float strength = 1.0f;
        const Json* ext = jm->get("extensions");
        const Json* es = ext ? ext->get("KHR_materials_emissive_strength") : nullptr;
        const Json* es_value = es ? es->get("emissiveStrength") : nullptr;
        if (es_value) strength = static_cast<float>(es_value->number_or(1.0));
        bool lit = false;
        for (int k = 0; k < 3; ++k) {
            const float e = emission[k] * strength;
            out.emission[k] = std::isfinite(e) && e > 0.0f ? e : 0.0f;
            lit |= out.emission[k] > 0.0f;
        }
        // Base-colour texture; the other texture slots are ignored (README).
        int32_t tex = -1;
        aiString ref;
        if (m->GetTexture(aiTextureType_BASE_COLOR, 0, &ref) == AI_SUCCESS ||
            m->GetTexture(aiTextureType_DIFFUSE, 0, &ref) == AI_SUCCESS) {
            tex = texture(ref, name);
            any_texture = true;
        }
        for (aiTextureType t : {aiTextureType_NORMALS, aiTextureType_EMISSIVE, aiTextureType_LIGHTMAP,
                                aiTextureType_METALNESS, aiTextureType_DIFFUSE_ROUGHNESS, aiTextureType_UNKNOWN}) {
            if (m->GetTextureCount(t) > 0) {
                warn("material '" + name + "': only the base-colour texture is used; others are ignored");
                break;
            }
        }
        scene.materials.push_back(out);
        scene.material_names.push_back(name);
        scene.interiors.push_back("");
        scene.textures.base_color.push_back(tex);
        emissive.push_back(lit);
    }

    void mesh(const aiMesh* am, const aiMatrix4x4& to_world) {
        if (!(am->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) return;
        const uint32_t material = am->mMaterialIndex < scene.materials.size() ? am->mMaterialIndex : fallback;
        if (material == fallback) fallback_used = true;
        const aiMatrix3x3 normal_matrix = aiMatrix3x3(to_world).Inverse().Transpose();
        // A mirroring transform turns the winding around; the faces keep the side they face.
        const bool flips = aiMatrix3x3(to_world).Determinant() < 0.0f;
        Mesh& mesh = scene.mesh;
        const auto base = static_cast<uint32_t>(mesh.positions.size() / 3);
        for (unsigned i = 0; i < am->mNumVertices; ++i) {
            const aiVector3D p = to_world * am->mVertices[i];
            if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
                throw SceneError(path + ": mesh '" + am->mName.C_Str() + "': a vertex is not finite");
            }
            mesh.positions.insert(mesh.positions.end(), {p.x, p.y, p.z});
        }
        for (unsigned f = 0; f < am->mNumFaces; ++f) {
            const aiFace& face = am->mFaces[f];
            if (face.mNumIndices != 3) continue;
            unsigned c[3] = {face.mIndices[0], face.mIndices[1], face.mIndices[2]};
            if (flips) std::swap(c[1], c[2]);
            if (c[0] >= am->mNumVertices || c[1] >= am->mNumVertices || c[2] >= am->mNumVertices) {
                throw SceneError(path + ": mesh '" + am->mName.C_Str() + "': a vertex index is out of range");
            }
            const float* v[3];
            for (int k = 0; k < 3; ++k) v[k] = &mesh.positions[3 * (base + c[k])];
            const aiVector3D e1(v[1][0] - v[0][0], v[1][1] - v[0][1], v[1][2] - v[0][2]);
            const aiVector3D e2(v[2][0] - v[0][0], v[2][1] - v[0][1], v[2][2] - v[0][2]);
            const aiVector3D cr = e1 ^ e2;
            const float len = cr.Length();
            if (!(len > 0.0f) || !std::isfinite(len)) {
                ++degenerate;
                continue;
            }
            const aiVector3D n = cr / len;
            for (int k = 0; k < 3; ++k) {
                mesh.indices.push_back(base + c[k]);
                aiVector3D cn = n;
                if (am->HasNormals()) {
                    const aiVector3D sn = normalized(normal_matrix * am->mNormals[c[k]]);
                    if (sn.Length() > 0.5f && std::isfinite(sn.x + sn.y + sn.z)) {
                        cn = sn;
                        mesh.has_vertex_normals = true;
                    }
                }
                mesh.corner_normals.insert(mesh.corner_normals.end(), {cn.x, cn.y, cn.z});
                float uv[2] = {0.0f, 0.0f};
                if (am->HasTextureCoords(0)) {
                    uv[0] = am->mTextureCoords[0][c[k]].x;
                    uv[1] = am->mTextureCoords[0][c[k]].y;
                }
                mesh.corner_uvs.insert(mesh.corner_uvs.end(), {uv[0], uv[1]});
            }
            mesh.materials.push_back(material);
            if (material < emissive.size() && emissive[material]) {
                BpmEmitter e{};
                e.kind = BPM_EMITTER_TRIANGLE;
                for (int k = 0; k < 3; ++k) {
                    std::copy(v[k], v[k] + 3, e.vertices[k]);
                    e.radiance[k] = scene.materials[material].emission[k];
                }
                e.material = material;
                scene.emitters.push_back(e);
            }
        }
    }

    void node(const aiNode* n, const aiMatrix4x4& parent, int depth) {
        if (depth > 256) throw SceneError(path + ": the node tree is deeper than 256");
        const aiMatrix4x4 m = parent * n->mTransformation;
        for (unsigned i = 0; i < n->mNumMeshes; ++i) {
            if (n->mMeshes[i] < ai->mNumMeshes) mesh(ai->mMeshes[n->mMeshes[i]], m);
        }
        for (unsigned i = 0; i < n->mNumChildren; ++i) node(n->mChildren[i], m, depth + 1);
    }

    void camera() {
        if (ai->mNumCameras == 0) return;
        if (ai->mNumCameras > 1) warn("only the first of " + std::to_string(ai->mNumCameras) + " cameras is used");
        // A glTF camera sits at its node's origin, looking down its -z with +y up. (Assimp 5.2
        // also copies the node's translation into mPosition, so that is not used.)
        const aiCamera* c = ai->mCameras[0];
        const aiMatrix4x4 m = transform_of(ai, c->mName);
        const aiMatrix3x3 r(m);
        const aiVector3D pos = m * aiVector3D(0.0f, 0.0f, 0.0f);
        const aiVector3D dir = normalized(r * aiVector3D(0.0f, 0.0f, -1.0f));
        const aiVector3D up = normalized(r * aiVector3D(0.0f, 1.0f, 0.0f));
        CameraSpec& cam = scene.camera;
        const aiVector3D at = pos + dir;
        const float p[3] = {pos.x, pos.y, pos.z}, a[3] = {at.x, at.y, at.z}, u[3] = {up.x, up.y, up.z};
        std::copy(p, p + 3, cam.position);
        std::copy(a, a + 3, cam.look_at);
        std::copy(u, u + 3, cam.up);
        // yfov and aspectRatio as the file has them (assimp keeps a horizontal angle).
        const Json* cams = json.get("cameras");
        const Json* jc = cams ? cams->at(0) : nullptr;
        const Json* type = jc ? jc->get("type") : nullptr;
        const Json* persp = jc ? jc->get("perspective") : nullptr;
        if (!persp || (type && type->text != "perspective")) {
            throw SceneError(path + ": the first camera is not a perspective camera");
        }
        const Json* yfov = persp->get("yfov");
        const double fov = yfov ? yfov->number_or(0.0) * 180.0 / M_PI : 0.0;
        if (!(fov > 0.0 && fov < 180.0)) throw SceneError(path + ": the first camera needs a yfov in (0, pi)");
        cam.vfov_degrees = static_cast<float>(fov);
        const Json* aspect = persp->get("aspectRatio");
        const double ar = aspect ? aspect->number_or(0.0) : 0.0;
        cam.height = 512;
        cam.width = ar > 0.0 && ar < 64.0 ? static_cast<uint32_t>(std::max(1.0, std::round(512.0 * ar))) : 512;
        scene.has_camera = true;
    }

    // A warning for each extension the file uses that bpm-render does not map (geometry
    // compression is assimp's to decode).
    void extensions() {
        static const char* const mapped[] = {"KHR_materials_emissive_strength", "KHR_materials_transmission",
                                             "KHR_materials_ior", "KHR_lights_punctual",
                                             "KHR_draco_mesh_compression", "KHR_mesh_quantization"};
        const Json* used = json.get("extensionsUsed");
        if (!used || used->kind != Json::Array) return;
        for (const Json& e : used->items) {
            if (e.kind != Json::String) continue;
            if (std::find_if(std::begin(mapped), std::end(mapped), [&](const char* m) { return e.text == m; }) ==
                std::end(mapped)) {
                warn("extension " + e.text + " is ignored");
            }
        }
    }

    void lights() {
        size_t ignored = 0;
        for (unsigned i = 0; i < ai->mNumLights; ++i) {
            const aiLight* l = ai->mLights[i];
            if (l->mType != aiLightSource_POINT) {
                ++ignored;
                continue;
            }
            const aiVector3D p = transform_of(ai, l->mName) * l->mPosition;
            BpmEmitter e{};
            e.kind = BPM_EMITTER_POINT;
            e.vertices[0][0] = p.x;
            e.vertices[0][1] = p.y;
            e.vertices[0][2] = p.z;
            const float c[3] = {l->mColorDiffuse.r, l->mColorDiffuse.g, l->mColorDiffuse.b};
            for (int k = 0; k < 3; ++k) e.radiance[k] = std::isfinite(c[k]) && c[k] > 0.0f ? c[k] : 0.0f;
            if (std::max({e.radiance[0], e.radiance[1], e.radiance[2]}) > 0.0f) scene.emitters.push_back(e);
        }
        if (ignored > 0) {
            warn(std::to_string(ignored) + " spot or directional light(s) ignored (bpm has point lights only)");
        }
    }
};

}  // namespace

bool is_gltf_path(const std::string& path) {
    std::string lower(path);
    std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
    auto ends = [&](const std::string& ext) {
        return lower.size() >= ext.size() && lower.compare(lower.size() - ext.size(), ext.size(), ext) == 0;
    };
    return ends(".gltf") || ends(".glb");
}

Scene load_gltf(const std::string& path) {
    const Json json = read_gltf_json(path);
    Assimp::Importer importer;
    importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
    const aiScene* ai = importer.ReadFile(
        path, aiProcess_Triangulate | aiProcess_SortByPType | aiProcess_ValidateDataStructure);
    if (!ai || (ai->mFlags & AI_SCENE_FLAGS_INCOMPLETE) || !ai->mRootNode) {
        throw SceneError(path + ": not a readable glTF file: " + one_line(importer.GetErrorString()));
    }
    Loader load(path, ai, json);
    for (unsigned i = 0; i < ai->mNumMaterials; ++i) load.material(i);
    load.fallback = static_cast<uint32_t>(load.scene.materials.size());
    load.node(ai->mRootNode, aiMatrix4x4(), 0);
    if (load.fallback_used) {
        BpmMaterial white{};
        white.kind = BPM_MATERIAL_DIFFUSE;
        white.color[0] = white.color[1] = white.color[2] = 0.8f;
        white.ior = 1.5f;
        white.roughness = 0.5f;
        load.scene.materials.push_back(white);
        load.scene.material_names.push_back("(default white)");
        load.scene.interiors.push_back("");
        load.scene.textures.base_color.push_back(-1);
    }
    load.camera();
    load.lights();
    load.extensions();
    if (load.degenerate > 0) load.warn("dropped " + std::to_string(load.degenerate) + " degenerate triangles");
    if (load.scene.mesh.triangle_count() == 0) throw SceneError(path + ": no triangles");
    if (!load.any_texture) std::vector<float>().swap(load.scene.mesh.corner_uvs);
    return std::move(load.scene);
}

}  // namespace bpm_host
