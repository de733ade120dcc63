// The safety filter on its own (firmware/safety_filter.h), in front of the simulated robot's Arm (the
// real CANopen HAL on the simulated bus, in simulated time): it starts only with the whole hand in
// the box; whatever the targets — NaN, far outside the joint range, through a wall — every command it
// sends keeps the TCP, the flange and both fingertips inside the box, computed here independently
// from the commanded joints by forward kinematics; the measured check names the point that left;
// and the HAL never refuses what the filter sends (its own limit check agrees, at 1 and 2 kHz).
#include "firmware/safety_filter.h"

#include <gtest/gtest.h>

#include <limits>
#include <string>

#include "firmware/arm_hal.h"
#include "hal/arm/franka_limits.h"
#include "tests/firmware/executive_world.h"

namespace svla::firmware {
namespace {

using hal::arm::JointVector;

struct Rig {
    ExecutiveConfig config = test::sim_config();
    std::unique_ptr<ArmHal> hal;
    std::unique_ptr<SafetyFilter> filter;

    Status up(double rate_hz) {
        config.control_rate_hz = rate_hz;
        SVLA_ASSIGN_OR_RETURN(hal, ArmHal::create(config, true, 50'000));
        SVLA_TRY(hal->arm().bring_up());
        SVLA_TRY(hal->arm().enable());
        for (int k = 0; k < 3; ++k) SVLA_TRY(hal->arm().cycle());
        filter = std::make_unique<SafetyFilter>(hal->arm(), config.robot_model, 1.0 / rate_hz, test::box_of(config),
                                                hal::arm::kHandMaxWidth, 0.1);
        return Status();
    }
    JointVector measured() {
        hal::arm::ArmState s;
        hal->arm().read_state(s);
        return s.robot.q;
    }
    // One cycle: the HAL's exchange, then one command of the filter toward `target`.
    Status step(const JointVector& target) {
        SVLA_TRY(hal->arm().cycle());
        return filter->track(target);
    }
};

// The hand points of q, computed here (not by the filter): TCP, flange, fingertips ±4 cm along y.
double hand_depth(const hal::arm::FrankaModel& kin, const WorkspaceBox& box, const JointVector& q) {
    const Eigen::Isometry3d ee = kin.forward(hal::arm::to_vector7(q));
    const Eigen::Vector3d points[] = {ee.translation(), ee * Eigen::Vector3d(0, 0, -hal::arm::kHandTcpOffset),
                                      ee * Eigen::Vector3d(0, 0.04, 0), ee * Eigen::Vector3d(0, -0.04, 0)};
    double d = 1e9;
    for (const auto& p : points) d = std::min(d, box.depth(p));
    return d;
}

class SafetyFilterAtRate : public ::testing::TestWithParam<double> {};

TEST_P(SafetyFilterAtRate, EveryCommandKeepsTheHandInTheBoxAndTheHalAgrees) {
    Rig r;
    ASSERT_TRUE(r.up(GetParam()).ok());
    ASSERT_TRUE(r.filter->start(r.measured()).ok());
    EXPECT_DOUBLE_EQ(r.filter->generator().limits().dt, 1.0 / GetParam());
    const hal::arm::FrankaModel kin(r.config.robot_model);
    const WorkspaceBox box = test::box_of(r.config);
    // Targets through each wall in turn, NaN now and then, and far outside the joint range.
    const JointVector targets[] = {
        {0.0, 0.6, 0.0, -1.0, 0.0, 1.6, 0.785},    // forward and down: the lower and front walls
        {1.2, -0.785, 0.0, -2.356, 0.0, 1.57, 0.785},  // swing sideways
        {0.0, -1.6, 0.0, -0.5, 0.0, 1.2, 0.785},   // up and back: the top wall (the flange first)
        {9.0, -9.0, 9.0, -9.0, 9.0, 9.0, 9.0},     // far outside the joint range: clamped
    };
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const int per_target = static_cast<int>(1.5 * GetParam());
    double closest = 1e9;
    for (const JointVector& t : targets) {
        for (int k = 0; k < per_target; ++k) {
            JointVector target = t;
            if (k % 97 == 0) target[k % 7] = nan;
            const Status s = r.step(target);
            ASSERT_TRUE(s.ok()) << s.message();
            const double d = hand_depth(kin, box, r.filter->last_command().q);
            ASSERT_GE(d, 0.0) << "a hand point left the box at cycle " << k;
            closest = std::min(closest, d);
        }
    }
    EXPECT_LT(closest, 0.02) << "the targets never brought the hand near a wall";
    EXPECT_GT(r.filter->stats().workspace_brakes, 0);
    EXPECT_GT(r.filter->stats().refused_targets, 0);
    EXPECT_GT(r.filter->stats().clamped_targets, 0);
    EXPECT_EQ(r.filter->stats().arm_refusals, 0) << "the HAL's own check refused a command of the filter";
    EXPECT_EQ(r.filter->stats().violations, 0);
}

INSTANTIATE_TEST_SUITE_P(Rates, SafetyFilterAtRate, ::testing::Values(1000.0, 2000.0),
                         [](const auto& info) { return std::to_string(static_cast<int>(info.param)) + "Hz"; });

TEST(SafetyFilter, StartsOnlyWithTheWholeHandInTheBox) {
    Rig r;
    ASSERT_TRUE(r.up(1000).ok());
    const hal::arm::FrankaModel kin(r.config.robot_model);
    const Eigen::Vector3d tcp = kin.forward(hal::arm::to_vector7(r.measured())).translation();
    // A top wall between the TCP and the flange (the hand points down): the TCP is inside, the flange not.
    WorkspaceBox box = test::box_of(r.config);
    box.max.z() = tcp.z() + 0.05;
    SafetyFilter f(r.hal->arm(), r.config.robot_model, 1e-3, box, hal::arm::kHandMaxWidth, 0.1);
    const Status s = f.start(r.measured());
    ASSERT_EQ(s.code(), ErrorCode::kState);
    EXPECT_NE(std::string(s.message()).find("flange"), std::string::npos) << s.message();
    box.max.z() = tcp.z() + 0.2;
    SafetyFilter g(r.hal->arm(), r.config.robot_model, 1e-3, box, hal::arm::kHandMaxWidth, 0.1);
    EXPECT_TRUE(g.start(r.measured()).ok());
}

TEST(SafetyFilter, TheMeasuredCheckNamesThePointThatLeft) {
    Rig r;
    ASSERT_TRUE(r.up(1000).ok());
    ASSERT_TRUE(r.filter->start(r.measured()).ok());
    EXPECT_TRUE(r.filter->check_measured(r.measured()).ok());
    // The arm as measured somewhere else than commanded (a collision, a bad encoder): joint 1 turned
    // by 1.5 rad swings the hand to x ≈ 0, behind the box's back wall (x ≥ 0.20 m).
    JointVector q = r.measured();
    q[0] += 1.5;
    const Status s = r.filter->check_measured(q);
    ASSERT_EQ(s.code(), ErrorCode::kState);
    EXPECT_NE(std::string(s.message()).find("measured"), std::string::npos) << s.message();
    EXPECT_NE(std::string(s.message()).find("outside the workspace box"), std::string::npos) << s.message();
    q[2] = std::nan("");
    EXPECT_EQ(r.filter->check_measured(q).code(), ErrorCode::kInvalidArgument);
    // Within the tolerance of a wall is not a breach: the measured TCP lags a command at the wall.
    EXPECT_GT(SafetyFilter::kMeasuredTolerance, 0.0);
}

}  // namespace
}  // namespace svla::firmware
