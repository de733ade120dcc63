// Samplers: greedy, llama2.c's temperature / top-p semantics against a reference written out the
// long way, the RNG, the token mask, and no allocation while sampling.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

#include "runtime/sampler.h"
#include "tests/support/alloc_counter.h"

namespace svla::runtime {
namespace {

std::vector<float> some_logits(int n, uint64_t seed) {
    XorShiftRng rng(seed);
    std::vector<float> l(static_cast<size_t>(n));
    for (float& x : l) x = 6.0f * (rng.next_f32() - 0.5f);
    return l;
}

TEST(Sampler, XorShiftIsLlama2csGenerator) {
    // The recurrence written out: x ^= x >> 12; x ^= x << 25; x ^= x >> 27; out = (x · 0x2545F4914F6CDD1D) >> 32.
    uint64_t x = 42;
    XorShiftRng rng(42);
    for (int i = 0; i < 1000; i++) {
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        const uint32_t want = static_cast<uint32_t>((x * 0x2545F4914F6CDD1Dull) >> 32);
        ASSERT_EQ(rng.next_u32(), want) << i;
    }
    XorShiftRng f(7);
    for (int i = 0; i < 1000; i++) {
        const float v = f.next_f32();
        ASSERT_GE(v, 0.0f);
        ASSERT_LT(v, 1.0f);
    }
}

TEST(Sampler, GreedyIsArgmaxFirstOnTies) {
    auto s = Sampler::create(5, {0.0f, 0.9f, 1});
    ASSERT_TRUE(s.ok());
    std::vector<float> l = {1, 3, 3, -2, 0};
    EXPECT_EQ(*s->sample(l.data()), 1);
}

// llama2.c's sample() the long way: temperature, softmax in double-free fp32 order, a full stable
// sort for top-p, the same coin.
int reference_sample(std::vector<float> logits, float temperature, float topp, XorShiftRng& rng) {
    const int n = static_cast<int>(logits.size());
    for (float& x : logits) x /= temperature;
    float max = *std::max_element(logits.begin(), logits.end());
    float sum = 0;
    for (float& x : logits) {
        x = std::exp(x - max);
        sum += x;
    }
    for (float& x : logits) x /= sum;
    const float coin = rng.next_f32();
    if (topp <= 0 || topp >= 1) {
        float cdf = 0;
        for (int i = 0; i < n; i++) {
            cdf += logits[i];
            if (coin < cdf) return i;
        }
        return n - 1;
    }
    std::vector<int> idx(static_cast<size_t>(n));
    std::iota(idx.begin(), idx.end(), 0);
    const float cutoff = (1.0f - topp) / static_cast<float>(n - 1);
    idx.erase(std::remove_if(idx.begin(), idx.end(), [&](int i) { return logits[i] < cutoff; }), idx.end());
    std::stable_sort(idx.begin(), idx.end(), [&](int a, int b) { return logits[a] > logits[b]; });
    float cum = 0;
    size_t last = idx.size() - 1;
    for (size_t i = 0; i < idx.size(); i++) {
        cum += logits[idx[i]];
        if (cum > topp) {
            last = i;
            break;
        }
    }
    const float r = coin * cum;
    float cdf = 0;
    for (size_t i = 0; i <= last; i++) {
        cdf += logits[idx[i]];
        if (r < cdf) return idx[i];
    }
    return idx[last];
}

TEST(Sampler, TemperatureAndTopPFollowLlama2c) {
    for (float topp : {0.0f, 0.5f, 0.9f, 1.0f}) {
        for (float temperature : {0.5f, 1.0f, 1.7f}) {
            auto s = Sampler::create(512, {temperature, topp, 1234});
            ASSERT_TRUE(s.ok());
            XorShiftRng ref_rng(1234);
            for (int step = 0; step < 200; step++) {
                std::vector<float> l = some_logits(512, 1000 + step);
                const int want = reference_sample(l, temperature, topp, ref_rng);
                ASSERT_EQ(*s->sample(l.data()), want) << "temperature " << temperature << " topp " << topp << " step " << step;
            }
        }
    }
}

TEST(Sampler, FrequenciesFollowTheDistribution) {
    const std::vector<float> logits = {std::log(0.5f), std::log(0.3f), std::log(0.2f)};
    auto s = Sampler::create(3, {1.0f, 1.0f, 99});
    ASSERT_TRUE(s.ok());
    int counts[3] = {};
    for (int i = 0; i < 20000; i++) {
        std::vector<float> l = logits;
        counts[*s->sample(l.data())]++;
    }
    EXPECT_NEAR(counts[0] / 20000.0, 0.5, 0.02);
    EXPECT_NEAR(counts[1] / 20000.0, 0.3, 0.02);
    EXPECT_NEAR(counts[2] / 20000.0, 0.2, 0.02);
}

TEST(TokenMask, MergesRangesAndAnswersMembership) {
    TokenMask m(100);
    ASSERT_TRUE(m.allow_range(10, 20).ok());
    ASSERT_TRUE(m.allow_range(30, 40).ok());
    ASSERT_TRUE(m.allow_range(18, 31).ok());  // joins both
    ASSERT_TRUE(m.allow(99).ok());
    ASSERT_TRUE(m.allow(5).ok());
    ASSERT_EQ(m.ranges().size(), 3u);
    EXPECT_EQ(m.ranges()[1].begin, 10);
    EXPECT_EQ(m.ranges()[1].end, 40);
    EXPECT_EQ(m.allowed_count(), 32);
    EXPECT_TRUE(m.allows(5));
    EXPECT_FALSE(m.allows(6));
    EXPECT_TRUE(m.allows(39));
    EXPECT_FALSE(m.allows(40));
    EXPECT_TRUE(m.allows(99));
    EXPECT_FALSE(m.allow_range(90, 101).ok());
    EXPECT_FALSE(m.allow(-1).ok());
    std::vector<float> l(100, 1.0f);
    m.apply(l.data());
    for (int i = 0; i < 100; i++)
        EXPECT_EQ(std::isinf(l[i]), !m.allows(i)) << i;
}

TEST(TokenMask, SamplersOnlyReturnAllowedIds) {
    // The policy's shape of mask: a contiguous id range plus one stop id.
    TokenMask m(512);
    ASSERT_TRUE(m.allow_range(400, 448).ok());
    ASSERT_TRUE(m.allow(7).ok());
    for (float temperature : {0.0f, 0.7f, 1.5f}) {
        auto s = Sampler::create(512, {temperature, 0.9f, 5});
        ASSERT_TRUE(s.ok());
        for (int step = 0; step < 300; step++) {
            std::vector<float> l = some_logits(512, 77 + step);
            l[3] = 100.0f;  // the most likely token overall is not allowed
            const int id = *s->sample(l.data(), &m);
            ASSERT_TRUE(m.allows(id)) << id;
        }
    }
    auto greedy = Sampler::create(512, {0.0f, 0.9f, 5});
    std::vector<float> l = some_logits(512, 3);
    l[420] = 50.0f;
    l[3] = 100.0f;
    EXPECT_EQ(*greedy->sample(l.data(), &m), 420);
    TokenMask empty(512), wrong(10);
    EXPECT_FALSE(greedy->sample(l.data(), &empty).ok());
    EXPECT_FALSE(greedy->sample(l.data(), &wrong).ok());
    std::vector<float> nan(512, std::numeric_limits<float>::quiet_NaN());
    EXPECT_FALSE(greedy->sample(nan.data(), &m).ok());
}

TEST(Sampler, RefusesBadConfigurationsAndAllocatesNothing) {
    EXPECT_FALSE(Sampler::create(10, {1.0f, 0.9f, 0}).ok());
    EXPECT_FALSE(Sampler::create(10, {-1.0f, 0.9f, 1}).ok());
    EXPECT_FALSE(Sampler::create(0, {1.0f, 0.9f, 1}).ok());
    auto s = Sampler::create(4096, {0.9f, 0.9f, 3});
    TokenMask m(4096);
    ASSERT_TRUE(m.allow_range(100, 3000).ok());
    std::vector<float> l = some_logits(4096, 1);
    int64_t n;
    {
        test::AllocCounter counter;
        for (int i = 0; i < 50; i++) {
            l[static_cast<size_t>(i)] += 0.1f;
            ASSERT_TRUE(s->sample(l.data(), &m).ok());
        }
        n = counter.count();
    }
    EXPECT_EQ(n, 0);
}

}  // namespace
}  // namespace svla::runtime
