// A small raster canvas for benchmark charts: filled rectangles and bitmap text, saved as PNG.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace bpm_host {

struct Rgb {
    uint8_t r, g, b;
};

class Canvas {
public:
    Canvas(int width, int height, Rgb background);
    void rect(int x0, int y0, int x1, int y1, Rgb color);  // [x0, x1) x [y0, y1), clipped
    // Text with its top-left corner at (x, y), each font pixel drawn as scale x scale.
    void text(int x, int y, const std::string& s, Rgb color, int scale = 2);
    static int text_width(const std::string& s, int scale = 2);
    void save_png(const std::string& path) const;

private:
    int width_, height_;
    std::vector<uint8_t> pixels_;
};

}  // namespace bpm_host
