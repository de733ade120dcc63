// linear(): dtype dispatch and the column split.
#include "runtime/linear.h"

#include <cstring>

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

// --- int8 ------------------------------------------------------------------------------------------

namespace {

struct QuantizeTask {
    const kernels::Table* k;
    const float* x;
    int cols;
    kernels::Int8Rows* rows;
};

// Rows [begin, end) of the input into their slice of the Int8Rows.
void quantize_rows_task(void* arg, int begin, int end, int) {
    const QuantizeTask& t = *static_cast<const QuantizeTask*>(arg);
    kernels::Int8Rows slice = *t.rows;
    slice.q += static_cast<size_t>(begin) * slice.k_pad;
    slice.scale += static_cast<size_t>(begin) * slice.scales_per_row();
    slice.sum += static_cast<size_t>(begin) * slice.sum_blocks();
    t.k->quantize_rows_s8(&slice, t.x + static_cast<size_t>(begin) * t.cols, t.cols, end - begin, t.cols);
}

struct Int8Task {
    float* y;
    int ldy;
    const kernels::Int8Rows* rows;
    kernels::Int8Weights w;
    int n0;
    const kernels::Table* k;
};

// Columns [j0, j1): the kernels start at a panel boundary (16 channels), so a range that begins
// inside a panel (the output mask's ranges do) gets its first partial panel computed whole into a
// small buffer, row by row with the GEMV, which gives the same bits as the GEMM.
void int8_columns(void* arg, int begin, int end, int) {
    const Int8Task& t = *static_cast<const Int8Task*>(arg);
    const int j0 = t.n0 + begin, j1 = t.n0 + end;
    const int panel = kernels::kInt8PanelCols;
    const int body = (j0 + panel - 1) / panel * panel;
    if (j0 < body) {
        const int p0 = body - panel, stop = j1 < body ? j1 : body;
        // That one panel as a weight matrix of its own (panels are self-contained).
        kernels::Int8Weights one = t.w;
        one.q += static_cast<size_t>(p0) * t.w.k_pad;
        one.scale += static_cast<size_t>(p0) * t.w.groups();
        one.n = (p0 + panel < t.w.n ? p0 + panel : t.w.n) - p0;
        float tmp[kernels::kInt8PanelCols];
        for (int i = 0; i < t.rows->m; i++) {
            kernels::Int8Rows row = *t.rows;
            row.q += static_cast<size_t>(i) * row.k_pad;
            row.scale += static_cast<size_t>(i) * row.scales_per_row();
            row.sum += static_cast<size_t>(i) * row.sum_blocks();
            row.m = 1;
            t.k->gemv_s8(tmp, row, one, 0, one.n);
            std::memcpy(t.y + static_cast<size_t>(i) * t.ldy + j0, tmp + (j0 - p0), sizeof(float) * (stop - j0));
        }
    }
    if (body >= j1) return;
    if (t.rows->m == 1) t.k->gemv_s8(t.y, *t.rows, t.w, body, j1);
    else t.k->gemm_s8(t.y, t.ldy, *t.rows, t.w, body, j1);
}

}  // namespace

void linear(float* y, int ldy, LinearInput& in, const TensorView& w, int n0, int n1, const LinearContext& ctx) {
    if (w.spec.packing != Packing::kInt8Panel16x4 || !in.int8) {
        linear(y, ldy, in.x, in.m, w, n0, n1, ctx);
        return;
    }
    const int cols = static_cast<int>(w.cols());
    if (!in.quantized) {
        QuantizeTask q{ctx.kernels, in.x, cols, in.int8};
        // A decode row takes about a microsecond: not worth waking the pool for.
        if (in.m <= 2) quantize_rows_task(&q, 0, in.m, 0);
        else ctx.parallel(in.m, 1, quantize_rows_task, &q);
        in.int8->m = in.m;
        in.int8->k = cols;
        in.int8->k_pad = kernels::int8_rows_k_pad(cols);
        in.quantized = true;
    }
    Int8Task task{y, ldy, in.int8, int8_weights(w), n0, ctx.kernels};
    ctx.parallel(n1 - n0, kLinearGrain, int8_columns, &task);
}

}  // namespace svla::runtime
