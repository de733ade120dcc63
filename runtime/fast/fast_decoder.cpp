#include "runtime/fast/fast_decoder.h"

#include <cmath>
#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include "runtime/text/utf8.h"

namespace svla::runtime::fast {

namespace {

// A normalised chunk lies in [−1, 1]: UniVLA clips a_norm to that range before encoding
// (docs/model-formats.md §3.2); the bound on its coefficients follows from it.
constexpr double kNormalisedActionLimit = 1.0;

DecodeFault fault_of(text::Utf8Fault f) {
    switch (f) {
        case text::Utf8Fault::kStrayContinuationByte: return DecodeFault::kStrayContinuationByte;
        case text::Utf8Fault::kDanglingLeadByte: return DecodeFault::kDanglingLeadByte;
        case text::Utf8Fault::kMalformedSequence: return DecodeFault::kMalformedUtf8;
        case text::Utf8Fault::kNone: break;
    }
    return DecodeFault::kNone;
}

}  // namespace

const char* decode_fault_name(DecodeFault fault) {
    switch (fault) {
        case DecodeFault::kNone: return "ok";
        case DecodeFault::kEmpty: return "empty";
        case DecodeFault::kUnknownId: return "unknown-id";
        case DecodeFault::kStrayContinuationByte: return "stray-continuation-byte";
        case DecodeFault::kDanglingLeadByte: return "dangling-lead-byte";
        case DecodeFault::kMalformedUtf8: return "malformed-utf8";
        case DecodeFault::kCoefficientOutOfRange: return "coefficient-out-of-range";
        case DecodeFault::kTooFewCoefficients: return "too-few-coefficients";
        case DecodeFault::kTooManyCoefficients: return "too-many-coefficients";
        case DecodeFault::kOutputSize: return "output-size";
    }
    return "unknown";
}

const char* length_policy_name(LengthPolicy p) {
    switch (p) {
        case LengthPolicy::kStrict: return "strict";
        case LengthPolicy::kRelaxed: return "relaxed";
        case LengthPolicy::kReference: return "reference";
    }
    return "?";
}

const char* fallback_bit_name(uint32_t bit) {
    switch (bit) {
        case kFallbackNoEndOfAction: return "no-eoa";
        case kFallbackEmpty: return "empty";
        case kFallbackUnknownId: return "unknown-id";
        case kFallbackInvalidUtf8: return "invalid-utf8";
        case kFallbackCleanUpSpaces: return "clean-up-spaces";
        case kFallbackPadded: return "padded";
        case kFallbackTruncated: return "truncated";
        case kFallbackDecodeRaised: return "decode-raised";
    }
    return "?";
}

void fallback_names(uint32_t mask, char* out, size_t size) {
    if (size == 0) return;
    size_t n = 0;
    out[0] = '\0';
    for (uint32_t b = 0; b < kFallbackBits; b++) {
        if (!(mask & (1u << b))) continue;
        const int w = std::snprintf(out + n, size - n, "%s%s", n ? "," : "", fallback_bit_name(1u << b));
        if (w < 0 || static_cast<size_t>(w) >= size - n) return;
        n += static_cast<size_t>(w);
    }
}

Result<FastDecoder> FastDecoder::create(const FastTokenizer& tokenizer, ChunkShape shape, LengthPolicy lengths, uint32_t max_ids) {
    SVLA_TRY(check_shape(shape));
    FastDecoder d;
    d.tokenizer_ = &tokenizer;
    d.shape_ = shape;
    d.lengths_ = lengths;
    // For |x| ≤ 1 the orthonormal DCT gives |X_k| ≤ ‖x‖₂ ≤ √K, so |round(X_k · scale)| ≤ ⌈√K · scale⌉.
    d.limit_ = static_cast<int32_t>(std::ceil(std::sqrt(double(shape.horizon)) * kNormalisedActionLimit *
                                              tokenizer.config().scale));
    d.basis_ = DctBasis(shape.horizon);
    d.coefficients_.assign(shape.values(), 0);
    d.scaled_.assign(shape.values(), 0.0);
    if (lengths == LengthPolicy::kReference) {
        size_t longest = 0;
        for (uint32_t id = 0; id < tokenizer.vocab_size(); id++) longest = std::max(longest, tokenizer.token_bytes(id).size());
        d.max_ids_ = max_ids;
        d.text_.assign(static_cast<size_t>(max_ids) * longest + 1, 0);
    }
    return d;
}

DecodeStatus FastDecoder::fail(DecodeFault fault, const Error& error) { return {fault, Status(error)}; }

DecodeStatus FastDecoder::decode(std::span<const uint32_t> ids, std::span<double> chunk) {
    const uint32_t want = shape_.values();
    const uint32_t vocab = tokenizer_->vocab_size();
    const int32_t min_token = tokenizer_->config().min_token;
    decoded_count_ = 0;
    if (chunk.size() != want) {
        return fail(DecodeFault::kOutputSize, Error::make(ErrorCode::kInvalidArgument,
                                                          "FAST decode: output has %zu values, the %u×%u chunk needs %u",
                                                          chunk.size(), shape_.horizon, shape_.dim, want));
    }
    if (ids.empty()) {
        return fail(DecodeFault::kEmpty, Error(ErrorCode::kCorrupt, "FAST decode: no action tokens"));
    }
    for (size_t i = 0; i < ids.size(); i++) {
        if (ids[i] >= vocab) {
            return fail(DecodeFault::kUnknownId,
                        Error::make(ErrorCode::kCorrupt, "FAST decode: token %zu is id %u, outside the vocabulary (0..%u)",
                                    i, ids[i], vocab - 1));
        }
    }
    // Stream every token's bytes through one UTF-8 decoder: characters may span tokens.
    text::Utf8Decoder utf8;
    uint32_t count = 0;
    size_t seq_token = 0, seq_byte = 0;  // where the open UTF-8 sequence started, for messages
    for (size_t i = 0; i < ids.size(); i++) {
        std::string_view bytes = tokenizer_->token_bytes(ids[i]);
        for (size_t b = 0; b < bytes.size(); b++) {
            if (!utf8.in_sequence()) {
                seq_token = i;
                seq_byte = b;
            }
            text::Utf8Decoder::Step step = utf8.push(static_cast<uint8_t>(bytes[b]));
            if (step.fault != text::Utf8Fault::kNone) {
                return fail(fault_of(step.fault),
                            Error::make(ErrorCode::kCorrupt,
                                        "FAST decode: %s: the sequence starting at byte %zu of token %zu (id %u) breaks at "
                                        "byte 0x%02x of token %zu (id %u)",
                                        text::utf8_fault_name(step.fault), seq_byte, seq_token, ids[seq_token],
                                        static_cast<unsigned char>(bytes[b]), i, ids[i]));
            }
            if (!step.complete) continue;
            int64_t q = int64_t{step.code_point} + min_token;
            if (q > limit_ || q < -limit_) {
                return fail(DecodeFault::kCoefficientOutOfRange,
                            Error::make(ErrorCode::kCorrupt,
                                        "FAST decode: coefficient %u (token %zu, id %u) is %lld, outside ±%d, the most a "
                                        "chunk in [-1, 1] can give",
                                        count, i, ids[i], static_cast<long long>(q), limit_));
            }
            if (count < want) coefficients_[count] = static_cast<int32_t>(q);
            count++;
        }
    }
    if (utf8.finish() != text::Utf8Fault::kNone) {
        return fail(DecodeFault::kDanglingLeadByte,
                    Error::make(ErrorCode::kCorrupt,
                                "FAST decode: dangling lead byte: the sequence starting at byte %zu of token %zu (id %u) "
                                "is cut off by the end of the tokens",
                                seq_byte, seq_token, ids[seq_token]));
    }
    decoded_count_ = count;
    if (count != want && lengths_ == LengthPolicy::kStrict) {
        bool few = count < want;
        return fail(few ? DecodeFault::kTooFewCoefficients : DecodeFault::kTooManyCoefficients,
                    Error::make(ErrorCode::kCorrupt, "FAST decode: %u coefficients, the %u×%u chunk needs exactly %u",
                                count, shape_.horizon, shape_.dim, want));
    }
    // Relaxed (UniVLA): coefficients past K·D were not stored; missing ones are zero.
    for (uint32_t j = count; j < want; j++) coefficients_[j] = 0;
    const double scale = tokenizer_->config().scale;
    for (uint32_t j = 0; j < want; j++) scaled_[j] = coefficients_[j] / scale;
    basis_.inverse(scaled_.data(), shape_.dim, chunk.data());
    return {};
}

namespace {

// String::from_utf8_lossy (Rust) = Python's bytes.decode("utf-8", "replace"): Unicode's "maximal
// subpart" practice. A byte that cannot start a sequence, or a sequence broken off by a byte outside
// the range its position allows (or by the end), becomes one U+FFFD; the breaking byte starts anew.
class LossyUtf8 {
public:
    static constexpr char32_t kReplacement = 0xFFFD;
    // Feeds one byte; calls emit(code point) for each finished character (or U+FFFD).
    template <typename Emit>
    void push(uint8_t b, Emit&& emit) {
        if (need_ > 0) {
            if (b >= lo_ && b <= hi_) {
                cp_ = (cp_ << 6) | (b & 0x3Fu);
                lo_ = 0x80;
                hi_ = 0xBF;
                if (--need_ == 0) emit(cp_);
                return;
            }
            need_ = 0;
            invalid_ = true;
            emit(kReplacement);  // the broken sequence; b starts anew
        }
        start(b, emit);
    }
    template <typename Emit>
    void finish(Emit&& emit) {
        if (need_ > 0) {
            need_ = 0;
            invalid_ = true;
            emit(kReplacement);
        }
    }
    bool saw_invalid() const { return invalid_; }

private:
    template <typename Emit>
    void start(uint8_t b, Emit&& emit) {
        lo_ = 0x80;
        hi_ = 0xBF;
        if (b < 0x80) return emit(char32_t{b});
        if (b >= 0xC2 && b <= 0xDF) return begin(1, b & 0x1Fu);
        if (b >= 0xE0 && b <= 0xEF) {
            if (b == 0xE0) lo_ = 0xA0;
            if (b == 0xED) hi_ = 0x9F;
            return begin(2, b & 0x0Fu);
        }
        if (b >= 0xF0 && b <= 0xF4) {
            if (b == 0xF0) lo_ = 0x90;
            if (b == 0xF4) hi_ = 0x8F;
            return begin(3, b & 0x07u);
        }
        invalid_ = true;
        emit(kReplacement);  // 80..C1, F5..FF
    }
    void begin(int need, char32_t bits) {
        need_ = need;
        cp_ = bits;
    }
    int need_ = 0;
    char32_t cp_ = 0;
    uint8_t lo_ = 0x80, hi_ = 0xBF;
    bool invalid_ = false;
};

// transformers' PreTrainedTokenizerBase.clean_up_tokenization (4.44), one str.replace pass per pattern
// in its order. Every pattern drops the space it starts with; " ' " also drops its last space.
struct CleanUpPattern {
    char32_t text[5];
    int length;
    bool drop_last;
};
constexpr CleanUpPattern kCleanUp[] = {
    {U" .", 2, false},   {U" ?", 2, false},   {U" !", 2, false},   {U" ,", 2, false},   {U" ' ", 3, true},
    {U" n't", 4, false}, {U" 'm", 3, false},  {U" 's", 3, false},  {U" 've", 4, false}, {U" 're", 4, false},
};

// One pass of str.replace: left to right, non-overlapping. In place; returns the new length.
size_t replace_pass(char32_t* s, size_t n, const CleanUpPattern& p) {
    size_t out = 0, i = 0;
    while (i < n) {
        bool match = i + static_cast<size_t>(p.length) <= n;
        for (int k = 0; match && k < p.length; k++) match = s[i + k] == p.text[k];
        if (!match) {
            s[out++] = s[i++];
            continue;
        }
        for (int k = 1; k < p.length - (p.drop_last ? 1 : 0); k++) s[out++] = s[i + k];
        i += static_cast<size_t>(p.length);
    }
    return out;
}

}  // namespace

void FastDecoder::zero_chunk(std::span<double> chunk) const {
    for (double& v : chunk) v = 0.0;  // the inverse DCT of all-zero coefficients
}

Result<uint32_t> FastDecoder::decode_reference(std::span<const uint32_t> ids, std::span<double> chunk) {
    const uint32_t want = shape_.values();
    if (chunk.size() != want)
        return Error::make(ErrorCode::kInvalidArgument, "FAST decode: output has %zu values, the %u×%u chunk needs %u", chunk.size(),
                           shape_.horizon, shape_.dim, want);
    if (lengths_ != LengthPolicy::kReference || ids.size() > max_ids_)
        return Error::make(ErrorCode::kInvalidArgument, "FAST decode: %zu ids; this decoder was planned for the reference decode of "
                           "at most %u", ids.size(), lengths_ == LengthPolicy::kReference ? max_ids_ : 0u);
    uint32_t flags = 0;
    if (ids.empty()) flags |= kFallbackEmpty;
    const uint32_t vocab = tokenizer_->vocab_size();
    LossyUtf8 utf8;
    size_t n = 0;
    auto emit = [&](char32_t c) { text_[n++] = c; };
    for (uint32_t id : ids) {
        if (id >= vocab) {
            flags |= kFallbackUnknownId;
            continue;
        }
        for (char b : tokenizer_->token_bytes(id)) utf8.push(static_cast<uint8_t>(b), emit);
    }
    utf8.finish(emit);
    if (utf8.saw_invalid()) flags |= kFallbackInvalidUtf8;
    if (clean_up_spaces_) {
        const size_t before = n;
        for (const CleanUpPattern& p : kCleanUp) n = replace_pass(text_.data(), n, p);
        if (n != before) flags |= kFallbackCleanUpSpaces;
    }
    decoded_count_ = static_cast<uint32_t>(n);
    if (!ids.empty() && n < want) flags |= kFallbackPadded;
    if (n > want) flags |= kFallbackTruncated;
    const int32_t min_token = tokenizer_->config().min_token;
    const double scale = tokenizer_->config().scale;
    for (uint32_t j = 0; j < want; j++) {
        // ord(c) + min_token; np.pad appends zeros after the addition.
        const double q = j < n ? static_cast<double>(static_cast<int64_t>(text_[j]) + min_token) : 0.0;
        coefficients_[j] = j < n ? static_cast<int32_t>(static_cast<int64_t>(text_[j]) + min_token) : 0;
        scaled_[j] = q / scale;
    }
    basis_.inverse(scaled_.data(), shape_.dim, chunk.data());
    return flags;
}

}  // namespace svla::runtime::fast
