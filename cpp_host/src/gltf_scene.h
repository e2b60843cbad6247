// glTF 2.0 scenes (.gltf with its buffers and images, or .glb) for bpm-render, read with
// Debian's assimp. The mapping to bpm's materials and lights is in the README ("glTF scenes").
#pragma once

#include "scene.h"

#include <string>

namespace bpm_host {

// True when `path` ends in .gltf or .glb (any case).
bool is_gltf_path(const std::string& path);

// Loads a glTF 2.0 file: every mesh of the default scene's node tree with its node's
// transform, the metallic-roughness materials mapped to bpm's, base-colour textures (PNG or
// JPEG, files or embedded), emissive materials and point lights as emitters, and the first
// camera (Scene::has_camera). Throws SceneError with one line naming the file and the reason.
Scene load_gltf(const std::string& path);

}  // namespace bpm_host
