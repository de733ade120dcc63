// Pillow-exact bicubic resize (see resize.h). The arithmetic below follows Pillow's semantics term by
// term, in the same precision and order, because a different rounding of one weight changes a pixel.
// This file is compiled with -ffp-contract=off (runtime/module.mk): a fused multiply-add would round
// differently from Pillow's separate multiply and add.
#include "runtime/image/resize.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace svla::runtime::image {
namespace {

constexpr double kBicubicSupport = 2.0;

// Cubic convolution kernel (Keys), a = −0.5, written in the order Pillow evaluates it.
double bicubic(double x) {
    constexpr double a = -0.5;
    if (x < 0.0) x = -x;
    if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1;
    if (x < 2.0) return (((x - 5) * x + 8) * x - 4) * a;
    return 0.0;
}

// in/out as Pillow computes it: the box width is a float (in1 − in0), divided in double.
double scale_of(int in, int out) { return static_cast<double>(static_cast<float>(in)) / out; }

// Round half away from zero into 22 fraction bits.
int32_t to_fixed(double w) {
    const double scaled = w * (1 << kResizePrecisionBits);
    return static_cast<int32_t>(w < 0 ? -0.5 + scaled : 0.5 + scaled);
}

inline uint8_t clip8(int32_t sum) {
    const int32_t v = sum >> kResizePrecisionBits;  // arithmetic shift: floor
    return static_cast<uint8_t>(v < 0 ? 0 : v > 255 ? 255 : v);
}

constexpr int32_t kRoundingHalf = 1 << (kResizePrecisionBits - 1);

}  // namespace

int ResizeAxis::kernel_size_for(int in, int out) {
    const double filterscale = std::max(1.0, scale_of(in, out));
    return static_cast<int>(std::ceil(kBicubicSupport * filterscale)) * 2 + 1;
}

void ResizeAxis::reserve(int max_in, int out) {
    // The kernel size grows with in/out, so the largest input needs the most room.
    const int ksize = kernel_size_for(max_in, out);
    taps_.assign(static_cast<size_t>(out), {});
    weights_.assign(static_cast<size_t>(out) * ksize, 0);
    exact_.assign(static_cast<size_t>(out) * ksize, 0.0);
}

void ResizeAxis::plan(int in, int out) {
    in_ = in;
    out_ = out;
    const double scale = scale_of(in, out);
    const double filterscale = std::max(1.0, scale);
    const double support = kBicubicSupport * filterscale;
    const double inv_filterscale = 1.0 / filterscale;
    ksize_ = kernel_size_for(in, out);
    for (int xx = 0; xx < out; xx++) {
        const double center = (xx + 0.5) * scale;
        const int xmin = std::max(0, static_cast<int>(center - support + 0.5));
        const int xmax = std::min(in, static_cast<int>(center + support + 0.5));
        const int count = std::min(xmax - xmin, ksize_);
        double* k = exact_.data() + static_cast<size_t>(xx) * ksize_;
        double sum = 0.0;
        for (int x = 0; x < count; x++) {
            k[x] = bicubic((x + xmin - center + 0.5) * inv_filterscale);
            sum += k[x];
        }
        for (int x = 0; x < count; x++)
            if (sum != 0.0) k[x] /= sum;
        int32_t* w = weights_.data() + static_cast<size_t>(xx) * ksize_;
        for (int x = 0; x < ksize_; x++) {
            if (x >= count) k[x] = 0.0;
            w[x] = to_fixed(k[x]);
        }
        taps_[xx] = {xmin, std::max(count, 0)};
    }
}

Result<BicubicResizer> BicubicResizer::create(int max_in_width, int max_in_height, int out_width, int out_height) {
    if (max_in_width <= 0 || max_in_height <= 0 || out_width <= 0 || out_height <= 0 || max_in_width > 65535 ||
        max_in_height > 65535 || out_width > 65535 || out_height > 65535)
        return Error::make(ErrorCode::kInvalidArgument, "resize: sizes %dx%d → %dx%d out of range", max_in_width,
                           max_in_height, out_width, out_height);
    BicubicResizer r;
    r.max_in_width_ = max_in_width;
    r.max_in_height_ = max_in_height;
    r.horizontal_.reserve(max_in_width, out_width);
    r.vertical_.reserve(max_in_height, out_height);
    r.horizontal_.plan(out_width, out_width);  // placeholder plans until the first frame
    r.vertical_.plan(out_height, out_height);
    r.intermediate_.assign(packed_rgb_bytes(out_width, max_in_height), 0);
    r.row_sums_.assign(static_cast<size_t>(out_width) * kRgbChannels, 0);
    return r;
}

void BicubicResizer::plan_for(int in_width, int in_height) {
    if (planned_ && horizontal_.in_size() == in_width && vertical_.in_size() == in_height) return;
    horizontal_.plan(in_width, horizontal_.out_size());
    vertical_.plan(in_height, vertical_.out_size());
    planned_ = true;
}

void BicubicResizer::horizontal_pass(RgbView src, int first_row, RgbMutableView dst) const {
    for (int y = 0; y < dst.height; y++) {
        const uint8_t* s = src.row(first_row + y);
        uint8_t* d = dst.row(y);
        for (int xx = 0; xx < dst.width; xx++) {
            const ResizeTaps t = horizontal_.taps(xx);
            const int32_t* w = horizontal_.weights(xx);
            const uint8_t* p = s + static_cast<size_t>(t.first) * kRgbChannels;
            int32_t r = kRoundingHalf, g = kRoundingHalf, b = kRoundingHalf;
            for (int i = 0; i < t.count; i++) {
                r += p[3 * i + 0] * w[i];
                g += p[3 * i + 1] * w[i];
                b += p[3 * i + 2] * w[i];
            }
            d[3 * xx + 0] = clip8(r);
            d[3 * xx + 1] = clip8(g);
            d[3 * xx + 2] = clip8(b);
        }
    }
}

// Integer sums are exact, so accumulating a whole row tap by tap (cache-friendly) gives the same
// result as Pillow's pixel-by-pixel order.
void BicubicResizer::vertical_pass(RgbView src, int row_offset, RgbMutableView dst) {
    const int n = dst.width * kRgbChannels;
    int32_t* acc = row_sums_.data();
    for (int yy = 0; yy < dst.height; yy++) {
        const ResizeTaps t = vertical_.taps(yy);
        const int32_t* w = vertical_.weights(yy);
        for (int j = 0; j < n; j++) acc[j] = kRoundingHalf;
        for (int i = 0; i < t.count; i++) {
            const uint8_t* s = src.row(t.first + i - row_offset);
            const int32_t wi = w[i];
            for (int j = 0; j < n; j++) acc[j] += s[j] * wi;
        }
        uint8_t* d = dst.row(yy);
        for (int j = 0; j < n; j++) d[j] = clip8(acc[j]);
    }
}

Status BicubicResizer::resize(RgbView src, RgbMutableView dst) {
    if (!src.data || !dst.data) return Error(ErrorCode::kInvalidArgument, "resize: null image");
    if (src.width <= 0 || src.height <= 0 || src.width > max_in_width_ || src.height > max_in_height_)
        return Error::make(ErrorCode::kInvalidArgument, "resize: input %dx%d is outside 1x1 .. %dx%d", src.width,
                           src.height, max_in_width_, max_in_height_);
    if (dst.width != out_width() || dst.height != out_height())
        return Error::make(ErrorCode::kInvalidArgument, "resize: output is %dx%d, the resizer makes %dx%d", dst.width,
                           dst.height, out_width(), out_height());
    if (src.stride < src.width * kRgbChannels || dst.stride < dst.width * kRgbChannels)
        return Error(ErrorCode::kInvalidArgument, "resize: row stride shorter than a row");
    plan_for(src.width, src.height);
    const bool need_horizontal = src.width != dst.width;
    const bool need_vertical = src.height != dst.height;
    if (!need_horizontal && !need_vertical) {
        for (int y = 0; y < src.height; y++) std::memcpy(dst.row(y), src.row(y), packed_rgb_bytes(src.width, 1));
        return {};
    }
    if (!need_vertical) {
        horizontal_pass(src, 0, dst);
        return {};
    }
    if (!need_horizontal) {
        vertical_pass(src, 0, dst);
        return {};
    }
    // Only the rows the vertical pass reads: from the first tap of the first output row to the last
    // tap of the last one.
    const int first_row = vertical_.taps(0).first;
    const ResizeTaps last = vertical_.taps(dst.height - 1);
    const int rows = last.first + last.count - first_row;
    const RgbMutableView tmp = packed_rgb(intermediate_.data(), dst.width, rows);
    horizontal_pass(src, first_row, tmp);
    vertical_pass(tmp, first_row, dst);
    return {};
}

}  // namespace svla::runtime::image
