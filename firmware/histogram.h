// svla executive — a fixed-memory latency histogram with ~1 % relative resolution, for percentiles of
// control period jitter and policy stage times without storing samples (no allocation after
// construction; record() is a few instructions, safe in the control loop).
//
// Bin i ≥ 1 holds values in [lo·r^(i−1), lo·r^i), r = 1.01; bin 0 holds values below lo. Percentiles
// are reported as the upper edge of their bin (≤ 1 % high); the exact max and mean are kept too.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

namespace svla::firmware {

class Histogram {
public:
    static constexpr int kBins = 2400;           // lo·1.01^2400 ≈ lo·2.3e10
    Histogram() = default;  // lo = 1e-3 (not explicit: arrays of histograms value-initialise)
    explicit Histogram(double lo) : lo_(lo) {}

    void record(double v) {
        if (!(v >= 0)) v = 0;  // NaN and negatives count as zero
        ++count_;
        sum_ += v;
        if (v > max_) max_ = v;
        int i = 0;
        if (v >= lo_) {
            i = 1 + static_cast<int>(std::log(v / lo_) * kInvLogRatio);
            if (i >= kBins) i = kBins - 1;
        }
        ++bins_[i];
    }
    // The value below which a share p (0..1) of the samples lie.
    double percentile(double p) const {
        if (count_ == 0) return 0;
        const double want = p * static_cast<double>(count_);
        std::uint64_t seen = 0;
        for (int i = 0; i < kBins; ++i) {
            seen += bins_[i];
            if (static_cast<double>(seen) >= want && bins_[i] > 0) {
                const double upper = i == 0 ? lo_ : lo_ * std::exp(i * kLogRatio);
                return upper < max_ ? upper : max_;
            }
        }
        return max_;
    }
    std::uint64_t count() const { return count_; }
    double max() const { return max_; }
    double mean() const { return count_ ? sum_ / static_cast<double>(count_) : 0; }
    void merge(const Histogram& o) {
        for (int i = 0; i < kBins; ++i) bins_[i] += o.bins_[i];
        count_ += o.count_;
        sum_ += o.sum_;
        if (o.max_ > max_) max_ = o.max_;
    }

private:
    static constexpr double kLogRatio = 0.00995033085316808;  // ln 1.01
    static constexpr double kInvLogRatio = 1.0 / kLogRatio;
    double lo_ = 1e-3;
    std::array<std::uint32_t, kBins> bins_{};
    std::uint64_t count_ = 0;
    double sum_ = 0;
    double max_ = 0;
};

}  // namespace svla::firmware
