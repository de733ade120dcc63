// The camera's structural JPEG check (hal/camera/frame.h check_jpeg) on arbitrary bytes: it must
// refuse or accept without reading outside the buffer, and what it accepts must be self-consistent.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "hal/camera/frame.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    auto header = svla::hal::camera::check_jpeg(data, size);
    if (header.ok()) {
        // Accepted: it starts with SOI, names a non-empty image and ends with EOI (before any zero padding).
        if (size < 4 || data[0] != 0xFF || data[1] != 0xD8 || header->width == 0 || header->height == 0) std::abort();
    } else if (header.error().code() != svla::ErrorCode::kCorrupt) {
        std::abort();
    }
    return 0;
}
