// svla kernels — causal prefill attention over blocks of query rows (attention_prefill_f32), written
// once over the fp32 vector traits (fp32_ymm.h, fp32_zmm.h, fp32_neon.h). Internal linkage, like
// fp32_loops.h.
//
// For one KV head, the rows of a tile are (token, query head) pairs, up to kAttnTileRows of them, so
// the GQA group's heads and a run of consecutive tokens share every K/V load. For each block of
// kAttnBlockKeys cached positions:
//   1. Kᵀ: the block's keys transposed to [head_dim][kAttnBlockKeys] (zero past the block's end),
//      so that q·Kᵀ is a GEMM whose columns are keys: S[r][c] += q_r[d] · Kᵀ[d][c] (broadcast q,
//      vector over keys; MR rows × kNV vectors of accumulators);
//   2. online softmax per row (Milakov & Gimelshein 2018; FlashAttention, Dao et al. 2022): the
//      row's running max m and sum l; the block's scores scaled, m' = max(m, max S), the output so
//      far and l multiplied by e^(m − m'), P = e^(S − m') on the positions the row may see (its
//      causal prefix), 0 after them;
//   3. O += P·V: broadcast P, vector over head dims (MR rows × kNV vectors of accumulators), the
//      output rows themselves the accumulators between blocks.
// After the last block each row is divided by its l. Blocks past a tile's last token's position are
// never visited; a block past one row's position adds zeros for it.
#pragma once

#include <cmath>
#include <cstddef>
#include <limits>

#include "kernels/kernels.h"
#include "kernels/simd/fp32_loops.h"

namespace svla::kernels {
namespace {

// The loops over a microkernel's rows and vectors are unrolled (#pragma GCC unroll) so that its
// accumulators live in registers (at -O2 GCC would otherwise keep the arrays on the stack).
//
// Microkernel shape: MR rows × kNV vectors of accumulators, plus MR broadcasts and one loaded vector,
// must fit the register file (AVX2: 3·4 + 3 + 1 = 16; AVX-512 and NEON: 6·4 + 6 + 1 = 31 of 32).
template <class V>
struct AttnShape {
    static constexpr int kMR = V::kRegisters >= 32 ? 6 : 3;
    static constexpr int kNV = 4;
    static constexpr int kCols = kNV * V::kW;  // keys per score microkernel (divides kAttnBlockKeys)
    static_assert(kAttnBlockKeys % kCols == 0, "a key block is whole score tiles");
};

// S[r][c0 + c] = q_r · Kᵀ[:, c0 + c] for MR rows and kCols keys; S rows are kAttnBlockKeys apart.
template <class V, int MR>
inline void scores_tile_v(float* s, const float* const* q, const float* kt, int head_dim) {
    using R = typename V::R;
    constexpr int W = V::kW, NV = AttnShape<V>::kNV;
    R acc[MR][NV];
    #pragma GCC unroll 8
    for (int r = 0; r < MR; r++)
        #pragma GCC unroll 8
        for (int j = 0; j < NV; j++) acc[r][j] = V::zero();
    for (int d = 0; d < head_dim; d++) {
        const float* kd = kt + static_cast<size_t>(d) * kAttnBlockKeys;
        R qb[MR];
        #pragma GCC unroll 8
        for (int r = 0; r < MR; r++) qb[r] = V::set1(q[r][d]);
        #pragma GCC unroll 8
        for (int j = 0; j < NV; j++) {
            const R kv = V::load(kd + j * W);
            #pragma GCC unroll 8
            for (int r = 0; r < MR; r++) acc[r][j] = V::fmadd(qb[r], kv, acc[r][j]);
        }
    }
    #pragma GCC unroll 8
    for (int r = 0; r < MR; r++)
        #pragma GCC unroll 8
        for (int j = 0; j < NV; j++) V::store(s + static_cast<size_t>(r) * kAttnBlockKeys + j * W, acc[r][j]);
}

// o_r[d0 .. d0 + ND·W) += Σ_{p < nb} P[r][p] · v_p[d0 ..] for MR rows (P rows kAttnBlockKeys apart).
// kTail: a single vector of which only the first `tail` lanes are real (head_dim's remainder).
template <class V, int MR, int ND, bool kTail>
inline void pv_tile_v(float* const* o, const float* p, const float* v, int kv_stride, int nb, int d0, int tail) {
    using R = typename V::R;
    constexpr int W = V::kW;
    R acc[MR][ND];
    #pragma GCC unroll 8
    for (int r = 0; r < MR; r++)
        #pragma GCC unroll 8
        for (int j = 0; j < ND; j++) acc[r][j] = kTail ? V::loadn(o[r] + d0, tail) : V::load(o[r] + d0 + j * W);
    for (int pp = 0; pp < nb; pp++) {
        R pb[MR];
        #pragma GCC unroll 8
        for (int r = 0; r < MR; r++) pb[r] = V::set1(p[static_cast<size_t>(r) * kAttnBlockKeys + pp]);
        const float* vp = v + static_cast<size_t>(pp) * kv_stride + d0;
        #pragma GCC unroll 8
        for (int j = 0; j < ND; j++) {
            const R vv = kTail ? V::loadn(vp, tail) : V::load(vp + j * W);
            #pragma GCC unroll 8
            for (int r = 0; r < MR; r++) acc[r][j] = V::fmadd(pb[r], vv, acc[r][j]);
        }
    }
    #pragma GCC unroll 8
    for (int r = 0; r < MR; r++)
        #pragma GCC unroll 8
        for (int j = 0; j < ND; j++) {
            if (kTail) V::storen(o[r] + d0, acc[r][j], tail);
            else V::store(o[r] + d0 + j * W, acc[r][j]);
        }
}

// All head dims of MR rows: chunks of kNV vectors, then single vectors, then the masked remainder.
template <class V, int MR>
inline void pv_rows_v(float* const* o, const float* p, const float* v, int kv_stride, int nb, int head_dim) {
    constexpr int W = V::kW, NV = AttnShape<V>::kNV;
    int d = 0;
    for (; d + NV * W <= head_dim; d += NV * W) pv_tile_v<V, MR, NV, false>(o, p, v, kv_stride, nb, d, 0);
    for (; d + W <= head_dim; d += W) pv_tile_v<V, MR, 1, false>(o, p, v, kv_stride, nb, d, 0);
    if (d < head_dim) pv_tile_v<V, MR, 1, true>(o, p, v, kv_stride, nb, d, head_dim - d);
}

// The online-softmax step of one row over a block: s holds its raw scores for the block's `valid`
// visible keys (≥ 1); afterwards s[0 .. nb) holds P (zeros past `valid`), *m and *l are updated and
// the row's output so far is rescaled.
template <class V>
inline void online_softmax_row_v(float* s, int valid, int nb, float scale, float* m, float* l, float* o, int head_dim) {
    using R = typename V::R;
    constexpr int W = V::kW;
    const R vs = V::set1(scale);
    R mx = V::set1(-std::numeric_limits<float>::infinity());
    int i = 0;
    for (; i + W <= valid; i += W) {
        const R x = V::mul(V::load(s + i), vs);
        V::store(s + i, x);
        mx = V::max(mx, x);
    }
    float block_max = V::hmax(mx);
    for (; i < valid; i++) {
        s[i] *= scale;
        block_max = s[i] > block_max ? s[i] : block_max;
    }
    const float m_new = block_max > *m ? block_max : *m;
    const float correction = std::exp(*m - m_new);  // 0 on the first block (m = −inf)
    const R vm = V::set1(m_new);
    R sum = V::zero();
    for (i = 0; i + W <= valid; i += W) {
        const R e = vexp<V>(V::sub(V::load(s + i), vm));
        V::store(s + i, e);
        sum = V::add(sum, e);
    }
    if (i < valid) {
        const R e = vexp<V>(V::sub(V::loadn(s + i, valid - i), vm));
        V::storen(s + i, e, valid - i);
        sum = V::add(sum, V::loadn(s + i, valid - i));  // only the real lanes
    }
    for (i = valid; i < nb; i++) s[i] = 0.0f;
    *l = *l * correction + V::hsum(sum);
    *m = m_new;
    if (correction != 1.0f) {
        const R c = V::set1(correction);
        for (i = 0; i + W <= head_dim; i += W) V::store(o + i, V::mul(V::load(o + i), c));
        if (i < head_dim) V::storen(o + i, V::mul(V::loadn(o + i, head_dim - i), c), head_dim - i);
    }
}

// Asks for rows b0 .. b0 + nb − 1 of the cache (head_dim floats each): the next block's K and V
// while this one is computed. The rows are kv_stride apart (all KV heads interleaved, 4 KiB at
// Emu3's shape), a stride the hardware prefetchers do not follow across pages.
inline void prefetch_rows(const float* base, int b0, int nb, int head_dim, int kv_stride) {
    for (int c = 0; c < nb; c++) {
        const char* row = reinterpret_cast<const char*>(base + static_cast<size_t>(b0 + c) * kv_stride);
        for (int off = 0; off < head_dim * static_cast<int>(sizeof(float)); off += 64) __builtin_prefetch(row + off);
    }
}

// Kᵀ[d][c] = k_{b0+c}[d] for c < nb, 0 for nb ≤ c < cols; while at it, asks for the next block's
// first n_next key rows (one row per row transposed, so the requests are spread out).
inline void transpose_keys(float* kt, const float* k, int b0, int nb, int cols, int head_dim, int kv_stride, int n_next) {
    for (int c = 0; c < n_next; c++) prefetch_rows(k, b0 + kAttnBlockKeys + c, 1, head_dim, kv_stride);
    // Eight keys at a time: each Kᵀ row gets eight consecutive floats per step (fewer, wider stores;
    // measured 1.3–1.7× faster for the whole kernel than one key at a time).
    int c = 0;
    for (; c + 8 <= nb; c += 8) {
        const float* kr[8];
#pragma GCC unroll 8
        for (int i = 0; i < 8; i++) kr[i] = k + static_cast<size_t>(b0 + c + i) * kv_stride;
        for (int d = 0; d < head_dim; d++) {
            float* row = kt + static_cast<size_t>(d) * kAttnBlockKeys + c;
#pragma GCC unroll 8
            for (int i = 0; i < 8; i++) row[i] = kr[i][d];
        }
    }
    for (; c < nb; c++) {
        const float* kp = k + static_cast<size_t>(b0 + c) * kv_stride;
        for (int d = 0; d < head_dim; d++) kt[static_cast<size_t>(d) * kAttnBlockKeys + c] = kp[d];
    }
    for (int d = 0; d < head_dim; d++)
        for (int c = nb; c < cols; c++) kt[static_cast<size_t>(d) * kAttnBlockKeys + c] = 0.0f;
}

template <class V>
void attention_prefill_v(float* out, int ldo, const float* q, int ldq, int m, int n_q, const float* k, const float* v,
                         int pos0, int head_dim, int kv_stride, float scale, float* scratch) {
    constexpr int MR = AttnShape<V>::kMR, kCols = AttnShape<V>::kCols;
    const int tile_tokens = n_q >= kAttnTileRows ? 1 : kAttnTileRows / n_q;
    float* kt = scratch;                                                  // [head_dim][kAttnBlockKeys]
    float* s = kt + static_cast<size_t>(head_dim) * kAttnBlockKeys;       // [rows][kAttnBlockKeys]
    float* row_max = s + static_cast<size_t>(kAttnTileRows) * kAttnBlockKeys;
    float* row_sum = row_max + kAttnTileRows;
    const float* qr[kAttnTileRows];
    float* orow[kAttnTileRows];
    for (int t0 = 0; t0 < m; t0 += tile_tokens) {
        const int t1 = t0 + tile_tokens < m ? t0 + tile_tokens : m;
        const int rows = (t1 - t0) * n_q;
        for (int r = 0; r < rows; r++) {
            const int t = t0 + r / n_q, h = r % n_q;
            qr[r] = q + static_cast<size_t>(t) * ldq + static_cast<size_t>(h) * head_dim;
            orow[r] = out + static_cast<size_t>(t) * ldo + static_cast<size_t>(h) * head_dim;
            for (int d = 0; d < head_dim; d++) orow[r][d] = 0.0f;
            row_max[r] = -std::numeric_limits<float>::infinity();
            row_sum[r] = 0.0f;
        }
        const int n_keys = pos0 + t1;  // the tile's last token sees positions 0 .. n_keys − 1
        for (int b0 = 0; b0 < n_keys; b0 += kAttnBlockKeys) {
            const int nb = n_keys - b0 < kAttnBlockKeys ? n_keys - b0 : kAttnBlockKeys;
            const int cols = (nb + kCols - 1) / kCols * kCols;
            if (b0 == 0) prefetch_rows(v, 0, nb, head_dim, kv_stride);
            const int next = b0 + kAttnBlockKeys;
            const int n_next = next >= n_keys ? 0 : n_keys - next < kAttnBlockKeys ? n_keys - next : kAttnBlockKeys;
            transpose_keys(kt, k, b0, nb, cols, head_dim, kv_stride, n_next);
            int r = 0;
            for (; r + MR <= rows; r += MR)
                for (int c = 0; c < cols; c += kCols) scores_tile_v<V, MR>(s + static_cast<size_t>(r) * kAttnBlockKeys + c, qr + r, kt + c, head_dim);
            for (; r < rows; r++)
                for (int c = 0; c < cols; c += kCols) scores_tile_v<V, 1>(s + static_cast<size_t>(r) * kAttnBlockKeys + c, qr + r, kt + c, head_dim);
            for (r = 0; r < rows; r++) {
                if (r < n_next) prefetch_rows(v, next + r, 1, head_dim, kv_stride);  // the next block's values
                float* sr = s + static_cast<size_t>(r) * kAttnBlockKeys;
                const int visible = pos0 + t0 + r / n_q + 1 - b0;  // keys of this block the row may see
                if (visible <= 0) {
                    for (int i = 0; i < nb; i++) sr[i] = 0.0f;
                    continue;
                }
                online_softmax_row_v<V>(sr, visible < nb ? visible : nb, nb, scale, &row_max[r], &row_sum[r], orow[r], head_dim);
            }
            const float* vb = v + static_cast<size_t>(b0) * kv_stride;
            for (r = 0; r + MR <= rows; r += MR) pv_rows_v<V, MR>(orow + r, s + static_cast<size_t>(r) * kAttnBlockKeys, vb, kv_stride, nb, head_dim);
            for (; r < rows; r++) pv_rows_v<V, 1>(orow + r, s + static_cast<size_t>(r) * kAttnBlockKeys, vb, kv_stride, nb, head_dim);
        }
        for (int r = 0; r < rows; r++) {
            using R = typename V::R;
            constexpr int W = V::kW;
            const R inv = V::set1(1.0f / row_sum[r]);
            int d = 0;
            for (; d + W <= head_dim; d += W) V::store(orow[r] + d, V::mul(V::load(orow[r] + d), inv));
            if (d < head_dim) V::storen(orow[r] + d, V::mul(V::loadn(orow[r] + d, head_dim - d), inv), head_dim - d);
        }
    }
}

template <class V>
void install_attention_v(Table* t) {
    t->attention_prefill_f32 = attention_prefill_v<V>;
}

}  // namespace
}  // namespace svla::kernels
