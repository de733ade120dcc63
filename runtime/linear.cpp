// linear(): dtype dispatch and the column split.
#include "runtime/linear.h"

namespace svla::runtime {

bool linear_supports(const TensorSpec& w) {
    return w.shape.n_dims == 2 && can_dequantize(w) && w.dtype != DType::kI32;
}

int64_t linear_scratch_floats(const TensorSpec& w) {
    return w.dtype == DType::kF32 ? 0 : int64_t(kDequantRows) * w.shape.last();
}

namespace {

struct LinearTask {
    float* y;
    int ldy;
    const float* x;
    int m;
    const TensorView* w;
    int n0;
    const LinearContext* ctx;
};

void run_columns(void* arg, int begin, int end, int worker) {
    const LinearTask& t = *static_cast<const LinearTask*>(arg);
    const int k = static_cast<int>(t.w->cols());
    const int j0 = t.n0 + begin, j1 = t.n0 + end;
    const kernels::Table& kt = *t.ctx->kernels;
    if (t.w->spec.dtype == DType::kF32) {
        kt.matmul_f32(t.y, t.ldy, t.x, t.w->f32(), t.m, k, j0, j1);
        return;
    }
    // Reference path: dequantise kDequantRows weight rows, then multiply them as a small fp32 weight
    // whose column 0 is output column j.
    float* rows = t.ctx->scratch + worker * t.ctx->scratch_floats_per_worker;
    for (int j = j0; j < j1; j += kDequantRows) {
        const int n = j1 - j < kDequantRows ? j1 - j : kDequantRows;
        dequantize_rows(*t.w, j, n, rows);
        kt.matmul_f32(t.y + j, t.ldy, t.x, rows, t.m, k, 0, n);
    }
}

}  // namespace

void linear(float* y, int ldy, const float* x, int m, const TensorView& w, int n0, int n1, const LinearContext& ctx) {
    LinearTask task{y, ldy, x, m, &w, n0, &ctx};
    ctx.parallel(n1 - n0, kLinearGrain, run_columns, &task);
}

}  // namespace svla::runtime
