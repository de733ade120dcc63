// svla runtime — the Emu3 VQ decoder: a grid of codebook indices → one RGB image (what the world
// model foresees, drawn).
//
//   codes [h, w] ─► codebook vectors zq ─► post_quant_conv (causal 3×1×1) = z
//   ─► temporal stack on z and zq alike (Emu3 concatenates them along the batch): time_res_stack
//      (BatchNorm3d eval, causal 3×3×3), then log2(T) temporal upsamples (nearest ×2 in time, causal
//      3×3×3, swish)
//   ─► 2-D stack of frame 0: conv_in, mid (ResBlock, attention, ResBlock), levels from the top down
//      of num_res_blocks + 1 ResBlocks (attention at the attention levels) and a nearest ×2 upsample
//      with a 3×3 convolution, norm_out, swish, conv_out ─► [3, 8h, 8w] in about [−1, 1]
//
// exactly Emu3VisionVQModel.decode of one image (a [B, h, w] grid returns video[:, 0]). Every norm of
// the 2-D stack is Emu3's SpatialNorm: GroupNorm(x)·conv_y(zq↑) + conv_b(zq↑), zq being the temporal
// stack's output of the codebook vectors, nearest-resized to the map. conv_y and conv_b are 1×1, so
// they run at the code grid's size and their outputs are what is resized (the same values).
//
// Only frame 0 is computed: every temporal layer is causal (two zero frames in front, none behind)
// and the upsamples repeat frames, so frame 0 of each layer's output reads only frame 0 of its input
// and the zero padding. Frames 1..T−1, which Emu3 computes and then drops for an image, would cost T−1
// more passes through the 2-D stack. The peer test (tests/peers/vq_decoder_torch_peer.py) checks this
// against Emu3's literal 4-frame path.
//
// Memory: planned once for the code grid (runtime/arena.h's plan_buffers: the temporal stage's frame
// buffers and the 2-D stack's maps share bytes), reserved by create(); decode() allocates nothing.
// Feature maps are the encoder's bordered channel planes (vq_encoder.h, docs/vision.md) and every
// convolution, norm and attention product is a kernels/ vision-table call, as in the encoder.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/arena.h"
#include "runtime/parallel.h"
#include "runtime/vq/vq_config.h"
#include "runtime/vq/vq_decoder_weights.h"

namespace svla::runtime::vq {

struct VqDecoderOptions {
    int code_width = 0;   // the code grid this decoder is planned for (the image is 8× it for Emu3)
    int code_height = 0;
    // How the work is split over threads (runtime/parallel.h), as for the encoder; the image does not
    // depend on the split. Default: the caller's thread alone.
    ParallelFor parallel;
};

// Wall time of the last decode, by stage.
struct VqDecodeTiming {
    double total_ms = 0;
    double temporal_ms = 0;  // codebook lookup, post_quant_conv, temporal stack
    double spatial_ms = 0;   // conv_in … conv_out
};

class VqDecoder {
public:
    static Result<VqDecoder> create(const VqConfig& config, const VqDecoderWeights& weights,
                                    const VqDecoderOptions& options);

    VqDecoder(VqDecoder&&) noexcept;
    VqDecoder& operator=(VqDecoder&&) noexcept;
    ~VqDecoder();

    int code_width() const;
    int code_height() const;
    int width() const;  // code_width × spatial factor
    int height() const;
    size_t code_count() const { return static_cast<size_t>(code_width()) * code_height(); }
    size_t image_floats() const { return static_cast<size_t>(3) * width() * height(); }

    // codes (code_height × code_width, row-major, each in 0 .. codebook_size − 1) → image(). A code
    // out of range is refused with its position; nothing is computed then.
    Status decode(const int32_t* codes, size_t n_codes);

    // The last decode's image: CHW floats, 3 planes of height × width, before postprocessing.
    const float* image() const;

    const VqConfig& config() const;
    const VqDecodeTiming& timing() const;
    size_t arena_bytes() const;
    // The arena plan (name, offset, size, lifetime of every buffer), for reports and tests.
    const std::vector<PlannedBuffer>& arena_plan() const;
    // Multiply-adds × 2 of one decode.
    double flops_per_image() const;

    struct Impl;

private:
    explicit VqDecoder(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

// Emu3VisionVQImageProcessor.postprocess of one CHW image to packed RGB8 (HWC), in its arithmetic:
// x' = (x − (−1)) / 2 in float32 (normalize with the inverse mean −m/s = −1 and std 1/s = 2), then
// rescale by 1 / (1/255) = 255 in float64 cast to float32, clip to [0, 255], cast to uint8
// (truncation toward zero, as numpy's astype does). NaN becomes 0.
void emu3_postprocess_rgb8(const float* chw, int width, int height, uint8_t* rgb);

}  // namespace svla::runtime::vq
