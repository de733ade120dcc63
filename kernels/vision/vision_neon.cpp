// NEON (aarch64 Advanced SIMD) variants of the vision kernels, fp32: the implicit-GEMM convolution
// with a 6 × 16 tile (24 q-register accumulators, 4 loads + 6 broadcasts per 24 FMAs), the group
// norm's normalisation and swish, and the codebook search 4 codes at a time in the reference's
// exact operations. NEON has no masked loads: ragged ends run 4 positions at a time, then the last
// one to three positions through the reference. The int8 convolution stays the reference's here
// (u8 × s8 dot products need i8mm's usdot).
#include <arm_neon.h>

#include <cmath>

#include "kernels/vision/vision_ref.h"

namespace svla::kernels::neon {
namespace {

constexpr int kMr = 6;
constexpr int kBlockTaps = 288;

// NV vectors of 4 positions: 4 (a full 16-position tile) or 1 (the ragged end).
template <int MR, int NV>
void conv_tile(const ConvTaps& c, int co, int p, int ci0, int ci1) {
    const bool first = ci0 == 0, last = ci1 == c.c_in;
    const int n_taps = c.n_taps;
    float32x4_t acc[MR][NV];
    float* out[MR];
    for (int r = 0; r < MR; r++) {
        out[r] = c.out + (co + r) * c.out_cstride + p;
        for (int j = 0; j < NV; j++) acc[r][j] = first ? vdupq_n_f32(0.0f) : vld1q_f32(out[r] + 4 * j);
    }
    const float* w0 = c.w + co * c.w_stride + ci0 * n_taps;
    const ptrdiff_t ws = c.w_stride;
    for (int ci = ci0; ci < ci1; ci++) {
        const float* src = c.in + ci * c.in_cstride + p;
        const float* w = w0 + (ci - ci0) * n_taps;
        for (int t = 0; t < n_taps; t++) {
            const float* s = src + c.taps[t];
            float32x4_t b[NV];
            for (int j = 0; j < NV; j++) b[j] = vld1q_f32(s + 4 * j);
            for (int r = 0; r < MR; r++) {
                const float32x4_t a = vld1q_dup_f32(w + r * ws + t);
                for (int j = 0; j < NV; j++) acc[r][j] = vfmaq_f32(acc[r][j], a, b[j]);
            }
        }
    }
    for (int r = 0; r < MR; r++) {
        if (last && c.bias) {
            const float32x4_t bias = vdupq_n_f32(c.bias[co + r]);
            for (int j = 0; j < NV; j++) acc[r][j] = vaddq_f32(acc[r][j], bias);
        }
        if (last && c.residual) {
            const float* res = c.residual + (co + r) * c.out_cstride + p;
            for (int j = 0; j < NV; j++) acc[r][j] = vaddq_f32(acc[r][j], vld1q_f32(res + 4 * j));
        }
        for (int j = 0; j < NV; j++) vst1q_f32(out[r] + 4 * j, acc[r][j]);
    }
}

template <int NV>
void conv_rows(const ConvTaps& c, int co, int rows, int p, int ci0, int ci1) {
    switch (rows) {
        case 6: conv_tile<6, NV>(c, co, p, ci0, ci1); break;
        case 5: conv_tile<5, NV>(c, co, p, ci0, ci1); break;
        case 4: conv_tile<4, NV>(c, co, p, ci0, ci1); break;
        case 3: conv_tile<3, NV>(c, co, p, ci0, ci1); break;
        case 2: conv_tile<2, NV>(c, co, p, ci0, ci1); break;
        default: conv_tile<1, NV>(c, co, p, ci0, ci1); break;
    }
}

void conv_taps_f32(const ConvTaps& c, int co0, int co1, int p0, int p1) {
    if (co0 >= co1 || p0 >= p1) return;
    const int vec_end = p0 + (p1 - p0) / 4 * 4;
    const int block = c.n_taps >= kBlockTaps ? 1 : kBlockTaps / c.n_taps;
    for (int ci0 = 0; ci0 < c.c_in; ci0 += block) {
        const int ci1 = ci0 + block < c.c_in ? ci0 + block : c.c_in;
        for (int p = p0; p < vec_end;) {
            const bool full = vec_end - p >= 16;
            for (int co = co0; co < co1; co += kMr) {
                const int rows = co1 - co < kMr ? co1 - co : kMr;
                if (full) conv_rows<4>(c, co, rows, p, ci0, ci1);
                else conv_rows<1>(c, co, rows, p, ci0, ci1);
            }
            p += full ? 16 : 4;
        }
    }
    if (vec_end < p1) ref::conv_taps_f32(c, co0, co1, vec_end, p1);
}

// e^x: Cephes' expf polynomial, 2^n built in the exponent bits (as the AVX2 file).
inline float32x4_t exp_ps(float32x4_t x) {
    x = vminq_f32(vmaxq_f32(x, vdupq_n_f32(-87.0f)), vdupq_n_f32(88.0f));
    const float32x4_t n = vrndnq_f32(vmulq_f32(x, vdupq_n_f32(1.44269504088896341f)));
    float32x4_t r = vfmsq_f32(x, n, vdupq_n_f32(0.693359375f));
    r = vfmsq_f32(r, n, vdupq_n_f32(-2.12194440e-4f));
    float32x4_t p = vdupq_n_f32(1.9875691500e-4f);
    p = vfmaq_f32(vdupq_n_f32(1.3981999507e-3f), p, r);
    p = vfmaq_f32(vdupq_n_f32(8.3334519073e-3f), p, r);
    p = vfmaq_f32(vdupq_n_f32(4.1665795894e-2f), p, r);
    p = vfmaq_f32(vdupq_n_f32(1.6666665459e-1f), p, r);
    p = vfmaq_f32(vdupq_n_f32(5.0000001201e-1f), p, r);
    const float32x4_t y = vaddq_f32(vfmaq_f32(r, p, vmulq_f32(r, r)), vdupq_n_f32(1.0f));
    const int32x4_t e = vshlq_n_s32(vaddq_s32(vcvtq_s32_f32(n), vdupq_n_s32(127)), 23);
    return vmulq_f32(y, vreinterpretq_f32_s32(e));
}

void group_norm_f32(float* out, const float* in, size_t plane_stride, int channels, int groups, int height, int width,
                    const float* gamma, const float* beta, float eps, bool swish, int g0, int g1) {
    const int per_group = channels / groups;
    const size_t row = static_cast<size_t>(width) + 2;
    const float32x4_t one = vdupq_n_f32(1.0f);
    for (int g = g0; g < g1; g++) {
        float mean, rstd;
        ref::group_stats(in + g * per_group * plane_stride, plane_stride, per_group, height, width, eps, &mean, &rstd);
        for (int c = g * per_group; c < (g + 1) * per_group; c++) {
            const float scale = rstd * gamma[c];
            const float shift = beta[c] - mean * scale;
            const float32x4_t vs = vdupq_n_f32(scale), vb = vdupq_n_f32(shift);
            for (int y = 1; y <= height; y++) {
                const float* x = in + c * plane_stride + y * row + 1;
                float* o = out + c * plane_stride + y * row + 1;
                int i = 0;
                for (; i + 4 <= width; i += 4) {
                    float32x4_t v = vfmaq_f32(vb, vld1q_f32(x + i), vs);
                    if (swish) v = vmulq_f32(v, vdivq_f32(one, vaddq_f32(one, exp_ps(vnegq_f32(v)))));
                    vst1q_f32(o + i, v);
                }
                for (; i < width; i++) {
                    const float v = x[i] * scale + shift;
                    o[i] = swish ? v * (1.0f / (1.0f + std::exp(-v))) : v;
                }
            }
            ref::zero_border(out + c * plane_stride, height, width);
        }
    }
}

void nearest_code_f32(int32_t* index, const float* x, int n, int d, const float* codebook_t, const float* code_norms,
                      int n_codes) {
    const float32x4_t two = vdupq_n_f32(2.0f);
    for (int i = 0; i < n; i++) {
        const float* xi = x + i * d;
        float x_sq = 0.0f;
        for (int j = 0; j < d; j++) x_sq += xi[j] * xi[j];
        const float32x4_t vx_sq = vdupq_n_f32(x_sq);
        float32x4_t best = vdupq_n_f32(INFINITY);
        int32x4_t best_k = vdupq_n_s32(0);
        const int32_t first_lanes[4] = {0, 1, 2, 3};
        int32x4_t k_vec = vld1q_s32(first_lanes);
        int k = 0;
        for (; k + 4 <= n_codes; k += 4) {
            float32x4_t dot = vdupq_n_f32(0.0f);
            for (int j = 0; j < d; j++) dot = vfmaq_f32(dot, vdupq_n_f32(xi[j]), vld1q_f32(codebook_t + j * n_codes + k));
            const float32x4_t dist = vsubq_f32(vaddq_f32(vx_sq, vld1q_f32(code_norms + k)), vmulq_f32(two, dot));
            const uint32x4_t better = vcltq_f32(dist, best);
            best = vbslq_f32(better, dist, best);
            best_k = vbslq_s32(better, k_vec, best_k);
            k_vec = vaddq_s32(k_vec, vdupq_n_s32(4));
        }
        float lane_best[4];
        int32_t lane_k[4];
        vst1q_f32(lane_best, best);
        vst1q_s32(lane_k, best_k);
        float b = INFINITY;
        int32_t bk = 0;
        for (int l = 0; l < 4; l++)
            if (lane_best[l] < b || (lane_best[l] == b && lane_k[l] < bk)) {
                b = lane_best[l];
                bk = lane_k[l];
            }
        for (; k < n_codes; k++) {
            float dot = 0.0f;
            for (int j = 0; j < d; j++) dot = std::fma(xi[j], codebook_t[j * n_codes + k], dot);
            const float dist = (x_sq + code_norms[k]) - 2.0f * dot;
            if (dist < b) {
                b = dist;
                bk = k;
            }
        }
        index[i] = bk;
    }
}

}  // namespace

void add_vision_kernels(Table* t) {
    t->conv_taps_f32 = conv_taps_f32;
    t->group_norm_f32 = group_norm_f32;
    t->nearest_code_f32 = nearest_code_f32;
}

}  // namespace svla::kernels::neon
