// svla HAL — frames and the structural JPEG check. See frame.h.
#include "hal/camera/frame.h"

#include <cstring>

namespace svla::hal::camera {

void Frame::reserve(std::size_t capacity) {
    if (capacity == capacity_) return;
    data_.reset(new std::uint8_t[capacity]);
    capacity_ = capacity;
    size_ = 0;
}

Status Frame::assign(const std::uint8_t* bytes, std::size_t n, const char* origin) {
    if (n > capacity_) {
        size_ = 0;
        return Error::make(ErrorCode::kOutOfMemory,
                           "camera frame '%s' has %zu bytes, more than the %zu-byte frame buffer (raise max_frame_bytes)",
                           origin, n, capacity_);
    }
    std::memcpy(data_.get(), bytes, n);
    size_ = n;
    std::strncpy(info.origin, origin, sizeof info.origin - 1);
    info.origin[sizeof info.origin - 1] = '\0';
    return Status();
}

Result<JpegHeader> check_jpeg(const std::uint8_t* p, std::size_t n) {
    if (n < 4) return Error::make(ErrorCode::kCorrupt, "JPEG: only %zu bytes", n);
    if (p[0] != 0xFF || p[1] != 0xD8) {
        const bool png = n >= 4 && p[0] == 0x89 && p[1] == 'P' && p[2] == 'N' && p[3] == 'G';
        return Error::make(ErrorCode::kCorrupt, "JPEG: does not start with SOI (FF D8) but %02X %02X%s", p[0], p[1],
                           png ? " — this is a PNG" : "");
    }
    JpegHeader header;
    bool have_frame = false;
    std::size_t i = 2;
    for (;;) {
        // Markers may be preceded by fill bytes 0xFF (T.81 B.1.1.2).
        if (i >= n || p[i] != 0xFF) return Error::make(ErrorCode::kCorrupt, "JPEG: expected a marker at byte %zu", i);
        while (i < n && p[i] == 0xFF) ++i;
        if (i >= n) return Error::make(ErrorCode::kCorrupt, "JPEG: truncated inside a marker at byte %zu", i);
        const std::uint8_t marker = p[i++];
        if (marker == 0xD9) return Error(ErrorCode::kCorrupt, "JPEG: EOI before any scan");
        if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;  // TEM, RSTn: no length
        if (i + 2 > n) return Error::make(ErrorCode::kCorrupt, "JPEG: truncated segment length at byte %zu", i);
        const std::size_t length = (std::size_t(p[i]) << 8) | p[i + 1];
        if (length < 2 || i + length > n) {
            return Error::make(ErrorCode::kCorrupt, "JPEG: segment FF %02X at byte %zu claims %zu bytes, %zu remain", marker,
                               i - 2, length, n - i);
        }
        const bool sof = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
        if (sof) {
            if (length < 8) return Error::make(ErrorCode::kCorrupt, "JPEG: frame header of %zu bytes", length);
            header.height = static_cast<std::uint16_t>((p[i + 3] << 8) | p[i + 4]);
            header.width = static_cast<std::uint16_t>((p[i + 5] << 8) | p[i + 6]);
            header.components = p[i + 7];
            header.progressive = marker == 0xC2 || marker == 0xC6 || marker == 0xCA || marker == 0xCE;
            if (header.width == 0 || header.height == 0 || header.components == 0) {
                return Error::make(ErrorCode::kCorrupt, "JPEG: frame header says %ux%u with %u components", header.width,
                                   header.height, header.components);
            }
            if (length != 8 + 3u * header.components) {
                return Error::make(ErrorCode::kCorrupt, "JPEG: frame header length %zu does not fit %u components", length,
                                   header.components);
            }
            have_frame = true;
        }
        i += length;
        if (marker == 0xDA) break;  // start of scan: entropy-coded data follows
    }
    if (!have_frame) return Error(ErrorCode::kCorrupt, "JPEG: scan before any frame header (SOF)");
    // The end: EOI, possibly followed by zero padding some cameras add.
    std::size_t end = n;
    while (end > i && p[end - 1] == 0x00) --end;
    if (end < i + 2 || p[end - 2] != 0xFF || p[end - 1] != 0xD9) {
        return Error::make(ErrorCode::kCorrupt, "JPEG: no EOI (FF D9) at the end — truncated after %zu bytes?", n);
    }
    if (end - 2 == i) return Error(ErrorCode::kCorrupt, "JPEG: no scan data");
    return header;
}

}  // namespace svla::hal::camera
