#include "texture.h"

#include "scene.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>

#define STB_IMAGE_IMPLEMENTATION
#define STBI_FAILURE_USERMSG
#include <stb_image.h>

namespace bpm_host {
namespace {

const std::array<float, 256>& srgb_table() {
    static const std::array<float, 256> table = [] {
        std::array<float, 256> t{};
        for (int i = 0; i < 256; ++i) {
            const double s = i / 255.0;
            t[i] = static_cast<float>(s <= 0.04045 ? s / 12.92 : std::pow((s + 0.055) / 1.055, 2.4));
        }
        return t;
    }();
    return table;
}

// `i` wrapped into [0, n).
int wrap(long i, int n) {
    long m = i % n;
    return static_cast<int>(m < 0 ? m + n : m);
}

}  // namespace

float srgb8_to_linear(uint8_t v) { return srgb_table()[v]; }

void Texture::sample(float u, float v, float out[3]) const {
    if (width == 0 || height == 0 || !std::isfinite(u) || !std::isfinite(v)) {
        out[0] = out[1] = out[2] = 0.0f;
        return;
    }
    // Continuous texel coordinates, with texel centres at integers + 0.5; rows from the top.
    // Coordinates far outside [0, 1] are first brought back by whole repeats.
    const double uu = u - std::floor(u), vv = v - std::floor(v);
    const double x = uu * width - 0.5, y = (1.0 - vv) * height - 0.5;
    const double x0 = std::floor(x), y0 = std::floor(y);
    const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
    const int w = static_cast<int>(width), h = static_cast<int>(height);
    const int xa = wrap(static_cast<long>(x0), w), xb = wrap(static_cast<long>(x0) + 1, w);
    const int ya = wrap(static_cast<long>(y0), h), yb = wrap(static_cast<long>(y0) + 1, h);
    auto texel = [&](int tx, int ty) { return &rgb[3 * (static_cast<size_t>(ty) * width + tx)]; };
    const float *a = texel(xa, ya), *b = texel(xb, ya), *c = texel(xa, yb), *d = texel(xb, yb);
    for (int k = 0; k < 3; ++k) {
        const float top = a[k] + (b[k] - a[k]) * fx;
        const float bottom = c[k] + (d[k] - c[k]) * fx;
        out[k] = std::min(std::max(top + (bottom - top) * fy, 0.0f), 1.0f);
    }
}

Texture decode_texture(const unsigned char* data, size_t size, const std::string& name) {
    if (size == 0 || size > static_cast<size_t>(std::numeric_limits<int>::max())) {
        throw SceneError(name + ": not an image file (empty or too large)");
    }
    int w = 0, h = 0, channels = 0;
    unsigned char* pixels = stbi_load_from_memory(data, static_cast<int>(size), &w, &h, &channels, 3);
    if (!pixels) {
        throw SceneError(name + ": not an image stb_image can read (" + stbi_failure_reason() + ")");
    }
    Texture t;
    t.name = name;
    t.width = static_cast<uint32_t>(w);
    t.height = static_cast<uint32_t>(h);
    const size_t n = 3 * static_cast<size_t>(w) * static_cast<size_t>(h);
    t.rgb.resize(n);
    for (size_t i = 0; i < n; ++i) t.rgb[i] = srgb8_to_linear(pixels[i]);
    stbi_image_free(pixels);
    return t;
}

Texture load_texture(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw SceneError(path + ": cannot open the texture file");
    std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    return decode_texture(bytes.data(), bytes.size(), path);
}

}  // namespace bpm_host
