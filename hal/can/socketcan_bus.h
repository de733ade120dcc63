// svla HAL — Linux SocketCAN: one CAN_RAW socket bound to one interface (can0, vcan0).
//
// Non-blocking socket, kernel receive filters (CAN_RAW_FILTER), error frames (CAN_RAW_ERR_FILTER:
// bus-off, error passive, ACK errors, restarts), per-frame kernel receive time (SO_TIMESTAMP), a
// receive-queue drop counter (SO_RXQ_OVFL), TX back-pressure (ENOBUFS from a full device queue,
// EAGAIN from a full socket buffer: both wait briefly with poll(POLLOUT), then fail) and optional
// CAN FD (CAN_RAW_FD_FRAMES). See docs/hal.md and can.rst in the kernel documentation.
#pragma once

#include "hal/can/can_bus.h"

namespace svla::hal::can {

struct SocketCanOptions {
    bool fd = false;                         // CAN FD frames (the interface MTU must be 72)
    uint32_t error_mask = err::kDefaultMask;  // error frame classes to receive
    int64_t tx_wait_ns = 200'000;            // how long send() waits for room in a full TX queue
    bool receive_own = false;                // CAN_RAW_RECV_OWN_MSGS
    bool loopback = true;                    // CAN_RAW_LOOPBACK: other local sockets see our frames
};

class SocketCanBus final : public CanBus {
public:
    SocketCanBus() = default;
    ~SocketCanBus() override;
    SocketCanBus(const SocketCanBus&) = delete;
    SocketCanBus& operator=(const SocketCanBus&) = delete;

    // Opens and binds a raw socket on `iface`. kUnsupported when the kernel has no CAN (EAFNOSUPPORT:
    // "CONFIG_CAN is not set"), kNotFound when there is no such interface.
    Status open(const char* iface, const SocketCanOptions& options = {});
    void close();
    bool is_open() const { return fd_ >= 0; }
    int fd() const { return fd_; }

    Status send(const CanFrame& f) override;
    Result<bool> receive(CanFrame& f) override;
    Result<bool> wait_readable(int64_t deadline_ns) override;
    Status set_filters(const CanFilter* filters, int n) override;
    Status set_error_mask(uint32_t classes) override;
    const BusErrorState& error_state() const override { return state_; }
    Clock& clock() override { return monotonic_clock(); }
    const char* name() const override { return name_; }

    // Frames the kernel dropped from this socket's receive queue (SO_RXQ_OVFL), total.
    uint32_t rx_queue_drops() const { return rxq_drops_; }

private:
    Status write_frame(const void* buf, size_t n, const CanFrame& f);

    int fd_ = -1;
    char name_[16] = {};
    SocketCanOptions options_;
    BusErrorState state_;
    uint32_t rxq_drops_ = 0;
};

}  // namespace svla::hal::can
