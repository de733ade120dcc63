// svla HAL — Franka kinematics. See franka_model.h for the conventions.
#include "hal/arm/franka_model.h"

#include <algorithm>
#include <cmath>

namespace svla::hal::arm {
namespace {

// ⁱ⁻¹Tᵢ = RotX(α)·TransX(a)·RotZ(θ)·TransZ(d), written out (Craig 1989, eq. 3.6).
Eigen::Isometry3d craig_link(const DhRow& row, double theta) {
    const double ct = std::cos(theta), st = std::sin(theta);
    const double ca = std::cos(row.alpha), sa = std::sin(row.alpha);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() << ct, -st, 0.0,
                  st * ca, ct * ca, -sa,
                  st * sa, ct * sa, ca;
    T.translation() << row.a, -sa * row.d, ca * row.d;
    return T;
}

bool all_finite(const Vector7& q) { return q.allFinite(); }

}  // namespace

Eigen::Isometry3d franka_hand_tcp() {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(kHandRotationZ, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T.translation() = Eigen::Vector3d(0.0, 0.0, kHandTcpOffset);
    return T;
}

FrankaModel::FrankaModel(RobotModel model) : FrankaModel(model, franka_hand_tcp()) {}

FrankaModel::FrankaModel(RobotModel model, const Eigen::Isometry3d& F_T_EE)
    : model_(model), limits_(joint_limits(model)), F_T_EE_(F_T_EE) {}

void FrankaModel::link_frames(const Vector7& q, LinkFrames* frames) const {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    frames->O_T[0] = T;
    for (int i = 0; i < 7; ++i) {
        T = T * craig_link(kDhTable[i], q[i]);
        frames->O_T[i + 1] = T;
    }
    T = T * craig_link(kDhTable[7], 0.0);
    frames->O_T[static_cast<int>(Frame::kFlange)] = T;
    frames->O_T[static_cast<int>(Frame::kEndEffector)] = T * F_T_EE_;
}

Eigen::Isometry3d FrankaModel::forward(const Vector7& q) const {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (int i = 0; i < 7; ++i) T = T * craig_link(kDhTable[i], q[i]);
    return T * craig_link(kDhTable[7], 0.0) * F_T_EE_;
}

Jacobian FrankaModel::jacobian(const Vector7& q) const {
    LinkFrames frames;
    link_frames(q, &frames);
    const Eigen::Vector3d p_ee = frames[Frame::kEndEffector].translation();
    Jacobian J;
    for (int i = 0; i < 7; ++i) {
        const Eigen::Isometry3d& T = frames.O_T[i + 1];
        const Eigen::Vector3d z = T.linear().col(2);  // joint i+1 turns about its frame's z axis
        J.block<3, 1>(0, i) = z.cross(p_ee - T.translation());
        J.block<3, 1>(3, i) = z;
    }
    return J;
}

bool FrankaModel::within_position_limits(const Vector7& q, double margin) const {
    for (int i = 0; i < 7; ++i) {
        if (!(q[i] >= limits_.q_min[i] + margin && q[i] <= limits_.q_max[i] - margin)) return false;
    }
    return true;
}

Eigen::Matrix<double, 6, 1> pose_error(const Eigen::Isometry3d& goal, const Eigen::Isometry3d& current) {
    Eigen::Matrix<double, 6, 1> e;
    e.head<3>() = goal.translation() - current.translation();
    const Eigen::AngleAxisd aa(Eigen::Matrix3d(goal.linear() * current.linear().transpose()));
    e.tail<3>() = aa.axis() * aa.angle();
    return e;
}

// Damped least squares (Levenberg–Marquardt) on the 6-D pose error:
//   Δq = Jᵀ(JJᵀ + λ²I)⁻¹ e  +  (I − J⁺J)·z,   J⁺ = Jᵀ(JJᵀ + λ²I)⁻¹
// * λ starts at options.damping; a step that does not reduce |e| is refused and λ grows ×10 (so near
//   singularities and far from the goal the step turns into a short gradient step); an accepted step
//   shrinks λ back. This is what keeps the iteration from exploding at the stretched-out arm.
// * z is the secondary task in the Jacobian's null space (one dimension for the 7-DoF arm — the elbow
//   "swivel"): it pulls toward the seed, so consecutive solutions of a streamed target stay on the
//   same elbow branch instead of jumping, and pushes away from joint limits when a joint comes within
//   10 % of its range of one. It cannot move the end effector, so it never fights convergence.
// * Joint limits: after each step q is clamped into [q_min + margin, q_max − margin]. A joint that sits
//   at a limit and whose step points outward is frozen (its Jacobian column zeroed) and the step is
//   solved again for the other six, so the arm keeps converging with the remaining freedom instead of
//   stalling against the limit.
// * Each step is scaled so no joint moves more than max_step, keeping the linearisation honest.
Result<IkSolution> FrankaModel::inverse(const Eigen::Isometry3d& goal, const Vector7& seed,
                                        const IkOptions& options) const {
    if (!goal.matrix().allFinite()) {
        return Error(ErrorCode::kInvalidArgument, "IK: goal pose has a NaN or infinite element");
    }
    const Eigen::Matrix3d R = goal.linear();
    const double orthonormality = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (orthonormality > 1e-6 || R.determinant() < 0) {
        return Error::make(ErrorCode::kInvalidArgument,
                           "IK: goal rotation is not a rotation (|RᵀR − I| = %.3g, det = %.3g)", orthonormality,
                           R.determinant());
    }
    if (!all_finite(seed)) return Error(ErrorCode::kInvalidArgument, "IK: seed joint position is NaN or infinite");

    Vector7 lo, hi, mid, range;
    for (int i = 0; i < 7; ++i) {
        lo[i] = limits_.q_min[i] + options.limit_margin;
        hi[i] = limits_.q_max[i] - options.limit_margin;
        mid[i] = 0.5 * (lo[i] + hi[i]);
        range[i] = hi[i] - lo[i];
    }
    const Vector7 seed_in = seed.cwiseMax(lo).cwiseMin(hi);
    Vector7 q = seed_in;
    Eigen::Matrix<double, 6, 1> e = pose_error(goal, forward(q));
    double cost = e.squaredNorm();
    double lambda = options.damping;
    int it = 0;
    for (; it < options.max_iterations; ++it) {
        if (e.head<3>().norm() <= options.position_tolerance && e.tail<3>().norm() <= options.rotation_tolerance) break;

        Jacobian J = jacobian(q);
        // Secondary task: toward the seed, away from nearby limits.
        Vector7 z = seed_in - q;
        for (int i = 0; i < 7; ++i) {
            const double near = 0.1 * range[i];
            if (q[i] - lo[i] < near) z[i] += (near - (q[i] - lo[i])) / near;
            if (hi[i] - q[i] < near) z[i] -= (near - (hi[i] - q[i])) / near;
        }
        z *= options.null_space_gain;

        // The primary (damped) step and the secondary step through an undamped null-space projector;
        // frozen joints take part in neither.
        Vector7 dq_task, dq_null;
        Eigen::Matrix<bool, 7, 1> frozen = Eigen::Matrix<bool, 7, 1>::Constant(false);
        for (int pass = 0; pass < 2; ++pass) {
            Jacobian Jf = J;
            for (int i = 0; i < 7; ++i) if (frozen[i]) Jf.col(i).setZero();
            const Eigen::Matrix<double, 6, 6> JJt = Jf * Jf.transpose();
            const Eigen::Matrix<double, 6, 6> I6 = Eigen::Matrix<double, 6, 6>::Identity();
            dq_task = Jf.transpose() * Eigen::LDLT<Eigen::Matrix<double, 6, 6>>(JJt + lambda * lambda * I6).solve(e);
            Vector7 zf = z;
            for (int i = 0; i < 7; ++i) if (frozen[i]) zf[i] = 0.0;
            dq_null = zf - Jf.transpose() * Eigen::LDLT<Eigen::Matrix<double, 6, 6>>(JJt + 1e-12 * I6).solve(Jf * zf);
            for (int i = 0; i < 7; ++i) if (frozen[i]) dq_task[i] = dq_null[i] = 0.0;
            bool more = false;
            const Vector7 dq = dq_task + dq_null;
            for (int i = 0; i < 7; ++i) {
                if (frozen[i]) continue;
                if ((q[i] <= lo[i] && dq[i] < 0) || (q[i] >= hi[i] && dq[i] > 0)) frozen[i] = more = true;
            }
            if (!more) break;
        }
        // Try the full step, then the task step alone (the null-space part can only hurt through the
        // clamp or the linearisation); refuse both and the damping grows.
        bool accepted = false;
        for (int attempt = 0; attempt < 2 && !accepted; ++attempt) {
            Vector7 dq = attempt == 0 ? Vector7(dq_task + dq_null) : dq_task;
            const double biggest = dq.cwiseAbs().maxCoeff();
            if (biggest > options.max_step) dq *= options.max_step / biggest;
            const Vector7 q_try = (q + dq).cwiseMax(lo).cwiseMin(hi);
            const Eigen::Matrix<double, 6, 1> e_try = pose_error(goal, forward(q_try));
            const double cost_try = e_try.squaredNorm();
            if (cost_try < cost) {
                q = q_try;
                e = e_try;
                cost = cost_try;
                accepted = true;
            }
        }
        if (accepted) {
            lambda = std::max(options.damping, lambda * 0.1);
        } else if (lambda >= 1e3) {
            ++it;  // even a short gradient step does not help: a local minimum under the limits
            break;
        } else {
            lambda = std::min(lambda * 10.0, 1e3);
        }
    }
    IkSolution sol;
    sol.q = q;
    sol.iterations = it;
    sol.position_error = e.head<3>().norm();
    sol.rotation_error = e.tail<3>().norm();
    if (sol.position_error <= options.position_tolerance && sol.rotation_error <= options.rotation_tolerance) return sol;
    return Error::make(ErrorCode::kNotFound,
                       "IK: no %s solution within the joint limits after %d iterations: position error %.3g m, "
                       "rotation error %.3g rad (goal out of reach, or limits or seed in the way)",
                       robot_model_name(model_), it, sol.position_error, sol.rotation_error);
}

Pose16 to_pose16(const Eigen::Isometry3d& T) {
    Pose16 m{};
    Eigen::Map<Eigen::Matrix4d>(m.data()) = T.matrix();  // Eigen is column-major, as libfranka
    return m;
}

Eigen::Isometry3d from_pose16(const Pose16& m) {
    Eigen::Isometry3d T;
    T.matrix() = Eigen::Map<const Eigen::Matrix4d>(m.data());
    return T;
}

}  // namespace svla::hal::arm
