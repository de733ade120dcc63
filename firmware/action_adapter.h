// svla executive — the action adapter: a model's 7-D action → an end-effector target pose and a
// gripper opening, in the model's convention (config.h ActionConvention: Bridge or LIBERO, or the
// model image's own).
//
//   translation  p' = p + s_t·(a0, a1, a2)               (base frame; tool frame: p + R·d)
//   rotation     R' = ΔR·R, ΔR = Rz(yaw)·Ry(pitch)·Rx(roll) of s_r·(a3, a4, a5)   (rpy, base frame)
//                 or ΔR = exp([s_r·(a3, a4, a5)]×)                                 (axis-angle)
//                 (tool frame: R' = R·ΔR)
//   gripper      open_fraction: width = clamp(a6, 0, 1)·max_width; close_sign: a6 > 0 → 0, else max_width
//
// Deltas apply to the previous target pose, so the k actions of a chunk chain open-loop as the models
// were trained (each recorded delta is relative to the pose the previous one reached). The adapter is
// the first line of the safety filter: a non-finite action is refused, a translation longer than
// max_translation or a rotation larger than max_rotation is scaled down, and the target position is
// clamped into the workspace box — each counted. No allocation.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <cstdint>

#include "firmware/config.h"
#include "firmware/policy_backend.h"

namespace svla::firmware {

struct WorkspaceBox {
    Eigen::Vector3d min{0.25, -0.35, 0.05};
    Eigen::Vector3d max{0.75, 0.35, 0.70};

    bool contains(const Eigen::Vector3d& p) const {
        return (p.array() >= min.array()).all() && (p.array() <= max.array()).all();
    }
    // Distance from p to the nearest face (negative outside).
    double depth(const Eigen::Vector3d& p) const {
        return std::min((p - min).minCoeff(), (max - p).minCoeff());
    }
    Eigen::Vector3d clamp(const Eigen::Vector3d& p) const { return p.cwiseMax(min).cwiseMin(max); }
};

struct AdapterStats {
    std::int64_t actions = 0;
    std::int64_t refused_nonfinite = 0;
    std::int64_t clamped_translation = 0;
    std::int64_t clamped_rotation = 0;
    std::int64_t clamped_workspace = 0;
    std::int64_t clamped_gripper = 0;  // gripper commands outside their encoding's range
};

struct AdaptedAction {
    Eigen::Isometry3d target = Eigen::Isometry3d::Identity();
    double gripper_width = 0;
};

class ActionAdapter {
public:
    ActionAdapter() = default;
    ActionAdapter(const ActionConvention& convention, const WorkspaceBox& box, double max_translation, double max_rotation,
                  double gripper_max_width);

    // The target after action `a` from pose `from`. kInvalidArgument for a non-finite action (nothing
    // is produced); clamps are applied silently and counted.
    Status apply(const Eigen::Isometry3d& from, const float (&a)[kActionDims], AdaptedAction* out);

    const ActionConvention& convention() const { return convention_; }
    const WorkspaceBox& box() const { return box_; }
    const AdapterStats& stats() const { return stats_; }

private:
    ActionConvention convention_;
    WorkspaceBox box_;
    double max_translation_ = 0.05;
    double max_rotation_ = 0.35;
    double gripper_max_width_ = 0.08;
    AdapterStats stats_;
};

// Rz(yaw)·Ry(pitch)·Rx(roll): the extrinsic x-y-z (roll-pitch-yaw) rotation of the Bridge/WidowX data.
Eigen::Matrix3d rpy_matrix(double roll, double pitch, double yaw);

}  // namespace svla::firmware
