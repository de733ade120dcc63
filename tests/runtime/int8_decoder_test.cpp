// The decoder with int8 weights (stories260K converted with --quant int8 and int8-g32): the same
// logits bit for bit on 1, 2 and 3 threads, prefill (the int8 GEMM) equal to token-by-token decode
// (the GEMV), the output mask's unaligned column ranges equal to the full head, and no heap
// allocation after start-up.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "runtime/decoder.h"
#include "runtime/model_image.h"
#include "runtime/sampler.h"
#include "runtime/thread_pool.h"
#include "tests/support/alloc_counter.h"
#include "tests/support/test_paths.h"
#include "tools/convert/convert.h"

namespace svla::runtime {
namespace {

const std::string& int8_image(int group) {
    static std::string paths[2];
    std::string& p = paths[group == 0 ? 0 : 1];
    if (p.empty()) {
        p = testing::TempDir() + "/stories260K_int8_g" + std::to_string(group) + "." + std::to_string(getpid()) + ".svm";  // per process
        tools::ConvertOptions o;
        o.int8_group = group;
        Status s = tools::convert_llama2c(test::data_path("stories260K/stories260K.bin"), test::data_path("stories260K/tok512.bin"), p, o);
        EXPECT_TRUE(s.ok()) << s.message();
    }
    return p;
}

const std::vector<int32_t> kPrompt = {1, 403, 407, 261, 378, 432, 383, 286, 261, 376, 298, 315, 421};

// Logits after each token, decoding one at a time.
std::vector<float> decode_all(Decoder& d, const std::vector<int32_t>& tokens) {
    std::vector<float> out;
    for (int32_t t : tokens) {
        auto l = d.decode(t);
        EXPECT_TRUE(l.ok()) << l.message();
        out.insert(out.end(), *l, *l + d.vocab_size());
    }
    return out;
}

class Int8Decoder : public ::testing::TestWithParam<int> {};

TEST_P(Int8Decoder, SameBitsOnAnyThreadCount) {
    auto img = ModelImage::open(int8_image(GetParam()));
    ASSERT_TRUE(img.ok()) << img.message();
    std::vector<float> first;
    for (int threads = 1; threads <= 3; threads++) {
        auto pool = ThreadPool::create(threads);
        ASSERT_TRUE(pool.ok());
        DecoderOptions o;
        o.max_context = 64;
        o.parallel = (*pool)->as_parallel_for();
        auto d = Decoder::create(*img, o);
        ASSERT_TRUE(d.ok()) << d.message();
        const std::vector<float> logits = decode_all(*d, kPrompt);
        if (threads == 1) first = logits;
        else EXPECT_EQ(0, std::memcmp(first.data(), logits.data(), logits.size() * sizeof(float))) << threads << " threads";
    }
}

TEST_P(Int8Decoder, PrefillEqualsDecode) {
    auto img = ModelImage::open(int8_image(GetParam()));
    ASSERT_TRUE(img.ok());
    DecoderOptions o;
    o.max_context = 64;
    o.max_batch = 8;  // two prefill batches (8 + 5): GEMM tiles of 6 rows with a ragged edge
    o.prefill_attention = PrefillAttention::kRowByRow;  // the decode step's attention: only the GEMM differs
    auto a = Decoder::create(*img, o), b = Decoder::create(*img, o);
    ASSERT_TRUE(a.ok() && b.ok());
    const std::vector<float> one_by_one = decode_all(*a, kPrompt);
    auto last = b->prefill(kPrompt.data(), static_cast<int>(kPrompt.size()));
    ASSERT_TRUE(last.ok());
    const int vocab = b->vocab_size();
    EXPECT_EQ(0, std::memcmp(*last, one_by_one.data() + one_by_one.size() - vocab, vocab * sizeof(float)))
        << "the int8 GEMM and GEMV differ";
}

// The int8 decoder's default blocked prefill attention: the last logits within fp32 tolerance of
// the row-by-row prefill, and the greedy continuation token for token identical.
TEST_P(Int8Decoder, BlockedPrefillAttentionMatchesRowByRow) {
    auto img = ModelImage::open(int8_image(GetParam()));
    ASSERT_TRUE(img.ok());
    DecoderOptions blocked_o, rows_o;
    blocked_o.max_context = rows_o.max_context = 64;
    blocked_o.max_batch = rows_o.max_batch = 8;
    rows_o.prefill_attention = PrefillAttention::kRowByRow;
    auto a = Decoder::create(*img, blocked_o), b = Decoder::create(*img, rows_o);
    ASSERT_TRUE(a.ok() && b.ok());
    auto la = a->prefill(kPrompt.data(), static_cast<int>(kPrompt.size()));
    auto lb = b->prefill(kPrompt.data(), static_cast<int>(kPrompt.size()));
    ASSERT_TRUE(la.ok() && lb.ok());
    const int vocab = a->vocab_size();
    for (int i = 0; i < vocab; i++) ASSERT_NEAR((*la)[i], (*lb)[i], 1e-4f * (1 + std::fabs((*lb)[i]))) << i;
    auto argmax = [vocab](const float* l) { return static_cast<int32_t>(std::max_element(l, l + vocab) - l); };
    int32_t ta = argmax(*la), tb = argmax(*lb);
    for (int step = 0; step < 40; step++) {
        ASSERT_EQ(ta, tb) << "step " << step;
        auto da = a->decode(ta), db = b->decode(tb);
        ASSERT_TRUE(da.ok() && db.ok());
        ta = argmax(*da);
        tb = argmax(*db);
    }
}

TEST_P(Int8Decoder, OutputMaskRangesEqualTheFullHead) {
    auto img = ModelImage::open(int8_image(GetParam()));
    ASSERT_TRUE(img.ok());
    auto full = Decoder::create(*img), masked = Decoder::create(*img);
    ASSERT_TRUE(full.ok() && masked.ok());
    TokenMask mask(masked->vocab_size());
    ASSERT_TRUE(mask.allow_range(300, 341).ok());  // starts and ends inside a 16-channel panel
    ASSERT_TRUE(mask.allow(7).ok());
    ASSERT_TRUE(masked->set_output_mask(&mask).ok());
    const std::vector<float> f = decode_all(*full, kPrompt), m = decode_all(*masked, kPrompt);
    const int vocab = full->vocab_size();
    for (size_t i = 0; i < f.size(); i++) {
        const int id = static_cast<int>(i % vocab);
        if (mask.allows(id)) ASSERT_EQ(f[i], m[i]) << id;
        else ASSERT_EQ(m[i], -std::numeric_limits<float>::infinity());
    }
}

TEST_P(Int8Decoder, AllocatesNothingAfterStartUp) {
    auto img = ModelImage::open(int8_image(GetParam()));
    ASSERT_TRUE(img.ok());
    auto pool = ThreadPool::create(2);
    ASSERT_TRUE(pool.ok());
    DecoderOptions o;
    o.max_context = 64;
    o.parallel = (*pool)->as_parallel_for();
    auto d = Decoder::create(*img, o);
    ASSERT_TRUE(d.ok());
    ASSERT_TRUE(d->decode(1).ok());  // warm-up: the pool's threads are running
    test::AllocCounter counter;
    ASSERT_TRUE(d->prefill(kPrompt.data() + 1, 6).ok());
    for (int i = 0; i < 5; i++) ASSERT_TRUE(d->decode(kPrompt[static_cast<size_t>(i)]).ok());
    EXPECT_EQ(counter.count(), 0) << "int8 prefill/decode allocated";
    EXPECT_NE(d->memory_report().find("int8_activations"), std::string::npos);
}

INSTANTIATE_TEST_SUITE_P(Schemes, Int8Decoder, ::testing::Values(0, 32),
                         [](const ::testing::TestParamInfo<int>& i) { return i.param == 0 ? std::string("per_channel") : "g" + std::to_string(i.param); });

}  // namespace
}  // namespace svla::runtime
