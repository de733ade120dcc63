// The fp32 kernels of every SIMD table this CPU and build have, against kernels/ref, on sizes that
// are not multiples of any vector width. The variants sum in a different order, fuse
// multiply-adds and use a polynomial exp, so they are held to stated tolerances:
//   sums (rmsnorm, matmul, attention scores): |Δ| ≤ 1e-5 · Σ|terms|
//   exp-based (softmax, silu·mul):            |Δ| ≤ 1e-6 + 2e-6 · |ref|
//   rope:                                     |Δ| ≤ 1e-6 · (|a| + |b|)
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "kernels/kernels.h"
#include "kernels/ref/fp32_ref.h"

namespace svla::kernels {
namespace {

std::vector<Isa> simd_isas() {
    std::vector<Isa> isas;
    for (int i = 1; i < static_cast<int>(Isa::kCount); i++)
        if (table_for(static_cast<Isa>(i))) isas.push_back(static_cast<Isa>(i));
    return isas;
}

std::vector<float> randn(size_t n, std::mt19937& rng, float sd = 1.0f) {
    std::normal_distribution<float> nd(0.0f, sd);
    std::vector<float> v(n);
    for (float& x : v) x = nd(rng);
    return v;
}

class Fp32Variants : public ::testing::TestWithParam<Isa> {
protected:
    const Table& t() const { return *table_for(GetParam()); }
    std::mt19937 rng{11};
};

TEST_P(Fp32Variants, RmsNorm) {
    for (int n : {1, 7, 17, 64, 100, 4096, 4099}) {
        auto x = randn(n, rng, 3.0f), w = randn(n, rng);
        std::vector<float> a(n + 1, 9.0f), b(n + 1, 9.0f);
        ref::rmsnorm_f32(a.data(), x.data(), w.data(), n, 1e-5f);
        t().rmsnorm_f32(b.data(), x.data(), w.data(), n, 1e-5f);
        for (int i = 0; i < n; i++) ASSERT_NEAR(a[i], b[i], 1e-5f * std::fabs(a[i]) + 1e-7f) << "n" << n << " i" << i;
        EXPECT_EQ(b[n], 9.0f) << "wrote past n";
    }
}

TEST_P(Fp32Variants, Softmax) {
    for (int n : {1, 3, 16, 17, 100, 1000, 1027}) {
        auto x = randn(n, rng, 8.0f);
        if (n > 2) x[1] = -200.0f;  // far below the max: exp underflows
        auto a = x, b = x;
        ref::softmax_f32(a.data(), n);
        t().softmax_f32(b.data(), n);
        double sum = 0;
        for (int i = 0; i < n; i++) {
            ASSERT_NEAR(a[i], b[i], 1e-6f + 2e-6f * a[i]) << "n" << n << " i" << i;
            sum += b[i];
        }
        EXPECT_NEAR(sum, 1.0, 1e-5);
    }
}

TEST_P(Fp32Variants, SiluMul) {
    for (int n : {1, 5, 8, 33, 14336, 14339}) {
        auto g = randn(n, rng, 4.0f), u = randn(n, rng);
        if (n > 4) {
            g[0] = 95.0f;   // exp(−g) underflows
            g[1] = -95.0f;  // exp(−g) overflows: silu → −0
            g[2] = 0.0f;
        }
        std::vector<float> a(n), b(n);
        ref::silu_mul_f32(a.data(), g.data(), u.data(), n);
        t().silu_mul_f32(b.data(), g.data(), u.data(), n);
        for (int i = 0; i < n; i++) ASSERT_NEAR(a[i], b[i], 1e-6f + 2e-6f * std::fabs(a[i])) << "n" << n << " i" << i;
    }
}

TEST_P(Fp32Variants, RopeBothLayouts) {
    for (RopeLayout layout : {RopeLayout::kHalfSplit, RopeLayout::kInterleaved})
        for (int head_dim : {2, 6, 8, 20, 64, 128}) {
            const int heads = 3, half = head_dim / 2;
            std::vector<float> cs(half), sn(half);
            for (int i = 0; i < half; i++) {
                const float ang = 7.0f * std::pow(10000.0f, -2.0f * i / head_dim);
                cs[i] = std::cos(ang);
                sn[i] = std::sin(ang);
            }
            auto x = randn(static_cast<size_t>(heads) * head_dim, rng);
            auto a = x, b = x;
            ref::rope_f32(a.data(), heads, head_dim, cs.data(), sn.data(), layout);
            t().rope_f32(b.data(), heads, head_dim, cs.data(), sn.data(), layout);
            for (size_t i = 0; i < a.size(); i++)
                ASSERT_NEAR(a[i], b[i], 2e-6f * (std::fabs(x[i]) + 1.0f)) << "hd" << head_dim << " i" << i;
        }
}

TEST_P(Fp32Variants, AttentionAndGqa) {
    for (int head_dim : {8, 20, 128})
        for (int n_pos : {1, 5, 100, 333})
            for (int n_q : {1, 2, 4, 5}) {
                const int kv_stride = head_dim * 3 + 1;  // K and V of several heads interleaved
                auto q = randn(static_cast<size_t>(n_q) * head_dim, rng);
                auto kv = randn(static_cast<size_t>(n_pos) * kv_stride + head_dim, rng);
                const float* k = kv.data();
                const float* v = kv.data() + head_dim;
                const float scale = 1.0f / std::sqrt(static_cast<float>(head_dim));
                std::vector<float> a(static_cast<size_t>(n_q) * head_dim), b(a.size()), c(a.size());
                std::vector<float> sa(static_cast<size_t>(n_q) * n_pos), sb(sa.size());
                ref::attention_gqa_f32(a.data(), q.data(), n_q, k, v, n_pos, head_dim, kv_stride, scale, sa.data());
                t().attention_gqa_f32(b.data(), q.data(), n_q, k, v, n_pos, head_dim, kv_stride, scale, sb.data());
                for (int h = 0; h < n_q; h++)
                    t().attention_f32(c.data() + static_cast<size_t>(h) * head_dim, q.data() + static_cast<size_t>(h) * head_dim,
                                      k, v, n_pos, head_dim, kv_stride, scale, sb.data());
                for (size_t i = 0; i < a.size(); i++) {
                    ASSERT_NEAR(a[i], b[i], 2e-5f) << "gqa hd" << head_dim << " pos" << n_pos << " q" << n_q << " i" << i;
                    ASSERT_NEAR(a[i], c[i], 2e-5f) << "single hd" << head_dim << " pos" << n_pos << " i" << i;
                }
            }
}

// Blocked causal prefill attention against the reference (row by row): query tiles with ragged
// row counts (m · n_q not a multiple of the microkernel's rows), a batch that starts deep in the
// cache (pos0 > 0, blocks of keys every row sees) or at 0 (the causal edge inside a block), head
// sizes under, at and over a vector, tiles of several tokens (kAttnTileRows / n_q < m). The scores
// are sums of head_dim products and the softmax is online, so the outputs differ in rounding only.
TEST_P(Fp32Variants, AttentionPrefillMatchesRowByRow) {
    struct Case {
        int head_dim, n_q, m, pos0;
    };
    const Case cases[] = {{8, 1, 1, 0},    {8, 2, 13, 0},   {16, 2, 64, 0},   {16, 2, 64, 130}, {20, 5, 7, 3},
                          {20, 3, 70, 61}, {128, 4, 33, 0}, {128, 4, 70, 129}, {36, 1, 300, 5}, {128, 1, 1, 200}};
    for (const Case& c : cases) {
        const int n_pos = c.pos0 + c.m, kv_stride = c.head_dim * 3 + 1;  // K and V of several heads interleaved
        const int ldq = c.n_q * c.head_dim + 5, ldo = ldq + 3;
        auto q = randn(static_cast<size_t>(c.m) * ldq, rng);
        auto kv = randn(static_cast<size_t>(n_pos) * kv_stride + c.head_dim, rng);
        const float* k = kv.data();
        const float* v = kv.data() + c.head_dim;
        const float scale = 1.0f / std::sqrt(static_cast<float>(c.head_dim));
        std::vector<float> a(static_cast<size_t>(c.m) * ldo, 7.0f), b(a.size(), 7.0f);
        std::vector<float> scratch(static_cast<size_t>(attention_prefill_scratch_floats(c.n_q, c.head_dim, n_pos)));
        ref::attention_prefill_f32(a.data(), ldo, q.data(), ldq, c.m, c.n_q, k, v, c.pos0, c.head_dim, kv_stride, scale, scratch.data());
        t().attention_prefill_f32(b.data(), ldo, q.data(), ldq, c.m, c.n_q, k, v, c.pos0, c.head_dim, kv_stride, scale, scratch.data());
        for (int tok = 0; tok < c.m; tok++)
            for (int i = 0; i < ldo; i++) {
                const size_t at = static_cast<size_t>(tok) * ldo + i;
                if (i >= c.n_q * c.head_dim) {
                    ASSERT_EQ(b[at], 7.0f) << "wrote outside the heads";
                    continue;
                }
                ASSERT_NEAR(a[at], b[at], 2e-5f) << "hd" << c.head_dim << " q" << c.n_q << " m" << c.m << " pos0 " << c.pos0 << " t" << tok
                                                 << " i" << i;
            }
        // Row by row through the table's own decode kernel: the same contract.
        std::vector<float> one(static_cast<size_t>(c.n_q) * c.head_dim), sc(static_cast<size_t>(c.n_q) * n_pos);
        const int tok = c.m - 1;
        t().attention_gqa_f32(one.data(), q.data() + static_cast<size_t>(tok) * ldq, c.n_q, k, v, c.pos0 + tok + 1, c.head_dim, kv_stride,
                              scale, sc.data());
        for (size_t i = 0; i < one.size(); i++) ASSERT_NEAR(one[i], b[static_cast<size_t>(tok) * ldo + i], 2e-5f);
    }
}

TEST_P(Fp32Variants, MatmulOnAColumnRange) {
    for (int m : {1, 2, 3, 4, 7})
        for (int k : {1, 5, 16, 64, 100, 172})
            for (int n : {1, 3, 4, 9, 33}) {
                auto x = randn(static_cast<size_t>(m) * k, rng), w = randn(static_cast<size_t>(n) * k, rng);
                const int ldy = n + 2, n0 = n > 4 ? 1 : 0, n1 = n;
                std::vector<float> a(static_cast<size_t>(m) * ldy, 5.0f), b(a.size(), 5.0f);
                ref::matmul_f32(a.data(), ldy, x.data(), w.data(), m, k, n0, n1);
                t().matmul_f32(b.data(), ldy, x.data(), w.data(), m, k, n0, n1);
                for (int i = 0; i < m; i++)
                    for (int j = 0; j < ldy; j++) {
                        const size_t at = static_cast<size_t>(i) * ldy + j;
                        if (j < n0 || j >= n1) {
                            ASSERT_EQ(b[at], 5.0f) << "wrote outside [n0, n1)";
                            continue;
                        }
                        float mag = 0;
                        for (int kk = 0; kk < k; kk++) mag += std::fabs(x[static_cast<size_t>(i) * k + kk] * w[static_cast<size_t>(j) * k + kk]);
                        ASSERT_NEAR(a[at], b[at], 1e-5f * mag + 1e-7f) << "m" << m << " k" << k << " n" << n << " i" << i << " j" << j;
                    }
            }
}

// The thread pool and the decoder's output mask compute column ranges separately: every output
// must have the same bits whichever range it is computed in.
TEST_P(Fp32Variants, MatmulOutputsDoNotDependOnTheColumnRange) {
    const int k = 173, n = 41;
    for (int m : {1, 2, 5}) {
        auto x = randn(static_cast<size_t>(m) * k, rng), w = randn(static_cast<size_t>(n) * k, rng);
        std::vector<float> whole(static_cast<size_t>(m) * n), parts(whole.size());
        t().matmul_f32(whole.data(), n, x.data(), w.data(), m, k, 0, n);
        for (int n0 = 0; n0 < n; n0 += 3) t().matmul_f32(parts.data(), n, x.data(), w.data(), m, k, n0, std::min(n, n0 + 3));
        EXPECT_EQ(whole, parts) << "m" << m;
    }
}

std::string isa_param_name(const ::testing::TestParamInfo<Isa>& info) { return isa_name(info.param); }
INSTANTIATE_TEST_SUITE_P(AllSimd, Fp32Variants, ::testing::ValuesIn(simd_isas()), isa_param_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(Fp32Variants);

}  // namespace
}  // namespace svla::kernels
