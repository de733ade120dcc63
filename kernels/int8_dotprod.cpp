// int8 kernels for NEON with dotprod: sdot, 4 int8 products summed into each int32 lane, s8×s8.
// Tile: 4 rows × 1 panel (16 q-register accumulators).
#include "kernels/kernels.h"
#include "kernels/simd/int8_sdot.h"
#include "kernels/variants.h"

namespace svla::kernels {
namespace {

void gemv(float* y, const Int8Rows& a, const Int8Weights& w, int n0, int n1) {
    gemv_impl<SdotInt8, Int8Out::kF32>(Int8Dst{y, 0, nullptr, w.n}, a, w, n0, n1);
}
void gemm(float* y, int ldy, const Int8Rows& a, const Int8Weights& w, int n0, int n1) {
    gemm_impl<SdotInt8, Int8Out::kF32>(Int8Dst{y, ldy, nullptr, w.n}, a, w, n0, n1);
}
void gemv_s32(int32_t* acc, const Int8Rows& a, const Int8Weights& w, int n0, int n1) {
    gemv_impl<SdotInt8, Int8Out::kS32>(Int8Dst{nullptr, 0, acc, w.n}, a, w, n0, n1);
}
void gemm_s32(int32_t* acc, const Int8Rows& a, const Int8Weights& w, int n0, int n1) {
    gemm_impl<SdotInt8, Int8Out::kS32>(Int8Dst{nullptr, 0, acc, w.n}, a, w, n0, n1);
}

}  // namespace

void install_int8_dotprod(Table* t) {
    t->quantize_rows_s8 = quantize_rows_neon;
    t->gemv_s8 = gemv;
    t->gemm_s8 = gemm;
    t->gemv_s8_s32 = gemv_s32;
    t->gemm_s8_s32 = gemm_s32;
}

}  // namespace svla::kernels
