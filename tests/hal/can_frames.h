// svla tests — writing CAN frames as literals: frame(0x181, {0x27, 0x02, 0, 0, 0, 0}).
#pragma once

#include <cstdint>
#include <initializer_list>

#include "hal/can/can_frame.h"

namespace svla::test {

inline hal::can::CanFrame frame(uint32_t id, std::initializer_list<uint8_t> bytes) {
    hal::can::CanFrame f;
    f.id = id;
    f.len = static_cast<uint8_t>(bytes.size());
    int i = 0;
    for (uint8_t b : bytes) f.data[i++] = b;
    return f;
}

}  // namespace svla::test
