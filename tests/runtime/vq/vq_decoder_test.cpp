// The Emu3 VQ decoder on small random models of the real architecture: fixed memory (no allocation per
// decode, the arena planned with shared lifetimes), the image independent of the thread split and of
// the kernel ISA, the weight list of Emu3's decoder, refusals, and Emu3's postprocess arithmetic. (Against
// PyTorch, random and trained weights: tests/peers/vq_decoder_torch_test.sh.)
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "kernels/kernels.h"
#include "runtime/vq/vq_decoder.h"
#include "tests/runtime/vq/vq_test_support.h"
#include "tests/support/alloc_counter.h"
#include "tools/cli/png.h"

namespace svla::runtime::vq {
namespace {

using test::vq::small_config;
using test::vq::uneven_run;

// Random weights for the decoder's tensors and the codebook.
std::vector<VqTensorInfo> decoder_tensors_and_codebook(const VqConfig& c) {
    std::vector<VqTensorInfo> list = vq_decoder_tensors(c);
    list.push_back({"quantize.embedding.weight", {c.codebook_size, c.embed_dim}});
    return list;
}
struct RandomDecoderWeights final : test::vq::RandomVqWeights {
    RandomDecoderWeights(const VqConfig& c, uint32_t seed) : RandomVqWeights(decoder_tensors_and_codebook(c), seed) {}
};

struct Fixture {
    VqConfig config = small_config();
    RandomDecoderWeights source{config, 23};
    VqDecoderWeights weights = std::move(bind_vq_decoder_weights(config, source)).value();
};

VqDecoder make_decoder(const Fixture& f, int gw, int gh, ParallelFor parallel = {}) {
    VqDecoderOptions o;
    o.code_width = gw;
    o.code_height = gh;
    o.parallel = parallel;
    auto d = VqDecoder::create(f.config, f.weights, o);
    EXPECT_TRUE(d.ok()) << d.message();
    return std::move(d).value();
}

std::vector<int32_t> random_codes(size_t n, int codebook, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int32_t> d(0, codebook - 1);
    std::vector<int32_t> v(n);
    for (int32_t& c : v) c = d(rng);
    return v;
}

TEST(VqDecoder, DecodingAllocatesNothingAndRepeatsExactly) {
    Fixture f;
    auto dec = make_decoder(f, 5, 3);
    EXPECT_EQ(dec.width(), 20);
    EXPECT_EQ(dec.height(), 12);
    const auto codes = random_codes(dec.code_count(), f.config.codebook_size, 1);
    ASSERT_TRUE(dec.decode(codes.data(), codes.size()).ok());
    const std::vector<float> first(dec.image(), dec.image() + dec.image_floats());
    double energy = 0;
    for (float v : first) energy += v * v;
    EXPECT_GT(energy, 0.0);
    {
        test::AllocCounter counter;
        for (int r = 0; r < 3; r++) ASSERT_TRUE(dec.decode(codes.data(), codes.size()).ok());
        EXPECT_EQ(counter.count(), 0);
    }
    EXPECT_EQ(std::memcmp(first.data(), dec.image(), first.size() * sizeof(float)), 0);
    // Another grid in between does not leak into the next decode (the arena's buffers are reused).
    const auto other = random_codes(dec.code_count(), f.config.codebook_size, 2);
    ASSERT_TRUE(dec.decode(other.data(), other.size()).ok());
    EXPECT_NE(std::memcmp(first.data(), dec.image(), first.size() * sizeof(float)), 0);
    ASSERT_TRUE(dec.decode(codes.data(), codes.size()).ok());
    EXPECT_EQ(std::memcmp(first.data(), dec.image(), first.size() * sizeof(float)), 0);
    EXPECT_GT(dec.flops_per_image(), 0.0);
    EXPECT_GT(dec.timing().total_ms, 0.0);
}

TEST(VqDecoder, TheArenaSharesTheTemporalBuffersWithTheMaps) {
    Fixture f;
    auto dec = make_decoder(f, 4, 4);
    uint64_t sum = 0;
    const auto& plan = dec.arena_plan();
    for (const PlannedBuffer& b : plan) sum += b.bytes;
    EXPECT_LT(dec.arena_bytes(), sum) << "lifetimes should let the temporal stage's frames reuse the maps' bytes";
    for (size_t i = 0; i < plan.size(); i++)
        for (size_t j = i + 1; j < plan.size(); j++) {
            const bool live_together = plan[i].first <= plan[j].last && plan[j].first <= plan[i].last;
            const bool overlap = plan[i].offset < plan[j].offset + plan[j].bytes && plan[j].offset < plan[i].offset + plan[i].bytes;
            EXPECT_FALSE(live_together && overlap) << plan[i].name << " and " << plan[j].name;
        }
}

TEST(VqDecoder, ResultsDoNotDependOnHowTheWorkIsSplit) {
    Fixture f;
    auto alone = make_decoder(f, 6, 5);
    ParallelFor split;
    split.run = uneven_run;
    split.workers = 3;
    auto parallel = make_decoder(f, 6, 5, split);
    const auto codes = random_codes(alone.code_count(), f.config.codebook_size, 3);
    ASSERT_TRUE(alone.decode(codes.data(), codes.size()).ok());
    ASSERT_TRUE(parallel.decode(codes.data(), codes.size()).ok());
    EXPECT_EQ(std::memcmp(alone.image(), parallel.image(), alone.image_floats() * sizeof(float)), 0);
}

TEST(VqDecoder, EveryKernelIsaGivesTheSameImage) {
    Fixture f;
    std::vector<float> ref;
    const auto codes = random_codes(16, f.config.codebook_size, 4);
    for (int i = 0; i < static_cast<int>(kernels::Isa::kCount); i++) {
        const auto isa = static_cast<kernels::Isa>(i);
        if (!kernels::table_for(isa)) continue;
        ASSERT_TRUE(kernels::select_isa(kernels::isa_name(isa)).ok());
        auto dec = make_decoder(f, 4, 4);
        ASSERT_TRUE(dec.decode(codes.data(), codes.size()).ok());
        if (ref.empty()) {
            ref.assign(dec.image(), dec.image() + dec.image_floats());
            continue;
        }
        SCOPED_TRACE(kernels::isa_name(isa));
        for (size_t j = 0; j < ref.size(); j++) ASSERT_NEAR(dec.image()[j], ref[j], 1e-4) << j;
    }
    for (const char* best : {"avx512vnni", "avx2", "dotprod", "neon"})
        if (kernels::select_isa(best).ok()) break;
}

TEST(VqDecoder, RefusesBadInputs) {
    Fixture f;
    auto dec = make_decoder(f, 3, 3);
    auto codes = random_codes(9, f.config.codebook_size, 5);
    EXPECT_EQ(dec.decode(codes.data(), 8).code(), ErrorCode::kInvalidArgument);
    EXPECT_EQ(dec.decode(nullptr, 9).code(), ErrorCode::kInvalidArgument);
    codes[4] = f.config.codebook_size;
    auto s = dec.decode(codes.data(), codes.size());
    EXPECT_EQ(s.code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(std::string(s.message()).find("row 1, column 1"), std::string::npos) << s.message();
    codes[4] = -1;
    EXPECT_EQ(dec.decode(codes.data(), codes.size()).code(), ErrorCode::kInvalidArgument);
    VqDecoderOptions o;
    o.code_width = 0;
    o.code_height = 4;
    EXPECT_EQ(VqDecoder::create(f.config, f.weights, o).error().code(), ErrorCode::kInvalidArgument);
    VqConfig mismatched = f.config;
    mismatched.z_channels = 8;
    EXPECT_EQ(validate_for_decoder(mismatched).code(), ErrorCode::kUnsupported);
}

TEST(VqDecoderWeights, MissingTensorsAreNamed) {
    VqConfig c = small_config();
    RandomDecoderWeights missing(c, 1);
    missing.erase("decoder.up.2.block.0.norm1.conv_y.weight");
    auto w = bind_vq_decoder_weights(c, missing);
    ASSERT_FALSE(w.ok());
    EXPECT_NE(std::string(w.message()).find("up.2.block.0.norm1.conv_y"), std::string::npos) << w.message();
}

TEST(VqDecoderWeights, TheTensorListIsTheEmu3Decoder) {
    // BAAI/Emu3-VisionTokenizer's configuration: post_quant_conv 52 and decoder 161 120 859 parameters
    // (docs/model-formats.md §2.7), BatchNorm running statistics included.
    const VqConfig emu3;
    int64_t params = 0;
    bool has_last_block = false, has_upsample_0 = false;
    for (const VqTensorInfo& t : vq_decoder_tensors(emu3)) {
        int64_t n = 1;
        for (int64_t d : t.shape) n *= d;
        const bool stat = t.name.find("running_") != std::string::npos;
        if (!stat) params += n;
        if (t.name == "decoder.up.0.block.2.conv2.weight") has_last_block = true;
        if (t.name.find("decoder.up.0.upsample") != std::string::npos) has_upsample_0 = true;
    }
    EXPECT_EQ(params, 52 + 161120859);
    EXPECT_TRUE(has_last_block);
    EXPECT_FALSE(has_upsample_0) << "level 0 has no upsample";
}

TEST(Emu3Postprocess, IsTheImageProcessorsArithmetic) {
    // (x + 1) / 2 · 255, clipped, truncated toward zero as numpy's astype(uint8) does.
    const float chw[3 * 4] = {-1.0f, 1.0f, 0.0f, 3.0f,   // R
                              -2.0f, 0.5f, 1.0f / 255 - 1, NAN,  // G
                              -1.0f + 2.0f * 200.0f / 255.0f, 0.999f, -0.999f, 0.25f};  // B
    uint8_t rgb[12];
    emu3_postprocess_rgb8(chw, 4, 1, rgb);
    // Pixel by pixel (R, G, B); NaN (pixel 3's G) becomes 0. numpy gives the same for the finite values.
    const uint8_t want[12] = {0, 0, 200, 255, 191, 254, 127, 0, 0, 255, 0, 159};
    for (int i = 0; i < 12; i++) EXPECT_EQ(rgb[i], want[i]) << "value " << i;
}

TEST(Png, IsAValidStoredDeflateRgbFile) {
    const uint8_t rgb[2 * 2 * 3] = {255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 20, 30};
    const std::string png = tools::cli::encode_png_rgb8(rgb, 2, 2);
    ASSERT_GT(png.size(), 8u + 25 + 12);
    EXPECT_EQ(png.compare(0, 8, "\x89PNG\r\n\x1a\n"), 0);
    EXPECT_EQ(png.compare(12, 4, "IHDR"), 0);
    EXPECT_EQ(png.compare(png.size() - 8, 4, "IEND"), 0);
    // IEND's CRC is the well-known AE 42 60 82.
    EXPECT_EQ(static_cast<uint8_t>(png[png.size() - 4]), 0xae);
    EXPECT_EQ(static_cast<uint8_t>(png[png.size() - 1]), 0x82);
}

}  // namespace
}  // namespace svla::runtime::vq
