// PDO decoding: any mapping the master accepts, any frame. Unpacking never reads past the frame,
// refuses every length but the mapped one, leaves the image untouched when it refuses, and what
// it accepts packs back to the same bytes.
#include <cstdlib>
#include <cstring>

#include "hal/canopen/cia402.h"
#include "hal/canopen/pdo.h"
#include "tests/fuzz/frame_input.h"

using namespace svla::hal;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (size < 1) return 0;
    // The first byte picks up to 4 TPDO objects from the master's table.
    static const canopen::PdoMapEntry kObjects[] = {
        {canopen::od402::kStatusword, 0, 16},          {canopen::od402::kPositionActualValue, 0, 32},
        {canopen::od402::kVelocityActualValue, 0, 32}, {canopen::od402::kTorqueActualValue, 0, 16},
        {canopen::od402::kModesOfOperationDisplay, 0, 8}, {canopen::od402::kErrorCode, 0, 16},
        {canopen::od402::kFollowingErrorActualValue, 0, 32}, {canopen::od402::kStatusword, 0, 16},
    };
    canopen::PdoMapping m;
    int bits = 0;
    for (int k = 0; k < 4; k++) {
        const canopen::PdoMapEntry& e = kObjects[(data[0] >> (2 * k)) & 7];
        if (bits + e.bits > 64) break;
        m.add(e.index, e.sub, e.bits);
        bits += e.bits;
    }
    if (!canopen::validate_master_mapping(m, false).ok()) return 0;
    svla::fuzz::FrameReader in{data + 1, size - 1};
    can::CanFrame f;
    canopen::DriveProcessData d;
    while (in.next(f)) {
        const canopen::DriveProcessData before = d;
        svla::Status s = canopen::unpack_tpdo(m, f, d);
        if (!s.ok()) {
            if (!svla::fuzz::same_image(before, d)) std::abort();  // refused, yet changed
            continue;
        }
        if (f.len != m.bytes() || f.is_fd() || f.is_remote() || f.is_extended()) std::abort();
        // Accepted: packing the same objects gives the same bytes.
        uint8_t out[8];
        const uint8_t n = canopen::pack_pdo(m, out, [&](const canopen::PdoMapEntry& e) -> uint64_t {
            return canopen::read_process_object(d, *canopen::find_process_object(e.index, e.sub));
        });
        if (n != f.len || std::memcmp(out, f.data, n) != 0) std::abort();
    }
    return 0;
}
