// svla HAL — the CiA 402 power state machine's states (CiA 402-2 §6, docs/robot-io.md §2.2) as a drive
// reports them in its statusword 0x6041. A protocol type, so it lives with the protocol: hal/arm
// uses it (arrows point down: arm → canopen), the CANopen code never includes hal/arm.
#pragma once

#include <cstdint>

namespace svla::hal::canopen {

enum class DriveState : uint8_t {
    kUnknown = 0,            // nothing heard yet, or the node is gone
    kNotReadyToSwitchOn,
    kSwitchOnDisabled,
    kReadyToSwitchOn,
    kSwitchedOn,
    kOperationEnabled,
    kQuickStopActive,
    kFaultReactionActive,
    kFault,
};

inline const char* drive_state_name(DriveState s) {
    switch (s) {
        case DriveState::kUnknown: return "unknown";
        case DriveState::kNotReadyToSwitchOn: return "Not ready to switch on";
        case DriveState::kSwitchOnDisabled: return "Switch on disabled";
        case DriveState::kReadyToSwitchOn: return "Ready to switch on";
        case DriveState::kSwitchedOn: return "Switched on";
        case DriveState::kOperationEnabled: return "Operation enabled";
        case DriveState::kQuickStopActive: return "Quick stop active";
        case DriveState::kFaultReactionActive: return "Fault reaction active";
        case DriveState::kFault: return "Fault";
    }
    return "?";
}

}  // namespace svla::hal::canopen
