// svla runtime — Pillow's bicubic resize of 8-bit RGB, value for value.
//
// UniVLA and StructVLA feed every camera frame through PIL `Image.resize((W, H))`, whose default for
// RGB is BICUBIC, before the Emu3 VQ encoder; the codes the policy sees depend on those exact bytes.
// This reproduces Pillow's semantics (src/libImaging/Resample.c, Pillow 9.x):
//  * the cubic convolution kernel with a = −0.5 and support 2, widened by the scale factor when
//    shrinking (antialiasing: support · in/out, kernel argument divided by in/out);
//  * per output sample, taps [xmin, xmin + n) with xmin = (int)(center − support + 0.5) and
//    xmax = (int)(center + support + 0.5) clipped to the image, center = (x + 0.5) · in/out, weights
//    evaluated in double at (x + xmin − center + 0.5) / filterscale and normalised to sum 1;
//  * weights rounded to fixed point with 22 fraction bits (round half away from zero), sums in int32
//    starting at 2^21, result = clamp(sum >> 22, 0, 255);
//  * two separable passes, horizontal first, each rounded to 8 bits; a pass is skipped when its side
//    keeps its size; the horizontal pass only computes the rows the vertical pass reads.
//
// All memory (coefficient tables, the intermediate image) is reserved at creation for inputs up to a
// maximum size; a frame of another size re-plans the tables in place, without allocating.
#pragma once

#include <cstdint>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/image/rgb_image.h"

namespace svla::runtime::image {

// Pillow's fixed-point weights: 32 bits − 8 bits of result − 2 bits of headroom.
constexpr int kResizePrecisionBits = 22;

// The taps of one output sample along one axis.
struct ResizeTaps {
    int first = 0;  // first input index
    int count = 0;  // number of inputs, weights in coefficients[0 .. count)
};

// One axis of a resize: taps and fixed-point weights for every output index.
class ResizeAxis {
public:
    // Reserves room for any input size up to max_in.
    void reserve(int max_in, int out);
    // Computes the taps for in → out (in ≤ the reserved maximum). Allocation-free.
    void plan(int in, int out);

    int in_size() const { return in_; }
    int out_size() const { return out_; }
    int kernel_size() const { return ksize_; }
    const ResizeTaps& taps(int i) const { return taps_[i]; }
    const int32_t* weights(int i) const { return weights_.data() + static_cast<size_t>(i) * ksize_; }
    // The weight before fixed-point rounding, for tests.
    double weight_exact(int i, int k) const { return exact_[static_cast<size_t>(i) * ksize_ + k]; }

    // ksize of Pillow for in → out: 2·ceil(support) + 1.
    static int kernel_size_for(int in, int out);

private:
    int in_ = 0, out_ = 0, ksize_ = 0;
    std::vector<ResizeTaps> taps_;
    std::vector<int32_t> weights_;
    std::vector<double> exact_;
};

class BicubicResizer {
public:
    // A resizer to out_width × out_height for inputs of at most max_in_width × max_in_height.
    static Result<BicubicResizer> create(int max_in_width, int max_in_height, int out_width, int out_height);

    // dst must be out_width × out_height; src at most the maximum input size.
    Status resize(RgbView src, RgbMutableView dst);

    int out_width() const { return horizontal_.out_size(); }
    int out_height() const { return vertical_.out_size(); }
    const ResizeAxis& horizontal() const { return horizontal_; }
    const ResizeAxis& vertical() const { return vertical_; }

private:
    void plan_for(int in_width, int in_height);
    void horizontal_pass(RgbView src, int first_row, RgbMutableView dst) const;
    void vertical_pass(RgbView src, int row_offset, RgbMutableView dst);

    int max_in_width_ = 0, max_in_height_ = 0;
    ResizeAxis horizontal_, vertical_;
    bool planned_ = false;
    std::vector<uint8_t> intermediate_;  // horizontal pass output: out_width × (rows read by the vertical pass)
    std::vector<int32_t> row_sums_;      // vertical pass accumulators for one output row
};

}  // namespace svla::runtime::image
