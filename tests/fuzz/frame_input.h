// svla fuzzing — turning fuzzer bytes into CAN frames: each frame is
//   [id_lo, id_hi, flags, len, data[len]]   (flags bit 0: 29-bit id, bit 1: RTR, bit 2: FD)
// with the id limited to its width and len to 0..64. A short tail becomes a short frame.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "hal/can/can_frame.h"
#include "hal/canopen/pdo.h"

namespace svla::fuzz {

struct FrameReader {
    const uint8_t* p;
    size_t n;
    bool next(hal::can::CanFrame& f) {
        if (n < 4) return false;
        f = hal::can::CanFrame{};
        const uint32_t raw = static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8;
        const uint8_t flags = p[2];
        size_t len = p[3] % 65;
        p += 4;
        n -= 4;
        if (len > n) len = n;
        f.id = (flags & 1) ? ((raw * 0x9E37u) & hal::can::CanFrame::kEffMask) | hal::can::CanFrame::kEffFlag
                           : raw & hal::can::CanFrame::kSffMask;
        if (flags & 2) f.id |= hal::can::CanFrame::kRtrFlag;
        if (flags & 4) f.flags = hal::can::CanFrame::kFd;
        f.len = static_cast<uint8_t>(len);
        std::memcpy(f.data, p, len);
        p += len;
        n -= len;
        return true;
    }
};

// Two process images compared field by field (the struct has padding, which copies need not keep).
inline bool same_image(const hal::canopen::DriveProcessData& a, const hal::canopen::DriveProcessData& b) {
    return a.controlword == b.controlword && a.modes_of_operation == b.modes_of_operation &&
           a.target_position == b.target_position && a.target_velocity == b.target_velocity &&
           a.target_torque == b.target_torque && a.statusword == b.statusword &&
           a.modes_of_operation_display == b.modes_of_operation_display &&
           a.position_actual_value == b.position_actual_value && a.velocity_actual_value == b.velocity_actual_value &&
           a.torque_actual_value == b.torque_actual_value &&
           a.following_error_actual_value == b.following_error_actual_value && a.error_code == b.error_code;
}

}  // namespace svla::fuzz
