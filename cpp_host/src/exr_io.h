// OpenEXR files of the linear radiance, through Debian's tinyexr: RGB, 32-bit float, ZIP
// compressed, as pbrt, Mitsuba and compositors read them.
#pragma once

#include "image_io.h"

#include <string>

namespace bpm_host {

// True when `path` ends in .exr (any case): the linear image goes to an EXR file there.
bool is_exr_path(const std::string& path);

// Writes the linear values as an RGB float EXR; throws std::runtime_error naming the file.
void write_exr(const std::string& path, const Image& image);

// Reads an EXR's RGB channels (alpha dropped; a one-channel file is grey); throws
// std::runtime_error with one line naming the file and tinyexr's reason.
Image read_exr(const std::string& path);

// Writes the linear image to `path`: an EXR for .exr, else a PFM.
void write_linear(const std::string& path, const Image& image);

// Reads a linear image written by write_linear (an EXR for .exr, else a PFM).
Image read_linear(const std::string& path);

}  // namespace bpm_host
