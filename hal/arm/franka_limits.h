// svla HAL — Franka Panda and FR3 limits as named constants, each with its source.
//
// Sources (docs/robot-model.md §3 has the full story):
//   [docs]      frankaemika/docs @ 1da6bd33e741fbbffafa96e07c6c5cd4b0921055 (2025-08-14):
//               source/control-parameters-joint-panda.csv, source/control-parameters-joint-fr3.csv,
//               source/control-parameters-joint-fr3-rectangular.csv, source/control_parameters.rst
//   [lf-0.9.2]  frankaemika/libfranka tag 0.9.2 (f3b8d775a9c847cab32684c8a316f67867761674),
//               include/franka/rate_limiting.h — the last libfranka line for the Panda
//   [lf-0.15]   frankaemika/libfranka tag 0.15.0 (155ddac80565975b58f53eb2feeb85b07a6b9e13),
//               include/franka/rate_limiting.h — FR3 values, computeUpper/LowerLimitsJointVelocity
//   [fd]        frankaemika/franka_description @ b299b39d9692bfae795184df32a98ce7778d56af:
//               robots/{fer,fr3}/joint_limits.yaml (same joint values as [docs])
//
// The joint limits are FCI's "necessary conditions": a command that violates one aborts the motion.
// Control differentiates joint commands by backward Euler at kDeltaT, so velocity, acceleration and
// jerk limits apply to the first, second and third backward differences of the commanded positions.
//
// Two sets are given per arm: the documented limits (`kJointLimits`) and the limits a motion
// generator should command within (`command_joint_limits()`), which subtract libfranka's safety
// margins: kLimitEps from every limit and, for velocities, kTolNumberPacketsLost·kDeltaT·q̈_max
// (three lost packets on the Panda, none on the FR3 — [lf-0.9.2], [lf-0.15]).
#pragma once

#include <algorithm>
#include <cmath>

#include "hal/arm/franka_types.h"

namespace svla::hal::arm {

// Control's sample time and libfranka's margins.
inline constexpr double kDeltaT = 1e-3;    // s, [lf-0.9.2] [lf-0.15] franka::kDeltaT
inline constexpr double kLimitEps = 1e-3;  // subtracted from each limit, [lf-0.9.2] [lf-0.15] franka::kLimitEps

struct JointLimits {
    JointVector q_min;     // rad
    JointVector q_max;     // rad
    JointVector dq_max;    // rad/s, symmetric (|q̇| ≤ dq_max)
    JointVector ddq_max;   // rad/s²
    JointVector dddq_max;  // rad/s³
    JointVector tau_max;   // Nm
    JointVector dtau_max;  // Nm/s
};

namespace panda {

// [docs] control-parameters-joint-panda.csv; identical in [fd] robots/fer/joint_limits.yaml and in
// [lf-0.9.2] rate_limiting.h (there minus kLimitEps).
inline constexpr JointLimits kJointLimits{
    .q_min = {-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973},
    .q_max = {2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973},
    .dq_max = {2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100},
    .ddq_max = {15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0},
    .dddq_max = {7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0},
    .tau_max = {87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0},
    .dtau_max = {1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0},
};

// [lf-0.9.2] franka::kTolNumberPacketsLost: velocity limits leave room for three lost packets.
inline constexpr double kTolNumberPacketsLost = 3.0;

}  // namespace panda

namespace fr3 {

// [docs] control-parameters-joint-fr3.csv; identical in [fd] robots/fr3/joint_limits.yaml.
// q̇ here is the position-independent maximum; the real bound depends on q (see below).
inline constexpr JointLimits kJointLimits{
    .q_min = {-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159},
    .q_max = {2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159},
    .dq_max = {2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26},
    .ddq_max = {10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0},
    .dddq_max = {5000.0, 5000.0, 5000.0, 5000.0, 5000.0, 5000.0, 5000.0},
    .tau_max = {87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0},
    .dtau_max = {1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0},
};

// [docs] control-parameters-joint-fr3-rectangular.csv: position-independent ("rectangular") limits
// the docs suggest for planners; they are the franka_ros rate limiter's and URDF's defaults.
inline constexpr JointLimits kRectangularJointLimits{
    .q_min = {-2.3093, -1.5133, -2.4937, -2.7478, -2.4800, 0.8521, -2.6895},
    .q_max = {2.3093, 1.5133, 2.4937, -0.4461, 2.4800, 4.2094, 2.6895},
    .dq_max = {2.0, 1.0, 1.5, 1.25, 3.0, 1.5, 3.0},
    .ddq_max = {10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0},
    .dddq_max = {5000.0, 5000.0, 5000.0, 5000.0, 5000.0, 5000.0, 5000.0},
    .tau_max = {87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0},
    .dtau_max = {1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0},
};

// [lf-0.15] franka::kTolNumberPacketsLost: "For FR3 there are no expected package loses".
inline constexpr double kTolNumberPacketsLost = 0.0;

// Position-dependent velocity limits, [docs] "Limits for Franka Research 3" as implemented by
// [lf-0.15] computeUpperLimitsJointVelocity / computeLowerLimitsJointVelocity:
//   upper_i(q) = min(v_i, max(0, −c_i + sqrt(max(0, k_i·(b_i − q_i)))))
//   lower_i(q) = max(−v_i, min(0, c_i − sqrt(max(0, k_i·(b'_i + q_i)))))
// (without libfranka's tolerance; joint_velocity_upper()/lower() below subtract it).
struct VelocityCurve {
    double v_cap;     // rad/s, the plateau (= kJointLimits.dq_max)
    double offset;    // c_i, rad/s
    double gain;      // k_i, rad/s²
    double q_upper;   // b_i: the upper bound reaches zero velocity just below here, rad
    double q_lower;   // −b'_i: the lower bound reaches zero velocity just above here, rad
};
inline constexpr std::array<VelocityCurve, kNumJoints> kVelocityCurves{{
    {2.62, 0.30, 12.0, 2.75010, -2.750100},
    {2.62, 0.20, 5.17, 1.79180, -1.791800},
    {2.62, 0.20, 7.00, 2.90650, -2.906500},
    {2.62, 0.30, 8.00, -0.1458, -3.048100},
    {5.26, 0.35, 34.0, 2.81010, -2.810100},
    {4.18, 0.35, 11.0, 4.52050, 0.54092},
    {5.26, 0.35, 34.0, 3.01960, -3.019600},
}};

inline double velocity_upper_curve(std::size_t joint, double q) {
    const VelocityCurve& c = kVelocityCurves[joint];
    return std::min(c.v_cap, std::max(0.0, -c.offset + std::sqrt(std::max(0.0, c.gain * (c.q_upper - q)))));
}
inline double velocity_lower_curve(std::size_t joint, double q) {
    const VelocityCurve& c = kVelocityCurves[joint];
    return std::max(-c.v_cap, std::min(0.0, c.offset - std::sqrt(std::max(0.0, c.gain * (q - c.q_lower)))));
}

}  // namespace fr3

inline const JointLimits& joint_limits(RobotModel model) {
    return model == RobotModel::kFr3 ? fr3::kJointLimits : panda::kJointLimits;
}
inline double tol_number_packets_lost(RobotModel model) {
    return model == RobotModel::kFr3 ? fr3::kTolNumberPacketsLost : panda::kTolNumberPacketsLost;
}

// libfranka's velocity tolerance per joint: kLimitEps + kTolNumberPacketsLost·kDeltaT·q̈_max, with
// q̈_max already reduced by kLimitEps ([lf-0.9.2] kMaxJointVelocity, [lf-0.15]
// kJointVelocityLimitsTolerance).
inline double joint_velocity_tolerance(RobotModel model, std::size_t joint) {
    return kLimitEps + tol_number_packets_lost(model) * kDeltaT * (joint_limits(model).ddq_max[joint] - kLimitEps);
}

// The limits to command within: the documented ones less libfranka's margins. Positions shrink by
// kLimitEps on both sides (svla's choice; libfranka has no position margin). For the FR3 dq_max is the
// plateau only; use joint_velocity_upper()/lower() for the position-dependent bound.
inline JointLimits command_joint_limits(RobotModel model) {
    JointLimits l = joint_limits(model);
    for (std::size_t i = 0; i < kNumJoints; ++i) {
        l.q_min[i] += kLimitEps;
        l.q_max[i] -= kLimitEps;
        l.dq_max[i] -= joint_velocity_tolerance(model, i);
        l.ddq_max[i] -= kLimitEps;
        l.dddq_max[i] -= kLimitEps;
        l.dtau_max[i] -= kLimitEps;
    }
    return l;
}

// Highest and lowest joint velocity a command may have at position q, with libfranka's tolerance:
// on the Panda ±(q̇_max − tolerance); on the FR3 [lf-0.15] computeUpper/LowerLimitsJointVelocity.
// Near a position limit the FR3's upper bound is negative: the joint must already be moving away.
inline double joint_velocity_upper(RobotModel model, std::size_t joint, double q) {
    const double tol = joint_velocity_tolerance(model, joint);
    if (model == RobotModel::kFr3) return fr3::velocity_upper_curve(joint, q) - tol;
    return panda::kJointLimits.dq_max[joint] - tol;
}
inline double joint_velocity_lower(RobotModel model, std::size_t joint, double q) {
    const double tol = joint_velocity_tolerance(model, joint);
    if (model == RobotModel::kFr3) return fr3::velocity_lower_curve(joint, q) + tol;
    return -panda::kJointLimits.dq_max[joint] + tol;
}
inline JointVector joint_velocity_upper(RobotModel model, const JointVector& q) {
    JointVector v{};
    for (std::size_t i = 0; i < kNumJoints; ++i) v[i] = joint_velocity_upper(model, i, q[i]);
    return v;
}
inline JointVector joint_velocity_lower(RobotModel model, const JointVector& q) {
    JointVector v{};
    for (std::size_t i = 0; i < kNumJoints; ++i) v[i] = joint_velocity_lower(model, i, q[i]);
    return v;
}

// Franka Hand (franka_description end_effectors/common/franka_hand.xacro): each finger 0..0.04 m,
// so the opening is 0..0.08 m; finger joint velocity limit 0.2 m/s.
inline constexpr double kHandMaxWidth = 0.08;          // m
inline constexpr double kHandFingerMaxVelocity = 0.2;  // m/s per finger

}  // namespace svla::hal::arm
