// svla HAL — one CAN or CAN FD frame, laid out like SocketCAN's can_id so conversions are trivial.
#pragma once

#include <cstdint>
#include <cstring>

namespace svla::hal::can {

struct CanFrame {
    // can_id flags and masks, the same bits as <linux/can.h>.
    static constexpr uint32_t kEffFlag = 0x80000000u;  // 29-bit identifier
    static constexpr uint32_t kRtrFlag = 0x40000000u;  // remote transmission request
    static constexpr uint32_t kErrFlag = 0x20000000u;  // error frame (class bits in the id)
    static constexpr uint32_t kSffMask = 0x000007FFu;
    static constexpr uint32_t kEffMask = 0x1FFFFFFFu;
    static constexpr uint32_t kErrMask = 0x1FFFFFFFu;

    // flags, the same bits as canfd_frame.flags plus kFd to say the frame is CAN FD at all.
    static constexpr uint8_t kBrs = 0x01;  // bit-rate switch
    static constexpr uint8_t kEsi = 0x02;  // error state indicator
    static constexpr uint8_t kFd = 0x04;   // CANFD_FDF: a CAN FD frame

    static constexpr uint8_t kMaxClassicLen = 8;
    static constexpr uint8_t kMaxFdLen = 64;

    uint32_t id = 0;    // identifier plus kEffFlag / kRtrFlag / kErrFlag
    uint8_t len = 0;    // payload bytes: 0..8 classic, 0..64 FD (one of the FD lengths)
    uint8_t flags = 0;  // kFd, kBrs, kEsi
    uint8_t data[kMaxFdLen] = {};
    // Receive time [ns] on the bus's time base: kernel SO_TIMESTAMP (CLOCK_REALTIME) for SocketCAN,
    // the bus clock for SimBus. 0 on frames that were never received.
    int64_t timestamp_ns = 0;

    bool is_error() const { return (id & kErrFlag) != 0; }
    bool is_extended() const { return (id & kEffFlag) != 0; }
    bool is_remote() const { return (id & kRtrFlag) != 0; }
    bool is_fd() const { return (flags & kFd) != 0; }
    // The identifier without flags (11 or 29 bits).
    uint32_t ident() const { return is_extended() ? (id & kEffMask) : (id & kSffMask); }

    // A classic data frame with an 11-bit identifier.
    static CanFrame make(uint32_t ident, const uint8_t* bytes, uint8_t n) {
        CanFrame f;
        f.id = ident & kSffMask;
        f.len = n > kMaxClassicLen ? kMaxClassicLen : n;
        if (f.len) std::memcpy(f.data, bytes, f.len);
        return f;
    }
};

// CAN FD lengths are 0..8, 12, 16, 20, 24, 32, 48, 64.
inline bool is_valid_fd_len(uint8_t len) {
    return len <= 8 || len == 12 || len == 16 || len == 20 || len == 24 || len == 32 || len == 48 ||
           len == 64;
}

// A frame is well-formed when its length fits its kind; error frames carry 8 bytes.
inline bool is_well_formed(const CanFrame& f) {
    if (f.is_fd()) return !f.is_remote() && !f.is_error() && is_valid_fd_len(f.len);
    if (f.is_error()) return f.len == 8;
    return f.len <= CanFrame::kMaxClassicLen;
}

}  // namespace svla::hal::can
