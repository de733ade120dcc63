// svla runtime — the one matrix product of the decoder: y = x · Wᵀ for a weight tensor of any dtype.
//
// Every projection (q, k, v, o, gate, up, down, the head) goes through linear(), which dispatches on
// the weight's dtype, scheme and packing. fp32 weights go straight to the active kernel table's
// matmul; f16, bf16, q8_0 and int8-with-scales weights are dequantised a block of rows at a time
// into the caller's scratch and multiplied in fp32 (a reference path with exactly the numbers of an
// fp32 model holding the dequantised values). Native int8 kernels take over a dtype by adding a case
// here; the callers do not change.
//
// Work is split by output columns [n0, n1) through a ParallelFor: each column is computed the same
// way whichever range it falls in, so results do not depend on the thread count.
#pragma once

#include <cstdint>

#include "kernels/kernels.h"
#include "runtime/parallel.h"
#include "runtime/tensor.h"

namespace svla::runtime {

// Rows of a non-fp32 weight dequantised per block in the reference path.
inline constexpr int kDequantRows = 16;
// Output columns per task handed to the ParallelFor (a multiple of kDequantRows).
inline constexpr int kLinearGrain = 64;

struct LinearContext {
    const kernels::Table* kernels = nullptr;
    ParallelFor parallel;
    // Per worker, linear_scratch_floats(k) floats; needed only for weights that are not fp32.
    float* scratch = nullptr;
    int64_t scratch_floats_per_worker = 0;
};

// Whether linear() can multiply by a weight of this spec (2-D; a dtype it dispatches).
bool linear_supports(const TensorSpec& w);
// Scratch floats per worker that linear() needs for a weight with k inputs of this spec.
int64_t linear_scratch_floats(const TensorSpec& w);

// y[i·ldy + j] = Σ_kk x[i·k + kk] · W[j][kk], for rows i < m and columns n0 ≤ j < n1; W is [n][k].
// Preconditions (checked once when weights are bound, not here): linear_supports(W.spec), x has m
// rows of k = W.cols(), 0 ≤ n0 ≤ n1 ≤ W.rows(), fp32 data 4-byte aligned, scratch as above.
void linear(float* y, int ldy, const float* x, int m, const TensorView& w, int n0, int n1, const LinearContext& ctx);

// --- int8 (packing int8_panel16x4: the int8 GEMV/GEMM kernels) ----------------------------------
// The input of a product, fp32 rows plus, for int8 weights, the same rows quantised per row
// (kernels/int8.h). The quantisation runs once, on the first int8 weight that reads the rows, and
// every later matrix reading them reuses it: q, k and v read one normalised row, gate and up another.
struct LinearInput {
    const float* x = nullptr;
    int m = 0;
    kernels::Int8Rows* int8 = nullptr;  // room for m rows of k (quant::bind_int8_rows); null: int8 weights
                                         // take the reference path (dequantised rows, fp32 matmul)
    bool quantized = false;             // int8 holds x already
};
// As above; int8 weights run the int8 kernels: m == 1 the GEMV (decode), m > 1 the GEMM (prefill).
void linear(float* y, int ldy, LinearInput& in, const TensorView& w, int n0, int n1, const LinearContext& ctx);

}  // namespace svla::runtime
