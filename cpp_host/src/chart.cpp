#include "chart.h"

#include <stb_easy_font.h>
#include <stb_image_write.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace bpm_host {

Canvas::Canvas(int width, int height, Rgb background)
    : width_(width), height_(height), pixels_(3 * size_t(width) * size_t(height)) {
    rect(0, 0, width, height, background);
}

void Canvas::rect(int x0, int y0, int x1, int y1, Rgb c) {
    x0 = std::max(x0, 0);
    y0 = std::max(y0, 0);
    x1 = std::min(x1, width_);
    y1 = std::min(y1, height_);
    for (int y = y0; y < y1; ++y) {
        for (int x = x0; x < x1; ++x) {
            uint8_t* p = &pixels_[3 * (size_t(y) * width_ + x)];
            p[0] = c.r;
            p[1] = c.g;
            p[2] = c.b;
        }
    }
}

void Canvas::text(int x, int y, const std::string& s, Rgb color, int scale) {
    // stb_easy_font emits quads of 4 vertices (x, y, z floats and 4 colour bytes each).
    std::vector<char> buffer(s.size() * 300 + 64);
    std::string copy = s;
    int quads = stb_easy_font_print(0.0f, 0.0f, copy.data(), nullptr, buffer.data(), int(buffer.size()));
    for (int q = 0; q < quads; ++q) {
        const float* v = reinterpret_cast<const float*>(buffer.data() + size_t(q) * 4 * 16);
        float qx0 = v[0], qy0 = v[1];
        const float* v2 = reinterpret_cast<const float*>(buffer.data() + size_t(q) * 4 * 16 + 2 * 16);
        float qx1 = v2[0], qy1 = v2[1];
        rect(x + int(std::lround(qx0 * scale)), y + int(std::lround(qy0 * scale)), x + int(std::lround(qx1 * scale)),
             y + int(std::lround(qy1 * scale)), color);
    }
}

int Canvas::text_width(const std::string& s, int scale) {
    std::string copy = s;
    return stb_easy_font_width(copy.data()) * scale;
}

void Canvas::save_png(const std::string& path) const {
    if (!stbi_write_png(path.c_str(), width_, height_, 3, pixels_.data(), 3 * width_)) {
        throw std::runtime_error(path + ": cannot write the PNG file");
    }
}

}  // namespace bpm_host
