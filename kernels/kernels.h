// svla kernels — the table of compute kernels, one per CPU feature set, chosen once at start-up.
//
// Every entry has a scalar reference (kernels/ref/) with the same signature; SIMD variants live in
// files named for their ISA (…_avx2.cpp, …_avx512vnni.cpp, …_dotprod.cpp) and are compared with the
// reference in tests/kernels/. Kernels know no model: they see pointers, sizes and ranges.
//
// Threading is the caller's: kernels that produce independent outputs take a range [n0, n1) of output
// columns (or rows), so that a thread pool can split the work without changing any result.
#pragma once

#include <cstddef>
#include <cstdint>

#include "kernels/base/status.h"
#include "kernels/int8.h"

namespace svla::kernels {

enum class Isa : uint8_t {
    kRef = 0,      // portable C++
    kAvx2,         // x86-64: AVX2 + FMA
    kAvxVnni,      // x86-64: AVX-VNNI (256-bit VEX vpdpbusd)
    kAvx512Vnni,   // x86-64: AVX-512 F/BW/VL + VNNI (512-bit vpdpbusd)
    kNeon,         // aarch64: Advanced SIMD
    kDotprod,      // aarch64: + sdot/udot (Cortex-A76, A78AE: Raspberry Pi 5, Jetson Orin)
    kI8mm,         // aarch64: + smmla (optional)
    kCount
};

const char* isa_name(Isa isa);

enum class RopeLayout : uint8_t {
    kHalfSplit = 0,    // Hugging Face / NeoX / Emu3: dimension i pairs with i + head_dim/2
    kInterleaved = 1,  // llama2.c / Meta: dimension 2i pairs with 2i + 1
};

struct Table {
    Isa isa;

    // --- int8 (kernels/int8.h has the scheme and the packing; docs/kernels.md the details) ---------
    // Quantises rows i < m of x (row stride ldx, k values each) into out (arrays sized for m rows of
    // int8_rows_k_pad(k)): per-row scale amax/127, q = round-to-nearest-even(x · 127/amax), sums per
    // 32 k. Sets out->m, k, k_pad.
    void (*quantize_rows_s8)(Int8Rows* out, const float* x, int ldx, int m, int k);

    // Decode: y[j] for n0 ≤ j < n1 from row 0 of a (weights streamed once, prefetched).
    // n0 is a multiple of kInt8PanelCols; n1 is one too or w.n. a.k == w.k.
    void (*gemv_s8)(float* y, const Int8Rows& a, const Int8Weights& w, int n0, int n1);

    // Prefill: y[i·ldy + j] for every row i < a.m and n0 ≤ j < n1 (register-blocked, K-blocked).
    void (*gemm_s8)(float* y, int ldy, const Int8Rows& a, const Int8Weights& w, int n0, int n1);

    // The same computations stopped at the exact int32 accumulators, for the equivalence tests:
    // acc[(i·w.n + j)·w.groups() + g]. Slow epilogue; not for production.
    void (*gemv_s8_s32)(int32_t* acc, const Int8Rows& a, const Int8Weights& w, int n0, int n1);
    void (*gemm_s8_s32)(int32_t* acc, const Int8Rows& a, const Int8Weights& w, int n0, int n1);
    // --- fp32 ---------------------------------------------------------------------------------------

    // out[i] = w[i] * x[i] / sqrt(mean(x²) + eps); the sum of squares runs in order, in fp32.
    void (*rmsnorm_f32)(float* out, const float* x, const float* w, int n, float eps);

    // y[i·ldy + j] = Σ_k x[i·k + kk] · w[j·k + kk] for rows i < m and columns n0 ≤ j < n1.
    // w is row-major [n][k] (one output channel per row), as checkpoints store it.
    void (*matmul_f32)(float* y, int ldy, const float* x, const float* w, int m, int k, int n0, int n1);

    // Rotates n_heads heads of head_dim values in place for one position; cos/sin hold head_dim/2
    // entries (the angle of pair i is pos · θ^(-2i/head_dim)).
    void (*rope_f32)(float* x, int n_heads, int head_dim, const float* cos, const float* sin, RopeLayout layout);

    // x ← softmax(x), max-subtracted, in fp32.
    void (*softmax_f32)(float* x, int n);

    // out[i] = silu(gate[i]) · up[i]; silu(g) = g / (1 + exp(−g)).
    void (*silu_mul_f32)(float* out, const float* gate, const float* up, int n);

    // Grouped-query attention for one KV head and the n_q query heads that share it (q: n_q rows of
    // head_dim, contiguous; out likewise): each head gets the attention_f32 result, but every cached
    // k_p and v_p is read once for all n_q heads. scores: scratch for n_q · n_pos floats.
    void (*attention_gqa_f32)(float* out, const float* q, int n_q, const float* k, const float* v, int n_pos,
                              int head_dim, int kv_stride, float scale, float* scores);

    // One query head against n_pos cached positions of its KV head:
    //   out = Σ_p softmax_p(q·k_p · scale) · v_p.   k_p = k + p·kv_stride, v_p likewise.
    // scores: scratch for n_pos floats.
    void (*attention_f32)(float* out, const float* q, const float* k, const float* v, int n_pos, int head_dim,
                          int kv_stride, float scale, float* scores);
};

// The table of the given ISA; nullptr when this build or this CPU lacks it.
const Table* table_for(Isa isa);

// The best table for this CPU, or the one named by $SVLA_ISA (ref, avx2, avxvnni, avx512vnni, neon,
// dotprod, i8mm). Chosen on first use and fixed afterwards.
const Table& active();

// Choose the active table by name ("ref", "avx2", ...); fails when this CPU lacks it. For tests and
// benchmarks; call before any kernel runs.
Status select_isa(const char* name);

// Whether the running CPU supports an ISA (cpuid / getauxval).
bool cpu_supports(Isa isa);

}  // namespace svla::kernels
