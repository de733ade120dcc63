// svla kernels — scalar references of the int8 kernels (contracts in kernels/kernels.h and
// kernels/int8.h). Every SIMD variant must give the same int32 accumulators bit for bit.
#pragma once

#include "kernels/kernels.h"

namespace svla::kernels::ref {

void quantize_rows_s8(Int8Rows* out, const float* x, int ldx, int m, int k);
void gemv_s8(float* y, const Int8Rows& a, const Int8Weights& w, int n0, int n1);
void gemm_s8(float* y, int ldy, const Int8Rows& a, const Int8Weights& w, int n0, int n1);
void gemv_s8_s32(int32_t* acc, const Int8Rows& a, const Int8Weights& w, int n0, int n1);
void gemm_s8_s32(int32_t* acc, const Int8Rows& a, const Int8Weights& w, int n0, int n1);

// One weight, read through the packing formula (also used by tests and by quant/ to unpack).
inline int8_t int8_weight_at(const Int8Weights& w, int j, int k) {
    const size_t panel = static_cast<size_t>(j / kInt8PanelCols) * w.k_pad * kInt8PanelCols;
    return w.q[panel + static_cast<size_t>(k / kInt8StepK) * kInt8StepBytes + (j % kInt8PanelCols) * kInt8StepK +
               k % kInt8StepK];
}
// The scale of channel j in group g (g = 0 for per-channel).
inline float int8_scale_at(const Int8Weights& w, int j, int g) {
    if (w.group == 0) return w.scale[j];
    return w.scale[(static_cast<size_t>(j / kInt8PanelCols) * w.groups() + g) * kInt8PanelCols + j % kInt8PanelCols];
}

}  // namespace svla::kernels::ref
