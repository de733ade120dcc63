// The HAL's own command check (hal/arm/franka_limit_check.h), independent of the executive's
// trajectory generator: position, velocity, and — from the history of accepted commands — the
// acceleration and jerk a command implies at the configured SYNC period (not libfranka's 1 ms).
#include "hal/arm/franka_limit_check.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

namespace svla::hal::arm {
namespace {

JointVector ready() { return {0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398}; }

// Joint 1's positions, one per cycle of dt: the acceleration moves toward `a_goal` by at most
// jerk·dt per cycle (a discrete triple integrator, so the backward differences are exact).
std::vector<double> ramp(double dt, int n, double a_goal, double jerk) {
    std::vector<double> q;
    double x = ready()[0], v = 0, a = 0;
    for (int k = 0; k < n; ++k) {
        a += std::clamp(a_goal - a, -jerk * dt, jerk * dt);
        v += a * dt;
        x += v * dt;
        q.push_back(x);
    }
    return q;
}

// Feeds the positions at period dt, accepting each that passes; the first refusal, or ok.
Status feed(const FrankaLimitCheck& check, const std::vector<double>& q1, double dt) {
    CommandHistory h;
    h.reset(ready());
    for (double x : q1) {
        JointPositions c;
        c.q = ready();
        c.q[0] = x;
        SVLA_TRY(check.check(c, h, dt));
        h.accept(c, dt);
    }
    return Status();
}

bool mentions(const Status& s, const char* word) { return std::string(s.message()).find(word) != std::string::npos; }

TEST(FrankaLimitCheck, AJerkLimitedRampPassesAtEveryRate) {
    for (RobotModel m : {RobotModel::kPanda, RobotModel::kFr3}) {
        const FrankaLimitCheck check(m);
        const JointLimits& l = check.limits();
        for (double dt : {4e-3, 1e-3, 5e-4, 2.5e-4}) {
            const Status s = feed(check, ramp(dt, static_cast<int>(0.1 / dt), 0.9 * l.ddq_max[0], 0.9 * l.dddq_max[0]), dt);
            EXPECT_TRUE(s.ok()) << robot_model_name(m) << " at " << dt << " s: " << s.message();
        }
    }
}

TEST(FrankaLimitCheck, RefusesAnAccelerationStepAsJerk) {
    const FrankaLimitCheck check(RobotModel::kPanda);
    const JointLimits& l = check.limits();
    for (double dt : {1e-3, 5e-4, 2.5e-4}) {
        // 0.9·q̈_max in one cycle is more than q⃛_max·dt at these periods.
        const Status s = feed(check, ramp(dt, 5, 0.9 * l.ddq_max[0], 1e12), dt);
        EXPECT_EQ(s.code(), ErrorCode::kInvalidArgument) << dt;
        EXPECT_TRUE(mentions(s, "jerk")) << s.message();
    }
}

TEST(FrankaLimitCheck, RefusesTooMuchAccelerationEvenWhenRampedIn) {
    const FrankaLimitCheck check(RobotModel::kFr3);
    const JointLimits& l = check.limits();
    const double dt = 5e-4;
    const Status s = feed(check, ramp(dt, 400, 1.2 * l.ddq_max[0], 0.9 * l.dddq_max[0]), dt);
    EXPECT_EQ(s.code(), ErrorCode::kInvalidArgument);
    EXPECT_TRUE(mentions(s, "acceleration")) << s.message();
}

// The positions of a stream that is fine at 1 ms, sent every 0.5 ms: twice the velocity, four
// times the acceleration, eight times the jerk — what a check that assumed 1 ms would let through.
TEST(FrankaLimitCheck, A1msStreamSentAt2kHzIsRefused) {
    const FrankaLimitCheck check(RobotModel::kPanda);
    const JointLimits& l = check.limits();
    const std::vector<double> q = ramp(1e-3, 100, 0.9 * l.ddq_max[0], 0.5 * l.dddq_max[0]);
    EXPECT_TRUE(feed(check, q, 1e-3).ok());
    const Status s = feed(check, q, 5e-4);
    EXPECT_EQ(s.code(), ErrorCode::kInvalidArgument);
    EXPECT_TRUE(mentions(s, "jerk") || mentions(s, "acceleration")) << s.message();
}

}  // namespace
}  // namespace svla::hal::arm
