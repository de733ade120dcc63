// The pieces under the policy: the vocabulary layout keys and their checks, the prompt builder's
// layout and refusals, the policy.* keys, and the FAST grammar on all three UniVLA tokenizers.
#include <gtest/gtest.h>

#include <cstdlib>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "runtime/fast/fast_decoder.h"
#include "runtime/fast/fast_tokenizer.h"
#include "runtime/model_image.h"
#include "runtime/policy_config.h"
#include "runtime/policy_grammar.h"
#include "runtime/prompt.h"
#include "runtime/vocab.h"
#include "tests/runtime/policy_models.h"
#include "tests/support/alloc_counter.h"
#include "tests/support/test_paths.h"

namespace svla::runtime {
namespace {

// docs/model-formats.md §1.3 / §3.1, written out independently of VocabLayout::emu3.
TEST(VocabLayout, Emu3IsTheDocumentedLayout) {
    const VocabLayout v = VocabLayout::emu3(2048);
    EXPECT_EQ(v.vocab_size, 184622);
    EXPECT_EQ(v.text_rank_count, 151643u);
    EXPECT_EQ(v.bos, 151849);
    EXPECT_EQ(v.boi, 151852);
    EXPECT_EQ(v.img, 151851);
    EXPECT_EQ(v.eof, 151847);
    EXPECT_EQ(v.eoi, 151853);
    EXPECT_EQ(v.boa, 151844);
    EXPECT_EQ(v.eoa, 151845);
    EXPECT_EQ(v.pad, 151643);
    EXPECT_EQ(v.visual_id(0), 151854);
    EXPECT_EQ(v.visual_id(32767), 184621);
    EXPECT_EQ(v.action_lm_last(), 151642);
    EXPECT_EQ(v.action_lm_first(), 151642 - 2047);  // exactly 2048 ids, not the reference's 2049
    EXPECT_EQ(VocabLayout::emu3(1024).action_lm_first(), 150619);
    EXPECT_TRUE(v.validate().ok());
}

TEST(VocabLayout, RoundTripsThroughTheModelImage) {
    ModelImageWriter w;
    w.set_u32("arch.vocab_size", 184622);
    VocabLayout v = VocabLayout::emu3(1024);
    v.write_to(w);
    auto bytes = w.write_to_memory();
    ASSERT_TRUE(bytes.ok());
    auto img = ModelImage::from_memory(bytes->data(), bytes->size());
    ASSERT_TRUE(img.ok()) << img.message();
    auto back = VocabLayout::from_image(*img);
    ASSERT_TRUE(back.ok()) << back.message();
    EXPECT_EQ(back->boa, v.boa);
    EXPECT_EQ(back->action_count, 1024u);
    EXPECT_EQ(back->action_direction, fast::LmDirection::kDown);
    EXPECT_EQ(back->visual_count, 32768u);
}

TEST(VocabLayout, InconsistentLayoutsAreRefusedByName) {
    struct Case {
        const char* expect;
        void (*damage)(VocabLayout&);
    };
    const Case cases[] = {
        {"vocab.eoa_id", [](VocabLayout& v) { v.eoa = v.boa; }},
        {"vocab.boi_id", [](VocabLayout& v) { v.boi = 42; }},                          // a text rank, not a special
        {"vocab.img_id", [](VocabLayout& v) { v.img = 190000; }},                      // outside the vocabulary
        {"visual ids", [](VocabLayout& v) { v.visual_count = 40000; }},                // past the end
        {"visual id", [](VocabLayout& v) { v.eof = v.visual_base + 3; }},              // a special inside the visual range
        {"leave the vocabulary", [](VocabLayout& v) { v.action_count = 151644; }},     // counting down below 0
        {"also an action id", [](VocabLayout& v) { v.action_base = 151700; }},         // the range reaches the specials
        {"overlap the visual", [](VocabLayout& v) { v.action_direction = fast::LmDirection::kUp; v.action_base = 160000; }},
        {"fast.vocab_size", [](VocabLayout& v) { v.action_count = 0; }},
        {"vocab.text_rank_count", [](VocabLayout& v) { v.text_rank_count = 200000; }},
    };
    for (const Case& c : cases) {
        VocabLayout v = VocabLayout::emu3(2048);
        c.damage(v);
        Status s = v.validate();
        ASSERT_FALSE(s.ok()) << c.expect;
        EXPECT_NE(std::string(s.message()).find(c.expect), std::string::npos) << s.message();
    }
}

PromptBuilder builder(int views, int h, int w) {
    std::vector<ImageBlockSpec> specs(static_cast<size_t>(views));
    for (ImageBlockSpec& s : specs) {
        s.code_height = h;
        s.code_width = w;
        s.meta_ids = {16, 9, 17, 20, 9, 17, 20};  // "1*25*25"
    }
    auto b = PromptBuilder::create(VocabLayout::emu3(2048), specs);
    EXPECT_TRUE(b.ok()) << b.message();
    return *b;
}

TEST(PromptBuilder, ImageBlockLengthsAreMODELFORMATS) {
    // §1.4(b): H·W + 11 tokens for two-digit H, W; 636 for 25×25.
    PromptBuilder b = builder(2, 25, 25);
    EXPECT_EQ(b.image_block_length(0), 636);
    EXPECT_EQ(b.observation_length(), 2 * 636 + 1);
}

TEST(PromptBuilder, BuildsTheWindowAndRefusesWhatCannotBeAPrompt) {
    PromptBuilder b = builder(1, 2, 3);
    std::vector<int32_t> codes = {0, 1, 2, 3, 4, 32767};
    std::vector<int32_t> act = {151000, 151845};
    PromptObservation w[2];
    w[0].codes[0] = codes.data();
    w[0].generated = act;
    w[1].codes[0] = codes.data();
    const std::vector<int32_t> instr = {151849, 628};
    std::vector<int32_t> out(200);
    auto n = b.build(instr, w, out);
    ASSERT_TRUE(n.ok()) << n.message();
    out.resize(static_cast<size_t>(*n));
    std::vector<int32_t> block = {151852, 16, 9, 17, 20, 9, 17, 20, 151851, 151854, 151855, 151856, 151857, 151858, 184621, 151847, 151853, 151844};
    std::vector<int32_t> want = instr;
    want.insert(want.end(), block.begin(), block.end());
    want.insert(want.end(), act.begin(), act.end());
    want.insert(want.end(), block.begin(), block.end());
    EXPECT_EQ(out, want);
    EXPECT_EQ(b.prompt_length(instr, w), static_cast<int64_t>(want.size()));

    std::vector<int32_t> small(10);
    EXPECT_EQ(b.build(instr, w, small).error().code(), ErrorCode::kOutOfMemory);
    std::vector<int32_t> bad_codes = codes;
    bad_codes[2] = 32768;
    w[1].codes[0] = bad_codes.data();
    std::vector<int32_t> big(200);
    EXPECT_EQ(b.build(instr, w, big).error().code(), ErrorCode::kCorrupt);
    w[1].codes[0] = codes.data();
    w[0].generated = {};
    EXPECT_FALSE(b.build(instr, w, big).ok());  // a past observation without its actions
    EXPECT_FALSE(b.build(instr, {}, big).ok());
    ImageBlockSpec no_meta;
    no_meta.code_height = no_meta.code_width = 2;
    EXPECT_FALSE(PromptBuilder::create(VocabLayout::emu3(2048), {&no_meta, 1}).ok());
    // No allocation while building.
    w[0].generated = act;
    test::AllocCounter counter;
    for (int i = 0; i < 10; i++) (void)b.build(instr, w, big);
    EXPECT_EQ(counter.count(), 0);
}

TEST(PolicyConfig, RoundTripsAndRefusesWhatThePolicyCannotRun) {
    PolicyConfig c;
    c.profile = "libero";
    c.n_views = 2;
    c.view_names[0] = "agentview";
    c.view_names[1] = "wrist";
    c.view_width[0] = c.view_height[0] = c.view_width[1] = c.view_height[1] = 200;
    c.horizon = 10;
    c.max_new_tokens = 80;
    c.gripper = fast::GripperRule::kSign;
    c.norm_stats_key = "libero";
    ASSERT_TRUE(c.validate().ok());
    ModelImageWriter w;
    c.write_to(w);
    auto bytes = w.write_to_memory();
    ASSERT_TRUE(bytes.ok());
    auto img = ModelImage::from_memory(bytes->data(), bytes->size());
    ASSERT_TRUE(img.ok());
    auto back = PolicyConfig::from_image(*img);
    ASSERT_TRUE(back.ok()) << back.message();
    EXPECT_EQ(back->view_names[1], "wrist");
    EXPECT_EQ(back->view_height[1], 200);
    EXPECT_EQ(back->history, 4);
    EXPECT_EQ(back->gripper, fast::GripperRule::kSign);
    EXPECT_FALSE(back->synthetic);

    PolicyConfig bad = c;
    bad.proprio_dim = 8;
    EXPECT_EQ(bad.validate().code(), ErrorCode::kUnsupported);
    bad = c;
    bad.view_width[1] = 4;
    EXPECT_FALSE(bad.validate().ok());
    bad = c;
    bad.kind = "openvla";
    EXPECT_EQ(bad.validate().code(), ErrorCode::kUnsupported);
    bad = c;
    bad.history = 0;
    EXPECT_FALSE(bad.validate().ok());
    EXPECT_FALSE(parse_gripper_rule("sticky").ok());
}

// The real-franka settings as data: the wrapper's resize apart from the VQ size, crop, window 2,
// execute 2, float32 statistics, the 0/1 gripper — written, read back, and their refusals.
TEST(PolicyConfig, RealFrankaSettingsRoundTrip) {
    PolicyConfig c;
    c.profile = "real-franka";
    c.n_views = 2;
    c.view_names[0] = "front";
    c.view_names[1] = "wrist";
    c.view_width[0] = 256, c.view_height[0] = 144, c.resize_width[0] = 256, c.resize_height[0] = 144;
    c.view_width[1] = 240, c.view_height[1] = 136, c.resize_width[1] = 240, c.resize_height[1] = 135;
    const int crop[4] = {50, 20, 590, 430};
    for (int k = 0; k < 4; k++) c.crop[1][k] = crop[k];
    c.history = 2;
    c.horizon = 5;
    c.max_new_tokens = 100;
    c.gripper = fast::GripperRule::kOpenAboveHalf;
    c.norm_stats_key = "real_franka";
    c.norm_stats_float32 = true;
    c.execute_actions = 2;
    ASSERT_TRUE(c.validate().ok()) << c.validate().message();
    ModelImageWriter w;
    c.write_to(w);
    auto bytes = w.write_to_memory();
    ASSERT_TRUE(bytes.ok());
    auto img = ModelImage::from_memory(bytes->data(), bytes->size());
    ASSERT_TRUE(img.ok());
    auto back = PolicyConfig::from_image(*img);
    ASSERT_TRUE(back.ok()) << back.message();
    EXPECT_EQ(back->resize_height[1], 135);
    EXPECT_EQ(back->view_height[1], 136);
    EXPECT_EQ(back->crop[1][2], 590);
    EXPECT_EQ(back->crop[0][2], 0);
    EXPECT_EQ(back->history, 2);
    EXPECT_EQ(back->execute_actions, 2);
    EXPECT_EQ(back->stepping, "sync");
    EXPECT_TRUE(back->norm_stats_float32);
    EXPECT_TRUE(back->action_history);
    EXPECT_EQ(back->gripper, fast::GripperRule::kOpenAboveHalf);
    EXPECT_EQ(std::string(gripper_rule_name(back->gripper)), "open_above_half");

    PolicyConfig bad = c;
    bad.crop[0][2] = 10, bad.crop[0][0] = 20;  // right before left
    EXPECT_FALSE(bad.validate().ok());
    bad = c;
    bad.execute_actions = 6;  // more than K
    EXPECT_FALSE(bad.validate().ok());
    bad = c;
    bad.stepping = "eventually";
    EXPECT_FALSE(bad.validate().ok());
    bad = c;
    bad.resize_width[0] = 0;  // one side only
    EXPECT_FALSE(bad.validate().ok());
}

// The seed of tests/fuzz/policy_image_fuzz.cpp: the keys of a LIBERO policy image (no blobs or
// tensors). The committed file must be what the writers make now; SVLA_WRITE_FUZZ_SEEDS=1 rewrites it.
TEST(PolicyConfig, FuzzSeedIsWhatTheWritersWrite) {
    ModelImageWriter w;
    w.set_u32("arch.vocab_size", 184622);
    VocabLayout::emu3(2048).write_to(w);
    PolicyConfig c;
    c.profile = "libero";
    c.n_views = 2;
    c.view_names[0] = "agentview";
    c.view_names[1] = "wrist";
    c.view_width[0] = c.view_height[0] = c.view_width[1] = c.view_height[1] = 200;
    c.horizon = 10;
    c.max_new_tokens = 80;
    c.gripper = fast::GripperRule::kBridgeLateClose;
    c.norm_stats_key = "libero";
    c.write_to(w);
    auto bytes = w.write_to_memory();
    ASSERT_TRUE(bytes.ok());
    auto img = ModelImage::from_memory(bytes->data(), bytes->size());
    ASSERT_TRUE(img.ok());
    ASSERT_TRUE(VocabLayout::from_image(*img).ok());
    ASSERT_TRUE(PolicyConfig::from_image(*img).ok());
    const std::string path = test::repo_root() + "/tests/fuzz/corpus/policy_image/libero_keys.svm";
    if (std::getenv("SVLA_WRITE_FUZZ_SEEDS")) {
        ASSERT_TRUE(w.write(path).ok());
    }
    EXPECT_EQ(test::read_bytes(path), *bytes) << "rerun with SVLA_WRITE_FUZZ_SEEDS=1";
}

struct TokenizerCase {
    const char* folder;
    uint32_t horizon;
};

class FastGrammarTest : public testing::TestWithParam<TokenizerCase> {
protected:
    void SetUp() override {
        const std::string dir = std::string("fast_tokenizers/") + GetParam().folder;
        const auto tj = test::read_bytes(test::data_path(dir + "/tokenizer.json"));
        const auto pj = test::read_bytes(test::data_path(dir + "/processor_config.json"));
        auto t = fast::FastTokenizer::load(std::string_view(reinterpret_cast<const char*>(tj.data()), tj.size()),
                                           std::string_view(reinterpret_cast<const char*>(pj.data()), pj.size()));
        ASSERT_TRUE(t.ok()) << t.message();
        tok_.emplace(std::move(*t));
        shape_ = {GetParam().horizon, 7};
        auto d = fast::FastDecoder::create(*tok_, shape_);
        ASSERT_TRUE(d.ok());
        dec_.emplace(std::move(*d));
    }
    std::optional<fast::FastTokenizer> tok_;
    std::optional<fast::FastDecoder> dec_;
    fast::ChunkShape shape_;
};

TEST_P(FastGrammarTest, EverySequenceItAdmitsDecodesStrictly) {
    auto g = FastGrammar::create(*tok_, shape_, dec_->coefficient_limit());
    ASSERT_TRUE(g.ok()) << g.message();
    std::mt19937 rng(5);
    std::vector<double> chunk(shape_.values());
    for (int trial = 0; trial < 300; trial++) {
        g->reset();
        std::vector<uint32_t> ids;
        while (true) {
            std::vector<uint32_t> allowed;
            for (uint32_t id = 0; id < tok_->vocab_size(); id++)
                if (g->allows(id)) allowed.push_back(id);
            if (g->allows_end()) {
                EXPECT_TRUE(allowed.empty()) << "eoa is forced at K·D code points";
                break;
            }
            ASSERT_FALSE(allowed.empty()) << "a dead end after " << ids.size() << " tokens";
            const uint32_t pick = allowed[std::uniform_int_distribution<size_t>(0, allowed.size() - 1)(rng)];
            g->advance(pick);
            ids.push_back(pick);
            ASSERT_LE(g->code_points(), shape_.values());
        }
        EXPECT_EQ(g->code_points(), shape_.values());
        fast::DecodeStatus s = dec_->decode(ids, chunk);
        ASSERT_TRUE(s.ok()) << s.message();
    }
}

TEST_P(FastGrammarTest, ItRefusesWhatTheDecoderRefuses) {
    auto g = FastGrammar::create(*tok_, shape_, dec_->coefficient_limit());
    ASSERT_TRUE(g.ok());
    std::vector<double> chunk(shape_.values());
    // From the start: a token is admitted iff, alone, it is a prefix the decoder could finish — so
    // every single-token sequence the grammar refuses fails to decode in relaxed mode too, for a
    // reason other than its length.
    auto relaxed = fast::FastDecoder::create(*tok_, shape_, fast::LengthPolicy::kRelaxed);
    ASSERT_TRUE(relaxed.ok());
    int refused = 0;
    for (uint32_t id = 0; id < tok_->vocab_size(); id++) {
        const uint32_t one[1] = {id};
        fast::DecodeStatus s = relaxed->decode(one, chunk);
        if (g->allows(id)) {
            EXPECT_TRUE(s.ok() || s.fault == fast::DecodeFault::kDanglingLeadByte) << id << " " << s.message();
        } else {
            refused++;
            EXPECT_FALSE(s.ok() && relaxed->decoded_count() <= shape_.values()) << "token " << id << " decodes but was refused";
        }
    }
    EXPECT_GT(refused, 0);
    EXPECT_FALSE(g->allows(tok_->vocab_size()));
    test::AllocCounter counter;
    for (uint32_t id = 0; id < 64; id++) (void)g->allows(id);
    EXPECT_EQ(counter.count(), 0);
}

INSTANTIATE_TEST_SUITE_P(Tokenizers, FastGrammarTest,
                         testing::Values(TokenizerCase{"fast", 10}, TokenizerCase{"fast_bridge_t5_s50", 5},
                                         TokenizerCase{"fast_calvin_norm_a10_s50", 10}),
                         [](const testing::TestParamInfo<TokenizerCase>& i) {
                             std::string n = i.param.folder;
                             for (char& c : n)
                                 if (c == '_') c = 'x';
                             return n;
                         });

}  // namespace
}  // namespace svla::runtime
