// svla HAL — the arm's command check against the Franka limits of hal/arm/franka_limits.h.
//
// Position: command_joint_limits(model) (the documented limits less kLimitEps). Velocity: the
// one-cycle step (q − q_prev)/dt must lie within joint_velocity_lower/upper(model, q_prev), which on
// the FR3 depend on the position (libfranka 0.15 computeUpper/LowerLimitsJointVelocity).
// Acceleration and jerk: the second and third backward differences at dt (dt is the configured SYNC
// period, not libfranka's 1 ms) within the command limits' q̈_max and q⃛_max, up to the rounding of
// the differences (a relative 1e-6).
#pragma once

#include "hal/arm/arm.h"
#include "hal/arm/franka_limits.h"

namespace svla::hal::arm {

class FrankaLimitCheck final : public JointLimitCheck {
public:
    explicit FrankaLimitCheck(RobotModel model = RobotModel::kPanda);
    Status check(const JointPositions& command, const CommandHistory& previous, double dt_s) const override;
    RobotModel model() const { return model_; }
    const JointLimits& limits() const { return limits_; }

private:
    RobotModel model_;
    JointLimits limits_;  // command limits (with libfranka's margins)
};

}  // namespace svla::hal::arm
