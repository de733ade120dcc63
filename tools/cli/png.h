// svla tools — PNG files out: 8-bit RGB, no filtering, deflate "stored" blocks (RFC 1950/1951).
//
// Uncompressed on purpose: a foreseen frame is small (a few hundred KB at most), and the writer then
// needs no zlib (the arm64 sysroot has only what tools/deps lists). Every PNG reader accepts it; the
// peer tests read these files back with Pillow.
#pragma once

#include <cstdint>
#include <string>

#include "kernels/base/status.h"

namespace svla::tools::cli {

// The PNG bytes of a packed RGB8 image (row-major, 3 bytes a pixel).
std::string encode_png_rgb8(const uint8_t* rgb, int width, int height);

// Writes encode_png_rgb8(...) to `path`.
Status write_png_rgb8(const std::string& path, const uint8_t* rgb, int width, int height);

}  // namespace svla::tools::cli
