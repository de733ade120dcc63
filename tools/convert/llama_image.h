// svla tools — assembling a Llama-architecture model image from a converter's source tensors.
//
// Each converter maps its checkpoint's names to LlamaTensor kinds and hands over the tensors as
// they lie in the (mapped) source file; the builder checks each shape against the configuration,
// keeps matrix bytes exactly (f32, f16, bf16, q8_0 — quantised blocks are never requantised),
// widens norm weights to f32 (exact), and refuses anything else with the tensor's name.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "runtime/llama_config.h"
#include "runtime/model_image.h"

namespace svla::tools {

// A tensor as the source file holds it; the bytes must stay valid until write().
struct SourceTensor {
    std::string source_name;  // the checkpoint's own name, for messages
    runtime::TensorSpec spec;
    const uint8_t* data = nullptr;
    uint64_t size = 0;
};

struct ConvertOptions {
    bool weights_to_f32 = false;  // widen every matrix to f32 (faster reference path, 2-4× the size)
    // svla-convert --quant int8|int8-gN: every matrix (embedding and head included) as int8 packed
    // for the int8 kernels, with this group along the inputs (0: one scale per output channel).
    // Q8_0 sources with group 32 keep their values and scales exactly. -1: keep the dtypes.
    int int8_group = -1;
    // --quant int8…-a32: the image's activations per block of 32 inputs (quant.activation_block), else 0.
    int int8_activation_block = 0;
    // --hf only: a PEFT LoRA adapter folder merged into the base weights first (tools/convert/lora.h).
    std::string lora_dir;
    // --hf only: the inference-time override of config.max_position_embeddings, as an eval wrapper
    // sets it before from_pretrained (the Bridge wrapper's 4400): what the RoPE sees (dynamic NTK's
    // threshold), written as rope.max_position_embeddings. 0: config.json's own.
    int max_position_embeddings = 0;
    // Runs before the image is written: more metadata, blobs and tensors (the policy parts).
    std::function<Status(runtime::ModelImageWriter&)> extend;
};

class LlamaImageBuilder {
public:
    LlamaImageBuilder(const runtime::LlamaConfig& config, const ConvertOptions& options = {});

    runtime::ModelImageWriter& writer() { return writer_; }
    const runtime::LlamaConfig& config() const { return config_; }

    Status add(runtime::LlamaTensor kind, int layer, const SourceTensor& src);
    // Checks that every tensor the configuration needs is there, then writes the image.
    Status write(const std::string& path);

private:
    runtime::LlamaConfig config_;
    ConvertOptions options_;
    runtime::ModelImageWriter writer_;
};

// "[a, b, c]"
std::string shape_string(const runtime::TensorShape& s);

}  // namespace svla::tools
