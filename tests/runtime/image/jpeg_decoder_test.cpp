// The JPEG decoder: both backends give the same pixels on real and camera-like frames, DCT scaling
// gives libjpeg's sizes, bad frames are refused and leave the decoder usable, and the fixed-arena
// backend decodes without a heap allocation. (Agreement with Pillow's decode: tests/peers/.)
#include <gtest/gtest.h>

#include <cstdio>
#include <vector>

#include "runtime/image/jpeg_decoder.h"
#include "tests/runtime/image/jpeg_test_images.h"
#include "tests/support/alloc_counter.h"

namespace svla::runtime::image {
namespace {

using test::encode_jpeg;
using test::read_bytes;

JpegDecoder make_decoder(JpegBackend backend, int max_w = 1920, int max_h = 1200, int max_scans = 100) {
    JpegDecoderConfig c;
    c.backend = backend;
    c.max_width = max_w;
    c.max_height = max_h;
    c.max_scans = max_scans;
    auto d = JpegDecoder::create(c);
    EXPECT_TRUE(d.ok()) << d.message();
    return std::move(d).value();
}

std::vector<uint8_t> decode_all(JpegDecoder& d, const std::vector<uint8_t>& jpeg, JpegScale scale, DecodedFrame* info) {
    std::vector<uint8_t> out(packed_rgb_bytes(1920, 1200));
    auto f = d.decode(jpeg.data(), jpeg.size(), out.data(), out.size(), scale);
    EXPECT_TRUE(f.ok()) << f.message();
    if (!f.ok()) return {};
    *info = *f;
    out.resize(packed_rgb_bytes(f->width, f->height));
    return out;
}

std::vector<uint8_t> bridge_rgb() {
    auto d = make_decoder(JpegBackend::kFixedArena);
    DecodedFrame f;
    auto px = decode_all(d, read_bytes(test::bridge_frame_path()), {}, &f);
    EXPECT_EQ(f.width, 64);
    return px;
}

// Camera-like test frames: subsampling × progressive × size.
struct Sample {
    const char* name;
    int width, height, subsampling;
    bool progressive;
};
constexpr Sample kSamples[] = {
    {"640x480 4:2:0", 640, 480, TJSAMP_420, false}, {"640x480 4:2:0 progressive", 640, 480, TJSAMP_420, true},
    {"640x480 4:4:4", 640, 480, TJSAMP_444, false}, {"320x256 4:2:2", 320, 256, TJSAMP_422, false},
    {"321x203 grey progressive", 321, 203, TJSAMP_GRAY, true}, {"257x255 4:4:0", 257, 255, TJSAMP_440, false},
    {"131x97 4:1:1", 131, 97, TJSAMP_411, true},
};

std::vector<uint8_t> sample_jpeg(const Sample& s) {
    static const std::vector<uint8_t> frame = bridge_rgb();
    const auto rgb = test::camera_like_rgb(frame, s.width, s.height);
    return encode_jpeg(rgb.data(), s.width, s.height, s.subsampling, 90, s.progressive);
}

TEST(JpegDecoder, RealBridgeFramesDecodeIdenticallyWithBothBackends) {
    auto arena = make_decoder(JpegBackend::kFixedArena);
    auto tj = make_decoder(JpegBackend::kTurboJpeg);
    int frames = 0;
    for (int ep = 0; ep < 5; ep++)
        for (int t = 0; t < 10; t++) {
            const auto jpeg = read_bytes(test::bridge_frame_path(ep, t));
            ASSERT_FALSE(jpeg.empty());
            DecodedFrame a, b;
            const auto pa = decode_all(arena, jpeg, {}, &a);
            const auto pb = decode_all(tj, jpeg, {}, &b);
            ASSERT_EQ(a.width, 64);
            ASSERT_EQ(a.height, 64);
            ASSERT_EQ(pa, pb) << "episode " << ep << " t " << t;
            frames++;
        }
    EXPECT_EQ(frames, 50);
}

TEST(JpegDecoder, CameraLikeFramesAllSamplingsBothBackendsAllScales) {
    auto arena = make_decoder(JpegBackend::kFixedArena);
    auto tj = make_decoder(JpegBackend::kTurboJpeg);
    for (const Sample& s : kSamples) {
        SCOPED_TRACE(s.name);
        const auto jpeg = sample_jpeg(s);
        ASSERT_FALSE(jpeg.empty());
        auto h = arena.read_header(jpeg.data(), jpeg.size());
        ASSERT_TRUE(h.ok()) << h.message();
        EXPECT_EQ(h->width, s.width);
        EXPECT_EQ(h->height, s.height);
        EXPECT_EQ(h->progressive, s.progressive);
        EXPECT_EQ(h->components, s.subsampling == TJSAMP_GRAY ? 1 : 3);
        for (int num = 1; num <= 8; num++) {
            DecodedFrame a, b;
            const auto pa = decode_all(arena, jpeg, JpegScale{num}, &a);
            const auto pb = decode_all(tj, jpeg, JpegScale{num}, &b);
            EXPECT_EQ(a.width, (s.width * num + 7) / 8);
            EXPECT_EQ(a.height, (s.height * num + 7) / 8);
            EXPECT_EQ(b.width, a.width);
            ASSERT_EQ(pa, pb) << "scale " << num << "/8";
        }
    }
}

TEST(JpegDecoder, ScaleCoveringPicksTheSmallestScaleThatStillCoversTheTarget) {
    EXPECT_EQ(JpegScale::covering(640, 480, 200, 200).num, 4);  // 320×240
    EXPECT_EQ(JpegScale::covering(640, 480, 256, 256).num, 5);  // 400×300
    EXPECT_EQ(JpegScale::covering(640, 480, 80, 80).num, 2);    // 160×120
    EXPECT_EQ(JpegScale::covering(64, 64, 200, 200).num, 8);    // never upscale in the DCT
    EXPECT_EQ(JpegScale::covering(1600, 1600, 200, 200).num, 1);
}

TEST(JpegDecoder, FixedArenaBackendDecodesWithoutAllocating) {
    if (!test::AllocCounter::counts_malloc()) GTEST_SKIP() << "malloc is owned by a sanitizer in this build";
    auto d = make_decoder(JpegBackend::kFixedArena);
    std::vector<std::vector<uint8_t>> jpegs;
    for (const Sample& s : kSamples) jpegs.push_back(sample_jpeg(s));
    jpegs.push_back(read_bytes(test::bridge_frame_path()));
    std::vector<uint8_t> out(packed_rgb_bytes(1920, 1200));
    for (const auto& j : jpegs) ASSERT_TRUE(d.decode(j.data(), j.size(), out.data(), out.size()).ok());  // warm-up
    test::AllocCounter counter;
    for (int round = 0; round < 2; round++)
        for (const auto& j : jpegs)
            for (int num : {8, 4, 1}) ASSERT_TRUE(d.decode(j.data(), j.size(), out.data(), out.size(), JpegScale{num}).ok());
    // Refusals must not allocate either.
    EXPECT_FALSE(d.decode(jpegs[0].data(), jpegs[0].size() / 2, out.data(), out.size()).ok());
    EXPECT_EQ(counter.count(), 0) << counter.bytes() << " bytes";
    std::printf("fixed arena: %zu bytes reserved, peak use %zu bytes over these frames\n", d.arena_bytes(),
                d.arena_peak_bytes());
}

TEST(JpegDecoder, TurboJpegBackendAllocationsAreMeasured) {
    if (!test::AllocCounter::counts_malloc()) GTEST_SKIP() << "malloc is owned by a sanitizer in this build";
    auto d = make_decoder(JpegBackend::kTurboJpeg);
    std::vector<uint8_t> out(packed_rgb_bytes(1920, 1200));
    for (const Sample& s : {kSamples[0], kSamples[1]}) {
        const auto j = sample_jpeg(s);
        ASSERT_TRUE(d.decode(j.data(), j.size(), out.data(), out.size()).ok());  // warm-up
        test::AllocCounter counter;
        ASSERT_TRUE(d.decode(j.data(), j.size(), out.data(), out.size()).ok());
        // Recorded for docs/vision.md; tjDecompress2 has always allocated (libjpeg's image pools and
        // its row-pointer array), which is why kFixedArena exists.
        std::printf("TurboJPEG tjDecompress2, %s: %lld allocations, %lld bytes per frame\n", s.name,
                    static_cast<long long>(counter.count()), static_cast<long long>(counter.bytes()));
        EXPECT_GT(counter.count(), 0) << "TurboJPEG stopped allocating: kFixedArena may no longer be needed";
    }
}

TEST(JpegDecoder, LargestFrameProgressiveFullChromaFitsTheArena) {
    auto d = make_decoder(JpegBackend::kFixedArena, 1920, 1200);
    const auto frame = bridge_rgb();
    const auto rgb = test::camera_like_rgb(frame, 1920, 1200);
    const auto jpeg = encode_jpeg(rgb.data(), 1920, 1200, TJSAMP_444, 95, true);
    DecodedFrame f;
    const auto px = decode_all(d, jpeg, {}, &f);
    EXPECT_EQ(f.width, 1920);
    EXPECT_LT(d.arena_peak_bytes(), d.arena_bytes());
    std::printf("1920x1200 progressive 4:4:4: peak %zu of %zu bytes\n", d.arena_peak_bytes(), d.arena_bytes());
}

TEST(JpegDecoder, TruncatedFramesAreRefusedAtEveryLength) {
    for (JpegBackend backend : {JpegBackend::kFixedArena, JpegBackend::kTurboJpeg}) {
        auto d = make_decoder(backend);
        for (const Sample& s : {kSamples[0], kSamples[1]}) {
            const auto jpeg = sample_jpeg(s);
            std::vector<uint8_t> out(packed_rgb_bytes(s.width, s.height));
            int refused = 0, tried = 0;
            for (size_t len = 0; len + 2 < jpeg.size(); len += 1 + jpeg.size() / 97) {
                auto f = d.decode(jpeg.data(), len, out.data(), out.size());
                tried++;
                if (!f.ok()) {
                    refused++;
                    EXPECT_NE(f.message()[0], '\0');
                    EXPECT_TRUE(f.error().code() == ErrorCode::kCorrupt) << f.message();
                }
            }
            EXPECT_EQ(refused, tried) << s.name;
            // Only the EOI marker missing: still refused ("Premature end of JPEG file").
            EXPECT_FALSE(d.decode(jpeg.data(), jpeg.size() - 2, out.data(), out.size()).ok());
            // The decoder is usable afterwards.
            auto again = d.decode(jpeg.data(), jpeg.size(), out.data(), out.size());
            EXPECT_TRUE(again.ok()) << again.message() << " backend " << static_cast<int>(backend);
        }
    }
}

TEST(JpegDecoder, CorruptedFramesNeverCrashAndGarbageIsRefused) {
    auto d = make_decoder(JpegBackend::kFixedArena);
    const auto good = sample_jpeg(kSamples[0]);
    std::vector<uint8_t> out(packed_rgb_bytes(640, 480));
    DecodedFrame ref_info;
    auto ref_decoder = make_decoder(JpegBackend::kTurboJpeg);
    const auto reference = decode_all(ref_decoder, good, {}, &ref_info);
    // Flip bytes all over the file: each decode either refuses or fills a full frame.
    int refused = 0;
    for (size_t pos = 2; pos < good.size(); pos += good.size() / 211 + 1) {
        auto bad = good;
        bad[pos] ^= 0x5a;
        auto f = d.decode(bad.data(), bad.size(), out.data(), out.size());
        if (!f.ok()) refused++;
    }
    EXPECT_GT(refused, 0);
    // Not a JPEG at all.
    const uint8_t noise[] = {0x12, 0x34, 0x56, 0x78, 0x9a, 0xbc, 0xde, 0xf0};
    auto f = d.decode(noise, sizeof noise, out.data(), out.size());
    EXPECT_EQ(f.error().code(), ErrorCode::kCorrupt) << f.message();
    EXPECT_EQ(d.decode(good.data(), 0, out.data(), out.size()).error().code(), ErrorCode::kCorrupt);
    // Still decodes the good frame to the same pixels.
    auto g = d.decode(good.data(), good.size(), out.data(), out.size());
    ASSERT_TRUE(g.ok()) << g.message();
    out.resize(reference.size());
    EXPECT_EQ(out, reference);
}

TEST(JpegDecoder, LimitsAreEnforcedBeforeAPixelIsWritten) {
    auto small = make_decoder(JpegBackend::kFixedArena, 320, 240);
    const auto jpeg = sample_jpeg(kSamples[0]);  // 640×480
    std::vector<uint8_t> out(packed_rgb_bytes(640, 480), 0xab);
    auto f = small.decode(jpeg.data(), jpeg.size(), out.data(), out.size());
    EXPECT_EQ(f.error().code(), ErrorCode::kInvalidArgument) << f.message();
    EXPECT_NE(std::string(f.message()).find("640x480"), std::string::npos) << f.message();
    // Full size does not fit a 320×240 buffer, 1/2 does.
    auto d = make_decoder(JpegBackend::kFixedArena);
    const size_t quarter = packed_rgb_bytes(320, 240);
    EXPECT_EQ(d.decode(jpeg.data(), jpeg.size(), out.data(), quarter).error().code(), ErrorCode::kInvalidArgument);
    EXPECT_EQ(out[0], 0xab);
    EXPECT_TRUE(d.decode(jpeg.data(), jpeg.size(), out.data(), quarter, JpegScale{4}).ok());
    EXPECT_EQ(d.decode(jpeg.data(), jpeg.size(), out.data(), out.size(), JpegScale{9}).error().code(),
              ErrorCode::kInvalidArgument);
}

TEST(JpegDecoder, ProgressiveScanLimitRefusesCleanly) {
    auto d = make_decoder(JpegBackend::kFixedArena, 1920, 1200, /*max_scans=*/2);
    const auto jpeg = sample_jpeg(kSamples[1]);
    std::vector<uint8_t> out(packed_rgb_bytes(640, 480));
    auto f = d.decode(jpeg.data(), jpeg.size(), out.data(), out.size());
    ASSERT_FALSE(f.ok());
    EXPECT_NE(std::string(f.message()).find("progressive scans"), std::string::npos) << f.message();
    const auto baseline = sample_jpeg(kSamples[0]);
    EXPECT_TRUE(d.decode(baseline.data(), baseline.size(), out.data(), out.size()).ok());
}

TEST(JpegDecoder, CmykFramesAreUnsupported) {
    std::vector<uint8_t> cmyk(static_cast<size_t>(64) * 48 * 4);
    for (size_t i = 0; i < cmyk.size(); i++) cmyk[i] = static_cast<uint8_t>(i * 7);
    const auto jpeg = encode_jpeg(cmyk.data(), 64, 48, TJSAMP_444, 90, false, TJPF_CMYK);
    ASSERT_FALSE(jpeg.empty());
    std::vector<uint8_t> out(packed_rgb_bytes(64, 48));
    for (JpegBackend backend : {JpegBackend::kFixedArena, JpegBackend::kTurboJpeg}) {
        auto d = make_decoder(backend);
        auto f = d.decode(jpeg.data(), jpeg.size(), out.data(), out.size());
        EXPECT_EQ(f.error().code(), ErrorCode::kUnsupported) << f.message();
    }
}

TEST(JpegDecoder, BadConfigurationIsRefused) {
    JpegDecoderConfig c;
    c.max_width = 0;
    EXPECT_EQ(JpegDecoder::create(c).error().code(), ErrorCode::kInvalidArgument);
    c = {};
    c.max_scans = 0;
    EXPECT_EQ(JpegDecoder::create(c).error().code(), ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace svla::runtime::image
