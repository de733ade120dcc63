// svla kernels — the fp32 vector traits of the AVX2 + FMA files (8 lanes, masked tails): the decoder's
// fp32 kernels (fp32_avx2.cpp) and the vision kernels (kernels/vision/vision_avx2.cpp). Internal linkage, like
// fp32_loops.h: each file compiles its own copy with its own flags.
#pragma once

#include "kernels/simd/x86_intrinsics.h"

namespace svla::kernels {
namespace {

struct V256 {
    using R = __m256;
    static constexpr int kW = 8;
    static constexpr int kRegisters = 16;  // vector registers (sizes the attention microkernels)
    static __m256i mask(int n) { return _mm256_cmpgt_epi32(_mm256_set1_epi32(n), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7)); }
    static R zero() { return _mm256_setzero_ps(); }
    static R set1(float v) { return _mm256_set1_ps(v); }
    static R load(const float* p) { return _mm256_loadu_ps(p); }
    static R loadn(const float* p, int n) { return _mm256_maskload_ps(p, mask(n)); }
    static void store(float* p, R v) { _mm256_storeu_ps(p, v); }
    static void storen(float* p, R v, int n) { _mm256_maskstore_ps(p, mask(n), v); }
    static R add(R a, R b) { return _mm256_add_ps(a, b); }
    static R sub(R a, R b) { return _mm256_sub_ps(a, b); }
    static R mul(R a, R b) { return _mm256_mul_ps(a, b); }
    static R div(R a, R b) { return _mm256_div_ps(a, b); }
    static R fmadd(R a, R b, R c) { return _mm256_fmadd_ps(a, b, c); }
    static R min(R a, R b) { return _mm256_min_ps(a, b); }
    static R max(R a, R b) { return _mm256_max_ps(a, b); }
    static R round(R a) { return _mm256_round_ps(a, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC); }
    static R ldexp(R p, R n) {
        const __m256i e = _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
        return _mm256_mul_ps(p, _mm256_castsi256_ps(e));
    }
    static float hsum(R a) {
        __m128 s = _mm_add_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps(a, 1));
        s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        s = _mm_add_ss(s, _mm_movehdup_ps(s));
        return _mm_cvtss_f32(s);
    }
    static float hmax(R a) {
        __m128 s = _mm_max_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps(a, 1));
        s = _mm_max_ps(s, _mm_movehl_ps(s, s));
        s = _mm_max_ss(s, _mm_movehdup_ps(s));
        return _mm_cvtss_f32(s);
    }
    static R load_dup2(const float* p) {
        return _mm256_permutevar8x32_ps(_mm256_castps128_ps256(_mm_loadu_ps(p)), _mm256_setr_epi32(0, 0, 1, 1, 2, 2, 3, 3));
    }
    static R swap_pairs(R a) { return _mm256_permute_ps(a, 0xB1); }
    static R alt_sign() { return _mm256_setr_ps(-1, 1, -1, 1, -1, 1, -1, 1); }
};

}  // namespace
}  // namespace svla::kernels
