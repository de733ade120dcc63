// svla FAST — decoding generated FAST ids into an action chunk, once per policy step.
//
// ids → bytes (HF ByteLevel decoder, raw-alphabet tokens included) → strict UTF-8 → code points
//     → coefficients q = code point + min_token → frequency-major K×D → ÷ scale → inverse DCT-II (ortho)
// giving the chunk in normalised units ([−1, 1] for a well-formed sequence, before q01/q99; see
// action_postprocess.h for un-normalising and the gripper).
//
// Where the reference (UniVLA's UniversalActionProcessor.decode over HF tokenizers) quietly produces
// something, svla reports a DecodeFault and writes nothing to the output:
//   - ids outside the vocab (including the off-by-one id V that UniVLA's logits mask allows): the
//     reference skips them; svla: kUnknownId.
//   - bytes that are not UTF-8: the reference substitutes U+FFFD (coefficient ≈ 65 000, a huge action);
//     svla: kStrayContinuationByte / kDanglingLeadByte / kMalformedUtf8.
//   - a coefficient outside ±coefficient_limit(): valid UTF-8 can still spell a code point far from any
//     chunk in [−1, 1] (|X_k| ≤ √K for such a chunk, so |q| ≤ ⌈√K · scale⌉); svla: kCoefficientOutOfRange.
//     (This also makes transformers' clean_up_tokenization_spaces moot: it only rewrites text holding
//     a space, code point 32, which is out of range for every UniVLA tokenizer.)
//   - the wrong number of coefficients: the original HF processor returns zeros, UniVLA's copy pads
//     with zero coefficients or truncates. svla by default: kTooFewCoefficients / kTooManyCoefficients;
//     LengthPolicy::kRelaxed reproduces UniVLA's pad/truncate exactly.
//   - no ids at all: the reference gives an all-zero chunk (the midpoint action); svla: kEmpty, in both
//     length policies.
//
// decode() makes no heap allocation: everything it touches is sized in create().
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/fast/dct.h"
#include "runtime/fast/fast_tokenizer.h"

namespace svla::runtime::fast {

enum class DecodeFault : uint8_t {
    kNone = 0,
    kEmpty,                  // no ids
    kUnknownId,              // an id ≥ vocab size
    kStrayContinuationByte,  // UTF-8: a continuation byte where a character should start
    kDanglingLeadByte,       // UTF-8: a lead byte without its continuation bytes (cut off or interrupted)
    kMalformedUtf8,          // UTF-8: C0/C1/F5..FF, overlong, surrogate or above U+10FFFF
    kCoefficientOutOfRange,  // |q| > coefficient_limit()
    kTooFewCoefficients,     // strict: fewer than K·D
    kTooManyCoefficients,    // strict: more than K·D
    kOutputSize,             // the caller's output span is not K·D values
};

// Stable lower-case names ("unknown-id", …), used by svla-fast and the peer tests.
const char* decode_fault_name(DecodeFault fault);

enum class LengthPolicy : uint8_t {
    kStrict,     // exactly K·D coefficients, or an error
    kRelaxed,    // UniVLA: truncate to K·D or pad with zero coefficients; every other fault stays an error
    kReference,  // StructVLA's decode exactly (decode_reference): never an error, every departure flagged
};
const char* length_policy_name(LengthPolicy p);

// What the reference decode did instead of decoding a well-formed sequence (a bit mask; 0: nothing).
// The reference (pretrain/fast*/processing_action_tokenizer.py, UniversalActionProcessor.decode over
// transformers' PreTrainedTokenizerFast) never raises for a sequence its logits mask can produce; it
// quietly produces one of these. The names are stable (svla-policy prints them, the peer test
// compares them).
enum ReferenceFallback : uint32_t {
    kFallbackNoEndOfAction = 1u << 0,  // max_new_tokens without eoa: the last real token was dropped (set by the policy)
    kFallbackEmpty = 1u << 1,          // no action tokens (eoa first): all-zero coefficients
    kFallbackUnknownId = 1u << 2,      // an id outside the vocabulary (the mask's id V): skipped by the BPE decode
    kFallbackInvalidUtf8 = 1u << 3,    // bytes that are not UTF-8: U+FFFD (coefficient ≈ 65 000)
    kFallbackCleanUpSpaces = 1u << 4,  // clean_up_tokenization_spaces rewrote the text (dropped spaces)
    kFallbackPadded = 1u << 5,         // fewer than K·D coefficients: zero coefficients appended
    kFallbackTruncated = 1u << 6,      // more than K·D coefficients: the rest dropped
    kFallbackDecodeRaised = 1u << 7,   // the decode raised (an id the tokenizer cannot take): the all-zero chunk
};
inline constexpr uint32_t kFallbackBits = 8;
// "no-eoa", "empty", "unknown-id", "invalid-utf8", "clean-up-spaces", "padded", "truncated", "decode-raised".
const char* fallback_bit_name(uint32_t bit);
// The names of the set bits, comma-separated in bit order ("" for 0), into `out` (no allocation).
void fallback_names(uint32_t mask, char* out, size_t size);

struct [[nodiscard]] DecodeStatus {
    DecodeFault fault = DecodeFault::kNone;
    Status status;  // the message names the position, id, byte or value at fault

    bool ok() const { return fault == DecodeFault::kNone; }
    const Error& error() const { return status.error(); }
    const char* message() const { return status.message(); }
};

class FastDecoder {
public:
    // `tokenizer` must outlive the decoder. The shape is fixed per policy (UniVLA: LIBERO/CALVIN 10×7,
    // Bridge 5×7).
    // `max_ids`: the most ids decode_reference() takes (its text buffer holds max_ids × the longest
    // token's bytes; the policy passes max_new_tokens).
    static Result<FastDecoder> create(const FastTokenizer& tokenizer, ChunkShape shape,
                                      LengthPolicy lengths = LengthPolicy::kStrict, uint32_t max_ids = 128);

    // transformers' clean_up_tokenization_spaces (tokenizer_config.json; true for FAST+): the
    // reference decode then rewrites " ." → ".", " ?" → "?", … before taking the code points.
    void set_clean_up_spaces(bool on) { clean_up_spaces_ = on; }
    bool clean_up_spaces() const { return clean_up_spaces_; }

    // StructVLA's decode of FAST ids, exactly: the ByteLevel bytes of every known id (unknown ids are
    // skipped, as the tokenizers crate does), String::from_utf8_lossy (each maximal invalid subpart
    // becomes U+FFFD), clean_up_tokenization_spaces when set, code point + min_token, truncated or
    // zero-padded to K·D, ÷ scale, inverse DCT. No range check and no clipping. Returns the
    // ReferenceFallback bits of what departed from a well-formed sequence; `chunk` is always written
    // (a zero chunk for no ids). Only a wrong `chunk` size is an error. No heap allocation.
    Result<uint32_t> decode_reference(std::span<const uint32_t> fast_ids, std::span<double> chunk);
    // The all-zero coefficients' chunk (the reference's `except` branch).
    void zero_chunk(std::span<double> chunk) const;

    // Decodes FAST ids (not LM ids; see lm_ids.h) into `chunk` (K·D values, row-major, t outer). On a
    // fault `chunk` is left untouched. No heap allocation.
    DecodeStatus decode(std::span<const uint32_t> fast_ids, std::span<double> chunk);

    // The K·D integer coefficients (frequency-major: k outer, d inner); meaningful after a decode that
    // succeeded, partly overwritten by one that failed.
    std::span<const int32_t> coefficients() const { return coefficients_; }
    // How many code points the last decode's bytes held (before any pad/truncate).
    uint32_t decoded_count() const { return decoded_count_; }
    int32_t coefficient_limit() const { return limit_; }
    ChunkShape shape() const { return shape_; }
    LengthPolicy length_policy() const { return lengths_; }

private:
    DecodeStatus fail(DecodeFault fault, const Error& error);

    const FastTokenizer* tokenizer_ = nullptr;
    ChunkShape shape_;
    LengthPolicy lengths_ = LengthPolicy::kStrict;
    int32_t limit_ = 0;
    DctBasis basis_;
    std::vector<int32_t> coefficients_;
    std::vector<double> scaled_;
    uint32_t decoded_count_ = 0;
    bool clean_up_spaces_ = false;
    uint32_t max_ids_ = 0;
    std::vector<char32_t> text_;  // the reference decode's code points (bounded: see decode_reference)
};

}  // namespace svla::runtime::fast
