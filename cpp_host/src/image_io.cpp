#include "image_io.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <stdexcept>

#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <stb_image_write.h>

namespace bpm_host {

uint8_t to_srgb8(float linear, float exposure_scale) {
    float v = linear * exposure_scale;
    if (!(v > 0.0f)) return 0;  // also NaN
    if (v >= 1.0f) return 255;
    float s = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
    return static_cast<uint8_t>(std::lround(s * 255.0f));
}

namespace {

// A file being written, whose every write, flush and close is checked.
struct OutFile {
    std::string path;
    std::FILE* f = nullptr;
    bool failed = false;
    int error = 0;

    OutFile(const std::string& p, const char* what) : path(p) {
        f = std::fopen(p.c_str(), "wb");
        if (!f) throw std::runtime_error(p + ": cannot write the " + what + " file: " + std::strerror(errno));
    }
    ~OutFile() {
        if (f) std::fclose(f);
    }
    void write(const void* data, size_t bytes) {
        if (failed || bytes == 0) return;
        if (std::fwrite(data, 1, bytes, f) != bytes) {
            failed = true;
            error = errno;
        }
    }
    // Flushes and closes; throws if any write, the flush or the close failed.
    void finish(const char* what) {
        if (!failed && std::fflush(f) != 0) failed = true, error = errno;
        if (!failed && std::ferror(f)) failed = true, error = errno;
        const int closed = std::fclose(f);
        f = nullptr;
        if (!failed && closed != 0) failed = true, error = errno;
        if (failed) {
            throw std::runtime_error(path + ": cannot write the " + what + " file: " +
                                     (error ? std::strerror(error) : "write error"));
        }
    }
};

void write_to_file(void* context, void* data, int size) {
    static_cast<OutFile*>(context)->write(data, static_cast<size_t>(size));
}

}  // namespace

void write_png(const std::string& path, const Image& image, float exposure_stops) {
    const float scale = std::exp2(exposure_stops);
    std::vector<uint8_t> pixels(image.rgb.size());
    std::transform(image.rgb.begin(), image.rgb.end(), pixels.begin(),
                   [scale](float v) { return to_srgb8(v, scale); });
    const int stride = static_cast<int>(3 * image.width);
    OutFile out(path, "PNG");
    if (!stbi_write_png_to_func(&write_to_file, &out, static_cast<int>(image.width),
                                static_cast<int>(image.height), 3, pixels.data(), stride)) {
        throw std::runtime_error(path + ": cannot encode the PNG file");
    }
    out.finish("PNG");
}

void write_pfm(const std::string& path, const Image& image) {
    OutFile out(path, "PFM");
    // A negative scale says little-endian, the byte order of every machine we build for.
    const std::string header = "PF\n" + std::to_string(image.width) + " " + std::to_string(image.height) + "\n-1.0\n";
    out.write(header.data(), header.size());
    const size_t row = 3 * static_cast<size_t>(image.width);
    for (uint32_t y = image.height; y-- > 0;) {
        out.write(&image.rgb[y * row], row * sizeof(float));
    }
    out.finish("PFM");
}

Image read_pfm(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path + ": cannot open the PFM file");
    std::string magic;
    long long w = 0, h = 0;
    double scale = 0.0;
    in >> magic >> w >> h >> scale;
    in.get();  // the single whitespace before the data
    if (!in || magic != "PF" || w <= 0 || h <= 0 || w > 65536 || h > 65536 || scale >= 0.0) {
        throw std::runtime_error(path + ": not a little-endian RGB PFM file");
    }
    Image image;
    image.width = static_cast<uint32_t>(w);
    image.height = static_cast<uint32_t>(h);
    image.rgb.resize(3 * static_cast<size_t>(w) * static_cast<size_t>(h));
    const size_t row = 3 * static_cast<size_t>(w);
    for (uint32_t y = image.height; y-- > 0;) {
        in.read(reinterpret_cast<char*>(&image.rgb[y * row]), static_cast<std::streamsize>(row * sizeof(float)));
    }
    if (!in) throw std::runtime_error(path + ": the PFM file is truncated");
    return image;
}

}  // namespace bpm_host
