// svla kernels — the 256-bit half of the int8 traits, shared by the AVX2 and the AVX-VNNI files
// (both are compiled with AVX2 + FMA; only the dot differs). One packed panel of 16 channels is a
// pair of ymm registers: channels 0–7 and 8–15. Internal linkage, like int8_loops.h.
#pragma once

#include "kernels/simd/x86_intrinsics.h"

#include <cstring>

#include "kernels/simd/int8_loops.h"

namespace svla::kernels {
namespace {

struct YmmPair {
    __m256i lo, hi;
};
struct YmmPairF {
    __m256 lo, hi;
};

// Lane masks for the first count of 16 lanes.
inline void ymm_masks(int count, __m256i* lo, __m256i* hi) {
    const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    *lo = _mm256_cmpgt_epi32(_mm256_set1_epi32(count), iota);
    *hi = _mm256_cmpgt_epi32(_mm256_set1_epi32(count - 8), iota);
}

// Everything of the traits that does not depend on how the dot is computed.
struct YmmInt8Base {
    static constexpr int kPrefetchBytes = 2048;
    using Acc = YmmPair;
    using F = YmmPairF;

    static Acc zero() { return {_mm256_setzero_si256(), _mm256_setzero_si256()}; }
    static Acc add(Acc x, Acc y) { return {_mm256_add_epi32(x.lo, y.lo), _mm256_add_epi32(x.hi, y.hi)}; }
    static Acc sub(Acc x, int32_t v) {
        const __m256i b = _mm256_set1_epi32(v);
        return {_mm256_sub_epi32(x.lo, b), _mm256_sub_epi32(x.hi, b)};
    }
    static void prefetch(const void* p) { _mm_prefetch(static_cast<const char*>(p), _MM_HINT_T0); }
    static Acc load_s32(const int32_t* p, int count) {
        if (count >= 16)
            return {_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)), _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + 8))};
        __m256i ml, mh;
        ymm_masks(count, &ml, &mh);
        return {_mm256_maskload_epi32(p, ml), _mm256_maskload_epi32(p + 8, mh)};
    }
    static void store_s32(int32_t* p, Acc v, int count) {
        if (count >= 16) {
            _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), v.lo);
            _mm256_storeu_si256(reinterpret_cast<__m256i*>(p + 8), v.hi);
            return;
        }
        __m256i ml, mh;
        ymm_masks(count, &ml, &mh);
        _mm256_maskstore_epi32(p, ml, v.lo);
        _mm256_maskstore_epi32(p + 8, mh, v.hi);
    }
    static F zero_f() { return {_mm256_setzero_ps(), _mm256_setzero_ps()}; }
    static F load_f(const float* p, int count) {
        if (count >= 16) return {_mm256_loadu_ps(p), _mm256_loadu_ps(p + 8)};
        __m256i ml, mh;
        ymm_masks(count, &ml, &mh);
        return {_mm256_maskload_ps(p, ml), _mm256_maskload_ps(p + 8, mh)};
    }
    static void store_f(float* p, F v, int count) {
        if (count >= 16) {
            _mm256_storeu_ps(p, v.lo);
            _mm256_storeu_ps(p + 8, v.hi);
            return;
        }
        __m256i ml, mh;
        ymm_masks(count, &ml, &mh);
        _mm256_maskstore_ps(p, ml, v.lo);
        _mm256_maskstore_ps(p + 8, mh, v.hi);
    }
    static void finish_channel(float* y, Acc acc, const float* ws, float as, int count) {
        const __m256 s = _mm256_set1_ps(as);
        const F v{_mm256_mul_ps(_mm256_mul_ps(_mm256_cvtepi32_ps(acc.lo), _mm256_loadu_ps(ws)), s),
                  _mm256_mul_ps(_mm256_mul_ps(_mm256_cvtepi32_ps(acc.hi), _mm256_loadu_ps(ws + 8)), s)};
        store_f(y, v, count);
    }
    static F fma_group(Acc acc, const float* ws, F prev) {
        return {_mm256_fmadd_ps(_mm256_cvtepi32_ps(acc.lo), _mm256_loadu_ps(ws), prev.lo),
                _mm256_fmadd_ps(_mm256_cvtepi32_ps(acc.hi), _mm256_loadu_ps(ws + 8), prev.hi)};
    }
    static F fma_group_scaled(Acc acc, const float* ws, float as, F prev) {
        const __m256 b = _mm256_set1_ps(as);
        return {_mm256_fmadd_ps(_mm256_cvtepi32_ps(acc.lo), _mm256_mul_ps(_mm256_loadu_ps(ws), b), prev.lo),
                _mm256_fmadd_ps(_mm256_cvtepi32_ps(acc.hi), _mm256_mul_ps(_mm256_loadu_ps(ws + 8), b), prev.hi)};
    }
    static F scale_f(F v, float s) {
        const __m256 b = _mm256_set1_ps(s);
        return {_mm256_mul_ps(v.lo, b), _mm256_mul_ps(v.hi, b)};
    }
    static __m256i broadcast4(const int8_t* p) {
        int32_t v;
        std::memcpy(&v, p, 4);
        return _mm256_set1_epi32(v);
    }
};

// Activation quantisation with 256-bit registers (same arithmetic as kernels/ref: see int8_ref.cpp).
inline void quantize_rows_ymm(Int8Rows* out, const float* x, int ldx, int m, int k) {
    const int k_pad = int8_rows_k_pad(k);
    out->m = m;
    out->k = k;
    out->k_pad = k_pad;
    const __m256 abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7FFFFFFF));
    const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    auto load = [&](const float* p, int count) {
        if (count >= 8) return _mm256_loadu_ps(p);
        return _mm256_maskload_ps(p, _mm256_cmpgt_epi32(_mm256_set1_epi32(count), iota));
    };
    auto hmax = [](__m256 vmax) {
        __m128 h = _mm_max_ps(_mm256_castps256_ps128(vmax), _mm256_extractf128_ps(vmax, 1));
        h = _mm_max_ps(h, _mm_movehl_ps(h, h));
        h = _mm_max_ss(h, _mm_movehdup_ps(h));
        return _mm_cvtss_f32(h);
    };
    const bool blocks = out->block != 0;
    for (int i = 0; i < m; i++) {
        const float* row = x + static_cast<size_t>(i) * ldx;
        __m256 inv = _mm256_setzero_ps();
        if (!blocks) {
            __m256 vmax = _mm256_setzero_ps();
            for (int kk = 0; kk < k; kk += 8) vmax = _mm256_max_ps(_mm256_and_ps(load(row + kk, k - kk), abs_mask), vmax);
            const float amax = hmax(vmax);
            out->scale[i] = amax / 127.0f;
            inv = _mm256_set1_ps(amax > 0.0f ? 127.0f / amax : 0.0f);
        }
        const __m256 lo = _mm256_set1_ps(-127.0f), hi = _mm256_set1_ps(127.0f);
        int8_t* q = out->q + static_cast<size_t>(i) * k_pad;
        int32_t* sum = out->sum + static_cast<size_t>(i) * (k_pad / kInt8SumBlock);
        for (int kk = 0; kk < k_pad; kk += kInt8SumBlock) {
            if (blocks) {  // this block's own scale (kInt8ActBlock = kInt8SumBlock)
                __m256 vmax = _mm256_setzero_ps();
                for (int at = kk; at < kk + kInt8SumBlock && at < k; at += 8)
                    vmax = _mm256_max_ps(_mm256_and_ps(load(row + at, k - at), abs_mask), vmax);
                const float amax = hmax(vmax);
                out->scale[static_cast<size_t>(i) * (k_pad / kInt8ActBlock) + kk / kInt8ActBlock] = amax / 127.0f;
                inv = _mm256_set1_ps(amax > 0.0f ? 127.0f / amax : 0.0f);
            }
            __m256i s32 = _mm256_setzero_si256();
            __m256i qi[4];
            for (int h8 = 0; h8 < 4; h8++) {
                const int at = kk + 8 * h8;
                const __m256 v = k - at > 0 ? load(row + at, k - at) : _mm256_setzero_ps();
                qi[h8] = _mm256_cvtps_epi32(_mm256_min_ps(_mm256_max_ps(_mm256_mul_ps(v, inv), lo), hi));
                s32 = _mm256_add_epi32(s32, qi[h8]);
            }
            // 32 int32 in [-127, 127] → 32 int8, in order (packs work per 128-bit lane: fix with a permute).
            const __m256i w16a = _mm256_packs_epi32(qi[0], qi[1]), w16b = _mm256_packs_epi32(qi[2], qi[3]);
            const __m256i b8 = _mm256_packs_epi16(w16a, w16b);
            const __m256i ordered = _mm256_permutevar8x32_epi32(b8, _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7));
            _mm256_storeu_si256(reinterpret_cast<__m256i*>(q + kk), ordered);
            __m128i t = _mm_add_epi32(_mm256_castsi256_si128(s32), _mm256_extracti128_si256(s32, 1));
            t = _mm_add_epi32(t, _mm_shuffle_epi32(t, 0x4E));
            t = _mm_add_epi32(t, _mm_shuffle_epi32(t, 0xB1));
            sum[kk / kInt8SumBlock] = _mm_cvtsi128_si32(t);
        }
    }
}

}  // namespace
}  // namespace svla::kernels
