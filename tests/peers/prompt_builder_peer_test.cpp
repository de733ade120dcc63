// svla's PromptBuilder against the independent Python builder (tests/peers/prompt_peer.py) on seeded
// random episodes: 1–4 views, code grids from 1×1 to 3-digit sizes, windows of 1–6 observations,
// generations of 1–80 ids. The "1*H*W" ids come from svla's Qwen tokenizer here and from the digit
// rule of docs/model-formats.md §1.3 in the peer; the window logic here is a plain sliding window, the peer's
// the wrapper's two queues. (svla-policy's own window is checked by svla_policy_peer_test.sh.)
#include <gtest/gtest.h>

#include <cstdio>
#include <deque>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "runtime/prompt.h"
#include "runtime/text/qwen_tokenizer.h"
#include "runtime/vocab.h"
#include "tests/support/test_paths.h"

namespace svla::runtime {
namespace {

using nlohmann::json;

TEST(PromptBuilderPeer, RandomEpisodesMatchThePythonBuilder) {
    std::ifstream in(test::data_path("qwen_tiktoken/qwen.tiktoken"), std::ios::binary);
    const std::string ranks((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    auto tok = text::QwenTokenizer::load_emu3(ranks);
    ASSERT_TRUE(tok.ok()) << tok.message();
    const VocabLayout vocab = VocabLayout::emu3(2048);
    std::mt19937 rng(20260414);
    auto uniform = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
    const int sizes[] = {1, 2, 4, 8, 9, 10, 12, 16, 25, 32, 33, 100, 101};
    json episodes = json::array();
    int total_steps = 0;
    for (int e = 0; e < 150; e++) {
        const int n_views = uniform(1, 4), window = uniform(1, 6), steps = uniform(1, 8);
        std::vector<ImageBlockSpec> specs(static_cast<size_t>(n_views));
        json views = json::array();
        for (ImageBlockSpec& s : specs) {
            // Large grids only with few views and short episodes, to keep the file small.
            const int max_index = n_views * window > 6 ? 9 : 12;
            s.code_height = sizes[uniform(0, max_index)];
            s.code_width = sizes[uniform(0, max_index)];
            std::vector<uint32_t> ids;
            ASSERT_TRUE(tok->encode("1*" + std::to_string(s.code_height) + "*" + std::to_string(s.code_width), &ids).ok());
            s.meta_ids.assign(ids.begin(), ids.end());
            views.push_back({s.code_height, s.code_width});
        }
        auto builder = PromptBuilder::create(vocab, specs);
        ASSERT_TRUE(builder.ok()) << builder.message();
        std::vector<int32_t> instruction = {vocab.bos};
        for (int i = uniform(0, 30); i > 0; i--) instruction.push_back(uniform(0, 151642));
        struct Observation {
            std::vector<std::vector<int32_t>> codes;
            std::vector<int32_t> generated;
        };
        std::deque<Observation> history;
        json jsteps = json::array();
        for (int t = 0; t < steps; t++) {
            Observation o;
            for (const ImageBlockSpec& s : specs) {
                std::vector<int32_t> c(static_cast<size_t>(s.codes()));
                for (int32_t& x : c) x = uniform(0, 32767);
                o.codes.push_back(std::move(c));
            }
            for (int i = uniform(0, 79); i > 0; i--) o.generated.push_back(uniform(vocab.action_lm_first(), vocab.action_lm_last()));
            o.generated.push_back(vocab.eoa);
            history.push_back(std::move(o));
            if (static_cast<int>(history.size()) > window) history.pop_front();
            std::vector<PromptObservation> win(history.size());
            for (size_t i = 0; i < history.size(); i++) {
                for (int v = 0; v < n_views; v++) win[i].codes[v] = history[i].codes[v].data();
                win[i].generated = history[i].generated;
            }
            std::vector<int32_t> out(static_cast<size_t>(builder->prompt_length(instruction, win)));
            auto n = builder->build(instruction, win, out);
            ASSERT_TRUE(n.ok()) << n.message();
            jsteps.push_back({{"codes", history.back().codes}, {"generated", history.back().generated}, {"prompt", out}});
            total_steps++;
        }
        episodes.push_back({{"name", "random " + std::to_string(e)}, {"instruction_ids", instruction}, {"window", window},
                            {"views", views}, {"steps", jsteps}});
    }
    const std::string path = testing::TempDir() + "/prompt_peer_episodes.json";
    std::ofstream(path) << episodes.dump();
    const std::string cmd = "/usr/bin/python3 '" + test::repo_root() + "/tests/peers/prompt_peer.py' '" + path + "' 2>&1";
    FILE* p = popen(cmd.c_str(), "r");
    ASSERT_NE(p, nullptr);
    std::string output;
    char buf[4096];
    while (size_t got = fread(buf, 1, sizeof buf, p)) output.append(buf, got);
    const int status = pclose(p);
    int passed = -1, failed = -1;
    const size_t last = output.rfind("passed");
    ASSERT_NE(last, std::string::npos) << output;
    const size_t line = output.rfind('\n', last);
    std::sscanf(output.c_str() + (line == std::string::npos ? 0 : line + 1), "%d passed, %d failed", &passed, &failed);
    EXPECT_EQ(status, 0) << output.substr(0, 4000);
    EXPECT_EQ(failed, 0) << output.substr(0, 4000);
    EXPECT_EQ(passed, total_steps);
    std::printf("prompt peer: %d/%d steps of 150 random episodes agree\n", passed, total_steps);
}

}  // namespace
}  // namespace svla::runtime
