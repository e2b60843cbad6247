// Writing the renderer's linear RGB radiance: a tone-mapped sRGB PNG and a linear PFM.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace bpm_host {

// Linear RGB, row by row from the top-left pixel, three floats per pixel.
struct Image {
    uint32_t width = 0;
    uint32_t height = 0;
    std::vector<float> rgb;
};

// The display value of a linear radiance: scaled by 2^exposure, clamped to [0, 1], sRGB-encoded.
uint8_t to_srgb8(float linear, float exposure_scale);

// Writes an 8-bit sRGB PNG; throws std::runtime_error when the file cannot be written.
void write_png(const std::string& path, const Image& image, float exposure_stops);

// Writes the linear values as a little-endian PFM (rows bottom to top, as the format has them).
void write_pfm(const std::string& path, const Image& image);

// Reads a PFM written by write_pfm (or any 3-channel PFM); throws on a malformed file.
Image read_pfm(const std::string& path);

}  // namespace bpm_host
