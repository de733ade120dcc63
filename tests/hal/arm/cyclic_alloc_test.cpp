// Fixed memory: after bring-up, the cyclic path (SYNC → PDO exchange → state update), the
// simulated drives answering it, fault reactions and candump recording allocate nothing.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "tests/hal/sim_world.h"
#include "tests/support/alloc_counter.h"

namespace svla::test {
namespace {

using namespace hal;

TEST(CyclicAlloc, NoHeapAllocationInTheControlCycle) {
    // (Under sanitizers only operator new is counted; AllocCounter::counts_malloc() says which.)
    const std::string log = hal_log_path("cyclic_alloc.candump.log");
    SimWorld w;
    Status setup = w.setup_default(log.c_str());
    ASSERT_TRUE(setup.ok()) << setup.message();
    ASSERT_TRUE(w.arm.bring_up().ok());
    ASSERT_TRUE(w.arm.enable().ok());
    w.cycles(10);

    arm::JointPositions q = ready_pose();
    arm::ArmState s;
    int64_t allocations = 0, bytes = 0;
    {
        AllocCounter counter;
        for (int k = 0; k < 2000; k++) {
            Status c = w.arm.cycle();
            if (!c.ok()) break;
            w.arm.read_state(s);
            // 0.1·(1 − cos): starts at rest, within the velocity, acceleration and jerk limits.
            for (int j = 0; j < 7; j++) q.q[j] = ready_pose().q[j] + 0.1 * (1 - std::cos((k + 1) * 1e-3 * M_PI));
            if (!w.arm.write_command(q).ok()) break;
            if (k == 1000) (void)w.arm.write_gripper({0.06, 0.1});
        }
        // The fault path too: a lost heartbeat, its detection and the quick stop of every drive.
        (void)w.faults.heartbeat_loss(2);
        for (int k = 0; k < 60; k++) (void)w.arm.cycle();
        w.arm.read_state(s);
        allocations = counter.count();
        bytes = counter.bytes();
    }
    EXPECT_EQ(s.robot_mode, arm::RobotMode::kFault);
    EXPECT_TRUE(s.current_errors.heartbeat_lost);
    EXPECT_GT(w.log.frames(), 40000u);
    EXPECT_EQ(allocations, 0) << bytes << " bytes allocated in the cyclic path";
    std::printf("[ figures  ] 2060 cycles with 8 simulated drives and candump recording: %lld allocations\n",
                static_cast<long long>(allocations));
}

}  // namespace
}  // namespace svla::test
