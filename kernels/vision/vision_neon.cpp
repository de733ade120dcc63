// NEON (aarch64 Advanced SIMD) variants of the fp32 vision kernels (kernels/simd/vision_loops.h over the
// q-register traits): a 6 × 16 convolution tile (24 accumulators, 4 loads + 6 broadcasts per 24 FMAs);
// NEON has no masked loads, so ragged ends run 4 positions at a time and the last one to three
// positions through the reference. Group norm runs its ragged end in scalars; the codebook search
// runs 4 codes at a time. The int8 convolution stays the reference's here (u8 × s8 dot products need
// i8mm's usdot). Part of every aarch64 table.
#include "kernels/simd/fp32_neon.h"
#include "kernels/simd/vision_loops.h"
#include "kernels/variants.h"

namespace svla::kernels {
namespace {

struct VisionNeon : V128 {
    using RI = int32x4_t;
    static constexpr int kNV = 4;
    static constexpr int kChunkRows = 1 << 30;  // no chunks: one pass over the output channels
    static constexpr bool kMaskedTiles = false;
    static constexpr bool kMaskedNormTail = false;
    static R bcast(const float* p) { return vld1q_dup_f32(p); }
    static R neg(R v) { return vnegq_f32(v); }
    static void group_stats(const float* in, size_t plane_stride, int group_channels, int height, int width,
                            float eps, float* mean, float* rstd) {
        ref::group_stats(in, plane_stride, group_channels, height, width, eps, mean, rstd);
    }
    static RI izero() { return vdupq_n_s32(0); }
    static RI iota() {
        static const int32_t kFirstLanes[4] = {0, 1, 2, 3};
        return vld1q_s32(kFirstLanes);
    }
    static RI iadd(RI a, int n) { return vaddq_s32(a, vdupq_n_s32(n)); }
    static void istore(int32_t* p, RI v) { vst1q_s32(p, v); }
    static void keep_less(R dist, RI k, R* best, RI* best_k) {
        const uint32x4_t better = vcltq_f32(dist, *best);
        *best = vbslq_f32(better, dist, *best);
        *best_k = vbslq_s32(better, k, *best_k);
    }
};

}  // namespace

void install_vision_neon(Table* t) { install_vision_v<VisionNeon>(t); }

}  // namespace svla::kernels
