// svla HAL — a CAN bus as the CANopen master and the simulated drives see it.
//
// Implementations: SocketCanBus (a raw socket on can0/vcan0), SimBus endpoints (in one process or
// across processes), and decorators (RecordingBus writes a candump log). All calls are
// non-blocking except wait_readable; none allocates after open.
#pragma once

#include <cstdint>

#include "hal/can/can_frame.h"
#include "hal/can/clock.h"
#include "kernels/base/status.h"

namespace svla::hal::can {

// A receive filter with CAN_RAW_FILTER semantics: a frame passes when (frame.id & mask) ==
// (id & mask); kInvert in id inverts the match (CAN_INV_FILTER).
struct CanFilter {
    static constexpr uint32_t kInvert = 0x20000000u;  // CAN_INV_FILTER
    uint32_t id = 0;
    uint32_t mask = 0;
};
bool filter_matches(const CanFilter& f, uint32_t frame_id);

// Error frame classes, the bits of <linux/can/error.h> (set in CanFrame::id with kErrFlag).
namespace err {
constexpr uint32_t kTxTimeout = 0x001;   // CAN_ERR_TX_TIMEOUT
constexpr uint32_t kLostArb = 0x002;     // CAN_ERR_LOSTARB, data[0]
constexpr uint32_t kCtrl = 0x004;        // CAN_ERR_CRTL, data[1]
constexpr uint32_t kProt = 0x008;        // CAN_ERR_PROT, data[2] type, data[3] location
constexpr uint32_t kTrx = 0x010;         // CAN_ERR_TRX, data[4]
constexpr uint32_t kAck = 0x020;         // CAN_ERR_ACK: no ACK on transmission
constexpr uint32_t kBusOff = 0x040;      // CAN_ERR_BUSOFF
constexpr uint32_t kBusError = 0x080;    // CAN_ERR_BUSERROR
constexpr uint32_t kRestarted = 0x100;   // CAN_ERR_RESTARTED
constexpr uint32_t kCnt = 0x200;         // CAN_ERR_CNT: data[6] TX, data[7] RX error counter
constexpr uint32_t kAll = 0x1FFFFFFF;    // CAN_ERR_MASK
// data[1] controller status
constexpr uint8_t kCtrlRxOverflow = 0x01;
constexpr uint8_t kCtrlTxOverflow = 0x02;
constexpr uint8_t kCtrlRxWarning = 0x04;
constexpr uint8_t kCtrlTxWarning = 0x08;
constexpr uint8_t kCtrlRxPassive = 0x10;
constexpr uint8_t kCtrlTxPassive = 0x20;
constexpr uint8_t kCtrlActive = 0x40;
// What the master asks for by default: the classes that change what it may do.
constexpr uint32_t kDefaultMask = kTxTimeout | kCtrl | kProt | kAck | kBusOff | kRestarted | kCnt;
// Error counter thresholds (can.rst).
constexpr int kWarningThreshold = 96;
constexpr int kPassiveThreshold = 128;
constexpr int kBusOffThreshold = 256;
}  // namespace err

// A well-formed error frame of the given classes with data (data may be null: zeros).
CanFrame make_error_frame(uint32_t classes, const uint8_t* data8 = nullptr);

enum class BusState : uint8_t { kErrorActive, kErrorWarning, kErrorPassive, kBusOff };
const char* bus_state_name(BusState s);

// What a bus has reported through error frames and its own send path.
struct BusErrorState {
    BusState state = BusState::kErrorActive;
    uint8_t tx_error_counter = 0;
    uint8_t rx_error_counter = 0;
    uint32_t error_frames = 0;
    uint32_t ack_errors = 0;
    uint32_t protocol_errors = 0;
    uint32_t bus_off_events = 0;
    uint32_t restarts = 0;
    uint32_t rx_overflows = 0;      // controller or socket receive queue overflows (frames lost)
    uint32_t tx_timeouts = 0;
    uint32_t tx_backpressure = 0;   // sends refused with ENOBUFS/EAGAIN after waiting
    uint32_t malformed_frames = 0;  // frames the bus dropped because their length was impossible
};
// Folds one error frame into the state (bus-off, error passive, restarts, counters).
void apply_error_frame(BusErrorState& state, const CanFrame& f);

class CanBus {
public:
    virtual ~CanBus() = default;

    // Queues one frame for transmission without blocking for long: when the TX queue is full
    // (ENOBUFS/EAGAIN) it waits up to the bus's TX timeout for room, then fails with kIo.
    // Fails with kDevice while the controller is bus-off, kInvalidArgument for malformed frames.
    virtual Status send(const CanFrame& f) = 0;
    // Reads one frame when one is waiting: true and f filled, or false. Error frames (when asked
    // for with set_error_mask) come through here too, after updating error_state().
    virtual Result<bool> receive(CanFrame& f) = 0;
    // Blocks until a frame can be read (true) or until deadline_ns on clock() (false).
    virtual Result<bool> wait_readable(int64_t deadline_ns) = 0;
    // Replaces the receive filters (n = 0: receive nothing). At most kMaxFilters.
    virtual Status set_filters(const CanFilter* filters, int n) = 0;
    // Which error frame classes to receive (err::k*; 0 = none, the default).
    virtual Status set_error_mask(uint32_t classes) = 0;
    virtual const BusErrorState& error_state() const = 0;
    virtual Clock& clock() = 0;
    // The interface name as candump prints it ("can0", "vcan0", "sim0").
    virtual const char* name() const = 0;

    static constexpr int kMaxFilters = 64;
};

}  // namespace svla::hal::can
