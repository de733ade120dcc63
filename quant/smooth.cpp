// See quant/smooth.h.
#include "quant/smooth.h"

#include <cmath>

namespace svla::quant {

void ActivationRanges::observe(int layer, int input, const float* x, int m, int k) {
    const size_t at = static_cast<size_t>(layer) * inputs_ + input;
    if (at >= max_.size()) return;
    std::vector<float>& mx = max_[at];
    if (mx.empty()) mx.assign(static_cast<size_t>(k), 0.0f);
    if (static_cast<int>(mx.size()) != k) return;
    for (int i = 0; i < m; i++)
        for (int j = 0; j < k; j++) {
            const float a = std::fabs(x[static_cast<size_t>(i) * k + j]);
            if (a > mx[static_cast<size_t>(j)]) mx[static_cast<size_t>(j)] = a;  // NaN never wins
        }
    if (input == 0) rows_ += m;
}

const std::vector<float>* ActivationRanges::get(int layer, int input) const {
    const size_t at = static_cast<size_t>(layer) * inputs_ + input;
    if (at >= max_.size() || max_[at].empty()) return nullptr;
    return &max_[at];
}

void smoothing_factors(const float* act_max, const float* w_max, int k, float alpha, float* s) {
    for (int j = 0; j < k; j++) {
        if (!(act_max[j] > 0.0f) || !(w_max[j] > 0.0f)) {
            s[j] = 1.0f;
            continue;
        }
        const double v = std::pow(static_cast<double>(act_max[j]), alpha) / std::pow(static_cast<double>(w_max[j]), 1.0 - alpha);
        s[j] = static_cast<float>(v < 1e-4 ? 1e-4 : v > 1e4 ? 1e4 : v);
    }
}

}  // namespace svla::quant
