// When svla-run refuses to start for want of real time (firmware/realtime.h): on the CAN HAL with
// control.realtime: true a failed memory lock or SCHED_FIFO is a refusal that says how to fix it;
// best_effort, the simulated HAL and realtime: false only warn (or do not try). And the memory
// helpers lock what they say (an mlock that the host refuses is reported, not hidden).
#include "firmware/realtime.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "firmware/arm_hal.h"
#include "firmware/config.h"

namespace svla::firmware {
namespace {

const Status kNoFifo = Error(ErrorCode::kIo, "SCHED_FIFO priority 80: Operation not permitted");
const Status kNoLock = Error(ErrorCode::kIo, "mlockall(MCL_CURRENT): Cannot allocate memory");

// control.realtime as the file says it, on the CAN HAL.
ExecutiveConfig can_config(const char* realtime) {
    const std::string yaml = std::string("policy:\n  replay:\n    episodes: e.json\ncontrol:\n  realtime: ") + realtime + "\n";
    auto c = parse_executive_config(yaml.c_str(), "test.yaml");
    EXPECT_TRUE(c.ok()) << c.message();
    ExecutiveConfig out = c.ok() ? *c : ExecutiveConfig();
    out.hal = HalKind::kCan;
    return out;
}

TEST(RealtimePolicy, TheCanHalRefusesWithoutFifoOrLockedMemory) {
    char warning[200];
    const ExecutiveConfig c = can_config("true");
    for (const Status* failed : {&kNoFifo, &kNoLock}) {
        const Status s = failed == &kNoFifo ? realtime_start_policy(c, Status(), kNoFifo, warning, sizeof warning)
                                            : realtime_start_policy(c, kNoLock, Status(), warning, sizeof warning);
        ASSERT_FALSE(s.ok());
        EXPECT_NE(std::string(s.message()).find(failed->message()), std::string::npos) << s.message();
        EXPECT_NE(std::string(s.message()).find("best_effort"), std::string::npos) << s.message();
    }
    EXPECT_TRUE(realtime_start_policy(c, Status(), Status(), warning, sizeof warning).ok());
    EXPECT_STREQ(warning, "");
}

TEST(RealtimePolicy, BestEffortSimulatedAndOffOnlyWarn) {
    char warning[200];
    const ExecutiveConfig best = can_config("best_effort");
    EXPECT_TRUE(best.realtime && best.realtime_best_effort);
    EXPECT_TRUE(realtime_start_policy(best, kNoLock, kNoFifo, warning, sizeof warning).ok());
    EXPECT_NE(std::string(warning).find("not real-time"), std::string::npos) << warning;

    ExecutiveConfig sim;  // hal.kind sim, realtime true
    EXPECT_TRUE(realtime_start_policy(sim, Status(), kNoFifo, warning, sizeof warning).ok());
    EXPECT_NE(std::string(warning).find("SCHED_FIFO"), std::string::npos) << warning;

    const ExecutiveConfig off = can_config("false");
    EXPECT_FALSE(off.realtime);
    EXPECT_TRUE(realtime_start_policy(off, kNoLock, kNoFifo, warning, sizeof warning).ok());
    EXPECT_STREQ(warning, "");
}

TEST(RealtimePolicy, TheConfigSaysTrueFalseOrBestEffort) {
    auto bad = parse_executive_config("policy:\n  replay:\n    episodes: e.json\ncontrol:\n  realtime: sometimes\n", "test.yaml");
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(std::string(bad.message()).find("best_effort"), std::string::npos) << bad.message();
    EXPECT_NE(std::string(bad.message()).find("test.yaml:5"), std::string::npos) << bad.message();
}

TEST(RealtimeMemory, LockRangeAndStackEitherLockOrSayWhy) {
    std::vector<char> block(64 * 1024, 1);
    const Status r = lock_range(block.data(), block.size());
    if (!r.ok()) {
        EXPECT_NE(std::string(r.message()).find("RLIMIT_MEMLOCK"), std::string::npos) << r.message();
    }
    const Status s = lock_thread_stack(kControlStackLockBytes);
    if (!s.ok()) {
        EXPECT_NE(std::string(s.message()).find("mlock"), std::string::npos) << s.message();
    }
}

// The real-time simulation's drives fault after 500 ms without a SYNC at every control rate (the
// heartbeats' relaxed time-out): 200 ms faulted a soak run on a loaded host (firmware/arm_hal.cpp).
TEST(RealtimeSimulation, TheDrivesSyncWatchdogIsHalfASecondAtEveryRate) {
    for (double rate : {250.0, 1000.0, 2000.0}) {
        ExecutiveConfig c;
        c.hal = HalKind::kSim;
        c.realtime = false;
        c.control_rate_hz = rate;
        auto hal = ArmHal::create(c, /*simulated_time=*/false, 0);
        ASSERT_TRUE(hal.ok()) << hal.message();
        ASSERT_NE((*hal)->robot(), nullptr);
        const std::int64_t period_ns = (*hal)->arm_config().sync_period_ns;
        for (int i = 0; i < (*hal)->robot()->drive_count(); ++i) {
            const std::int64_t watchdog_ns = (*hal)->robot()->drive(i).config().sync_loss_periods * period_ns;
            EXPECT_GE(watchdog_ns, 500'000'000) << "drive " << i << " at " << rate << " Hz";
            EXPECT_LT(watchdog_ns, 500'000'000 + period_ns) << "drive " << i << " at " << rate << " Hz";
        }
    }
}

}  // namespace
}  // namespace svla::firmware
