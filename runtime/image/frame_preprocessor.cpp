// One camera frame to the VQ encoder's input (see frame_preprocessor.h).
#include "runtime/image/frame_preprocessor.h"

#include <chrono>
#include <cstring>

#include "runtime/image/emu3_pixels.h"

namespace svla::runtime::image {
namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void rotate_180(RgbView src, RgbMutableView dst) {
    for (int y = 0; y < src.height; y++) {
        const uint8_t* s = src.row(y);
        uint8_t* d = dst.row(src.height - 1 - y);
        for (int x = 0; x < src.width; x++) std::memcpy(d + 3 * (src.width - 1 - x), s + 3 * x, 3);
    }
}

}  // namespace

FramePreprocessor::FramePreprocessor(const FrameConfig& config, JpegDecoder decoder, BicubicResizer resizer)
    : config_(config), decoder_(std::move(decoder)), resizer_(std::move(resizer)) {}

Result<FramePreprocessor> FramePreprocessor::create(const FrameConfig& config) {
    if (config.width <= 0 || config.height <= 0 || config.width % 8 || config.height % 8)
        return Error::make(ErrorCode::kInvalidArgument, "frame: VQ input %dx%d must be a positive multiple of 8",
                           config.width, config.height);
    JpegDecoderConfig jc;
    jc.max_width = config.max_input_width;
    jc.max_height = config.max_input_height;
    jc.backend = config.jpeg_backend;
    SVLA_ASSIGN_OR_RETURN(JpegDecoder decoder, JpegDecoder::create(jc));
    const bool two_stage = config.pre_width > 0 && (config.pre_width != config.width || config.pre_height != config.height);
    if (config.pre_width < 0 || config.pre_height < 0 || (config.pre_width > 0) != (config.pre_height > 0))
        return Error::make(ErrorCode::kInvalidArgument, "frame: first resize %dx%d: give both sides or neither", config.pre_width,
                           config.pre_height);
    // parse_crop_box's rule; the box is clamped to each frame later.
    if (config.has_crop && (config.crop[2] <= config.crop[0] || config.crop[3] <= config.crop[1]))
        return Error::make(ErrorCode::kInvalidArgument, "frame: crop box %d,%d,%d,%d: right/bottom must be greater than left/top",
                           config.crop[0], config.crop[1], config.crop[2], config.crop[3]);
    const int final_in_w = two_stage ? config.pre_width : config.max_input_width;
    const int final_in_h = two_stage ? config.pre_height : config.max_input_height;
    SVLA_ASSIGN_OR_RETURN(BicubicResizer resizer, BicubicResizer::create(final_in_w, final_in_h, config.width, config.height));
    FramePreprocessor p(config, std::move(decoder), std::move(resizer));
    if (two_stage) {
        SVLA_ASSIGN_OR_RETURN(BicubicResizer first, BicubicResizer::create(config.max_input_width, config.max_input_height,
                                                                            config.pre_width, config.pre_height));
        p.pre_resizer_.emplace(std::move(first));
        p.pre_.assign(packed_rgb_bytes(config.pre_width, config.pre_height), 0);
    }
    const size_t max_frame = packed_rgb_bytes(config.max_input_width, config.max_input_height);
    p.decoded_.assign(max_frame, 0);
    if (config.rotate_180) p.rotated_.assign(max_frame, 0);
    p.resized_.assign(packed_rgb_bytes(config.width, config.height), 0);
    return p;
}

Status FramePreprocessor::from_jpeg(const uint8_t* jpeg, size_t size, float* chw, size_t chw_floats) {
    const auto t0 = std::chrono::steady_clock::now();
    JpegScale scale;
    if (config_.dct_prescale) {
        SVLA_ASSIGN_OR_RETURN(JpegHeader h, decoder_.read_header(jpeg, size));
        scale = JpegScale::covering(h.width, h.height, config_.width, config_.height);
    }
    SVLA_ASSIGN_OR_RETURN(DecodedFrame f, decoder_.decode(jpeg, size, decoded_.data(), decoded_.size(), scale));
    decoded_width_ = f.width;
    decoded_height_ = f.height;
    timing_.decode_ms = ms_since(t0);
    return finish(decoded(), chw, chw_floats);
}

Status FramePreprocessor::from_rgb(RgbView frame, float* chw, size_t chw_floats) {
    timing_.decode_ms = 0;
    if (!frame.data || frame.width <= 0 || frame.height <= 0 || frame.stride < frame.width * kRgbChannels)
        return Error(ErrorCode::kInvalidArgument, "frame: empty RGB image or row stride shorter than a row");
    if (frame.width > config_.max_input_width || frame.height > config_.max_input_height)
        return Error::make(ErrorCode::kInvalidArgument, "frame: RGB image %dx%d is larger than the configured maximum %dx%d",
                           frame.width, frame.height, config_.max_input_width, config_.max_input_height);
    return finish(frame, chw, chw_floats);
}

Status FramePreprocessor::finish(RgbView frame, float* chw, size_t chw_floats) {
    if (!chw || chw_floats < output_floats())
        return Error::make(ErrorCode::kInvalidArgument, "frame: output holds %zu floats, needs %zu", chw_floats,
                           output_floats());
    auto t0 = std::chrono::steady_clock::now();
    if (config_.rotate_180) {
        const RgbMutableView r = packed_rgb(rotated_.data(), frame.width, frame.height);
        rotate_180(frame, r);
        frame = r;
    }
    if (config_.has_crop) {
        // PIL crop of the clamped box; a box that clamps to nothing is no crop (crop_then_resize).
        auto clamp = [](int v, int hi) { return v < 0 ? 0 : v > hi ? hi : v; };
        const int l = clamp(config_.crop[0], frame.width), r = clamp(config_.crop[2], frame.width);
        const int t = clamp(config_.crop[1], frame.height), b = clamp(config_.crop[3], frame.height);
        if (r > l && b > t) frame = RgbView{frame.row(t) + 3 * l, r - l, b - t, frame.stride};
    }
    const RgbMutableView out = packed_rgb(resized_.data(), config_.width, config_.height);
    if (pre_resizer_) {
        // The server's resize, then the processor's smart_resize to the factor-8 grid.
        const RgbMutableView mid = packed_rgb(pre_.data(), config_.pre_width, config_.pre_height);
        SVLA_TRY(pre_resizer_->resize(frame, mid));
        SVLA_TRY(resizer_.resize(RgbView{mid.data, mid.width, mid.height, mid.stride}, out));
    } else {
        SVLA_TRY(resizer_.resize(frame, out));
    }
    timing_.resize_ms = ms_since(t0);
    t0 = std::chrono::steady_clock::now();
    emu3_normalize_chw(out, chw);
    timing_.normalize_ms = ms_since(t0);
    return {};
}

}  // namespace svla::runtime::image
