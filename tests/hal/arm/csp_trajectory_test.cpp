// Cyclic synchronous position mode: a smooth joint trajectory at 1 kHz SYNC, followed by the
// simulated drives; the tracking error is reported (and bounded loosely: a broken pipeline is off by
// whole radians, a working one by micro-radians). Commands outside the limits are refused by the arm
// and never reach a drive.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "hal/arm/franka_limits.h"
#include "tests/hal/sim_world.h"

namespace svla::test {
namespace {

using namespace hal;

// q(t) = q0 + A·(1 − cos(2πt/T))/2 for 0 ≤ t ≤ T: out to q0 + A and back, at rest at both ends,
// peak speed A·π/T (0.94 rad/s for joint 7), peak acceleration A·2π²/T² (3 rad/s²).
arm::JointPositions trajectory(const arm::JointPositions& q0, double t, double T) {
    static const double kAmplitude[7] = {0.4, 0.3, 0.4, 0.3, 0.5, 0.4, 0.6};
    arm::JointPositions q = q0;
    const double phase = t >= T ? 0.0 : (1.0 - std::cos(2.0 * M_PI * t / T)) / 2.0;
    for (int j = 0; j < 7; j++) q.q[j] = q0.q[j] + kAmplitude[j] * phase * ((j % 2) ? -1.0 : 1.0);
    return q;
}

TEST(CspTrajectory, FollowedAt1kHzWithTrackingErrorReported) {
    SimWorld w;
    ASSERT_TRUE(w.setup_default().ok());
    ASSERT_TRUE(w.arm.bring_up().ok());
    ASSERT_TRUE(w.arm.enable().ok());
    ASSERT_EQ(w.config.sync_period_ns, 1'000'000);

    const arm::JointPositions q0 = ready_pose();
    const double T = 2.0, dt = 1e-3;
    double max_err = 0, sum_sq = 0, max_truth_err = 0;
    int n = 0;
    const int cycles = static_cast<int>(T / dt) + 200;  // the move, then 200 ms at rest
    for (int k = 1; k <= cycles; k++) {
        Status c = w.arm.cycle();
        ASSERT_TRUE(c.ok()) << "cycle " << k << ": " << c.message();
        arm::ArmState s = w.state();
        ASSERT_EQ(s.robot_mode, arm::RobotMode::kMove);
        if (k > 2) {
            for (int j = 0; j < 7; j++) {
                const double e = s.robot.q[j] - s.q_followed[j];
                max_err = std::max(max_err, std::fabs(e));
                sum_sq += e * e;
                n++;
                // The arm's measurement against the simulation's own (unquantised) joint angle at
                // the SYNC the TPDO sampled.
                const double truth = w.robot.drive(j).position_at_last_sync() / w.config.joints[j].counts_per_rad;
                max_truth_err = std::max(max_truth_err, std::fabs(truth - s.robot.q[j]));
            }
        }
        Status wc = w.arm.write_command(trajectory(q0, k * dt, T));
        ASSERT_TRUE(wc.ok()) << "cycle " << k << ": " << wc.message();
    }
    const arm::ArmState end = w.state();
    const arm::JointPositions goal = q0;  // out and back
    for (int j = 0; j < 7; j++) EXPECT_NEAR(end.robot.q[j], goal.q[j], 2e-5) << "joint " << j + 1;
    EXPECT_EQ(end.current_errors.any_stop(), false);
    EXPECT_GT(end.control_command_success_rate, 0.99);

    const double rms = std::sqrt(sum_sq / n);
    const auto& st = w.arm.stats();
    std::printf("[ figures  ] CSP 1 kHz, %d cycles: tracking error max %.2f urad, rms %.2f urad; measurement vs "
                "simulated joint max %.2f urad; SYNC jitter max %lld ns mean %.1f ns (simulated clock); "
                "feedback complete %.1f us after SYNC at most\n",
                cycles, max_err * 1e6, rms * 1e6, max_truth_err * 1e6, static_cast<long long>(st.max_sync_jitter_ns),
                st.sum_sync_jitter_ns / static_cast<double>(st.cycles), st.max_feedback_ns / 1e3);
    EXPECT_LT(max_err, 1e-3);      // a working CSP loop tracks to micro-radians; 1 mrad is far out
    EXPECT_LT(max_truth_err, 1e-5);  // one encoder count is 6 µrad
}

TEST(CspTrajectory, CommandsOutsideLimitsAreRefusedAndNeverReachADrive) {
    SimWorld w;
    ASSERT_TRUE(w.setup_default().ok());
    ASSERT_TRUE(w.arm.bring_up().ok());

    // Not enabled yet: every command is refused.
    Status early = w.arm.write_command(ready_pose());
    EXPECT_EQ(early.code(), ErrorCode::kState) << early.message();
    ASSERT_TRUE(w.arm.enable().ok());
    w.cycles(5);

    const arm::JointLimits& lim = arm::panda::kJointLimits;
    const int32_t before = w.robot.drive(3).target();

    // Joint 4 beyond its upper position limit (−0.0698 rad).
    arm::JointPositions bad = ready_pose();
    bad.q[3] = lim.q_max[3] + 0.01;
    Status s = w.arm.write_command(bad);
    EXPECT_EQ(s.code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(std::string(s.message()).find("joint 4"), std::string::npos) << s.message();
    // A step that is inside the position limits but would need 10 rad/s.
    arm::JointPositions jump = ready_pose();
    jump.q[0] += 0.01;
    Status v = w.arm.write_command(jump);
    EXPECT_EQ(v.code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(std::string(v.message()).find("velocity"), std::string::npos) << v.message();
    // Not a number.
    arm::JointPositions nan = ready_pose();
    nan.q[6] = std::nan("");
    EXPECT_EQ(w.arm.write_command(nan).code(), ErrorCode::kInvalidArgument);

    w.cycles(20);
    const arm::ArmState st = w.state();
    EXPECT_EQ(st.refused_commands, 4u);
    EXPECT_TRUE(st.current_errors.joint_position_limits_violation);
    EXPECT_FALSE(st.current_errors.any_stop());  // refused, not a fault: the arm holds and goes on
    EXPECT_EQ(st.robot_mode, arm::RobotMode::kMove);
    // The drives kept the last accepted target.
    EXPECT_EQ(w.robot.drive(3).target(), before);
    for (int j = 0; j < 7; j++) EXPECT_NEAR(st.robot.q[j], ready_pose().q[j], 1e-5);

    // A command inside the limits is taken.
    arm::JointPositions ok = ready_pose();
    ok.q[3] += 0.001;
    const Status moved = w.move_smoothly(arm::JointPositions{w.state().robot.q}, ok, 40);
    EXPECT_TRUE(moved.ok()) << moved.message();
    w.cycles(30);
    EXPECT_NEAR(w.state().robot.q[3], ok.q[3], 1e-5);
}

TEST(CspTrajectory, GripperMovesToWidthAtItsSpeed) {
    SimWorld w;
    ASSERT_TRUE(w.setup_default().ok());
    ASSERT_TRUE(w.arm.bring_up().ok());
    ASSERT_TRUE(w.arm.enable().ok());
    EXPECT_NEAR(w.state().gripper.width, 0.04, 1e-6);
    ASSERT_TRUE(w.arm.write_gripper({0.07, 0.1}).ok());
    w.cycles(150);  // 0.03 m at 0.1 m/s: 300 ms; half way after 150
    const double mid = w.state().gripper.width;
    EXPECT_GT(mid, 0.05);
    EXPECT_LT(mid, 0.06);
    w.cycles(400);
    EXPECT_NEAR(w.state().gripper.width, 0.07, 2e-5);
    EXPECT_EQ(w.arm.write_gripper({0.09, 0.1}).code(), ErrorCode::kInvalidArgument);  // beyond 0.08 m
    EXPECT_EQ(w.arm.write_gripper({0.02, 5.0}).code(), ErrorCode::kInvalidArgument);  // too fast
}

}  // namespace
}  // namespace svla::test
