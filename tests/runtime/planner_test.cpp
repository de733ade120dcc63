// Planner mode on a synthetic StructVLA image (real vocabulary and tokenizer, random 2-layer LM): the
// INTERLEAVE prompt's layout, greedy generation equal to a full re-prefill at every token (the KV
// cache and the prefix between frames), top-k 1 = greedy, seeded sampling repeatable, no allocation
// per plan, refusals. (Against PyTorch on the mini model: tests/peers/planner_torch_test.sh.)
// svla-test: cross-first-cpu (each case creates LM decoders over the 184 622-id vocabulary; the kernels have their own per-CPU tests)
#include <gtest/gtest.h>

#include <vector>

#include "runtime/decoder.h"
#include "runtime/model_image.h"
#include "runtime/planner.h"
#include "runtime/vocab.h"
#include "tests/runtime/policy_models.h"
#include "tests/support/alloc_counter.h"

namespace svla::runtime {
namespace {

constexpr int kSide = 4;  // 32×32 views: 4×4 codes
// Qwen's digits are 15..24 and '*' is 9: "1*4*4" and "2*4*4".
const std::vector<int32_t> kMeta1 = {16, 9, 19, 9, 19};
const std::vector<int32_t> kMeta2 = {17, 9, 19, 9, 19};

struct Fixture {
    std::string path = test::policy_image("bridge", 32, 11, quant::Scheme::kF32);
    ModelImage image = std::move(ModelImage::open(path)).value();
    VocabLayout vocab = std::move(VocabLayout::from_image(image)).value();

    Planner make(PlannerSampling sampling = {}, int max_frames = 2) {
        PlannerOptions o;
        o.code_width = o.code_height = kSide;
        o.max_context_frames = 2;
        o.max_frames = max_frames;
        o.sampling = sampling;
        auto p = Planner::create(image, o);
        EXPECT_TRUE(p.ok()) << p.message();
        Planner planner = std::move(p).value();
        EXPECT_TRUE(planner.set_instruction("put carrot on plate").ok());
        return planner;
    }
};

std::vector<int32_t> context_codes(int seed) {
    std::vector<int32_t> c(kSide * kSide);
    for (int i = 0; i < kSide * kSide; i++) c[i] = (seed * 7919 + i * 104729) % 32768;
    return c;
}

PlannerSampling greedy() {
    PlannerSampling s;
    s.greedy = true;
    return s;
}

TEST(Planner, ThePromptIsInterleaveAsTheReferenceBuildsIt) {
    Fixture f;
    Planner p = f.make(greedy());
    const auto a = context_codes(1), b = context_codes(2);
    const int32_t* ctx[2] = {a.data(), b.data()};
    std::vector<int32_t> out(2 * kSide * kSide);
    ASSERT_TRUE(p.plan(ctx, 2, 1, out.data(), out.size()).ok());
    std::vector<int32_t> prompt(p.prompt_ids(), p.prompt_ids() + p.prompt_length());
    ASSERT_EQ(prompt[0], f.vocab.bos);
    // bos <instruction> boi "2*4*4" img <a> eof <b> eof eoi boi "1*4*4" img  (two context frames, one asked)
    std::vector<int32_t> tail = {f.vocab.boi};
    tail.insert(tail.end(), kMeta2.begin(), kMeta2.end());
    tail.push_back(f.vocab.img);
    for (int32_t c : a) tail.push_back(f.vocab.visual_id(c));
    tail.push_back(f.vocab.eof);
    for (int32_t c : b) tail.push_back(f.vocab.visual_id(c));
    tail.push_back(f.vocab.eof);
    tail.push_back(f.vocab.eoi);
    tail.push_back(f.vocab.boi);
    tail.insert(tail.end(), kMeta1.begin(), kMeta1.end());
    tail.push_back(f.vocab.img);
    ASSERT_GT(prompt.size(), tail.size() + 1);
    EXPECT_EQ(std::vector<int32_t>(prompt.end() - tail.size(), prompt.end()), tail);
    for (int32_t c : out) EXPECT_TRUE(c >= 0 && c < 32768);
}

TEST(Planner, GreedyEqualsAFullPrefillAtEveryToken) {
    Fixture f;
    Planner p = f.make(greedy());
    const auto a = context_codes(3);
    const int32_t* ctx[1] = {a.data()};
    std::vector<int32_t> out(2 * kSide * kSide);
    ASSERT_TRUE(p.plan(ctx, 1, 2, out.data(), out.size()).ok());
    // The same sequence by hand: the whole prompt again before every token, the prefix after frame 1.
    std::vector<int32_t> ids(p.prompt_ids(), p.prompt_ids() + p.prompt_length());
    DecoderOptions d;
    d.max_context = 512;
    auto dec = Decoder::create(f.image, d);
    ASSERT_TRUE(dec.ok()) << dec.message();
    for (int i = 0; i < 2 * kSide * kSide; i++) {
        if (i == kSide * kSide) {
            for (int32_t id : {f.vocab.eof, f.vocab.eoi, f.vocab.boi}) ids.push_back(id);
            ids.insert(ids.end(), kMeta1.begin(), kMeta1.end());
            ids.push_back(f.vocab.img);
        }
        ASSERT_TRUE(dec->rewind(0).ok());
        auto logits = dec->prefill(ids.data(), static_cast<int>(ids.size()));
        ASSERT_TRUE(logits.ok());
        int best = 0;
        for (int c = 1; c < 32768; c++)
            if ((*logits)[f.vocab.visual_base + c] > (*logits)[f.vocab.visual_base + best]) best = c;
        ASSERT_EQ(out[i], best) << "token " << i;
        ids.push_back(f.vocab.visual_id(best));
    }
}

TEST(Planner, TopKOneIsGreedyAndSeededSamplingRepeats) {
    Fixture f;
    PlannerSampling one;
    one.top_k = 1;
    Planner g = f.make(greedy()), k1 = f.make(one);
    PlannerSampling s;
    s.seed = 5;
    Planner sampled = f.make(s);
    const auto a = context_codes(4);
    const int32_t* ctx[1] = {a.data()};
    std::vector<int32_t> x(2 * kSide * kSide), y(x.size()), z(x.size()), w(x.size());
    ASSERT_TRUE(g.plan(ctx, 1, 2, x.data(), x.size()).ok());
    ASSERT_TRUE(k1.plan(ctx, 1, 2, y.data(), y.size()).ok());
    EXPECT_EQ(x, y);
    ASSERT_TRUE(sampled.plan(ctx, 1, 2, z.data(), z.size()).ok());
    {
        test::AllocCounter counter;
        ASSERT_TRUE(sampled.plan(ctx, 1, 2, w.data(), w.size()).ok());
        EXPECT_EQ(counter.count(), 0) << "a plan allocated";
    }
    EXPECT_EQ(z, w) << "the same seed gives the same frames";
    EXPECT_NE(z, x) << "sampling at temperature 0.7 from 1024 candidates should not be the argmax everywhere";
    EXPECT_EQ(sampled.timing().tokens, 2 * kSide * kSide);
}

TEST(Planner, RefusesBadInputs) {
    Fixture f;
    PlannerOptions o;
    o.code_width = o.code_height = kSide;
    auto fresh = Planner::create(f.image, o);
    ASSERT_TRUE(fresh.ok()) << fresh.message();
    auto a = context_codes(5);
    const int32_t* ctx[1] = {a.data()};
    std::vector<int32_t> out(kSide * kSide * 9);
    EXPECT_EQ(fresh->plan(ctx, 1, 1, out.data(), out.size()).code(), ErrorCode::kState) << "no instruction yet";
    Planner p = f.make(greedy());
    EXPECT_EQ(p.plan(ctx, 1, 3, out.data(), out.size()).code(), ErrorCode::kInvalidArgument) << "more frames than planned";
    EXPECT_EQ(p.plan(ctx, 3, 1, out.data(), out.size()).code(), ErrorCode::kInvalidArgument) << "more context than planned";
    EXPECT_EQ(p.plan(ctx, 1, 2, out.data(), kSide * kSide).code(), ErrorCode::kInvalidArgument) << "no room";
    a[3] = 32768;
    EXPECT_EQ(p.plan(ctx, 1, 1, out.data(), out.size()).code(), ErrorCode::kInvalidArgument) << "code outside the codebook";
    PlannerOptions bad = o;
    bad.sampling.temperature = 0.0f;
    EXPECT_EQ(Planner::create(f.image, bad).error().code(), ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace svla::runtime
