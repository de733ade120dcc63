// quant/: scheme names, shapes, weight quantisation (per-channel and group-wise), exact packing of
// already-quantised values, GGUF Q8_0 import without re-quantisation, fp16 decoding, activation
// buffers, and the accuracy metrics.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "kernels/kernels.h"
#include "kernels/ref/int8_ref.h"
#include "quant/accuracy.h"
#include "quant/int8.h"

namespace svla::quant {
namespace {

using kernels::Int8Weights;

TEST(Scheme, NamesRoundTripAndUnknownNamesListTheChoices) {
    for (int i = 0; i < kSchemeCount; i++) {
        const Scheme s = static_cast<Scheme>(i);
        auto p = parse_scheme(scheme_name(s));
        ASSERT_TRUE(p.ok());
        EXPECT_EQ(*p, s);
    }
    EXPECT_EQ(scheme_group(Scheme::kInt8), 0);
    EXPECT_EQ(scheme_group(Scheme::kInt8G64), 64);
    auto bad = parse_scheme("int4");
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(std::strstr(bad.message(), "int8-g128"), nullptr) << bad.message();
    EXPECT_FALSE(scheme_for_group(48).ok());
}

TEST(Int8Shape, PadsKToGroupsAndNToPanels) {
    auto s = int8_shape(17, 100, 0);
    ASSERT_TRUE(s.ok());
    EXPECT_EQ(s->k_pad, 128);
    EXPECT_EQ(s->q_bytes, 32u * 128);
    EXPECT_EQ(s->scale_count, 32u);
    auto g = int8_shape(17, 100, 64);
    ASSERT_TRUE(g.ok());
    EXPECT_EQ(g->k_pad, 128);
    EXPECT_EQ(g->scale_count, 32u * 2);
    EXPECT_FALSE(int8_shape(0, 10, 0).ok());
    EXPECT_FALSE(int8_shape(10, 10, 16).ok());
    EXPECT_EQ(int8_shape(10, 200000, 0).status().code(), ErrorCode::kUnsupported);
}

struct Packed {
    Int8Shape shape;
    std::vector<int8_t> q;
    std::vector<float> s;
    Int8Weights w;
};

Packed quantize(const std::vector<float>& w, int n, int k, int group) {
    Packed p;
    p.shape = *int8_shape(n, k, group);
    p.q.resize(p.shape.q_bytes);
    p.s.resize(p.shape.scale_count);
    Status st = quantize_weights(w.data(), p.shape, p.q.data(), p.s.data(), &p.w);
    EXPECT_TRUE(st.ok()) << st.message();
    return p;
}

TEST(QuantizeWeights, PerChannelErrorIsAtMostHalfAStep) {
    std::mt19937 rng(1);
    std::normal_distribution<float> nd;
    const int n = 37, k = 91;
    std::vector<float> w(static_cast<size_t>(n) * k);
    for (float& v : w) v = nd(rng);
    for (int j = 0; j < k; j++) w[static_cast<size_t>(3) * k + j] = 0.0f;  // an all-zero channel
    Packed p = quantize(w, n, k, 0);
    std::vector<float> back(w.size());
    dequantize_weights(p.w, back.data());
    for (int j = 0; j < n; j++) {
        float amax = 0;
        int qmax = 0;
        for (int kk = 0; kk < k; kk++) {
            amax = std::max(amax, std::fabs(w[static_cast<size_t>(j) * k + kk]));
            qmax = std::max(qmax, std::abs(static_cast<int>(kernels::ref::int8_weight_at(p.w, j, kk))));
        }
        const float step = amax / 127.0f;
        EXPECT_FLOAT_EQ(p.w.scale[j], step);
        if (amax > 0) {
            EXPECT_EQ(qmax, 127) << "the largest weight of a channel maps to ±127";
        }
        for (int kk = 0; kk < k; kk++)
            ASSERT_LE(std::fabs(back[static_cast<size_t>(j) * k + kk] - w[static_cast<size_t>(j) * k + kk]), 0.5f * step * 1.0001f);
    }
    // Padding is zero: channels n..n_pad and k..k_pad.
    for (int j = 0; j < kernels::int8_n_pad(n); j++)
        for (int kk = 0; kk < p.w.k_pad; kk++)
            if (j >= n || kk >= k) {
                ASSERT_EQ(kernels::ref::int8_weight_at(p.w, j, kk), 0);
            }
}

TEST(QuantizeWeights, GroupsKeepAnOutlierToItsOwnGroup) {
    const int n = 2, k = 256;
    std::vector<float> w(static_cast<size_t>(n) * k, 0.01f);
    w[5] = 100.0f;  // channel 0, group 0
    Packed g = quantize(w, n, k, 64);
    Packed c = quantize(w, n, k, 0);
    std::vector<float> bg(w.size()), bc(w.size());
    dequantize_weights(g.w, bg.data());
    dequantize_weights(c.w, bc.data());
    // Per-channel: the outlier's scale (100/127 ≈ 0.79) rounds every 0.01 of channel 0 to zero.
    EXPECT_EQ(bc[200], 0.0f);
    // Group-wise: only group 0 of channel 0 loses them; groups 1..3 keep 0.01 exactly enough.
    EXPECT_NEAR(bg[200], 0.01f, 1e-6f);
    EXPECT_NEAR(bg[k + 10], 0.01f, 1e-6f);
}

TEST(QuantizeWeights, RefusesNonFiniteWeights) {
    std::vector<float> w(64, 1.0f);
    w[9] = std::numeric_limits<float>::quiet_NaN();
    auto shape = *int8_shape(2, 32, 0);
    std::vector<int8_t> q(shape.q_bytes);
    std::vector<float> s(shape.scale_count);
    Int8Weights out;
    Status st = quantize_weights(w.data(), shape, q.data(), s.data(), &out);
    EXPECT_EQ(st.code(), ErrorCode::kCorrupt);
    EXPECT_NE(std::strstr(st.message(), "[0][9]"), nullptr) << st.message();
}

TEST(PackInt8, KeepsEveryValueAndRefusesMinus128) {
    const int n = 20, k = 70, group = 32, groups = 3;
    std::mt19937 rng(2);
    std::vector<int8_t> v(static_cast<size_t>(n) * k);
    for (int8_t& x : v) x = static_cast<int8_t>(static_cast<int>(rng() % 255) - 127);
    std::vector<float> sc(static_cast<size_t>(n) * groups);
    for (float& x : sc) x = 0.001f * static_cast<float>(rng() % 1000 + 1);
    auto shape = *int8_shape(n, k, group);
    std::vector<int8_t> q(shape.q_bytes);
    std::vector<float> s(shape.scale_count);
    Int8Weights w;
    ASSERT_TRUE(pack_int8(v.data(), sc.data(), shape, q.data(), s.data(), &w).ok());
    for (int j = 0; j < n; j++) {
        for (int kk = 0; kk < k; kk++) ASSERT_EQ(kernels::ref::int8_weight_at(w, j, kk), v[static_cast<size_t>(j) * k + kk]);
        for (int g = 0; g < groups; g++) ASSERT_EQ(kernels::ref::int8_scale_at(w, j, g), sc[static_cast<size_t>(j) * groups + g]);
    }
    v[77] = -128;
    Status st = pack_int8(v.data(), sc.data(), shape, q.data(), s.data(), &w);
    EXPECT_EQ(st.code(), ErrorCode::kUnsupported);
    EXPECT_NE(std::strstr(st.message(), "-128"), nullptr);
}

// fp16 → fp32 for all 65,536 bit patterns against the formula (−1)^s · 2^(e−15) · (1 + m/1024),
// subnormals 2^−14 · m/1024.
TEST(Fp16, EveryBitPatternDecodesExactly) {
    for (uint32_t h = 0; h < 65536; h++) {
        const uint32_t s = h >> 15, e = (h >> 10) & 31, m = h & 1023;
        const float got = fp16_to_fp32(static_cast<uint16_t>(h));
        if (e == 31) {
            if (m == 0) ASSERT_TRUE(std::isinf(got) && std::signbit(got) == (s != 0));
            else ASSERT_TRUE(std::isnan(got));
            continue;
        }
        const double mag = e == 0 ? std::ldexp(static_cast<double>(m), -24) : std::ldexp(1.0 + m / 1024.0, static_cast<int>(e) - 15);
        const float want = static_cast<float>(s ? -mag : mag);
        ASSERT_EQ(std::memcmp(&got, &want, 4), 0) << "h=" << h;
    }
}

// Q8_0 blocks the way ggml's quantize_row_q8_0_ref makes them: d = amax / 127 stored as fp16,
// q = roundf(x / d).
uint16_t to_f16(float f) {  // round-to-nearest-even for normal values (enough for the scales here)
    uint32_t b;
    std::memcpy(&b, &f, 4);
    const uint32_t sign = (b >> 16) & 0x8000;
    int e = static_cast<int>((b >> 23) & 0xFF) - 127 + 15;
    uint32_t m = b & 0x7FFFFF;
    uint32_t r = m >> 13;
    const uint32_t rest = m & 0x1FFF;
    if (rest > 0x1000 || (rest == 0x1000 && (r & 1))) r++;
    if (r == 0x400) {
        r = 0;
        e++;
    }
    return static_cast<uint16_t>(sign | static_cast<uint32_t>(e) << 10 | r);
}

TEST(ImportQ8_0, KeepsValuesAndScalesExactly) {
    const int n = 19, k = 96;
    std::mt19937 rng(3);
    std::normal_distribution<float> nd;
    std::vector<BlockQ8_0> blocks(static_cast<size_t>(n) * (k / 32));
    for (BlockQ8_0& b : blocks) {
        float x[32], amax = 0;
        for (float& v : x) amax = std::max(amax, std::fabs(v = nd(rng)));
        b.d = to_f16(amax / 127.0f);
        const float d = fp16_to_fp32(b.d);
        for (int i = 0; i < 32; i++) b.qs[i] = static_cast<int8_t>(std::max(-127.0f, std::min(127.0f, std::round(x[i] / d))));
    }
    auto shape = *int8_shape(n, k, 32);
    std::vector<int8_t> q(shape.q_bytes);
    std::vector<float> s(shape.scale_count);
    Int8Weights w;
    ASSERT_TRUE(import_q8_0(blocks.data(), blocks.size(), shape, q.data(), s.data(), &w).ok());
    for (int j = 0; j < n; j++)
        for (int b = 0; b < k / 32; b++) {
            const BlockQ8_0& blk = blocks[static_cast<size_t>(j) * (k / 32) + b];
            ASSERT_EQ(kernels::ref::int8_scale_at(w, j, b), fp16_to_fp32(blk.d));
            for (int i = 0; i < 32; i++) ASSERT_EQ(kernels::ref::int8_weight_at(w, j, b * 32 + i), blk.qs[i]);
        }
    // The int8 kernels then compute with exactly ggml's dequantised values: compare with an fp64
    // product over d · q.
    std::vector<float> x(k);
    for (float& v : x) v = nd(rng);
    std::vector<uint8_t> mem(int8_rows_bytes(1, k));
    kernels::Int8Rows rows = *bind_int8_rows(mem.data(), mem.size(), 1, k);
    kernels::active().quantize_rows_s8(&rows, x.data(), k, 1, k);
    std::vector<float> y(n);
    kernels::active().gemv_s8(y.data(), rows, w, 0, n);
    for (int j = 0; j < n; j++) {
        double want = 0;
        for (int b = 0; b < k / 32; b++)
            for (int i = 0; i < 32; i++) {
                const BlockQ8_0& blk = blocks[static_cast<size_t>(j) * (k / 32) + b];
                want += static_cast<double>(fp16_to_fp32(blk.d)) * blk.qs[i] * rows.scale[0] * rows.q[b * 32 + i];
            }
        ASSERT_NEAR(y[j], want, 1e-5 * (std::fabs(want) + 1)) << j;
    }
}

TEST(ImportQ8_0, RefusesWrongSizesMinus128AndBadScales) {
    auto shape = *int8_shape(2, 64, 32);
    std::vector<int8_t> q(shape.q_bytes);
    std::vector<float> s(shape.scale_count);
    Int8Weights w;
    std::vector<BlockQ8_0> blocks(4);
    for (BlockQ8_0& b : blocks) {
        b.d = 0x3C00;  // 1.0
        std::memset(b.qs, 1, 32);
    }
    EXPECT_EQ(import_q8_0(blocks.data(), 3, shape, q.data(), s.data(), &w).code(), ErrorCode::kCorrupt);
    blocks[2].qs[7] = -128;
    EXPECT_EQ(import_q8_0(blocks.data(), 4, shape, q.data(), s.data(), &w).code(), ErrorCode::kUnsupported);
    blocks[2].qs[7] = 0;
    blocks[1].d = 0x7E00;  // NaN
    EXPECT_EQ(import_q8_0(blocks.data(), 4, shape, q.data(), s.data(), &w).code(), ErrorCode::kCorrupt);
    auto g64 = *int8_shape(2, 64, 64);
    EXPECT_EQ(import_q8_0(blocks.data(), 4, g64, q.data(), s.data(), &w).code(), ErrorCode::kInvalidArgument);
}

TEST(Int8RowsMemory, IsAlignedAndRefusesTooLittle) {
    std::vector<uint8_t> mem(int8_rows_bytes(5, 300));
    auto r = bind_int8_rows(mem.data() + 3, mem.size() - 3, 5, 300);
    EXPECT_EQ(r.status().code(), ErrorCode::kOutOfMemory);
    auto ok = bind_int8_rows(mem.data(), mem.size(), 5, 300);
    ASSERT_TRUE(ok.ok());
    EXPECT_EQ(reinterpret_cast<uintptr_t>(ok->q) % 64, 0u);
    EXPECT_EQ(reinterpret_cast<uintptr_t>(ok->scale) % 64, 0u);
    EXPECT_EQ(reinterpret_cast<uintptr_t>(ok->sum) % 64, 0u);
    EXPECT_EQ(ok->k_pad, 384);
    EXPECT_LE(reinterpret_cast<uint8_t*>(ok->sum + 5 * 384 / 32), mem.data() + mem.size());
}

TEST(Accuracy, MetricsOnKnownValues) {
    const float p[2] = {0.0f, 0.0f}, q[2] = {std::log(3.0f), 0.0f};
    // KL([.5 .5] ‖ [.75 .25]) = .5 ln(2/3) + .5 ln 2.
    EXPECT_NEAR(kl_divergence_logits(p, q, 2), 0.5 * std::log(2.0 / 3.0) + 0.5 * std::log(2.0), 1e-7);
    EXPECT_EQ(kl_divergence_logits(q, q, 2), 0.0);
    // Shifting all logits changes no probability.
    const float r[3] = {1, 2, 3}, s[3] = {11, 12, 13};
    EXPECT_NEAR(kl_divergence_logits(r, s, 3), 0.0, 1e-12);
    LogitStats st;
    st.add(r, s, 3);   // same argmax, errors of 10
    const float t[3] = {3, 2, 1};
    st.add(r, t, 3);   // different argmax
    EXPECT_EQ(st.positions, 2);
    EXPECT_DOUBLE_EQ(st.top1_agreement(), 0.5);
    EXPECT_DOUBLE_EQ(st.max_abs_error, 10.0);
    EXPECT_DOUBLE_EQ(st.mean_abs_error(), (30.0 + 4.0) / 6);
    EXPECT_EQ(argmax(t, 3), 0);
    const float tie[3] = {5, 5, 1};
    EXPECT_EQ(argmax(tie, 3), 0) << "ties go to the first, like greedy decoding";
}

}  // namespace
}  // namespace svla::quant
