// svla runtime — the Emu3 VQ encoder's weights, bound by their Hugging Face names.
//
// Names follow baaivision/Emu3 emu3/tokenizer/modeling_emu3visionvq.py (Emu3VisionVQModel's
// state_dict): "encoder.conv_in.weight", "encoder.down.1.block.0.nin_shortcut.weight",
// "encoder.time_conv.0.conv.conv.weight", "quant_conv.conv.weight", "quantize.embedding.weight", ...
// A model image stores them with the prefix "vq." (svla-convert --vq). Only what encoding needs is
// bound: the encoder, quant_conv and the codebook. Every shape is checked against the config.
//
// The views point into the weights' storage (a mapped model image): fp32, PyTorch layouts, no copy.
// Conv3d weights, 5-D in PyTorch, are stored as [c_out][c_in][kt][kh·kw] (same bytes; a model image
// tensor has at most 4 dimensions).
#pragma once

#include <initializer_list>
#include <string>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/vq/vq_config.h"

namespace svla::runtime {
class ModelImage;
}

namespace svla::runtime::vq {

// Where fp32 tensors come from.
class TensorSource {
public:
    virtual ~TensorSource() = default;
    // The data of `name` if it exists with exactly `shape`; otherwise an error naming the tensor and
    // what differs.
    virtual Result<const float*> f32(const std::string& name, std::initializer_list<int64_t> shape) const = 0;
};

// A model image's tensors under a prefix ("vq.").
class ModelImageTensors final : public TensorSource {
public:
    ModelImageTensors(const ModelImage& image, std::string prefix) : image_(image), prefix_(std::move(prefix)) {}
    Result<const float*> f32(const std::string& name, std::initializer_list<int64_t> shape) const override;

private:
    const ModelImage& image_;
    std::string prefix_;
};

// Conv2d / Conv3d: weight [c_out][c_in][kt][kh][kw] (kt = 1 for 2-D), bias [c_out].
struct ConvWeights {
    const float* weight = nullptr;
    const float* bias = nullptr;
    int c_out = 0, c_in = 0, kt = 1, kh = 1, kw = 1;
    int taps() const { return kt * kh * kw; }
    bool present() const { return weight != nullptr; }
};

struct GroupNormWeights {
    const float* gamma = nullptr;
    const float* beta = nullptr;
    int channels = 0;
};

// BatchNorm3d in eval mode: running statistics.
struct BatchNormWeights {
    const float* gamma = nullptr;
    const float* beta = nullptr;
    const float* running_mean = nullptr;
    const float* running_var = nullptr;
    int channels = 0;
};

struct ResBlockWeights {  // Emu3VisionVQResnetBlock
    GroupNormWeights norm1, norm2;
    ConvWeights conv1, conv2;
    ConvWeights nin_shortcut;  // 1×1, only when the block changes the channel count
};

struct AttnBlockWeights {  // Emu3VisionVQAttnBlock
    GroupNormWeights norm;
    ConvWeights q, k, v, proj_out;
};

struct TemporalResBlockWeights {  // Emu3VisionVQResnetTemporalBlock
    BatchNormWeights norm1, norm2;
    ConvWeights conv1, conv2;  // CausalConv3d (3,3,3)
};

struct VqEncoderWeights {
    struct Level {
        ResBlockWeights block[VqConfig::kMaxResBlocks];
        AttnBlockWeights attn[VqConfig::kMaxResBlocks];  // when the level has attention
        ConvWeights downsample;                            // all levels but the last
    };
    ConvWeights conv_in;
    Level level[VqConfig::kMaxLevels];
    ResBlockWeights mid_block_1, mid_block_2;
    AttnBlockWeights mid_attn_1;
    GroupNormWeights norm_out;
    ConvWeights conv_out;
    ConvWeights time_conv[VqConfig::kMaxTemporalConvs];  // CausalConv3d (4,3,3), stride (2,1,1)
    TemporalResBlockWeights time_res[VqConfig::kMaxResBlocks];
    ConvWeights quant_conv;     // CausalConv3d (3,1,1)
    const float* codebook = nullptr;  // [codebook_size][embed_dim]
};

Result<VqEncoderWeights> bind_vq_encoder_weights(const VqConfig& config, const TensorSource& source);

// Every tensor bind_vq_encoder_weights reads, with its shape, in order (for the converter and tests).
struct VqTensorInfo {
    std::string name;  // Hugging Face name, without the model image's "vq." prefix
    std::vector<int64_t> shape;
};
std::vector<VqTensorInfo> vq_encoder_tensors(const VqConfig& config);

}  // namespace svla::runtime::vq
