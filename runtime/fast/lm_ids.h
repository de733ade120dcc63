// svla FAST — where FAST ids live in the language model's vocabulary.
//
// UniVLA and StructVLA write FAST id i as LM token 151642 − i (base = pad_token_id − 1, counting down;
// docs/model-formats.md §3.1); openpi does the same against PaliGemma with another base. The base and the
// direction are data (the policy stores them in the model image), so they are parameters here.
//
// The LM range is exactly the V FAST ids. (UniVLA's logits mask also allows 151642 − V, FAST id V,
// one past the vocabulary; to_fast() rejects it like any other id outside.)
#pragma once

#include <cstdint>
#include <span>

#include "kernels/base/status.h"

namespace svla::runtime::fast {

enum class LmDirection : int8_t {
    kDown = -1,  // lm = base − fast (UniVLA, StructVLA, openpi)
    kUp = +1,    // lm = base + fast
};

class LmIdMap {
public:
    // The LM ids of FAST ids 0..fast_vocab_size−1 must all lie in 0..2^31−1.
    static Result<LmIdMap> create(uint32_t base, LmDirection direction, uint32_t fast_vocab_size);

    // Whether an LM id is one of the FAST ids (for stopping rules and logits masks).
    bool is_action(uint32_t lm_id) const { return lm_id >= first_ && lm_id <= last_; }
    // The inclusive LM range [lm_first(), lm_last()] of the action tokens (V ids).
    uint32_t lm_first() const { return first_; }
    uint32_t lm_last() const { return last_; }
    uint32_t fast_vocab_size() const { return vocab_; }

    Result<uint32_t> to_lm(uint32_t fast_id) const;
    Result<uint32_t> to_fast(uint32_t lm_id) const;
    // fast[i] = to_fast(lm[i]) for a whole generated span; fails on the first id outside the range
    // and names its position. No heap allocation.
    Status to_fast(std::span<const uint32_t> lm, std::span<uint32_t> fast) const;

private:
    int64_t base_ = 0;
    int direction_ = -1;
    uint32_t vocab_ = 0;
    uint32_t first_ = 0, last_ = 0;
};

}  // namespace svla::runtime::fast
