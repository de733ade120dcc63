// svla HAL — CiA 402 (drives and motion control): objects, controlword, statusword, the power state
// machine, and the two halves of it: what a master sends to reach a goal state, and how a drive
// moves between states on a controlword. docs/robot-io.md §2.2–2.3.
#pragma once

#include <cstdint>

#include "hal/canopen/drive_state.h"

namespace svla::hal::canopen {

namespace od402 {
constexpr uint16_t kErrorCode = 0x603F;
constexpr uint16_t kControlword = 0x6040;
constexpr uint16_t kStatusword = 0x6041;
constexpr uint16_t kAbortConnectionOptionCode = 0x6007;  // 0 none, 1 fault, 2 disable voltage, 3 quick stop
constexpr uint16_t kQuickStopOptionCode = 0x605A;         // 0 disable, 1/2/3/4 slow-down/quick-stop/current/voltage ramp; 5..8 the same, stay
constexpr uint16_t kShutdownOptionCode = 0x605B;          // 0 disable drive function, 1 slow down, then disable
constexpr uint16_t kDisableOperationOptionCode = 0x605C;  // 0 disable drive function, 1 slow down, then disable
constexpr uint16_t kFaultReactionOptionCode = 0x605E;     // 0 free, 1 slow-down ramp, 2 quick stop ramp, 3/4 limits
constexpr uint16_t kMaxTorque = 0x6072;                   // per mille of the rated torque 0x6076
constexpr uint16_t kModesOfOperation = 0x6060;
constexpr uint16_t kModesOfOperationDisplay = 0x6061;
constexpr uint16_t kPositionActualValue = 0x6064;
constexpr uint16_t kFollowingErrorWindow = 0x6065;
constexpr uint16_t kFollowingErrorTimeOut = 0x6066;  // [ms]
constexpr uint16_t kVelocityActualValue = 0x606C;
constexpr uint16_t kRatedTorque = 0x6076;  // [mNm]
constexpr uint16_t kTorqueActualValue = 0x6077;  // per mille of rated torque
constexpr uint16_t kTargetPosition = 0x607A;
constexpr uint16_t kSoftwarePositionLimit = 0x607D;  // sub1 min, sub2 max
constexpr uint16_t kProfileDeceleration = 0x6084;   // [counts/s²]: the "slow-down ramp" of 0x605A/B/C/E
constexpr uint16_t kQuickStopDeceleration = 0x6085;
constexpr uint16_t kInterpolationTimePeriod = 0x60C2;  // sub1 units (u8), sub2 index (i8): units·10^index s
constexpr uint16_t kFollowingErrorActualValue = 0x60F4;
constexpr uint16_t kTargetVelocity = 0x60FF;
constexpr uint16_t kTargetTorque = 0x6071;
constexpr uint16_t kSupportedDriveModes = 0x6502;
}  // namespace od402

// Modes of operation (0x6060 / 0x6061).
enum class Mode : int8_t {
    kNone = 0,
    kProfilePosition = 1,
    kVelocity = 2,
    kProfileVelocity = 3,
    kProfileTorque = 4,
    kHoming = 6,
    kInterpolatedPosition = 7,
    kCyclicSynchronousPosition = 8,
    kCyclicSynchronousVelocity = 9,
    kCyclicSynchronousTorque = 10,
};

// Controlword 0x6040 bits.
namespace cw {
constexpr uint16_t kSwitchOn = 1u << 0;
constexpr uint16_t kEnableVoltage = 1u << 1;
constexpr uint16_t kQuickStop = 1u << 2;  // active low
constexpr uint16_t kEnableOperation = 1u << 3;
constexpr uint16_t kFaultReset = 1u << 7;  // acts on the rising edge
constexpr uint16_t kHalt = 1u << 8;
// Commands (bits 7,3,2,1,0).
constexpr uint16_t kShutdown = 0x06;          // → Ready to switch on (transitions 2, 6, 8)
constexpr uint16_t kSwitchOnCmd = 0x07;       // → Switched on (3), also "disable operation" (5)
constexpr uint16_t kEnableOperationCmd = 0x0F;  // → Operation enabled (4, 16)
constexpr uint16_t kDisableVoltage = 0x00;    // → Switch on disabled (7, 9, 10, 12)
constexpr uint16_t kQuickStopCmd = 0x02;      // → Quick stop active (11), or Switch on disabled (7, 10)
constexpr uint16_t kFaultResetCmd = 0x80;     // rising edge: Fault → Switch on disabled (15)
}  // namespace cw

// Statusword 0x6041 bits.
namespace sw {
constexpr uint16_t kReadyToSwitchOn = 1u << 0;
constexpr uint16_t kSwitchedOn = 1u << 1;
constexpr uint16_t kOperationEnabled = 1u << 2;
constexpr uint16_t kFault = 1u << 3;
constexpr uint16_t kVoltageEnabled = 1u << 4;
constexpr uint16_t kQuickStop = 1u << 5;  // active low
constexpr uint16_t kSwitchOnDisabled = 1u << 6;
constexpr uint16_t kWarning = 1u << 7;
constexpr uint16_t kRemote = 1u << 9;
constexpr uint16_t kTargetReached = 1u << 10;
constexpr uint16_t kInternalLimitActive = 1u << 11;
constexpr uint16_t kDriveFollowsCommand = 1u << 12;  // CSP (Beckhoff SSC)
constexpr uint16_t kFollowingError = 1u << 13;       // CSP/PP (open stacks; §6 item 3)
}  // namespace sw

// The state a statusword shows (the two-mask decode of docs/robot-io.md §2.2).
DriveState decode_statusword(uint16_t statusword);
// The state bits (0,1,2,3,5,6) a drive in `state` reports.
uint16_t statusword_bits(DriveState state);

// Master side: the controlword that moves a drive from `state` one step toward `goal`. Toward
// kEnabled this is the enable sequence (from Quick stop active it goes back through Switch on
// disabled); FrankaCanArm runs it only inside enable(), never for a drive that left Operation
// Enabled on its own in move mode (that one is quick-stopped and latched until recover()).
enum class DriveGoal : uint8_t {
    kDisabled,         // Switch on disabled
    kEnabled,          // Operation enabled
    kQuickStop,        // Quick stop active (or stopped in Switch on disabled)
};
uint16_t controlword_toward(DriveGoal goal, DriveState state);

// Drive side: the state after `state` receives controlword `cw` (prev_cw for the fault-reset
// edge). The automatic transitions (0, 1, 13, 14, and Quick stop active → Switch on disabled once
// stopped under quick stop option codes 1..4) belong to the drive, not to this function.
DriveState next_drive_state(DriveState state, uint16_t cw, uint16_t prev_cw);

// The interpolation time period 0x60C2 for a period in µs: units·10^index s with units ≤ 255.
struct InterpolationPeriod {
    uint8_t units;
    int8_t index;
};
InterpolationPeriod interpolation_period_from_us(uint32_t period_us);
// Back to ns; 0 when the pair does not describe a period from 1 µs to 255 s.
int64_t interpolation_period_ns(uint8_t units, int8_t index);

}  // namespace svla::hal::canopen
