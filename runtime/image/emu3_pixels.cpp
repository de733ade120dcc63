// The Emu3 image processor's pixel arithmetic (see emu3_pixels.h).
#include "runtime/image/emu3_pixels.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace svla::runtime::image {
namespace {

std::array<float, 256> make_table() {
    std::array<float, 256> t{};
    for (int v = 0; v < 256; v++) {
        const float rescaled = static_cast<float>(static_cast<double>(v) * (1.0 / 255.0));
        t[v] = (rescaled - 0.5f) / 0.5f;
    }
    return t;
}

const std::array<float, 256>& table() {
    static const std::array<float, 256> t = make_table();
    return t;
}

// Python's round(): nearest, ties to even.
int round_half_even(double x) { return static_cast<int>(std::nearbyint(x)); }

}  // namespace

float emu3_pixel_value(uint8_t v) { return table()[v]; }

void emu3_normalize_chw(RgbView rgb, float* out) {
    const auto& t = table();
    const size_t plane = static_cast<size_t>(rgb.width) * rgb.height;
    for (int y = 0; y < rgb.height; y++) {
        const uint8_t* s = rgb.row(y);
        float* r = out + static_cast<size_t>(y) * rgb.width;
        float* g = r + plane;
        float* b = g + plane;
        for (int x = 0; x < rgb.width; x++) {
            r[x] = t[s[3 * x + 0]];
            g[x] = t[s[3 * x + 1]];
            b[x] = t[s[3 * x + 2]];
        }
    }
}

Result<ImageSize> emu3_smart_resize(int width, int height, int factor, int min_pixels, int max_pixels) {
    if (factor <= 0 || height < factor || width < factor)
        return Error::make(ErrorCode::kInvalidArgument, "image %dx%d: both sides must be at least %d", width, height, factor);
    if (static_cast<double>(std::max(height, width)) / std::min(height, width) > 5)
        return Error::make(ErrorCode::kInvalidArgument, "image %dx%d: aspect ratio above 5", width, height);
    int h_bar = round_half_even(static_cast<double>(height) / factor) * factor;
    int w_bar = round_half_even(static_cast<double>(width) / factor) * factor;
    const double pixels = static_cast<double>(height) * width;
    if (static_cast<double>(h_bar) * w_bar > max_pixels) {
        const double beta = std::sqrt(pixels / max_pixels);
        h_bar = static_cast<int>(std::floor(height / beta / factor)) * factor;
        w_bar = static_cast<int>(std::floor(width / beta / factor)) * factor;
    } else if (static_cast<double>(h_bar) * w_bar < min_pixels) {
        const double beta = std::sqrt(min_pixels / pixels);
        h_bar = static_cast<int>(std::ceil(height * beta / factor)) * factor;
        w_bar = static_cast<int>(std::ceil(width * beta / factor)) * factor;
    }
    return ImageSize{w_bar, h_bar};
}

}  // namespace svla::runtime::image
