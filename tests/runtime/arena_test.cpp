// The arena and the lifetime planner: buffers live at the same time never share bytes, buffers that
// do not may, and the plan is never worse than laying buffers end to end.
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "runtime/arena.h"

namespace svla::runtime {
namespace {

void expect_valid(const std::vector<PlannedBuffer>& p, uint64_t high, uint64_t alignment) {
    for (size_t i = 0; i < p.size(); i++) {
        EXPECT_EQ(p[i].offset % alignment, 0u) << p[i].name;
        EXPECT_LE(p[i].offset + p[i].bytes, high);
        for (size_t j = 0; j < i; j++) {
            const bool live_together = p[i].first <= p[j].last && p[j].first <= p[i].last;
            const bool disjoint = p[i].offset + p[i].bytes <= p[j].offset || p[j].offset + p[j].bytes <= p[i].offset;
            if (live_together) {
                ASSERT_TRUE(disjoint) << i << " and " << j;
            }
        }
    }
}

TEST(Planner, SequentialBuffersShareAndOverlappingOnesDoNot) {
    std::vector<PlannedBuffer> p;
    const uint64_t high = plan_buffers({{"a", 1000, 0, 1}, {"b", 1000, 2, 3}, {"c", 100, 0, 3}}, &p);
    EXPECT_EQ(p[0].offset, p[1].offset);   // a and b never live together
    EXPECT_NE(p[2].offset, p[0].offset);
    EXPECT_EQ(high, 1024u + 100u);         // a/b at 0, c after them (aligned to 64)
    expect_valid(p, high, 64);
}

TEST(Planner, RandomLifetimesNeverCollide) {
    std::mt19937 rng(11);
    for (int round = 0; round < 200; round++) {
        std::vector<BufferRequest> req;
        uint64_t sum = 0;
        const int n = 1 + int(rng() % 20);
        for (int i = 0; i < n; i++) {
            const int a = int(rng() % 16), b = a + int(rng() % 6);
            const uint64_t bytes = 1 + rng() % 5000;
            req.push_back({"buf", bytes, a, b});
            sum += (bytes + 63) / 64 * 64;
        }
        std::vector<PlannedBuffer> p;
        const uint64_t high = plan_buffers(req, &p);
        expect_valid(p, high, 64);
        EXPECT_LE(high, sum);
        ASSERT_EQ(p.size(), req.size());
        for (size_t i = 0; i < p.size(); i++) EXPECT_EQ(p[i].bytes, req[i].bytes);
    }
}

TEST(Arena, CarvesAlignedRegionsWithinItsBudget) {
    auto a = Arena::reserve(1000);
    ASSERT_TRUE(a.ok());
    EXPECT_EQ(a->capacity(), 1024u);
    auto r1 = a->carve("one", 100);
    auto r2 = a->carve("two", 200);
    ASSERT_TRUE(r1.ok() && r2.ok());
    EXPECT_EQ(reinterpret_cast<uintptr_t>(r1->ptr) % 64, 0u);
    EXPECT_EQ(reinterpret_cast<uintptr_t>(r2->ptr) % 64, 0u);
    EXPECT_EQ(r2->ptr - r1->ptr, 128);
    EXPECT_EQ(r1->ptr[99], 0);  // zeroed at reservation
    a->note_used(r2->region, 150);
    a->note_used(r2->region, 50);
    EXPECT_EQ(a->regions()[1].used, 150u);
    auto big = a->carve("three", 800);
    ASSERT_FALSE(big.ok());
    EXPECT_EQ(big.error().code(), ErrorCode::kOutOfMemory);
    EXPECT_NE(std::string(big.message()).find("region 'three' needs 800 B"), std::string::npos) << big.message();
    Arena moved = std::move(a).value();
    EXPECT_EQ(moved.regions().size(), 2u);
    EXPECT_EQ(format_bytes(1536), "1.50 KiB");
}

}  // namespace
}  // namespace svla::runtime
