// int8 GEMM for NEON with i8mm: smmla multiplies a 2×8 block of A by a 2×8 block of B (transposed)
// into a 2×2 int32 block, 32 MACs per instruction (sdot: 16). The packed panel16x4 layout gives
// smmla's B operand with one zip: step s holds [c0 k0-3 | c1 k0-3 | c2 k0-3 | c3 k0-3] and step s+1 the
// same for k4-7, so zip1 (32-bit) = [c0 k0-3, c0 k4-7, c1 k0-3, c1 k4-7] = columns c0, c1 × 8 k.
// A's operand is two rows × 8 k. The GEMV is sdot's (i8mm CPUs have dotprod), as is the tile loop
// of every K block that is not a whole number of 8 k (never, with k_pad a multiple of 32).
#include "kernels/kernels.h"
#include "kernels/simd/int8_sdot.h"
#include "kernels/variants.h"

namespace svla::kernels {
namespace {

struct I8mmInt8 : SdotInt8 {
    static constexpr int kMR = 4, kNP = 1, kKcSteps = 512;

    template <int MR, int NP>
    static void tile_steps(Acc (&acc)[MR][NP], const int8_t* a, int lda, const int8_t* b, size_t /*panel_bytes: one panel*/, int steps) {
        static_assert(NP == 1, "the i8mm tile is one panel wide");
        constexpr int kPairs = (MR + 1) / 2;
        // mm[rp][cp]: rows 2rp, 2rp+1 × columns 2cp, 2cp+1, as [r0c0 r0c1 r1c0 r1c1].
        int32x4_t mm[kPairs][8];
        for (int rp = 0; rp < kPairs; rp++)
            for (int cp = 0; cp < 8; cp++) mm[rp][cp] = vdupq_n_s32(0);
        for (int s = 0; s < steps; s += 2) {
            int8x16_t av[kPairs];
            for (int rp = 0; rp < kPairs; rp++) {
                const int8x8_t r0 = vld1_s8(a + static_cast<size_t>(2 * rp) * lda + s * kInt8StepK);
                const int8x8_t r1 = 2 * rp + 1 < MR ? vld1_s8(a + static_cast<size_t>(2 * rp + 1) * lda + s * kInt8StepK) : vdup_n_s8(0);
                av[rp] = vcombine_s8(r0, r1);
            }
            const int8_t* b0 = b + static_cast<size_t>(s) * kInt8StepBytes;
            for (int g = 0; g < 4; g++) {  // channels 4g .. 4g+3
                const int32x4_t lo = vreinterpretq_s32_s8(vld1q_s8(b0 + 16 * g));
                const int32x4_t hi = vreinterpretq_s32_s8(vld1q_s8(b0 + kInt8StepBytes + 16 * g));
                const int8x16_t c01 = vreinterpretq_s8_s32(vzip1q_s32(lo, hi));
                const int8x16_t c23 = vreinterpretq_s8_s32(vzip2q_s32(lo, hi));
                for (int rp = 0; rp < kPairs; rp++) {
                    mm[rp][2 * g] = vmmlaq_s32(mm[rp][2 * g], av[rp], c01);
                    mm[rp][2 * g + 1] = vmmlaq_s32(mm[rp][2 * g + 1], av[rp], c23);
                }
            }
        }
        // Back to one Acc per row: row 2rp takes the low halves, row 2rp+1 the high halves.
        for (int rp = 0; rp < kPairs; rp++)
            for (int q = 0; q < 4; q++) {
                const int64x2_t x = vreinterpretq_s64_s32(mm[rp][2 * q]), y = vreinterpretq_s64_s32(mm[rp][2 * q + 1]);
                acc[2 * rp][0].v[q] = vaddq_s32(acc[2 * rp][0].v[q], vreinterpretq_s32_s64(vzip1q_s64(x, y)));
                if (2 * rp + 1 < MR) acc[2 * rp + 1][0].v[q] = vaddq_s32(acc[2 * rp + 1][0].v[q], vreinterpretq_s32_s64(vzip2q_s64(x, y)));
            }
    }
};

}  // namespace

void install_int8_i8mm(Table* t) { install_int8_loops<SdotInt8, I8mmInt8>(t, quantize_rows_neon); }

}  // namespace svla::kernels
