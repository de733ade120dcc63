// FAST encode on the three UniVLA tokenizers: golden vectors, round trips, the BPE-stage gotchas
// (U+0085 is whitespace, missing base symbols vanish), and malformed tokenizer files.
#include "runtime/fast/fast_tokenizer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "runtime/fast/byte_level.h"
#include "runtime/fast/fast_decoder.h"
#include "tests/runtime/text/fixtures.h"

namespace svla::runtime::fast {
namespace {

using nlohmann::json;
using Ids = std::vector<uint32_t>;

struct Named {
    const char* name;
    uint32_t horizon;
};
const Named kTokenizers[] = {{"fast", 10}, {"fast_bridge_t5_s50", 5}, {"fast_calvin_norm_a10_s50", 10}};

FastTokenizer load(const char* name) {
    Result<FastTokenizer> t = test::load_fast(name);
    EXPECT_TRUE(t.ok()) << name << ": " << t.message();
    if (!t.ok()) std::abort();
    return std::move(t).value();
}

std::string bytes_of(const FastTokenizer& tok, const Ids& ids) {
    std::string out;
    for (uint32_t id : ids) out += tok.token_bytes(id);
    return out;
}

TEST(FastTokenizer, LoadsTheThreeUniVlaTokenizers) {
    struct Want { const char* name; double scale; int32_t min_token; uint32_t vocab; };
    for (Want w : {Want{"fast", 10, -354, 2048}, Want{"fast_bridge_t5_s50", 50, -112, 1024},
                   Want{"fast_calvin_norm_a10_s50", 50, -158, 1024}}) {
        FastTokenizer tok = load(w.name);
        EXPECT_EQ(tok.config().scale, w.scale) << w.name;
        EXPECT_EQ(tok.config().min_token, w.min_token) << w.name;
        EXPECT_EQ(tok.vocab_size(), w.vocab) << w.name;
    }
}

TEST(FastTokenizer, ByteLevelTable) {
    EXPECT_EQ(byte_level_char('!'), U'!');
    EXPECT_EQ(byte_level_char(0), 0x100u);
    EXPECT_EQ(byte_level_char(' '), 0x120u);  // 'Ġ'
    EXPECT_EQ(byte_level_char(0xAD), 0x143u);
    for (int b = 0; b < 256; b++) EXPECT_EQ(byte_level_byte(byte_level_char(uint8_t(b))), b);
    EXPECT_EQ(byte_level_byte(0x20), -1);
    EXPECT_EQ(byte_level_byte(0x144), -1);
}

TEST(FastTokenizer, RawAlphabetTokensDecodeToTheirOwnUtf8) {
    // Bridge id 0 is the raw character U+0000, outside the byte table: the Rust ByteLevel decoder emits its
    // UTF-8 (one 0x00 byte), as does the byte-level symbol 'Ā' (U+0100) for byte 0x00.
    FastTokenizer tok = load("fast_bridge_t5_s50");
    EXPECT_EQ(tok.token_text(0), std::string(1, '\0'));
    EXPECT_EQ(tok.token_bytes(0), std::string(1, '\0'));
    int raw = 0;
    for (uint32_t id = 0; id < tok.vocab_size(); id++) {
        std::string_view t = tok.token_text(id);
        if (t == "\xc2\x85") {
            EXPECT_EQ(tok.token_bytes(id), "\xc2\x85");  // raw U+0085 keeps its 2 bytes
        }
        if (t == "\xc4\x80") {
            EXPECT_EQ(tok.token_bytes(id), std::string(1, '\0'));  // 'Ā'
        }
        raw += t != tok.token_bytes(id) && (t.size() == 1 || (t.size() == 2 && uint8_t(t[0]) == 0xC2));
    }
    EXPECT_GT(raw, 0);
}

TEST(FastTokenizer, GoldenVectors) {
    json golden = test::read_json("fast_tokenizers/golden_vectors.json");
    for (Named n : kTokenizers) {
        FastTokenizer tok = load(n.name);
        const json& g = golden[n.name];
        ChunkShape shape{g["T"].get<uint32_t>(), 7};
        ASSERT_EQ(shape.horizon, n.horizon);
        std::vector<double> chunk;
        for (const auto& row : g["chunk"]) for (double v : row) chunk.push_back(v);
        std::vector<int32_t> q(shape.values());
        ASSERT_TRUE(tok.quantise(chunk, shape, q).ok());
        std::vector<char32_t> cps;
        ASSERT_TRUE(tok.code_points(q, &cps).ok());
        std::vector<char32_t> want_cps;
        for (int v : g["codepoints"]) want_cps.push_back(static_cast<char32_t>(v));
        EXPECT_EQ(cps, want_cps) << n.name;
        Result<Ids> ids = tok.encode(chunk, shape);
        ASSERT_TRUE(ids.ok()) << ids.message();
        EXPECT_EQ(*ids, g["ids"].get<Ids>()) << n.name;

        Result<FastDecoder> dec = FastDecoder::create(tok, shape);
        ASSERT_TRUE(dec.ok());
        std::vector<double> back(shape.values());
        ASSERT_TRUE(dec->decode(*ids, back).ok());
        double err = 0;
        for (size_t i = 0; i < back.size(); i++) err = std::max(err, std::fabs(back[i] - chunk[i]));
        EXPECT_NEAR(err, g["max_abs_err"].get<double>(), 1e-6) << n.name;
    }
}

// Smooth chunks in [-1, 1]; the round trip error is bounded by the quantisation step: each coefficient is
// off by at most 0.5/scale and the inverse DCT is orthonormal, so |error| <= sqrt(K) * 0.5 / scale.
TEST(FastTokenizer, RoundTripErrorWithinTheQuantisationBound) {
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u(-1, 1);
    for (Named n : kTokenizers) {
        FastTokenizer tok = load(n.name);
        ChunkShape shape{n.horizon, 7};
        Result<FastDecoder> dec = FastDecoder::create(tok, shape);
        ASSERT_TRUE(dec.ok());
        const double bound = std::sqrt(double(n.horizon)) * 0.5 / tok.config().scale;
        std::vector<double> chunk(shape.values()), back(shape.values());
        for (int c = 0; c < 200; c++) {
            for (uint32_t d = 0; d < 7; d++) {
                double a = u(rng), w = 0.1 + 0.4 * std::fabs(u(rng)), p = 3 * u(rng), off = 0.5 * u(rng);
                for (uint32_t t = 0; t < n.horizon; t++) {
                    chunk[t * 7 + d] = std::clamp(off + a * std::sin(w * t + p) * (c % 5 == 0 ? 3 : 1), -1.0, 1.0);
                }
            }
            Result<Ids> ids = tok.encode(chunk, shape);
            ASSERT_TRUE(ids.ok()) << ids.message();
            DecodeStatus st = dec->decode(*ids, back);
            ASSERT_TRUE(st.ok()) << n.name << " chunk " << c << ": " << st.message();
            for (size_t i = 0; i < back.size(); i++) ASSERT_LE(std::fabs(back[i] - chunk[i]), bound + 1e-12) << n.name;
        }
    }
}

TEST(FastTokenizer, RoundsHalfToEvenLikeNumpy) {
    // A constant chunk c over K=4 steps has X_0 = 2c: c = 0.0125, 0.0375 give X_0 * scale(10) = 0.25, 0.75;
    // c = 0.025 gives 0.5 -> 0 (even), c = 0.075 gives 1.5 -> 2, c = -0.025 gives -0.5 -> -0 (0).
    FastTokenizer tok = load("fast");
    ChunkShape shape{4, 1};
    struct Case { double c; int32_t q0; };
    for (Case k : {Case{0.025, 0}, Case{0.075, 2}, Case{0.125, 2}, Case{-0.025, 0}, Case{-0.075, -2}, Case{0.0375, 1}}) {
        std::vector<double> chunk(4, k.c);
        std::vector<int32_t> q(4);
        ASSERT_TRUE(tok.quantise(chunk, shape, q).ok());
        EXPECT_EQ(q[0], k.q0) << k.c;
        for (int i = 1; i < 4; i++) EXPECT_EQ(q[i], 0);
    }
}

TEST(FastTokenizer, NextLineIsWhitespaceForTheSplit) {
    // CALVIN: coefficient 0 is U+009E (an "other" character) and coefficient -25 is U+0085 (NEL). Oniguruma's
    // \s includes NEL, so U+009E U+0085 is two words and encodes as each does alone: [324, 411]
    // (tokenizers.js agrees once its regex uses \p{White_Space}). A JS \s leaves NEL "other", makes one
    // word of the two, and merges it differently: [325, 295], the same bytes.
    FastTokenizer tok = load("fast_calvin_norm_a10_s50");
    std::vector<char32_t> cps = {0x9E, 0x85};
    Ids all;
    ASSERT_TRUE(tok.encode_code_points(cps, &all).ok());
    Ids apart;
    for (char32_t c : cps) ASSERT_TRUE(tok.encode_code_points(std::vector<char32_t>{c}, &apart).ok());
    EXPECT_EQ(all, apart);
    EXPECT_EQ(all, (Ids{324, 411}));
    EXPECT_EQ(bytes_of(tok, all), bytes_of(tok, Ids{325, 295}));
}

TEST(FastTokenizer, BaseSymbolsMissingFromTheVocabVanish) {
    // The Bridge vocab has no symbols for bytes 0xE1..0xFF. U+1000 is E1 80 80: the lead byte is dropped
    // silently (no unk, no byte fallback), leaving the two continuation bytes.
    FastTokenizer tok = load("fast_bridge_t5_s50");
    Ids ids;
    ASSERT_TRUE(tok.encode_code_points(std::vector<char32_t>{0x1000}, &ids).ok());
    EXPECT_EQ(bytes_of(tok, ids), "\x80\x80");
    FastTokenizer full = load("fast");
    Ids ids_full;
    ASSERT_TRUE(full.encode_code_points(std::vector<char32_t>{0x1000}, &ids_full).ok());
    EXPECT_EQ(bytes_of(full, ids_full), "\xe1\x80\x80");
}

TEST(FastTokenizer, CodePointsClampBelowAndRejectWhatChrCannotTake) {
    FastTokenizer tok = load("fast");
    std::vector<char32_t> cps;
    ASSERT_TRUE(tok.code_points(std::vector<int32_t>{-10000, -354, 0, 100}, &cps).ok());
    EXPECT_EQ(cps, (std::vector<char32_t>{0, 0, 354, 454}));
    cps.clear();
    EXPECT_FALSE(tok.code_points(std::vector<int32_t>{0xD800 - 354}, &cps).ok());
    EXPECT_FALSE(tok.code_points(std::vector<int32_t>{0x110000}, &cps).ok());
}

TEST(FastTokenizer, EncodeRejectsBadChunks) {
    FastTokenizer tok = load("fast");
    std::vector<double> chunk(70, 0.0);
    EXPECT_FALSE(tok.encode(chunk, {10, 6}).ok());
    EXPECT_FALSE(tok.encode(chunk, {0, 7}).ok());
    chunk[13] = std::nan("");
    Result<Ids> r = tok.encode(chunk, {10, 7});
    ASSERT_FALSE(r.ok());
    EXPECT_NE(std::string(r.message()).find("[1][6] is not finite"), std::string::npos) << r.message();
    chunk[13] = 1e300;
    EXPECT_FALSE(tok.encode(chunk, {10, 7}).ok());
}

// --- malformed tokenizer folders

struct Files {
    json tokenizer = test::read_json("fast_tokenizers/fast_bridge_t5_s50/tokenizer.json");
    json processor = test::read_json("fast_tokenizers/fast_bridge_t5_s50/processor_config.json");
    Result<FastTokenizer> load() const { return FastTokenizer::load(tokenizer.dump(), processor.dump()); }
};

void expect_rejected(const Files& f, ErrorCode code, const char* says) {
    Result<FastTokenizer> t = f.load();
    ASSERT_FALSE(t.ok()) << says;
    EXPECT_EQ(t.error().code(), code) << t.message();
    EXPECT_NE(std::string(t.message()).find(says), std::string::npos) << t.message();
}

TEST(FastTokenizer, RejectsMalformedFolders) {
    EXPECT_TRUE(Files().load().ok());
    EXPECT_FALSE(FastTokenizer::load("{", "{}").ok());
    EXPECT_FALSE(FastTokenizer::load("", "").ok());
    { Files f; f.processor["vocab_size"] = 2048; expect_rejected(f, ErrorCode::kCorrupt, "vocab_size 2048"); }
    { Files f; f.processor["scale"] = 0; expect_rejected(f, ErrorCode::kCorrupt, "scale"); }
    { Files f; f.processor.erase("min_token"); expect_rejected(f, ErrorCode::kCorrupt, "min_token"); }
    { Files f; f.processor["min_token"] = "x"; expect_rejected(f, ErrorCode::kCorrupt, "min_token"); }
    { Files f; f.tokenizer["model"]["byte_fallback"] = true; expect_rejected(f, ErrorCode::kUnsupported, "byte_fallback"); }
    { Files f; f.tokenizer["model"]["unk_token"] = "x"; expect_rejected(f, ErrorCode::kUnsupported, "unk_token"); }
    { Files f; f.tokenizer["model"]["type"] = "WordPiece"; expect_rejected(f, ErrorCode::kUnsupported, "type"); }
    { Files f; f.tokenizer["pre_tokenizer"]["add_prefix_space"] = true; expect_rejected(f, ErrorCode::kUnsupported, "add_prefix_space"); }
    { Files f; f.tokenizer["normalizer"] = json{{"type", "NFC"}}; expect_rejected(f, ErrorCode::kUnsupported, "normalizer"); }
    { Files f; f.tokenizer["added_tokens"] = json::array({json{{"id", 5}}}); expect_rejected(f, ErrorCode::kUnsupported, "added_tokens"); }
    { Files f; f.tokenizer["model"]["merges"].push_back("Ġ nope"); expect_rejected(f, ErrorCode::kCorrupt, "not in the vocab"); }
    { Files f; f.tokenizer["model"]["merges"].push_back("abc"); expect_rejected(f, ErrorCode::kCorrupt, "is not 'left right'"); }
    { Files f; f.tokenizer["model"]["merges"].push_back(7); expect_rejected(f, ErrorCode::kCorrupt, "neither"); }
    { Files f; f.tokenizer["model"]["vocab"]["zz"] = 5000; expect_rejected(f, ErrorCode::kCorrupt, "ids must be"); }
    { Files f; f.tokenizer["model"]["vocab"]["zz"] = 5; expect_rejected(f, ErrorCode::kCorrupt, "given to two tokens"); }
    { Files f; f.tokenizer["model"].erase("merges"); expect_rejected(f, ErrorCode::kCorrupt, "vocab and merges"); }
}

TEST(FastTokenizer, AcceptsTheListFormOfMerges) {
    Files f;
    json list = json::array();
    for (const auto& m : f.tokenizer["model"]["merges"]) {
        std::string s = m;
        list.push_back(json::array({s.substr(0, s.find(' ')), s.substr(s.find(' ') + 1)}));
    }
    f.tokenizer["model"]["merges"] = list;
    Result<FastTokenizer> t = f.load();
    ASSERT_TRUE(t.ok()) << t.message();
    json golden = test::read_json("fast_tokenizers/golden_vectors.json")["fast_bridge_t5_s50"];
    std::vector<double> chunk;
    for (const auto& row : golden["chunk"]) for (double v : row) chunk.push_back(v);
    EXPECT_EQ(*t->encode(chunk, {5, 7}), golden["ids"].get<Ids>());
}

}  // namespace
}  // namespace svla::runtime::fast
