// The Pillow-exact bicubic resize: Pillow 9.4's own outputs for a fixed pattern (golden hashes made
// with Debian's python3-pil, see below), the invariants of its weights, and fixed memory. The full
// comparison with Pillow on real camera images is in tests/peers/vision_pillow_test.sh.
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "runtime/image/resize.h"
#include "tests/support/alloc_counter.h"

namespace svla::runtime::image {
namespace {

// 13×9 pattern: pixel (x, y), channel c = (37x + 91y + 53c + 7xy) mod 256.
std::vector<uint8_t> pattern() {
    std::vector<uint8_t> a(packed_rgb_bytes(13, 9));
    for (int y = 0; y < 9; y++)
        for (int x = 0; x < 13; x++)
            for (int c = 0; c < 3; c++) a[(y * 13 + x) * 3 + c] = static_cast<uint8_t>((x * 37 + y * 91 + c * 53 + x * y * 7) % 256);
    return a;
}

uint64_t fnv1a(const std::vector<uint8_t>& b) {
    uint64_t h = 0xcbf29ce484222325ull;
    for (uint8_t v : b) h = (h ^ v) * 0x100000001b3ull;
    return h;
}

std::vector<uint8_t> resized(const std::vector<uint8_t>& src, int sw, int sh, int w, int h) {
    auto r = BicubicResizer::create(sw, sh, w, h);
    EXPECT_TRUE(r.ok()) << r.message();
    std::vector<uint8_t> out(packed_rgb_bytes(w, h));
    EXPECT_TRUE(r->resize(packed_rgb(src.data(), sw, sh), packed_rgb(out.data(), w, h)).ok());
    return out;
}

// Produced by:  a = <the pattern above>; o = numpy.asarray(PIL.Image.fromarray(a, "RGB").resize((w, h),
// PIL.Image.BICUBIC)); FNV-1a-64 of o.tobytes()  — with Debian 12's python3-pil 9.4.0.
TEST(BicubicResize, MatchesPillowOnAFixedPattern) {
    struct Golden {
        int w, h;
        uint64_t fnv;
        uint8_t first[12];
    };
    const Golden golden[] = {
        {5, 4, 0x1980581f388270b8ull, {101, 130, 143, 122, 135, 147, 123, 125, 134, 112, 126, 139}},   // shrink both
        {29, 17, 0x1796b872afcc84eeull, {0, 42, 95, 0, 49, 102, 12, 65, 116, 32, 85, 139}},            // enlarge both
        {13, 4, 0xbd99ae7668d734f2ull, {73, 126, 129, 115, 118, 178, 106, 167, 106, 156, 94, 151}},   // vertical only
        {6, 9, 0xaefe1b4e377ff2eeull, {23, 76, 129, 100, 161, 216, 188, 175, 110, 66, 53, 105}},      // horizontal only
        {13, 9, 0x10ca01e923defb74ull, {0, 53, 106, 37, 90, 143, 74, 127, 180, 111, 164, 217}},       // same size: copy
        {3, 2, 0x9dc2c12d65d9facaull, {122, 136, 135, 131, 130, 131, 125, 137, 129, 127, 127, 131}},  // wide kernels
        {200, 200, 0x5e8c826f983b82c7ull, {0, 37, 90, 0, 38, 91, 0, 38, 91, 0, 39, 92}},              // 13×9 → 200²
    };
    const auto src = pattern();
    for (const Golden& g : golden) {
        const auto out = resized(src, 13, 9, g.w, g.h);
        EXPECT_EQ(fnv1a(out), g.fnv) << g.w << "x" << g.h;
        for (int i = 0; i < 12; i++) EXPECT_EQ(out[i], g.first[i]) << g.w << "x" << g.h << " byte " << i;
    }
}

TEST(BicubicResize, WeightsSumToOneAndKernelWidensWhenShrinking) {
    ResizeAxis axis;
    axis.reserve(640, 200);
    axis.plan(640, 200);
    EXPECT_EQ(axis.kernel_size(), 2 * 7 + 1);  // support 2 · 3.2 = 6.4 → ceil 7
    for (int i = 0; i < 200; i++) {
        double exact = 0;
        int64_t fixed = 0;
        for (int k = 0; k < axis.taps(i).count; k++) {
            exact += axis.weight_exact(i, k);
            fixed += axis.weights(i)[k];
        }
        EXPECT_NEAR(exact, 1.0, 1e-12);
        EXPECT_NEAR(static_cast<double>(fixed), 1 << kResizePrecisionBits, axis.taps(i).count);
        EXPECT_GE(axis.taps(i).first, 0);
        EXPECT_LE(axis.taps(i).first + axis.taps(i).count, 640);
    }
    axis.plan(64, 200);  // enlarging: plain support 2 → 5 taps
    EXPECT_EQ(axis.kernel_size(), 5);
}

TEST(BicubicResize, FlatImagesStayFlat) {
    for (uint8_t v : {0, 1, 128, 254, 255}) {
        std::vector<uint8_t> flat(packed_rgb_bytes(97, 61), v);
        for (auto [w, h] : {std::pair{200, 200}, {80, 80}, {13, 7}})
            for (uint8_t o : resized(flat, 97, 61, w, h)) ASSERT_EQ(o, v);
    }
}

TEST(BicubicResize, OvershootIsClippedTo8Bits) {
    // A hard edge: the cubic kernel's negative lobes over- and undershoot, Pillow clips.
    std::vector<uint8_t> edge(packed_rgb_bytes(16, 1));
    for (int x = 8; x < 16; x++) edge[3 * x] = edge[3 * x + 1] = edge[3 * x + 2] = 255;
    const auto out = resized(edge, 16, 1, 40, 1);
    bool saw_0 = false, saw_255 = false;
    for (uint8_t v : out) { saw_0 |= v == 0; saw_255 |= v == 255; }
    EXPECT_TRUE(saw_0 && saw_255);
}

TEST(BicubicResize, DifferentInputSizesReplanWithoutAllocating) {
    auto r = BicubicResizer::create(640, 480, 200, 200);
    ASSERT_TRUE(r.ok());
    std::vector<uint8_t> src(packed_rgb_bytes(640, 480));
    for (size_t i = 0; i < src.size(); i++) src[i] = static_cast<uint8_t>(i * 131 + (i >> 9));
    std::vector<uint8_t> out(packed_rgb_bytes(200, 200));
    ASSERT_TRUE(r->resize(packed_rgb(src.data(), 640, 480), packed_rgb(out.data(), 200, 200)).ok());
    const std::vector<uint8_t> first = out;
    test::AllocCounter counter;
    for (auto [w, h] : {std::pair{320, 256}, {64, 64}, {640, 480}, {200, 200}, {1, 1}})
        ASSERT_TRUE(r->resize(packed_rgb(src.data(), w, h), packed_rgb(out.data(), 200, 200)).ok()) << w << "x" << h;
    ASSERT_TRUE(r->resize(packed_rgb(src.data(), 640, 480), packed_rgb(out.data(), 200, 200)).ok());
    EXPECT_EQ(counter.count(), 0);
    EXPECT_EQ(out, first);
}

TEST(BicubicResize, RefusesWrongSizes) {
    auto r = BicubicResizer::create(64, 64, 20, 20);
    ASSERT_TRUE(r.ok());
    std::vector<uint8_t> src(packed_rgb_bytes(65, 64)), out(packed_rgb_bytes(20, 20));
    EXPECT_EQ(r->resize(packed_rgb(src.data(), 65, 64), packed_rgb(out.data(), 20, 20)).code(), ErrorCode::kInvalidArgument);
    EXPECT_EQ(r->resize(packed_rgb(src.data(), 64, 64), packed_rgb(out.data(), 20, 19)).code(), ErrorCode::kInvalidArgument);
    EXPECT_EQ(BicubicResizer::create(0, 64, 20, 20).error().code(), ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace svla::runtime::image
