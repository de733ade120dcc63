#include "runtime/fast/dct.h"

#include <cmath>
#include <numbers>

namespace svla::runtime::fast {

DctBasis::DctBasis(uint32_t n) : n_(n), basis_(size_t{n} * n) {
    const double f0 = std::sqrt(1.0 / n);
    const double fk = std::sqrt(2.0 / n);
    for (uint32_t k = 0; k < n; k++) {
        for (uint32_t t = 0; t < n; t++) {
            // cos(π m / (2n)) with m = k(2t+1) reduced modulo 4n, the period, to keep the argument small.
            uint64_t m = (uint64_t{k} * (2 * t + 1)) % (4 * uint64_t{n});
            double c = std::cos(std::numbers::pi * static_cast<double>(m) / (2.0 * n));
            basis_[size_t{k} * n + t] = (k == 0 ? f0 : fk) * c;
        }
    }
}

void DctBasis::multiply(const double* in, uint32_t dim, double* out, bool transpose) const {
    for (uint32_t i = 0; i < n_; i++) {
        for (uint32_t d = 0; d < dim; d++) {
            double s = 0;
            for (uint32_t j = 0; j < n_; j++) {
                double b = transpose ? basis_[size_t{j} * n_ + i] : basis_[size_t{i} * n_ + j];
                s += b * in[size_t{j} * dim + d];
            }
            out[size_t{i} * dim + d] = s;
        }
    }
}

}  // namespace svla::runtime::fast
