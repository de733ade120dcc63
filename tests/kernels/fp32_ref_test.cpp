// The fp32 reference kernels against hand-computed values, and the dispatch table's choice.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "kernels/kernels.h"
#include "kernels/ref/fp32_ref.h"

namespace svla::kernels {
namespace {

TEST(Fp32Ref, RmsNorm) {
    const float x[4] = {1, 2, 3, 4}, w[4] = {1, 1, 2, 0.5f};
    float out[4];
    ref::rmsnorm_f32(out, x, w, 4, 1e-5f);
    const float r = 1.0f / std::sqrt(30.0f / 4 + 1e-5f);
    EXPECT_FLOAT_EQ(out[0], r);
    EXPECT_FLOAT_EQ(out[2], 2 * 3 * r);
    EXPECT_FLOAT_EQ(out[3], 0.5f * 4 * r);
}

TEST(Fp32Ref, MatmulComputesOnlyItsColumnRange) {
    // x: 2×3, w: 4×3 → y: 2×4; only columns 1..2 are written.
    const float x[6] = {1, 2, 3, 4, 5, 6};
    const float w[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1};
    std::vector<float> y(8, -7.0f);
    ref::matmul_f32(y.data(), 4, x, w, 2, 3, 1, 3);
    EXPECT_EQ(y, (std::vector<float>{-7, 2, 3, -7, -7, 5, 6, -7}));
}

TEST(Fp32Ref, RopeLayoutsPairDifferentDimensions) {
    const float c[2] = {0.0f, 1.0f}, s[2] = {1.0f, 0.0f};  // pair 0 rotates by 90°, pair 1 not at all
    float half[4] = {1, 2, 3, 4};
    ref::rope_f32(half, 1, 4, c, s, RopeLayout::kHalfSplit);  // pairs (0,2) and (1,3)
    EXPECT_FLOAT_EQ(half[0], -3);
    EXPECT_FLOAT_EQ(half[2], 1);
    EXPECT_FLOAT_EQ(half[1], 2);
    float inter[4] = {1, 2, 3, 4};
    ref::rope_f32(inter, 1, 4, c, s, RopeLayout::kInterleaved);  // pairs (0,1) and (2,3)
    EXPECT_FLOAT_EQ(inter[0], -2);
    EXPECT_FLOAT_EQ(inter[1], 1);
    EXPECT_FLOAT_EQ(inter[2], 3);
}

TEST(Fp32Ref, SoftmaxAndAttention) {
    float x[3] = {1000, 1000, 1000};  // max-subtraction keeps this finite
    ref::softmax_f32(x, 3);
    EXPECT_FLOAT_EQ(x[0], 1.0f / 3);
    // Two positions; q matches k_1 strongly, so out ≈ v_1.
    const float q[2] = {10, 0};
    const float kv[8] = {0, 1, 1, 0,   // k0 (stride 4: k then v interleaved per position)
                         1, 0, 5, 7};  // k1
    float out[2], scores[2];
    ref::attention_f32(out, q, kv, kv + 2, 2, 2, 4, 1.0f, scores);
    EXPECT_NEAR(out[0], 5.0f, 1e-3);
    EXPECT_NEAR(out[1], 7.0f, 1e-3);
}

TEST(Dispatch, RefIsAlwaysThereAndNamesRoundTrip) {
    ASSERT_NE(table_for(Isa::kRef), nullptr);
    EXPECT_TRUE(select_isa("ref").ok());
    EXPECT_EQ(active().isa, Isa::kRef);
    EXPECT_EQ(select_isa("sse9").code(), ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace svla::kernels
