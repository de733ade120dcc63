#include "runtime/fast/dct.h"

#include <cmath>
#include <numbers>

namespace svla::fast {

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

void DctBasis::forward(const double* x, uint32_t dim, double* X) const {
    for (uint32_t k = 0; k < n_; k++) {
        for (uint32_t d = 0; d < dim; d++) {
            double s = 0;
            for (uint32_t t = 0; t < n_; t++) s += basis_[size_t{k} * n_ + t] * x[size_t{t} * dim + d];
            X[size_t{k} * dim + d] = s;
        }
    }
}

void DctBasis::inverse(const double* X, uint32_t dim, double* x) const {
    for (uint32_t t = 0; t < n_; t++) {
        for (uint32_t d = 0; d < dim; d++) {
            double s = 0;
            for (uint32_t k = 0; k < n_; k++) s += basis_[size_t{k} * n_ + t] * X[size_t{k} * dim + d];
            x[size_t{t} * dim + d] = s;
        }
    }
}

}  // namespace svla::fast
