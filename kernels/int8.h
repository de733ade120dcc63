// svla kernels — the int8 data the int8 kernels read: packed weights and quantised activation rows.
//
// Plain structs (views: they own nothing), so that a model image can map weights straight into them
// and an arena can hold the activations.
//
// The scheme (docs/kernels.md has the full story):
//   weights       symmetric int8 in [-127, 127], one fp32 scale per output channel ("per-channel",
//                 group = 0) or per group of 32/64/128 inputs along K ("group-wise");
//   activations   symmetric int8 in [-127, 127], one fp32 scale per row (token, block = 0) or per
//                 block of 32 inputs of a row (block = 32, as ggml's Q8_0), computed once per row
//                 and shared by every matrix that reads the row;
//   result        per-row activations:   y[i][j] = a.scale[i] · Σ_g w.scale[j][g] · acc[i][j][g],
//                                        acc[i][j][g] = Σ_{k ∈ g} a.q[i][k] · w.q[j][k]   (exact, in int32);
//                 per-block activations: y[i][j] = Σ_b acc[i][j][b] · (w.scale[j][g(b)] · a.scale[i][b])
//                                        over the blocks b of 32 k, in order, one fused multiply-add each.
// With per-channel scales the int32 accumulator spans all of K (the point: ggml's Q8_0 converts to
// fp32 every 32 values). |acc| ≤ K · 127² stays inside int32 for K < 133,000.
//
// Weight packing ("panel16x4"): output channels are grouped in panels of 16; inside a panel, K runs
// in steps of 4, and each step holds 16 channels × 4 consecutive k (64 bytes):
//   byte(j, k) = (j / 16) · (k_pad · 16) + (k / 4) · 64 + (j % 16) · 4 + k % 4.
// One step is one zmm for vpdpbusd (16 int32 lanes × 4 bytes), two ymm for AVX-VNNI / AVX2, four
// q-registers for NEON sdot; i8mm's smmla gets its 2×8 operands from two steps with one zip. So a
// single layout serves every kernel family and a model image needs no re-packing per CPU.
// Padding (k ≥ k, j ≥ n) is zero, and padded channels have scale 0.
//
// The u8×s8 question: vpdpbusd multiplies unsigned by signed bytes. The VNNI kernels feed it the
// weights as u8 (w + 128, one xor per loaded vector) and the activations as s8, then subtract
// 128 · Σ_k a[k] — the per-row sums below, computed once per row at quantisation time, shared by
// every matrix and independent of the weights. That is exact, and keeps the model image free of
// per-CPU data. AVX2 uses the sign trick (|a| · sign(w, a), exact because |w|, |a| ≤ 127 keeps
// maddubs from saturating); NEON's sdot is s8×s8 and needs nothing.
#pragma once

#include <cstddef>
#include <cstdint>

namespace svla::kernels {

constexpr int kInt8PanelCols = 16;   // output channels per packed panel
constexpr int kInt8StepK = 4;        // k values per int32 lane in one dot step
constexpr int kInt8StepBytes = kInt8PanelCols * kInt8StepK;  // 64: one packed step
constexpr int kInt8SumBlock = 32;    // activation sums are kept per 32 k (the smallest weight group)
constexpr int kInt8ActBlock = 32;   // the block of per-block activation scales (= kInt8SumBlock)
constexpr int kInt8MaxAbs = 127;     // symmetric range: -128 never occurs (AVX2's sign trick needs that)

// Per-channel scales (group == 0) or the group size along K.
constexpr bool int8_group_ok(int group) { return group == 0 || group == 32 || group == 64 || group == 128; }

// K rounded up to what the packing needs: a whole number of groups (per-channel: of 32).
constexpr int int8_k_pad(int k, int group) {
    const int unit = group == 0 ? kInt8SumBlock : group;
    return (k + unit - 1) / unit * unit;
}
constexpr int int8_n_pad(int n) { return (n + kInt8PanelCols - 1) / kInt8PanelCols * kInt8PanelCols; }
constexpr int int8_groups(int k_pad, int group) { return group == 0 ? 1 : k_pad / group; }

// A weight matrix W[n][k] (n output channels of k inputs) quantised to int8 and packed panel16x4.
struct Int8Weights {
    const int8_t* q = nullptr;      // int8_n_pad(n) · k_pad bytes, layout above
    const float* scale = nullptr;   // per-channel: [n_pad]; group-wise: [n_pad/16][k_pad/group][16]
    int32_t n = 0, k = 0;           // logical shape
    int32_t k_pad = 0;              // int8_k_pad(k, group)
    int32_t group = 0;              // 0: per-channel; else 32, 64 or 128
    size_t q_bytes() const { return static_cast<size_t>(int8_n_pad(n)) * k_pad; }
    size_t scale_count() const { return static_cast<size_t>(int8_n_pad(n)) * int8_groups(k_pad, group); }
    int groups() const { return int8_groups(k_pad, group); }
};

// Activation rows quantised per row (per token) or per block of 32 k, ready for any matrix with the
// same k. `block` is the caller's choice (set before quantize_rows_s8, which keeps it).
struct Int8Rows {
    int8_t* q = nullptr;        // [m][k_pad], zero past k; k_pad = int8_rows_k_pad(k)
    float* scale = nullptr;     // block 0: [m], x ≈ scale · q;  block 32: [m][k_pad / 32], x ≈ scale[b] · q
    int32_t* sum = nullptr;     // [m][k_pad / 32]: Σ q over each block of 32 k (the vpdpbusd offset term)
    int32_t m = 0, k = 0, k_pad = 0;
    int32_t block = 0;          // 0: one scale per row; kInt8ActBlock: one per 32 k
    int sum_blocks() const { return k_pad / kInt8SumBlock; }
    int scales_per_row() const { return block == 0 ? 1 : k_pad / kInt8ActBlock; }
};
constexpr bool int8_act_block_ok(int block) { return block == 0 || block == kInt8ActBlock; }

// The int32 accumulations of one output: per weight group (per-row activations), or per block of 32 k
// (per-block activations, whatever the weights' group). The _s32 kernels write this many per output.
inline int int8_product_groups(const Int8Rows& a, const Int8Weights& w) {
    return a.block == 0 ? w.groups() : w.k_pad / kInt8ActBlock;
}
// The weight scale group of accumulation b (per-block activations: the group holding block b).
inline int int8_weight_group_of(const Int8Rows& a, const Int8Weights& w, int b) {
    if (a.block == 0) return b;
    return w.group == 0 ? 0 : b * kInt8ActBlock / w.group;
}

// Activation rows are padded to a multiple of the largest group, so one quantised row serves every
// scheme; a kernel reads the first w.k_pad bytes of it.
constexpr int kInt8MaxGroup = 128;
constexpr int int8_rows_k_pad(int k) { return (k + kInt8MaxGroup - 1) / kInt8MaxGroup * kInt8MaxGroup; }

// Bytes an Int8Rows of m rows needs for its three arrays (each 64-byte aligned by the caller).
constexpr size_t int8_rows_q_bytes(int m, int k_pad) { return static_cast<size_t>(m) * k_pad; }
constexpr size_t int8_rows_sum_count(int m, int k_pad) { return static_cast<size_t>(m) * (k_pad / kInt8SumBlock); }

}  // namespace svla::kernels
