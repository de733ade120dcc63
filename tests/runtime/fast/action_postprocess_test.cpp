// Un-normalisation with q01/q99 and the gripper rules of the eval wrappers.
#include "runtime/fast/action_postprocess.h"

#include <gtest/gtest.h>

#include <vector>

#include "tests/runtime/text/fixtures.h"
#include "tests/support/alloc_counter.h"

namespace svla::runtime::fast {
namespace {

TEST(NormStats, ReadsTheUniVlaFiles) {
    struct Want { const char* file; const char* key; double q01_5; };
    for (Want w : {Want{"libero", "libero", -0.2240490058320433}, Want{"bridge", "bridge_robot", -0.20778717060421048},
                   Want{"calvin", "calvin_abcd", 0}}) {
        Result<NormBounds> b = parse_norm_stats(test::read_data(std::string("fast_tokenizers/norm_stats/") + w.file + ".json"), w.key);
        ASSERT_TRUE(b.ok()) << b.message();
        EXPECT_EQ(b->q01.size(), 7u);
        EXPECT_EQ(b->q99.size(), 7u);
        if (w.q01_5 != 0) {
            EXPECT_EQ(b->q01[5], w.q01_5);
        }
    }
    EXPECT_FALSE(parse_norm_stats(test::read_data("fast_tokenizers/norm_stats/libero.json"), "bridge_robot").ok());
    EXPECT_FALSE(parse_norm_stats("{\"norm_stats\": {\"x\": {\"q01\": [1], \"q99\": [1, 2]}}}", "x").ok());
    EXPECT_FALSE(parse_norm_stats("{\"norm_stats\": {\"x\": {\"q01\": [\"a\"], \"q99\": [1]}}}", "x").ok());
    EXPECT_FALSE(parse_norm_stats("not json", "x").ok());
}

TEST(ActionPostprocessor, UnnormalisesLikeTheWrappers) {
    PostprocessConfig cfg;
    cfg.bounds = {{-1.0, 0.0, -0.5}, {1.0, 2.0, 0.5}};
    ActionPostprocessor p = ActionPostprocessor::create(cfg, 3).value();
    std::vector<double> chunk = {-1, -1, -1, 1, 1, 1, 0, 0.5, 0.25};
    ASSERT_TRUE(p.apply(chunk, {3, 3}).ok());
    const std::vector<double> want = {-1, 0, -0.5, 1, 2, 0.5, 0, 1.5, 0.125};
    for (size_t i = 0; i < want.size(); i++) EXPECT_DOUBLE_EQ(chunk[i], want[i]) << i;
}

TEST(ActionPostprocessor, LiberoAndCalvinTakeTheSignOfTheGripper) {
    NormBounds libero = parse_norm_stats(test::read_data("fast_tokenizers/norm_stats/libero.json"), "libero").value();
    PostprocessConfig cfg{libero, GripperRule::kSign};
    ActionPostprocessor p = ActionPostprocessor::create(cfg, 7).value();
    std::vector<double> chunk(14, 0.0);
    chunk[6] = 0.01;    // un-normalised: 0.5*1.01*(q99-q01)+q01 > 0 -> +1
    chunk[13] = -0.01;  // < 0 -> -1
    ASSERT_TRUE(p.apply(chunk, {2, 7}).ok());
    EXPECT_EQ(chunk[6], 1.0);
    EXPECT_EQ(chunk[13], -1.0);
    EXPECT_DOUBLE_EQ(chunk[0], 0.5 * (libero.q99[0] - libero.q01[0]) + libero.q01[0]);
}

TEST(ActionPostprocessor, BridgeThresholdWithLateClose) {
    // Un-normalised gripper in [0, 1]; with no bounds the values are taken as they come.
    PostprocessConfig cfg;
    cfg.gripper = GripperRule::kBridgeLateClose;
    ActionPostprocessor structvla = ActionPostprocessor::create(cfg, 1).value();  // late_close 1: threshold
    std::vector<double> g = {0.9, 0.2, 0.51, 0.5};
    ASSERT_TRUE(structvla.apply(g, {4, 1}).ok());
    EXPECT_EQ(g, (std::vector<double>{1, -1, 1, -1}));

    cfg.late_close_steps = 2;
    ActionPostprocessor late = ActionPostprocessor::create(cfg, 1).value();
    std::vector<double> a = {0.9, 0.9, 0.9, 0.1, 0.9};
    ASSERT_TRUE(late.apply(a, {5, 1}).ok());
    EXPECT_EQ(a, (std::vector<double>{-1, 1, 1, -1, -1}));
    std::vector<double> b = {0.9};  // the run carries over into the next chunk ...
    ASSERT_TRUE(late.apply(b, {1, 1}).ok());
    EXPECT_EQ(b[0], 1.0);
    late.reset();  // ... until the episode restarts
    b = {0.9};
    ASSERT_TRUE(late.apply(b, {1, 1}).ok());
    EXPECT_EQ(b[0], -1.0);
}

TEST(ActionPostprocessor, ChecksItsConfigAndDoesNotAllocate) {
    EXPECT_FALSE(ActionPostprocessor::create({}, 0).ok());
    PostprocessConfig wrong;
    wrong.bounds = {{0, 0}, {1, 1}};
    EXPECT_FALSE(ActionPostprocessor::create(wrong, 7).ok());
    PostprocessConfig inverted;
    inverted.bounds = {{1}, {0}};
    EXPECT_FALSE(ActionPostprocessor::create(inverted, 1).ok());
    PostprocessConfig far;
    far.gripper = GripperRule::kSign;
    far.gripper_dim = 9;
    EXPECT_FALSE(ActionPostprocessor::create(far, 7).ok());

    NormBounds bridge = parse_norm_stats(test::read_data("fast_tokenizers/norm_stats/bridge.json"), "bridge_robot").value();
    ActionPostprocessor p = ActionPostprocessor::create({bridge, GripperRule::kBridgeLateClose}, 7).value();
    std::vector<double> chunk(35, 0.3);
    test::AllocCounter counter;
    EXPECT_TRUE(p.apply(chunk, {5, 7}).ok());
    EXPECT_FALSE(p.apply(chunk, {7, 5}).ok());
    EXPECT_EQ(counter.count(), 0);
}

}  // namespace
}  // namespace svla::runtime::fast
