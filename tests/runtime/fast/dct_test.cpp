// The orthonormal DCT-II basis against its definition.
#include "runtime/fast/dct.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

namespace svla::runtime::fast {
namespace {

TEST(Dct, MatchesTheDefinitionAndInverts) {
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-1, 1);
    for (uint32_t n : {1u, 2u, 5u, 10u, 16u, 50u}) {
        DctBasis basis(n);
        const uint32_t dim = 3;
        std::vector<double> x(n * dim), X(n * dim), back(n * dim);
        for (double& v : x) v = u(rng);
        basis.forward(x.data(), dim, X.data());
        for (uint32_t k = 0; k < n; k++) {
            for (uint32_t d = 0; d < dim; d++) {
                double s = 0;
                for (uint32_t t = 0; t < n; t++) s += x[t * dim + d] * std::cos(std::numbers::pi * k * (2 * t + 1) / (2.0 * n));
                s *= k == 0 ? std::sqrt(1.0 / n) : std::sqrt(2.0 / n);
                EXPECT_NEAR(X[k * dim + d], s, 1e-13) << n;
            }
        }
        basis.inverse(X.data(), dim, back.data());
        for (size_t i = 0; i < x.size(); i++) EXPECT_NEAR(back[i], x[i], 1e-14) << n;
    }
}

TEST(Dct, ConstantGoesToTheDcTerm) {
    DctBasis basis(10);
    std::vector<double> x(10, 1.0), X(10);
    basis.forward(x.data(), 1, X.data());
    EXPECT_NEAR(X[0], std::sqrt(10.0), 1e-15);  // the largest |X_k| a chunk in [-1, 1] can have
    for (int k = 1; k < 10; k++) EXPECT_NEAR(X[k], 0.0, 1e-15);
}

}  // namespace
}  // namespace svla::runtime::fast
