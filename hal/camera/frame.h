// svla HAL — camera frames: fixed-size JPEG buffers, their timestamps, and the sources that fill them.
//
// A source hands out compressed JPEG frames; decoding is the vision code's job (runtime/image), so
// hal/ only checks that a frame is structurally a JPEG (markers, a frame header with a size, scan
// data, an end marker) before anyone downstream trusts it. Buffers are sized once
// (max_frame_bytes) and reused: reading a frame never allocates.
//
// Newest-frame semantics: newest() gives the most recent frame the source has that the caller has
// not seen, skipping older ones — a policy step wants the present, not a backlog.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>

#include "kernels/base/status.h"

namespace svla::hal::camera {

struct FrameInfo {
    std::uint64_t sequence = 0;    // per source, increasing; gaps mean frames were skipped
    std::int64_t stamp_ns = 0;     // when the image was taken (source time: DDS header, replay schedule)
    std::int64_t arrival_ns = 0;   // steady-clock time the source got it
    std::uint16_t width = 0;       // from the JPEG frame header
    std::uint16_t height = 0;
    std::uint8_t components = 0;   // 1 grey, 3 colour
    char origin[96] = {};          // file name or topic, for messages
};

class Frame {
public:
    Frame() = default;
    explicit Frame(std::size_t capacity) { reserve(capacity); }
    // Allocates the buffer (start-up only).
    void reserve(std::size_t capacity);

    // Copies n bytes in; kOutOfMemory (frame left empty) when n exceeds the capacity.
    Status assign(const std::uint8_t* bytes, std::size_t n, const char* origin);
    std::uint8_t* buffer() { return data_.get(); }
    void set_size(std::size_t n) { size_ = n; }

    const std::uint8_t* data() const { return data_.get(); }
    std::size_t size() const { return size_; }
    std::size_t capacity() const { return capacity_; }
    FrameInfo info;

private:
    std::unique_ptr<std::uint8_t[]> data_;
    std::size_t size_ = 0;
    std::size_t capacity_ = 0;
};

// What a structural JPEG check found.
struct JpegHeader {
    std::uint16_t width = 0, height = 0;
    std::uint8_t components = 0;
    bool progressive = false;
};

// Walks the JPEG markers (ITU-T T.81 Annex B): SOI first, well-formed segments up to the first SOS,
// a frame header (SOF0..SOF15 except DHT/JPG/DAC) with non-zero size, scan data and EOI at the end
// (trailing zero padding allowed). kCorrupt with the offset and what was wrong otherwise.
Result<JpegHeader> check_jpeg(const std::uint8_t* bytes, std::size_t n);

class FrameSource {
public:
    virtual ~FrameSource() = default;
    // The newest frame not yet returned at time now_ns (the caller's steady clock, or a simulated
    // one), into `out` (whose capacity must hold it): true when `out` got a new frame, false when
    // there is nothing newer. Pacing belongs to the source: a replayed file list or directory
    // decides from now_ns which frame is due (and stamps arrival_ns with it); a live source (DDS)
    // ignores it. Errors: kNotFound (a file is missing, or the source has ended), kOutOfMemory (a
    // frame is bigger than the frame buffers), kCorrupt (not a JPEG), kIo.
    virtual Result<bool> newest(Frame* out, std::int64_t now_ns) = 0;
    virtual const char* name() const = 0;
};

}  // namespace svla::hal::camera
