#include "hal/can/can_bus.h"

namespace svla::hal::can {

bool filter_matches(const CanFilter& f, uint32_t frame_id) {
    const bool invert = (f.id & CanFilter::kInvert) != 0;
    const uint32_t id = f.id & ~CanFilter::kInvert;
    const bool match = (frame_id & f.mask) == (id & f.mask);
    return invert ? !match : match;
}

CanFrame make_error_frame(uint32_t classes, const uint8_t* data8) {
    CanFrame f;
    f.id = CanFrame::kErrFlag | (classes & err::kAll);
    f.len = 8;
    if (data8) std::memcpy(f.data, data8, 8);
    return f;
}

const char* bus_state_name(BusState s) {
    switch (s) {
        case BusState::kErrorActive: return "error-active";
        case BusState::kErrorWarning: return "error-warning";
        case BusState::kErrorPassive: return "error-passive";
        case BusState::kBusOff: return "bus-off";
    }
    return "?";
}

namespace {
// The state the error counters imply (can.rst thresholds), unless the controller is bus-off.
BusState state_from_counters(int tx, int rx) {
    const int worst = tx > rx ? tx : rx;
    if (worst >= err::kPassiveThreshold) return BusState::kErrorPassive;
    if (worst >= err::kWarningThreshold) return BusState::kErrorWarning;
    return BusState::kErrorActive;
}
}  // namespace

void apply_error_frame(BusErrorState& s, const CanFrame& f) {
    if (!f.is_error()) return;
    const uint32_t classes = f.id & err::kAll;
    s.error_frames++;
    if (classes & err::kAck) s.ack_errors++;
    if (classes & err::kProt) s.protocol_errors++;
    if (classes & err::kTxTimeout) s.tx_timeouts++;
    if (classes & err::kCnt) {
        s.tx_error_counter = f.data[6];
        s.rx_error_counter = f.data[7];
        if (s.state != BusState::kBusOff) s.state = state_from_counters(f.data[6], f.data[7]);
    }
    if (classes & err::kCtrl) {
        const uint8_t c = f.data[1];
        if (c & (err::kCtrlRxOverflow | err::kCtrlTxOverflow)) s.rx_overflows++;
        if (s.state != BusState::kBusOff) {
            if (c & (err::kCtrlRxPassive | err::kCtrlTxPassive)) {
                s.state = BusState::kErrorPassive;
            } else if (c & (err::kCtrlRxWarning | err::kCtrlTxWarning)) {
                if (s.state == BusState::kErrorActive) s.state = BusState::kErrorWarning;
            } else if (c & err::kCtrlActive) {
                s.state = BusState::kErrorActive;
            }
        }
    }
    if (classes & err::kBusOff) {
        s.state = BusState::kBusOff;
        s.bus_off_events++;
    }
    if (classes & err::kRestarted) {
        // A restart (ip link set canX type can restart, or restart-ms) brings the controller back
        // error-active with its counters cleared.
        s.state = BusState::kErrorActive;
        s.tx_error_counter = 0;
        s.rx_error_counter = 0;
        s.restarts++;
    }
}

}  // namespace svla::hal::can
