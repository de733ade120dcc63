// svla executive — safety filter. See safety_filter.h.
#include "firmware/safety_filter.h"

#include <cmath>

namespace svla::firmware {
namespace {

using hal::arm::JointPositions;
using hal::arm::JointVector;
using hal::arm::kNumJoints;

// How far joint j can still travel while braking from (v, a): the generator's own excursion bound
// (speed never above |v| + a²/2J, at rest within a ramp-hold-ramp time).
double brake_excursion(const TrajectoryLimits& l, std::size_t j, double v, double a) {
    if (v == 0.0 && a == 0.0) return 0.0;
    const double A = l.ddq_max[j], J = l.dddq_max[j];
    const double v_peak = std::abs(v) + a * a / (2 * J);
    const double t_stop = (std::abs(a) + 2 * A) / J + v_peak / A + 4 * l.dt;
    return 1.5 * v_peak * t_stop + 1e-9;
}

}  // namespace

SafetyFilter::SafetyFilter(hal::arm::Arm& arm, hal::arm::RobotModel model, double dt, const WorkspaceBox& box,
                           double gripper_max_width, double gripper_speed)
    : arm_(arm),
      model_(model),
      box_(box),
      measured_box_(box),
      gripper_max_width_(gripper_max_width),
      gripper_speed_(gripper_speed),
      generator_(model, dt),
      candidate_(model, dt),
      brake_run_(model, dt),
      max_brake_cycles_(max_brake_cycles(dt)) {
    measured_box_.min -= Eigen::Vector3d::Constant(kMeasuredTolerance);
    measured_box_.max += Eigen::Vector3d::Constant(kMeasuredTolerance);
    hand_offsets_[0] = Eigen::Vector3d::Zero();
    hand_offsets_[1] = model_.F_T_EE().inverse().translation();
    hand_offsets_[2] = Eigen::Vector3d(0, hal::arm::kHandMaxWidth / 2, 0);
    hand_offsets_[3] = Eigen::Vector3d(0, -hal::arm::kHandMaxWidth / 2, 0);
}

void SafetyFilter::hand_points(const JointVector& q, Eigen::Vector3d (&points)[kHandPoints]) const {
    const Eigen::Isometry3d O_T_EE = model_.forward(hal::arm::to_vector7(q));
    for (int i = 0; i < kHandPoints; ++i) points[i] = O_T_EE * hand_offsets_[i];
}

double SafetyFilter::hand_depth(const JointVector& q, const WorkspaceBox& box, int* worst) const {
    Eigen::Vector3d p[kHandPoints];
    hand_points(q, p);
    double depth = box.depth(p[0]);
    if (worst) *worst = 0;
    for (int i = 1; i < kHandPoints; ++i) {
        const double d = box.depth(p[i]);
        if (d < depth) {
            depth = d;
            if (worst) *worst = i;
        }
    }
    return depth;
}

Status SafetyFilter::check_measured(const JointVector& q) const {
    for (std::size_t j = 0; j < kNumJoints; ++j)
        if (!std::isfinite(q[j])) return Error::make(ErrorCode::kInvalidArgument, "safety: measured joint %zu is %g", j + 1, q[j]);
    int worst = 0;
    if (hand_depth(q, measured_box_, &worst) >= 0) return Status();
    Eigen::Vector3d p[kHandPoints];
    hand_points(q, p);
    return Error::make(ErrorCode::kState,
                       "safety: the measured %s is at (%.3f, %.3f, %.3f) m, outside the workspace box [%.2f..%.2f, %.2f..%.2f, "
                       "%.2f..%.2f] by more than %.0f mm",
                       kHandPointNames[worst], p[worst][0], p[worst][1], p[worst][2], box_.min[0], box_.max[0], box_.min[1], box_.max[1],
                       box_.min[2], box_.max[2], kMeasuredTolerance * 1e3);
}

Status SafetyFilter::start(const JointVector& q) {
    SVLA_TRY(generator_.start(q));
    int worst = 0;
    if (hand_depth(q, box_, &worst) < 0) {
        Eigen::Vector3d p[kHandPoints];
        hand_points(q, p);
        return Error::make(ErrorCode::kState,
                           "safety: the %s is at (%.3f, %.3f, %.3f) m, outside the workspace box [%.2f..%.2f, %.2f..%.2f, "
                           "%.2f..%.2f]; bring the arm inside first",
                           kHandPointNames[worst], p[worst][0], p[worst][1], p[worst][2], box_.min[0], box_.max[0], box_.min[1],
                           box_.max[1], box_.min[2], box_.max[2]);
    }
    last_.q = q;
    last_.motion_finished = false;
    return Status();
}

bool SafetyFilter::settled() const {
    if (!generator_.at_rest()) return false;
    for (std::size_t j = 0; j < kNumJoints; ++j)
        if (std::abs(generator_.position()[j] - generator_.target()[j]) > 1e-9) return false;
    return true;
}

bool SafetyFilter::admissible(const JointTrajectoryGenerator& g, const JointPositions& command) {
    const double depth = hand_depth(command.q, box_);
    if (depth < 0) return false;
    double reach = 0;
    for (std::size_t j = 0; j < kNumJoints; ++j) reach += brake_excursion(g.limits(), j, g.velocity()[j], g.acceleration()[j]);
    if (depth > kLeverBound * reach) return true;
    // Near a wall: simulate the brake run and look at every command of it.
    ++stats_.workspace_checks;
    brake_run_ = g;
    brake_run_.hold();
    JointPositions c;
    const int budget = std::min(max_brake_cycles_, kMaxCheckSteps);
    int k = 0;
    for (; k < budget && !brake_run_.at_rest(); ++k) {
        (void)brake_run_.step(&c);
        if (hand_depth(c.q, box_) < 0) return false;
    }
    stats_.max_check_steps = std::max<std::int64_t>(stats_.max_check_steps, k);
    if (!brake_run_.at_rest()) {
        ++stats_.check_budget_holds;
        return false;
    }
    return true;
}

Status SafetyFilter::send(const JointTrajectoryGenerator& next, const JointPositions& command) {
    // The last line: a command outside the joint range or not finite cannot come out of the
    // generator; if it ever did, stop the arm rather than send it.
    const TrajectoryLimits& l = next.limits();
    for (std::size_t j = 0; j < kNumJoints; ++j) {
        if (!std::isfinite(command.q[j]) || command.q[j] < l.q_min[j] || command.q[j] > l.q_max[j]) {
            ++stats_.violations;
            (void)quick_stop();
            return Error::make(ErrorCode::kInternal, "safety: command for joint %zu = %g failed the final check; quick stop", j + 1,
                               command.q[j]);
        }
    }
    generator_ = next;
    last_ = command;
    ++stats_.commands;
    Status s = arm_.write_command(command);
    if (!s.ok()) ++stats_.arm_refusals;
    return s;
}

Status SafetyFilter::track(const JointVector& q_target) {
    if (!generator_.started()) return Error(ErrorCode::kState, "safety: track() before start()");
    candidate_ = generator_;
    const std::int64_t clamped_before = candidate_.stats().clamped_targets;
    Status t = candidate_.set_target(q_target);
    if (!t.ok()) {
        ++stats_.refused_targets;
        candidate_.hold();  // a NaN target: stop where we are
    }
    if (candidate_.stats().clamped_targets != clamped_before) ++stats_.clamped_targets;
    JointPositions c;
    SVLA_TRY(candidate_.step(&c));
    if (admissible(candidate_, c)) return send(candidate_, c);
    ++stats_.workspace_brakes;
    return hold();
}

Status SafetyFilter::hold() {
    if (!generator_.started()) return Error(ErrorCode::kState, "safety: hold() before start()");
    candidate_ = generator_;
    candidate_.hold();
    JointPositions c;
    SVLA_TRY(candidate_.step(&c));
    return send(candidate_, c);
}

Status SafetyFilter::gripper(double width) {
    if (!std::isfinite(width)) {
        ++stats_.gripper_clamps;
        return Error::make(ErrorCode::kInvalidArgument, "safety: gripper width %g refused", width);
    }
    const double w = std::clamp(width, 0.0, gripper_max_width_);
    if (w != width) ++stats_.gripper_clamps;
    if (std::abs(w - gripper_width_) < 1e-5) return Status();
    gripper_width_ = w;
    hal::arm::GripperCommand g;
    g.width = w;
    g.speed = gripper_speed_;
    return arm_.write_gripper(g);
}

Status SafetyFilter::quick_stop() {
    ++stats_.quick_stops;
    return arm_.quick_stop();
}

}  // namespace svla::firmware
