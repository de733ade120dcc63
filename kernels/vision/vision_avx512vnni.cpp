// AVX-512 variants of the vision kernels (the file's ISA suffix gives it AVX-512 F/BW/DQ/VL and VNNI).
//
// fp32 (kernels/simd/vision_loops.h over the zmm traits): the convolution is a register-blocked
// implicit GEMM, a tile of 6 output channels × 64 positions (24 zmm accumulators) over a block of
// input channels and all taps; for each (channel, tap) it loads 64 consecutive input values at the
// tap's offset and broadcasts 6 weights, 24 FMAs per 4 loads + 6 broadcasts. Input-channel blocks keep
// the tile's input rows in L1 and the block's weights in L2. Group norm has its own statistics (16
// float lanes per row, the row sums in double) and runs masked to the end of each row.
//
// int8 (VNNI, below): the convolution on u8 activations × s8 weights, the min/max that calibrates the
// activations and their quantisation.
#include <cmath>

#include "kernels/simd/fp32_zmm.h"
#include "kernels/simd/vision_loops.h"
#include "kernels/variants.h"

namespace svla::kernels {
namespace {

// Horizontal sum through memory, lane by lane (this file's group statistics always summed so).
inline float hsum_in_order(__m512 v) {
    alignas(64) float l[16];
    _mm512_store_ps(l, v);
    float s = 0.0f;
    for (float x : l) s += x;
    return s;
}

struct VisionZmm : V512 {
    using M = __mmask16;
    using RI = __m512i;
    static constexpr int kNV = 4;
    static constexpr int kChunkRows = 32 * kVisionMr;  // 192 output channels: 192 × 288 × 4 bytes = 221 KB
    static constexpr bool kMaskedTiles = true;
    static constexpr bool kMaskedNormTail = true;
    static R loadm(const float* p, M m) { return _mm512_maskz_loadu_ps(m, p); }
    static void storem(float* p, R v, M m) { _mm512_mask_storeu_ps(p, m, v); }
    static R bcast(const float* p) { return _mm512_set1_ps(*p); }
    static R neg(R v) { return _mm512_sub_ps(_mm512_setzero_ps(), v); }
    // Mean and rstd of one group: per row, 16 float lanes (a row is at most a few hundred values),
    // then the row sums in double.
    static void group_stats(const float* in, size_t plane_stride, int group_channels, int height, int width,
                            float eps, float* mean, float* rstd) {
        const size_t row = static_cast<size_t>(width) + 2;
        double sum = 0.0, sum_sq = 0.0;
        for (int c = 0; c < group_channels; c++)
            for (int y = 1; y <= height; y++) {
                const float* x = in + c * plane_stride + y * row + 1;
                __m512 s = _mm512_setzero_ps(), q = _mm512_setzero_ps();
                for (int i = 0; i < width; i += 16) {
                    const __m512 v = loadn(x + i, width - i);
                    s = _mm512_add_ps(s, v);
                    q = _mm512_fmadd_ps(v, v, q);
                }
                sum += hsum_in_order(s);
                sum_sq += hsum_in_order(q);
            }
        const double n = static_cast<double>(group_channels) * height * width;
        const double m = sum / n;
        const double var = sum_sq / n - m * m;
        *mean = static_cast<float>(m);
        *rstd = static_cast<float>(1.0 / std::sqrt((var > 0 ? var : 0.0) + eps));
    }
    static RI izero() { return _mm512_setzero_si512(); }
    static RI iota() { return _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15); }
    static RI iadd(RI a, int n) { return _mm512_add_epi32(a, _mm512_set1_epi32(n)); }
    static void istore(int32_t* p, RI v) { _mm512_storeu_si512(p, v); }
    static void keep_less(R dist, RI k, R* best, RI* best_k) {
        const __mmask16 better = _mm512_cmp_ps_mask(dist, *best, _CMP_LT_OQ);
        *best = _mm512_mask_blend_ps(better, *best, dist);
        *best_k = _mm512_mask_blend_epi32(better, *best_k, k);
    }
};

// ---- int8 (VNNI) -------------------------------------------------------------------------------
// The same tiling as conv_tile: 6 output channels × 64 positions, each step one group of 4 input
// channels at one tap: 4 loads of 16 positions × 4 u8, 6 broadcasts of 4 s8 weights, 24 vpdpbusd
// (64 multiply-adds each). Integer sums are exact: the result is the reference's, bit for bit.

template <int MR, bool kMasked>
void conv_tile_u8(const ConvTapsU8S8& c, int co, int p, int valid) {
    using V = VisionZmm;
    const int n_taps = c.n_taps;
    __m512i acc[MR][4];
#pragma GCC unroll 6
    for (int r = 0; r < MR; r++)
#pragma GCC unroll 4
        for (int j = 0; j < 4; j++) acc[r][j] = _mm512_setzero_si512();
    const int8_t* w0 = c.w + co * c.w_stride;
    const ptrdiff_t ws = c.w_stride;
    for (int g = 0; g < c.c_groups; g++) {
        const uint8_t* src = c.in + g * c.in_gstride + 4 * static_cast<ptrdiff_t>(p);
        const int8_t* w = w0 + g * n_taps * 4;
        for (int t = 0; t < n_taps; t++) {
            const uint8_t* s = src + 4 * c.taps[t];
            __m512i b[4];
#pragma GCC unroll 4
            for (int j = 0; j < 4; j++)
                b[j] = kMasked ? _mm512_maskz_loadu_epi32(V::mask(valid - 16 * j), s + 64 * j) : _mm512_loadu_si512(s + 64 * j);
#pragma GCC unroll 6
            for (int r = 0; r < MR; r++) {
                int32_t w4;
                __builtin_memcpy(&w4, w + r * ws + 4 * t, 4);
                const __m512i a = _mm512_set1_epi32(w4);
#pragma GCC unroll 4
                for (int j = 0; j < 4; j++) acc[r][j] = _mm512_dpbusd_epi32(acc[r][j], b[j], a);
            }
        }
    }
#pragma GCC unroll 6
    for (int r = 0; r < MR; r++) {
        const int o = co + r;
        const __m512i corr = _mm512_set1_epi32(c.zero_point * c.w_sum[o]);
        const __m512 scale = _mm512_set1_ps(c.scale[o]);
        float* out = c.out + o * c.out_cstride + p;
        const float* res = c.residual ? c.residual + o * c.out_cstride + p : nullptr;
#pragma GCC unroll 4
        for (int j = 0; j < 4; j++) {
            __m512 v = _mm512_mul_ps(_mm512_cvtepi32_ps(_mm512_sub_epi32(acc[r][j], corr)), scale);
            if (c.bias) v = _mm512_add_ps(v, _mm512_set1_ps(c.bias[o]));
            if (res) v = _mm512_add_ps(v, tile_load<V, kMasked>(res, valid, j));
            tile_store<V, kMasked>(out, v, valid, j);
        }
    }
}

// All input groups per tile (the int32 sums stay in registers): a tile's activations are 4× smaller
// than in fp32, so the working set of a 3×3 convolution still fits the caches.
void conv_taps_u8s8(const ConvTapsU8S8& c, int co0, int co1, int p0, int p1) {
    constexpr int kNr = 64;
    for (int p = p0; p < p1; p += kNr) {
        const int valid = p1 - p < kNr ? p1 - p : kNr;
        for (int co = co0; co < co1; co += kVisionMr) {
            const int rows = co1 - co < kVisionMr ? co1 - co : kVisionMr;
            with_rows(rows, [&](auto mr) {
                if (valid < kNr) conv_tile_u8<decltype(mr)::value, true>(c, co, p, valid);
                else conv_tile_u8<decltype(mr)::value, false>(c, co, p, valid);
            });
        }
    }
}

void min_max_f32(const float* x, size_t plane_stride, int c0, int c1, int height, int width, float* min, float* max) {
    const size_t row = static_cast<size_t>(width) + 2;
    __m512 lo = _mm512_set1_ps(INFINITY), hi = _mm512_set1_ps(-INFINITY);
    for (int c = c0; c < c1; c++)
        for (int y = 1; y <= height; y++) {
            const float* r = x + c * plane_stride + y * row + 1;
            for (int i = 0; i < width; i += 16) {
                const __mmask16 m = VisionZmm::mask(width - i);
                lo = _mm512_mask_min_ps(lo, m, lo, _mm512_maskz_loadu_ps(m, r + i));
                hi = _mm512_mask_max_ps(hi, m, hi, _mm512_maskz_loadu_ps(m, r + i));
            }
        }
    alignas(64) float l[16], h[16];
    _mm512_store_ps(l, lo);
    _mm512_store_ps(h, hi);
    float a = INFINITY, b = -INFINITY;
    for (int i = 0; i < 16; i++) {
        a = l[i] < a ? l[i] : a;
        b = h[i] > b ? h[i] : b;
    }
    *min = a;
    *max = b;
}

// 16 positions of 4 channels at a time: round, add the zero point, clamp, interleave to bytes.
void quantize_u8x4(uint8_t* q, ptrdiff_t q_gstride, const float* x, ptrdiff_t x_cstride, float inv_scale, int zero_point,
                   int g0, int g1, int p0, int p1) {
    const __m512 s = _mm512_set1_ps(inv_scale), z = _mm512_set1_ps(static_cast<float>(zero_point));
    const __m512 lo = _mm512_setzero_ps(), hi = _mm512_set1_ps(255.0f);
    for (int g = g0; g < g1; g++) {
        const float* xc = x + 4 * g * x_cstride;
        uint8_t* qg = q + g * q_gstride;
        int p = p0;
        for (; p + 16 <= p1; p += 16) {
            __m512i word = _mm512_setzero_si512();
            for (int j = 0; j < 4; j++) {
                __m512 v = _mm512_roundscale_ps(_mm512_mul_ps(_mm512_loadu_ps(xc + j * x_cstride + p), s),
                                                _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
                v = _mm512_min_ps(_mm512_max_ps(_mm512_add_ps(v, z), lo), hi);  // max(NaN, 0) = 0
                word = _mm512_or_si512(word, _mm512_slli_epi32(_mm512_cvttps_epi32(v), 8 * j));
            }
            _mm512_storeu_si512(qg + 4 * static_cast<ptrdiff_t>(p), word);
        }
        if (p < p1) ref::quantize_u8x4(q, q_gstride, x, x_cstride, inv_scale, zero_point, g, g + 1, p, p1);
    }
}

}  // namespace

void install_vision_avx512(Table* t) {
    install_vision_v<VisionZmm>(t);
    t->conv_taps_u8s8 = conv_taps_u8s8;
    t->min_max_f32 = min_max_f32;
    t->quantize_u8x4 = quantize_u8x4;
}

}  // namespace svla::kernels
