// svla executive — safety filter. See safety_filter.h.
#include "firmware/safety_filter.h"

#include <cmath>

namespace svla::firmware {
namespace {

using hal::arm::JointPositions;
using hal::arm::JointVector;
using hal::arm::kNumJoints;

// A braking run from full speed lasts about 600 cycles on either arm; this bounds the simulation.
constexpr int kMaxBrakeCycles = 4000;

// How far joint j can still travel while braking from (v, a): the generator's own excursion bound
// (speed never above |v| + a²/2J, at rest within a ramp-hold-ramp time).
double brake_excursion(const TrajectoryLimits& l, std::size_t j, double v, double a) {
    if (v == 0.0 && a == 0.0) return 0.0;
    const double A = l.ddq_max[j], J = l.dddq_max[j];
    const double v_peak = std::abs(v) + a * a / (2 * J);
    const double t_stop = (std::abs(a) + 2 * A) / J + v_peak / A + 4 * hal::arm::kDeltaT;
    return 1.5 * v_peak * t_stop + 1e-9;
}

}  // namespace

SafetyFilter::SafetyFilter(hal::arm::Arm& arm, hal::arm::RobotModel model, const WorkspaceBox& box, double gripper_max_width,
                           double gripper_speed)
    : arm_(arm),
      model_(model),
      box_(box),
      gripper_max_width_(gripper_max_width),
      gripper_speed_(gripper_speed),
      generator_(model),
      candidate_(model),
      brake_run_(model) {}

Status SafetyFilter::start(const JointVector& q) {
    SVLA_TRY(generator_.start(q));
    const Eigen::Vector3d p = model_.forward(hal::arm::to_vector7(q)).translation();
    if (!box_.contains(p)) {
        return Error::make(ErrorCode::kState,
                           "safety: the end effector is at (%.3f, %.3f, %.3f) m, outside the workspace box [%.2f..%.2f, %.2f..%.2f, "
                           "%.2f..%.2f]; bring the arm inside first",
                           p[0], p[1], p[2], box_.min[0], box_.max[0], box_.min[1], box_.max[1], box_.min[2], box_.max[2]);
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
    const Eigen::Vector3d p = model_.forward(hal::arm::to_vector7(command.q)).translation();
    if (!box_.contains(p)) return false;
    double reach = 0;
    for (std::size_t j = 0; j < kNumJoints; ++j) reach += brake_excursion(g.limits(), j, g.velocity()[j], g.acceleration()[j]);
    if (box_.depth(p) > kLeverBound * reach) return true;
    // Near a wall: simulate the brake run and look at every command of it.
    ++stats_.workspace_checks;
    brake_run_ = g;
    brake_run_.hold();
    JointPositions c;
    for (int k = 0; k < kMaxBrakeCycles && !brake_run_.at_rest(); ++k) {
        (void)brake_run_.step(&c);
        if (!box_.contains(model_.forward(hal::arm::to_vector7(c.q)).translation())) return false;
    }
    return brake_run_.at_rest();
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
