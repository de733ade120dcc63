#include "runtime/fast/fast_decoder.h"

#include <cmath>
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

Result<FastDecoder> FastDecoder::create(const FastTokenizer& tokenizer, ChunkShape shape, LengthPolicy lengths) {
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

}  // namespace svla::runtime::fast
