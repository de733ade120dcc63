// The action adapter on its own (firmware/action_adapter.h): a 7-D model action becomes an end-effector
// target — translation and rotation deltas scaled by the convention, in the base or the tool frame,
// clamped in length, angle and to the workspace box — and a gripper width from the convention's
// encoding. Checked against poses composed by hand (Eigen AngleAxis products), not the adapter's code.
#include "firmware/action_adapter.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace svla::firmware {
namespace {

WorkspaceBox box() {
    WorkspaceBox b;
    b.min = Eigen::Vector3d(0.2, -0.3, 0.1);
    b.max = Eigen::Vector3d(0.7, 0.3, 0.7);
    return b;
}

Eigen::Isometry3d start_pose() {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();  // pointing down
    T.translation() = Eigen::Vector3d(0.4, 0.0, 0.4);
    return T;
}

ActionConvention preset(const char* name) {
    ActionConvention c;
    EXPECT_TRUE(action_convention_preset(name, &c));
    return c;
}

TEST(ActionAdapter, RpyIsExtrinsicXyz) {
    const double r = 0.3, p = -0.2, y = 0.7;
    const Eigen::Matrix3d expected = Eigen::AngleAxisd(y, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                                     Eigen::AngleAxisd(p, Eigen::Vector3d::UnitY()).toRotationMatrix() *
                                     Eigen::AngleAxisd(r, Eigen::Vector3d::UnitX()).toRotationMatrix();
    EXPECT_TRUE(rpy_matrix(r, p, y).isApprox(expected, 1e-12));
}

TEST(ActionAdapter, BridgeDeltasInTheBaseFrame) {
    ActionAdapter a(preset("bridge"), box(), 0.05, 0.35, 0.08);
    const float act[kActionDims] = {0.01f, -0.02f, 0.005f, 0.1f, 0.0f, -0.2f, 0.5f};
    AdaptedAction out;
    ASSERT_TRUE(a.apply(start_pose(), act, &out).ok());
    const Eigen::Vector3d d(0.01f, -0.02f, 0.005f);
    EXPECT_TRUE(out.target.translation().isApprox(start_pose().translation() + d, 1e-9));
    const Eigen::Matrix3d R = rpy_matrix(0.1f, 0.0, -0.2f) * start_pose().linear();
    EXPECT_TRUE(out.target.linear().isApprox(R, 1e-6));
    EXPECT_NEAR(out.gripper_width, 0.5 * 0.08, 1e-9);  // open fraction
    EXPECT_EQ(a.stats().clamped_translation + a.stats().clamped_rotation + a.stats().clamped_workspace, 0);
}

TEST(ActionAdapter, LiberoScalesAxisAngleAndCloseSign) {
    ActionAdapter a(preset("libero"), box(), 0.05, 0.6, 0.08);
    const float act[kActionDims] = {0.5f, 0.0f, 0.0f, 0.0f, 0.0f, 1.0f, 1.0f};
    AdaptedAction out;
    ASSERT_TRUE(a.apply(start_pose(), act, &out).ok());
    EXPECT_NEAR(out.target.translation().x(), 0.4 + 0.5 * 0.05, 1e-9);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()).toRotationMatrix() * start_pose().linear();
    EXPECT_TRUE(out.target.linear().isApprox(R, 1e-6));
    EXPECT_EQ(out.gripper_width, 0.0);  // +1 closes
    const float open[kActionDims] = {0, 0, 0, 0, 0, 0, -1.0f};
    ASSERT_TRUE(a.apply(start_pose(), open, &out).ok());
    EXPECT_EQ(out.gripper_width, 0.08);
}

TEST(ActionAdapter, ToolFrameDeltasTurnWithTheHand) {
    ActionConvention c = preset("bridge");
    c.frame = DeltaFrame::kTool;
    ActionAdapter a(c, box(), 0.05, 0.35, 0.08);
    const float act[kActionDims] = {0.0f, 0.0f, 0.02f, 0, 0, 0, 1};
    AdaptedAction out;
    ASSERT_TRUE(a.apply(start_pose(), act, &out).ok());
    // The hand points down: +z of the tool is −z of the base.
    EXPECT_NEAR(out.target.translation().z(), 0.4 - 0.02, 1e-9);
}

TEST(ActionAdapter, ClampsLengthAngleAndTheBox) {
    ActionAdapter a(preset("bridge"), box(), 0.05, 0.35, 0.08);
    AdaptedAction out;
    const float far[kActionDims] = {3.0f, 4.0f, 0.0f, 0, 0, 0, 1};  // 5 m: shortened to 5 cm, direction kept
    ASSERT_TRUE(a.apply(start_pose(), far, &out).ok());
    const Eigen::Vector3d d = out.target.translation() - start_pose().translation();
    EXPECT_NEAR(d.norm(), 0.05, 1e-9);
    EXPECT_NEAR(d.x() / d.y(), 0.75, 1e-9);
    EXPECT_EQ(a.stats().clamped_translation, 1);

    const float spin[kActionDims] = {0, 0, 0, 0, 0, 3.0f, 1};  // 3 rad of yaw: limited to 0.35 rad
    ASSERT_TRUE(a.apply(start_pose(), spin, &out).ok());
    const Eigen::AngleAxisd turned(out.target.linear() * start_pose().linear().transpose());
    EXPECT_NEAR(turned.angle(), 0.35, 1e-6);
    EXPECT_EQ(a.stats().clamped_rotation, 1);

    Eigen::Isometry3d at_wall = start_pose();
    at_wall.translation().z() = 0.11;
    const float down[kActionDims] = {0, 0, -0.04f, 0, 0, 0, 1};
    ASSERT_TRUE(a.apply(at_wall, down, &out).ok());
    EXPECT_NEAR(out.target.translation().z(), 0.1, 1e-12);
    EXPECT_EQ(a.stats().clamped_workspace, 1);
}

TEST(ActionAdapter, RefusesNonFiniteAndClampsTheGripper) {
    ActionAdapter a(preset("bridge"), box(), 0.05, 0.35, 0.08);
    AdaptedAction out;
    float bad[kActionDims] = {0, 0, 0, 0, 0, 0, 1};
    bad[4] = std::numeric_limits<float>::quiet_NaN();
    EXPECT_EQ(a.apply(start_pose(), bad, &out).code(), ErrorCode::kInvalidArgument);
    bad[4] = std::numeric_limits<float>::infinity();
    EXPECT_EQ(a.apply(start_pose(), bad, &out).code(), ErrorCode::kInvalidArgument);
    EXPECT_EQ(a.stats().refused_nonfinite, 2);
    const float huge[kActionDims] = {0, 0, 0, 0, 0, 0, 1e9f};
    ASSERT_TRUE(a.apply(start_pose(), huge, &out).ok());
    EXPECT_EQ(out.gripper_width, 0.08);
    EXPECT_EQ(a.stats().clamped_gripper, 1);
}

}  // namespace
}  // namespace svla::firmware
