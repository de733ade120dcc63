// Scalar references. Sums run in index order in fp32, so that a model converted from llama2.c gives
// llama2.c's own numbers (its run.c accumulates the same way); SIMD variants are checked against
// these within a stated tolerance.
#include "kernels/ref/fp32_ref.h"

#include <cmath>

namespace svla::kernels::ref {

void rmsnorm_f32(float* out, const float* x, const float* w, int n, float eps) {
    float ss = 0.0f;
    for (int i = 0; i < n; i++) ss += x[i] * x[i];
    ss /= static_cast<float>(n);
    ss += eps;
    ss = 1.0f / std::sqrt(ss);
    for (int i = 0; i < n; i++) out[i] = w[i] * (ss * x[i]);
}

void matmul_f32(float* y, int ldy, const float* x, const float* w, int m, int k, int n0, int n1) {
    for (int i = 0; i < m; i++) {
        const float* xi = x + static_cast<size_t>(i) * k;
        for (int j = n0; j < n1; j++) {
            const float* wj = w + static_cast<size_t>(j) * k;
            float acc = 0.0f;
            for (int kk = 0; kk < k; kk++) acc += wj[kk] * xi[kk];
            y[static_cast<size_t>(i) * ldy + j] = acc;
        }
    }
}

void rope_f32(float* x, int n_heads, int head_dim, const float* cos, const float* sin, RopeLayout layout) {
    const int half = head_dim / 2;
    for (int h = 0; h < n_heads; h++) {
        float* v = x + static_cast<size_t>(h) * head_dim;
        for (int i = 0; i < half; i++) {
            // The pair (a, b) is rotated by the angle of frequency i.
            float* a = layout == RopeLayout::kHalfSplit ? &v[i] : &v[2 * i];
            float* b = layout == RopeLayout::kHalfSplit ? &v[i + half] : &v[2 * i + 1];
            const float a0 = *a, b0 = *b;
            *a = a0 * cos[i] - b0 * sin[i];
            *b = a0 * sin[i] + b0 * cos[i];
        }
    }
}

void softmax_f32(float* x, int n) {
    float max = x[0];
    for (int i = 1; i < n; i++) max = x[i] > max ? x[i] : max;
    float sum = 0.0f;
    for (int i = 0; i < n; i++) {
        x[i] = std::exp(x[i] - max);
        sum += x[i];
    }
    for (int i = 0; i < n; i++) x[i] /= sum;
}

void silu_mul_f32(float* out, const float* gate, const float* up, int n) {
    for (int i = 0; i < n; i++) {
        const float g = gate[i];
        out[i] = g * (1.0f / (1.0f + std::exp(-g))) * up[i];
    }
}

void attention_f32(float* out, const float* q, const float* k, const float* v, int n_pos, int head_dim,
                   int kv_stride, float scale, float* scores) {
    for (int p = 0; p < n_pos; p++) {
        const float* kp = k + static_cast<size_t>(p) * kv_stride;
        float s = 0.0f;
        for (int i = 0; i < head_dim; i++) s += q[i] * kp[i];
        scores[p] = s * scale;
    }
    softmax_f32(scores, n_pos);
    for (int i = 0; i < head_dim; i++) out[i] = 0.0f;
    for (int p = 0; p < n_pos; p++) {
        const float* vp = v + static_cast<size_t>(p) * kv_stride;
        const float a = scores[p];
        for (int i = 0; i < head_dim; i++) out[i] += a * vp[i];
    }
}

void attention_gqa_f32(float* out, const float* q, int n_q, const float* k, const float* v, int n_pos, int head_dim,
                       int kv_stride, float scale, float* scores) {
    for (int h = 0; h < n_q; h++)
        attention_f32(out + static_cast<size_t>(h) * head_dim, q + static_cast<size_t>(h) * head_dim, k, v, n_pos,
                      head_dim, kv_stride, scale, scores + static_cast<size_t>(h) * n_pos);
}

// Row by row: exactly the numbers of attention_f32 on each token's own prefix of the cache (so the
// ref table's prefill equals its decode bit for bit).
void attention_prefill_f32(float* out, int ldo, const float* q, int ldq, int m, int n_q, const float* k, const float* v,
                           int pos0, int head_dim, int kv_stride, float scale, float* scratch) {
    for (int t = 0; t < m; t++)
        for (int h = 0; h < n_q; h++)
            attention_f32(out + static_cast<size_t>(t) * ldo + static_cast<size_t>(h) * head_dim,
                          q + static_cast<size_t>(t) * ldq + static_cast<size_t>(h) * head_dim, k, v, pos0 + t + 1, head_dim,
                          kv_stride, scale, scratch);
}

}  // namespace svla::kernels::ref
