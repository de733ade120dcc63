#include "hal/canopen/cia402.h"

namespace svla::hal::canopen {

DriveState decode_statusword(uint16_t s) {
    // Mask 0x4F for the states where bit 5 (quick stop) is "don't care", 0x6F for the others.
    switch (s & 0x4F) {
        case 0x00: return DriveState::kNotReadyToSwitchOn;
        case 0x40: return DriveState::kSwitchOnDisabled;
        case 0x0F: return DriveState::kFaultReactionActive;
        case 0x08: return DriveState::kFault;
        default: break;
    }
    switch (s & 0x6F) {
        case 0x21: return DriveState::kReadyToSwitchOn;
        case 0x23: return DriveState::kSwitchedOn;
        case 0x27: return DriveState::kOperationEnabled;
        case 0x07: return DriveState::kQuickStopActive;
        default: return DriveState::kUnknown;
    }
}

uint16_t statusword_bits(DriveState state) {
    switch (state) {
        case DriveState::kNotReadyToSwitchOn: return 0x0000;
        case DriveState::kSwitchOnDisabled: return 0x0040;
        case DriveState::kReadyToSwitchOn: return 0x0021;
        case DriveState::kSwitchedOn: return 0x0023;
        case DriveState::kOperationEnabled: return 0x0027;
        case DriveState::kQuickStopActive: return 0x0007;
        case DriveState::kFaultReactionActive: return 0x000F;
        case DriveState::kFault: return 0x0008;
        case DriveState::kUnknown: return 0x0000;
    }
    return 0;
}

uint16_t controlword_toward(DriveGoal goal, DriveState state) {
    switch (goal) {
        case DriveGoal::kEnabled:
            switch (state) {
                case DriveState::kSwitchOnDisabled: return cw::kShutdown;
                case DriveState::kReadyToSwitchOn: return cw::kSwitchOnCmd;
                case DriveState::kSwitchedOn:
                case DriveState::kOperationEnabled: return cw::kEnableOperationCmd;
                // From Quick stop active the way back goes through Switch on disabled; Fault
                // needs an explicit fault reset (recover()), never an automatic one.
                default: return cw::kDisableVoltage;
            }
        case DriveGoal::kDisabled:
            // Disable operation first, so the drive stops under its own control before the
            // power stage is switched off.
            return state == DriveState::kOperationEnabled ? cw::kSwitchOnCmd : cw::kDisableVoltage;
        case DriveGoal::kQuickStop:
            return cw::kQuickStopCmd;
    }
    return cw::kDisableVoltage;
}

DriveState next_drive_state(DriveState state, uint16_t c, uint16_t prev) {
    const bool fault_reset_edge = (c & cw::kFaultReset) && !(prev & cw::kFaultReset);
    if (state == DriveState::kFault) return fault_reset_edge ? DriveState::kSwitchOnDisabled : state;
    if (state == DriveState::kFaultReactionActive || state == DriveState::kNotReadyToSwitchOn ||
        state == DriveState::kUnknown)
        return state;
    if (c & cw::kFaultReset) return state;  // a fault reset outside Fault changes nothing

    const bool voltage = c & cw::kEnableVoltage;
    const bool quick_stop_off = c & cw::kQuickStop;  // active low: set = no quick stop
    const bool switch_on = c & cw::kSwitchOn;
    const bool enable_op = c & cw::kEnableOperation;
    if (!voltage) {  // Disable voltage: 7, 9, 10, 12
        return DriveState::kSwitchOnDisabled;
    }
    if (!quick_stop_off) {  // Quick stop: 11 from Operation enabled, 7/10 elsewhere
        if (state == DriveState::kOperationEnabled || state == DriveState::kQuickStopActive)
            return DriveState::kQuickStopActive;
        return DriveState::kSwitchOnDisabled;
    }
    if (!switch_on) {  // Shutdown: 2, 6, 8
        if (state == DriveState::kQuickStopActive) return state;
        return DriveState::kReadyToSwitchOn;
    }
    switch (state) {
        case DriveState::kSwitchOnDisabled: return state;  // needs Shutdown first
        case DriveState::kReadyToSwitchOn: return DriveState::kSwitchedOn;  // 3
        case DriveState::kSwitchedOn: return enable_op ? DriveState::kOperationEnabled : state;  // 4
        case DriveState::kOperationEnabled: return enable_op ? state : DriveState::kSwitchedOn;  // 5
        case DriveState::kQuickStopActive: return enable_op ? DriveState::kOperationEnabled : state;  // 16
        default: return state;
    }
}

InterpolationPeriod interpolation_period_from_us(uint32_t period_us) {
    // Prefer milliseconds (what drive manuals show: {1, -3} = 1 ms), then finer units.
    static const int8_t order[] = {-3, -4, -5, -6, -2, -1, 0};
    for (int8_t idx : order) {
        uint64_t unit_us = 1;
        for (int k = -6; k < idx; k++) unit_us *= 10;
        if (period_us % unit_us == 0 && period_us / unit_us <= 255 && period_us / unit_us > 0)
            return {static_cast<uint8_t>(period_us / unit_us), idx};
    }
    // Not representable exactly: the finest unit that fits, rounded.
    uint64_t unit_us = 1;
    for (int8_t idx = -6; idx <= 0; idx++, unit_us *= 10) {
        uint64_t units = (period_us + unit_us / 2) / unit_us;
        if (units <= 255) return {static_cast<uint8_t>(units ? units : 1), idx};
    }
    return {255, 0};
}

int64_t interpolation_period_ns(uint8_t units, int8_t index) {
    if (units == 0 || index < -6 || index > 0) return 0;
    int64_t ns = static_cast<int64_t>(units) * 1000;  // units · 1 µs
    for (int k = -6; k < index; k++) ns *= 10;
    return ns;
}

}  // namespace svla::hal::canopen
