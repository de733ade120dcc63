// svla kernels — scalar references of the vision kernels (contracts in kernels/kernels.h).
#pragma once

#include "kernels/kernels.h"

namespace svla::kernels::ref {

void conv_taps_f32(const ConvTaps& c, int co0, int co1, int p0, int p1);
void group_norm_f32(float* out, const float* in, size_t plane_stride, int channels, int groups, int height, int width,
                    const float* gamma, const float* beta, float eps, bool swish, int g0, int g1);
void nearest_code_f32(int32_t* index, const float* x, int n, int d, const float* codebook_t, const float* code_norms,
                      int n_codes);
void conv_taps_u8s8(const ConvTapsU8S8& c, int co0, int co1, int p0, int p1);
void min_max_f32(const float* x, size_t plane_stride, int c0, int c1, int height, int width, float* min, float* max);
void quantize_u8x4(uint8_t* q, ptrdiff_t q_gstride, const float* x, ptrdiff_t x_cstride, float inv_scale, int zero_point,
                   int g0, int g1, int p0, int p1);
// The dequantised output of one position: shared so every variant rounds the same way.
inline float dequantize_conv(int32_t acc, int32_t zero_point, int32_t w_sum, float scale, const float* bias, int co) {
    const float v = static_cast<float>(acc - zero_point * w_sum) * scale;
    return bias ? v + bias[co] : v;
}

// Pieces the SIMD variants share with the reference so that their results agree.
// Mean and 1/sqrt(var + eps) of one group, accumulated in double over the image of each plane.
void group_stats(const float* in, size_t plane_stride, int group_channels, int height, int width, float eps,
                 float* mean, float* rstd);
// Zeros the one-pixel border of a bordered plane.
void zero_border(float* plane, int height, int width);

}  // namespace svla::kernels::ref
