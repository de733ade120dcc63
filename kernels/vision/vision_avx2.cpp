// AVX2 + FMA variants of the fp32 vision kernels (kernels/simd/vision_loops.h over the ymm traits): a
// 6 × 16 convolution tile (12 ymm accumulators, 2 loads + 6 broadcasts per 12 FMAs) with a masked
// ragged tile; group norm keeps the reference's double statistics and runs its ragged end in scalars;
// the codebook search runs 8 codes at a time. Part of the AVX2 and AVX-VNNI tables.
#include "kernels/simd/fp32_ymm.h"
#include "kernels/simd/vision_loops.h"
#include "kernels/variants.h"

namespace svla::kernels {
namespace {

struct VisionYmm : V256 {
    using M = __m256i;
    using RI = __m256i;
    static constexpr int kNV = 2;
    static constexpr int kChunkRows = 32 * kVisionMr;  // 192 output channels: 192 × 288 × 4 bytes = 221 KB
    static constexpr bool kMaskedTiles = true;
    static constexpr bool kMaskedNormTail = false;
    static R loadm(const float* p, M m) { return _mm256_maskload_ps(p, m); }
    static void storem(float* p, R v, M m) { _mm256_maskstore_ps(p, m, v); }
    static R bcast(const float* p) { return _mm256_broadcast_ss(p); }
    static R neg(R v) { return _mm256_sub_ps(_mm256_setzero_ps(), v); }
    static void group_stats(const float* in, size_t plane_stride, int group_channels, int height, int width,
                            float eps, float* mean, float* rstd) {
        ref::group_stats(in, plane_stride, group_channels, height, width, eps, mean, rstd);
    }
    static RI izero() { return _mm256_setzero_si256(); }
    static RI iota() { return _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7); }
    static RI iadd(RI a, int n) { return _mm256_add_epi32(a, _mm256_set1_epi32(n)); }
    static void istore(int32_t* p, RI v) { _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), v); }
    static void keep_less(R dist, RI k, R* best, RI* best_k) {
        const R better = _mm256_cmp_ps(dist, *best, _CMP_LT_OQ);
        *best = _mm256_blendv_ps(*best, dist, better);
        *best_k = _mm256_castps_si256(_mm256_blendv_ps(_mm256_castsi256_ps(*best_k), _mm256_castsi256_ps(k), better));
    }
};

}  // namespace

void install_vision_avx2(Table* t) { install_vision_v<VisionYmm>(t); }

}  // namespace svla::kernels
