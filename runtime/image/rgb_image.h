// svla runtime — an 8-bit RGB image in memory.
//
// Rows run top to bottom, 3 bytes per pixel (R, G, B), `stride` bytes from one row to the next
// (at least 3·width). The views do not own their pixels: decoders and resizers write into buffers
// their caller reserved at start-up.
#pragma once

#include <cstddef>
#include <cstdint>

namespace svla::runtime::image {

constexpr int kRgbChannels = 3;

struct RgbView {
    const uint8_t* data = nullptr;
    int width = 0;
    int height = 0;
    int stride = 0;  // bytes per row

    const uint8_t* row(int y) const { return data + static_cast<size_t>(y) * stride; }
};

struct RgbMutableView {
    uint8_t* data = nullptr;
    int width = 0;
    int height = 0;
    int stride = 0;

    uint8_t* row(int y) const { return data + static_cast<size_t>(y) * stride; }
    operator RgbView() const { return {data, width, height, stride}; }  // NOLINT: a writable view reads too
};

// A tightly packed view (stride = 3·width) over `data`.
inline RgbView packed_rgb(const uint8_t* data, int width, int height) {
    return {data, width, height, width * kRgbChannels};
}
inline RgbMutableView packed_rgb(uint8_t* data, int width, int height) {
    return {data, width, height, width * kRgbChannels};
}

inline size_t packed_rgb_bytes(int width, int height) {
    return static_cast<size_t>(width) * static_cast<size_t>(height) * kRgbChannels;
}

}  // namespace svla::runtime::image
