// The HAL's safety guards (issue 14), each on the running simulated arm: a drive that leaves
// Operation Enabled on its own is never walked back; statusword bits 4, 7 and 11; the master's
// heartbeat and the drives' consumer (0x1016) with the abort connection option 0x6007; the CiA 402
// option codes, quick-stop deceleration and max torque written at bring-up; missed control
// deadlines; the command success rate; the target held on quick stop and disable; the bus load.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "hal/canopen/cia402.h"
#include "tests/hal/sim_world.h"

namespace svla::test {
namespace {

using namespace hal;

bool contains(const char* haystack, const char* needle) { return std::string(haystack).find(needle) != std::string::npos; }

void bring_up_and_enable(SimWorld& w, const arm::CanArmConfig& cfg) {
    ASSERT_TRUE(w.setup(cfg).ok());
    Status up = w.arm.bring_up();
    ASSERT_TRUE(up.ok()) << up.message();
    Status en = w.arm.enable();
    ASSERT_TRUE(en.ok()) << en.message();
    w.cycles(20);
}
void bring_up_and_enable(SimWorld& w) { bring_up_and_enable(w, load_sim_config()); }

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

int drives_in(SimWorld& w, arm::DriveState st) {
    int n = 0;
    for (int i = 0; i < w.robot.drive_count(); i++) n += w.robot.drive(i).state() == st;
    return n;
}

// --- 1. A drive leaving Operation Enabled unasked ------------------------------------------------

TEST(SafetyGuards, DriveStopInputStopsEveryDriveAndIsNeverWalkedBack) {
    SimWorld w;
    bring_up_and_enable(w);
    ASSERT_TRUE(w.faults.stop_input(3).ok());
    Status err;
    ASSERT_GE(cycle_until_error(w, 50, &err), 0) << "a drive in Quick stop active went unreported";
    EXPECT_TRUE(contains(err.message(), "joint3 (node 3) left Operation enabled unasked")) << err.message();
    arm::ArmState s = w.state();
    EXPECT_TRUE(s.current_errors.drive_left_operation_enabled);
    EXPECT_EQ(s.current_errors.left_enabled_nodes, 1u << 2);
    EXPECT_EQ(s.robot_mode, arm::RobotMode::kFault);
    // The stop input goes away; the latch stays: no drive is walked back to Operation Enabled.
    ASSERT_TRUE(w.faults.stop_input(3, false).ok());
    w.cycles(300);
    EXPECT_EQ(drives_in(w, arm::DriveState::kOperationEnabled), 0);
    EXPECT_EQ(drives_in(w, arm::DriveState::kQuickStopActive), w.robot.drive_count());
    EXPECT_EQ(w.arm.enable().code(), ErrorCode::kState) << "enable() must need recover() first";
    // recover() then enable() is the way back.
    Status rec = w.arm.recover();
    ASSERT_TRUE(rec.ok()) << rec.message();
    Status en = w.arm.enable();
    ASSERT_TRUE(en.ok()) << en.message();
    EXPECT_EQ(drives_in(w, arm::DriveState::kOperationEnabled), w.robot.drive_count());
}

TEST(SafetyGuards, UndervoltageDropToSwitchOnDisabledStopsAndLatches) {
    SimWorld w;
    bring_up_and_enable(w);
    ASSERT_TRUE(w.faults.undervoltage(5).ok());
    Status err;
    ASSERT_GE(cycle_until_error(w, 50, &err), 0);
    EXPECT_TRUE(contains(err.message(), "joint5 (node 5) left Operation enabled unasked, now Switch on disabled")) << err.message();
    ASSERT_TRUE(w.faults.undervoltage(5, false).ok());  // power back
    w.cycles(300);
    EXPECT_EQ(drives_in(w, arm::DriveState::kOperationEnabled), 0) << "a drive was re-enabled without recover()";
    EXPECT_EQ(w.state().robot_mode, arm::RobotMode::kFault);
}

TEST(SafetyGuards, StatuswordWarningIsReportedNotAStop) {
    SimWorld w;
    bring_up_and_enable(w);
    w.robot.drive(1).faults().warning = true;
    w.cycles(10);  // no error returned
    arm::ArmState s = w.state();
    EXPECT_TRUE(s.current_errors.drive_warning);
    EXPECT_EQ(s.current_errors.warning_nodes, 1u << 1);
    EXPECT_FALSE(s.current_errors.any_stop());
    EXPECT_EQ(s.robot_mode, arm::RobotMode::kMove);
    EXPECT_TRUE(contains(w.arm.last_error().message(), "joint2 (node 2) sets the warning bit 7")) << w.arm.last_error().message();
}

TEST(SafetyGuards, InternalLimitActiveInMoveModeStops) {
    SimWorld w;
    bring_up_and_enable(w);
    w.robot.drive(6).faults().internal_limit = true;
    Status err;
    ASSERT_GE(cycle_until_error(w, 20, &err), 0);
    EXPECT_TRUE(contains(err.message(), "joint7 (node 7) reports internal limit active")) << err.message();
    EXPECT_TRUE(w.state().current_errors.internal_limit_active);
    EXPECT_EQ(w.state().current_errors.limit_nodes, 1u << 6);
}

// --- 2. Watchdogs ------------------------------------------------------------------------------------

TEST(SafetyGuards, BringUpConfiguresConsumerAndOptionCodes) {
    SimWorld w;
    ASSERT_TRUE(w.setup_default().ok());
    ASSERT_TRUE(w.arm.bring_up().ok());
    const arm::JointLimits& lim = arm::panda::kJointLimits;
    for (int i = 0; i < w.robot.drive_count(); i++) {
        sim::SimDrive& d = w.robot.drive(i);
        canopen::SdoClient& sdo = w.arm.master().sdo();
        auto hb = sdo.read<uint32_t>(d.node_id(), canopen::od::kConsumerHeartbeatTime, 1);
        ASSERT_TRUE(hb.ok()) << hb.message();
        EXPECT_EQ(*hb, (uint32_t{arm::kDefaultMasterNodeId} << 16) | w.config.drive_heartbeat_consumer_ms) << i;
        EXPECT_EQ(d.consumed_node(), arm::kDefaultMasterNodeId);
        auto abort_code = sdo.read<int16_t>(d.node_id(), canopen::od402::kAbortConnectionOptionCode, 0);
        ASSERT_TRUE(abort_code.ok());
        EXPECT_EQ(*abort_code, arm::kAbortConnectionQuickStop);
        EXPECT_EQ(*sdo.read<int16_t>(d.node_id(), canopen::od402::kShutdownOptionCode, 0), arm::kShutdownOptionSlowDown);
        EXPECT_EQ(*sdo.read<int16_t>(d.node_id(), canopen::od402::kDisableOperationOptionCode, 0), arm::kDisableOperationSlowDown);
        EXPECT_EQ(*sdo.read<int16_t>(d.node_id(), canopen::od402::kFaultReactionOptionCode, 0), arm::kFaultReactionQuickStopRamp);
        if (i >= arm::kJoints) continue;
        const arm::JointDriveConfig& j = w.config.joints[i];
        auto decel = sdo.read<uint32_t>(d.node_id(), canopen::od402::kQuickStopDeceleration, 0);
        ASSERT_TRUE(decel.ok());
        EXPECT_EQ(*decel, static_cast<uint32_t>(std::lround(lim.ddq_max[i] * j.counts_per_rad))) << "joint " << i + 1;
        auto torque = sdo.read<uint16_t>(d.node_id(), canopen::od402::kMaxTorque, 0);
        ASSERT_TRUE(torque.ok());
        EXPECT_EQ(*torque, static_cast<uint16_t>(std::lround(lim.tau_max[i] / j.rated_torque_nm * 1000))) << "joint " << i + 1;
    }
}

TEST(SafetyGuards, LosingTheMastersHeartbeatQuickStopsTheDrives) {
    SimWorld w;
    bring_up_and_enable(w);
    EXPECT_GT(w.arm.master().heartbeats_sent(), 0u);
    for (int i = 0; i < w.robot.drive_count(); i++) EXPECT_EQ(w.robot.drive(i).consumer_timeouts(), 0u);
    // Every frame of node 127 from the master's controller is lost: its heartbeat, nothing else.
    // SYNC and RPDOs go on, so only the heartbeat consumer can notice.
    ASSERT_TRUE(w.faults.drop_frames(w.master_ep.index(), 1'000'000, arm::kDefaultMasterNodeId).ok());
    Status err;
    const int k = cycle_until_error(w, 200, &err);
    ASSERT_GE(k, 0) << "the drives never reacted to the lost master heartbeat";
    EXPECT_GE(k, static_cast<int>(w.config.drive_heartbeat_consumer_ms) - static_cast<int>(w.config.master_heartbeat_ms) - 2)
        << "reacted before the consumer time";
    w.cycles(5);
    for (int i = 0; i < w.robot.drive_count(); i++) {
        EXPECT_EQ(w.robot.drive(i).state(), arm::DriveState::kQuickStopActive) << w.robot.drive(i).config().name;
        EXPECT_EQ(w.robot.drive(i).consumer_timeouts(), 1u);
    }
    EXPECT_EQ(w.state().robot_mode, arm::RobotMode::kFault);
    // The heartbeat comes back: recover() and enable() bring the arm back; the consumers re-arm.
    ASSERT_TRUE(w.faults.clear_link_faults(w.master_ep.index()).ok());
    Status rec = w.arm.recover();
    ASSERT_TRUE(rec.ok()) << rec.message();
    Status en = w.arm.enable();
    ASSERT_TRUE(en.ok()) << en.message();
    w.cycles(100);
    EXPECT_EQ(drives_in(w, arm::DriveState::kOperationEnabled), w.robot.drive_count());
    for (int i = 0; i < w.robot.drive_count(); i++) EXPECT_FALSE(w.robot.drive(i).consumer_timed_out()) << i;
    std::printf("[ figures  ] master heartbeat lost: drives quick-stopped after %d cycles (consumer %u ms, producer %u ms): %s\n",
                k, w.config.drive_heartbeat_consumer_ms, w.config.master_heartbeat_ms, err.message());
}

TEST(SafetyGuards, MalformedMasterHeartbeatsDoNotFeedTheDrivesWatchdog) {
    SimWorld w;
    bring_up_and_enable(w);
    ASSERT_TRUE(w.faults.drop_frames(w.master_ep.index(), 1'000'000, arm::kDefaultMasterNodeId).ok());
    uint32_t malformed_before = 0;
    for (int i = 0; i < w.robot.drive_count(); i++) malformed_before += w.robot.drive(i).malformed_frames();
    // Every cycle a frame on the master's heartbeat COB-ID that is no heartbeat: 0, 2 or 8 bytes.
    const uint8_t junk[8] = {0x05, 0x05, 0x05, 0x05, 0x05, 0x05, 0x05, 0x05};
    const uint8_t lengths[3] = {0, 2, 8};
    Status err;
    int k = 0;
    for (; k < 200; k++) {
        ASSERT_TRUE(w.faults.inject(can::CanFrame::make(canopen::cob::kHeartbeat + arm::kDefaultMasterNodeId, junk, lengths[k % 3])).ok());
        Status s = w.arm.cycle();
        if (!s.ok()) {
            err = s;
            break;
        }
    }
    ASSERT_LT(k, 200) << "malformed heartbeats kept the drives' consumer alive";
    w.cycles(5);
    EXPECT_EQ(drives_in(w, arm::DriveState::kQuickStopActive), w.robot.drive_count());
    uint32_t malformed_after = 0;
    for (int i = 0; i < w.robot.drive_count(); i++) malformed_after += w.robot.drive(i).malformed_frames();
    EXPECT_GT(malformed_after, malformed_before) << "the malformed heartbeats were not counted";
}

TEST(SafetyGuards, OnlyTheConfiguredNodesHeartbeatFeedsTheConsumer) {
    SimWorld w;
    bring_up_and_enable(w);
    ASSERT_TRUE(w.faults.drop_frames(w.master_ep.index(), 1'000'000, arm::kDefaultMasterNodeId).ok());
    // Random frames from nodes nobody configured (9..127): well-formed heartbeats of other nodes,
    // and frames of any length on node 127's heartbeat COB-ID except the one real heartbeat form.
    uint64_t rng = 0x9E3779B97F4A7C15ull;
    auto next = [&rng] {
        rng ^= rng << 13, rng ^= rng >> 7, rng ^= rng << 17;
        return rng;
    };
    Status err;
    int k = 0, injected = 0;
    for (; k < 200; k++) {
        for (int n = 0; n < 20; n++) {
            uint8_t data[8];
            for (uint8_t& b : data) b = static_cast<uint8_t>(next());
            const uint32_t node = 9 + next() % 119;  // 9..127
            uint8_t len = static_cast<uint8_t>(next() % 9);
            if (node == arm::kDefaultMasterNodeId && len == 1) len = 2;
            const uint32_t function = next() % 4 == 0 ? static_cast<uint32_t>(next() % 16) << 7 : canopen::cob::kHeartbeat;
            if (node != arm::kDefaultMasterNodeId && function == canopen::cob::kHeartbeat && next() % 2) {
                len = 1;
                data[0] = static_cast<uint8_t>(canopen::NmtState::kOperational);
            }
            ASSERT_TRUE(w.faults.inject(can::CanFrame::make(function | node, data, len)).ok());
            injected++;
        }
        Status s = w.arm.cycle();
        if (!s.ok()) {
            err = s;
            break;
        }
    }
    ASSERT_LT(k, 200) << "other nodes' frames kept the drives' consumer alive";
    w.cycles(5);
    EXPECT_EQ(drives_in(w, arm::DriveState::kQuickStopActive), w.robot.drive_count()) << injected << " frames injected";
}

TEST(SafetyGuards, ConsecutiveMissedDeadlinesFault) {
    SimWorld w;
    bring_up_and_enable(w);
    const int64_t period = w.config.sync_period_ns;
    Status err;
    int late_cycles = 0;
    for (; late_cycles < 10; late_cycles++) {
        w.clock.sleep_until(w.clock.now_ns() + 2 * period + period / 2);  // the control thread is late
        Status s = w.arm.cycle();
        if (!s.ok()) {
            err = s;
            break;
        }
    }
    ASSERT_FALSE(err.ok()) << "late cycles never stopped the arm";
    EXPECT_EQ(late_cycles + 1, arm::kDefaultMaxMissedDeadlines);
    EXPECT_TRUE(contains(err.message(), "control cycles in a row started more than one SYNC period")) << err.message();
    EXPECT_TRUE(w.state().current_errors.missed_deadlines);
    EXPECT_EQ(w.state().robot_mode, arm::RobotMode::kFault);
}

TEST(SafetyGuards, LowCommandSuccessRateFaults) {
    arm::CanArmConfig cfg = load_sim_config();
    cfg.max_missed_feedback = 1000;  // isolate the success-rate guard from the consecutive-miss one
    SimWorld w;
    bring_up_and_enable(w, cfg);
    // TPDO2 of joint 2 (0x282) lost 4 times in 10: that cycle's feedback is incomplete.
    can::LinkFault rule;
    rule.id = canopen::cob::tpdo(2, 2);
    rule.mask = 0x7FF;
    rule.drop_per_million = 400'000;
    ASSERT_TRUE(w.bus.set_link_faults(w.drive_endpoint(1), &rule, 1).ok());
    Status err;
    ASSERT_GE(cycle_until_error(w, 400, &err), 0);
    EXPECT_TRUE(contains(err.message(), "control command success rate")) << err.message();
    arm::ArmState s = w.state();
    EXPECT_TRUE(s.current_errors.low_command_success_rate);
    EXPECT_LT(s.control_command_success_rate, arm::kDefaultMinCommandSuccessRate);
    EXPECT_EQ(s.robot_mode, arm::RobotMode::kFault);
}

// --- 5. The target held on quick stop and disable ----------------------------------------------------

// Moves joint 1 by +0.02 rad in small steps and returns where it was at enable.
double move_joint1(SimWorld& w) {
    arm::ArmState s = w.state();
    const double q0 = s.robot.q_d[0];
    arm::JointPositions from, to;
    from.q = to.q = s.robot.q_d;
    to.q[0] = q0 + 0.02;
    const Status moved = w.move_smoothly(from, to, 100);  // within q̇, q̈, q⃛ (the HAL's check)
    EXPECT_TRUE(moved.ok()) << moved.message();
    w.cycles(50);
    return q0;
}

TEST(SafetyGuards, QuickStopHoldsTheLastTargetSent) {
    SimWorld w;
    bring_up_and_enable(w);
    const double q0 = move_joint1(w);
    const double last_sent = w.state().robot.q_d[0];
    ASSERT_NEAR(last_sent, q0 + 0.02, 1e-5);
    ASSERT_TRUE(w.arm.quick_stop().ok());
    ASSERT_TRUE(w.arm.cycle().ok());
    // The RPDO with the quick stop carried a target; the drive (enabled at that SYNC) took it.
    const double cpr = w.config.joints[0].counts_per_rad;
    EXPECT_NEAR(w.robot.drive(0).setpoint() / cpr, last_sent, 2.0 / cpr)
        << "the quick-stop RPDO carried " << w.robot.drive(0).setpoint() / cpr << " rad, the enable-time position was " << q0;
    EXPECT_EQ(w.robot.drive(0).state(), arm::DriveState::kQuickStopActive);
}

TEST(SafetyGuards, DisableHoldsTheLastTargetSent) {
    SimWorld w;
    bring_up_and_enable(w);
    move_joint1(w);
    const double last_sent = w.state().robot.q_d[0];
    const double cpr = w.config.joints[0].counts_per_rad;
    ASSERT_TRUE(w.arm.disable().ok());
    EXPECT_NEAR(w.robot.drive(0).setpoint() / cpr, last_sent, 2.0 / cpr);
    EXPECT_NEAR(w.state().robot.q[0], last_sent, 1e-3) << "the joint moved on disable";
}

// --- 4. Bus load -------------------------------------------------------------------------------------

TEST(SafetyGuards, BusLoadAboveTheLimitIsRefusedNamingTheRateThatFits) {
    auto c = arm::load_can_arm_config((repo_root() + "/hal/arm/config/franka_can0.yaml").c_str());
    ASSERT_TRUE(c.ok()) << c.message();
    EXPECT_LE(arm::bus_load(*c), arm::kMaxBusLoad);
    arm::CanArmConfig at_1khz = *c;
    at_1khz.sync_period_ns = 1'000'000;
    at_1khz.feedback_deadline_ns = 700'000;
    EXPECT_GT(arm::bus_load(at_1khz), 2.5);  // ~270 %
    Status s = arm::validate_can_arm_config(at_1khz);
    ASSERT_FALSE(s.ok());
    const double fits = arm::max_sync_rate_hz(at_1khz);
    char want[64];
    std::snprintf(want, sizeof want, "the highest rate that fits is %d Hz", static_cast<int>(std::floor(fits)));
    EXPECT_TRUE(contains(s.message(), want)) << s.message();
    EXPECT_GT(fits, 250);
    EXPECT_LT(fits, 400);
    // The named rate does fit; one hertz more does not.
    arm::CanArmConfig at_fit = at_1khz;
    at_fit.sync_period_ns = static_cast<int64_t>(std::ceil(1e9 / std::floor(fits)));
    at_fit.feedback_deadline_ns = at_fit.sync_period_ns / 2;
    EXPECT_TRUE(arm::validate_can_arm_config(at_fit).ok());
    // The simulated wire (bitrate 0) carries anything.
    arm::CanArmConfig sim = at_1khz;
    sim.bitrate = 0;
    EXPECT_TRUE(arm::validate_can_arm_config(sim).ok());
}

}  // namespace
}  // namespace svla::test
