// int8 kernels for AVX-VNNI: the VEX-encoded 256-bit vpdpbusd (Alder Lake and later, Zen 5), for
// CPUs with VNNI but without AVX-512 (or where 512-bit is slower). Same u8×s8 treatment as the
// AVX-512 file (weights + 128, offset term removed by int8_loops.h). Tile: 6 rows × 1 panel =
// 12 ymm accumulators of the 16 registers.
#include "kernels/kernels.h"
#include "kernels/simd/int8_ymm.h"
#include "kernels/variants.h"

namespace svla::kernels {
namespace {

struct AvxVnniInt8 : YmmInt8Base {
    static constexpr int kMR = 6, kNP = 1, kKcSteps = 256;
    static constexpr bool kBiased = true;
    using Step = YmmPair;
    using A4 = __m256i;
    static Step load_step(const int8_t* p) {
        const __m256i bias = _mm256_set1_epi8(-128);
        return {_mm256_xor_si256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)), bias),
                _mm256_xor_si256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + 32)), bias)};
    }
    static A4 load_a4(const int8_t* p) { return broadcast4(p); }
    static Acc dot(Acc acc, const Step& w, A4 a) {
        return {_mm256_dpbusd_avx_epi32(acc.lo, w.lo, a), _mm256_dpbusd_avx_epi32(acc.hi, w.hi, a)};
    }

    template <int MR, int NP>
    static void tile_steps(Acc (&acc)[MR][NP], const int8_t* a, int lda, const int8_t* b, size_t panel_bytes, int steps) {
        generic_tile_steps<AvxVnniInt8, MR, NP>(acc, a, lda, b, panel_bytes, steps);
    }
};

}  // namespace

void install_int8_avxvnni(Table* t) { install_int8_loops<AvxVnniInt8>(t, quantize_rows_ymm); }

}  // namespace svla::kernels
