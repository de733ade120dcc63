// Malformed CAN traffic — wrong DLCs, garbage SDO responses, unexpected COB-IDs, extended, remote
// and FD frames, forged feedback — never crashes the master and never commands motion.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "hal/canopen/cia402.h"
#include "tests/hal/can_frames.h"
#include "tests/hal/sim_world.h"

namespace svla::test {
namespace {

using namespace hal;
using can::CanFrame;


void bring_up_and_enable(SimWorld& w) {
    ASSERT_TRUE(w.setup_default().ok());
    ASSERT_TRUE(w.arm.bring_up().ok());
    ASSERT_TRUE(w.arm.enable().ok());
    w.cycles(10);
}

// Answers every SDO request to `node` with a frame of its own, ahead of the real drive.
class RogueSdoServer final : public can::SimProcess {
public:
    RogueSdoServer(can::SimBus& bus, uint8_t node, CanFrame reply) : bus_(bus), node_(node), reply_(reply) {
        EXPECT_TRUE(bus.open_endpoint(ep_, "sim0").ok());
    }
    void poll(int64_t) override {
        CanFrame f;
        while (ep_.receive(f).value()) {
            if (f.ident() == static_cast<uint32_t>(0x600 + node_)) {
                (void)bus_.inject_raw(reply_);
                sent++;
            }
        }
    }
    int sent = 0;

private:
    can::SimBus& bus_;
    can::SimBusEndpoint ep_;
    uint8_t node_;
    CanFrame reply_;
};

// Rebuilds the process order so that `first` runs before the robot at every tick.
void run_before_robot(SimWorld& w, can::SimProcess* first) {
    w.clock.remove_process(&w.robot);
    w.clock.add_process(first);
    w.clock.add_process(&w.robot);
}

TEST(MalformedTraffic, GarbageSdoResponseDuringBringUpIsAClearError) {
    SimWorld w;
    ASSERT_TRUE(w.setup_default().ok());
    // DLC 8 on node 3's response COB-ID, with the invalid command specifier 0xE0.
    RogueSdoServer rogue(w.bus, 3, frame(0x583, {0xE0, 0x00, 0x10, 0x00, 1, 2, 3, 4}));
    run_before_robot(w, &rogue);
    Status s = w.arm.bring_up();
    w.clock.remove_process(&rogue);
    ASSERT_FALSE(s.ok());
    EXPECT_GT(rogue.sent, 0);
    EXPECT_EQ(s.code(), ErrorCode::kCorrupt) << s.message();
    EXPECT_NE(std::string(s.message()).find("joint3 (node 3)"), std::string::npos) << s.message();
    EXPECT_NE(std::string(s.message()).find("aborted with 0x05040001"), std::string::npos) << s.message();
    EXPECT_EQ(w.arm.master().sdo().last_abort_code(), 0x05040001u);
    EXPECT_EQ(w.state().robot_mode, arm::RobotMode::kOff);
    for (int i = 0; i < w.robot.drive_count(); i++) EXPECT_NE(w.robot.drive(i).state(), arm::DriveState::kOperationEnabled);
}

TEST(MalformedTraffic, SdoResponseForAnotherObjectIsRefused) {
    SimWorld w;
    ASSERT_TRUE(w.setup_default().ok());
    // A well-formed expedited upload response, but for 0x1234:05 whatever was asked.
    RogueSdoServer rogue(w.bus, 2, frame(0x582, {0x43, 0x34, 0x12, 0x05, 0x92, 0x01, 0x02, 0x00}));
    run_before_robot(w, &rogue);
    Status s = w.arm.bring_up();
    w.clock.remove_process(&rogue);
    ASSERT_FALSE(s.ok());
    EXPECT_EQ(s.code(), ErrorCode::kCorrupt) << s.message();
    EXPECT_NE(std::string(s.message()).find("another object"), std::string::npos) << s.message();
}

TEST(MalformedTraffic, SdoResponsesWithAWrongDlcAreIgnored) {
    SimWorld w;
    ASSERT_TRUE(w.setup_default().ok());
    RogueSdoServer rogue(w.bus, 4, frame(0x584, {0x60, 0x00, 0x10, 0x00, 0}));  // DLC 5
    run_before_robot(w, &rogue);
    Status s = w.arm.bring_up();
    w.clock.remove_process(&rogue);
    ASSERT_TRUE(s.ok()) << s.message();
    EXPECT_GT(w.arm.master().sdo().ignored_frames(), 0u);
    ASSERT_TRUE(w.arm.enable().ok());
}

TEST(MalformedTraffic, EachKindIsCountedAndChangesNothing) {
    SimWorld w;
    bring_up_and_enable(w);
    const arm::ArmState before = w.state();
    canopen::Master& m = w.arm.master();
    const uint32_t unexpected0 = m.unexpected_frames();
    const int i2 = m.index_of_node(2);
    const uint32_t malformed0 = m.node(i2).malformed_frames;

    const CanFrame bad[] = {
        frame(0x182, {0x27, 0x02, 1}),                        // TPDO1 of node 2 with DLC 3 (mapping: 6)
        frame(0x282, {1, 2, 3, 4, 5, 6, 7, 8}),               // TPDO2 with DLC 8
        frame(0x702, {0x05, 0x00}),                           // heartbeat with DLC 2
        frame(0x702, {0x33}),                                 // heartbeat with no valid NMT state
        frame(0x082, {0x10, 0x00}),                           // EMCY with DLC 2
        frame(0x382, {1, 2, 3, 4, 5, 6}),                     // TPDO3: not configured
        frame(0x582, {0x43, 0x41, 0x60, 0x00, 0, 0, 0, 0}),   // SDO response nobody asked for
        frame(0x123, {1}),                                    // nobody's COB-ID
        frame(0x7FF, {}),
    };
    for (const CanFrame& f : bad) ASSERT_TRUE(w.faults.inject(f).ok());
    CanFrame eff = frame(0x18200002 | CanFrame::kEffFlag, {1, 2, 3, 4, 5, 6});
    CanFrame rtr = frame(0x182 | CanFrame::kRtrFlag, {});
    rtr.len = 6;
    CanFrame fd = frame(0x182, {0x27, 0x02, 0, 0, 0, 0, 0, 0, 1, 2, 3, 4});
    fd.flags = CanFrame::kFd;
    ASSERT_TRUE(w.faults.inject(eff).ok());
    ASSERT_TRUE(w.faults.inject(rtr).ok());
    ASSERT_TRUE(w.faults.inject(fd).ok());
    w.cycles(20);

    const arm::ArmState after = w.state();
    EXPECT_EQ(after.robot_mode, arm::RobotMode::kMove);
    EXPECT_FALSE(after.current_errors.any_stop());
    EXPECT_GE(m.node(i2).malformed_frames - malformed0, 5u);
    EXPECT_GE(m.unexpected_frames() - unexpected0, 3u);
    for (int j = 0; j < 7; j++) EXPECT_NEAR(after.robot.q[j], before.robot.q[j], 1e-5);
    EXPECT_EQ(after.drive_state[1], arm::DriveState::kOperationEnabled);
}

// Thousands of random frames on every COB-ID a drive may use toward the master (and many it may
// not), while the arm holds its pose: no crash, and no joint moves. Forged frames that are
// well-formed (an EMCY, a Fault statusword, a boot-up) may stop the arm — stopping is allowed;
// moving is not.
TEST(MalformedTraffic, RandomGarbageNeverCrashesAndNeverCommandsMotion) {
    SimWorld w;
    bring_up_and_enable(w);
    const arm::JointPositions hold = ready_pose();
    uint64_t rng = 12345;
    auto next = [&] {
        rng = rng * 6364136223846793005ull + 1442695040888963407ull;
        return static_cast<uint32_t>(rng >> 33);
    };
    static const uint16_t kBases[] = {0x080, 0x180, 0x280, 0x380, 0x480, 0x580, 0x700};
    int injected = 0, stopped_at = -1;
    double max_dev = 0;
    for (int k = 0; k < 3000; k++) {
        for (int n = 0; n < 4; n++) {
            CanFrame f;
            const uint32_t r = next();
            if (r % 10 < 7) {
                f.id = kBases[r % 7] + 1 + (next() % 8);  // our nodes' function codes toward the master
            } else {
                // Any 11-bit id except what only the master sends (NMT, SYNC, RPDOs, SDO requests).
                uint32_t id;
                do {
                    id = next() % 0x800;
                } while (id == 0 || id == 0x80 || (id >= 0x200 && id < 0x580) || (id >= 0x600 && id < 0x680));
                f.id = id;
            }
            if (next() % 50 == 0) f.id |= CanFrame::kEffFlag;
            if (next() % 50 == 0) f.id |= CanFrame::kRtrFlag;
            f.len = static_cast<uint8_t>(next() % 9);
            for (int b = 0; b < 8; b++) f.data[b] = static_cast<uint8_t>(next());
            ASSERT_TRUE(w.faults.inject(f).ok());
            injected++;
        }
        Status s = w.arm.cycle();
        if (!s.ok() && stopped_at < 0) stopped_at = k;
        const arm::ArmState st = w.state();
        if (st.robot_mode == arm::RobotMode::kMove) (void)w.arm.write_command(hold);
        for (int j = 0; j < 7; j++) {
            const double truth = w.robot.drive(j).position_exact() / w.config.joints[j].counts_per_rad;
            max_dev = std::max(max_dev, std::fabs(truth - hold.q[j]));
        }
    }
    std::printf("[ figures  ] %d random frames over 3000 cycles: largest joint deviation %.2f urad; first stop at "
                "cycle %d; master counted %u unexpected frames\n",
                injected, max_dev * 1e6, stopped_at, w.arm.master().unexpected_frames());
    EXPECT_LT(max_dev, 2e-5);  // standing still: within a few encoder counts
    for (int i = 0; i < w.robot.drive_count(); i++) {
        const double cpu = w.robot.drive(i).config().counts_per_unit;
        EXPECT_NEAR(w.robot.drive(i).target() / cpu, w.robot.drive(i).position() / cpu, 2e-5) << i;
    }
}

}  // namespace
}  // namespace svla::test
