// svla kernels — the sdot traits (NEON dotprod: Cortex-A76 / Raspberry Pi 5, Cortex-A78AE / Jetson
// Orin), shared by the dotprod file and the i8mm file (whose GEMV is this one). Internal linkage.
#pragma once

#include "kernels/simd/int8_neon.h"

namespace svla::kernels {
namespace {

struct SdotInt8 : NeonInt8Base {
    static constexpr int kMR = 4, kNP = 1, kKcSteps = 512;  // 16 accumulators + 4 weights + 1 activation
    static Acc dot(const Acc& acc, const Step& w, A4 a) {
        return {{vdotq_s32(acc.v[0], w.v[0], a), vdotq_s32(acc.v[1], w.v[1], a), vdotq_s32(acc.v[2], w.v[2], a),
                 vdotq_s32(acc.v[3], w.v[3], a)}};
    }
    template <int MR, int NP>
    static void tile_steps(Acc (&acc)[MR][NP], const int8_t* a, int lda, const int8_t* b, size_t panel_bytes, int steps) {
        generic_tile_steps<SdotInt8, MR, NP>(acc, a, lda, b, panel_bytes, steps);
    }
};

}  // namespace
}  // namespace svla::kernels
