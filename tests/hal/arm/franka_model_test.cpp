// Franka kinematics: known poses from Franka's documents, the real-robot sample, the Jacobian against
// finite differences of FK, IK round trips within the limits, errors for bad goals, no allocation.
// (The comparison against Orocos KDL is tests/peers/franka_kdl_test.cpp.)
#include "hal/arm/franka_model.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <random>

#include "tests/support/alloc_counter.h"

namespace svla::hal::arm {
namespace {

const Vector7 kReady = (Vector7() << 0, -M_PI / 4, 0, -3 * M_PI / 4, 0, M_PI / 2, M_PI / 4).finished();

Vector7 random_q(const JointLimits& l, std::mt19937_64& rng, double margin = 0) {
    Vector7 q;
    for (int i = 0; i < 7; ++i)
        q[i] = std::uniform_real_distribution<double>(l.q_min[i] + margin, l.q_max[i] - margin)(rng);
    return q;
}

TEST(FrankaModel, ZeroAndReadyPosesMatchFrankaDocuments) {
    const FrankaModel model;
    LinkFrames frames;
    model.link_frames(Vector7::Zero(), &frames);
    // q = 0: flange at (a7, 0, d1 + d3 + d5 − d_F) (docs/robot-io.md §5).
    EXPECT_NEAR((frames[Frame::kFlange].translation() - Eigen::Vector3d(0.088, 0, 0.926)).norm(), 0, 1e-12);
    model.link_frames(kReady, &frames);
    EXPECT_NEAR((frames[Frame::kFlange].translation() - Eigen::Vector3d(0.306891, 0, 0.590282)).norm(), 0, 1e-6);
    const Eigen::Isometry3d tcp = model.forward(kReady);
    EXPECT_NEAR((tcp.translation() - Eigen::Vector3d(0.306891, 0, 0.486882)).norm(), 0, 1e-6);
    EXPECT_NEAR((tcp.linear() - Eigen::Vector3d(1, -1, -1).asDiagonal().toDenseMatrix()).cwiseAbs().maxCoeff(), 0, 1e-12);
    EXPECT_NEAR((tcp.matrix() - frames[Frame::kEndEffector].matrix()).cwiseAbs().maxCoeff(), 0, 0);
}

// frankaemika/docs source/getting_started.rst, echo_robot_state example output of a real arm with a
// Franka Hand (F_T_EE = RotZ(−45°), z 0.1034): q and the O_T_EE the robot reported (column-major).
TEST(FrankaModel, ReproducesTheRealRobotStateSample) {
    const JointVector q = {0.0167305, -0.762614, -0.0207622, -2.34352, -0.0305686, 1.53975, 0.753872};
    const Pose16 O_T_EE = {0.998578, 0.0328747, -0.0417381, 0, 0.0335224, -0.999317, 0.0149157, 0,
                           -0.04122, -0.016294, -0.999017, 0, 0.305468, -0.00814133, 0.483198, 1};
    const Pose16 F_T_EE = {0.7071, -0.7071, 0, 0, 0.7071, 0.7071, 0, 0, 0, 0, 1, 0, 0, 0, 0.1034, 1};
    const FrankaModel model;
    EXPECT_LT((model.F_T_EE().matrix() - from_pose16(F_T_EE).matrix()).cwiseAbs().maxCoeff(), 1e-4);
    const Eigen::Isometry3d ours = model.forward(to_vector7(q));
    const Eigen::Isometry3d robot = from_pose16(O_T_EE);
    const double dp = (ours.translation() - robot.translation()).norm();
    const double dr = (ours.linear() - robot.linear()).cwiseAbs().maxCoeff();
    std::printf("real-robot sample: |Δp| = %.3g m, max |ΔR| = %.3g\n", dp, dr);
    EXPECT_LT(dp, 1e-5);
    EXPECT_LT(dr, 1e-4);
}

TEST(FrankaModel, JacobianMatchesFiniteDifferencesOfForwardKinematics) {
    const FrankaModel model(RobotModel::kFr3);
    std::mt19937_64 rng(3);
    double worst = 0;
    for (int n = 0; n < 200; ++n) {
        const Vector7 q = random_q(model.limits(), rng);
        const Jacobian J = model.jacobian(q);
        const Eigen::Isometry3d T = model.forward(q);
        constexpr double h = 1e-6;
        for (int i = 0; i < 7; ++i) {
            Vector7 qp = q, qm = q;
            qp[i] += h;
            qm[i] -= h;
            const Eigen::Isometry3d Tp = model.forward(qp), Tm = model.forward(qm);
            Eigen::Matrix<double, 6, 1> col;
            col.head<3>() = (Tp.translation() - Tm.translation()) / (2 * h);
            col.tail<3>() = (pose_error(Tp, T).tail<3>() - pose_error(Tm, T).tail<3>()) / (2 * h);
            worst = std::max(worst, (col - J.col(i)).cwiseAbs().maxCoeff());
        }
    }
    EXPECT_LT(worst, 1e-8);
}

TEST(FrankaModel, Pose16RoundTripIsColumnMajor) {
    const FrankaModel model;
    const Eigen::Isometry3d T = model.forward(kReady);
    const Pose16 m = to_pose16(T);
    EXPECT_DOUBLE_EQ(m[12], T.translation().x());  // libfranka: translation in elements 12..14
    EXPECT_DOUBLE_EQ(m[1], T.linear()(1, 0));
    EXPECT_EQ((from_pose16(m).matrix() - T.matrix()).cwiseAbs().maxCoeff(), 0.0);
}

// Random reachable goals (FK of random q inside the limits) → IK → FK lands on the goal, and the
// solution stays inside the limits. Two seeds: the goal's q disturbed by ±0.2 rad per joint (a
// streamed target near the current state) and the ready pose (a cold start).
TEST(FrankaModel, IkRoundTripsWithinLimits) {
    for (RobotModel rm : {RobotModel::kPanda, RobotModel::kFr3}) {
        const FrankaModel model(rm);
        std::mt19937_64 rng(rm == RobotModel::kPanda ? 11 : 12);
        constexpr int kGoals = 1000;
        int near_ok = 0, cold_ok = 0, iterations = 0;
        double worst_p = 0, worst_r = 0, seconds = 0;
        const IkOptions options;
        for (int n = 0; n < kGoals; ++n) {
            const Vector7 q_goal = random_q(model.limits(), rng, options.limit_margin);
            const Eigen::Isometry3d goal = model.forward(q_goal);
            Vector7 seed = q_goal;
            for (int i = 0; i < 7; ++i) seed[i] += std::uniform_real_distribution<double>(-0.2, 0.2)(rng);
            const auto t0 = std::chrono::steady_clock::now();
            auto sol = model.inverse(goal, seed, options);
            seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            for (auto* s : {&sol}) {
                if (!s->ok()) {
                    EXPECT_EQ(s->error().code(), ErrorCode::kNotFound);
                    continue;
                }
                ++near_ok;
                iterations += (*s)->iterations;
                EXPECT_TRUE(model.within_position_limits((*s)->q, options.limit_margin * 0.999));
                const auto e = pose_error(goal, model.forward((*s)->q));
                worst_p = std::max(worst_p, e.head<3>().norm());
                worst_r = std::max(worst_r, e.tail<3>().norm());
            }
            auto cold = model.inverse(goal, kReady, options);
            if (cold.ok()) {
                ++cold_ok;
                EXPECT_TRUE(model.within_position_limits(cold->q, options.limit_margin * 0.999));
                EXPECT_LE(pose_error(goal, model.forward(cold->q)).head<3>().norm(), options.position_tolerance);
            }
        }
        std::printf("%s IK: near seed %d/%d converged (mean %.1f iterations, %.1f us per solve), cold seed %d/%d; "
                    "worst error %.3g m, %.3g rad\n",
                    robot_model_name(rm), near_ok, kGoals, double(iterations) / near_ok, seconds / kGoals * 1e6, cold_ok,
                    kGoals, worst_p, worst_r);
        EXPECT_GE(near_ok, kGoals * 97 / 100);
        EXPECT_GE(cold_ok, kGoals / 2);
        EXPECT_LE(worst_p, options.position_tolerance);
        EXPECT_LE(worst_r, options.rotation_tolerance);
    }
}

TEST(FrankaModel, IkRefusesBadGoalsWithClearErrors) {
    const FrankaModel model;
    Eigen::Isometry3d goal = model.forward(kReady);
    goal.translation() = Eigen::Vector3d(2.0, 0.0, 0.5);  // 2 m away: beyond the ~0.855 m reach
    auto far = model.inverse(goal, kReady);
    ASSERT_FALSE(far.ok());
    EXPECT_EQ(far.error().code(), ErrorCode::kNotFound);
    EXPECT_NE(std::string(far.message()).find("position error"), std::string::npos) << far.message();

    Eigen::Isometry3d nan_goal = model.forward(kReady);
    nan_goal.translation().x() = std::nan("");
    EXPECT_EQ(model.inverse(nan_goal, kReady).error().code(), ErrorCode::kInvalidArgument);

    Eigen::Isometry3d skew = model.forward(kReady);
    skew.linear()(0, 1) += 0.1;
    EXPECT_EQ(model.inverse(skew, kReady).error().code(), ErrorCode::kInvalidArgument);

    Vector7 bad_seed = kReady;
    bad_seed[3] = std::numeric_limits<double>::infinity();
    EXPECT_EQ(model.inverse(model.forward(kReady), bad_seed).error().code(), ErrorCode::kInvalidArgument);
}

TEST(FrankaModel, IkKeepsAJointOutOfItsLimitEvenWhenTheSeedIsBeyondIt) {
    const FrankaModel model;
    Vector7 q_goal = kReady;
    q_goal[3] = model.limits().q_max[3] - 0.01;  // elbow near its upper limit (−0.0698)
    Vector7 seed = q_goal;
    seed[3] = 0.5;  // outside the limits
    auto sol = model.inverse(model.forward(q_goal), seed);
    ASSERT_TRUE(sol.ok()) << sol.message();
    EXPECT_TRUE(model.within_position_limits(sol->q, kLimitEps * 0.999));
}

TEST(FrankaModel, KinematicsDoNotAllocate) {
    const FrankaModel model;
    const Eigen::Isometry3d goal = model.forward(kReady);
    Vector7 seed = kReady;
    seed.array() += 0.1;
    test::AllocCounter counter;
    LinkFrames frames;
    model.link_frames(seed, &frames);
    const Jacobian J = model.jacobian(seed);
    auto sol = model.inverse(goal, seed);
    EXPECT_EQ(counter.count(), 0);
    EXPECT_TRUE(sol.ok());
    EXPECT_TRUE(J.allFinite());
}

// The limits against their sources' arithmetic.
TEST(FrankaLimits, CommandLimitsCarryLibfrankaMargins) {
    const JointLimits panda = command_joint_limits(RobotModel::kPanda);
    // libfranka 0.9.2 kMaxJointVelocity[0] = 2.1750 − kLimitEps − 3·kDeltaT·(15 − kLimitEps).
    EXPECT_DOUBLE_EQ(panda.dq_max[0], 2.1750 - 1e-3 - 3.0 * 1e-3 * (15.0 - 1e-3));
    EXPECT_DOUBLE_EQ(panda.ddq_max[1], 7.5 - 1e-3);
    EXPECT_DOUBLE_EQ(panda.dddq_max[6], 10000.0 - 1e-3);
    const JointLimits fr3 = command_joint_limits(RobotModel::kFr3);
    EXPECT_DOUBLE_EQ(fr3.dq_max[4], 5.26 - 1e-3);  // no packet-loss margin on the FR3
    EXPECT_DOUBLE_EQ(fr3.q_max[5], 4.5169 - 1e-3);
}

TEST(FrankaLimits, Fr3VelocityLimitsDependOnPosition) {
    // Mid-range: the plateau less the tolerance; at the upper position limit the upper bound is ≤ 0.
    EXPECT_DOUBLE_EQ(joint_velocity_upper(RobotModel::kFr3, 0, 0.0), 2.62 - 1e-3);
    EXPECT_DOUBLE_EQ(joint_velocity_lower(RobotModel::kFr3, 0, 0.0), -2.62 + 1e-3);
    EXPECT_LE(joint_velocity_upper(RobotModel::kFr3, 0, fr3::kJointLimits.q_max[0]), 0.0);
    EXPECT_GE(joint_velocity_lower(RobotModel::kFr3, 0, fr3::kJointLimits.q_min[0]), 0.0);
    // libfranka 0.15 joint 1 at q = 2.5: −0.30 + sqrt(12·(2.7501 − 2.5)) − 0.001.
    EXPECT_DOUBLE_EQ(joint_velocity_upper(RobotModel::kFr3, 0, 2.5), -0.30 + std::sqrt(12.0 * (2.75010 - 2.5)) - 1e-3);
    // Joint 6's lower curve is centred on +0.54092 (its range is 0.5445..4.5169).
    EXPECT_DOUBLE_EQ(joint_velocity_lower(RobotModel::kFr3, 5, 1.0), 0.35 - std::sqrt(11.0 * (1.0 - 0.54092)) + 1e-3);
    // The Panda's are constant.
    EXPECT_DOUBLE_EQ(joint_velocity_upper(RobotModel::kPanda, 4, 2.89), command_joint_limits(RobotModel::kPanda).dq_max[4]);
}

}  // namespace
}  // namespace svla::hal::arm
