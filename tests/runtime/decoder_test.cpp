// The decoder on the real stories260K model: llama2.c's expected greedy text and the independent
// NumPy forward's token ids, prefill = decode, batch sizes, thread splits, the output mask, rewind,
// every weight dtype through linear(), bad input, and no heap allocation after start-up.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "runtime/decoder.h"
#include "runtime/llama2c_tokenizer.h"
#include "runtime/model_image.h"
#include "runtime/sampler.h"
#include "tests/support/alloc_counter.h"
#include "tests/support/test_paths.h"
#include "tools/convert/convert.h"
#include "tools/synthetic/synthetic.h"
#include "tools/generate/generate_text.h"

namespace svla::runtime {
namespace {

std::string read_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// The stories260K images, converted once per test binary.
const std::string& llama2c_image() {
    static const std::string path = [] {
        const std::string out = testing::TempDir() + "/stories260K_llama2c.svm";
        Status s = tools::convert_llama2c(test::data_path("stories260K/stories260K.bin"), test::data_path("stories260K/tok512.bin"), out);
        EXPECT_TRUE(s.ok()) << s.message();
        return out;
    }();
    return path;
}
const std::string& gguf_image() {
    static const std::string path = [] {
        const std::string out = testing::TempDir() + "/stories260K_gguf.svm";
        Status s = tools::convert_gguf(test::data_path("stories260K/stories260K.gguf"), out);
        EXPECT_TRUE(s.ok()) << s.message();
        return out;
    }();
    return path;
}

struct Loaded {
    ModelImage image;
    Decoder decoder;
};
Loaded load(const std::string& path, DecoderOptions o = {}) {
    auto img = ModelImage::open(path);
    EXPECT_TRUE(img.ok()) << img.message();
    auto d = Decoder::create(*img, o);
    EXPECT_TRUE(d.ok()) << d.message();
    return {std::move(img).value(), std::move(d).value()};
}

std::string greedy_text(const std::string& image_path, const std::string& prompt, int steps, bool token_by_token = false) {
    Loaded m = load(image_path);
    auto tok = Llama2cTokenizer::from_image(m.image);
    EXPECT_TRUE(tok.ok()) << tok.message();
    auto sampler = Sampler::create(m.decoder.vocab_size(), {0.0f, 0.9f, 1});
    std::string out;
    tools::GenerateOptions go;
    go.steps = steps;
    go.token_by_token_prompt = token_by_token;
    auto stats = tools::generate_text(m.decoder, *sampler, *tok, prompt, go, tools::string_sink(&out));
    EXPECT_TRUE(stats.ok()) << stats.message();
    return out;
}

TEST(Decoder, Stories260kGreedyTextIsLlama2cs) {
    const std::string e200 = read_file(test::data_path("stories260K/expected/run_t0_n200_noprompt.stdout.txt"));
    const std::string e256 = read_file(test::data_path("stories260K/expected/run_t0_n256_noprompt.stdout.txt"));
    const std::string e64 = read_file(test::data_path("stories260K/expected/run_t0_n64_prompt_once_upon_a_time.stdout.txt"));
    ASSERT_EQ(e200.size(), 465u);
    for (const std::string* image : {&llama2c_image(), &gguf_image()}) {
        EXPECT_EQ(greedy_text(*image, "", 200), e200) << *image;
        EXPECT_EQ(greedy_text(*image, "", 256), e256) << *image;
        EXPECT_EQ(greedy_text(*image, "Once upon a time", 64), e64) << *image;
        EXPECT_EQ(greedy_text(*image, "Once upon a time", 64, /*token_by_token=*/true), e64) << *image;
    }
}

TEST(Decoder, GreedyTokenIdsMatchTheIndependentNumpyForward) {
    const auto j = nlohmann::json::parse(read_file(test::data_path("stories260K/expected/greedy_token_ids.json")), nullptr, false);
    ASSERT_FALSE(j.is_discarded());
    const std::vector<int> want = j["bos_only_steps200"]["tokens_including_bos"].get<std::vector<int>>();
    ASSERT_GT(want.size(), 100u);
    Loaded m = load(llama2c_image());
    int token = want[0];
    for (size_t i = 1; i < want.size(); i++) {
        auto logits = m.decoder.decode(token);
        ASSERT_TRUE(logits.ok()) << logits.message();
        token = argmax(*logits, m.decoder.vocab_size());
        ASSERT_EQ(token, want[i]) << "position " << i;
    }
}

std::vector<float> all_decode_logits(Decoder& d, const std::vector<int32_t>& ids) {
    std::vector<float> out;
    for (int32_t id : ids) {
        auto l = d.decode(id);
        EXPECT_TRUE(l.ok()) << l.message();
        out.insert(out.end(), *l, *l + d.vocab_size());
    }
    return out;
}

const std::vector<int32_t> kPrompt = {1, 403, 407, 261, 378, 432, 383, 286, 261, 376, 298, 315, 421, 395, 317, 426, 338};

TEST(Decoder, PrefillInAnyBatchSizeGivesDecodesNumbers) {
    Loaded ref = load(llama2c_image());
    const std::vector<float> stepwise = all_decode_logits(ref.decoder, kPrompt);
    const int vocab = ref.decoder.vocab_size();
    const float* last = stepwise.data() + (kPrompt.size() - 1) * vocab;
    for (int batch : {1, 3, 16, 64}) {
        DecoderOptions o;
        o.max_batch = batch;
        Loaded m = load(llama2c_image(), o);
        auto l = m.decoder.prefill(kPrompt.data(), static_cast<int>(kPrompt.size()));
        ASSERT_TRUE(l.ok()) << l.message();
        EXPECT_EQ(m.decoder.position(), static_cast<int>(kPrompt.size()));
        for (int i = 0; i < vocab; i++) ASSERT_NEAR((*l)[i], last[i], 1e-5f * (1 + std::fabs(last[i]))) << "batch " << batch << " id " << i;
    }
}

// Blocked prefill attention (the default) against the decode kernel's row-by-row attention: the same
// logits within fp32 tolerance after a 150-id prompt prefilled in batches of 3, 16 and 64, in two
// calls (the second starts at position 70: whole 64-key blocks before the diagonal, the diagonal
// inside a block), then greedy continuations token for token identical.
TEST(Decoder, BlockedPrefillAttentionMatchesRowByRow) {
    for (const std::string* image : {&llama2c_image(), &gguf_image()})
        for (int batch : {3, 16, 64}) {
            DecoderOptions blocked_o, rows_o;
            blocked_o.max_batch = rows_o.max_batch = batch;
            rows_o.prefill_attention = PrefillAttention::kRowByRow;
            Loaded blocked = load(*image, blocked_o), rows = load(*image, rows_o);
            const int vocab = blocked.decoder.vocab_size(), n = 150, first = 70;
            std::vector<int32_t> prompt(n, 1);
            for (int i = 1; i < n; i++) prompt[static_cast<size_t>(i)] = kPrompt[static_cast<size_t>(i) % kPrompt.size()] + i % 7;
            ASSERT_TRUE(blocked.decoder.append(prompt.data(), first).ok());
            ASSERT_TRUE(rows.decoder.append(prompt.data(), first).ok());
            auto a = blocked.decoder.prefill(prompt.data() + first, n - first);
            auto b = rows.decoder.prefill(prompt.data() + first, n - first);
            ASSERT_TRUE(a.ok() && b.ok());
            for (int i = 0; i < vocab; i++) ASSERT_NEAR((*a)[i], (*b)[i], 1e-4f * (1 + std::fabs((*b)[i]))) << *image << " batch " << batch << " id " << i;
            int ta = argmax(*a, vocab), tb = argmax(*b, vocab);
            for (int step = 0; step < 48; step++) {
                ASSERT_EQ(ta, tb) << *image << " batch " << batch << " step " << step;
                auto la = blocked.decoder.decode(ta), lb = rows.decoder.decode(tb);
                ASSERT_TRUE(la.ok() && lb.ok());
                ta = argmax(*la, vocab);
                tb = argmax(*lb, vocab);
            }
        }
}

// A ParallelFor that cuts the work into ranges of `grain` and hands them to rotating worker ids, all
// on this thread: what a thread pool does, minus the threads.
struct FakePool {
    int workers;
    static void run(void* self, int n, int grain, ParallelFor::Task task, void* arg) {
        const int w = static_cast<FakePool*>(self)->workers;
        int worker = 0;
        for (int b = 0; b < n; b += grain, worker = (worker + 1) % w) task(arg, b, std::min(n, b + grain), worker);
    }
};

TEST(Decoder, ResultsDoNotDependOnHowTheWorkIsSplit) {
    Loaded ref = load(llama2c_image());
    const std::vector<float> inline_logits = all_decode_logits(ref.decoder, kPrompt);
    FakePool pool{3};
    DecoderOptions o;
    o.parallel = ParallelFor{&pool, FakePool::run, 3};
    Loaded m = load(llama2c_image(), o);
    EXPECT_EQ(all_decode_logits(m.decoder, kPrompt), inline_logits);  // bit for bit
    FakePool bigger{4};
    EXPECT_FALSE(m.decoder.set_parallel(ParallelFor{&bigger, FakePool::run, 4}).ok()) << "scratch is planned for 3 workers";
    EXPECT_TRUE(m.decoder.set_parallel(ParallelFor{}).ok());
}

TEST(Decoder, RewindKeepsThePrefix) {
    Loaded m = load(llama2c_image());
    const std::vector<float> first = all_decode_logits(m.decoder, kPrompt);
    ASSERT_TRUE(m.decoder.rewind(5).ok());
    const std::vector<int32_t> tail(kPrompt.begin() + 5, kPrompt.end());
    const std::vector<float> again = all_decode_logits(m.decoder, tail);
    const int vocab = m.decoder.vocab_size();
    EXPECT_EQ(std::vector<float>(first.begin() + 5 * vocab, first.end()), again);
    EXPECT_FALSE(m.decoder.rewind(100).ok());
}

// A tiny random model (f32) whose RoPE has dynamic NTK scaling above 16 positions (factor 2).
std::string dynamic_rope_image() {
    static const std::string path = [] {
        const std::string out = testing::TempDir() + "/tiny_dynamic_rope.svm";
        tools::SyntheticModel m;
        m.preset = "tiny-dynamic-rope";
        auto c = tools::synthetic_preset("tiny");
        EXPECT_TRUE(c.ok());
        m.config = *c;
        m.config.max_seq_len = 64;
        m.config.rope_scaling = RopeScaling::kDynamic;
        m.config.rope_scaling_factor = 2.0f;
        m.config.rope_max_positions = 16;
        m.scheme = quant::Scheme::kF32;
        Status s = tools::write_synthetic(m, out);
        EXPECT_TRUE(s.ok()) << s.message();
        return out;
    }();
    return path;
}

TEST(Decoder, DynamicRopeBaseFollowsTheLongestPassAndCachedKeysKeepTheirs) {
    Loaded m = load(dynamic_rope_image());
    const float theta = m.decoder.config().rope_theta;
    std::vector<int32_t> x(24);
    for (size_t i = 0; i < x.size(); i++) x[i] = static_cast<int32_t>(3 + (i * 37) % 200);
    // Below the threshold: the plain base, the table stays at max_position_embeddings.
    ASSERT_TRUE(m.decoder.prefill(x.data(), 12).ok());
    EXPECT_EQ(m.decoder.rope_base_of_position(11), theta);
    EXPECT_EQ(m.decoder.rope_table_length(), 16);
    // One pass to 20 (in batches): every position of it with the base of 20, 12 cached ones kept.
    const float b20 = m.decoder.rope_base_for(20);
    EXPECT_GT(b20, theta);
    ASSERT_TRUE(m.decoder.prefill(x.data() + 12, 8).ok());
    EXPECT_EQ(m.decoder.rope_base_of_position(11), theta);
    for (int p = 12; p < 20; p++) EXPECT_EQ(m.decoder.rope_base_of_position(p), b20) << p;
    EXPECT_EQ(m.decoder.rope_table_length(), 20);
    // Reuse: a pass to 20 would rotate the first 12 differently, so nothing of them is reusable; one to
    // 18 uses the table of 20 (it never shrinks), so positions 12.. would be — but 0..11 are not.
    EXPECT_EQ(m.decoder.rope_reusable_prefix(20, 20), 0);
    EXPECT_EQ(m.decoder.rope_base_for(18), b20);
    // After a rewind the table stays: a shorter sequence decoded again uses the base of 20.
    ASSERT_TRUE(m.decoder.rewind(0).ok());
    ASSERT_TRUE(m.decoder.prefill(x.data(), 20).ok());
    EXPECT_EQ(m.decoder.rope_reusable_prefix(20, 20), 20);
    EXPECT_EQ(m.decoder.rope_reusable_prefix(20, 21), 0);  // a longer pass moves the base again
    auto next = m.decoder.decode(x[20]);
    ASSERT_TRUE(next.ok());
    EXPECT_EQ(m.decoder.rope_base_of_position(20), m.decoder.rope_base_for(21));
    EXPECT_EQ(m.decoder.rope_base_of_position(19), b20);  // the cached key kept its rotation
}

TEST(Decoder, DynamicRopeReusingKeysOfAnotherBaseWouldChangeTheLogits) {
    // What the policy's KV reuse must not do: keep keys rotated with an older base. The logits of a
    // fresh pass (the reference's prefill) and of a pass over kept keys differ well beyond rounding.
    std::vector<int32_t> x(40);
    for (size_t i = 0; i < x.size(); i++) x[i] = static_cast<int32_t>(5 + (i * 53) % 250);
    Loaded fresh = load(dynamic_rope_image());
    ASSERT_TRUE(fresh.decoder.prefill(x.data(), 17).ok());  // the earlier step
    ASSERT_TRUE(fresh.decoder.rewind(0).ok());
    auto want = fresh.decoder.prefill(x.data(), 40);  // the next step's prompt, whole
    ASSERT_TRUE(want.ok());
    const std::vector<float> reference(*want, *want + fresh.decoder.vocab_size());
    Loaded kept = load(dynamic_rope_image());
    ASSERT_TRUE(kept.decoder.prefill(x.data(), 17).ok());
    EXPECT_EQ(kept.decoder.rope_reusable_prefix(17, 40), 0);
    auto stale = kept.decoder.prefill(x.data() + 17, 23);  // reuse regardless
    ASSERT_TRUE(stale.ok());
    float worst = 0, scale = 0;
    for (int i = 0; i < kept.decoder.vocab_size(); i++) {
        worst = std::max(worst, std::fabs((*stale)[i] - reference[i]));
        scale = std::max(scale, std::fabs(reference[i]));
    }
    EXPECT_GT(worst, 1e-4f * scale) << "fp32 rounding alone differs by ~1e-7 of the scale";
}

TEST(Decoder, AppendFillsTheCacheLikePrefill) {
    Loaded ref = load(llama2c_image());
    auto want = ref.decoder.prefill(kPrompt.data(), static_cast<int>(kPrompt.size()));
    ASSERT_TRUE(want.ok());
    const std::vector<float> last(*want, *want + ref.decoder.vocab_size());
    Loaded m = load(llama2c_image());
    ASSERT_TRUE(m.decoder.append(kPrompt.data(), static_cast<int>(kPrompt.size()) - 1).ok());
    EXPECT_EQ(m.decoder.position(), static_cast<int>(kPrompt.size()) - 1);
    auto got = m.decoder.decode(kPrompt.back());
    ASSERT_TRUE(got.ok());
    for (int i = 0; i < m.decoder.vocab_size(); i++) ASSERT_NEAR((*got)[i], last[i], 1e-5f * (1 + std::fabs(last[i])));
}

TEST(Decoder, OutputMaskComputesOnlyAllowedRows) {
    Loaded ref = load(llama2c_image());
    const std::vector<float> full = all_decode_logits(ref.decoder, kPrompt);
    Loaded m = load(llama2c_image());
    TokenMask mask(m.decoder.vocab_size());
    ASSERT_TRUE(mask.allow_range(300, 340).ok());
    ASSERT_TRUE(mask.allow(2).ok());
    ASSERT_TRUE(m.decoder.set_output_mask(&mask).ok());
    const std::vector<float> masked = all_decode_logits(m.decoder, kPrompt);
    const int vocab = m.decoder.vocab_size();
    for (size_t i = 0; i < masked.size(); i++) {
        const int id = static_cast<int>(i % vocab);
        if (mask.allows(id)) ASSERT_EQ(masked[i], full[i]) << id;
        else ASSERT_EQ(masked[i], -std::numeric_limits<float>::infinity()) << id;
    }
    TokenMask wrong(7);
    EXPECT_FALSE(m.decoder.set_output_mask(&wrong).ok());
}

TEST(Decoder, RefusesBadTokensFullContextsAndSmallBudgets) {
    DecoderOptions o;
    o.max_context = 8;
    Loaded m = load(llama2c_image(), o);
    auto bad = m.decoder.decode(512);
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(std::string(bad.message()).find("token id 512 is outside the vocabulary of 512"), std::string::npos);
    EXPECT_FALSE(m.decoder.decode(-1).ok());
    EXPECT_EQ(m.decoder.position(), 0);
    std::vector<int32_t> nine(9, 1);
    auto full = m.decoder.prefill(nine.data(), 9);
    ASSERT_FALSE(full.ok());
    EXPECT_EQ(full.error().code(), ErrorCode::kOutOfMemory);
    EXPECT_EQ(m.decoder.position(), 0);

    auto img = ModelImage::open(llama2c_image());
    ASSERT_TRUE(img.ok());
    DecoderOptions tight;
    tight.memory_budget = 1000;
    auto d = Decoder::create(*img, tight);
    ASSERT_FALSE(d.ok());
    EXPECT_EQ(d.error().code(), ErrorCode::kOutOfMemory);
    EXPECT_NE(std::string(d.message()).find("memory budget of 1000 B is below"), std::string::npos);
}

TEST(Decoder, DecodeAndPrefillAllocateNothingAfterStartUp) {
    Loaded m = load(llama2c_image());
    auto sampler = Sampler::create(m.decoder.vocab_size(), {0.8f, 0.9f, 42});
    ASSERT_TRUE(sampler.ok());
    TokenMask mask(m.decoder.vocab_size());
    ASSERT_TRUE(mask.allow_range(3, 500).ok());
    int64_t allocations;
    {
        test::AllocCounter counter;
        auto l = m.decoder.prefill(kPrompt.data(), static_cast<int>(kPrompt.size()));
        ASSERT_TRUE(l.ok());
        int next = *sampler->sample(*l, &mask);
        for (int i = 0; i < 100; i++) {
            l = m.decoder.decode(next);
            ASSERT_TRUE(l.ok());
            next = *sampler->sample(*l, &mask);
        }
        ASSERT_TRUE(m.decoder.rewind(0).ok());
        ASSERT_TRUE(m.decoder.prefill(kPrompt.data(), static_cast<int>(kPrompt.size())).ok());
        allocations = counter.count();
    }
    EXPECT_EQ(allocations, 0) << "prefill, 100 decode steps with sampling and a second prefill allocated";
}

TEST(Decoder, MemoryPlanSharesActivationsAndReportsUse) {
    auto img = ModelImage::open(llama2c_image());
    ASSERT_TRUE(img.ok());
    DecoderOptions o;
    o.max_context = 256;
    auto plan = Decoder::plan(*img, o);
    ASSERT_TRUE(plan.ok());
    EXPECT_EQ(plan->kv_bytes_per_position, 2u * 5 * 32 * 4);
    EXPECT_EQ(plan->kv_cache_bytes, 256u * plan->kv_bytes_per_position);
    EXPECT_LT(plan->activation_bytes, plan->activation_unshared_bytes);
    // No two buffers that are live at the same step share bytes.
    for (const PlannedBuffer& a : plan->activations)
        for (const PlannedBuffer& b : plan->activations) {
            if (&a == &b || a.last < b.first || b.last < a.first) continue;
            EXPECT_TRUE(a.offset + a.bytes <= b.offset || b.offset + b.bytes <= a.offset) << a.name << " / " << b.name;
        }
    Loaded m = load(llama2c_image(), o);
    ASSERT_TRUE(m.decoder.prefill(kPrompt.data(), 10).ok());
    const std::string report = m.decoder.memory_report();
    EXPECT_NE(report.find("kv_cache"), std::string::npos) << report;
    EXPECT_NE(report.find("12.50 KiB"), std::string::npos) << report;  // 10 positions × 1280 B used of the KV cache
}

// Every weight dtype linear() dispatches: an image whose matrices are f16 / bf16 / q8_0 / i8 gives
// exactly the logits of an fp32 image holding the dequantised values.
TEST(Decoder, EveryWeightDtypeMatchesItsDequantisedFp32Twin) {
    auto src = ModelImage::open(llama2c_image());
    ASSERT_TRUE(src.ok());
    for (DType dtype : {DType::kF16, DType::kBF16, DType::kQ8_0, DType::kI8}) {
        ModelImageWriter quantised, twin;
        auto cfg = LlamaConfig::from_image(*src);
        ASSERT_TRUE(cfg.ok());
        cfg->write_to(quantised);
        cfg->write_to(twin);
        for (const TensorView& t : src->tensors()) {
            const std::string name(t.name);
            if (t.spec.shape.n_dims != 2 || (dtype == DType::kQ8_0 && t.cols() % 32 != 0)) {
                ASSERT_TRUE(quantised.add_tensor_copy(name, t.spec, t.data, t.size).ok());
                ASSERT_TRUE(twin.add_tensor_copy(name, t.spec, t.data, t.size).ok());
                continue;
            }
            const int64_t rows = t.rows(), cols = t.cols();
            std::vector<float> w(static_cast<size_t>(rows * cols));
            dequantize_rows(t, 0, rows, w.data());
            TensorSpec s = t.spec;
            s.dtype = dtype;
            std::vector<uint8_t> bytes(tensor_data_size(s));
            std::vector<float> scales;
            if (dtype == DType::kF16 || dtype == DType::kBF16) {
                for (size_t i = 0; i < w.size(); i++) {
                    const uint16_t h = dtype == DType::kF16 ? f32_to_f16(w[i]) : f32_to_bf16(w[i]);
                    std::memcpy(bytes.data() + 2 * i, &h, 2);
                }
            } else if (dtype == DType::kQ8_0) {
                for (size_t b = 0; b < w.size() / 32; b++) {
                    BlockQ8_0 blk;
                    float amax = 0;
                    for (int i = 0; i < 32; i++) amax = std::max(amax, std::fabs(w[b * 32 + i]));
                    const float d = amax / 127.0f;
                    blk.scale_f16 = f32_to_f16(d);
                    for (int i = 0; i < 32; i++) blk.q[i] = int8_t(d ? std::lround(w[b * 32 + i] / d) : 0);
                    std::memcpy(bytes.data() + b * sizeof blk, &blk, sizeof blk);
                }
            } else {
                s.scheme = QuantScheme::kPerRowSymmetric;
                bytes.resize(static_cast<size_t>(rows * cols));
                for (int64_t r = 0; r < rows; r++) {
                    float amax = 0;
                    for (int64_t c = 0; c < cols; c++) amax = std::max(amax, std::fabs(w[r * cols + c]));
                    const float d = amax / 127.0f;
                    scales.push_back(d);
                    for (int64_t c = 0; c < cols; c++) bytes[r * cols + c] = uint8_t(int8_t(d ? std::lround(w[r * cols + c] / d) : 0));
                }
            }
            ASSERT_TRUE(quantised.add_tensor_copy(name, s, bytes.data(), bytes.size(), scales.empty() ? nullptr : scales.data(),
                                                  scales.size() * 4).ok()) << name;
            // The twin holds the values the quantised tensor stands for.
            TensorView qv;
            qv.spec = s;
            qv.data = bytes.data();
            qv.aux = reinterpret_cast<const uint8_t*>(scales.data());
            std::vector<float> deq(w.size());
            dequantize_rows(qv, 0, rows, deq.data());
            TensorSpec f = t.spec;
            f.dtype = DType::kF32;
            ASSERT_TRUE(twin.add_tensor_copy(name, f, deq.data(), deq.size() * 4).ok());
        }
        auto qb = quantised.write_to_memory();
        auto tb = twin.write_to_memory();
        ASSERT_TRUE(qb.ok() && tb.ok());
        auto qi = ModelImage::from_memory(qb->data(), qb->size());
        auto ti = ModelImage::from_memory(tb->data(), tb->size());
        ASSERT_TRUE(qi.ok()) << qi.message();
        ASSERT_TRUE(ti.ok()) << ti.message();
        auto qd = Decoder::create(*qi);
        auto td = Decoder::create(*ti);
        ASSERT_TRUE(qd.ok()) << qd.message();
        ASSERT_TRUE(td.ok()) << td.message();
        EXPECT_EQ(all_decode_logits(*qd, kPrompt), all_decode_logits(*td, kPrompt)) << dtype_name(dtype);
    }
}

}  // namespace
}  // namespace svla::runtime
