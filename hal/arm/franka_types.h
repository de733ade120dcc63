// svla HAL — types that say what a Franka arm does, in libfranka's words.
//
// libfranka (frankaemika/libfranka @ 155ddac8, include/franka/control_types.h, robot_state.h) passes
// 7-joint quantities as std::array<double, 7> and poses as column-major 4×4 homogeneous matrices in a
// std::array<double, 16>. svla keeps those shapes so that code reads like libfranka code and a pose
// can be copied to or from a real RobotState without reordering. The kinematics (franka_model.h)
// works in Eigen and converts at its boundary.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace svla::hal::arm {

inline constexpr std::size_t kNumJoints = 7;

using JointVector = std::array<double, kNumJoints>;
// Column-major homogeneous transform, as libfranka's O_T_EE: element (row r, column c) is [4*c + r].
using Pose16 = std::array<double, 16>;

// Which arm. The two share kinematics (franka_description robots/{fer,fr3}/kinematics.yaml are
// identical) but not limits; see franka_limits.h.
enum class RobotModel : std::uint8_t {
    kPanda,  // Franka Emika Panda, "FER" in Franka's newer documents; libfranka 0.9.x
    kFr3,    // Franka Research 3; libfranka >= 0.10
};

const char* robot_model_name(RobotModel model);

// Motion-generator commands (libfranka control_types.h names). `motion_finished` ends a motion as in
// libfranka's MotionFinished(); the last command must then be at rest (control_parameters.rst).
struct JointPositions {
    JointVector q{};  // rad
    bool motion_finished = false;
};

struct JointVelocities {
    JointVector dq{};  // rad/s
    bool motion_finished = false;
};

struct Torques {
    JointVector tau_J{};  // Nm
    bool motion_finished = false;
};

// End-effector pose command: O_T_EE (base to end effector, column-major) and optionally the elbow
// (joint-3 position, sign of joint 4) as libfranka's CartesianPose.
struct CartesianPose {
    Pose16 O_T_EE{};
    std::array<double, 2> elbow{};
    bool has_elbow = false;
    bool motion_finished = false;
};

// The part of libfranka's RobotState the executive and the HAL exchange: measured and last
// commanded joint state, and the pose of the end effector.
struct RobotState {
    JointVector q{};      // measured joint positions, rad
    JointVector dq{};     // measured joint velocities, rad/s
    JointVector tau_J{};  // measured link-side torques, Nm
    JointVector q_d{};    // last commanded joint positions, rad
    JointVector dq_d{};   // last commanded joint velocities, rad/s
    JointVector ddq_d{};  // last commanded joint accelerations, rad/s²
    Pose16 O_T_EE{};      // measured end-effector pose (with F_T_EE of the fitted hand)
    double time_s = 0;    // robot time of this state, s
};

inline const char* robot_model_name(RobotModel model) {
    switch (model) {
        case RobotModel::kPanda: return "Panda";
        case RobotModel::kFr3: return "FR3";
    }
    return "unknown";
}

}  // namespace svla::hal::arm
