// See quant/accuracy.h.
#include "quant/accuracy.h"

#include <cmath>

namespace svla::quant {

int argmax(const float* x, int n) {
    int best = 0;
    for (int i = 1; i < n; i++)
        if (x[i] > x[best]) best = i;
    return best;
}

double kl_divergence_logits(const float* p, const float* q, int n) {
    double pmax = p[0], qmax = q[0];
    for (int i = 1; i < n; i++) {
        pmax = p[i] > pmax ? p[i] : pmax;
        qmax = q[i] > qmax ? q[i] : qmax;
    }
    double zp = 0.0, zq = 0.0;
    for (int i = 0; i < n; i++) {
        zp += std::exp(p[i] - pmax);
        zq += std::exp(q[i] - qmax);
    }
    const double lzp = std::log(zp) + pmax, lzq = std::log(zq) + qmax;
    double kl = 0.0;
    for (int i = 0; i < n; i++) {
        const double lp = p[i] - lzp, lq = q[i] - lzq;
        kl += std::exp(lp) * (lp - lq);
    }
    return kl > 0.0 ? kl : 0.0;  // rounding can leave a tiny negative
}

void LogitStats::add(const float* ref, const float* test, int vocab) {
    positions++;
    if (argmax(ref, vocab) == argmax(test, vocab)) top1_agree++;
    for (int i = 0; i < vocab; i++) {
        const double e = std::fabs(static_cast<double>(ref[i]) - test[i]);
        sum_abs_error += e;
        if (e > max_abs_error) max_abs_error = e;
    }
    logits += vocab;
    const double kl = kl_divergence_logits(ref, test, vocab);
    sum_kl += kl;
    if (kl > max_kl) max_kl = kl;
}

void LogitStats::merge(const LogitStats& o) {
    positions += o.positions;
    top1_agree += o.top1_agree;
    logits += o.logits;
    sum_abs_error += o.sum_abs_error;
    sum_kl += o.sum_kl;
    if (o.max_abs_error > max_abs_error) max_abs_error = o.max_abs_error;
    if (o.max_kl > max_kl) max_kl = o.max_kl;
}

}  // namespace svla::quant
