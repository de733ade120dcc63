// Samplers. The sampling arithmetic follows llama2.c's run.c (sample_mult, sample_topp, sample):
// fp32 throughout, the coin drawn once per token, candidates below (1 − p)/(n − 1) dropped before the
// sort, the sort descending by probability (ties: lower id first, which is what glibc's stable
// qsort gives run.c).
#include "runtime/sampler.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "kernels/kernels.h"

namespace svla::runtime {

Status TokenMask::allow_range(int begin, int end) {
    if (begin < 0 || end > vocab_size_ || begin >= end)
        return Error::make(ErrorCode::kInvalidArgument, "token range [%d, %d) is empty or outside the vocabulary of %d", begin,
                           end, vocab_size_);
    // Insert, then merge overlapping or touching ranges.
    auto it = std::lower_bound(ranges_.begin(), ranges_.end(), begin,
                               [](const TokenRange& r, int b) { return r.begin < b; });
    ranges_.insert(it, {begin, end});
    std::vector<TokenRange> merged;
    merged.reserve(ranges_.size());
    for (const TokenRange& r : ranges_) {
        if (!merged.empty() && r.begin <= merged.back().end) merged.back().end = std::max(merged.back().end, r.end);
        else merged.push_back(r);
    }
    ranges_ = std::move(merged);
    return {};
}

bool TokenMask::allows(int id) const {
    auto it = std::upper_bound(ranges_.begin(), ranges_.end(), id, [](int v, const TokenRange& r) { return v < r.begin; });
    if (it == ranges_.begin()) return false;
    --it;
    return id < it->end;
}

int64_t TokenMask::allowed_count() const {
    int64_t n = 0;
    for (const TokenRange& r : ranges_) n += r.end - r.begin;
    return n;
}

void TokenMask::apply(float* logits) const {
    const float ninf = -std::numeric_limits<float>::infinity();
    int next = 0;
    for (const TokenRange& r : ranges_) {
        for (int i = next; i < r.begin; i++) logits[i] = ninf;
        next = r.end;
    }
    for (int i = next; i < vocab_size_; i++) logits[i] = ninf;
}

int argmax(const float* x, int n) {
    int best = 0;
    for (int i = 1; i < n; i++)
        if (x[i] > x[best]) best = i;
    return best;
}

Result<Sampler> Sampler::create(int vocab_size, const SamplerConfig& config) {
    if (vocab_size < 1) return Error::make(ErrorCode::kInvalidArgument, "sampler: vocabulary of %d", vocab_size);
    if (!(config.temperature >= 0.0f) || !std::isfinite(config.temperature))
        return Error::make(ErrorCode::kInvalidArgument, "sampler: temperature %g is not a finite number ≥ 0",
                           static_cast<double>(config.temperature));
    if (config.seed == 0) return Error::make(ErrorCode::kInvalidArgument, "sampler: seed 0 would stall the xorshift generator");
    Sampler s(vocab_size, config);
    s.candidates_.resize(static_cast<size_t>(vocab_size));
    return s;
}

int Sampler::sample_topp(const float* probs, float coin) {
    const int n = vocab_size_;
    const float topp = config_.topp;
    // Values below (1 − topp)/(n − 1) cannot be in the nucleus; dropping them first keeps the sort short.
    const float cutoff = n > 1 ? (1.0f - topp) / static_cast<float>(n - 1) : 0.0f;
    int n0 = 0;
    for (int i = 0; i < n; i++)
        if (probs[i] >= cutoff) candidates_[n0++] = {probs[i], i};
    std::sort(candidates_.begin(), candidates_.begin() + n0, [](const ProbIndex& a, const ProbIndex& b) {
        return a.prob != b.prob ? a.prob > b.prob : a.index < b.index;
    });
    float cumulative = 0.0f;
    int last = n0 - 1;
    for (int i = 0; i < n0; i++) {
        cumulative += candidates_[i].prob;
        if (cumulative > topp) {
            last = i;
            break;
        }
    }
    const float r = coin * cumulative;
    float cdf = 0.0f;
    for (int i = 0; i <= last; i++) {
        cdf += candidates_[i].prob;
        if (r < cdf) return candidates_[i].index;
    }
    return candidates_[last].index;
}

Result<int> Sampler::sample(float* logits, const TokenMask* mask) {
    const int n = vocab_size_;
    if (mask) {
        if (mask->vocab_size() != n)
            return Error::make(ErrorCode::kInvalidArgument, "token mask is for a vocabulary of %d, the sampler's is %d",
                               mask->vocab_size(), n);
        if (mask->empty()) return Error::make(ErrorCode::kInvalidArgument, "token mask allows no token");
        mask->apply(logits);
    }
    if (config_.temperature == 0.0f) {
        const int best = argmax(logits, n);
        if (mask && !mask->allows(best))  // every allowed logit is -inf or NaN
            return Error::make(ErrorCode::kCorrupt, "no allowed token has a finite logit");
        return best;
    }
    for (int i = 0; i < n; i++) logits[i] /= config_.temperature;
    kernels::active().softmax_f32(logits, n);
    const float coin = rng_.next_f32();
    int next;
    if (config_.topp <= 0.0f || config_.topp >= 1.0f) {
        // Plain sampling from the whole distribution (llama2.c's sample_mult).
        float cdf = 0.0f;
        next = n - 1;
        for (int i = 0; i < n; i++) {
            cdf += logits[i];
            if (coin < cdf) {
                next = i;
                break;
            }
        }
    } else {
        next = sample_topp(logits, coin);
    }
    if (mask && !mask->allows(next)) {
        // Only reachable through rounding at the tail (cdf never passing the coin): take the most
        // probable allowed id instead of an id the mask forbids.
        next = argmax(logits, n);
        if (!mask->allows(next)) return Error::make(ErrorCode::kCorrupt, "no allowed token has a finite probability");
    }
    return next;
}

}  // namespace svla::runtime
