// svla kernels — the fp32 vector traits of the AVX-512 files (16 lanes, masked tails): the decoder's
// fp32 kernels (fp32_avx512vnni.cpp) and the vision kernels (kernels/vision/vision_avx512vnni.cpp). Internal
// linkage, like fp32_loops.h: each file compiles its own copy with its own flags.
#pragma once

#include "kernels/simd/x86_intrinsics.h"

namespace svla::kernels {
namespace {

struct V512 {
    using R = __m512;
    static constexpr int kW = 16;
    static constexpr int kRegisters = 32;  // vector registers (sizes the attention microkernels)
    static __mmask16 mask(int n) { return static_cast<__mmask16>(n <= 0 ? 0 : n >= 16 ? 0xFFFF : (1u << n) - 1); }
    static R zero() { return _mm512_setzero_ps(); }
    static R set1(float v) { return _mm512_set1_ps(v); }
    static R load(const float* p) { return _mm512_loadu_ps(p); }
    static R loadn(const float* p, int n) { return _mm512_maskz_loadu_ps(mask(n), p); }
    static void store(float* p, R v) { _mm512_storeu_ps(p, v); }
    static void storen(float* p, R v, int n) { _mm512_mask_storeu_ps(p, mask(n), v); }
    static R add(R a, R b) { return _mm512_add_ps(a, b); }
    static R sub(R a, R b) { return _mm512_sub_ps(a, b); }
    static R mul(R a, R b) { return _mm512_mul_ps(a, b); }
    static R div(R a, R b) { return _mm512_div_ps(a, b); }
    static R fmadd(R a, R b, R c) { return _mm512_fmadd_ps(a, b, c); }
    static R min(R a, R b) { return _mm512_min_ps(a, b); }
    static R max(R a, R b) { return _mm512_max_ps(a, b); }
    static R round(R a) { return _mm512_roundscale_ps(a, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC); }
    static R ldexp(R p, R n) {
        const __m512i e = _mm512_slli_epi32(_mm512_add_epi32(_mm512_cvtps_epi32(n), _mm512_set1_epi32(127)), 23);
        return _mm512_mul_ps(p, _mm512_castsi512_ps(e));
    }
    static float hsum(R a) { return _mm512_reduce_add_ps(a); }
    static float hmax(R a) { return _mm512_reduce_max_ps(a); }
    static R load_dup2(const float* p) {
        const __m512i idx = _mm512_setr_epi32(0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7);
        return _mm512_permutexvar_ps(idx, _mm512_castps256_ps512(_mm256_loadu_ps(p)));
    }
    static R swap_pairs(R a) { return _mm512_permute_ps(a, 0xB1); }
    static R alt_sign() { return _mm512_setr_ps(-1, 1, -1, 1, -1, 1, -1, 1, -1, 1, -1, 1, -1, 1, -1, 1); }
};

}  // namespace
}  // namespace svla::kernels
