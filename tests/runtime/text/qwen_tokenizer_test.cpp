// Emu3's text tokenizer on the real Qwen ranks, plus malformed rank files and synthetic vocabularies.
// Expected ids marked "tiktoken" were produced by the npm tiktoken peer (tests/peers/tiktoken_peer.mjs),
// which checks thousands more strings in `make test`.
#include "runtime/text/qwen_tokenizer.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "runtime/text/emu3_vocab.h"
#include "tests/runtime/text/fixtures.h"

namespace svla::runtime::text {
namespace {

using Ids = std::vector<uint32_t>;

Ids encode(const std::string& s) {
    Result<Ids> r = test::qwen().encode(s);
    EXPECT_TRUE(r.ok()) << r.message();
    return r.ok() ? *r : Ids{};
}

std::string decode(const Ids& ids) {
    std::string out;
    Status st = test::qwen().decode(ids, &out);
    EXPECT_TRUE(st.ok()) << st.message();
    return out;
}

TEST(QwenTokenizer, LoadsTheQwenRanksWithEmu3Specials) {
    const QwenTokenizer& tok = test::qwen();
    EXPECT_EQ(tok.rank_count(), emu3::kQwenRankCount);
    EXPECT_EQ(tok.vocab_size(), emu3::kVocabSize);
    EXPECT_EQ(tok.rank_bytes(0), "!");
    EXPECT_EQ(tok.rank_bytes(151642), "\xe2\xbd\x97");  // last line of the file: 4r2X
}

TEST(QwenTokenizer, ImageMetaTextIds) {
    // docs/model-formats.md §1.3: '*' = 9, '0'..'9' = 15..24; the meta text "1*H*W" is one id per character.
    EXPECT_EQ(encode("*"), (Ids{9}));
    for (int d = 0; d <= 9; d++) EXPECT_EQ(encode(std::to_string(d)), (Ids{15u + d}));
    EXPECT_EQ(encode("1*25*25"), (Ids{16, 9, 17, 20, 9, 17, 20}));
}

TEST(QwenTokenizer, KnownInstructionIds) {
    EXPECT_EQ(encode("put carrot on plate"), (Ids{628, 74194, 389, 11968}));  // tiktoken
    EXPECT_EQ(encode("<|extra_203|>pick up the <|visual token 000123|> block"),
              (Ids{151849, 29245, 705, 279, 220, 151977, 2504}));  // tiktoken
}

TEST(QwenTokenizer, SpecialTokensMatchTheEmu3Layout) {
    const QwenTokenizer& tok = test::qwen();
    struct Named { const char* text; uint32_t id; };
    for (Named n : {Named{"<|endoftext|>", emu3::kEndOfText}, Named{"<|extra_196|>", emu3::kBot},
                    Named{"<|extra_197|>", emu3::kEot}, Named{"<|extra_198|>", emu3::kBoa},
                    Named{"<|extra_199|>", emu3::kEoa}, Named{"<|extra_200|>", emu3::kEol},
                    Named{"<|extra_201|>", emu3::kEof}, Named{"<|extra_203|>", emu3::kBos},
                    Named{"<|extra_204|>", emu3::kEos}, Named{"<|image token|>", emu3::kImg},
                    Named{"<|image start|>", emu3::kBoi}, Named{"<|image end|>", emu3::kEoi},
                    Named{"<|visual token 000000|>", emu3::kFirstVisual},
                    Named{"<|visual token 032767|>", emu3::kVocabSize - 1}}) {
        Result<uint32_t> id = tok.special_id(n.text);
        ASSERT_TRUE(id.ok()) << n.text;
        EXPECT_EQ(*id, n.id) << n.text;
        EXPECT_EQ(encode(n.text), (Ids{n.id})) << n.text;
        EXPECT_EQ(decode({n.id}), n.text);
    }
    EXPECT_FALSE(tok.special_id("<|extra_205|>").ok());
    EXPECT_EQ(emu3::kFastLmBase, 151642u);
}

TEST(QwenTokenizer, SpecialsSplitTheTextAndLookAlikesDoNot) {
    Ids a = encode("a<|extra_199|>b");
    ASSERT_EQ(a.size(), 3u);
    EXPECT_EQ(a[1], emu3::kEoa);
    EXPECT_EQ(a[0], encode("a")[0]);
    // Not specials: out of range, wrong case, unclosed. The "<|" of "<|<|extra_198|>" is text.
    for (const char* s : {"<|extra_205|>", "<|EXTRA_198|>", "<|extra_198", "<|visual token 32768|>"}) {
        for (uint32_t id : encode(s)) EXPECT_LT(id, emu3::kQwenRankCount) << s;
    }
    Ids nested = encode("<|<|extra_198|>");
    EXPECT_EQ(nested.back(), emu3::kBoa);
    EXPECT_EQ(decode(nested), "<|<|extra_198|>");
}

TEST(QwenTokenizer, NormalisesToNfcFirst) {
    EXPECT_EQ(encode("cafe\xcc\x81"), encode("caf\xc3\xa9"));                    // e + combining acute
    EXPECT_EQ(encode("\xe2\x84\xab"), encode("\xc3\x85"));                      // Angstrom sign -> Å
    EXPECT_EQ(encode("\xe1\x84\x80\xe1\x85\xa1"), encode("\xea\xb0\x80"));      // jamo -> 가
    EXPECT_EQ(decode(encode("A\xcc\x8angstro\xcc\x88m")), "\xc3\x85ngstr\xc3\xb6m");
}

TEST(QwenTokenizer, EmptyAndNul) {
    EXPECT_TRUE(encode("").empty());
    std::string nul("a\0b", 3);
    EXPECT_EQ(decode(encode(nul)), nul);
}

TEST(QwenTokenizer, InvalidUtf8IsAnErrorNamingTheFault) {
    struct Case { std::string text; const char* fault; };
    for (const Case& c : {Case{"put \x80 down", "stray continuation byte at byte 4"},
                          Case{"cup\xc3", "dangling lead byte at byte 3"},
                          Case{"a\xed\xa0\x80z", "malformed sequence at byte 1"},
                          Case{"\xff", "malformed sequence at byte 0"}}) {
        std::vector<uint32_t> ids;
        Status st = test::qwen().encode(c.text, &ids);
        ASSERT_FALSE(st.ok());
        EXPECT_EQ(st.code(), ErrorCode::kInvalidArgument);
        EXPECT_NE(std::string(st.message()).find(c.fault), std::string::npos) << st.message();
        EXPECT_TRUE(ids.empty());
    }
}

TEST(QwenTokenizer, BridgeInstructionsRoundTrip) {
    nlohmann::json eps = test::read_json("bridge_v1_octo_debug/episodes.json");
    int n = 0;
    for (const auto& e : eps["episodes"]) {
        std::string s = e["language_instruction"];
        Ids ids = encode(s);
        EXPECT_FALSE(ids.empty());
        EXPECT_EQ(decode(ids), s);
        for (uint32_t id : ids) EXPECT_LT(id, emu3::kQwenRankCount);
        n++;
    }
    EXPECT_EQ(n, 25);
}

TEST(QwenTokenizer, DecodeRejectsUnknownIds) {
    std::string out;
    Status st = test::qwen().decode(Ids{16, emu3::kVocabSize}, &out);
    EXPECT_FALSE(st.ok());
    EXPECT_NE(std::string(st.message()).find("token 1: id 184622"), std::string::npos) << st.message();
}

TEST(QwenTokenizer, LfAndCrlfFilesLoadAlike) {
    std::string crlf = test::read_data("qwen_tiktoken/qwen.tiktoken");
    std::string lf;
    lf.reserve(crlf.size());
    for (char c : crlf) if (c != '\r') lf.push_back(c);
    ASSERT_NE(lf.size(), crlf.size());
    Result<QwenTokenizer> tok = QwenTokenizer::load_emu3(lf);
    ASSERT_TRUE(tok.ok()) << tok.message();
    for (const char* s : {"open the drawer", "stack the blocks on top of each other", "  \r\n x 123"}) {
        EXPECT_EQ(*tok->encode(s), encode(s));
    }
}

// --- synthetic rank files

std::string b64(const std::string& bytes) {
    static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    size_t i = 0;
    for (; i + 2 < bytes.size(); i += 3) {
        uint32_t v = (uint8_t(bytes[i]) << 16) | (uint8_t(bytes[i + 1]) << 8) | uint8_t(bytes[i + 2]);
        for (int k = 3; k >= 0; k--) out += t[(v >> (6 * k)) & 63];
    }
    if (bytes.size() - i == 1) {
        uint32_t v = uint8_t(bytes[i]) << 16;
        out += t[v >> 18];
        out += t[(v >> 12) & 63];
        out += "==";
    } else if (bytes.size() - i == 2) {
        uint32_t v = (uint8_t(bytes[i]) << 16) | (uint8_t(bytes[i + 1]) << 8);
        out += t[v >> 18];
        out += t[(v >> 12) & 63];
        out += t[(v >> 6) & 63];
        out += '=';
    }
    return out;
}

// The 256 single bytes as ranks 0..255, then `extra` tokens from 256 on.
std::string rank_file(const std::vector<std::string>& extra) {
    std::string f;
    for (int b = 0; b < 256; b++) f += b64(std::string(1, char(b))) + " " + std::to_string(b) + "\n";
    for (size_t i = 0; i < extra.size(); i++) f += b64(extra[i]) + " " + std::to_string(256 + i) + "\n";
    return f;
}

TEST(QwenTokenizer, WholePieceIsTakenBeforeMerging) {
    // "abc" is a token but neither "ab" nor "bc" is: merging alone could never reach it; tiktoken takes the
    // whole piece first. "abcd" is not a token, so it falls back to merging: a b c d.
    Result<QwenTokenizer> tok = QwenTokenizer::load(rank_file({"abc"}), {});
    ASSERT_TRUE(tok.ok()) << tok.message();
    EXPECT_EQ(*tok->encode("abc"), (Ids{256}));
    EXPECT_EQ(*tok->encode("abcd"), (Ids{'a', 'b', 'c', 'd'}));
}

TEST(QwenTokenizer, MergesByRankOfTheConcatenatedBytes) {
    // bc = 256, ab = 257, bcd = 258, abc = 259.
    Result<QwenTokenizer> tok = QwenTokenizer::load(rank_file({"bc", "ab", "bcd", "abc"}), {});
    ASSERT_TRUE(tok.ok()) << tok.message();
    // "abcd": bc (256) before ab (257); then bcd (258) before abc (259); "abcd" itself is no token.
    EXPECT_EQ(*tok->encode("abcd"), (Ids{'a', 258}));
    EXPECT_EQ(*tok->encode("xabx"), (Ids{'x', 257, 'x'}));
}

TEST(QwenTokenizer, RejectsMalformedRankFiles) {
    struct Case { std::string file; const char* says; };
    std::string good = rank_file({});
    std::string no_byte = good.substr(good.find('\n') + 1);  // rank 0 missing
    const std::vector<Case> cases = {
        {"", "no tokens"},
        {good + "bad!base64 256\n", "line 257"},
        {good + "YQ 256\n", "line 257"},
        {good + "YWI= 256 junk\n", "line 257"},
        {good + "YWI=256\n", "line 257"},
        {good + "YWI= 300\n", "rank 300, but the file has 257 tokens"},
        {good + "YWI= 255\n", "rank 255 already given on line 256"},
        {good + "YQ== 256\n", "repeats rank 97"},
        {no_byte, "rank 255, but the file has 255 tokens"},
    };
    for (const Case& c : cases) {
        Result<QwenTokenizer> tok = QwenTokenizer::load(c.file, {});
        ASSERT_FALSE(tok.ok()) << c.says;
        EXPECT_EQ(tok.error().code(), ErrorCode::kCorrupt) << c.says;
        EXPECT_NE(std::string(tok.message()).find(c.says), std::string::npos) << tok.message();
    }
    // All 256 bytes must be present: replace byte 0x41 by a two-byte token at the same rank.
    std::string missing = good;
    std::string line65 = b64("A") + " 65\n";
    missing.replace(missing.find(line65), line65.size(), b64("AA") + " 65\n");
    Result<QwenTokenizer> tok = QwenTokenizer::load(missing, {});
    ASSERT_FALSE(tok.ok());
    EXPECT_NE(std::string(tok.message()).find("byte 0x41 has no rank"), std::string::npos) << tok.message();
    // Emu3 needs exactly 151 643 ranks.
    EXPECT_FALSE(QwenTokenizer::load_emu3(good).ok());
}

TEST(QwenTokenizer, RejectsBadSpecials) {
    std::string f = rank_file({});
    std::vector<SpecialToken> bad_form = {{"[EOS]", 300}};
    EXPECT_EQ(QwenTokenizer::load(f, bad_form).error().code(), ErrorCode::kUnsupported);
    std::vector<SpecialToken> inner = {{"<|a|>b|>", 300}};
    EXPECT_EQ(QwenTokenizer::load(f, inner).error().code(), ErrorCode::kUnsupported);
    std::vector<SpecialToken> in_ranks = {{"<|x|>", 10}};
    EXPECT_FALSE(QwenTokenizer::load(f, in_ranks).ok());
    std::vector<SpecialToken> twice = {{"<|x|>", 300}, {"<|x|>", 301}};
    EXPECT_FALSE(QwenTokenizer::load(f, twice).ok());
    std::vector<SpecialToken> same_id = {{"<|x|>", 300}, {"<|y|>", 300}};
    EXPECT_FALSE(QwenTokenizer::load(f, same_id).ok());
    std::vector<SpecialToken> ok = {{"<|x|>", 300}, {"<|y|>", 400}};
    Result<QwenTokenizer> tok = QwenTokenizer::load(f, ok);
    ASSERT_TRUE(tok.ok()) << tok.message();
    EXPECT_EQ(tok->vocab_size(), 401u);
    EXPECT_EQ(*tok->encode("a<|y|>"), (Ids{'a', 400}));
}

}  // namespace
}  // namespace svla::runtime::text
