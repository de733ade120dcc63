// svla quant — SmoothQuant calibration (Xiao et al., "SmoothQuant: Accurate and Efficient
// Post-Training Quantization for Large Language Models", 2023).
//
// Per-token int8 activations lose the small values of a row whose few channels are large. Dividing
// input channel j by s_j and multiplying the weights that read it by s_j leaves the product
// unchanged and moves the range from activations to weights (which have a scale per output
// channel):  s_j = max|X_j|^α / max|W_j|^(1−α).  The division is folded offline into whatever
// makes X (an RMSNorm weight, V's rows, up's rows), so the runtime does nothing new. This file holds
// the statistic and the formula; tools/int8/smooth.h applies them to a model image.
#pragma once

#include <cstddef>
#include <vector>

namespace svla::quant {

// The largest |x| seen per input channel, for each (layer, input) pair a decoder reports.
class ActivationRanges {
public:
    ActivationRanges(int layers, int inputs) : inputs_(inputs), max_(static_cast<size_t>(layers) * inputs) {}
    void observe(int layer, int input, const float* x, int m, int k);
    // Null when that input was never seen.
    const std::vector<float>* get(int layer, int input) const;
    int rows_seen() const { return rows_; }

private:
    int inputs_;
    std::vector<std::vector<float>> max_;
    int rows_ = 0;
};

// s[j] = act_max[j]^α / w_max[j]^(1−α), or 1 where either maximum is 0; clamped to [1e-4, 1e4].
void smoothing_factors(const float* act_max, const float* w_max, int k, float alpha, float* s);

}  // namespace svla::quant
