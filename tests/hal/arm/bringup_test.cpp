// Bring-up in simulation: power-on → boot-up of all 8 nodes → SDO configuration → PDO mapping
// verified by SDO read-back → NMT operational → CiA 402 enable sequence → Operation Enabled on all
// 8 nodes. Then the configuration is read back again, independently of the master's own check.
#include <gtest/gtest.h>

#include "hal/canopen/cia402.h"
#include "tests/hal/sim_world.h"

namespace svla::test {
namespace {

using namespace hal;

TEST(Bringup, PowerOnToOperationEnabledOnAllEightNodes) {
    SimWorld w;
    ASSERT_TRUE(w.setup_default().ok());
    EXPECT_EQ(w.robot.drive_count(), 8);
    for (int i = 0; i < 8; i++) EXPECT_EQ(w.robot.drive(i).nmt_state(), canopen::NmtState::kInitializing);

    Status up = w.arm.bring_up();
    ASSERT_TRUE(up.ok()) << up.message();
    arm::ArmState s = w.state();
    EXPECT_EQ(s.robot_mode, arm::RobotMode::kIdle);
    for (int i = 0; i < 8; i++) {
        EXPECT_EQ(w.robot.drive(i).nmt_state(), canopen::NmtState::kOperational) << i;
        EXPECT_EQ(w.robot.drive(i).state(), arm::DriveState::kSwitchOnDisabled) << i;
    }
    // Feedback arrived: the measured pose is the pose the joints were powered on in.
    const arm::JointPositions ready = ready_pose();
    for (int j = 0; j < 7; j++) EXPECT_NEAR(s.robot.q[j], ready.q[j], 1e-5) << j;
    EXPECT_NEAR(s.gripper.width, 0.04, 1e-6);

    Status en = w.arm.enable();
    ASSERT_TRUE(en.ok()) << en.message();
    s = w.state();
    EXPECT_EQ(s.robot_mode, arm::RobotMode::kMove);
    for (int i = 0; i < 8; i++) EXPECT_EQ(w.robot.drive(i).state(), arm::DriveState::kOperationEnabled) << i;
    for (int j = 0; j < 7; j++) EXPECT_EQ(s.drive_state[j], arm::DriveState::kOperationEnabled) << j;
    EXPECT_EQ(s.gripper.drive_state, arm::DriveState::kOperationEnabled);
    EXPECT_EQ(s.current_errors.any_stop(), false);
    // Enabling moved nothing.
    for (int j = 0; j < 7; j++) EXPECT_NEAR(s.robot.q[j], ready.q[j], 1e-5) << j;

    // Every drive is in CSP with the SYNC period as interpolation period, as the drive itself says.
    for (int i = 0; i < 8; i++) {
        const sim::SimDrive& d = w.robot.drive(i);
        EXPECT_EQ(d.statusword() & canopen::sw::kDriveFollowsCommand, canopen::sw::kDriveFollowsCommand) << i;
    }
    EXPECT_GT(s.control_command_success_rate, 0.99);
}

// The mapping as the drives hold it, read back over SDO by a second client on its own endpoint
// (not the master's own verification), compared with the configuration.
TEST(Bringup, PdoMappingVerifiedBySdoReadBack) {
    SimWorld w;
    ASSERT_TRUE(w.setup_default().ok());
    ASSERT_TRUE(w.arm.bring_up().ok());
    can::SimBusEndpoint tool;
    ASSERT_TRUE(w.bus.open_endpoint(tool, "sim0").ok());
    canopen::SdoClient sdo;
    sdo.init(tool, nullptr, 50'000'000);
    const arm::CanArmConfig& c = w.config;
    for (int i = 0; i < w.robot.drive_count(); i++) {
        const uint8_t node = w.robot.drive(i).node_id();
        for (int k = 0; k < c.n_rpdo; k++) {
            const canopen::PdoConfig& p = c.rpdo[k];
            auto cob = sdo.read<uint32_t>(node, static_cast<uint16_t>(0x1400 + p.number - 1), 1);
            ASSERT_TRUE(cob.ok()) << cob.message();
            EXPECT_EQ(*cob, canopen::cob::rpdo(p.number, node));
            auto count = sdo.read<uint8_t>(node, static_cast<uint16_t>(0x1600 + p.number - 1), 0);
            ASSERT_TRUE(count.ok());
            ASSERT_EQ(*count, p.mapping.count);
            for (int e = 0; e < p.mapping.count; e++) {
                auto entry = sdo.read<uint32_t>(node, static_cast<uint16_t>(0x1600 + p.number - 1), static_cast<uint8_t>(e + 1));
                ASSERT_TRUE(entry.ok());
                EXPECT_EQ(*entry, p.mapping.entries[e].raw()) << "node " << int(node) << " RPDO" << int(p.number) << " entry " << e;
            }
        }
        for (int k = 0; k < c.n_tpdo; k++) {
            const canopen::PdoConfig& p = c.tpdo[k];
            auto cob = sdo.read<uint32_t>(node, static_cast<uint16_t>(0x1800 + p.number - 1), 1);
            ASSERT_TRUE(cob.ok());
            EXPECT_EQ(*cob, canopen::cob::tpdo(p.number, node));
            auto type = sdo.read<uint8_t>(node, static_cast<uint16_t>(0x1800 + p.number - 1), 2);
            ASSERT_TRUE(type.ok());
            EXPECT_EQ(*type, p.transmission_type);
            for (int e = 0; e < p.mapping.count; e++) {
                auto entry = sdo.read<uint32_t>(node, static_cast<uint16_t>(0x1A00 + p.number - 1), static_cast<uint8_t>(e + 1));
                ASSERT_TRUE(entry.ok());
                EXPECT_EQ(*entry, p.mapping.entries[e].raw());
            }
        }
        // The PDOs the configuration does not use are off (the drive's defaults were switched off).
        for (int n = c.n_tpdo + 1; n <= 4; n++) {
            auto cob = sdo.read<uint32_t>(node, static_cast<uint16_t>(0x1800 + n - 1), 1);
            ASSERT_TRUE(cob.ok());
            EXPECT_TRUE(*cob & canopen::kPdoCobIdInvalid) << "TPDO" << n << " of node " << int(node) << " still valid";
        }
        auto mode = sdo.read<int8_t>(node, canopen::od402::kModesOfOperationDisplay, 0);
        ASSERT_TRUE(mode.ok());
        EXPECT_EQ(*mode, 8);  // CSP
        auto units = sdo.read<uint8_t>(node, canopen::od402::kInterpolationTimePeriod, 1);
        auto index = sdo.read<int8_t>(node, canopen::od402::kInterpolationTimePeriod, 2);
        ASSERT_TRUE(units.ok() && index.ok());
        EXPECT_EQ(canopen::interpolation_period_ns(*units, *index), c.sync_period_ns);
        auto hb = sdo.read<uint16_t>(node, canopen::od::kProducerHeartbeatTime, 0);
        ASSERT_TRUE(hb.ok());
        EXPECT_EQ(*hb, c.heartbeat_producer_ms);
        // 0x1008 is longer than 4 bytes: a segmented upload.
        char name[64] = {};
        auto n = sdo.upload(node, canopen::od::kManufacturerDeviceName, 0, reinterpret_cast<uint8_t*>(name), sizeof name - 1);
        ASSERT_TRUE(n.ok()) << n.message();
        EXPECT_GT(*n, 4u);
        EXPECT_NE(std::string(name).find("svla simulated"), std::string::npos) << name;
    }
}

// The NMT reset goes out while the drives' own boot-up messages (from power-on) are still on the
// wire: the master takes them for the answer, the drives reboot under its first SDO requests. The
// requests are repeated and the nodes that booted again are configured again.
TEST(Bringup, BootUpInFlightDuringTheResetIsHandled) {
    SimWorld w;
    ASSERT_TRUE(w.setup_default().ok());
    const int64_t t0 = w.clock.now_ns();
    // Boot-ups leave the drives at 20 ms and arrive 50 µs later; the reset leaves at 20.02 ms.
    w.clock.sleep_until(t0 + w.robot.drive(0).config().boot_time_ns + 20'000);
    Status up = w.arm.bring_up();
    ASSERT_TRUE(up.ok()) << up.message();
    for (int i = 0; i < w.robot.drive_count(); i++) {
        EXPECT_EQ(w.robot.drive(i).nmt_state(), canopen::NmtState::kOperational) << i;
        EXPECT_GE(w.arm.master().node(i).boot_count, 2u) << i;  // power-on and reset
    }
    ASSERT_TRUE(w.arm.enable().ok());
}

}  // namespace
}  // namespace svla::test
