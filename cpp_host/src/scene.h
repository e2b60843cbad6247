// Scenes for bpm-render: Wavefront OBJ + MTL geometry and materials, and the camera sidecar.
#pragma once

#include "bpm.h"
#include "texture.h"

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace bpm_host {

// A triangle soup, ready for Embree and for bpm's emitters.
struct Mesh {
    std::vector<float> positions;       // xyz per vertex
    std::vector<uint32_t> indices;      // three vertex indices per triangle, as the OBJ winds
    std::vector<float> corner_normals;  // nine floats per triangle: the OBJ's vertex normals, or
                                        // the geometric normal where the face has none
    std::vector<uint32_t> materials;    // material index per triangle
    std::vector<float> corner_uvs;      // six floats per triangle (u, v per corner), or empty
                                        // when no material is textured
    bool has_vertex_normals = false;

    size_t triangle_count() const { return indices.size() / 3; }
};

// A medium named in the sidecar file.
struct NamedMedium {
    std::string name;
    BpmMedium medium{};
};

// Camera placement and image size, and the scene's media (the contents of a `.camera`
// sidecar file).
struct CameraSpec {
    float position[3] = {0.0f, 0.0f, 1.0f};
    float look_at[3] = {0.0f, 0.0f, 0.0f};
    float up[3] = {0.0f, 1.0f, 0.0f};
    float vfov_degrees = 45.0f;
    uint32_t width = 512;
    uint32_t height = 512;
    std::vector<NamedMedium> media;
    std::string ambient;  // the medium around everything; empty: vacuum

    BpmCamera to_bpm() const;
};

struct Scene {
    Mesh mesh;
    std::vector<BpmMaterial> materials;       // indexed by Mesh::materials
    std::vector<std::string> material_names;  // for messages and the summary
    std::vector<std::string> interiors;       // per material: `bpm_interior` (empty: none)
    std::vector<BpmEmitter> emitters;         // one per emissive triangle, and point lights
    std::vector<std::string> warnings;        // what the loader changed or ignored
    SurfaceTextures textures;                 // base-colour textures (empty: none)
    bool has_camera = false;                  // the file had a camera (glTF): `camera`
    CameraSpec camera;
};

// A scene or camera file that cannot be used; the message names the file and the reason.
class SceneError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// Loads an OBJ and its MTL files. Materials map as follows (documented in the README):
//   illum 3 or 5                    mirror, colour Ks (white when Ks is black)
//   illum 4, 6 or 7                 glass (dielectric), IOR Ni, colour Tf (white when black)
//   Pr > 0, or illum 2 with Ks > Kd glossy GGX, colour Ks, roughness Pr or sqrt(2 / (Ns + 2))
//   anything else                   diffuse, albedo Kd
//   Ke > 0 on any of them           emission; each such face becomes a triangle emitter
//   map_Kd FILE                     base-colour texture (PNG, JPEG) at the faces' vt coordinates
//   bpm_interior NAME | vacuum      the material closes a volume filled with the sidecar's
//                                   medium NAME (or nothing); see resolve_media
// Faces without a material get a white diffuse one (0.8). Degenerate faces are dropped.
Scene load_obj(const std::string& path);

// Reads a camera sidecar: one `key values...` per line, `#` starts a comment.
//   position X Y Z | look_at X Y Z | up X Y Z | vfov DEGREES | resolution W H
//   medium NAME sigma_a R G B sigma_s R G B g G   (coefficients per scene unit)
//   ambient NAME                                  (the medium around everything)
CameraSpec load_camera(const std::string& path);

// Fills the materials' medium fields from their `bpm_interior` names and the sidecar's
// media, and returns the media in id order (id k + 1 is element k) with the ambient id.
// Throws SceneError for a name the sidecar does not define.
std::vector<BpmMedium> resolve_media(Scene& scene, const CameraSpec& camera, uint32_t& ambient_id);

// The sidecar that belongs to `obj_path`: the same path with `.camera` for `.obj` (or
// `.gltf`, `.glb`).
std::string camera_path_for(const std::string& obj_path);

}  // namespace bpm_host
