// svla HAL — Franka Panda / FR3 kinematics in Eigen: forward kinematics (every link frame), the
// geometric Jacobian and damped-least-squares inverse kinematics within the joint limits.
//
// Conventions (docs/robot-model.md has the long form):
//  * Modified DH after Craig, frankaemika/docs control_parameters.rst "Denavit–Hartenberg parameters":
//    ⁱ⁻¹Tᵢ = RotX(αᵢ₋₁)·TransX(aᵢ₋₁)·RotZ(θᵢ)·TransZ(dᵢ) with θᵢ = qᵢ (no offsets). Frame i's z axis is
//    joint i's axis. The Panda and the FR3 share the table (franka_description kinematics.yaml).
//  * Frames are numbered as libfranka's Frame enum: 0 = base O (link0), 1..7 = joints, 8 = flange F,
//    then the end effector EE = F·F_T_EE. The default F_T_EE is the Franka Hand TCP:
//    RotZ(−π/4)·TransZ(0.1034) (franka_description franka_hand_arguments.xacro, franka_hand.xacro;
//    the same matrix is the F_T_EE of the docs' example robot state).
//  * The Jacobian is libfranka's zeroJacobian: 6×7, rows [v_x v_y v_z ω_x ω_y ω_z], reference point
//    at the EE origin, expressed in the base frame.
//  * Everything here is fixed-size Eigen: no heap allocation, safe in the control loop.
#pragma once

#include <Eigen/Geometry>
#include <array>

#include "hal/arm/franka_limits.h"
#include "hal/arm/franka_types.h"
#include "kernels/base/status.h"

namespace svla::hal::arm {

using Vector7 = Eigen::Matrix<double, 7, 1>;
using Jacobian = Eigen::Matrix<double, 6, 7>;

// One row of the modified-DH table: aᵢ₋₁ and αᵢ₋₁ place joint i's frame relative to frame i−1, then
// dᵢ slides along the joint axis.
struct DhRow {
    double a;      // m
    double d;      // m
    double alpha;  // rad
};

// frankaemika/docs @ 1da6bd33 control_parameters.rst; rows 1..7 are the joints, row 8 the flange.
inline constexpr std::array<DhRow, 8> kDhTable{{
    {0.0, 0.333, 0.0},
    {0.0, 0.0, -M_PI / 2},
    {0.0, 0.316, M_PI / 2},
    {0.0825, 0.0, M_PI / 2},
    {-0.0825, 0.384, -M_PI / 2},
    {0.0, 0.0, M_PI / 2},
    {0.088, 0.0, M_PI / 2},
    {0.0, 0.107, 0.0},
}};

// Franka Hand TCP on the flange (franka_description: rpy_ee = 0 0 −π/4, tcp_xyz = 0 0 0.1034).
inline constexpr double kHandRotationZ = -M_PI / 4;  // rad
inline constexpr double kHandTcpOffset = 0.1034;     // m
Eigen::Isometry3d franka_hand_tcp();

// Frame indices of LinkFrames::O_T (libfranka's Frame enum order, plus the end effector).
enum class Frame : int { kBase = 0, kJoint1, kJoint2, kJoint3, kJoint4, kJoint5, kJoint6, kJoint7, kFlange, kEndEffector };
inline constexpr int kNumFrames = 10;

struct LinkFrames {
    std::array<Eigen::Isometry3d, kNumFrames> O_T;  // base → frame
    const Eigen::Isometry3d& operator[](Frame f) const { return O_T[static_cast<int>(f)]; }
};

// Inverse kinematics settings. Defaults suit streaming targets from a policy at 5–50 Hz.
struct IkOptions {
    int max_iterations = 100;
    double position_tolerance = 1e-6;  // m: converged when |p_goal − p| ≤ this ...
    double rotation_tolerance = 1e-5;  // rad: ... and the angle of R_goal·Rᵀ ≤ this
    double damping = 1e-3;             // λ of the damped least squares, grows near singularities (see .cpp)
    double max_step = 0.2;             // rad: largest joint change per iteration (keeps linearisation valid)
    double null_space_gain = 0.1;      // pull toward the seed (and away from limits) in J's null space
    double limit_margin = kLimitEps;   // rad: solutions stay this far inside the joint position limits
};

struct IkSolution {
    Vector7 q;                   // within the joint limits (less limit_margin)
    int iterations = 0;
    double position_error = 0;   // m, at q
    double rotation_error = 0;   // rad, at q
};

class FrankaModel {
public:
    explicit FrankaModel(RobotModel model = RobotModel::kPanda);
    FrankaModel(RobotModel model, const Eigen::Isometry3d& F_T_EE);

    RobotModel robot_model() const { return model_; }
    const JointLimits& limits() const { return limits_; }
    const Eigen::Isometry3d& F_T_EE() const { return F_T_EE_; }

    // O_T_EE: base to end effector.
    Eigen::Isometry3d forward(const Vector7& q) const;
    // Every frame: base, joints 1..7, flange, end effector.
    void link_frames(const Vector7& q, LinkFrames* frames) const;
    // Geometric Jacobian at the end effector in the base frame (libfranka zeroJacobian(kEndEffector)).
    Jacobian jacobian(const Vector7& q) const;

    // q inside [q_min, q_max] (inclusive)?
    bool within_position_limits(const Vector7& q, double margin = 0.0) const;

    // Joint positions that put the end effector at `goal`, starting from `seed` (normally the current
    // or last commanded q). Errors: kInvalidArgument for a non-finite goal or seed or a goal whose
    // rotation is not orthonormal; kNotFound when no solution within the limits converged in
    // max_iterations (the goal is out of reach, or the limits or the seed stand in the way); the
    // message gives the remaining position and rotation error.
    Result<IkSolution> inverse(const Eigen::Isometry3d& goal, const Vector7& seed, const IkOptions& options = {}) const;

private:
    RobotModel model_;
    JointLimits limits_;
    Eigen::Isometry3d F_T_EE_;
};

// The 6-vector error [p_goal − p; ω] where ω is the rotation vector (axis·angle) of R_goal·Rᵀ, in the
// base frame: the quantity the IK drives to zero and tests compare.
Eigen::Matrix<double, 6, 1> pose_error(const Eigen::Isometry3d& goal, const Eigen::Isometry3d& current);

// Conversions at the libfranka boundary.
Pose16 to_pose16(const Eigen::Isometry3d& T);
Eigen::Isometry3d from_pose16(const Pose16& m);
inline Vector7 to_vector7(const JointVector& q) { return Eigen::Map<const Vector7>(q.data()); }
inline JointVector to_joint_vector(const Vector7& q) {
    JointVector out{};
    Eigen::Map<Vector7>(out.data()) = q;
    return out;
}

}  // namespace svla::hal::arm
