// The simulated CiA 402 drive acts on the option codes and the torque limit that bring-up writes
// (hal/arm/can_arm_config.cpp): 0x605C disable operation (transition 5) and 0x605B shutdown
// (transition 8) — 0 at once, 1 after slowing down on the slow-down ramp 0x6084; 0x605E fault
// reaction — 0 at once, 1 the slow-down ramp, 2 the quick-stop ramp 0x6085; 0x6072 max torque — the
// motor's torque never exceeds it. One drive on a SimBus, driven frame by frame on simulated time:
// SYNC every 1 ms, the target and the controlword written into its dictionary as an RPDO would.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include "hal/can/sim_bus.h"
#include "hal/canopen/cia402.h"
#include "hal/canopen/protocol.h"
#include "hal/sim/sim_drive.h"

namespace svla::test {
namespace {

using namespace hal;
using canopen::DriveState;
namespace od402 = canopen::od402;
namespace cw = canopen::cw;

constexpr std::int64_t kPeriodNs = 1'000'000;  // SYNC period = the drive's default interpolation period
constexpr std::int64_t kPollNs = 100'000;

class DriveBench {
public:
    DriveBench() {
        EXPECT_TRUE(bus_.create(clock_).ok());
        EXPECT_TRUE(bus_.open_endpoint(ep_, "sim0").ok());
        drive.init(sim::SimDriveConfig{});
        drive.power_on(0);
        while (drive.nmt_state() != canopen::NmtState::kPreOperational) poll_for(kPollNs);
        drive.on_frame(canopen::encode_nmt(canopen::NmtCommand::kStart, drive.node_id()), t_, ep_);
        write(od402::kModesOfOperation, static_cast<std::uint8_t>(canopen::Mode::kCyclicSynchronousPosition), 1);
        write(od402::kFollowingErrorWindow, static_cast<std::uint32_t>(rad(1.0)), 4);  // the tests brake slowly
    }

    double rad(double r) const { return r * drive.config().counts_per_unit; }
    double velocity_rad_s() const { return drive.velocity_exact() / drive.config().counts_per_unit; }

    void write(std::uint16_t index, std::uint64_t value, int bytes, std::uint8_t sub = 0) {
        std::uint8_t b[8];
        for (int i = 0; i < bytes; ++i) b[i] = static_cast<std::uint8_t>(value >> (8 * i));
        ASSERT_EQ(drive.od().write(index, sub, b, static_cast<std::size_t>(bytes)), 0u) << std::hex << index;
    }
    // One SYNC period: the drive's timers and joint model every 100 µs, then the SYNC (where the
    // controlword and target written before it take effect).
    void period() {
        poll_for(kPeriodNs);
        drive.on_frame(canopen::encode_sync(), t_, ep_);
    }
    void controlword(std::uint16_t c) {
        write(od402::kControlword, c, 2);
        period();
    }
    void enable() {
        controlword(cw::kShutdown);
        controlword(cw::kSwitchOnCmd);
        controlword(cw::kEnableOperationCmd);
        ASSERT_EQ(drive.state(), DriveState::kOperationEnabled);
    }
    // The target moves at v rad/s (from rest along a 0.2 s velocity ramp) for `periods` SYNCs.
    void move(double v, int periods) {
        for (int k = 0; k < periods; ++k) {
            const double vk = v * std::min(1.0, (k + 1) / 200.0);
            target_ += rad(vk) * 1e-3;
            write(od402::kTargetPosition, static_cast<std::uint32_t>(static_cast<std::int32_t>(std::lround(target_))), 4);
            period();
        }
    }
    // Periods until the drive is in `state` (and at rest), at most `max`; −1 if never.
    int periods_until(DriveState state, int max) {
        for (int k = 0; k < max; ++k) {
            if (drive.state() == state) return k;
            period();
        }
        return -1;
    }
    void raise_fault(std::uint16_t emcy_code) { drive.raise_fault(emcy_code, 0x02, t_, ep_); }
    double max_abs_torque = 0;  // [Nm], over every joint-model step
    sim::SimDrive drive;

private:
    void poll_for(std::int64_t ns) {
        for (std::int64_t end = t_ + ns; t_ < end;) {
            t_ += kPollNs;
            drive.poll(t_, ep_);
            max_abs_torque = std::max(max_abs_torque, std::fabs(drive.torque_exact()));
        }
    }
    can::SimClock clock_{20'000};
    can::SimBus bus_;
    can::SimBusEndpoint ep_;
    std::int64_t t_ = 0;
    double target_ = 0;
};

// 1 rad/s, then leave Operation Enabled by `command` with the option `index` = `option`; the
// slow-down ramp 0x6084 is 2 rad/s² (0.5 s to rest).
struct Leaving {
    int periods_to_state = -1;
    double velocity_after_100ms = -1;  // [rad/s]
    bool slowing_seen = false;
};
Leaving leave_operation_enabled(std::uint16_t command, std::uint16_t index, int option, DriveState expected) {
    DriveBench b;
    b.write(od402::kProfileDeceleration, static_cast<std::uint32_t>(b.rad(2.0)), 4);
    b.write(index, static_cast<std::uint16_t>(option), 2);
    b.enable();
    b.move(1.0, 400);
    EXPECT_NEAR(b.velocity_rad_s(), 1.0, 0.01);
    Leaving r;
    b.controlword(command);
    for (int k = 1; k <= 2000; ++k) {
        if (b.drive.state() == expected) {
            r.periods_to_state = k;
            break;
        }
        r.slowing_seen |= b.drive.slowing_down();
        EXPECT_EQ(b.drive.state(), DriveState::kOperationEnabled) << "while slowing down";
        EXPECT_FALSE(b.drive.statusword() & canopen::sw::kDriveFollowsCommand) << "it does not follow its target while slowing";
        b.period();
        if (k == 100) r.velocity_after_100ms = b.velocity_rad_s();
    }
    EXPECT_EQ(b.velocity_rad_s(), 0.0);
    return r;
}

TEST(SimDriveOptions, DisableOperationSlowsDownFirstWhen605CIsOne) {
    const Leaving slow = leave_operation_enabled(cw::kSwitchOnCmd, od402::kDisableOperationOptionCode, 1, DriveState::kSwitchedOn);
    EXPECT_TRUE(slow.slowing_seen);
    EXPECT_NEAR(slow.velocity_after_100ms, 0.8, 0.02) << "the slow-down ramp (0x6084 = 2 rad/s²)";
    EXPECT_NEAR(slow.periods_to_state, 500, 5) << "1 rad/s at 2 rad/s² is 0.5 s to rest";
}

TEST(SimDriveOptions, DisableOperationAtOnceWhen605CIsZero) {
    DriveBench b;
    b.write(od402::kDisableOperationOptionCode, 0, 2);
    b.enable();
    b.move(1.0, 400);
    b.controlword(cw::kSwitchOnCmd);
    EXPECT_EQ(b.drive.state(), DriveState::kSwitchedOn);
    EXPECT_FALSE(b.drive.slowing_down());
    b.period();
    EXPECT_EQ(b.velocity_rad_s(), 0.0) << "the power stage is off: the brake holds";
}

TEST(SimDriveOptions, ShutdownSlowsDownFirstWhen605BIsOneAndAtOnceWhenZero) {
    const Leaving slow = leave_operation_enabled(cw::kShutdown, od402::kShutdownOptionCode, 1, DriveState::kReadyToSwitchOn);
    EXPECT_TRUE(slow.slowing_seen);
    EXPECT_NEAR(slow.velocity_after_100ms, 0.8, 0.02);
    EXPECT_NEAR(slow.periods_to_state, 500, 5);

    DriveBench b;
    b.write(od402::kShutdownOptionCode, 0, 2);
    b.enable();
    b.move(1.0, 400);
    b.controlword(cw::kShutdown);
    EXPECT_EQ(b.drive.state(), DriveState::kReadyToSwitchOn);
    b.period();
    EXPECT_EQ(b.velocity_rad_s(), 0.0);
}

TEST(SimDriveOptions, EnableOperationWhileSlowingDownHoldsWhereTheJointIs) {
    DriveBench b;
    b.write(od402::kProfileDeceleration, static_cast<std::uint32_t>(b.rad(2.0)), 4);
    b.enable();  // 0x605C = 1: the drive's (and bring-up's) default
    b.move(1.0, 400);
    b.controlword(cw::kSwitchOnCmd);
    for (int k = 0; k < 50; ++k) b.period();
    ASSERT_TRUE(b.drive.slowing_down());
    b.controlword(cw::kEnableOperationCmd);
    EXPECT_FALSE(b.drive.slowing_down());
    EXPECT_EQ(b.drive.state(), DriveState::kOperationEnabled);
    EXPECT_NEAR(b.drive.setpoint(), b.drive.position_exact(), b.rad(0.01)) << "it holds where it is, not at an old target";
}

// The time from raise_fault() at 1 rad/s to Fault, for a fault reaction option code.
int periods_to_fault(int option) {
    DriveBench b;
    b.write(od402::kProfileDeceleration, static_cast<std::uint32_t>(b.rad(2.0)), 4);
    b.write(od402::kQuickStopDeceleration, static_cast<std::uint32_t>(b.rad(10.0)), 4);
    b.write(od402::kFaultReactionOptionCode, static_cast<std::uint16_t>(option), 2);
    b.enable();
    b.move(1.0, 400);
    b.raise_fault(0x2310);
    EXPECT_EQ(b.drive.state(), DriveState::kFaultReactionActive);
    return b.periods_until(DriveState::kFault, 2000);
}

TEST(SimDriveOptions, FaultReactionStopsOnTheRampThat605EChooses) {
    EXPECT_LE(periods_to_fault(0), 1) << "0: the drive function is disabled at once";
    EXPECT_NEAR(periods_to_fault(1), 500, 5) << "1: the slow-down ramp 0x6084 (2 rad/s²)";
    EXPECT_NEAR(periods_to_fault(2), 100, 3) << "2: the quick-stop ramp 0x6085 (10 rad/s²)";
    EXPECT_LT(periods_to_fault(3), 60) << "3: at the current limit (the drive's own 50 rad/s² within 0x6072)";
}

TEST(SimDriveOptions, MaxTorqueLimitsTheMotorTorque) {
    // 0x6072 = 50 per mille of 87 Nm = 4.35 Nm: about 8.7 rad/s² for the 0.5 kg·m² joint at rest.
    DriveBench limited;
    limited.write(od402::kMaxTorque, 50, 2);
    limited.enable();
    limited.move(1.0, 600);
    const double limit_nm = 0.050 * limited.drive.config().rated_torque;
    // (+ 0.01 Nm: the friction term follows the velocity within one 100 µs step of the joint model)
    EXPECT_LE(limited.max_abs_torque, limit_nm + 0.01) << "the torque went past 0x6072";
    EXPECT_GT(limited.max_abs_torque, limit_nm * 0.9) << "the move should need the whole limit";

    DriveBench full;  // the same move with the default 0x6072 (1000 per mille) needs more
    full.enable();
    full.move(1.0, 600);
    EXPECT_GT(full.max_abs_torque, limit_nm * 1.5);
}

}  // namespace
}  // namespace svla::test
