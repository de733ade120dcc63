// FAST decode: golden sequences, every malformed kind with its own fault (and nothing written), the relaxed
// pad/truncate of UniVLA reproduced against an independent inverse DCT, and no heap allocation per step.
#include "runtime/fast/fast_decoder.h"
#include "runtime/fast/byte_level.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include "tests/runtime/text/fixtures.h"
#include "tests/support/alloc_counter.h"

namespace svla::runtime::fast {
namespace {

using nlohmann::json;
using Ids = std::vector<uint32_t>;

struct Golden {
    ChunkShape shape;
    std::vector<double> chunk;
    std::vector<int> codepoints;
    Ids ids;
};

Golden golden(const char* name) {
    json g = test::read_json("fast_tokenizers/golden_vectors.json")[name];
    Golden out;
    out.shape = {g["T"].get<uint32_t>(), 7};
    for (const auto& row : g["chunk"]) for (double v : row) out.chunk.push_back(v);
    out.codepoints = g["codepoints"].get<std::vector<int>>();
    out.ids = g["ids"].get<Ids>();
    return out;
}

FastTokenizer load(const char* name) {
    Result<FastTokenizer> t = test::load_fast(name);
    if (!t.ok()) {
        ADD_FAILURE() << t.message();
        std::abort();
    }
    return std::move(t).value();
}

// The id of the token whose ByteLevel-decoded bytes are exactly `bytes`.
uint32_t id_with_bytes(const FastTokenizer& tok, std::string_view bytes) {
    for (uint32_t id = 0; id < tok.vocab_size(); id++) {
        if (tok.token_bytes(id) == bytes) return id;
    }
    ADD_FAILURE() << "no token with those bytes";
    return 0;
}

uint32_t id_with_text(const FastTokenizer& tok, std::string_view text) {
    for (uint32_t id = 0; id < tok.vocab_size(); id++) {
        if (tok.token_text(id) == text) return id;
    }
    ADD_FAILURE() << "no such token";
    return 0;
}

// An independent inverse DCT-II (orthonormal), straight from the definition.
std::vector<double> idct_ortho(const std::vector<int32_t>& q, ChunkShape s, double scale) {
    std::vector<double> x(s.values(), 0.0);
    for (uint32_t t = 0; t < s.horizon; t++) {
        for (uint32_t d = 0; d < s.dim; d++) {
            double sum = 0;
            for (uint32_t k = 0; k < s.horizon; k++) {
                double f = k == 0 ? std::sqrt(1.0 / s.horizon) : std::sqrt(2.0 / s.horizon);
                sum += f * std::cos(std::numbers::pi * k * (2 * t + 1) / (2.0 * s.horizon)) * (q[k * s.dim + d] / scale);
            }
            x[t * s.dim + d] = sum;
        }
    }
    return x;
}

class FastDecoderTest : public ::testing::Test {
protected:
    FastTokenizer tok = load("fast");
    Golden g = golden("fast");
    FastDecoder dec = std::move(FastDecoder::create(tok, g.shape).value());
    FastDecoder relaxed = std::move(FastDecoder::create(tok, g.shape, LengthPolicy::kRelaxed).value());
    std::vector<double> out = std::vector<double>(70, 0.0);

    DecodeFault fault(FastDecoder& d, const Ids& ids) {
        const double sentinel = 12345.0;
        std::fill(out.begin(), out.end(), sentinel);
        DecodeStatus st = d.decode(ids, out);
        if (!st.ok()) {
            EXPECT_NE(std::string(st.message()), "");
            for (double v : out) EXPECT_EQ(v, sentinel) << "a failed decode wrote to the chunk";
        }
        return st.fault;
    }
};

TEST_F(FastDecoderTest, GoldenSequenceDecodesToItsCoefficients) {
    DecodeStatus st = dec.decode(g.ids, out);
    ASSERT_TRUE(st.ok()) << st.message();
    ASSERT_EQ(dec.coefficients().size(), 70u);
    std::vector<int32_t> q(70);
    for (int i = 0; i < 70; i++) {
        q[i] = g.codepoints[i] + tok.config().min_token;
        EXPECT_EQ(dec.coefficients()[i], q[i]) << i;
    }
    std::vector<double> want = idct_ortho(q, g.shape, tok.config().scale);
    for (int i = 0; i < 70; i++) EXPECT_NEAR(out[i], want[i], 1e-13);
    EXPECT_EQ(dec.decoded_count(), 70u);
    EXPECT_EQ(dec.coefficient_limit(), 32);  // ceil(sqrt(10) * 10)
}

TEST_F(FastDecoderTest, EachMalformedKindHasItsOwnFault) {
    const uint32_t lone_continuation = id_with_bytes(tok, "\x80");
    const uint32_t lone_lead = id_with_bytes(tok, "\xc5");  // docs/model-formats.md §4.5: id 129 in FAST+
    const uint32_t ascii_a = id_with_bytes(tok, "A");
    const uint32_t byte_c0 = id_with_bytes(tok, "\xc0");
    const uint32_t byte_e4 = id_with_bytes(tok, "\xe4");
    const uint32_t byte_b8 = id_with_bytes(tok, "\xb8");
    EXPECT_EQ(lone_lead, 129u);

    Ids short_seq(g.ids.begin(), g.ids.end() - 1);
    Ids long_seq = g.ids;
    long_seq.push_back(g.ids[0]);
    Ids dangling_end = g.ids;
    dangling_end.push_back(lone_lead);
    Ids dangling_mid = {g.ids[0], lone_lead, ascii_a};
    Ids stray = g.ids;
    stray.insert(stray.begin() + 3, lone_continuation);
    Ids overlong = {g.ids[0], byte_c0, lone_continuation};
    Ids cjk = {g.ids[0], byte_e4, byte_b8, lone_continuation};  // E4 B8 80 = U+4E00, valid UTF-8
    Ids ascii = {ascii_a};                                       // 'A' = 65 -> q = -289
    Ids unknown = g.ids;
    unknown[5] = tok.vocab_size();  // UniVLA's logits mask allows this one (151642 - V)

    struct Case { const char* name; Ids ids; DecodeFault fault; };
    const std::vector<Case> cases = {
        {"empty", {}, DecodeFault::kEmpty},
        {"off-by-one id", unknown, DecodeFault::kUnknownId},
        {"huge id", {0xFFFFFFFFu}, DecodeFault::kUnknownId},
        {"stray continuation byte", stray, DecodeFault::kStrayContinuationByte},
        {"dangling lead byte at the end", dangling_end, DecodeFault::kDanglingLeadByte},
        {"dangling lead byte before ASCII", dangling_mid, DecodeFault::kDanglingLeadByte},
        {"overlong C0 80", overlong, DecodeFault::kMalformedUtf8},
        {"valid UTF-8, huge coefficient", cjk, DecodeFault::kCoefficientOutOfRange},
        {"valid UTF-8, ASCII", ascii, DecodeFault::kCoefficientOutOfRange},
        {"one token short", short_seq, DecodeFault::kTooFewCoefficients},
        {"one token long", long_seq, DecodeFault::kTooManyCoefficients},
    };
    std::set<DecodeFault> seen;
    std::set<std::string> names;
    for (const Case& c : cases) {
        EXPECT_EQ(fault(dec, c.ids), c.fault) << c.name;
        seen.insert(c.fault);
        names.insert(decode_fault_name(c.fault));
    }
    EXPECT_EQ(seen.size(), 8u);
    EXPECT_EQ(names.size(), 8u);
    EXPECT_EQ(fault(dec, g.ids), DecodeFault::kNone);
}

TEST_F(FastDecoderTest, MessagesSayWhereAndWhat) {
    Ids seq = g.ids;
    seq[5] = 2048;
    DecodeStatus st = dec.decode(seq, out);
    EXPECT_NE(std::string(st.message()).find("token 5 is id 2048, outside the vocabulary (0..2047)"), std::string::npos)
        << st.message();
    EXPECT_EQ(st.error().code(), ErrorCode::kCorrupt);
    seq = g.ids;
    seq.push_back(129);
    st = dec.decode(seq, out);
    EXPECT_NE(std::string(st.message()).find("token 21 (id 129) is cut off"), std::string::npos) << st.message();
}

TEST_F(FastDecoderTest, OutputSpanMustMatchTheShape) {
    std::vector<double> small(69);
    EXPECT_EQ(dec.decode(g.ids, small).fault, DecodeFault::kOutputSize);
}

TEST_F(FastDecoderTest, RelaxedPadsWithZeroCoefficientsLikeUniVla) {
    // Drop the last token: its code points vanish from the end, and UniVLA pads the coefficient vector
    // (after adding min_token) with zeros: np.pad(decoded + min_token, (0, T*D - n)).
    Ids short_seq(g.ids.begin(), g.ids.end() - 1);
    size_t dropped = 0;
    for (char c : tok.token_bytes(g.ids.back())) dropped += (uint8_t(c) & 0xC0) != 0x80;  // code points it held
    ASSERT_GT(dropped, 0u);
    DecodeStatus st = relaxed.decode(short_seq, out);
    ASSERT_TRUE(st.ok()) << st.message();
    EXPECT_EQ(relaxed.decoded_count(), 70 - dropped);
    std::vector<int32_t> q(70, 0);
    for (size_t i = 0; i < 70 - dropped; i++) q[i] = g.codepoints[i] + tok.config().min_token;
    for (int i = 0; i < 70; i++) EXPECT_EQ(relaxed.coefficients()[i], q[i]) << i;
    std::vector<double> want = idct_ortho(q, g.shape, tok.config().scale);
    for (int i = 0; i < 70; i++) EXPECT_NEAR(out[i], want[i], 1e-13) << i;
}

TEST_F(FastDecoderTest, RelaxedTruncatesLikeUniVla) {
    Ids long_seq = g.ids;
    long_seq.insert(long_seq.end(), g.ids.begin(), g.ids.begin() + 4);
    ASSERT_TRUE(relaxed.decode(long_seq, out).ok());
    EXPECT_GT(relaxed.decoded_count(), 70u);
    std::vector<double> exact(70);
    ASSERT_TRUE(dec.decode(g.ids, exact).ok());
    EXPECT_EQ(out, exact);
}

TEST_F(FastDecoderTest, RelaxedKeepsEveryOtherCheck) {
    EXPECT_EQ(fault(relaxed, {}), DecodeFault::kEmpty);
    EXPECT_EQ(fault(relaxed, {2048}), DecodeFault::kUnknownId);
    EXPECT_EQ(fault(relaxed, {g.ids[0], 129}), DecodeFault::kDanglingLeadByte);
    EXPECT_EQ(fault(relaxed, {id_with_bytes(tok, "A")}), DecodeFault::kCoefficientOutOfRange);
}

TEST_F(FastDecoderTest, NoHeapAllocationPerStep) {
    Ids short_seq(g.ids.begin(), g.ids.end() - 1);
    Ids bad_utf8 = {g.ids[0], 129};
    test::AllocCounter counter;
    for (int i = 0; i < 50; i++) {
        EXPECT_TRUE(dec.decode(g.ids, out).ok());
        EXPECT_TRUE(relaxed.decode(short_seq, out).ok());
        EXPECT_FALSE(dec.decode(short_seq, out).ok());
        EXPECT_FALSE(dec.decode(bad_utf8, out).ok());
        EXPECT_FALSE(dec.decode(Ids{}, out).ok());
    }
    EXPECT_EQ(counter.count(), 0) << "FAST decode allocated " << counter.bytes() << " bytes";
}

TEST(FastDecoder, ScaleFiftyTokenizersAndRawAlphabetTokens) {
    for (const char* name : {"fast_bridge_t5_s50", "fast_calvin_norm_a10_s50"}) {
        FastTokenizer tok = load(name);
        Golden g = golden(name);
        Result<FastDecoder> dec = FastDecoder::create(tok, g.shape);
        ASSERT_TRUE(dec.ok());
        std::vector<double> out(g.shape.values());
        ASSERT_TRUE(dec->decode(g.ids, out).ok()) << name;
        // Raw-alphabet token 10 is the character U+000A itself, outside the byte table: the Rust ByteLevel
        // decoder emits its own UTF-8, code point 10, exactly what the byte-level symbol 'Ċ' (byte 0x0A)
        // gives. (Stock tokenizers.js maps it to byte 0 instead.) Encode never produces it, decode accepts it.
        const uint32_t raw_newline = 10, symbol_newline = id_with_text(tok, "\xc4\x8a");  // 'Ċ' = U+010A
        ASSERT_EQ(tok.token_text(raw_newline), "\n");
        ASSERT_NE(raw_newline, symbol_newline);
        Ids raw(g.shape.values(), raw_newline), symbol(g.shape.values(), symbol_newline);
        std::vector<double> from_raw(g.shape.values()), from_symbol(g.shape.values());
        ASSERT_TRUE(dec->decode(raw, from_raw).ok()) << name;
        for (int32_t q : dec->coefficients()) EXPECT_EQ(q, 10 + tok.config().min_token);
        ASSERT_TRUE(dec->decode(symbol, from_symbol).ok()) << name;
        EXPECT_EQ(from_raw, from_symbol);
    }
    FastTokenizer bridge = load("fast_bridge_t5_s50");
    EXPECT_EQ(FastDecoder::create(bridge, {5, 7}).value().coefficient_limit(), 112);  // ceil(sqrt(5) * 50)
    FastTokenizer calvin = load("fast_calvin_norm_a10_s50");
    EXPECT_EQ(FastDecoder::create(calvin, {10, 7}).value().coefficient_limit(), 159);  // ceil(sqrt(10) * 50)
}

TEST(FastDecoder, RejectsBadShapes) {
    FastTokenizer tok = load("fast");
    EXPECT_FALSE(FastDecoder::create(tok, {0, 7}).ok());
    EXPECT_FALSE(FastDecoder::create(tok, {10, 0}).ok());
    EXPECT_FALSE(FastDecoder::create(tok, {1000, 1000}).ok());
}

// The reference decode (LengthPolicy::kReference): what StructVLA's decode gives for sequences the
// strict decoder refuses, with the flags. Expected values worked out by hand from the reference's rules.
uint32_t id_of(const FastTokenizer& tok, std::string_view text) {
    for (uint32_t i = 0; i < tok.vocab_size(); i++)
        if (tok.token_text(i) == text) return i;
    ADD_FAILURE() << "no token " << text;
    return 0;
}

TEST(FastDecoder, ReferenceDecodeFallsBackAsTheReferenceDoes) {
    const FastTokenizer tok = load("fast");  // scale 10, min_token −354
    const ChunkShape shape{2, 2};
    auto d = FastDecoder::create(tok, shape, LengthPolicy::kReference, 16);
    ASSERT_TRUE(d.ok());
    std::vector<double> chunk(4, 7.0);
    // No ids: all-zero coefficients, the zero chunk.
    auto r = d->decode_reference({}, chunk);
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(*r, uint32_t{kFallbackEmpty});
    for (double v : chunk) EXPECT_EQ(v, 0.0);
    // Only the id V (no token): skipped, then padded — zeros again.
    const std::vector<uint32_t> unknown = {tok.vocab_size()};
    r = d->decode_reference(unknown, chunk);
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(*r, uint32_t{kFallbackUnknownId | kFallbackPadded});
    for (double v : chunk) EXPECT_EQ(v, 0.0);
    // A lone continuation byte 0x80 becomes U+FFFD: coefficient 65533 − 354, the rest padded.
    const char32_t c80 = byte_level_char(0x80);  // U+0100 + its rank among the non-printable bytes
    const char utf8_c80[3] = {static_cast<char>(0xC0 | (c80 >> 6)), static_cast<char>(0x80 | (c80 & 0x3F)), 0};
    const std::vector<uint32_t> lone = {id_of(tok, utf8_c80)};
    r = d->decode_reference(lone, chunk);
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(*r, uint32_t{kFallbackInvalidUtf8 | kFallbackPadded});
    EXPECT_EQ(d->coefficients()[0], 0xFFFD - 354);
    EXPECT_EQ(d->coefficients()[1], 0);
    // "Ġ." (space, dot) with clean_up_tokenization_spaces: the space is dropped, one code point left.
    d->set_clean_up_spaces(true);
    const std::vector<uint32_t> space_dot = {id_of(tok, "\xC4\xA0"), id_of(tok, ".")};
    r = d->decode_reference(space_dot, chunk);
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(*r, uint32_t{kFallbackCleanUpSpaces | kFallbackPadded});
    EXPECT_EQ(d->decoded_count(), 1u);
    EXPECT_EQ(d->coefficients()[0], '.' - 354);
    d->set_clean_up_spaces(false);
    r = d->decode_reference(space_dot, chunk);
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(*r, uint32_t{kFallbackPadded});
    EXPECT_EQ(d->decoded_count(), 2u);
    char names[96];
    fallback_names(kFallbackNoEndOfAction | kFallbackTruncated, names, sizeof names);
    EXPECT_STREQ(names, "no-eoa,truncated");
    // Other length policies do not take the reference decode.
    auto strict = FastDecoder::create(tok, shape);
    ASSERT_TRUE(strict.ok());
    EXPECT_FALSE(strict->decode_reference(space_dot, chunk).ok());
}

}  // namespace
}  // namespace svla::runtime::fast
