// svla kernels — the fp32 vision kernels (Emu3 VQ encoder: convolution, group norm + swish, codebook
// search), written once over a traits type per ISA, as fp32_loops.h and int8_loops.h do for the decoder.
//
// An ISA file (kernels/vision/vision_avx2.cpp, …) extends its fp32 vector traits (fp32_ymm.h, fp32_zmm.h,
// fp32_neon.h: R, kW, zero, set1, load, loadn, store, storen, add, sub, mul, div, fmadd, min, max, round,
// ldexp) with:
//
//   kNV                     vectors of kW positions per convolution tile (the tile is kMr × kNV·kW)
//   kChunkRows              output channels per chunk whose block of weights stays in L2
//   kMaskedTiles            the ragged end of a row of positions runs as one masked tile (mask, loadm,
//                           storem); otherwise in tiles of one vector, and the last < kW positions
//                           through the reference
//   kMaskedNormTail         group norm's ragged end runs masked in vectors (loadn/storen, vector exp);
//                           otherwise in scalars with std::exp
//   bcast(p)                *p in every lane
//   neg(v)                  −v, as the ISA's file always wrote it
//   group_stats             mean and rstd of one group (ref::group_stats, or the ISA's own)
//   RI, izero, iota, iadd, istore, keep_less   int32 lanes for the codebook search's running argmin
//
// Every output keeps the reference's order of operations where the contract in kernels/kernels.h asks
// for it: the convolution sums channels then taps, one fused multiply-add each (partial sums wait in
// `out` between channel blocks, which is exact); the codebook search computes each distance exactly as
// the reference does, so its indices are the reference's. Internal linkage, as in int8_loops.h.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "kernels/kernels.h"
#include "kernels/simd/fp32_loops.h"
#include "kernels/vision/vision_ref.h"

namespace svla::kernels {
namespace {

constexpr int kVisionMr = 6;            // output channels per convolution tile
constexpr int kVisionBlockTaps = 288;   // channel·taps per block: 32 channels of a 3×3 kernel

// Calls f(std::integral_constant<int, rows>) for rows in [1, kVisionMr], so that a tile's row count is
// a compile-time constant (its accumulators stay in registers).
template <class F>
inline void with_rows(int rows, F&& f) {
    switch (rows) {
        case 6: f(std::integral_constant<int, 6>{}); break;
        case 5: f(std::integral_constant<int, 5>{}); break;
        case 4: f(std::integral_constant<int, 4>{}); break;
        case 3: f(std::integral_constant<int, 3>{}); break;
        case 2: f(std::integral_constant<int, 2>{}); break;
        default: f(std::integral_constant<int, 1>{}); break;
    }
}

// Vector j of a tile whose first `valid` positions are real.
template <class V, bool kMasked>
inline typename V::R tile_load(const float* p, int valid, int j) {
    if constexpr (kMasked) return V::loadm(p + V::kW * j, V::mask(valid - V::kW * j));
    else return V::load(p + V::kW * j);
}
template <class V, bool kMasked>
inline void tile_store(float* p, typename V::R v, int valid, int j) {
    if constexpr (kMasked) V::storem(p + V::kW * j, v, V::mask(valid - V::kW * j));
    else V::store(p + V::kW * j, v);
}

// One tile: MR output channels from co × NV vectors of positions from p, over input channels [ci0, ci1).
template <class V, int MR, int NV, bool kMasked>
void conv_tile(const ConvTaps& c, int co, int p, int valid, int ci0, int ci1) {
    using R = typename V::R;
    const bool first = ci0 == 0, last = ci1 == c.c_in;
    const int n_taps = c.n_taps;
    R acc[MR][NV];
    float* out[MR];
#pragma GCC unroll 6
    for (int r = 0; r < MR; r++) {
        out[r] = c.out + (co + r) * c.out_cstride + p;
#pragma GCC unroll 4
        for (int j = 0; j < NV; j++) acc[r][j] = first ? V::zero() : tile_load<V, kMasked>(out[r], valid, j);
    }
    const float* w0 = c.w + co * c.w_stride + ci0 * n_taps;
    const ptrdiff_t ws = c.w_stride;
    for (int ci = ci0; ci < ci1; ci++) {
        const float* src = c.in + ci * c.in_cstride + p;
        const float* w = w0 + (ci - ci0) * n_taps;
        for (int t = 0; t < n_taps; t++) {
            R b[NV];
#pragma GCC unroll 4
            for (int j = 0; j < NV; j++) b[j] = tile_load<V, kMasked>(src + c.taps[t], valid, j);
#pragma GCC unroll 6
            for (int r = 0; r < MR; r++) {
                const R a = V::bcast(w + r * ws + t);
#pragma GCC unroll 4
                for (int j = 0; j < NV; j++) acc[r][j] = V::fmadd(a, b[j], acc[r][j]);
            }
        }
    }
#pragma GCC unroll 6
    for (int r = 0; r < MR; r++) {
        if (last && c.bias) {
            const R bias = V::set1(c.bias[co + r]);
#pragma GCC unroll 4
            for (int j = 0; j < NV; j++) acc[r][j] = V::add(acc[r][j], bias);
        }
        if (last && c.residual) {
            const float* res = c.residual + (co + r) * c.out_cstride + p;
#pragma GCC unroll 4
            for (int j = 0; j < NV; j++) acc[r][j] = V::add(acc[r][j], tile_load<V, kMasked>(res, valid, j));
        }
#pragma GCC unroll 4
        for (int j = 0; j < NV; j++) tile_store<V, kMasked>(out[r], acc[r][j], valid, j);
    }
}

// Output channels [co0, co1) of one column of tiles at p.
template <class V, int NV, bool kMasked>
void conv_column(const ConvTaps& c, int co0, int co1, int p, int valid, int ci0, int ci1) {
    for (int co = co0; co < co1; co += kVisionMr) {
        const int rows = co1 - co < kVisionMr ? co1 - co : kVisionMr;
        with_rows(rows, [&](auto mr) { conv_tile<V, decltype(mr)::value, NV, kMasked>(c, co, p, valid, ci0, ci1); });
    }
}

template <class V>
void conv_taps_f32_v(const ConvTaps& c, int co0, int co1, int p0, int p1) {
    if (co0 >= co1 || p0 >= p1) return;
    constexpr int kW = V::kW, kNr = V::kNV * V::kW;
    const int vec_end = V::kMaskedTiles ? p1 : p0 + (p1 - p0) / kW * kW;
    const int block = c.n_taps >= kVisionBlockTaps ? 1 : kVisionBlockTaps / c.n_taps;
    for (int ci0 = 0; ci0 < c.c_in; ci0 += block) {
        const int ci1 = ci0 + block < c.c_in ? ci0 + block : c.c_in;
        // Output channels in chunks whose weights for this block stay in L2 while every position
        // tile passes over them (1024 channels × 288 taps would not).
        for (int cc0 = co0, cc1; cc0 < co1; cc0 = cc1) {
            cc1 = co1 - cc0 > V::kChunkRows ? cc0 + V::kChunkRows : co1;
            for (int p = p0; p < vec_end;) {
                const int left = vec_end - p;
                if (left >= kNr) {
                    conv_column<V, V::kNV, false>(c, cc0, cc1, p, kNr, ci0, ci1);
                    p += kNr;
                } else if constexpr (V::kMaskedTiles) {
                    conv_column<V, V::kNV, true>(c, cc0, cc1, p, left, ci0, ci1);
                    p += kNr;
                } else {
                    conv_column<V, 1, false>(c, cc0, cc1, p, kW, ci0, ci1);
                    p += kW;
                }
            }
        }
    }
    if (vec_end < p1) ref::conv_taps_f32(c, co0, co1, vec_end, p1);
}

// e^x for the swish: exp_parts (fp32_loops.h) from −87, finished as 2^n · ((r²·p + r) + 1).
template <class V>
inline typename V::R vision_exp(typename V::R x) {
    const ExpParts<V> e = exp_parts<V>(x, -87.0f);
    return V::ldexp(V::add(V::fmadd(e.p, V::mul(e.r, e.r), e.r), V::set1(1.0f)), e.n);
}

// v · scale + shift, then (with swish) v · 1/(1 + e^−v).
template <class V>
inline typename V::R normalize(typename V::R x, typename V::R scale, typename V::R shift, bool swish) {
    const typename V::R v = V::fmadd(x, scale, shift), one = V::set1(1.0f);
    return swish ? V::mul(v, V::div(one, V::add(one, vision_exp<V>(V::neg(v))))) : v;
}

template <class V>
void group_norm_f32_v(float* out, const float* in, size_t plane_stride, int channels, int groups, int height,
                      int width, const float* gamma, const float* beta, float eps, bool swish, int g0, int g1) {
    constexpr int kW = V::kW;
    const int per_group = channels / groups;
    const size_t row = static_cast<size_t>(width) + 2;
    for (int g = g0; g < g1; g++) {
        float mean, rstd;
        V::group_stats(in + g * per_group * plane_stride, plane_stride, per_group, height, width, eps, &mean, &rstd);
        for (int c = g * per_group; c < (g + 1) * per_group; c++) {
            const float scale = rstd * gamma[c];
            const float shift = beta[c] - mean * scale;
            const typename V::R vs = V::set1(scale), vb = V::set1(shift);
            for (int y = 1; y <= height; y++) {
                const float* x = in + c * plane_stride + y * row + 1;
                float* o = out + c * plane_stride + y * row + 1;
                int i = 0;
                for (; i + kW <= width; i += kW) V::store(o + i, normalize<V>(V::load(x + i), vs, vb, swish));
                if constexpr (V::kMaskedNormTail) {
                    if (i < width) V::storen(o + i, normalize<V>(V::loadn(x + i, width - i), vs, vb, swish), width - i);
                } else {
                    for (; i < width; i++) {
                        const float v = x[i] * scale + shift;
                        o[i] = swish ? v * (1.0f / (1.0f + std::exp(-v))) : v;
                    }
                }
            }
            ref::zero_border(out + c * plane_stride, height, width);
        }
    }
}

// The distance of x_i to code k, in the reference's operations (the dot in explicit FMAs).
inline float code_distance(const float* xi, int d, float x_sq, const float* codebook_t, const float* code_norms,
                           int n_codes, int k) {
    float dot = 0.0f;
    for (int j = 0; j < d; j++) dot = std::fma(xi[j], codebook_t[j * n_codes + k], dot);
    return (x_sq + code_norms[k]) - 2.0f * dot;
}

// kW codes at a time, each lane the reference's distance; the lanes' argmins are merged with the lowest
// index winning a tie, then the last < kW codes run one by one — the reference's index in every case.
template <class V>
void nearest_code_f32_v(int32_t* index, const float* x, int n, int d, const float* codebook_t,
                        const float* code_norms, int n_codes) {
    using R = typename V::R;
    constexpr int kW = V::kW;
    const R two = V::set1(2.0f);
    for (int i = 0; i < n; i++) {
        const float* xi = x + i * d;
        float x_sq = 0.0f;
        for (int j = 0; j < d; j++) x_sq += xi[j] * xi[j];
        const R vx_sq = V::set1(x_sq);
        R best = V::set1(INFINITY);
        typename V::RI best_k = V::izero(), k_vec = V::iota();
        int k = 0;
        for (; k + kW <= n_codes; k += kW) {
            R dot = V::zero();
            for (int j = 0; j < d; j++) dot = V::fmadd(V::set1(xi[j]), V::load(codebook_t + j * n_codes + k), dot);
            const R dist = V::sub(V::add(vx_sq, V::load(code_norms + k)), V::mul(two, dot));
            V::keep_less(dist, k_vec, &best, &best_k);
            k_vec = V::iadd(k_vec, kW);
        }
        float lane_best[kW];
        int32_t lane_k[kW];
        V::store(lane_best, best);
        V::istore(lane_k, best_k);
        float b = INFINITY;
        int32_t bk = 0;
        for (int l = 0; l < kW; l++)
            if (lane_best[l] < b || (lane_best[l] == b && lane_k[l] < bk)) {
                b = lane_best[l];
                bk = lane_k[l];
            }
        for (; k < n_codes; k++) {
            const float dist = code_distance(xi, d, x_sq, codebook_t, code_norms, n_codes, k);
            if (dist < b) {
                b = dist;
                bk = k;
            }
        }
        index[i] = bk;
    }
}

// The fp32 vision entries of an ISA's table.
template <class V>
void install_vision_v(Table* t) {
    t->conv_taps_f32 = conv_taps_f32_v<V>;
    t->group_norm_f32 = group_norm_f32_v<V>;
    t->nearest_code_f32 = nearest_code_f32_v<V>;
}

}  // namespace
}  // namespace svla::kernels
