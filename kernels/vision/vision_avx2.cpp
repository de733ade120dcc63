// AVX2 + FMA variants of the vision kernels (fp32). The same implicit GEMM as the AVX-512 file with a
// 6 × 16 tile (12 ymm accumulators, 2 loads + 6 broadcasts per 12 FMAs); group norm keeps the
// reference's double statistics and vectorises the normalisation; the codebook search runs 8 codes
// at a time in the reference's exact operations (explicit FMAs, no other FP contraction here).
#include <immintrin.h>

#include <cmath>

#include "kernels/vision/vision_ref.h"

namespace svla::kernels::avx2 {
namespace {

constexpr int kNr = 16;
constexpr int kMr = 6;
constexpr int kBlockTaps = 288;
constexpr int kChunkRows = 32 * kMr;  // 192 output channels: 192 × 288 × 4 bytes = 221 KB of weights

struct Tail {
    __m256i m[2];
};

Tail tail_of(int n) {
    Tail t;
    for (int j = 0; j < 2; j++) {
        const int lanes = n - 8 * j;
        alignas(32) int32_t bits[8];
        for (int i = 0; i < 8; i++) bits[i] = i < lanes ? -1 : 0;
        t.m[j] = _mm256_load_si256(reinterpret_cast<const __m256i*>(bits));
    }
    return t;
}

template <bool kMasked>
inline __m256 load(const float* p, __m256i m) {
    if constexpr (kMasked) return _mm256_maskload_ps(p, m);
    else return _mm256_loadu_ps(p);
}
template <bool kMasked>
inline void store(float* p, __m256 v, __m256i m) {
    if constexpr (kMasked) _mm256_maskstore_ps(p, m, v);
    else _mm256_storeu_ps(p, v);
}

template <int MR, bool kMasked>
void conv_tile(const ConvTaps& c, int co, int p, const Tail& tail, int ci0, int ci1) {
    const bool first = ci0 == 0, last = ci1 == c.c_in;
    const int n_taps = c.n_taps;
    __m256 acc[MR][2];
    float* out[MR];
#pragma GCC unroll 6
    for (int r = 0; r < MR; r++) {
        out[r] = c.out + (co + r) * c.out_cstride + p;
        for (int j = 0; j < 2; j++) acc[r][j] = first ? _mm256_setzero_ps() : load<kMasked>(out[r] + 8 * j, tail.m[j]);
    }
    const float* w0 = c.w + co * c.w_stride + ci0 * n_taps;
    const ptrdiff_t ws = c.w_stride;
    for (int ci = ci0; ci < ci1; ci++) {
        const float* src = c.in + ci * c.in_cstride + p;
        const float* w = w0 + (ci - ci0) * n_taps;
        for (int t = 0; t < n_taps; t++) {
            const float* s = src + c.taps[t];
            const __m256 b0 = load<kMasked>(s, tail.m[0]);
            const __m256 b1 = load<kMasked>(s + 8, tail.m[1]);
#pragma GCC unroll 6
            for (int r = 0; r < MR; r++) {
                const __m256 a = _mm256_broadcast_ss(w + r * ws + t);
                acc[r][0] = _mm256_fmadd_ps(a, b0, acc[r][0]);
                acc[r][1] = _mm256_fmadd_ps(a, b1, acc[r][1]);
            }
        }
    }
#pragma GCC unroll 6
    for (int r = 0; r < MR; r++) {
        if (last && c.bias) {
            const __m256 b = _mm256_set1_ps(c.bias[co + r]);
            for (int j = 0; j < 2; j++) acc[r][j] = _mm256_add_ps(acc[r][j], b);
        }
        if (last && c.residual) {
            const float* res = c.residual + (co + r) * c.out_cstride + p;
            for (int j = 0; j < 2; j++) acc[r][j] = _mm256_add_ps(acc[r][j], load<kMasked>(res + 8 * j, tail.m[j]));
        }
        for (int j = 0; j < 2; j++) store<kMasked>(out[r] + 8 * j, acc[r][j], tail.m[j]);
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

// e^x as in the AVX-512 file (Cephes' expf polynomial), 2^n built in the exponent bits.
inline __m256 exp_ps(__m256 x) {
    x = _mm256_min_ps(_mm256_max_ps(x, _mm256_set1_ps(-87.0f)), _mm256_set1_ps(88.0f));
    const __m256 n = _mm256_round_ps(_mm256_mul_ps(x, _mm256_set1_ps(1.44269504088896341f)),
                                     _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
    __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693359375f), x);
    r = _mm256_fnmadd_ps(n, _mm256_set1_ps(-2.12194440e-4f), r);
    __m256 p = _mm256_set1_ps(1.9875691500e-4f);
    p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.3981999507e-3f));
    p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(8.3334519073e-3f));
    p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(4.1665795894e-2f));
    p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.6666665459e-1f));
    p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(5.0000001201e-1f));
    const __m256 y = _mm256_add_ps(_mm256_fmadd_ps(p, _mm256_mul_ps(r, r), r), _mm256_set1_ps(1.0f));
    // n is in [−126, 127] after the clamp: 2^n = (n + 127) << 23.
    const __m256i e = _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
    return _mm256_mul_ps(y, _mm256_castsi256_ps(e));
}

void group_norm_f32(float* out, const float* in, size_t plane_stride, int channels, int groups, int height, int width,
                    const float* gamma, const float* beta, float eps, bool swish, int g0, int g1) {
    const int per_group = channels / groups;
    const size_t row = static_cast<size_t>(width) + 2;
    const __m256 one = _mm256_set1_ps(1.0f);
    for (int g = g0; g < g1; g++) {
        float mean, rstd;
        ref::group_stats(in + g * per_group * plane_stride, plane_stride, per_group, height, width, eps, &mean, &rstd);
        for (int c = g * per_group; c < (g + 1) * per_group; c++) {
            const float scale = rstd * gamma[c];
            const float shift = beta[c] - mean * scale;
            const __m256 vs = _mm256_set1_ps(scale), vb = _mm256_set1_ps(shift);
            for (int y = 1; y <= height; y++) {
                const float* x = in + c * plane_stride + y * row + 1;
                float* o = out + c * plane_stride + y * row + 1;
                int i = 0;
                for (; i + 8 <= width; i += 8) {
                    __m256 v = _mm256_fmadd_ps(_mm256_loadu_ps(x + i), vs, vb);
                    if (swish) v = _mm256_mul_ps(v, _mm256_div_ps(one, _mm256_add_ps(one, exp_ps(_mm256_sub_ps(_mm256_setzero_ps(), v)))));
                    _mm256_storeu_ps(o + i, v);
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
    const __m256 two = _mm256_set1_ps(2.0f);
    for (int i = 0; i < n; i++) {
        const float* xi = x + i * d;
        float x_sq = 0.0f;
        for (int j = 0; j < d; j++) x_sq += xi[j] * xi[j];
        const __m256 vx_sq = _mm256_set1_ps(x_sq);
        __m256 best = _mm256_set1_ps(INFINITY);
        __m256i best_k = _mm256_setzero_si256();
        __m256i k_vec = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        int k = 0;
        for (; k + 8 <= n_codes; k += 8) {
            __m256 dot = _mm256_setzero_ps();
            for (int j = 0; j < d; j++)
                dot = _mm256_fmadd_ps(_mm256_set1_ps(xi[j]), _mm256_loadu_ps(codebook_t + j * n_codes + k), dot);
            const __m256 dist = _mm256_sub_ps(_mm256_add_ps(vx_sq, _mm256_loadu_ps(code_norms + k)), _mm256_mul_ps(two, dot));
            const __m256 better = _mm256_cmp_ps(dist, best, _CMP_LT_OQ);
            best = _mm256_blendv_ps(best, dist, better);
            best_k = _mm256_castps_si256(_mm256_blendv_ps(_mm256_castsi256_ps(best_k), _mm256_castsi256_ps(k_vec), better));
            k_vec = _mm256_add_epi32(k_vec, _mm256_set1_epi32(8));
        }
        alignas(32) float lane_best[8];
        alignas(32) int32_t lane_k[8];
        _mm256_store_ps(lane_best, best);
        _mm256_store_si256(reinterpret_cast<__m256i*>(lane_k), best_k);
        float b = INFINITY;
        int32_t bk = 0;
        for (int l = 0; l < 8; l++)
            if (lane_best[l] < b || (lane_best[l] == b && lane_k[l] < bk)) {
                b = lane_best[l];
                bk = lane_k[l];
            }
        for (; k < n_codes; k++) {  // ragged end, same operations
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

}  // namespace svla::kernels::avx2
