// One camera frame to the VQ input: the Emu3 pixel table and smart_resize (Python's values), the
// whole JPEG → CHW path in fixed memory, the 180° flip, DCT pre-scaling and refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "runtime/image/emu3_pixels.h"
#include "runtime/image/frame_preprocessor.h"
#include "tests/runtime/image/jpeg_test_images.h"
#include "tests/support/alloc_counter.h"

namespace svla::runtime::image {
namespace {

TEST(Emu3Pixels, TableFollowsTheProcessorArithmetic) {
    EXPECT_EQ(emu3_pixel_value(0), -1.0f);
    EXPECT_EQ(emu3_pixel_value(255), 1.0f);
    for (int v = 0; v < 256; v++) {
        const float rescaled = static_cast<float>(v * (1.0 / 255.0));
        EXPECT_EQ(emu3_pixel_value(static_cast<uint8_t>(v)), (rescaled - 0.5f) * 2.0f);  // ÷0.5 is exact
        if (v) {
            EXPECT_GT(emu3_pixel_value(static_cast<uint8_t>(v)), emu3_pixel_value(static_cast<uint8_t>(v - 1)));
        }
    }
}

TEST(Emu3Pixels, NormaliseWritesPlanarRgb) {
    const uint8_t px[2 * 1 * 3] = {0, 128, 255, 10, 20, 30};
    float out[6];
    emu3_normalize_chw(packed_rgb(px, 2, 1), out);
    EXPECT_EQ(out[0], emu3_pixel_value(0));   // R plane
    EXPECT_EQ(out[1], emu3_pixel_value(10));
    EXPECT_EQ(out[2], emu3_pixel_value(128)); // G plane
    EXPECT_EQ(out[5], emu3_pixel_value(30));  // B plane
}

// Expected values from the processor's smart_resize run in Python 3.11.
TEST(Emu3Pixels, SmartResizeMatchesPython) {
    struct Case { int h, w, min_pixels, out_h, out_w; };
    const Case cases[] = {{200, 200, 6400, 200, 200}, {80, 80, 6400, 80, 80},     {100, 100, 512 * 512, 512, 512},
                          {480, 640, 512 * 512, 480, 640}, {84, 84, 6400, 80, 80}, {1200, 1920, 6400, 808, 1288},
                          {20, 100, 6400, 40, 184},    {612, 1000, 6400, 608, 1000}};
    for (const Case& c : cases) {
        auto s = emu3_smart_resize(c.w, c.h, 8, c.min_pixels, 1024 * 1024);
        ASSERT_TRUE(s.ok()) << s.message();
        EXPECT_EQ(s->height, c.out_h) << c.h << "x" << c.w;
        EXPECT_EQ(s->width, c.out_w) << c.h << "x" << c.w;
    }
    EXPECT_FALSE(emu3_smart_resize(7, 100).ok());
    EXPECT_FALSE(emu3_smart_resize(600, 100).ok());
}

std::vector<uint8_t> camera_jpeg(int w, int h, std::vector<uint8_t>* rgb_out = nullptr) {
    JpegDecoderConfig jc;
    auto d = JpegDecoder::create(jc);
    std::vector<uint8_t> px(packed_rgb_bytes(64, 64));
    const auto j = test::read_bytes(test::bridge_frame_path(2, 5));
    EXPECT_TRUE(d->decode(j.data(), j.size(), px.data(), px.size()).ok());
    auto rgb = test::camera_like_rgb(px, w, h);
    if (rgb_out) *rgb_out = rgb;
    return test::encode_jpeg(rgb.data(), w, h, TJSAMP_420, 90, false);
}

TEST(FramePreprocessor, JpegToChwIsDecodeThenResizeThenNormaliseWithoutAllocating) {
    FrameConfig c;  // 200×200
    auto p = FramePreprocessor::create(c);
    ASSERT_TRUE(p.ok()) << p.message();
    const auto jpeg = camera_jpeg(640, 480);
    std::vector<float> chw(p->output_floats());
    ASSERT_EQ(chw.size(), 3u * 200 * 200);
    ASSERT_TRUE(p->from_jpeg(jpeg.data(), jpeg.size(), chw.data(), chw.size()).ok());  // warm-up
    std::vector<float> again(chw.size());
    {
        test::AllocCounter counter;
        ASSERT_TRUE(p->from_jpeg(jpeg.data(), jpeg.size(), again.data(), again.size()).ok());
        if (test::AllocCounter::counts_malloc()) {
            EXPECT_EQ(counter.count(), 0);
        }
    }
    EXPECT_EQ(chw, again);
    EXPECT_EQ(p->decoded().width, 640);
    // The same steps by hand.
    auto d = JpegDecoder::create({});
    std::vector<uint8_t> full(packed_rgb_bytes(640, 480)), small(packed_rgb_bytes(200, 200));
    ASSERT_TRUE(d->decode(jpeg.data(), jpeg.size(), full.data(), full.size()).ok());
    auto r = BicubicResizer::create(640, 480, 200, 200);
    ASSERT_TRUE(r->resize(packed_rgb(full.data(), 640, 480), packed_rgb(small.data(), 200, 200)).ok());
    std::vector<float> expect(chw.size());
    emu3_normalize_chw(packed_rgb(small.data(), 200, 200), expect.data());
    EXPECT_EQ(chw, expect);
    for (float v : chw) ASSERT_TRUE(v >= -1.0f && v <= 1.0f);
}

TEST(FramePreprocessor, RawRgbAndJpegOfTheSamePixelsAgreeAfterDecode) {
    FrameConfig c;
    c.width = c.height = 80;
    auto p = FramePreprocessor::create(c);
    ASSERT_TRUE(p.ok());
    const auto jpeg = camera_jpeg(320, 256);
    std::vector<float> a(p->output_floats()), b(p->output_floats());
    ASSERT_TRUE(p->from_jpeg(jpeg.data(), jpeg.size(), a.data(), a.size()).ok());
    const std::vector<uint8_t> decoded(p->decoded().data, p->decoded().data + packed_rgb_bytes(320, 256));
    ASSERT_TRUE(p->from_rgb(packed_rgb(decoded.data(), 320, 256), b.data(), b.size()).ok());
    EXPECT_EQ(a, b);
}

TEST(FramePreprocessor, Rotate180FlipsBeforeTheResize) {
    std::vector<uint8_t> rgb(packed_rgb_bytes(256, 256));
    for (size_t i = 0; i < rgb.size(); i++) rgb[i] = static_cast<uint8_t>((i * 7919) >> 5);
    std::vector<uint8_t> flipped(rgb.size());
    for (int y = 0; y < 256; y++)
        for (int x = 0; x < 256; x++)
            for (int ch = 0; ch < 3; ch++) flipped[((255 - y) * 256 + (255 - x)) * 3 + ch] = rgb[(y * 256 + x) * 3 + ch];
    FrameConfig c;
    auto plain = FramePreprocessor::create(c);
    c.rotate_180 = true;
    auto rot = FramePreprocessor::create(c);
    std::vector<float> a(plain->output_floats()), b(a.size());
    ASSERT_TRUE(rot->from_rgb(packed_rgb(rgb.data(), 256, 256), a.data(), a.size()).ok());
    ASSERT_TRUE(plain->from_rgb(packed_rgb(flipped.data(), 256, 256), b.data(), b.size()).ok());
    EXPECT_EQ(a, b);
}

TEST(FramePreprocessor, DctPrescaleDecodesSmallerAndStaysClose) {
    FrameConfig c;
    auto exact = FramePreprocessor::create(c);
    c.dct_prescale = true;
    auto fast = FramePreprocessor::create(c);
    const auto jpeg = camera_jpeg(640, 480);
    std::vector<float> a(exact->output_floats()), b(a.size());
    ASSERT_TRUE(exact->from_jpeg(jpeg.data(), jpeg.size(), a.data(), a.size()).ok());
    ASSERT_TRUE(fast->from_jpeg(jpeg.data(), jpeg.size(), b.data(), b.size()).ok());
    EXPECT_EQ(fast->decoded().width, 320);   // 4/8 of 640 still covers 200
    EXPECT_EQ(fast->decoded().height, 240);
    double sum = 0;
    for (size_t i = 0; i < a.size(); i++) sum += std::fabs(a[i] - b[i]);
    const double mean_levels = sum / a.size() * 127.5;  // in 8-bit levels
    std::printf("DCT 1/2 pre-scale vs full decode, 640x480 → 200x200: mean |Δ| = %.3f levels\n", mean_levels);
    EXPECT_LT(mean_levels, 4.0);
}

TEST(FramePreprocessor, RefusesBadFramesAndSizes) {
    EXPECT_EQ(FramePreprocessor::create({.width = 100, .height = 100}).error().code(), ErrorCode::kInvalidArgument);
    FrameConfig c;
    c.max_input_width = 320;
    c.max_input_height = 240;
    auto p = FramePreprocessor::create(c);
    ASSERT_TRUE(p.ok());
    std::vector<float> chw(p->output_floats());
    const auto big = camera_jpeg(640, 480);
    EXPECT_EQ(p->from_jpeg(big.data(), big.size(), chw.data(), chw.size()).code(), ErrorCode::kInvalidArgument);
    const auto ok = camera_jpeg(320, 240);
    EXPECT_EQ(p->from_jpeg(ok.data(), ok.size() / 3, chw.data(), chw.size()).code(), ErrorCode::kCorrupt);
    EXPECT_EQ(p->from_jpeg(ok.data(), ok.size(), chw.data(), chw.size() - 1).code(), ErrorCode::kInvalidArgument);
    EXPECT_TRUE(p->from_jpeg(ok.data(), ok.size(), chw.data(), chw.size()).ok());
    std::vector<uint8_t> rgb(packed_rgb_bytes(400, 200));
    EXPECT_EQ(p->from_rgb(packed_rgb(rgb.data(), 400, 200), chw.data(), chw.size()).code(), ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace svla::runtime::image
