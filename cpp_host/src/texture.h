// Image textures for bpm-render: PNG or JPEG (anything stb_image reads) decoded from sRGB to
// linear RGB, looked up with bilinear filtering and repeat wrapping. The host does the lookup
// and reports the colour with each hit (BpmHit.albedo); bpm multiplies the material's colour.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace bpm_host {

struct Texture {
    std::string name;  // the file, for messages
    uint32_t width = 0;
    uint32_t height = 0;
    std::vector<float> rgb;  // linear RGB, three floats per texel, rows from the image's top

    // The colour at texture coordinates (u, v), with v pointing up the image (OBJ's and
    // OpenGL's convention: (0, 0) is the bottom-left corner): bilinear between the four
    // nearest texel centres, wrapping around (glTF's default REPEAT).
    void sample(float u, float v, float out[3]) const;
};

// Base-colour textures of a scene's materials.
struct SurfaceTextures {
    std::vector<Texture> textures;
    std::vector<int32_t> base_color;  // per material: index into textures, or -1

    // The texture of `material`, or nullptr.
    const Texture* of(uint32_t material) const {
        if (material >= base_color.size() || base_color[material] < 0) return nullptr;
        return &textures[static_cast<size_t>(base_color[material])];
    }
    bool empty() const { return textures.empty(); }
};

// The sRGB transfer function undone: an 8-bit sRGB value as linear [0, 1].
float srgb8_to_linear(uint8_t v);

// Decodes an encoded image (PNG, JPEG, ...) held in memory; `name` is used in messages.
// Throws SceneError with one line naming it when the data is not an image stb_image reads.
Texture decode_texture(const unsigned char* data, size_t size, const std::string& name);

// Reads and decodes an image file; throws SceneError ("FILE: cannot open the texture file",
// or not an image) in one line.
Texture load_texture(const std::string& path);

}  // namespace bpm_host
