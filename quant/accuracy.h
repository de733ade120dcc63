// svla quant — how far a quantised model's logits are from the fp32 model's, token by token.
//
// For each compared position: top-1 agreement (argmax equal), the absolute logit errors (max and
// mean over every logit), and KL(p_ref ‖ p_test) of the two softmax distributions, in double.
#pragma once

#include <cstdint>

namespace svla::quant {

struct LogitStats {
    int64_t positions = 0;
    int64_t top1_agree = 0;
    int64_t logits = 0;
    double max_abs_error = 0.0;
    double sum_abs_error = 0.0;
    double sum_kl = 0.0;
    double max_kl = 0.0;

    // Adds one position: ref and test hold vocab logits each.
    void add(const float* ref, const float* test, int vocab);
    void merge(const LogitStats& o);

    double top1_agreement() const { return positions ? static_cast<double>(top1_agree) / positions : 0.0; }
    double mean_abs_error() const { return logits ? sum_abs_error / logits : 0.0; }
    double mean_kl() const { return positions ? sum_kl / positions : 0.0; }
};

// Index of the largest value (the first on ties), as greedy decoding picks it.
int argmax(const float* x, int n);

// KL(softmax(p) ‖ softmax(q)) in double.
double kl_divergence_logits(const float* p, const float* q, int n);

}  // namespace svla::quant
