// svla runtime — choosing the next token from logits: greedy, or temperature + top-p with a seeded
// RNG (llama2.c's sampler: the same xorshift, the same coin, the same cut-off and order, so a seed
// gives llama2.c's tokens), and a mask of allowed ids for constrained decoding.
//
// The policy decodes with a TokenMask that allows exactly the FAST action ids and eoa; masked-out
// logits become -inf before anything else, so greedy and sampling alike only ever return an allowed
// id. Sampling allocates nothing: its sort buffer is reserved at creation.
#pragma once

#include <cstdint>
#include <vector>

#include "kernels/base/status.h"

namespace svla::runtime {

struct TokenRange {
    int begin, end;  // [begin, end)
};

// A set of allowed token ids, kept as sorted, disjoint ranges. Built at start-up (allow() may
// allocate); queried and applied without allocating.
class TokenMask {
public:
    explicit TokenMask(int vocab_size) : vocab_size_(vocab_size) {}

    Status allow_range(int begin, int end);  // [begin, end)
    Status allow(int id) { return allow_range(id, id + 1); }
    void clear() { ranges_.clear(); }

    bool allows(int id) const;
    bool empty() const { return ranges_.empty(); }
    int vocab_size() const { return vocab_size_; }
    int64_t allowed_count() const;
    const std::vector<TokenRange>& ranges() const { return ranges_; }

    // logits[i] = -inf for every id the mask does not allow.
    void apply(float* logits) const;

private:
    int vocab_size_;
    std::vector<TokenRange> ranges_;
};

// llama2.c's xorshift* generator (its random_u32 / random_f32).
class XorShiftRng {
public:
    explicit XorShiftRng(uint64_t seed) : state_(seed) {}
    uint32_t next_u32() {
        state_ ^= state_ >> 12;
        state_ ^= state_ << 25;
        state_ ^= state_ >> 27;
        return static_cast<uint32_t>((state_ * 0x2545F4914F6CDD1Dull) >> 32);
    }
    float next_f32() { return static_cast<float>(next_u32() >> 8) / 16777216.0f; }  // [0, 1)
    uint64_t state() const { return state_; }

private:
    uint64_t state_;
};

struct SamplerConfig {
    float temperature = 0.0f;  // 0: greedy (argmax)
    float topp = 0.9f;         // nucleus sampling when 0 < topp < 1; otherwise plain sampling
    uint64_t seed = 1;         // must not be 0 (xorshift stays at 0)
};

class Sampler {
public:
    static Result<Sampler> create(int vocab_size, const SamplerConfig& config);

    // The next token. Modifies logits in place (masking, temperature, softmax) as llama2.c does.
    // With a mask, only allowed ids can be returned; fails if the mask allows none of the vocabulary.
    Result<int> sample(float* logits, const TokenMask* mask = nullptr);

    const SamplerConfig& config() const { return config_; }

private:
    struct ProbIndex {
        float prob;
        int index;
    };
    Sampler(int vocab_size, const SamplerConfig& config) : vocab_size_(vocab_size), config_(config), rng_(config.seed) {}
    int sample_topp(const float* probs, float coin);

    int vocab_size_;
    SamplerConfig config_;
    XorShiftRng rng_;
    std::vector<ProbIndex> candidates_;  // vocab_size entries, reserved at creation
};

// Index of the largest value (the first, when several are equal).
int argmax(const float* x, int n);

}  // namespace svla::runtime
