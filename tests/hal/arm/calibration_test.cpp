// Joint calibration (issue 14 item 8): a per-joint zero offset and direction in the arm
// configuration, validated, and applied both ways — drive counts → joint angle (q, dq, tau_J) and
// joint command → target counts, and to the software position limits 0x607D the drives get.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "hal/canopen/cia402.h"
#include "tests/hal/sim_world.h"

namespace svla::test {
namespace {

using namespace hal;

bool contains(const char* haystack, const char* needle) { return std::string(haystack).find(needle) != std::string::npos; }

std::string sim_yaml_with(const std::string& joint2) {
    std::string text = "joints:\n";
    for (int j = 1; j <= 7; j++) {
        if (j == 2) {
            text += "  - {name: joint2, node_id: 2, counts_per_rad: 166886.0536, " + joint2 + "}\n";
            continue;
        }
        text += "  - {name: joint" + std::to_string(j) + ", node_id: " + std::to_string(j) + ", counts_per_rad: 166886.0536}\n";
    }
    return text + "bus: {bitrate: 0}\n";
}

TEST(Calibration, ReadFromYamlAndValidated) {
    auto ok = arm::parse_can_arm_config(sim_yaml_with("zero_offset_rad: 0.1, direction: -1").c_str(), "cal.yaml");
    ASSERT_TRUE(ok.ok()) << ok.message();
    EXPECT_DOUBLE_EQ(ok->joints[1].zero_offset_rad, 0.1);
    EXPECT_EQ(ok->joints[1].direction, -1);
    EXPECT_EQ(ok->joints[0].direction, 1);
    EXPECT_EQ(ok->joints[0].zero_offset_rad, 0.0);

    auto zero_dir = arm::parse_can_arm_config(sim_yaml_with("direction: 0").c_str(), "cal.yaml");
    ASSERT_FALSE(zero_dir.ok());
    EXPECT_TRUE(contains(zero_dir.message(), "direction 0 must be 1 or -1")) << zero_dir.message();
    auto two = arm::parse_can_arm_config(sim_yaml_with("direction: 2").c_str(), "cal.yaml");
    EXPECT_FALSE(two.ok());
    auto nan = arm::parse_can_arm_config(sim_yaml_with("zero_offset_rad: .nan").c_str(), "cal.yaml");
    ASSERT_FALSE(nan.ok());
    EXPECT_TRUE(contains(nan.message(), "zero_offset_rad")) << nan.message();
    auto far = arm::parse_can_arm_config(sim_yaml_with("zero_offset_rad: 7").c_str(), "cal.yaml");
    ASSERT_FALSE(far.ok());
    EXPECT_TRUE(contains(far.message(), "one revolution")) << far.message();
}

TEST(Calibration, ConversionsAreInverse) {
    arm::JointDriveConfig d;
    d.counts_per_rad = 1000;
    d.velocity_counts_per_rad_s = 1000;
    d.zero_offset_rad = 0.25;
    d.direction = -1;
    EXPECT_EQ(arm::joint_to_counts(d, 0.25), 0);
    EXPECT_EQ(arm::joint_to_counts(d, 1.25), -1000);
    EXPECT_DOUBLE_EQ(arm::counts_to_joint(d, -1000), 1.25);
    EXPECT_DOUBLE_EQ(arm::velocity_from_drive(d, 500), -0.5);
    int32_t lo, hi;
    arm::drive_position_limits(d, -1.0, 2.0, lo, hi);  // joint −1..2 rad → counts −1750..1250
    EXPECT_EQ(lo, -1750);
    EXPECT_EQ(hi, 1250);
}

TEST(Calibration, AppliedToFeedbackCommandsAndDriveLimits) {
    arm::CanArmConfig cfg = load_sim_config();
    cfg.joints[1].zero_offset_rad = 0.1;
    cfg.joints[1].direction = -1;
    cfg.joints[3].zero_offset_rad = -0.05;
    SimWorld w;
    ASSERT_TRUE(w.setup(cfg).ok());  // the simulated drives count in their own (calibrated) frame
    ASSERT_TRUE(w.arm.bring_up().ok());
    ASSERT_TRUE(w.arm.enable().ok());
    w.cycles(10);
    const double cpr = cfg.joints[1].counts_per_rad;
    const arm::JointPositions ready = ready_pose();
    arm::ArmState s = w.state();
    // Drive counts → joint angles.
    EXPECT_NEAR(s.robot.q[1], ready.q[1], 2 / cpr);
    EXPECT_NEAR(s.robot.q[3], ready.q[3], 2 / cpr);
    EXPECT_NEAR(w.robot.drive(1).position(), -(ready.q[1] - 0.1) * cpr, 1.0);
    EXPECT_NEAR(w.robot.drive(3).position(), (ready.q[3] + 0.05) * cpr, 1.0);
    // The software position limits in the drive's frame: joint 2's range reversed.
    const arm::JointLimits& lim = arm::panda::kJointLimits;
    auto lo = w.arm.master().sdo().read<int32_t>(2, canopen::od402::kSoftwarePositionLimit, 1);
    auto hi = w.arm.master().sdo().read<int32_t>(2, canopen::od402::kSoftwarePositionLimit, 2);
    ASSERT_TRUE(lo.ok() && hi.ok());
    EXPECT_NEAR(*lo, -(lim.q_max[1] - 0.1) * cpr, 1.0);
    EXPECT_NEAR(*hi, -(lim.q_min[1] - 0.1) * cpr, 1.0);
    // Joint command → target counts: +0.01 rad on joint 2 is −0.01 rad of drive counts.
    const int32_t before = w.robot.drive(1).position();
    arm::JointPositions q;
    q.q = s.robot.q_d;
    double max_dq = 0;
    for (int k = 1; k <= 100; k++) {  // +0.01 rad along a minimum-jerk quintic (the HAL checks q̈ and q⃛)
        const double u = k / 100.0, p = u * u * u * (10 - 15 * u + 6 * u * u);
        q.q[1] = s.robot.q_d[1] + 0.01 * p;
        ASSERT_TRUE(w.arm.write_command(q).ok());
        ASSERT_TRUE(w.arm.cycle().ok());
        max_dq = std::fmax(max_dq, w.state().robot.dq[1]);
    }
    EXPECT_GT(max_dq, 0.1) << "the joint moves at up to +0.19 rad/s: its velocity must read positive";
    w.cycles(100);
    EXPECT_NEAR(w.robot.drive(1).position() - before, -0.01 * cpr, 0.001 * cpr);
    EXPECT_NEAR(w.state().robot.q[1], q.q[1], 1e-4);
}

}  // namespace
}  // namespace svla::test
