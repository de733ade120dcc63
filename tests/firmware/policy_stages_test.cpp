// The stage timings of a policy step stay typed from the backend to the worker's statistics: a chunk
// carries Stage values, the worker keeps one histogram per Stage in the order they first came, and
// telemetry's prefill / decode sums take the local and the server's stages alike.
#include <gtest/gtest.h>

#include <cstring>
#include <set>
#include <string>

#include "firmware/policy_worker.h"
#include "tests/firmware/executive_world.h"

namespace svla::test {
namespace {

using firmware::Stage;

constexpr Stage kAllStages[] = {Stage::kJpegDecode, Stage::kResize,        Stage::kVqEncode,     Stage::kPrompt, Stage::kPrefill,
                                Stage::kDecode,     Stage::kFastDecode,    Stage::kStep,         Stage::kReplay, Stage::kServerPrefill,
                                Stage::kServerDecode, Stage::kServer,      Stage::kRoundtrip};

TEST(PolicyStages, EveryStageHasItsOwnName) {
    std::set<std::string> names;
    for (Stage s : kAllStages) {
        const std::string name = firmware::stage_name(s);
        EXPECT_NE(name, "?");
        EXPECT_LT(name.size(), 13u) << "the summary's column is 12 wide";
        names.insert(name);
    }
    EXPECT_EQ(names.size(), std::size(kAllStages));
    EXPECT_STREQ(firmware::stage_name(Stage::kServerPrefill), "srv prefill");
}

TEST(PolicyStages, PrefillAndDecodeSumLocalAndServerStages) {
    ActionChunk c;
    c.add_stage(Stage::kVqEncode, 5);
    c.add_stage(Stage::kPrefill, 7);
    c.add_stage(Stage::kDecode, 11);
    c.add_stage(Stage::kFastDecode, 13);
    c.add_stage(Stage::kServerPrefill, 17);
    c.add_stage(Stage::kServerDecode, 19);
    c.add_stage(Stage::kRoundtrip, 23);
    EXPECT_DOUBLE_EQ(c.prefill_ms(), 7 + 17);
    EXPECT_DOUBLE_EQ(c.decode_ms(), 11 + 19);
    ActionChunk replay;
    replay.add_stage(Stage::kReplay, 1);
    EXPECT_EQ(replay.prefill_ms(), 0);
    EXPECT_EQ(replay.decode_ms(), 0);
}

TEST(PolicyStages, ChunkKeepsAtMostMaxStages) {
    ActionChunk c;
    for (int i = 0; i < firmware::kMaxStages + 3; ++i) c.add_stage(Stage::kStep, i);
    EXPECT_EQ(c.n_stages, firmware::kMaxStages);
    EXPECT_EQ(c.stages[firmware::kMaxStages - 1].ms, firmware::kMaxStages - 1);
}

TEST(PolicyStages, WorkerRecordsEachStageByTypeInFirstSeenOrder) {
    ExecutiveConfig config = sim_config();
    config.min_step_period_ms = 1;
    int step = 0;
    ScriptedBackend backend([&step](const firmware::Observation&, ActionChunk* out) -> Status {
        out->steps = 5;
        // The second step adds a stage and gives the first two in the other order.
        if (step++ == 0) {
            out->add_stage(Stage::kPrefill, 2);
            out->add_stage(Stage::kDecode, 4);
        } else {
            out->add_stage(Stage::kDecode, 8);
            out->add_stage(Stage::kPrefill, 6);
            out->add_stage(Stage::kRoundtrip, 10);
        }
        return Status();
    });
    firmware::EventLog log;
    LatestValue<firmware::RobotSnapshot> robot;
    LatestValue<ActionChunk> chunks;
    firmware::PolicyWorker worker(config, backend, log, nullptr, robot, chunks);
    ASSERT_TRUE(worker.poll(1'000'000'000));
    ASSERT_TRUE(worker.poll(1'100'000'000));
    const firmware::PolicyStats& ps = worker.stats();
    ASSERT_EQ(ps.n_stages, 3);
    EXPECT_EQ(ps.stages[0], Stage::kPrefill);
    EXPECT_EQ(ps.stages[1], Stage::kDecode);
    EXPECT_EQ(ps.stages[2], Stage::kRoundtrip);
    ASSERT_NE(ps.stage(Stage::kDecode), nullptr);
    EXPECT_EQ(ps.stage(Stage::kDecode)->count(), 2u);
    EXPECT_DOUBLE_EQ(ps.stage(Stage::kDecode)->max(), 8);
    EXPECT_DOUBLE_EQ(ps.stage(Stage::kPrefill)->max(), 6);
    EXPECT_EQ(ps.stage(Stage::kRoundtrip)->count(), 1u);
    EXPECT_EQ(ps.stage(Stage::kServer), nullptr);
}

}  // namespace
}  // namespace svla::test
