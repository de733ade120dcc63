// svla runtime — a grammar for FAST action tokens, for the policy's PolicyDecoding::kGrammar mode.
//
// This is an svla extension, not StructVLA's decoding. A trained policy emits well-formed FAST
// sequences on its own; a randomly initialised one (the synthetic demo models) mostly does not, and
// every step would end in a decode error. The grammar admits, at each position, exactly the FAST
// tokens after which the sequence can still decode:
//   - the bytes so far are valid UTF-8, allowing one unfinished character at the end that can still
//     complete to an allowed code point;
//   - every finished code point gives a coefficient within ±coefficient_limit (FastDecoder's bound);
//   - at most K·D code points (an unfinished character counts as one);
// and admits eoa exactly when K·D code points are finished — so eoa is forced there, and nothing
// else is possible then. Every sequence it lets through decodes with LengthPolicy::kStrict.
//
// create() checks that the tokenizer has a single-byte token for every byte of every allowed code
// point, so the grammar never reaches a state with no allowed token. allowed() and advance() make no
// heap allocation.
#pragma once

#include <cstdint>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/fast/fast_tokenizer.h"

namespace svla::runtime {

class FastGrammar {
public:
    // `coefficient_limit` as FastDecoder::coefficient_limit() for the same shape.
    static Result<FastGrammar> create(const fast::FastTokenizer& tokenizer, fast::ChunkShape shape, int32_t coefficient_limit);

    void reset() { state_ = {}; }
    // Whether FAST id `id` may come next.
    bool allows(uint32_t id) const;
    // Whether the end of the action (eoa) may come next: exactly K·D finished code points.
    bool allows_end() const { return state_.partial_need == 0 && state_.count == total_; }
    // Takes FAST id `id` (which allows() admitted).
    void advance(uint32_t id);

    uint32_t code_points() const { return state_.count; }
    uint32_t lowest_code_point() const { return cp_lo_; }
    uint32_t highest_code_point() const { return cp_hi_; }

private:
    struct State {
        uint32_t count = 0;        // finished code points
        uint32_t partial = 0;      // bits of the unfinished character so far
        uint8_t partial_need = 0;  // continuation bytes it still needs
        uint8_t partial_len = 0;   // its total length in bytes
    };
    // Feeds one byte; false when the sequence can no longer decode.
    bool push(State& s, uint8_t byte) const;
    bool can_complete(const State& s) const;

    const fast::FastTokenizer* tokenizer_ = nullptr;
    uint32_t total_ = 0;
    uint32_t cp_lo_ = 0, cp_hi_ = 0;  // allowed code points
    State state_;
};

}  // namespace svla::runtime
