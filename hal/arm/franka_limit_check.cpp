#include "hal/arm/franka_limit_check.h"

#include <cmath>

namespace svla::hal::arm {
namespace {

// Backward differences of positions near 3 rad carry rounding that grows as 1/dt² (acceleration) and
// 1/dt³ (jerk); the generator commands exactly at its limits, so the check allows this much above.
constexpr double kRelativeRounding = 1e-6;

}  // namespace

FrankaLimitCheck::FrankaLimitCheck(RobotModel model) : model_(model), limits_(command_joint_limits(model)) {}

Status FrankaLimitCheck::check(const JointPositions& command, const CommandHistory& history, double dt_s) const {
    const JointPositions& previous = history.q;
    for (std::size_t j = 0; j < kNumJoints; j++) {
        const double q = command.q[j];
        const int joint = static_cast<int>(j) + 1;
        if (!std::isfinite(q))
            return Error::make(ErrorCode::kInvalidArgument, "joint %d: command is not a finite number", joint);
        if (q < limits_.q_min[j] || q > limits_.q_max[j])
            return Error::make(ErrorCode::kInvalidArgument, "joint %d: %.4f rad outside the %s position limits [%.4f, %.4f]",
                               joint, q, robot_model_name(model_), limits_.q_min[j], limits_.q_max[j]);
        if (dt_s > 0) {
            const double v = (q - previous.q[j]) / dt_s;
            const double hi = joint_velocity_upper(model_, j, previous.q[j]);
            const double lo = joint_velocity_lower(model_, j, previous.q[j]);
            if (v > hi + 1e-9 || v < lo - 1e-9)
                return Error::make(ErrorCode::kInvalidArgument, "joint %d: a step of %.5f rad in %.3f ms is %.3f rad/s, outside "
                                   "the %s velocity limits [%.3f, %.3f] at q = %.4f", joint, q - previous.q[j], dt_s * 1e3, v,
                                   robot_model_name(model_), lo, hi, previous.q[j]);
            const double a = (v - history.dq[j]) / dt_s;
            if (std::abs(a) > limits_.ddq_max[j] * (1 + kRelativeRounding))
                return Error::make(ErrorCode::kInvalidArgument, "joint %d: the command's acceleration %.3f rad/s² (at %.3f ms) is outside the "
                                   "%s limit %.3f", joint, a, dt_s * 1e3, robot_model_name(model_), limits_.ddq_max[j]);
            const double jerk = (a - history.ddq[j]) / dt_s;
            if (std::abs(jerk) > limits_.dddq_max[j] * (1 + kRelativeRounding))
                return Error::make(ErrorCode::kInvalidArgument, "joint %d: the command's jerk %.1f rad/s³ (at %.3f ms) is outside the "
                                   "%s limit %.1f", joint, jerk, dt_s * 1e3, robot_model_name(model_), limits_.dddq_max[j]);
        }
    }
    return {};
}

}  // namespace svla::hal::arm
