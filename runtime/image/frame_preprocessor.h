// svla runtime — one camera frame to the Emu3 VQ encoder's input, in fixed memory.
//
//   JPEG bytes ─► decode (libjpeg-turbo) ─┐
//   raw RGB frame ────────────────────────┴► [rotate 180°] ─► [crop] ─► Pillow bicubic resize
//                                            ─► [second Pillow bicubic resize] ─► [−1, 1] CHW float
//
// This is UniVLA's path (PIL Image.resize((W, H)) then Emu3VisionVQImageProcessor), value for value.
// StructVLA's real-robot server adds an optional crop box before its resize, and resizes to a size
// (240×135) that the Emu3 processor's smart_resize then resizes again to its factor-8 grid (240×136):
// pre_width × pre_height is the server's resize, width × height the processor's.
// Everything is reserved by create(); from_jpeg / from_rgb allocate nothing.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/image/jpeg_decoder.h"
#include "runtime/image/resize.h"
#include "runtime/image/rgb_image.h"

namespace svla::runtime::image {

struct FrameConfig {
    int width = 200;   // the VQ encoder's input size (200×200 LIBERO/CALVIN static, 256×256 Bridge,
    int height = 200;  // 80×80 CALVIN gripper); a multiple of 8
    int max_input_width = 1920;   // largest camera frame accepted
    int max_input_height = 1200;
    // LIBERO renders upside down; UniVLA's wrapper flips img[::-1, ::-1] before the resize.
    bool rotate_180 = false;
    // real_experiments_server.py crop_then_resize: crop (left, top, right, bottom) before the resize,
    // each clamped to the frame; no crop when the clamped box is empty.
    bool has_crop = false;
    int crop[4] = {0, 0, 0, 0};
    // The wrapper's own PIL resize when the processor's smart_resize changes its size (0: the wrapper
    // resizes straight to width × height, as LIBERO and Bridge do).
    int pre_width = 0;
    int pre_height = 0;
    // JPEG only: decode at the smallest DCT scale M/8 that still covers width × height, then resize.
    // Faster, but not bit-identical to UniVLA's full-size decode (docs/vision.md has the deviation).
    bool dct_prescale = false;
    JpegBackend jpeg_backend = JpegBackend::kFixedArena;
};

struct FrameTiming {
    double decode_ms = 0;
    double resize_ms = 0;
    double normalize_ms = 0;
};

class FramePreprocessor {
public:
    static Result<FramePreprocessor> create(const FrameConfig& config);

    // The floats one frame fills: 3 · height · width (planes R, G, B).
    size_t output_floats() const { return static_cast<size_t>(3) * config_.width * config_.height; }

    Status from_jpeg(const uint8_t* jpeg, size_t size, float* chw, size_t chw_floats);
    Status from_rgb(RgbView frame, float* chw, size_t chw_floats);

    // The last frame as decoded (before the rotation) and after the resize, for logs and checks.
    RgbView decoded() const { return packed_rgb(decoded_.data(), decoded_width_, decoded_height_); }
    RgbView resized() const { return packed_rgb(resized_.data(), config_.width, config_.height); }
    const FrameTiming& timing() const { return timing_; }
    const FrameConfig& config() const { return config_; }
    JpegDecoder& decoder() { return decoder_; }

private:
    FramePreprocessor(const FrameConfig& config, JpegDecoder decoder, BicubicResizer resizer);
    Status finish(RgbView frame, float* chw, size_t chw_floats);

    FrameConfig config_;
    JpegDecoder decoder_;
    BicubicResizer resizer_;      // to width × height (from pre_ when there is a second resize)
    std::optional<BicubicResizer> pre_resizer_;  // to pre_width × pre_height
    std::vector<uint8_t> pre_;    // pre_width × pre_height
    std::vector<uint8_t> decoded_;  // max_input frame
    std::vector<uint8_t> rotated_;  // max_input frame, used when rotate_180
    std::vector<uint8_t> resized_;  // width × height
    int decoded_width_ = 0, decoded_height_ = 0;
    FrameTiming timing_;
};

}  // namespace svla::runtime::image
