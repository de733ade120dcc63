// svla HAL — the arm as the control loop sees it: libfranka-like types, one cycle per SYNC period.
//
// The executive's control thread drives an Arm like this (no heap allocation inside the loop):
//
//   arm.bring_up();                      // power-on → communication up (NMT, SDO config, PDO mapping)
//   arm.enable();                        // CiA 402: 0x06 → 0x07 → 0x0F on every drive, statusword checked
//   while (running) {
//       Status s = arm.cycle();          // paces the loop: period boundary, RPDOs + SYNC, then feedback
//       arm.read_state(state);           // ArmState: q, dq, tau_J, drive states, errors of this SYNC
//       arm.write_command(next(state));  // staged; the drives apply it at the next SYNC
//   }
//
// Units are SI (rad, rad/s, Nm, m); the CAN-driven implementation converts encoder counts with a
// per-joint scale from the configuration. Commands outside the joint position limits, or that would
// move a joint faster than its velocity limit in one cycle, are refused by the arm (the last
// accepted target is held), so a bad command never reaches a drive. The types are libfranka's
// (hal/arm/franka_types.h: JointPositions, RobotState); ArmState adds the drives and the bus.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>

#include "hal/arm/franka_types.h"
#include "hal/canopen/drive_state.h"
#include "kernels/base/status.h"

namespace svla::hal::arm {

// Loop bound for the joint arrays (franka_types.h has kNumJoints as a size_t).
inline constexpr int kJoints = static_cast<int>(kNumJoints);

using Duration = std::chrono::nanoseconds;
// A gripper command: go to `width` [m] (0 .. max_width) at no more than `speed` [m/s].
struct GripperCommand {
    double width = 0.0;
    double speed = 0.1;  // franka_ros franka_gripper default_speed [m/s]
};

// The CiA 402 power state machine (hal/canopen/drive_state.h): the arm reports each drive's state.
using canopen::DriveState;
using canopen::drive_state_name;

// What the arm as a whole is doing (cf. franka::RobotMode).
enum class RobotMode : uint8_t {
    kOff = 0,     // not brought up
    kIdle,        // communication up, drives not enabled
    kEnabling,    // running the enable sequence
    kMove,        // every drive Operation Enabled and following the commands
    kQuickStop,   // a quick stop was commanded (by the caller or as the reaction to an error)
    kFault,       // a drive fault, lost node or bus error; recover() then enable() to continue
};
inline const char* robot_mode_name(RobotMode m) {
    switch (m) {
        case RobotMode::kOff: return "off";
        case RobotMode::kIdle: return "idle";
        case RobotMode::kEnabling: return "enabling";
        case RobotMode::kMove: return "move";
        case RobotMode::kQuickStop: return "quick stop";
        case RobotMode::kFault: return "fault";
    }
    return "?";
}

// Errors seen since the last recover() (cf. franka::Errors). Latched: they stay set until recover().
// Index i of the per-node arrays is joint i (0..6); index 7 is the gripper.
struct ArmErrors {
    static constexpr int kNodes = kJoints + 1;

    bool heartbeat_lost = false;                       // a node's heartbeat stopped (0x1016 consumer)
    bool communication_constraints_violation = false;  // TPDOs missing for too many SYNCs in a row
    bool drive_fault = false;                          // a drive reports Fault (statusword bit 3)
    bool emergency = false;                            // an EMCY arrived (codes below)
    bool following_error = false;                      // a drive reports following error (bit 13)
    bool bus_off = false;                              // the CAN controller went bus-off
    bool bus_error_passive = false;                    // error counters passed 127 (warning, not a stop)
    bool joint_position_limits_violation = false;      // a command outside the joint limits was refused
    bool send_failed = false;                          // the TX queue stayed full (ENOBUFS/EAGAIN)
    // A drive left Operation Enabled without being asked (its stop input, STO, undervoltage → Switch
    // on disabled, Quick stop active, …) while the arm was in move mode. Never walked back: recover().
    bool drive_left_operation_enabled = false;
    bool voltage_lost = false;                         // Operation Enabled without bit 4 (voltage enabled)
    bool internal_limit_active = false;                // bit 11 in move mode: the drive clamped its target
    bool drive_warning = false;                        // bit 7 (warning): reported, not a stop
    bool missed_deadlines = false;                     // N cycles in a row started a period late
    bool low_command_success_rate = false;             // control_command_success_rate under its limit

    std::array<uint16_t, kNodes> emcy_code{};          // last EMCY error code per node (0 = none)
    std::array<uint8_t, kNodes> error_register{};      // its error register (0x1001)
    uint8_t lost_nodes = 0;                            // bit i: node of index i lost (heartbeat or PDOs)
    uint8_t left_enabled_nodes = 0;                    // bit i: node i left Operation Enabled unasked
    uint8_t warning_nodes = 0;                         // bit i: node i set statusword bit 7
    uint8_t limit_nodes = 0;                           // bit i: node i set statusword bit 11

    // Errors that stop motion. bus_error_passive and drive_warning alone are only warnings.
    bool any_stop() const {
        return heartbeat_lost || communication_constraints_violation || drive_fault || emergency ||
               following_error || bus_off || send_failed || drive_left_operation_enabled || voltage_lost ||
               internal_limit_active || missed_deadlines || low_command_success_rate;
    }
};

struct GripperState {
    bool present = false;
    double width = 0.0;       // measured opening [m]
    double width_d = 0.0;     // commanded opening [m]
    double max_width = 0.08;  // Franka Hand: two fingers of 0 .. 0.04 m
    DriveState drive_state = DriveState::kUnknown;
};

// The state of one SYNC: libfranka's RobotState (franka_types.h) plus what the HAL knows about the
// drives and the bus. Trivially copyable.
struct ArmState {
    // q, dq, tau_J measured (0x6064, 0x606C, 0x6077); q_d, dq_d, ddq_d: the last command sent and its
    // backward differences; O_T_EE from the measured q (hal/arm/franka_model.h); time_s since bring_up().
    RobotState robot;
    // The target the drives followed over the last period (sent with the SYNC before this one):
    // robot.q − q_followed is the tracking error of this cycle.
    JointVector q_followed{};
    std::array<DriveState, kNumJoints> drive_state{};
    std::array<uint16_t, kNumJoints> statusword{};  // raw 0x6041 per joint
    GripperState gripper;

    uint64_t sync_count = 0;          // SYNCs sent since bring_up()
    RobotMode robot_mode = RobotMode::kOff;
    ArmErrors current_errors;
    // Share of the last 100 cycles (since bring_up() or recover()) in which every drive's feedback
    // arrived in time (cf. libfranka); under CanArmConfig::min_command_success_rate the arm stops.
    double control_command_success_rate = 0.0;
    uint32_t refused_commands = 0;    // commands refused since bring_up() (limits, wrong mode)
};

// The arm. One thread (the control thread) calls everything; no call is thread-safe.
class Arm {
public:
    virtual ~Arm() = default;

    // --- Start-up and mode changes. Block for as many cycles as they need; may not be called
    //     from inside a cycle. They keep SYNC running while they wait.

    // Power-on → communication up: NMT reset, boot-up of every node, SDO configuration (modes,
    // PDO mapping, heartbeat, interpolation period), NMT start, SYNC running. Drives stay disabled.
    virtual Status bring_up() = 0;
    // Every drive to Operation Enabled (0x06 → 0x07 → 0x0F, statusword checked after each step).
    // Targets track the measured positions while enabling, so nothing moves.
    virtual Status enable() = 0;
    // Operation disabled → Switch on disabled on every drive (controlword 0x07, then 0x00).
    virtual Status disable() = 0;
    // Fault reset (rising edge of controlword bit 7) on every drive in Fault, and clears the latched
    // errors whose cause is gone. Call enable() afterwards to move again.
    virtual Status recover() = 0;

    // --- The control cycle (no heap allocation).

    // Quick stop on every drive: controlword 0x02 goes out with the next SYNC. Does not block.
    virtual Status quick_stop() = 0;
    // One cycle: waits for the period boundary, checks heartbeats and the bus, sends the staged
    // RPDOs and SYNC, then collects the drives' TPDOs for this SYNC (until the feedback deadline).
    // Returns an error the first time a new fault is seen (heartbeat loss, EMCY, bus-off, …); the
    // reaction (quick stop of every drive) has already been staged when it returns.
    virtual Status cycle() = 0;
    // A copy of the state of the last cycle.
    virtual void read_state(ArmState& state) const = 0;
    // Stage the joint targets for the next SYNC. Refused (kInvalidArgument, targets held) outside
    // the joint position limits; refused (kState) unless robot_mode is kMove.
    virtual Status write_command(const JointPositions& command) = 0;
    // Stage a gripper target; it is ramped at `speed` in the cycles that follow.
    virtual Status write_gripper(const GripperCommand& command) = 0;

    virtual Duration cycle_period() const = 0;
    // The message of the latest error (empty when none); fixed buffer, no allocation.
    virtual const Error& last_error() const = 0;
};

// The last accepted joint command and its backward differences at the cycle period — the velocity
// and acceleration Franka Control computes from a command stream. At rest after enable().
struct CommandHistory {
    JointPositions q;
    JointVector dq{};   // rad/s
    JointVector ddq{};  // rad/s²

    void reset(const JointVector& q_rest) {
        q.q = q_rest;
        dq = JointVector{};
        ddq = JointVector{};
    }
    void accept(const JointPositions& next, double dt_s) {
        for (std::size_t j = 0; j < kNumJoints; ++j) {
            const double v = (next.q[j] - q.q[j]) / dt_s;
            ddq[j] = (v - dq[j]) / dt_s;
            dq[j] = v;
        }
        q = next;
    }
};

// What the arm refuses commands against: joint position limits, and the joint velocity,
// acceleration and jerk that one more cycle implies (backward differences against `previous`). A
// small interface so that the limit source (hal/arm/franka_limits.h through FrankaLimitCheck, or a
// test's own) stays outside the CAN code. It is the HAL's check, independent of the executive's
// trajectory generator and safety filter: a command stream that would pass the generator's own
// limits but not this is refused here (target held).
class JointLimitCheck {
public:
    virtual ~JointLimitCheck() = default;
    // ok, or kInvalidArgument naming the joint, the value and the limit. `previous` is the history
    // of accepted commands, dt_s the cycle period (the SYNC period).
    virtual Status check(const JointPositions& command, const CommandHistory& previous, double dt_s) const = 0;
};

}  // namespace svla::hal::arm
