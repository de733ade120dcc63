// The llama2.c tokenizer on tok512.bin: run.c's encode (dummy prefix, merges by score, byte
// fallback) and decode (BOS space strip, <0xHH> pieces, safe printing), and refusal of bad files.
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "runtime/llama2c_tokenizer.h"
#include "tests/support/test_paths.h"

namespace svla::runtime {
namespace {

std::vector<uint8_t> tok512() {
    std::ifstream in(test::data_path("stories260K/tok512.bin"), std::ios::binary);
    return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

Llama2cTokenizer load() {
    const std::vector<uint8_t> b = tok512();
    auto t = Llama2cTokenizer::parse(b.data(), b.size(), 512);
    EXPECT_TRUE(t.ok()) << t.message();
    return std::move(t).value();
}

TEST(Llama2cTokenizer, ParsesTok512) {
    const Llama2cTokenizer t = load();
    EXPECT_EQ(t.vocab_size(), 512);
    EXPECT_EQ(t.max_token_length(), 7u);
    EXPECT_EQ(t.piece(1), "\n<s>\n");
    EXPECT_EQ(t.piece(2), "\n</s>\n");
    EXPECT_EQ(t.piece(3 + 0x41), "<0x41>");
    EXPECT_EQ(t.score(259), -0.0f);
    EXPECT_EQ(t.score(511), -252.0f);
}

TEST(Llama2cTokenizer, EncodesAsRunC) {
    const Llama2cTokenizer t = load();
    std::vector<int32_t> ids;
    ASSERT_TRUE(t.encode("Once upon a time", true, false, &ids).ok());
    EXPECT_EQ(ids, (std::vector<int32_t>{1, 403, 407, 261, 378}));  // tests/data/stories260K/README.md
    ASSERT_TRUE(t.encode("", true, false, &ids).ok());
    EXPECT_EQ(ids, (std::vector<int32_t>{1}));
    ASSERT_TRUE(t.encode("", false, true, &ids).ok());
    EXPECT_EQ(ids, (std::vector<int32_t>{2}));
    // The independent NumPy run's prompt tokens start the same way.
    std::ifstream in(test::data_path("stories260K/expected/greedy_token_ids.json"));
    const auto j = nlohmann::json::parse(std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>()), nullptr, false);
    const auto want = j["prompt_once_upon_a_time_steps64"]["tokens_including_bos"].get<std::vector<int>>();
    EXPECT_EQ(std::vector<int>(want.begin(), want.begin() + 5), (std::vector<int>{1, 403, 407, 261, 378}));
}

TEST(Llama2cTokenizer, FallsBackToBytesForUnknownCodePoints) {
    const Llama2cTokenizer t = load();
    std::vector<int32_t> ids;
    // "ж" (D0 B6) and "😀" (F0 9F 98 80) are not pieces of tok512: their bytes become ids byte + 3.
    for (int i = 0; i < t.vocab_size(); i++) {
        ASSERT_NE(t.piece(i), "\xd0\xb6");
        ASSERT_NE(t.piece(i), "\xf0\x9f\x98\x80");
    }
    ASSERT_TRUE(t.encode("\xd0\xb6\xf0\x9f\x98\x80", false, false, &ids).ok());
    std::vector<int32_t> tail(ids.begin() + 1, ids.end());  // after the dummy-prefix space
    EXPECT_EQ(tail, (std::vector<int32_t>{0xd0 + 3, 0xb6 + 3, 0xf0 + 3, 0x9f + 3, 0x98 + 3, 0x80 + 3}));
    // A code point that is a piece stays one token.
    ASSERT_TRUE(t.encode("\xc3\xa9", false, false, &ids).ok());
    EXPECT_EQ(ids.size(), 2u);
    // A newline is not a piece either (tok512 has <0x0A>).
    ASSERT_TRUE(t.encode("a\nb", false, false, &ids).ok());
    EXPECT_NE(std::find(ids.begin(), ids.end(), 0x0a + 3), ids.end());
}

TEST(Llama2cTokenizer, DecodesAsRunC) {
    const Llama2cTokenizer t = load();
    EXPECT_EQ(t.decode(1, 403), "Once");        // after BOS the leading space goes
    EXPECT_EQ(t.decode(403, 407), " upon");     // otherwise it stays
    EXPECT_EQ(t.decode(5, 0x0a + 3), "\n");     // <0x0A> is the byte
    EXPECT_EQ(t.decode(5, 0x41 + 3), "A");
    EXPECT_EQ(t.decode(5, 0xe2 + 3), "\xe2");
    EXPECT_TRUE(Llama2cTokenizer::is_safe_to_print("\n"));
    EXPECT_TRUE(Llama2cTokenizer::is_safe_to_print("A"));
    EXPECT_TRUE(Llama2cTokenizer::is_safe_to_print(" upon"));
    EXPECT_FALSE(Llama2cTokenizer::is_safe_to_print("\x07"));  // BEL: a control byte is skipped
    EXPECT_FALSE(Llama2cTokenizer::is_safe_to_print("\xe2"));  // a lone high byte is skipped, as run.c does
    EXPECT_FALSE(Llama2cTokenizer::is_safe_to_print(""));
}

TEST(Llama2cTokenizer, SerializeReproducesTheFile) {
    const Llama2cTokenizer t = load();
    std::vector<std::string> pieces;
    std::vector<float> scores;
    for (int i = 0; i < t.vocab_size(); i++) {
        pieces.emplace_back(t.piece(i));
        scores.push_back(t.score(i));
    }
    EXPECT_EQ(Llama2cTokenizer::serialize(pieces, scores), tok512());
}

TEST(Llama2cTokenizer, RefusesFilesThatDoNotFit) {
    std::vector<uint8_t> b = tok512();
    EXPECT_FALSE(Llama2cTokenizer::parse(b.data(), b.size(), 513).ok()) << "file holds only 512 tokens";
    auto r = Llama2cTokenizer::parse(b.data(), b.size(), 511);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(std::string(r.message()).find("bytes left after 511 tokens"), std::string::npos) << r.message();
    EXPECT_FALSE(Llama2cTokenizer::parse(b.data(), 3, 512).ok());
    std::vector<uint8_t> bad = b;
    const int32_t huge = 1 << 30;
    std::memcpy(bad.data() + 8, &huge, 4);  // token 0's length
    EXPECT_FALSE(Llama2cTokenizer::parse(bad.data(), bad.size(), 512).ok());
    EXPECT_FALSE(Llama2cTokenizer::parse(b.data(), b.size(), 512, 600, 2).ok());
}

}  // namespace
}  // namespace svla::runtime
