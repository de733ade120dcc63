// svla runtime — the Emu3 VQ decoder's weights, bound by their Hugging Face names.
//
// Names follow baaivision/Emu3 emu3/tokenizer/modeling_emu3visionvq.py (Emu3VisionVQModel's
// state_dict): "post_quant_conv.conv.weight", "decoder.time_res_stack.0.norm1.weight",
// "decoder.time_conv.0.conv.conv.weight", "decoder.conv_in.weight",
// "decoder.mid.block_1.norm1.norm_layer.weight", "decoder.mid.block_1.norm1.conv_y.weight",
// "decoder.up.3.block.2.nin_shortcut.weight", "decoder.up.1.upsample.conv.weight",
// "decoder.norm_out.conv_b.bias", "decoder.conv_out.weight", and the codebook
// "quantize.embedding.weight" (shared with the encoder). A model image stores them with the prefix
// "vq." (svla-convert --vq). Shapes are checked against the config; Conv3d weights are stored 4-D
// as [c_out][c_in][kt][kh·kw] as for the encoder (vq_weights.h).
#pragma once

#include <string>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/vq/vq_config.h"
#include "runtime/vq/vq_weights.h"

namespace svla::runtime::vq {

// Emu3VisionVQSpatialNorm (add_conv false, as Emu3 builds it): GroupNorm(x)·conv_y(zq↑) + conv_b(zq↑).
struct SpatialNormWeights {
    GroupNormWeights norm;  // "norm_layer"
    ConvWeights conv_y, conv_b;  // 1×1, embed_dim → channels
};

struct DecoderResBlockWeights {  // Emu3VisionVQResnetBlock with zq_ch
    SpatialNormWeights norm1, norm2;
    ConvWeights conv1, conv2;
    ConvWeights nin_shortcut;  // only when the block changes the channel count
};

struct DecoderAttnBlockWeights {  // Emu3VisionVQAttnBlock with zq_ch
    SpatialNormWeights norm;
    ConvWeights q, k, v, proj_out;
};

struct VqDecoderWeights {
    struct Level {  // decoder.up[l]: num_res_blocks + 1 blocks, attention after each at attention levels
        DecoderResBlockWeights block[VqConfig::kMaxResBlocks + 1];
        DecoderAttnBlockWeights attn[VqConfig::kMaxResBlocks + 1];
        ConvWeights upsample;  // 3×3 after nearest ×2; all levels but 0
    };
    const float* codebook = nullptr;  // [codebook_size][embed_dim]
    ConvWeights post_quant_conv;      // CausalConv3d (3,1,1), embed_dim → z_channels
    TemporalResBlockWeights time_res[VqConfig::kMaxResBlocks];
    ConvWeights time_conv[VqConfig::kMaxTemporalConvs];  // Emu3VisionVQTemporalUpsample: CausalConv3d (3,3,3)
    ConvWeights conv_in;
    DecoderResBlockWeights mid_block_1, mid_block_2;
    DecoderAttnBlockWeights mid_attn_1;
    Level level[VqConfig::kMaxLevels];
    SpatialNormWeights norm_out;
    ConvWeights conv_out;  // 3×3 → out_channels (3)
};

// What the decoder needs of the config beyond VqConfig::validate(): Emu3's decoder concatenates the
// post-quant latent and the codebook vectors along the batch before the temporal stack, so
// z_channels must equal embed_dim.
Status validate_for_decoder(const VqConfig& config);

Result<VqDecoderWeights> bind_vq_decoder_weights(const VqConfig& config, const TensorSource& source);

// Every tensor bind_vq_decoder_weights reads, with its shape, in order, without the codebook (the
// encoder's list has it); for the converter and tests.
std::vector<VqTensorInfo> vq_decoder_tensors(const VqConfig& config);

}  // namespace svla::runtime::vq
