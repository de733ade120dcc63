// svla tools — the Emu3 VQ tokenizer's encoder into a model image (svla-convert --vq DIR).
//
// DIR is a Hugging Face BAAI/Emu3-VisionTokenizer folder: config.json (Emu3VisionVQConfig) and
// model.safetensors. Written: the encoder, quant_conv and the codebook, and (when the folder has
// them) post_quant_conv and the decoder, under their Hugging Face names with the prefix "vq." ("vq.encoder.conv_in.weight", ...), as f32;
// the configuration goes to the "vq.*" metadata (runtime/vq/vq_config.h, docs/vision.md).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "kernels/base/status.h"
#include "runtime/model_image.h"
#include "runtime/vq/vq_config.h"
#include "tools/convert/safetensors.h"

namespace svla::tools {

// Emu3VisionVQConfig from config.json; absent keys take the code defaults, unknown values are refused.
Result<runtime::vq::VqConfig> vq_config_from_json(const nlohmann::json& j);

// Adds the VQ metadata and tensors of `ckpt` to `writer`; ckpt must outlive writer.write().
Status add_vq_encoder(const HfCheckpoint& ckpt, const runtime::vq::VqConfig& config, runtime::ModelImageWriter& writer);

// True when the checkpoint holds the decoder (post_quant_conv and decoder.*).
bool has_vq_decoder(const HfCheckpoint& ckpt);

// Adds the decoder's tensors (runtime/vq/vq_decoder_weights.h) and "vq.has_decoder"; after add_vq_encoder.
Status add_vq_decoder(const HfCheckpoint& ckpt, const runtime::vq::VqConfig& config, runtime::ModelImageWriter& writer);

// A model image of the VQ tokenizer: the encoder, and the decoder when the checkpoint has it.
Status convert_vq(const std::string& dir, const std::string& out);

}  // namespace svla::tools
