// svla executive — the online jerk-limited joint trajectory generator.
//
// It takes a stream of joint targets (IK of the policy's end-effector actions: possibly
// discontinuous, NaN, far outside the workspace) and turns it into one joint position command per
// control cycle (Δt = 1 / control.rate_hz, given at construction: 0.25–10 ms) whose backward differences — the velocity, acceleration and jerk Franka Control computes
// from the commands (libfranka.rst) — never leave the arm's limits, less libfranka's safety margins
// (hal/arm/franka_limits.h command_joint_limits(), and for the FR3 the position-dependent velocity
// limits). It starts at rest at the current state and stops smoothly on request (hold()).
//
// How (docs/robot-model.md "Trajectory generator" has the argument in full):
//  * Each joint is a discrete triple integrator: the command picks the next acceleration a' with
//    |a' − a| ≤ q⃛_max·Δt and |a'| ≤ q̈_max; then v' = v + a'Δt and q' = q + v'Δt, so the backward
//    differences of the commanded q are exactly v', a' and the jerk (a' − a)/Δt.
//  * A fixed state-feedback brake (brake_step) brings a joint to rest without reversing, as fast as
//    the jerk and acceleration limits allow. A state is *admissible* when braking from it keeps
//    every later command inside the position and velocity limits; braking from an admissible
//    state gives an admissible state (the rest of the same braking run), so there is always a safe
//    command, and hold() is always possible.
//  * Tracking: each cycle the joint takes the most aggressive admissible acceleration toward its
//    target whose braking stop point does not pass the target (found by regula falsi between the
//    brake and the aggressive candidate). Far from targets and limits a cheap bound replaces the
//    braking simulation.
//  * Joints are generated independently (not time-synchronised): each reaches its target as fast as
//    its own limits allow. Fixed memory; no allocation after construction.
#pragma once

#include <cstdint>

#include "hal/arm/franka_limits.h"
#include "hal/arm/franka_types.h"
#include "kernels/base/status.h"

namespace svla::firmware {

using hal::arm::JointPositions;
using hal::arm::JointVector;
using hal::arm::kNumJoints;
using hal::arm::RobotModel;

// What the generator commands within, per joint.
struct TrajectoryLimits {
    RobotModel model;
    JointVector q_min, q_max;  // rad: commanded positions stay in here (targets are clamped to it)
    JointVector dq_max;        // rad/s: |q̇| ≤ this (FR3: and inside the position-dependent bounds)
    JointVector ddq_max;       // rad/s²
    JointVector dddq_max;      // rad/s³
    bool position_dependent_velocity;  // FR3: also q̇ ∈ [joint_velocity_lower(q), joint_velocity_upper(q)]
    double dt;                 // s: the control period the commands are differentiated at (1 / control.rate_hz)
};

// command_joint_limits(model) (libfranka margins), with the FR3's position range trimmed to where
// its position-dependent velocity bounds still allow rest (just inside q_max for joints 1 and 2), for
// commands every `dt` seconds. There is no default period on purpose: a generator built for 1 ms and
// stepped at 0.5 ms would command 2×, 4×, 8× the velocity, acceleration and jerk limits.
TrajectoryLimits trajectory_limits(RobotModel model, double dt);

// A braking run from full speed lasts well under a second on either arm; a run that has not come to
// rest after this long is treated as inadmissible (the bound on the simulation's work per cycle).
inline constexpr double kMaxBrakeSeconds = 4.0;
int max_brake_cycles(double dt);

struct TrajectoryStats {
    std::int64_t cycles = 0;
    std::int64_t rejected_targets = 0;  // non-finite targets refused (the previous target stays)
    std::int64_t clamped_targets = 0;   // targets with a joint outside the limits, clamped
    std::int64_t braking_simulations = 0;
    std::int64_t simulated_cycles = 0;           // braking-run cycles stepped in all simulations
    std::int64_t max_simulated_cycles_per_step = 0;  // the worst step() (a deterministic cost measure)
};

class JointTrajectoryGenerator {
public:
    JointTrajectoryGenerator(RobotModel model, double dt);
    explicit JointTrajectoryGenerator(const TrajectoryLimits& limits);

    const TrajectoryLimits& limits() const { return limits_; }

    // Start at rest at the measured (or last commanded) position. kInvalidArgument for a non-finite
    // q; kState when a joint is outside the commanded range (the arm must first be brought inside,
    // e.g. by guiding: the generator will not start a motion that begins in violation).
    Status start(const JointVector& q_current);
    bool started() const { return started_; }

    // A new target for every joint. Non-finite elements: the whole target is refused
    // (kInvalidArgument) and the previous one stays. Out-of-range elements are clamped into the
    // limits (counted in stats().clamped_targets). A target ends a hold().
    Status set_target(const JointVector& q_target);
    const JointVector& target() const { return target_; }

    // Brake every joint to rest as fast as the limits allow and stay there until the next target.
    void hold();
    bool holding() const { return holding_; }

    // One control cycle (Δt = limits().dt): the next command. kState before start(). motion_finished is set
    // when every joint is at rest at its target (or held).
    Status step(JointPositions* command);

    bool at_rest() const;
    const JointVector& position() const { return q_; }
    const JointVector& velocity() const { return v_; }
    const JointVector& acceleration() const { return a_; }
    const TrajectoryStats& stats() const { return stats_; }

private:
    struct Axis {
        double q, v, a;
    };
    struct Brake {
        bool admissible;  // every command of the braking run stays inside the limits
        double stop;      // where it comes to rest
    };
    Brake simulate_brake(std::size_t joint, Axis s);
    void brake_step(std::size_t joint, Axis* s) const;
    bool velocity_ok(std::size_t joint, double q_prev, double q, double v) const;
    void integrate(Axis* s, double a_next) const { s->a = a_next, s->v += a_next * dt_, s->q += s->v * dt_; }
    double step_joint(std::size_t joint);

    TrajectoryLimits limits_;
    double dt_;
    int max_brake_cycles_;
    bool started_ = false;
    bool holding_ = false;
    JointVector q_{}, v_{}, a_{}, target_{};
    JointVector stop_{};         // braking stop point of the current state, when known_stop_
    JointVector free_lo_{}, free_hi_{};  // where the FR3 velocity bounds allow the full dq_max
    std::array<bool, kNumJoints> known_stop_{};
    TrajectoryStats stats_;
};

}  // namespace svla::firmware
