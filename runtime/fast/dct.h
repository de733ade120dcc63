// svla FAST — the orthonormal DCT-II along time and its inverse, as a precomputed N×N basis.
//
// scipy.fft.dct(x, axis=0, norm="ortho"):  X[k] = f_k Σ_n x[n] cos(πk(2n+1)/(2N)),  f_0 = √(1/N), f_k = √(2/N).
// idct(…, norm="ortho") is its transpose (the basis is orthonormal). N is the chunk horizon (5 or 10),
// so a matrix product is both the simplest and the fastest form.
#pragma once

#include <cstdint>
#include <vector>

namespace svla::runtime::fast {

class DctBasis {
public:
    DctBasis() = default;
    explicit DctBasis(uint32_t n);

    uint32_t size() const { return n_; }
    // x: n rows (time) × dim columns, row-major. X: n rows (frequency) × dim.
    void forward(const double* x, uint32_t dim, double* X) const { multiply(x, dim, X, false); }
    // X: n rows (frequency) × dim. x: n rows (time) × dim. The basis is orthonormal: the inverse is its
    // transpose.
    void inverse(const double* X, uint32_t dim, double* x) const { multiply(X, dim, x, true); }

private:
    void multiply(const double* in, uint32_t dim, double* out, bool transpose) const;

    uint32_t n_ = 0;
    std::vector<double> basis_;  // basis_[k*n + t] = f_k cos(πk(2t+1)/(2n))
};

}  // namespace svla::runtime::fast
