// The fixed thread pool: every thread runs each task once, ranges tile the work exactly, run()
// allocates nothing, and an int8 GEMV split over 1..4 threads gives the same bits.
#include <gtest/gtest.h>

#include <atomic>
#include <cstring>
#include <random>
#include <vector>

#include "kernels/kernels.h"
#include "quant/int8.h"
#include "runtime/thread_pool.h"
#include "tests/support/alloc_counter.h"

namespace svla::runtime {
namespace {

TEST(SplitRange, TilesTheRangeInAlignedContiguousPieces) {
    for (int64_t total : {0, 1, 15, 16, 17, 100, 14336, 184622})
        for (int64_t align : {1, 16, 64})
            for (int n : {1, 2, 3, 7}) {
                int64_t expect = 0;
                for (int t = 0; t < n; t++) {
                    int64_t b, e;
                    split_range(total, align, t, n, &b, &e);
                    ASSERT_LE(b, e);
                    if (b < e) {
                        ASSERT_EQ(b, expect) << total << " " << align << " " << n;
                        ASSERT_EQ(b % align, 0);
                        ASSERT_TRUE(e == total || e % align == 0);
                        expect = e;
                    }
                }
                ASSERT_EQ(expect, total);
            }
}

TEST(ThreadPool, RunsTheTaskOnceOnEveryThread) {
    auto pool = ThreadPool::create(3);
    ASSERT_TRUE(pool.ok()) << pool.message();
    EXPECT_EQ((*pool)->size(), 3);
    for (int round = 0; round < 200; round++) {
        std::atomic<int> hits[3] = {};
        auto f = [&](int t, int n) {
            EXPECT_EQ(n, 3);
            hits[t]++;
        };
        (*pool)->run_each(f);
        for (auto& h : hits) ASSERT_EQ(h.load(), 1) << "round " << round;
    }
}

TEST(ThreadPool, RefusesImpossibleSizes) {
    EXPECT_FALSE(ThreadPool::create(0).ok());
    EXPECT_FALSE(ThreadPool::create(100000).ok());
}

TEST(ThreadPool, RunAllocatesNothing) {
    auto pool = ThreadPool::create(2);
    ASSERT_TRUE(pool.ok());
    std::vector<int> out(1000, 0);
    auto body = [&](int64_t b, int64_t e) {
        for (int64_t i = b; i < e; i++) out[static_cast<size_t>(i)] += 1;
    };
    (*pool)->parallel_for(1000, 16, body);  // warm-up
    svla::test::AllocCounter counter;
    for (int i = 0; i < 100; i++) (*pool)->parallel_for(1000, 16, body);
    EXPECT_EQ(counter.count(), 0);
    for (int v : out) ASSERT_EQ(v, 101);
}

TEST(ThreadPool, Int8GemvGivesTheSameBitsOnAnyThreadCount) {
    const int n = 1000, k = 777;
    std::mt19937 rng(7);
    std::normal_distribution<float> nd;
    std::vector<float> w(static_cast<size_t>(n) * k), x(k);
    for (float& v : w) v = nd(rng);
    for (float& v : x) v = nd(rng);
    auto shape = *quant::int8_shape(n, k, 0);
    std::vector<int8_t> q(shape.q_bytes);
    std::vector<float> s(shape.scale_count);
    kernels::Int8Weights wt;
    ASSERT_TRUE(quant::quantize_weights(w.data(), shape, q.data(), s.data(), &wt).ok());
    std::vector<uint8_t> mem(quant::int8_rows_bytes(1, k));
    kernels::Int8Rows rows = *quant::bind_int8_rows(mem.data(), mem.size(), 1, k);
    const kernels::Table& t = kernels::active();
    t.quantize_rows_s8(&rows, x.data(), k, 1, k);
    std::vector<float> one(n);
    t.gemv_s8(one.data(), rows, wt, 0, n);
    for (int threads = 1; threads <= 4; threads++) {
        auto pool = ThreadPool::create(threads);
        ASSERT_TRUE(pool.ok());
        std::vector<float> y(n, -1.0f);
        (*pool)->parallel_for(n, kernels::kInt8PanelCols, [&](int64_t j0, int64_t j1) {
            t.gemv_s8(y.data(), rows, wt, static_cast<int>(j0), static_cast<int>(j1));
        });
        EXPECT_EQ(0, std::memcmp(one.data(), y.data(), sizeof(float) * n)) << threads << " threads";
    }
}

}  // namespace
}  // namespace svla::runtime
