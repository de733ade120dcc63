// svla executive — action adapter. See action_adapter.h.
#include "firmware/action_adapter.h"

#include <cmath>

namespace svla::firmware {

Eigen::Matrix3d rpy_matrix(double roll, double pitch, double yaw) {
    return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
            Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
        .toRotationMatrix();
}

ActionAdapter::ActionAdapter(const ActionConvention& convention, const WorkspaceBox& box, double max_translation,
                             double max_rotation, double gripper_max_width)
    : convention_(convention),
      box_(box),
      max_translation_(max_translation),
      max_rotation_(max_rotation),
      gripper_max_width_(gripper_max_width) {}

Status ActionAdapter::apply(const Eigen::Isometry3d& from, const float (&a)[kActionDims], AdaptedAction* out) {
    for (int d = 0; d < kActionDims; ++d) {
        if (!std::isfinite(a[d])) {
            ++stats_.refused_nonfinite;
            return Error::make(ErrorCode::kInvalidArgument, "action refused: dimension %d is %g", d, static_cast<double>(a[d]));
        }
    }
    ++stats_.actions;
    // Translation: scaled, then shortened to max_translation (direction kept).
    Eigen::Vector3d d(a[0], a[1], a[2]);
    d *= convention_.translation_scale;
    const double length = d.norm();
    if (length > max_translation_) {
        d *= max_translation_ / length;
        ++stats_.clamped_translation;
    }
    // Rotation: the delta as a rotation matrix, its angle limited to max_rotation.
    const Eigen::Vector3d r = Eigen::Vector3d(a[3], a[4], a[5]) * convention_.rotation_scale;
    Eigen::Matrix3d dR = convention_.rotation == RotationDelta::kRpy
                             ? rpy_matrix(r[0], r[1], r[2])
                             : (r.norm() > 0 ? Eigen::AngleAxisd(r.norm(), r / r.norm()).toRotationMatrix()
                                             : Eigen::Matrix3d::Identity());
    Eigen::AngleAxisd aa(dR);
    if (aa.angle() > max_rotation_) {
        aa.angle() = max_rotation_;
        dR = aa.toRotationMatrix();
        ++stats_.clamped_rotation;
    }
    const Eigen::Matrix3d R = from.linear();
    Eigen::Vector3d p;
    Eigen::Matrix3d R_new;
    if (convention_.frame == DeltaFrame::kBase) {
        p = from.translation() + d;
        R_new = dR * R;
    } else {
        p = from.translation() + R * d;
        R_new = R * dR;
    }
    // Re-orthonormalise: deltas chain over a long run and rounding would accumulate.
    const Eigen::Quaterniond q(R_new);
    R_new = q.normalized().toRotationMatrix();
    if (!box_.contains(p)) {
        p = box_.clamp(p);
        ++stats_.clamped_workspace;
    }
    out->target = Eigen::Isometry3d::Identity();
    out->target.linear() = R_new;
    out->target.translation() = p;
    const double g = a[kActionDims - 1];
    if (convention_.gripper == GripperEncoding::kOpenFraction) {
        // Bridge commands are in [0, 1]; the policy's gripper rule may give ±1 (+1 open).
        if (g < -1.0 || g > 1.0) ++stats_.clamped_gripper;
        out->gripper_width = std::clamp(g, 0.0, 1.0) * gripper_max_width_;
    } else {
        if (g < -1.0 || g > 1.0) ++stats_.clamped_gripper;
        out->gripper_width = g > 0 ? 0.0 : gripper_max_width_;
    }
    return Status();
}

}  // namespace svla::firmware
