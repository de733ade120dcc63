// svla tests — loading the bundled tokenizer data (tests/data/qwen_tiktoken, tests/data/fast_tokenizers)
// for the text and FAST tests.
#pragma once

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "runtime/fast/fast_tokenizer.h"
#include "runtime/text/qwen_tokenizer.h"
#include "tests/support/test_paths.h"

namespace svla::test {

inline std::string read_data(const std::string& rel) {
    std::ifstream in(data_path(rel), std::ios::binary);
    EXPECT_TRUE(in.good()) << "missing test data " << data_path(rel);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

inline nlohmann::json read_json(const std::string& rel) { return nlohmann::json::parse(read_data(rel)); }

// The Qwen tokenizer with Emu3's specials, loaded once per test binary (the file is 2.7 MB).
inline const runtime::text::QwenTokenizer& qwen() {
    static const runtime::text::QwenTokenizer tok = [] {
        auto r = runtime::text::QwenTokenizer::load_emu3(read_data("qwen_tiktoken/qwen.tiktoken"));
        if (!r.ok()) {
            std::fprintf(stderr, "cannot load the Qwen ranks: %s\n", r.message());
            std::abort();
        }
        return std::move(r).value();
    }();
    return tok;
}

inline Result<runtime::fast::FastTokenizer> load_fast(const std::string& name) {
    return runtime::fast::FastTokenizer::load(read_data("fast_tokenizers/" + name + "/tokenizer.json"),
                                     read_data("fast_tokenizers/" + name + "/processor_config.json"));
}

}  // namespace svla::test
