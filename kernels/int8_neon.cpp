// int8 kernels for plain Advanced SIMD (armv8-a without dotprod): a 4-way dot per lane from widening
// multiplies (smull: s8·s8 → s16, exact) and pairwise adds into int32. Slower than sdot by ~4×; it
// is there so that every aarch64 CPU gets exact int8 results from SIMD code. Tile: 4 rows × 1 panel.
#include "kernels/kernels.h"
#include "kernels/simd/int8_neon.h"
#include "kernels/variants.h"

namespace svla::kernels {
namespace {

struct NeonInt8 : NeonInt8Base {
    static constexpr int kMR = 4, kNP = 1, kKcSteps = 256;
    // 4 channels × 4 k of w against the same 4 k of a: [c0 c1 c2 c3] += Σ_k w·a.
    static int32x4_t dot4(int32x4_t acc, int8x16_t w, int8x16_t a) {
        const int16x8_t lo = vmull_s8(vget_low_s8(w), vget_low_s8(a));  // c0 k0..3, c1 k0..3
        const int16x8_t hi = vmull_high_s8(w, a);                       // c2 k0..3, c3 k0..3
        return vaddq_s32(acc, vpaddq_s32(vpaddlq_s16(lo), vpaddlq_s16(hi)));
    }
    static Acc dot(const Acc& acc, const Step& w, A4 a) {
        return {{dot4(acc.v[0], w.v[0], a), dot4(acc.v[1], w.v[1], a), dot4(acc.v[2], w.v[2], a), dot4(acc.v[3], w.v[3], a)}};
    }
    template <int MR, int NP>
    static void tile_steps(Acc (&acc)[MR][NP], const int8_t* a, int lda, const int8_t* b, size_t panel_bytes, int steps) {
        generic_tile_steps<NeonInt8, MR, NP>(acc, a, lda, b, panel_bytes, steps);
    }
};

}  // namespace

void install_int8_neon(Table* t) { install_int8_loops<NeonInt8>(t, quantize_rows_neon); }

}  // namespace svla::kernels
