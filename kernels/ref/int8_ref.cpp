// Scalar references of the int8 kernels: the plainest loops that follow kernels/int8.h. The fp32
// epilogue is written operation by operation in the order the SIMD variants use (convert, then
// multiply by the channel scale, then by the row scale; group-wise: fused multiply-add over the
// groups in order), so that the variants agree with it after scaling too, not only in int32.
#include "kernels/ref/int8_ref.h"

#include <cmath>

namespace svla::kernels::ref {

void quantize_rows_s8(Int8Rows* out, const float* x, int ldx, int m, int k) {
    const int k_pad = int8_rows_k_pad(k);
    out->m = m;
    out->k = k;
    out->k_pad = k_pad;
    // One scale per row, or per block of 32 k: amax over the span (NaN never wins, as with
    // max_ps(|x|, amax)), scale = amax / 127, q = nearbyint(clamp(x · 127/amax)).
    const int span = out->block == 0 ? k_pad : kInt8ActBlock;
    for (int i = 0; i < m; i++) {
        const float* row = x + static_cast<size_t>(i) * ldx;
        int8_t* q = out->q + static_cast<size_t>(i) * k_pad;
        float* scale = out->scale + static_cast<size_t>(i) * out->scales_per_row();
        for (int s0 = 0; s0 < k_pad; s0 += span) {
            float amax = 0.0f;
            for (int kk = s0; kk < s0 + span && kk < k; kk++) {
                const float a = std::fabs(row[kk]);
                if (a > amax) amax = a;
            }
            scale[s0 / span] = amax / 127.0f;
            const float inv = amax > 0.0f ? 127.0f / amax : 0.0f;
            for (int kk = s0; kk < s0 + span; kk++) {
                float v = kk < k ? row[kk] * inv : 0.0f;
                v = std::fmin(std::fmax(v, -127.0f), 127.0f);  // NaN → -127, like max_ps then min_ps
                q[kk] = static_cast<int8_t>(std::nearbyint(v));
            }
        }
        int32_t* sum = out->sum + static_cast<size_t>(i) * (k_pad / kInt8SumBlock);
        for (int b = 0; b < k_pad / kInt8SumBlock; b++) {
            int32_t s = 0;
            for (int kk = 0; kk < kInt8SumBlock; kk++) s += q[b * kInt8SumBlock + kk];
            sum[b] = s;
        }
    }
}

namespace {

// acc[g] = Σ_{k ∈ g} a.q[i][k] · w[j][k] for every accumulation g of channel j (int8_product_groups).
void accumulate(int32_t* acc, const Int8Rows& a, int i, const Int8Weights& w, int j) {
    const int groups = int8_product_groups(a, w);
    const int group_k = w.k_pad / groups;
    const int8_t* q = a.q + static_cast<size_t>(i) * a.k_pad;
    for (int g = 0; g < groups; g++) {
        int32_t s = 0;
        for (int kk = g * group_k; kk < (g + 1) * group_k; kk++) s += static_cast<int32_t>(q[kk]) * int8_weight_at(w, j, kk);
        acc[g] = s;
    }
}

float finish(const int32_t* acc, const Int8Rows& a, int i, const Int8Weights& w, int j) {
    if (a.block != 0) {  // per-block activations: one fused multiply-add per block, the scales' product first
        const float* as = a.scale + static_cast<size_t>(i) * a.scales_per_row();
        float s = 0.0f;
        for (int b = 0; b < int8_product_groups(a, w); b++)
            s = std::fma(static_cast<float>(acc[b]), int8_scale_at(w, j, int8_weight_group_of(a, w, b)) * as[b], s);
        return s;
    }
    if (w.group == 0) return static_cast<float>(acc[0]) * w.scale[j] * a.scale[i];
    float s = 0.0f;
    for (int g = 0; g < w.groups(); g++) s = std::fma(static_cast<float>(acc[g]), int8_scale_at(w, j, g), s);
    return s * a.scale[i];
}

constexpr int kMaxGroups = 1 << 12;  // k_pad / 32 for k up to 131072

}  // namespace

void gemm_s8(float* y, int ldy, const Int8Rows& a, const Int8Weights& w, int n0, int n1) {
    int32_t acc[kMaxGroups];
    for (int i = 0; i < a.m; i++)
        for (int j = n0; j < n1; j++) {
            accumulate(acc, a, i, w, j);
            y[static_cast<size_t>(i) * ldy + j] = finish(acc, a, i, w, j);
        }
}

void gemv_s8(float* y, const Int8Rows& a, const Int8Weights& w, int n0, int n1) {
    int32_t acc[kMaxGroups];
    for (int j = n0; j < n1; j++) {
        accumulate(acc, a, 0, w, j);
        y[j] = finish(acc, a, 0, w, j);
    }
}

void gemm_s8_s32(int32_t* acc, const Int8Rows& a, const Int8Weights& w, int n0, int n1) {
    const int groups = int8_product_groups(a, w);
    for (int i = 0; i < a.m; i++)
        for (int j = n0; j < n1; j++) accumulate(acc + (static_cast<size_t>(i) * w.n + j) * groups, a, i, w, j);
}

void gemv_s8_s32(int32_t* acc, const Int8Rows& a, const Int8Weights& w, int n0, int n1) {
    for (int j = n0; j < n1; j++) accumulate(acc + static_cast<size_t>(j) * int8_product_groups(a, w), a, 0, w, j);
}

}  // namespace svla::kernels::ref
