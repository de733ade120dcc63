// The FAST token grammar (see policy_grammar.h).
#include "runtime/policy_grammar.h"

#include <string_view>

#include "runtime/text/utf8.h"

namespace svla::runtime {

namespace {

// The smallest code point a UTF-8 sequence of each length may encode (shorter forms are overlong).
constexpr uint32_t kMinForLength[5] = {0, 0, 0x80, 0x800, 0x10000};
constexpr uint32_t kMaxCodePoint = 0x10FFFF;
constexpr uint32_t kSurrogateFirst = 0xD800, kSurrogateLast = 0xDFFF;

}  // namespace

Result<FastGrammar> FastGrammar::create(const fast::FastTokenizer& tokenizer, fast::ChunkShape shape, int32_t coefficient_limit) {
    SVLA_TRY(fast::check_shape(shape));
    if (coefficient_limit < 0) return Error::make(ErrorCode::kInvalidArgument, "FAST grammar: coefficient limit %d", coefficient_limit);
    FastGrammar g;
    g.tokenizer_ = &tokenizer;
    g.total_ = shape.values();
    // Code point c gives coefficient c + min_token; allowed: |c + min_token| ≤ limit, c ≥ 0.
    const int64_t min_token = tokenizer.config().min_token;
    int64_t lo = -int64_t{coefficient_limit} - min_token, hi = int64_t{coefficient_limit} - min_token;
    if (lo < 0) lo = 0;
    if (hi > kMaxCodePoint) hi = kMaxCodePoint;
    if (lo > hi) return Error::make(ErrorCode::kUnsupported, "FAST grammar: no code point gives a coefficient within ±%d", coefficient_limit);
    g.cp_lo_ = static_cast<uint32_t>(lo);
    g.cp_hi_ = static_cast<uint32_t>(hi);
    // Every byte of every allowed code point must exist as a token of its own, so that whatever the
    // grammar has admitted so far can always be finished.
    bool single[256] = {};
    for (uint32_t id = 0; id < tokenizer.vocab_size(); id++) {
        const std::string_view b = tokenizer.token_bytes(id);
        if (b.size() == 1) single[static_cast<uint8_t>(b[0])] = true;
    }
    for (uint32_t cp = g.cp_lo_; cp <= g.cp_hi_; cp++) {
        if (cp >= kSurrogateFirst && cp <= kSurrogateLast) continue;
        char bytes[4];
        const size_t n = text::encode_utf8(static_cast<char32_t>(cp), bytes);
        for (size_t i = 0; i < n; i++)
            if (!single[static_cast<uint8_t>(bytes[i])])
                return Error::make(ErrorCode::kUnsupported,
                                   "FAST grammar: byte 0x%02x of U+%04X (an allowed coefficient) is not a token of its own; the "
                                   "grammar could reach a state it cannot finish",
                                   static_cast<unsigned char>(bytes[i]), cp);
    }
    return g;
}

// Whether the unfinished character can still become an allowed code point: the values its remaining
// continuation bytes can reach form one block; it must meet the allowed range (not only surrogates).
bool FastGrammar::can_complete(const State& s) const {
    const uint32_t bits = 6u * s.partial_need;
    const uint64_t first = uint64_t{s.partial} << bits, last = first + ((uint64_t{1} << bits) - 1);
    uint64_t lo = first > cp_lo_ ? first : cp_lo_;
    const uint64_t min_len = kMinForLength[s.partial_len];
    if (lo < min_len) lo = min_len;
    const uint64_t hi = last < cp_hi_ ? last : cp_hi_;
    if (lo > hi) return false;
    return !(lo >= kSurrogateFirst && hi <= kSurrogateLast);
}

bool FastGrammar::push(State& s, uint8_t b) const {
    uint32_t cp;
    if (s.partial_need == 0) {
        if (b < 0x80) {
            cp = b;
        } else {
            if (b >= 0xC2 && b <= 0xDF) s.partial_len = 2, s.partial = b & 0x1Fu;
            else if (b >= 0xE0 && b <= 0xEF) s.partial_len = 3, s.partial = b & 0x0Fu;
            else if (b >= 0xF0 && b <= 0xF4) s.partial_len = 4, s.partial = b & 0x07u;
            else return false;  // a continuation byte, C0, C1 or F5..FF where a character starts
            s.partial_need = static_cast<uint8_t>(s.partial_len - 1);
            return s.count + 1 <= total_ && can_complete(s);
        }
    } else {
        if (b < 0x80 || b > 0xBF) return false;  // the character is interrupted
        s.partial = (s.partial << 6) | (b & 0x3Fu);
        if (--s.partial_need > 0) return can_complete(s);
        cp = s.partial;
        if (cp < kMinForLength[s.partial_len] || cp > kMaxCodePoint || (cp >= kSurrogateFirst && cp <= kSurrogateLast))
            return false;
    }
    if (cp < cp_lo_ || cp > cp_hi_) return false;
    s.count++;
    return s.count <= total_;
}

bool FastGrammar::allows(uint32_t id) const {
    if (id >= tokenizer_->vocab_size()) return false;
    State s = state_;
    for (char c : tokenizer_->token_bytes(id))
        if (!push(s, static_cast<uint8_t>(c))) return false;
    return true;
}

void FastGrammar::advance(uint32_t id) {
    for (char c : tokenizer_->token_bytes(id)) push(state_, static_cast<uint8_t>(c));
}

}  // namespace svla::runtime
