#include "exr_io.h"

#include <tinyexr.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <stdexcept>

namespace bpm_host {
namespace {

// tinyexr's message, freed, as the tail of one line.
std::string take_message(const char* err) {
    std::string m = err ? err : "unknown error";
    if (err) FreeEXRErrorMessage(err);
    while (!m.empty() && (m.back() == '\n' || m.back() == '\r' || m.back() == ' ')) m.pop_back();
    std::replace(m.begin(), m.end(), '\n', ' ');
    return m;
}

}  // namespace

bool is_exr_path(const std::string& path) {
    if (path.size() < 4) return false;
    std::string ext = path.substr(path.size() - 4);
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    return ext == ".exr";
}

void write_exr(const std::string& path, const Image& image) {
    const size_t pixels = static_cast<size_t>(image.width) * image.height;
    if (image.width == 0 || image.height == 0 || image.rgb.size() != 3 * pixels ||
        image.width > static_cast<uint32_t>(std::numeric_limits<int>::max()) ||
        image.height > static_cast<uint32_t>(std::numeric_limits<int>::max())) {
        throw std::runtime_error(path + ": cannot write an EXR of a malformed image");
    }
    // Channels are stored in the file by name, alphabetically (B, G, R), one plane each.
    std::vector<float> planes[3];
    for (int c = 0; c < 3; ++c) {
        planes[c].resize(pixels);
        for (size_t i = 0; i < pixels; ++i) planes[c][i] = image.rgb[3 * i + c];
    }
    float* channel_ptrs[3] = {planes[2].data(), planes[1].data(), planes[0].data()};
    EXRChannelInfo channels[3] = {};
    const char* names[3] = {"B", "G", "R"};
    int pixel_types[3], requested[3];
    for (int c = 0; c < 3; ++c) {
        std::snprintf(channels[c].name, sizeof(channels[c].name), "%s", names[c]);
        pixel_types[c] = TINYEXR_PIXELTYPE_FLOAT;
        requested[c] = TINYEXR_PIXELTYPE_FLOAT;
    }
    EXRImage exr;
    InitEXRImage(&exr);
    exr.num_channels = 3;
    exr.width = static_cast<int>(image.width);
    exr.height = static_cast<int>(image.height);
    exr.images = reinterpret_cast<unsigned char**>(channel_ptrs);
    EXRHeader header;
    InitEXRHeader(&header);
    header.num_channels = 3;
    header.channels = channels;
    header.pixel_types = pixel_types;
    header.requested_pixel_types = requested;
    header.compression_type = TINYEXR_COMPRESSIONTYPE_ZIP;
    const char* err = nullptr;
    if (SaveEXRImageToFile(&exr, &header, path.c_str(), &err) != TINYEXR_SUCCESS) {
        throw std::runtime_error(path + ": cannot write the EXR file (" + take_message(err) + ")");
    }
}

Image read_exr(const std::string& path) {
    float* rgba = nullptr;
    int w = 0, h = 0;
    const char* err = nullptr;
    if (LoadEXR(&rgba, &w, &h, path.c_str(), &err) != TINYEXR_SUCCESS) {
        throw std::runtime_error(path + ": not a readable EXR file (" + take_message(err) + ")");
    }
    if (w <= 0 || h <= 0) {
        std::free(rgba);
        throw std::runtime_error(path + ": the EXR file has no pixels");
    }
    Image image;
    image.width = static_cast<uint32_t>(w);
    image.height = static_cast<uint32_t>(h);
    const size_t pixels = static_cast<size_t>(w) * static_cast<size_t>(h);
    image.rgb.resize(3 * pixels);
    for (size_t i = 0; i < pixels; ++i) {
        for (int c = 0; c < 3; ++c) image.rgb[3 * i + c] = rgba[4 * i + c];
    }
    std::free(rgba);
    return image;
}

void write_linear(const std::string& path, const Image& image) {
    if (is_exr_path(path)) {
        write_exr(path, image);
    } else {
        write_pfm(path, image);
    }
}

Image read_linear(const std::string& path) { return is_exr_path(path) ? read_exr(path) : read_pfm(path); }

}  // namespace bpm_host
