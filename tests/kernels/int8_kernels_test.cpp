// The int8 kernels of every ISA this CPU and build have, against the scalar reference:
//  * activation quantisation: identical bytes, scales and sums;
//  * GEMV and GEMM int32 accumulators: identical bit for bit, per group, over random shapes whose
//    K and N are not multiples of any vector width (and M not of any tile height);
//  * after scaling: within 1e-6 of the largest |y| of the case (stated tolerance; in practice the
//    variants apply the epilogue in the reference's order and agree exactly);
//  * splitting the columns at panel boundaries (as the thread pool does) changes nothing;
//  * all of it with activations quantised per row and per block of 32 k (ggml Q8_0-style), with
//    every weight scheme.
// The reference itself is checked against a direct sum over the unpacked matrix.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "kernels/kernels.h"
#include "kernels/ref/int8_ref.h"
#include "quant/int8.h"

namespace svla::kernels {
namespace {

struct Case {
    int m, k, n, group;
    int block = 0;  // activations: 0 one scale per row, kInt8ActBlock one per 32 k
};

std::string name_of(const Case& c) {
    return "m" + std::to_string(c.m) + " k" + std::to_string(c.k) + " n" + std::to_string(c.n) + " g" + std::to_string(c.group) +
           " a" + std::to_string(c.block);
}

// One quantised problem: W (packed), A (rows), with their storage.
struct Problem {
    Case c;
    std::vector<float> wf, xf;
    std::vector<int8_t> wq;
    std::vector<float> ws;
    Int8Weights w;
    std::vector<uint8_t> rows_mem;
    Int8Rows a;
};

Problem make_problem(const Case& c, std::mt19937& rng) {
    Problem p;
    p.c = c;
    std::normal_distribution<float> nd(0.0f, 1.0f);
    p.wf.resize(static_cast<size_t>(c.n) * c.k);
    for (float& v : p.wf) v = nd(rng);
    // A few outliers, so scales differ from channel to channel.
    for (int i = 0; i < c.n; i += 7) p.wf[static_cast<size_t>(i) * c.k + (i % c.k)] *= 9.0f;
    p.xf.resize(static_cast<size_t>(c.m) * c.k);
    for (float& v : p.xf) v = nd(rng) * 3.0f;
    auto shape = quant::int8_shape(c.n, c.k, c.group);
    EXPECT_TRUE(shape.ok()) << shape.message();
    p.wq.resize(shape->q_bytes);
    p.ws.resize(shape->scale_count);
    EXPECT_TRUE(quant::quantize_weights(p.wf.data(), *shape, p.wq.data(), p.ws.data(), &p.w).ok());
    p.rows_mem.resize(quant::int8_rows_bytes(c.m, c.k));
    auto rows = quant::bind_int8_rows(p.rows_mem.data(), p.rows_mem.size(), c.m, c.k, c.block);
    EXPECT_TRUE(rows.ok()) << rows.message();
    p.a = *rows;
    ref::quantize_rows_s8(&p.a, p.xf.data(), c.k, c.m, c.k);
    return p;
}

std::vector<Case> random_cases(std::mt19937& rng, int count) {
    const int ms[] = {1, 2, 3, 5, 6, 7, 9, 13};
    const int ks[] = {1, 3, 4, 5, 31, 33, 64, 100, 172, 257, 640, 1000, 2100};
    const int ns[] = {1, 7, 15, 16, 17, 33, 48, 63, 64, 65, 100, 129, 257};
    const int groups[] = {0, 32, 64, 128};
    std::vector<Case> cases;
    for (int i = 0; i < count; i++) {
        Case c{ms[rng() % 8], ks[rng() % 13], ns[rng() % 13], groups[i % 4]};
        cases.push_back(c);
    }
    cases.push_back({13, 2100, 100, 0});  // GEMM with K blocks and a partial last strip
    cases.push_back({6, 4096, 64, 0});
    cases.push_back({7, 1024, 65, 128});
    return cases;
}

// The cases, then each again with per-block activation scales.
std::vector<Case> with_blocks(std::vector<Case> cases) {
    const size_t n = cases.size();
    for (size_t i = 0; i < n; i++) {
        Case c = cases[i];
        c.block = kInt8ActBlock;
        cases.push_back(c);
    }
    return cases;
}

std::vector<Isa> simd_isas() {
    std::vector<Isa> isas;
    for (int i = 1; i < static_cast<int>(Isa::kCount); i++)
        if (table_for(static_cast<Isa>(i))) isas.push_back(static_cast<Isa>(i));
    return isas;
}

TEST(Int8Ref, AccumulatorsAreTheDirectSumOverTheUnpackedMatrix) {
    std::mt19937 rng(1);
    for (const Case& c : random_cases(rng, 12)) {
        Problem p = make_problem(c, rng);
        const int groups = p.w.groups(), gk = c.group == 0 ? p.w.k_pad : c.group;
        std::vector<int32_t> acc(static_cast<size_t>(c.m) * c.n * groups);
        ref::gemm_s8_s32(acc.data(), p.a, p.w, 0, c.n);
        // Direct: requantise W row-major the way quantize_weights does, independently of the packing.
        for (int j = 0; j < c.n; j++)
            for (int g = 0; g < groups; g++) {
                const int k0 = g * gk, k1 = std::min(c.k, k0 + gk);
                float amax = 0;
                for (int k = k0; k < k1; k++) amax = std::max(amax, std::fabs(p.wf[static_cast<size_t>(j) * c.k + k]));
                for (int i = 0; i < c.m; i++) {
                    int32_t s = 0;
                    for (int k = k0; k < k1; k++) {
                        const float v = p.wf[static_cast<size_t>(j) * c.k + k] * (amax > 0 ? 127.0f / amax : 0.0f);
                        s += static_cast<int32_t>(std::nearbyint(v)) * p.a.q[static_cast<size_t>(i) * p.a.k_pad + k];
                    }
                    ASSERT_EQ(acc[(static_cast<size_t>(i) * c.n + j) * groups + g], s) << name_of(c) << " i" << i << " j" << j;
                }
            }
    }
}

// Per-block activations: each block of 32 k has its own scale (amax / 127 of that block), and the
// result is Σ_b acc_b · (w_scale · a_scale_b), checked against the dequantised values summed in double.
TEST(Int8Ref, BlockActivationsScaleEachBlockOfThirtyTwo) {
    std::mt19937 rng(11);
    for (int group : {0, 32, 128}) {
        Case c{3, 200, 40, group, kInt8ActBlock};
        Problem p = make_problem(c, rng);
        ASSERT_EQ(p.a.block, kInt8ActBlock);
        ASSERT_EQ(p.a.scales_per_row(), p.a.k_pad / 32);
        for (int i = 0; i < c.m; i++)
            for (int b = 0; b < p.a.scales_per_row(); b++) {
                float amax = 0;
                for (int k = b * 32; k < std::min(c.k, b * 32 + 32); k++) amax = std::max(amax, std::fabs(p.xf[static_cast<size_t>(i) * c.k + k]));
                ASSERT_EQ(p.a.scale[static_cast<size_t>(i) * p.a.scales_per_row() + b], amax / 127.0f) << "row " << i << " block " << b;
            }
        std::vector<float> y(static_cast<size_t>(c.m) * c.n), wd(static_cast<size_t>(c.n) * c.k);
        quant::dequantize_weights(p.w, wd.data());
        ref::gemm_s8(y.data(), c.n, p.a, p.w, 0, c.n);
        for (int i = 0; i < c.m; i++)
            for (int j = 0; j < c.n; j++) {
                double s = 0, mag = 0;
                for (int k = 0; k < c.k; k++) {
                    const double a = p.a.scale[static_cast<size_t>(i) * p.a.scales_per_row() + k / 32] *
                                     static_cast<double>(p.a.q[static_cast<size_t>(i) * p.a.k_pad + k]);
                    s += a * wd[static_cast<size_t>(j) * c.k + k];
                    mag += std::fabs(a * wd[static_cast<size_t>(j) * c.k + k]);
                }
                ASSERT_NEAR(s, y[static_cast<size_t>(i) * c.n + j], 1e-5 * mag) << "g" << group << " i" << i << " j" << j;
            }
    }
}

// A row whose magnitude varies along k (an outlier block): per-block scales keep the small blocks'
// resolution, so the product is closer to fp32 than with one scale per row.
TEST(Int8Ref, BlockActivationsAreCloserThanPerRowOnAnUnevenRow) {
    std::mt19937 rng(12);
    double err[2] = {0, 0};
    for (int block : {0, kInt8ActBlock}) {
        Case c{2, 256, 64, 0, block};
        std::mt19937 same(13);
        Problem p = make_problem(c, same);
        for (int i = 0; i < c.m; i++)
            for (int k = 0; k < 32; k++) p.xf[static_cast<size_t>(i) * c.k + k] *= 40.0f;
        ref::quantize_rows_s8(&p.a, p.xf.data(), c.k, c.m, c.k);
        std::vector<float> y(static_cast<size_t>(c.m) * c.n), wd(static_cast<size_t>(c.n) * c.k);
        quant::dequantize_weights(p.w, wd.data());
        ref::gemm_s8(y.data(), c.n, p.a, p.w, 0, c.n);
        for (int i = 0; i < c.m; i++)
            for (int j = 0; j < c.n; j++) {
                double s = 0;
                for (int k = 0; k < c.k; k++) s += static_cast<double>(p.xf[static_cast<size_t>(i) * c.k + k]) * wd[static_cast<size_t>(j) * c.k + k];
                err[block != 0] += std::fabs(s - y[static_cast<size_t>(i) * c.n + j]);
            }
    }
    (void)rng;
    EXPECT_LT(err[1], 0.5 * err[0]) << "per-block " << err[1] << " vs per-row " << err[0];
}

TEST(Int8Ref, ResultIsCloseToTheFp32Product) {
    std::mt19937 rng(2);
    const Case c{3, 640, 100, 0};
    Problem p = make_problem(c, rng);
    std::vector<float> y(static_cast<size_t>(c.m) * c.n);
    ref::gemm_s8(y.data(), c.n, p.a, p.w, 0, c.n);
    double err = 0, mag = 0;
    for (int i = 0; i < c.m; i++)
        for (int j = 0; j < c.n; j++) {
            double s = 0;
            for (int k = 0; k < c.k; k++) s += static_cast<double>(p.xf[static_cast<size_t>(i) * c.k + k]) * p.wf[static_cast<size_t>(j) * c.k + k];
            err = std::max(err, std::fabs(s - y[static_cast<size_t>(i) * c.n + j]));
            mag = std::max(mag, std::fabs(s));
        }
    EXPECT_LT(err / mag, 0.03) << "int8 product too far from fp32";
}

class Int8Variants : public ::testing::TestWithParam<Isa> {};

TEST_P(Int8Variants, QuantizeRowsMatchesTheReferenceExactly) {
    const Table* t = table_for(GetParam());
    std::mt19937 rng(3);
    for (int block : {0, kInt8ActBlock})
    for (int k : {1, 5, 16, 17, 31, 33, 100, 128, 129, 1000, 4096}) {
        const int m = 1 + static_cast<int>(rng() % 5);
        std::vector<float> x(static_cast<size_t>(m) * (k + 3));
        std::normal_distribution<float> nd(0.0f, 2.0f);
        for (float& v : x) v = nd(rng);
        if (k > 3) x[2] = 0.0f;  // a zero, and for one row all zeros
        std::vector<uint8_t> ma(quant::int8_rows_bytes(m, k)), mb(quant::int8_rows_bytes(m, k));
        Int8Rows ra = *quant::bind_int8_rows(ma.data(), ma.size(), m, k, block);
        Int8Rows rb = *quant::bind_int8_rows(mb.data(), mb.size(), m, k, block);
        if (m > 1) std::fill(x.begin() + (k + 3), x.begin() + (k + 3) + k, 0.0f);  // row 1 all zero
        ref::quantize_rows_s8(&ra, x.data(), k + 3, m, k);
        t->quantize_rows_s8(&rb, x.data(), k + 3, m, k);
        ASSERT_EQ(rb.m, m);
        ASSERT_EQ(rb.k_pad, ra.k_pad);
        ASSERT_EQ(rb.block, block);
        EXPECT_EQ(0, std::memcmp(ra.q, rb.q, int8_rows_q_bytes(m, ra.k_pad))) << "k" << k << " a" << block;
        EXPECT_EQ(0, std::memcmp(ra.scale, rb.scale, sizeof(float) * m * ra.scales_per_row())) << "k" << k << " a" << block;
        EXPECT_EQ(0, std::memcmp(ra.sum, rb.sum, sizeof(int32_t) * int8_rows_sum_count(m, ra.k_pad))) << "k" << k << " a" << block;
    }
}

TEST_P(Int8Variants, AccumulatorsEqualTheReferenceBitForBit) {
    const Table* t = table_for(GetParam());
    std::mt19937 rng(4);
    for (const Case& c : with_blocks(random_cases(rng, 40))) {
        Problem p = make_problem(c, rng);
        const size_t count = static_cast<size_t>(c.m) * c.n * int8_product_groups(p.a, p.w);
        std::vector<int32_t> want(count, -1), got(count, -2);
        ref::gemm_s8_s32(want.data(), p.a, p.w, 0, c.n);
        t->gemm_s8_s32(got.data(), p.a, p.w, 0, c.n);
        ASSERT_EQ(want, got) << "gemm " << name_of(c);
        // GEMV: row 0 only.
        Int8Rows row0 = p.a;
        row0.m = 1;
        const size_t count1 = static_cast<size_t>(c.n) * int8_product_groups(p.a, p.w);
        std::vector<int32_t> got1(count1, -3);
        t->gemv_s8_s32(got1.data(), row0, p.w, 0, c.n);
        ASSERT_TRUE(std::equal(got1.begin(), got1.end(), want.begin())) << "gemv " << name_of(c);
    }
}

TEST_P(Int8Variants, ScaledResultsMatchTheReferenceWithinTolerance) {
    const Table* t = table_for(GetParam());
    std::mt19937 rng(5);
    int64_t exact = 0, total = 0;
    for (const Case& c : with_blocks(random_cases(rng, 40))) {
        Problem p = make_problem(c, rng);
        const int ldy = c.n + 3;  // a row stride wider than n: nothing may be written past n
        std::vector<float> want(static_cast<size_t>(c.m) * ldy, 7.0f), got(want.size(), 7.0f);
        ref::gemm_s8(want.data(), ldy, p.a, p.w, 0, c.n);
        t->gemm_s8(got.data(), ldy, p.a, p.w, 0, c.n);
        float ymax = 0;
        for (float v : want) ymax = std::max(ymax, std::fabs(v));
        const float tol = 1e-6f * ymax;
        for (int i = 0; i < c.m; i++)
            for (int j = 0; j < ldy; j++) {
                const size_t at = static_cast<size_t>(i) * ldy + j;
                if (j >= c.n) {
                    ASSERT_EQ(got[at], 7.0f) << "gemm wrote past n: " << name_of(c);
                    continue;
                }
                ASSERT_NEAR(want[at], got[at], tol) << "gemm " << name_of(c) << " i" << i << " j" << j;
                exact += want[at] == got[at];
                total++;
            }
        Int8Rows row0 = p.a;
        row0.m = 1;
        std::vector<float> y1(c.n + 5, 7.0f);
        t->gemv_s8(y1.data(), row0, p.w, 0, c.n);
        for (int j = 0; j < c.n; j++) ASSERT_NEAR(want[j], y1[j], tol) << "gemv " << name_of(c) << " j" << j;
        for (int j = c.n; j < c.n + 5; j++) ASSERT_EQ(y1[j], 7.0f) << "gemv wrote past n";
    }
    RecordProperty("exact_share", std::to_string(static_cast<double>(exact) / total));
    std::printf("%s: %lld of %lld outputs bit-identical to the reference\n", isa_name(GetParam()),
                static_cast<long long>(exact), static_cast<long long>(total));
}

TEST_P(Int8Variants, SplittingColumnsAtPanelsChangesNothing) {
    const Table* t = table_for(GetParam());
    std::mt19937 rng(6);
    for (const Case& c : {Case{1, 300, 200, 0}, Case{9, 700, 150, 0}, Case{5, 256, 97, 64}, Case{1, 300, 200, 0, kInt8ActBlock},
                          Case{9, 700, 150, 32, kInt8ActBlock}, Case{5, 256, 97, 0, kInt8ActBlock}}) {
        Problem p = make_problem(c, rng);
        std::vector<float> whole(static_cast<size_t>(c.m) * c.n), parts(whole.size());
        t->gemm_s8(whole.data(), c.n, p.a, p.w, 0, c.n);
        for (int n0 = 0; n0 < c.n; n0 += 48) t->gemm_s8(parts.data(), c.n, p.a, p.w, n0, std::min(c.n, n0 + 48));
        EXPECT_EQ(0, std::memcmp(whole.data(), parts.data(), whole.size() * sizeof(float))) << name_of(c);
        if (c.m == 1) {
            std::vector<float> v1(c.n), v2(c.n);
            t->gemv_s8(v1.data(), p.a, p.w, 0, c.n);
            for (int n0 = 0; n0 < c.n; n0 += 32) t->gemv_s8(v2.data(), p.a, p.w, n0, std::min(c.n, n0 + 32));
            EXPECT_EQ(v1, v2);
        }
    }
}

std::string isa_param_name(const ::testing::TestParamInfo<Isa>& info) { return isa_name(info.param); }

INSTANTIATE_TEST_SUITE_P(AllSimd, Int8Variants, ::testing::ValuesIn(simd_isas()), isa_param_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(Int8Variants);

}  // namespace
}  // namespace svla::kernels
