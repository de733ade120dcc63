// Faults, each injected into the running simulated arm, each expected to end in a safe state with a
// clear error: heartbeat loss, EMCY, following error, a drive stuck in Fault, a dead node, SDO aborts
// and timeouts, bus-off, error passive, and a TX queue that stays full.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "hal/canopen/cia402.h"
#include "tests/hal/sim_world.h"

namespace svla::test {
namespace {

using namespace hal;

bool contains(const char* haystack, const char* needle) { return std::string(haystack).find(needle) != std::string::npos; }

void bring_up_and_enable(SimWorld& w) {
    ASSERT_TRUE(w.setup_default().ok());
    Status up = w.arm.bring_up();
    ASSERT_TRUE(up.ok()) << up.message();
    Status en = w.arm.enable();
    ASSERT_TRUE(en.ok()) << en.message();
    w.cycles(20);
}

// Runs cycles until one returns an error (at most max); returns the cycle index (−1 if none).
int cycle_until_error(SimWorld& w, int max, Status* error) {
    for (int k = 0; k < max; k++) {
        Status s = w.arm.cycle();
        if (!s.ok()) {
            *error = s;
            return k;
        }
    }
    return -1;
}

bool all_quick_stopped(const SimWorld& w, const arm::ArmState& s) {
    for (int j = 0; j < 7; j++)
        if (s.drive_state[j] != arm::DriveState::kQuickStopActive) return false;
    return s.gripper.drive_state == arm::DriveState::kQuickStopActive || !w.config.gripper.present;
}

TEST(Faults, HeartbeatLossQuickStopsAllDrivesWithinThreeSyncPeriods) {
    SimWorld w;
    bring_up_and_enable(w);
    const int64_t injected = w.clock.now_ns();
    ASSERT_TRUE(w.faults.heartbeat_loss(4).ok());
    Status err;
    const int k = cycle_until_error(w, 200, &err);
    ASSERT_GE(k, 0) << "the lost heartbeat was never reported";
    const int64_t detected = w.clock.now_ns();
    EXPECT_EQ(err.code(), ErrorCode::kTimeout);
    EXPECT_TRUE(contains(err.message(), "heartbeat of joint4 (node 4) lost")) << err.message();
    arm::ArmState s = w.state();
    EXPECT_TRUE(s.current_errors.heartbeat_lost);
    EXPECT_EQ(s.current_errors.lost_nodes, 1u << 3);
    EXPECT_EQ(s.robot_mode, arm::RobotMode::kFault);

    // The detecting cycle already sent the quick stop; count the SYNC periods until every drive,
    // as its own statusword reports it, is in Quick stop active.
    int periods = 0;
    while (!all_quick_stopped(w, s) && periods < 10) {
        ASSERT_TRUE(w.arm.cycle().ok());
        s = w.state();
        periods++;
    }
    EXPECT_TRUE(all_quick_stopped(w, s));
    EXPECT_LE(periods, 3) << "quick stop took " << periods << " SYNC periods after detection";
    for (int i = 0; i < w.robot.drive_count(); i++)
        EXPECT_EQ(w.robot.drive(i).state(), arm::DriveState::kQuickStopActive) << w.robot.drive(i).config().name;
    std::printf("[ figures  ] heartbeat loss: detected %.1f ms after the last heartbeat was suppressed (consumer "
                "time %u ms, producer %u ms); all 8 drives in Quick stop active %d SYNC period(s) after detection\n",
                (detected - injected) / 1e6, w.config.heartbeat_consumer_ms, w.config.heartbeat_producer_ms, periods);

    // Motion commands are refused while the fault is latched.
    EXPECT_EQ(w.arm.write_command(ready_pose()).code(), ErrorCode::kState);
    EXPECT_EQ(w.arm.enable().code(), ErrorCode::kState);
    // The heartbeat comes back: recover and move again.
    ASSERT_TRUE(w.faults.heartbeat_loss(4, false).ok());
    Status r = w.arm.recover();
    ASSERT_TRUE(r.ok()) << r.message();
    ASSERT_TRUE(w.arm.enable().ok());
    EXPECT_EQ(w.state().robot_mode, arm::RobotMode::kMove);
}

TEST(Faults, EmcySurfacesTheDrivesFaultWithItsCode) {
    SimWorld w;
    bring_up_and_enable(w);
    ASSERT_TRUE(w.faults.emergency(3, 0x2310, 0x03).ok());  // output current too high
    Status err;
    ASSERT_GE(cycle_until_error(w, 20, &err), 0);
    EXPECT_EQ(err.code(), ErrorCode::kDevice);
    EXPECT_TRUE(contains(err.message(), "EMCY from joint3 (node 3): 0x2310")) << err.message();
    w.cycles(10);
    arm::ArmState s = w.state();
    EXPECT_TRUE(s.current_errors.emergency);
    EXPECT_TRUE(s.current_errors.drive_fault);
    EXPECT_EQ(s.current_errors.emcy_code[2], 0x2310);
    EXPECT_EQ(s.current_errors.error_register[2] & 0x03, 0x03);
    EXPECT_EQ(s.drive_state[2], arm::DriveState::kFault);
    for (int j = 0; j < 7; j++)
        if (j != 2) {
            EXPECT_EQ(s.drive_state[j], arm::DriveState::kQuickStopActive) << j;
        }

    // recover(): fault reset on the rising edge of bit 7, then enable again.
    Status r = w.arm.recover();
    ASSERT_TRUE(r.ok()) << r.message();
    EXPECT_EQ(w.robot.drive(2).state(), arm::DriveState::kSwitchOnDisabled);
    EXPECT_EQ(w.robot.drive(2).error_code(), 0);
    ASSERT_TRUE(w.arm.enable().ok());
    EXPECT_FALSE(w.state().current_errors.any_stop());
}

TEST(Faults, FollowingErrorOfABlockedJointStopsTheArm) {
    SimWorld w;
    bring_up_and_enable(w);
    ASSERT_TRUE(w.faults.block_joint(2).ok());
    arm::JointPositions q{w.state().robot.q};  // from where the arm stands (what enable() took as the target)
    Status err;
    int k = 0;
    // Up to 1 rad/s within the acceleration and jerk limits (jerk 2000 rad/s³, 6 rad/s²: inside joint 2's 3750 and 7.5), then on:
    // the blocked joint falls behind by the distance commanded.
    const double q1 = q.q[1];
    double v = 0, a = 0;
    int window_passed = -1;  // the cycle at which the lag passes the 0.05 rad window
    for (; k < 500; k++) {
        a = v < 1.0 - 0.5 * a * a / 2000.0 ? std::min(a + 2.0, 6.0) : std::max(a - 2.0, 0.0);
        v += a * 1e-3;
        q.q[1] += v * 1e-3;
        if (window_passed < 0 && q.q[1] - q1 > 0.05) window_passed = k;
        const Status c = w.arm.write_command(q);
        ASSERT_TRUE(c.ok()) << "cycle " << k << ": " << c.message();
        err = w.arm.cycle();
        if (!err.ok()) break;
    }
    ASSERT_FALSE(err.ok()) << "no following error after " << k << " cycles";
    w.cycles(5);
    arm::ArmState s = w.state();
    EXPECT_TRUE(s.current_errors.emergency);
    EXPECT_EQ(s.current_errors.emcy_code[1], canopen::emcy::kFollowingError);
    EXPECT_TRUE(s.current_errors.following_error || s.current_errors.drive_fault);
    EXPECT_EQ(s.drive_state[1], arm::DriveState::kFault);
    EXPECT_TRUE(contains(w.arm.last_error().message(), "joint2")) << w.arm.last_error().message();
    // The window is 0.05 rad and the time-out 10 ms: the error trips ~10 ms after the lag passes it.
    ASSERT_GT(window_passed, 0);
    EXPECT_GT(k, window_passed + 5);
    EXPECT_LT(k, window_passed + 30);
}

TEST(Faults, ADriveThatNeverLeavesFaultGivesAClearRecoverError) {
    SimWorld w;
    bring_up_and_enable(w);
    ASSERT_TRUE(w.faults.stuck_in_fault(6).ok());
    ASSERT_TRUE(w.faults.emergency(6, 0x4310, 0x08).ok());  // temperature
    Status err;
    ASSERT_GE(cycle_until_error(w, 20, &err), 0);
    w.cycles(5);
    Status r = w.arm.recover();
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.code(), ErrorCode::kTimeout);
    EXPECT_TRUE(contains(r.message(), "joint6 in Fault (statusword 0x0208, error 0x4310)")) << r.message();
    EXPECT_EQ(w.state().robot_mode, arm::RobotMode::kFault);
    EXPECT_EQ(w.arm.enable().code(), ErrorCode::kState);
    // Only when the drive can be reset does the arm move again.
    ASSERT_TRUE(w.faults.stuck_in_fault(6, false).ok());
    ASSERT_TRUE(w.arm.recover().ok());
    ASSERT_TRUE(w.arm.enable().ok());
}

TEST(Faults, ADeadNodeIsDetectedByMissingFeedbackAtOnce) {
    SimWorld w;
    bring_up_and_enable(w);
    ASSERT_TRUE(w.faults.silence(5).ok());
    Status err;
    const int k = cycle_until_error(w, 50, &err);
    ASSERT_GE(k, 0);
    EXPECT_LE(k, w.config.max_missed_feedback);  // long before the heartbeat consumer time
    EXPECT_TRUE(contains(err.message(), "joint5 (node 5): no TPDOs for 3 SYNCs")) << err.message();
    EXPECT_TRUE(w.state().current_errors.communication_constraints_violation);
    w.cycles(3);
    const arm::ArmState s = w.state();
    for (int j = 0; j < 7; j++)
        if (j != 4) {
            EXPECT_EQ(s.drive_state[j], arm::DriveState::kQuickStopActive) << j;
        }
}

TEST(Faults, SdoAbortsAreClearErrors) {
    SimWorld w;
    bring_up_and_enable(w);
    canopen::SdoClient& sdo = w.arm.master().sdo();
    Status missing = sdo.write<uint32_t>(2, 0x2345, 0, 1);
    EXPECT_EQ(missing.code(), ErrorCode::kDevice);
    EXPECT_EQ(sdo.last_abort_code(), 0x06020000u);
    EXPECT_TRUE(contains(missing.message(), "0x06020000 (object does not exist")) << missing.message();
    Status ro = sdo.write<uint16_t>(2, canopen::od402::kStatusword, 0, 0);
    EXPECT_EQ(sdo.last_abort_code(), 0x06010002u) << ro.message();
    Status bad_mode = sdo.write<int8_t>(2, canopen::od402::kModesOfOperation, 0, 3);
    EXPECT_EQ(sdo.last_abort_code(), 0x06090030u) << bad_mode.message();
    Status bad_sub = sdo.write<uint8_t>(2, canopen::od402::kInterpolationTimePeriod, 7, 1);
    EXPECT_EQ(sdo.last_abort_code(), 0x06090011u) << bad_sub.message();
    Result<uint16_t> wrong_size = sdo.read<uint16_t>(2, canopen::od402::kPositionActualValue, 0);
    EXPECT_EQ(wrong_size.error().code(), ErrorCode::kCorrupt);
    // A mapping change while the PDO is valid: refused as CiA 301 says.
    Status map = sdo.write<uint8_t>(2, 0x1A00, 0, 0);
    EXPECT_EQ(sdo.last_abort_code(), 0x08000022u) << map.message();
    // A segmented download (0x2000, a 32-byte string) and its read-back.
    const char label[] = "left arm, joint 2, s/n 4711";
    ASSERT_TRUE(sdo.download(2, 0x2000, 0, reinterpret_cast<const uint8_t*>(label), sizeof label - 1).ok());
    char back[40] = {};
    auto n = sdo.upload(2, 0x2000, 0, reinterpret_cast<uint8_t*>(back), sizeof back);
    ASSERT_TRUE(n.ok()) << n.message();
    EXPECT_EQ(std::string(back, *n), std::string(label));
    // Too long for the object: the server aborts.
    char too_long[60];
    std::memset(too_long, 'x', sizeof too_long);
    EXPECT_FALSE(sdo.download(2, 0x2000, 0, reinterpret_cast<const uint8_t*>(too_long), sizeof too_long).ok());
    EXPECT_EQ(sdo.last_abort_code(), 0x06070012u);  // length of service parameter too high
}

TEST(Faults, SdoTimeoutIsAClearError) {
    SimWorld w;
    bring_up_and_enable(w);
    ASSERT_TRUE(w.faults.silence(5).ok());
    canopen::SdoClient& sdo = w.arm.master().sdo();
    const int64_t t0 = w.clock.now_ns();
    Result<uint32_t> r = sdo.read<uint32_t>(5, canopen::od::kDeviceType, 0);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code(), ErrorCode::kTimeout);
    EXPECT_EQ(sdo.last_abort_code(), 0x05040000u);
    EXPECT_TRUE(contains(r.message(), "node 5: no response within 50 ms")) << r.message();
    EXPECT_GE(w.clock.now_ns() - t0, 50'000'000);
}

TEST(Faults, BringUpWithADeadNodeNamesIt) {
    SimWorld w;
    ASSERT_TRUE(w.setup_default().ok());
    ASSERT_TRUE(w.faults.silence(7).ok());
    Status s = w.arm.bring_up();
    ASSERT_FALSE(s.ok());
    EXPECT_EQ(s.code(), ErrorCode::kTimeout);
    EXPECT_TRUE(contains(s.message(), "joint7 (node 7)")) << s.message();
    EXPECT_EQ(w.state().robot_mode, arm::RobotMode::kOff);
}

TEST(Faults, BusOffIsReportedAndNothingIsSentUntilRecovery) {
    SimWorld w;
    bring_up_and_enable(w);
    ASSERT_TRUE(w.faults.bus_off(w.master_ep.index()).ok());
    Status err;
    ASSERT_GE(cycle_until_error(w, 5, &err), 0);
    EXPECT_TRUE(contains(err.message(), "bus-off")) << err.message();
    arm::ArmState s = w.state();
    EXPECT_TRUE(s.current_errors.bus_off);
    EXPECT_EQ(s.robot_mode, arm::RobotMode::kFault);
    // While the controller is off, the arm does not even try to send.
    const uint64_t attempts = w.master_bus.attempts;
    for (int k = 0; k < 50; k++) (void)w.arm.cycle();
    EXPECT_EQ(w.master_bus.attempts, attempts);
    EXPECT_EQ(w.arm.recover().code(), ErrorCode::kState);  // still bus-off
    EXPECT_EQ(w.arm.write_command(ready_pose()).code(), ErrorCode::kState);
    // Without SYNC the drives' watchdog took them out of Operation enabled (fault, EMCY 0x8100).
    for (int i = 0; i < 7; i++) EXPECT_EQ(w.robot.drive(i).state(), arm::DriveState::kFault) << i;

    // Restart: frames flow again (SYNC with quick stop, never a motion command); the first feedback
    // shows the drives' faults, which are reported too. Then recovery.
    ASSERT_TRUE(w.faults.restart(w.master_ep.index()).ok());
    Status after;
    ASSERT_GE(cycle_until_error(w, 5, &after), 0);
    EXPECT_TRUE(contains(after.message(), "is in Fault")) << after.message();
    w.cycles(3);
    EXPECT_GT(w.master_bus.attempts, attempts);
    EXPECT_EQ(w.state().robot_mode, arm::RobotMode::kFault);
    Status r = w.arm.recover();
    ASSERT_TRUE(r.ok()) << r.message();
    ASSERT_TRUE(w.arm.enable().ok());
    arm::JointPositions q = ready_pose();
    q.q[0] += 0.001;
    const Status moved = w.move_smoothly(arm::JointPositions{w.state().robot.q}, q, 40);
    EXPECT_TRUE(moved.ok()) << moved.message();
    w.cycles(60);
    EXPECT_NEAR(w.state().robot.q[0], q.q[0], 2e-5);
}

TEST(Faults, ErrorPassiveIsAWarningNotAStop) {
    SimWorld w;
    bring_up_and_enable(w);
    ASSERT_TRUE(w.faults.error_passive(w.master_ep.index()).ok());
    w.cycles(5);
    const arm::ArmState s = w.state();
    EXPECT_TRUE(s.current_errors.bus_error_passive);
    EXPECT_FALSE(s.current_errors.any_stop());
    EXPECT_EQ(s.robot_mode, arm::RobotMode::kMove);
    EXPECT_TRUE(contains(w.arm.last_error().message(), "error-passive")) << w.arm.last_error().message();
    EXPECT_EQ(w.master_ep.error_state().tx_error_counter, 136);
}

// A bus too slow for the cycle: the TX queue (10 frames, as a CAN interface's default qlen) fills
// and stays full. The arm reports it (the ENOBUFS path) and stops.
TEST(Faults, TxQueueFullIsReportedAndStops) {
    SimWorld w;
    bring_up_and_enable(w);
    ASSERT_TRUE(w.bus.set_bitrate(50'000).ok());  // a 6-byte frame now takes ~2.2 ms of wire time
    Status err;
    int k = cycle_until_error(w, 100, &err);
    ASSERT_GE(k, 0);
    const arm::ArmState s = w.state();
    EXPECT_TRUE(s.current_errors.send_failed || s.current_errors.communication_constraints_violation) << err.message();
    EXPECT_GT(w.master_ep.error_state().tx_backpressure, 0u);
}

// Frames of one drive lost now and then: the cycles without its feedback are counted (success
// rate), the arm runs on; three in a row would stop it.
TEST(Faults, OccasionallyDroppedFramesAreToleratedAndCounted) {
    SimWorld w;
    bring_up_and_enable(w);
    const int i3 = w.drive_index_of_node(3);
    ASSERT_TRUE(w.faults.drop_frames(w.drive_endpoint(i3), 20'000, 3).ok());  // 2 %
    for (int k = 0; k < 1000; k++) {
        Status s = w.arm.cycle();
        ASSERT_TRUE(s.ok()) << "cycle " << k << ": " << s.message();
    }
    const arm::ArmState s = w.state();
    EXPECT_FALSE(s.current_errors.any_stop());
    EXPECT_LT(s.control_command_success_rate, 1.0);
    EXPECT_GT(s.control_command_success_rate, 0.9);
    EXPECT_GT(w.arm.stats().incomplete_feedback, 5u);
    EXPECT_GT(w.bus.frames_dropped(), 20u);
}

// A drive whose frames arrive later than the feedback deadline (but within the period) every time:
// a clear communication error after max_missed_cycles, and every drive stopped. (Feedback a whole
// period late or more cannot be told from on-time feedback: CANopen's TPDOs carry no SYNC number.)
TEST(Faults, FramesDelayedPastTheDeadlineStopTheArm) {
    SimWorld w;
    bring_up_and_enable(w);
    const int i2 = w.drive_index_of_node(2);
    ASSERT_TRUE(w.faults.delay_frames(w.drive_endpoint(i2), 850'000, 2).ok());  // 0.85 ms > 0.7 ms deadline
    Status err;
    const int k = cycle_until_error(w, 20, &err);
    ASSERT_GE(k, 0);
    EXPECT_TRUE(contains(err.message(), "joint2 (node 2): no TPDOs for 3 SYNCs")) << err.message();
    EXPECT_EQ(w.state().robot_mode, arm::RobotMode::kFault);
}

// Corrupted frames from a drive (bits flipped, wrong DLCs): refused by the decoders or, when they
// decode to something alarming, a stop — never motion.
TEST(Faults, CorruptedFramesNeverMoveAJoint) {
    SimWorld w;
    bring_up_and_enable(w);
    const int i5 = w.drive_index_of_node(5);
    ASSERT_TRUE(w.faults.corrupt_frames(w.drive_endpoint(i5), 100'000, 5).ok());  // 10 %
    const arm::JointPositions hold = ready_pose();
    for (int k = 0; k < 500; k++) {
        (void)w.arm.cycle();
        if (w.state().robot_mode == arm::RobotMode::kMove) (void)w.arm.write_command(hold);
    }
    EXPECT_GT(w.bus.frames_corrupted(), 20u);
    EXPECT_GT(w.arm.master().node(w.arm.master().index_of_node(5)).malformed_frames, 0u);
    for (int j = 0; j < 7; j++) {
        const double truth = w.robot.drive(j).position_exact() / w.config.joints[j].counts_per_rad;
        EXPECT_NEAR(truth, hold.q[j], 2e-5) << j;
    }
}

}  // namespace
}  // namespace svla::test
