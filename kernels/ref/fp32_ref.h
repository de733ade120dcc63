// svla kernels — scalar references of the fp32 kernels (see kernels/kernels.h for the contracts).
#pragma once

#include "kernels/kernels.h"

namespace svla::kernels::ref {

void rmsnorm_f32(float* out, const float* x, const float* w, int n, float eps);
void matmul_f32(float* y, int ldy, const float* x, const float* w, int m, int k, int n0, int n1);
void rope_f32(float* x, int n_heads, int head_dim, const float* cos, const float* sin, RopeLayout layout);
void softmax_f32(float* x, int n);
void silu_mul_f32(float* out, const float* gate, const float* up, int n);
void attention_gqa_f32(float* out, const float* q, int n_q, const float* k, const float* v, int n_pos, int head_dim,
                       int kv_stride, float scale, float* scores);
void attention_f32(float* out, const float* q, const float* k, const float* v, int n_pos, int head_dim,
                   int kv_stride, float scale, float* scores);
void attention_prefill_f32(float* out, int ldo, const float* q, int ldq, int m, int n_q, const float* k, const float* v,
                           int pos0, int head_dim, int kv_stride, float scale, float* scratch);

}  // namespace svla::kernels::ref
