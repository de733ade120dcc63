// Franka kinematics against Orocos KDL (an independent implementation): forward kinematics of every
// link frame and the Jacobian at 1000+ random configurations inside the joint limits, for the Panda
// and the FR3, and KDL's own IK solution checked by svla's FK.
//
// The KDL chain is built as docs/robot-io.md §5 describes: a KDL Segment applies its joint at the segment
// root and then its tip frame, so the constant part of each Craig link is shifted by one segment.
#include <gtest/gtest.h>

#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainiksolverpos_lma.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/frames.hpp>
#include <kdl/jacobian.hpp>
#include <kdl/jntarray.hpp>
#include <cmath>
#include <cstdio>
#include <random>

#include "hal/arm/franka_model.h"

namespace svla::hal::arm {
namespace {

KDL::Chain franka_chain_kdl() {
    KDL::Chain chain;
    // Segment 0: the constant part of link 1 (a₀, α₀) — the identity for the Franka.
    chain.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::None),
                                  KDL::Frame::DH_Craig1989(kDhTable[0].a, kDhTable[0].alpha, 0.0, 0.0)));
    for (int i = 0; i < 7; ++i) {
        // Joint i+1 at the root, then TransZ(d_{i+1}) and the next row's RotX(α)·TransX(a).
        const DhRow& next = kDhTable[i + 1];
        chain.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::RotZ),
                                      KDL::Frame(KDL::Vector(0, 0, kDhTable[i].d)) *
                                          KDL::Frame::DH_Craig1989(next.a, next.alpha, 0.0, 0.0)));
    }
    chain.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::None), KDL::Frame(KDL::Vector(0, 0, kDhTable[7].d))));
    chain.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::None),
                                  KDL::Frame(KDL::Rotation::RotZ(kHandRotationZ), KDL::Vector(0, 0, kHandTcpOffset))));
    return chain;
}

Eigen::Isometry3d from_kdl(const KDL::Frame& f) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) T.linear()(r, c) = f.M(r, c);
        T.translation()[r] = f.p[r];
    }
    return T;
}

Vector7 random_q(const JointLimits& l, std::mt19937_64& rng) {
    Vector7 q;
    for (int i = 0; i < 7; ++i) q[i] = std::uniform_real_distribution<double>(l.q_min[i], l.q_max[i])(rng);
    return q;
}

double frame_distance(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
    return std::max((a.translation() - b.translation()).norm(), (a.linear() - b.linear()).cwiseAbs().maxCoeff());
}

class FrankaVsKdl : public ::testing::TestWithParam<RobotModel> {};

TEST_P(FrankaVsKdl, ForwardKinematicsOfEveryFrameAndJacobianMatch) {
    const FrankaModel model(GetParam());
    const KDL::Chain chain = franka_chain_kdl();
    ASSERT_EQ(chain.getNrOfJoints(), 7u);
    KDL::ChainFkSolverPos_recursive fk(chain);
    KDL::ChainJntToJacSolver jac_solver(chain);
    std::mt19937_64 rng(GetParam() == RobotModel::kPanda ? 1 : 2);
    constexpr int kConfigurations = 1000;
    double worst_pos = 0, worst_rot = 0, worst_frame = 0, worst_jac = 0;
    for (int n = 0; n < kConfigurations; ++n) {
        const Vector7 q = random_q(model.limits(), rng);
        KDL::JntArray qk(7);
        for (int i = 0; i < 7; ++i) qk(i) = q[i];

        KDL::Frame ee;
        ASSERT_GE(fk.JntToCart(qk, ee), 0);
        const Eigen::Isometry3d ours = model.forward(q);
        const Eigen::Isometry3d theirs = from_kdl(ee);
        worst_pos = std::max(worst_pos, (ours.translation() - theirs.translation()).norm());
        worst_rot = std::max(worst_rot, (ours.linear() - theirs.linear()).cwiseAbs().maxCoeff());

        // Every link frame: svla frame i (joint i, Craig) is the root of KDL segment i+1 = tip of segment i.
        LinkFrames frames;
        model.link_frames(q, &frames);
        for (int i = 1; i <= 7; ++i) {
            KDL::Frame f;
            ASSERT_GE(fk.JntToCart(qk, f, i), 0);
            // The tip of KDL's first i segments is frame i without joint i's RotZ(q_i)·TransZ(d_i).
            const Eigen::Isometry3d kdl_frame = from_kdl(f) * Eigen::AngleAxisd(q[i - 1], Eigen::Vector3d::UnitZ()) *
                                                Eigen::Translation3d(0, 0, kDhTable[i - 1].d);
            worst_frame = std::max(worst_frame, frame_distance(frames.O_T[i], kdl_frame));
        }
        KDL::Frame flange;
        ASSERT_GE(fk.JntToCart(qk, flange, 9), 0);
        worst_frame = std::max(worst_frame, frame_distance(frames[Frame::kFlange], from_kdl(flange)));
        worst_frame = std::max(worst_frame, frame_distance(frames[Frame::kEndEffector], theirs));

        KDL::Jacobian jk(7);
        ASSERT_GE(jac_solver.JntToJac(qk, jk), 0);
        const Jacobian J = model.jacobian(q);
        for (int r = 0; r < 6; ++r)
            for (int c = 0; c < 7; ++c) worst_jac = std::max(worst_jac, std::abs(J(r, c) - jk(r, c)));
    }
    std::printf("%s vs KDL over %d random q: FK position %.3g m, rotation %.3g, link frames %.3g, Jacobian %.3g\n",
                robot_model_name(GetParam()), kConfigurations, worst_pos, worst_rot, worst_frame, worst_jac);
    EXPECT_LT(worst_pos, 1e-12);
    EXPECT_LT(worst_rot, 1e-12);
    EXPECT_LT(worst_frame, 1e-12);
    EXPECT_LT(worst_jac, 1e-12);
}

// KDL's LMA solver finds its own solution; svla's FK must put the hand where KDL meant it to be,
// and svla's IK must reach the same goal (the two solutions may differ by null-space motion).
TEST_P(FrankaVsKdl, KdlIkSolutionsAgreeWithOurForwardKinematicsAndOurIkReachesTheSameGoals) {
    const FrankaModel model(GetParam());
    const KDL::Chain chain = franka_chain_kdl();
    Eigen::Matrix<double, 6, 1> weights = Eigen::Matrix<double, 6, 1>::Ones();
    KDL::ChainIkSolverPos_LMA lma(chain, weights, 1e-10, 1000);
    KDL::ChainFkSolverPos_recursive fk(chain);
    std::mt19937_64 rng(7);
    int kdl_ok = 0, ours_ok = 0;
    constexpr int kGoals = 100;
    for (int n = 0; n < kGoals; ++n) {
        const Vector7 q_goal = random_q(model.limits(), rng);
        KDL::JntArray qk(7), seed(7), out(7);
        Vector7 seed_e;
        for (int i = 0; i < 7; ++i) {
            qk(i) = q_goal[i];
            seed_e[i] = q_goal[i] + std::uniform_real_distribution<double>(-0.2, 0.2)(rng);
            seed(i) = seed_e[i];
        }
        KDL::Frame goal;
        ASSERT_GE(fk.JntToCart(qk, goal), 0);
        if (lma.CartToJnt(seed, goal, out) == 0) {
            ++kdl_ok;
            Vector7 q_kdl;
            for (int i = 0; i < 7; ++i) q_kdl[i] = out(i);
            EXPECT_LT(frame_distance(model.forward(q_kdl), from_kdl(goal)), 1e-6);  // LMA stops at its own eps
        }
        auto sol = model.inverse(from_kdl(goal), seed_e);
        if (sol.ok()) {
            ++ours_ok;
            EXPECT_LT(frame_distance(model.forward(sol->q), from_kdl(goal)), 1e-5);
        }
    }
    std::printf("%s: KDL LMA converged %d/%d, svla IK %d/%d (seed = goal q ± 0.2 rad)\n", robot_model_name(GetParam()),
                kdl_ok, kGoals, ours_ok, kGoals);
    EXPECT_GE(kdl_ok, kGoals * 9 / 10);
    EXPECT_GE(ours_ok, kGoals * 95 / 100);
}

INSTANTIATE_TEST_SUITE_P(Arms, FrankaVsKdl, ::testing::Values(RobotModel::kPanda, RobotModel::kFr3),
                         [](const auto& info) { return std::string(robot_model_name(info.param)); });

}  // namespace
}  // namespace svla::hal::arm
