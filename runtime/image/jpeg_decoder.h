// svla runtime — JPEG decoding for camera frames, with libjpeg-turbo, into the caller's buffer.
//
// A decoder is created once at start-up: it reserves everything a frame up to its configured maximum
// size can need, and then decodes frame after frame without touching the heap.
//
// Two backends, the same pixels (both are libjpeg-turbo's own decoder with the same settings:
// accurate integer IDCT, fancy upsampling, RGB output):
//  * kFixedArena (default): libjpeg-turbo's libjpeg API with a memory manager of our own that hands
//    out pieces of one arena reserved at creation. No allocation per frame.
//  * kTurboJpeg: the TurboJPEG API (tjDecompress2) on a handle made once. TurboJPEG lets libjpeg's
//    own memory manager malloc its per-image pools and mallocs a row-pointer array on every call, so
//    this backend allocates per frame (docs/vision.md has the measured counts); it is kept as the
//    cross-check and for tools where the heap does not matter.
//
// Bad input is refused, never half-decoded: errors *and* warnings from libjpeg ("Premature end of
// JPEG file", "Corrupt JPEG data: N extraneous bytes", ...) stop the decode and return kCorrupt, so a
// truncated frame whose bottom would be filled with grey never reaches the policy. Frames larger than
// the configured maximum, CMYK/YCCK frames, abbreviated (tables-only) streams and progressive frames
// with more scans than max_scans are refused too.
//
// DCT-domain scaling (libjpeg's scale_num/8) decodes an image at M/8 of its size for almost the cost
// of the smaller image. UniVLA decodes at full size and lets Pillow shrink it, so full size is the
// default (exact parity); scaling is an option whose deviation docs/vision.md reports.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>

#include "kernels/base/status.h"
#include "runtime/image/rgb_image.h"

namespace svla::runtime::image {

enum class JpegBackend : uint8_t {
    kFixedArena = 0,  // libjpeg API + fixed arena: no heap allocation per frame
    kTurboJpeg = 1,   // TurboJPEG API: allocates inside libjpeg-turbo on every frame
};

struct JpegDecoderConfig {
    int max_width = 1920;
    int max_height = 1200;
    // Progressive JPEGs with more scans are refused (a crafted file with thousands of scans would
    // otherwise take seconds). Cameras write 1 (baseline) or about 10 (progressive) scans.
    int max_scans = 100;
    JpegBackend backend = JpegBackend::kFixedArena;
};

// A DCT-domain scale factor num/8 with num in 1..8 (8/8 = full size).
struct JpegScale {
    int num = 8;
    static constexpr int kDenom = 8;

    // The output size libjpeg produces for one side at this scale: ceil(size · num / 8).
    int apply(int size) const { return (size * num + kDenom - 1) / kDenom; }
    bool full_size() const { return num == kDenom; }

    // The smallest scale whose output still covers min_width × min_height, so that the following
    // resize only ever shrinks; full size when even that is too small.
    static JpegScale covering(int width, int height, int min_width, int min_height);
};

struct JpegHeader {
    int width = 0;
    int height = 0;
    int components = 0;  // 1 (grey) or 3 (YCbCr/RGB); others are refused at decode
    bool progressive = false;
};

struct DecodedFrame {
    int width = 0;   // of the decoded pixels (after DCT scaling)
    int height = 0;
    JpegHeader source;
    JpegScale scale;
};

class JpegDecoder {
public:
    static Result<JpegDecoder> create(const JpegDecoderConfig& config = {});

    JpegDecoder(JpegDecoder&&) noexcept;
    JpegDecoder& operator=(JpegDecoder&&) noexcept;
    ~JpegDecoder();

    // The header only (size, components, progressive), to size buffers or choose a scale.
    Result<JpegHeader> read_header(const uint8_t* jpeg, size_t size);

    // Decodes into `out` (capacity bytes) as packed RGB rows (stride 3·width of the output).
    // Checks the frame against the configured maximum and `capacity` before writing a pixel.
    Result<DecodedFrame> decode(const uint8_t* jpeg, size_t size, uint8_t* out, size_t capacity,
                                JpegScale scale = {});

    const JpegDecoderConfig& config() const;
    // Bytes reserved for libjpeg's working memory, and the most any frame so far has used
    // (kFixedArena only; 0 for kTurboJpeg).
    size_t arena_bytes() const;
    size_t arena_peak_bytes() const;

    struct Impl;

private:
    explicit JpegDecoder(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

// The working memory libjpeg can need for a frame of at most max_width × max_height with up to three
// components at any sampling factors, progressive included (the whole-image coefficient buffer
// dominates). Used to size the kFixedArena backend.
size_t jpeg_arena_bytes_for(int max_width, int max_height);

}  // namespace svla::runtime::image
