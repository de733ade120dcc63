// The arena-backed string set behind every vocabulary.
#include "runtime/text/byte_string_index.h"

#include <gtest/gtest.h>

#include <string>

#include "tests/support/alloc_counter.h"

namespace svla::runtime::text {
namespace {

TEST(ByteStringIndex, NumbersStringsInInsertionOrder) {
    ByteStringIndex idx;
    EXPECT_EQ(idx.find("a"), ByteStringIndex::kAbsent);
    EXPECT_TRUE(idx.add("a"));
    EXPECT_TRUE(idx.add(std::string("\0b", 2)));
    EXPECT_TRUE(idx.add(""));
    EXPECT_FALSE(idx.add("a"));
    EXPECT_EQ(idx.size(), 3u);
    EXPECT_EQ(idx.find("a"), 0u);
    EXPECT_EQ(idx.find(std::string("\0b", 2)), 1u);
    EXPECT_EQ(idx.find("b"), ByteStringIndex::kAbsent);
    EXPECT_EQ(idx.find(""), 2u);
    EXPECT_EQ(idx.at(1), std::string_view("\0b", 2));
    EXPECT_EQ(idx.max_length(), 2u);
}

TEST(ByteStringIndex, GrowsAndKeepsEveryString) {
    ByteStringIndex idx;
    for (int i = 0; i < 20000; i++) ASSERT_TRUE(idx.add("tok" + std::to_string(i)));
    for (int i = 0; i < 20000; i++) ASSERT_EQ(idx.find("tok" + std::to_string(i)), static_cast<uint32_t>(i));
    EXPECT_EQ(idx.find("tok20000"), ByteStringIndex::kAbsent);
}

TEST(ByteStringIndex, LookupsDoNotAllocate) {
    ByteStringIndex idx;
    idx.reserve(100, 1000);
    for (int i = 0; i < 100; i++) idx.add(std::string(static_cast<size_t>(i % 9 + 1), static_cast<char>('a' + i % 26)) + char(i));
    test::AllocCounter counter;
    uint32_t hits = 0;
    for (int i = 0; i < 100; i++) hits += idx.find(idx.at(static_cast<uint32_t>(i))) == static_cast<uint32_t>(i);
    EXPECT_EQ(hits, 100u);
    EXPECT_EQ(counter.count(), 0);
}

}  // namespace
}  // namespace svla::runtime::text
