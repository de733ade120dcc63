// svla executive — the safety filter: the one path from the executive to the Arm.
//
// Nothing else calls Arm::write_command, write_gripper or quick_stop. Every joint command it sends:
//  * comes out of the jerk-limited trajectory generator (firmware/trajectory.h), so its position and
//    its first three backward differences stay inside the limits profile (Panda or FR3, less
//    libfranka's margins) whatever the target — NaN targets are refused, out-of-range ones clamped;
//  * keeps the hand inside the workspace box, now and for the whole braking run that follows it. The
//    hand is four points (hand_points()): the TCP, the flange, and the two fingertips fully open
//    (±kHandMaxWidth/2 along the hand's y axis, the fingers' sliding axis in franka_description's
//    hand.xacro) — so a tool pointing down cannot put the flange through the top wall while the TCP
//    stays inside. That is the generator's own invariant lifted to Cartesian space: a state is admissible when
//    braking from it (hold()) keeps the TCP inside the box. Each cycle the filter steps a copy of the
//    generator toward the target and commits it only if the new state is admissible — checked by a
//    cheap bound (the TCP moves at most ρ·Σ|Δq_j| while the joints brake, ρ = 1.2 m ≥ any joint axis
//    to TCP distance of a Franka) or, near the walls, by simulating the brake run with forward
//    kinematics. Otherwise it commits one braking step from the current (admissible) state, which
//    is the next state of an already-checked braking run. So no command ever leaves the box;
//  * is checked once more (finite, inside the joint range) before it goes out; a failure would be a
//    bug and quick-stops the arm.
// The measured joints are checked too (check_measured(), every cycle): the same hand points of the
// arm as it really stands must be inside the box grown by kMeasuredTolerance (tracking lag and
// sensor noise); outside, the controller stops (a collision, a drive not following, a bad encoder).
// The gripper width is clamped to the hand's range and rate-limited by the HAL. No allocation.
#pragma once

#include <cstdint>

#include "firmware/action_adapter.h"
#include "firmware/trajectory.h"
#include "hal/arm/arm.h"
#include "hal/arm/franka_model.h"

namespace svla::firmware {

struct SafetyStats {
    std::int64_t commands = 0;            // joint commands sent
    std::int64_t refused_targets = 0;     // non-finite joint targets refused
    std::int64_t clamped_targets = 0;     // joint targets clamped into the joint range
    std::int64_t workspace_brakes = 0;    // cycles braked because tracking would have left the box
    std::int64_t workspace_checks = 0;    // brake runs simulated with forward kinematics
    std::int64_t check_budget_holds = 0;  // … cut short by kMaxCheckSteps: braked instead (safe, early)
    std::int64_t max_check_steps = 0;     // the longest brake run simulated in one cycle
    std::int64_t gripper_clamps = 0;      // gripper widths clamped or refused
    std::int64_t violations = 0;          // commands that failed the last check (a bug): quick stop
    std::int64_t arm_refusals = 0;        // commands the Arm refused
    std::int64_t quick_stops = 0;
};

class SafetyFilter {
public:
    // Lever bound ρ: no Franka joint axis is farther than this from any hand point (Σ of the link
    // offsets from joint 1 to the hand's TCP is 1.164 m; a fingertip is 0.04 m beside the TCP).
    static constexpr double kLeverBound = 1.25;  // m
    // The hand points: TCP, flange, the two fingertips (open).
    static constexpr int kHandPoints = 4;
    static constexpr const char* kHandPointNames[kHandPoints] = {"TCP", "flange", "left fingertip", "right fingertip"};
    // How far outside the box a MEASURED hand point may be before the arm is stopped: the position
    // loop's lag behind a command at the wall, and encoder noise (a few mm on a Franka-class arm).
    static constexpr double kMeasuredTolerance = 0.01;  // m
    // The worst case of a cycle: a brake run near a wall is simulated with forward kinematics, one
    // evaluation per cycle of the run. Past this many the candidate counts as inadmissible and the
    // filter brakes instead (always safe: the braking run of an admissible state is admissible), so
    // a cycle never costs more than this many evaluations (~0.3 µs each on x86-64 at -O2, see
    // docs/executive.md) whatever the rate or the speed.
    static constexpr int kMaxCheckSteps = 600;

    // `dt`: the control period (1 / control.rate_hz) — the commands' backward differences are taken at it.
    SafetyFilter(hal::arm::Arm& arm, hal::arm::RobotModel model, double dt, const WorkspaceBox& box, double gripper_max_width,
                 double gripper_speed);

    // Starts at the measured joints, at rest. kState when they are outside the joint range or put the
    // end effector outside the workspace box (the arm must be brought inside by hand first).
    Status start(const hal::arm::JointVector& q_measured);
    bool started() const { return generator_.started(); }

    // One cycle toward `q_target` (any value): filtered, then sent to the Arm.
    Status track(const hal::arm::JointVector& q_target);
    // One cycle of braking to rest (and staying there).
    Status hold();
    // The hand to `width` (m): clamped to 0..max width; a non-finite width is refused.
    Status gripper(double width);
    // Quick stop of every drive (the drives' own ramp: for faults where commands no longer reach
    // them; a stop with the drives still following is hold() to rest first, see Controller).
    Status quick_stop();
    // The measured joints: kState naming the hand point and where it is when one is outside the box
    // (grown by kMeasuredTolerance), kInvalidArgument for a non-finite q. No allocation.
    Status check_measured(const hal::arm::JointVector& q_measured) const;
    // The hand points of joint positions q, in the base frame.
    void hand_points(const hal::arm::JointVector& q, Eigen::Vector3d (&points)[kHandPoints]) const;

    const hal::arm::JointPositions& last_command() const { return last_; }
    const hal::arm::JointVector& target() const { return generator_.target(); }
    const JointTrajectoryGenerator& generator() const { return generator_; }
    bool at_rest() const { return generator_.at_rest(); }
    // True when the generator is at rest on its target.
    bool settled() const;
    const hal::arm::FrankaModel& model() const { return model_; }
    const WorkspaceBox& box() const { return box_; }
    const SafetyStats& stats() const { return stats_; }
    double gripper_command() const { return gripper_width_; }

private:
    bool admissible(const JointTrajectoryGenerator& g, const hal::arm::JointPositions& command);
    // The smallest depth of the hand points inside `box` (negative: that far outside); `worst` the point.
    double hand_depth(const hal::arm::JointVector& q, const WorkspaceBox& box, int* worst = nullptr) const;
    Status send(const JointTrajectoryGenerator& next, const hal::arm::JointPositions& command);

    hal::arm::Arm& arm_;
    hal::arm::FrankaModel model_;
    WorkspaceBox box_;
    WorkspaceBox measured_box_;  // box_ grown by kMeasuredTolerance
    Eigen::Vector3d hand_offsets_[kHandPoints];  // the hand points in the end-effector frame
    double gripper_max_width_;
    double gripper_speed_;
    double gripper_width_ = -1;
    JointTrajectoryGenerator generator_;
    JointTrajectoryGenerator candidate_;
    JointTrajectoryGenerator brake_run_;
    int max_brake_cycles_;
    hal::arm::JointPositions last_;
    SafetyStats stats_;
};

}  // namespace svla::firmware
