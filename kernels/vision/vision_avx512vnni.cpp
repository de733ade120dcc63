// AVX-512 variants of the vision kernels (fp32; the file's ISA suffix gives it AVX-512 F/BW/DQ/VL).
//
// conv_taps_f32 is a register-blocked implicit GEMM: a tile of 6 output channels × 64 positions
// (24 zmm accumulators) runs over a block of input channels and all taps; for each (channel, tap) it
// loads 64 consecutive input values at the tap's offset and broadcasts 6 weights, 24 FMAs per 4
// loads + 6 broadcasts. Input-channel blocks keep the tile's input rows in L1 and the block's weights
// in L2; partial sums wait in `out` between blocks. Every output keeps the reference's order of
// summation (channels, then taps), each step one fused multiply-add.
// GCC 12's AVX-512 headers pass _mm512_undefined_ps() through as the masked-off source and then warn
// about it as "may be used uninitialized" (GCC bug 105593); the warning is about the header.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
#include <immintrin.h>

#include <cfloat>
#include <cmath>

#include "kernels/vision/vision_ref.h"

namespace svla::kernels::avx512 {
namespace {

constexpr int kNr = 64;  // positions per tile (4 × 16 lanes)
constexpr int kMr = 6;   // output channels per tile
constexpr int kBlockTaps = 288;       // channel·taps per block: 32 channels of a 3×3 kernel
constexpr int kChunkRows = 32 * kMr;  // 192 output channels: 192 × 288 × 4 bytes = 221 KB of weights

struct Tail {
    __mmask16 m[4];
};

Tail tail_of(int n) {
    Tail t;
    for (int j = 0; j < 4; j++) {
        const int lanes = n - 16 * j;
        t.m[j] = lanes >= 16 ? static_cast<__mmask16>(0xffff) : lanes <= 0 ? 0 : static_cast<__mmask16>((1u << lanes) - 1);
    }
    return t;
}

template <bool kMasked>
inline __m512 load(const float* p, __mmask16 m) {
    if constexpr (kMasked) return _mm512_maskz_loadu_ps(m, p);
    else return _mm512_loadu_ps(p);
}
template <bool kMasked>
inline void store(float* p, __m512 v, __mmask16 m) {
    if constexpr (kMasked) _mm512_mask_storeu_ps(p, m, v);
    else _mm512_storeu_ps(p, v);
}

template <int MR, bool kMasked>
void conv_tile(const ConvTaps& c, int co, int p, const Tail& tail, int ci0, int ci1) {
    const bool first = ci0 == 0, last = ci1 == c.c_in;
    const int n_taps = c.n_taps;
    __m512 acc[MR][4];
    float* out[MR];
#pragma GCC unroll 6
    for (int r = 0; r < MR; r++) {
        out[r] = c.out + (co + r) * c.out_cstride + p;
#pragma GCC unroll 4
        for (int j = 0; j < 4; j++) acc[r][j] = first ? _mm512_setzero_ps() : load<kMasked>(out[r] + 16 * j, tail.m[j]);
    }
    const float* w0 = c.w + co * c.w_stride + ci0 * n_taps;
    const ptrdiff_t ws = c.w_stride;
    for (int ci = ci0; ci < ci1; ci++) {
        const float* src = c.in + ci * c.in_cstride + p;
        const float* w = w0 + (ci - ci0) * n_taps;
        for (int t = 0; t < n_taps; t++) {
            const float* s = src + c.taps[t];
            const __m512 b0 = load<kMasked>(s, tail.m[0]);
            const __m512 b1 = load<kMasked>(s + 16, tail.m[1]);
            const __m512 b2 = load<kMasked>(s + 32, tail.m[2]);
            const __m512 b3 = load<kMasked>(s + 48, tail.m[3]);
#pragma GCC unroll 6
            for (int r = 0; r < MR; r++) {
                const __m512 a = _mm512_set1_ps(w[r * ws + t]);
                acc[r][0] = _mm512_fmadd_ps(a, b0, acc[r][0]);
                acc[r][1] = _mm512_fmadd_ps(a, b1, acc[r][1]);
                acc[r][2] = _mm512_fmadd_ps(a, b2, acc[r][2]);
                acc[r][3] = _mm512_fmadd_ps(a, b3, acc[r][3]);
            }
        }
    }
#pragma GCC unroll 6
    for (int r = 0; r < MR; r++) {
        if (last && c.bias) {
            const __m512 b = _mm512_set1_ps(c.bias[co + r]);
#pragma GCC unroll 4
            for (int j = 0; j < 4; j++) acc[r][j] = _mm512_add_ps(acc[r][j], b);
        }
        if (last && c.residual) {
            const float* res = c.residual + (co + r) * c.out_cstride + p;
#pragma GCC unroll 4
            for (int j = 0; j < 4; j++) acc[r][j] = _mm512_add_ps(acc[r][j], load<kMasked>(res + 16 * j, tail.m[j]));
        }
#pragma GCC unroll 4
        for (int j = 0; j < 4; j++) store<kMasked>(out[r] + 16 * j, acc[r][j], tail.m[j]);
    }
}

template <bool kMasked>
void conv_rows(const ConvTaps& c, int co, int rows, int p, const Tail& tail, int ci0, int ci1) {
    switch (rows) {
        case 6: conv_tile<6, kMasked>(c, co, p, tail, ci0, ci1); break;
        case 5: conv_tile<5, kMasked>(c, co, p, tail, ci0, ci1); break;
        case 4: conv_tile<4, kMasked>(c, co, p, tail, ci0, ci1); break;
        case 3: conv_tile<3, kMasked>(c, co, p, tail, ci0, ci1); break;
        case 2: conv_tile<2, kMasked>(c, co, p, tail, ci0, ci1); break;
        default: conv_tile<1, kMasked>(c, co, p, tail, ci0, ci1); break;
    }
}

void conv_taps_f32(const ConvTaps& c, int co0, int co1, int p0, int p1) {
    if (co0 >= co1 || p0 >= p1) return;
    const int block = c.n_taps >= kBlockTaps ? 1 : kBlockTaps / c.n_taps;
    const Tail full = tail_of(kNr);
    for (int ci0 = 0; ci0 < c.c_in; ci0 += block) {
        const int ci1 = ci0 + block < c.c_in ? ci0 + block : c.c_in;
        // Output channels in chunks whose weights for this block stay in L2 while every position
        // tile passes over them (1024 channels × 288 taps would not).
        for (int cc0 = co0; cc0 < co1; cc0 += kChunkRows) {
            const int cc1 = cc0 + kChunkRows < co1 ? cc0 + kChunkRows : co1;
            for (int p = p0; p < p1; p += kNr) {
                const bool ragged = p1 - p < kNr;
                const Tail tail = ragged ? tail_of(p1 - p) : full;
                for (int co = cc0; co < cc1; co += kMr) {
                    const int rows = cc1 - co < kMr ? cc1 - co : kMr;
                    if (ragged) conv_rows<true>(c, co, rows, p, tail, ci0, ci1);
                    else conv_rows<false>(c, co, rows, p, tail, ci0, ci1);
                }
            }
        }
    }
}

// e^x, |error| ≲ 2 ulp on the range that matters (Cephes' expf polynomial, scaled by 2^n).
inline __m512 exp_ps(__m512 x) {
    x = _mm512_min_ps(_mm512_max_ps(x, _mm512_set1_ps(-87.0f)), _mm512_set1_ps(88.0f));
    const __m512 n = _mm512_roundscale_ps(_mm512_mul_ps(x, _mm512_set1_ps(1.44269504088896341f)),
                                          _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
    __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693359375f), x);
    r = _mm512_fnmadd_ps(n, _mm512_set1_ps(-2.12194440e-4f), r);
    __m512 p = _mm512_set1_ps(1.9875691500e-4f);
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.3981999507e-3f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(8.3334519073e-3f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(4.1665795894e-2f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.6666665459e-1f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(5.0000001201e-1f));
    const __m512 r2 = _mm512_mul_ps(r, r);
    const __m512 y = _mm512_add_ps(_mm512_fmadd_ps(p, r2, r), _mm512_set1_ps(1.0f));
    return _mm512_scalef_ps(y, n);
}

// Horizontal reductions through memory: GCC 12's _mm512_reduce_* trip -Wmaybe-uninitialized.
inline float hsum(__m512 v) {
    alignas(64) float l[16];
    _mm512_store_ps(l, v);
    float s = 0.0f;
    for (float x : l) s += x;
    return s;
}

inline __mmask16 lanes(int n) { return n >= 16 ? static_cast<__mmask16>(0xffff) : static_cast<__mmask16>((1u << n) - 1); }

// Mean and rstd of one group: per row, 16 float lanes (a row is at most a few hundred values), then
// the row sums in double.
void group_stats(const float* in, size_t plane_stride, int group_channels, int height, int width, float eps,
                 float* mean, float* rstd) {
    const size_t row = static_cast<size_t>(width) + 2;
    double sum = 0.0, sum_sq = 0.0;
    for (int c = 0; c < group_channels; c++)
        for (int y = 1; y <= height; y++) {
            const float* x = in + c * plane_stride + y * row + 1;
            __m512 s = _mm512_setzero_ps(), q = _mm512_setzero_ps();
            for (int i = 0; i < width; i += 16) {
                const __m512 v = _mm512_maskz_loadu_ps(lanes(width - i), x + i);
                s = _mm512_add_ps(s, v);
                q = _mm512_fmadd_ps(v, v, q);
            }
            sum += hsum(s);
            sum_sq += hsum(q);
        }
    const double n = static_cast<double>(group_channels) * height * width;
    const double m = sum / n;
    const double var = sum_sq / n - m * m;
    *mean = static_cast<float>(m);
    *rstd = static_cast<float>(1.0 / std::sqrt((var > 0 ? var : 0.0) + eps));
}

void group_norm_f32(float* out, const float* in, size_t plane_stride, int channels, int groups, int height, int width,
                    const float* gamma, const float* beta, float eps, bool swish, int g0, int g1) {
    const int per_group = channels / groups;
    const size_t row = static_cast<size_t>(width) + 2;
    const __m512 one = _mm512_set1_ps(1.0f);
    for (int g = g0; g < g1; g++) {
        float mean, rstd;
        group_stats(in + g * per_group * plane_stride, plane_stride, per_group, height, width, eps, &mean, &rstd);
        for (int c = g * per_group; c < (g + 1) * per_group; c++) {
            const float scale = rstd * gamma[c];
            const __m512 vs = _mm512_set1_ps(scale), vb = _mm512_set1_ps(beta[c] - mean * scale);
            for (int y = 1; y <= height; y++) {
                const float* x = in + c * plane_stride + y * row + 1;
                float* o = out + c * plane_stride + y * row + 1;
                for (int i = 0; i < width; i += 16) {
                    const __mmask16 m = lanes(width - i);
                    __m512 v = _mm512_fmadd_ps(_mm512_maskz_loadu_ps(m, x + i), vs, vb);
                    if (swish) {
                        const __m512 e = exp_ps(_mm512_sub_ps(_mm512_setzero_ps(), v));
                        v = _mm512_mul_ps(v, _mm512_div_ps(one, _mm512_add_ps(one, e)));
                    }
                    _mm512_mask_storeu_ps(o + i, m, v);
                }
            }
            ref::zero_border(out + c * plane_stride, height, width);
        }
    }
}

// Sixteen codes at a time, in exactly the reference's operations (explicit FMAs for the dot, no
// other contraction in this file), so the distances and therefore the indices are the reference's.
void nearest_code_f32(int32_t* index, const float* x, int n, int d, const float* codebook_t, const float* code_norms,
                      int n_codes) {
    const __m512i step = _mm512_set1_epi32(16);
    const __m512 two = _mm512_set1_ps(2.0f);
    for (int i = 0; i < n; i++) {
        const float* xi = x + i * d;
        float x_sq = 0.0f;
        for (int j = 0; j < d; j++) x_sq += xi[j] * xi[j];
        const __m512 vx_sq = _mm512_set1_ps(x_sq);
        __m512 best = _mm512_set1_ps(INFINITY);
        __m512i best_k = _mm512_setzero_si512();
        __m512i k_vec = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
        for (int k = 0; k < n_codes; k += 16) {
            const __mmask16 m = lanes(n_codes - k);
            __m512 dot = _mm512_setzero_ps();
            for (int j = 0; j < d; j++)
                dot = _mm512_fmadd_ps(_mm512_set1_ps(xi[j]), _mm512_maskz_loadu_ps(m, codebook_t + j * n_codes + k), dot);
            const __m512 dist = _mm512_sub_ps(_mm512_add_ps(vx_sq, _mm512_maskz_loadu_ps(m, code_norms + k)), _mm512_mul_ps(two, dot));
            const __mmask16 better = _mm512_mask_cmp_ps_mask(m, dist, best, _CMP_LT_OQ);
            best = _mm512_mask_blend_ps(better, best, dist);
            best_k = _mm512_mask_blend_epi32(better, best_k, k_vec);
            k_vec = _mm512_add_epi32(k_vec, step);
        }
        alignas(64) float lane_best[16];
        alignas(64) int32_t lane_k[16];
        _mm512_store_ps(lane_best, best);
        _mm512_store_si512(lane_k, best_k);
        float b = INFINITY;
        int32_t bk = 0;
        for (int l = 0; l < 16; l++)
            if (lane_best[l] < b || (lane_best[l] == b && lane_k[l] < bk)) {
                b = lane_best[l];
                bk = lane_k[l];
            }
        index[i] = bk;
    }
}

// ---- int8 (VNNI) -------------------------------------------------------------------------------
// The same tiling as conv_tile: 6 output channels × 64 positions, each step one group of 4 input
// channels at one tap: 4 loads of 16 positions × 4 u8, 6 broadcasts of 4 s8 weights, 24 vpdpbusd
// (64 multiply-adds each). Integer sums are exact: the result is the reference's, bit for bit.

template <int MR, bool kMasked>
void conv_tile_u8(const ConvTapsU8S8& c, int co, int p, const Tail& tail) {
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
                b[j] = kMasked ? _mm512_maskz_loadu_epi32(tail.m[j], s + 64 * j) : _mm512_loadu_si512(s + 64 * j);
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
            if (res) v = _mm512_add_ps(v, load<kMasked>(res + 16 * j, tail.m[j]));
            store<kMasked>(out + 16 * j, v, tail.m[j]);
        }
    }
}

template <bool kMasked>
void conv_rows_u8(const ConvTapsU8S8& c, int co, int rows, int p, const Tail& tail) {
    switch (rows) {
        case 6: conv_tile_u8<6, kMasked>(c, co, p, tail); break;
        case 5: conv_tile_u8<5, kMasked>(c, co, p, tail); break;
        case 4: conv_tile_u8<4, kMasked>(c, co, p, tail); break;
        case 3: conv_tile_u8<3, kMasked>(c, co, p, tail); break;
        case 2: conv_tile_u8<2, kMasked>(c, co, p, tail); break;
        default: conv_tile_u8<1, kMasked>(c, co, p, tail); break;
    }
}

// All input groups per tile (the int32 sums stay in registers): a tile's activations are 4× smaller
// than in fp32, so the working set of a 3×3 convolution still fits the caches.
void conv_taps_u8s8(const ConvTapsU8S8& c, int co0, int co1, int p0, int p1) {
    const Tail full = tail_of(kNr);
    for (int p = p0; p < p1; p += kNr) {
        const bool ragged = p1 - p < kNr;
        const Tail tail = ragged ? tail_of(p1 - p) : full;
        for (int co = co0; co < co1; co += kMr) {
            const int rows = co1 - co < kMr ? co1 - co : kMr;
            if (ragged) conv_rows_u8<true>(c, co, rows, p, tail);
            else conv_rows_u8<false>(c, co, rows, p, tail);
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
                const __mmask16 m = lanes(width - i);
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

void add_vision_kernels(Table* t) {
    t->conv_taps_f32 = conv_taps_f32;
    t->group_norm_f32 = group_norm_f32;
    t->nearest_code_f32 = nearest_code_f32;
    t->conv_taps_u8s8 = conv_taps_u8s8;
    t->min_max_f32 = min_max_f32;
    t->quantize_u8x4 = quantize_u8x4;
}

}  // namespace svla::kernels::avx512
