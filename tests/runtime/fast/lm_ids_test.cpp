// FAST ids in the LM vocabulary: UniVLA's 151642 − id, with base and direction as parameters.
#include "runtime/fast/lm_ids.h"

#include <gtest/gtest.h>

#include <vector>

#include "runtime/text/emu3_vocab.h"
#include "tests/support/alloc_counter.h"

namespace svla::runtime::fast {
namespace {

TEST(LmIdMap, UniVlaRanges) {
    // docs/model-formats.md §3.1: LIBERO (vocab 2048) uses 151642..149595; Bridge and CALVIN (1024) 151642..150619.
    LmIdMap libero = LmIdMap::create(text::emu3::kFastLmBase, LmDirection::kDown, 2048).value();
    EXPECT_EQ(libero.lm_first(), 149595u);
    EXPECT_EQ(libero.lm_last(), 151642u);
    LmIdMap bridge = LmIdMap::create(text::emu3::kFastLmBase, LmDirection::kDown, 1024).value();
    EXPECT_EQ(bridge.lm_first(), 150619u);
    EXPECT_EQ(*bridge.to_lm(0), 151642u);
    EXPECT_EQ(*bridge.to_lm(1023), 150619u);
    EXPECT_EQ(*bridge.to_fast(151642), 0u);
    EXPECT_EQ(*bridge.to_fast(150619), 1023u);
    EXPECT_FALSE(bridge.to_lm(1024).ok());
    // Golden FAST+ ids -> LM ids (docs/model-formats.md §4.7): 1431 -> 150211, 438 -> 151204, 1926 -> 149716.
    EXPECT_EQ(*libero.to_lm(1431), 150211u);
    EXPECT_EQ(*libero.to_lm(438), 151204u);
    EXPECT_EQ(*libero.to_lm(1926), 149716u);
}

TEST(LmIdMap, OffByOneIdAndNeighboursAreNotActions) {
    LmIdMap m = LmIdMap::create(151642, LmDirection::kDown, 1024).value();
    // UniVLA's mask allows range(151642 - V, 151642 + 1): 151642 - 1024 = 150618 is FAST id 1024.
    for (uint32_t lm : {150618u, 151643u, text::emu3::kEoa, 0u}) {
        EXPECT_FALSE(m.is_action(lm)) << lm;
        Result<uint32_t> r = m.to_fast(lm);
        ASSERT_FALSE(r.ok()) << lm;
        EXPECT_EQ(r.error().code(), ErrorCode::kCorrupt);
    }
    EXPECT_NE(std::string(m.to_fast(150618).message()).find("FAST id 1024"), std::string::npos);
}

TEST(LmIdMap, UpwardsAndOtherBases) {
    LmIdMap up = LmIdMap::create(1000, LmDirection::kUp, 10).value();
    EXPECT_EQ(up.lm_first(), 1000u);
    EXPECT_EQ(up.lm_last(), 1009u);
    EXPECT_EQ(*up.to_lm(3), 1003u);
    EXPECT_EQ(*up.to_fast(1009), 9u);
    EXPECT_FALSE(up.to_fast(999).ok());
    EXPECT_FALSE(LmIdMap::create(5, LmDirection::kDown, 10).ok());  // would go below 0
    EXPECT_FALSE(LmIdMap::create(0x7FFFFFF0u, LmDirection::kUp, 100).ok());
    EXPECT_FALSE(LmIdMap::create(100, LmDirection::kDown, 0).ok());
}

TEST(LmIdMap, BatchConversionNamesTheBadTokenAndDoesNotAllocate) {
    LmIdMap m = LmIdMap::create(151642, LmDirection::kDown, 2048).value();
    std::vector<uint32_t> lm = {151642, 150211, 149595}, fast(3);
    std::vector<uint32_t> bad = lm;
    bad[1] = 151845;
    Status good_st, bad_st;
    {
        test::AllocCounter counter;
        good_st = m.to_fast(lm, fast);
        bad_st = m.to_fast(bad, fast);
        EXPECT_EQ(counter.count(), 0);
    }
    ASSERT_TRUE(good_st.ok());
    EXPECT_EQ(fast[0], 0u);
    EXPECT_EQ(fast[1], 1431u);
    EXPECT_EQ(fast[2], 2047u);
    Status st = bad_st;
    ASSERT_FALSE(st.ok());
    EXPECT_NE(std::string(st.message()).find("generated token 1"), std::string::npos) << st.message();
}

}  // namespace
}  // namespace svla::runtime::fast
