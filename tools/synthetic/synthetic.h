// svla tools — randomly initialised models with a real architecture's shapes, written straight to a
// model image (svla-convert --synthetic NAME), for benchmarks and memory checks of models that are
// too big to download or to convert here (Emu3-8B: 8.5 GB in int8).
//
// Weights are written directly in the chosen scheme: int8 values uniform in [-127, 127] with one
// scale per channel (or group) so that each weight has a standard deviation of about 0.02; norm
// weights are 1. The values come from a counter-based generator keyed on (seed, tensor, panel), so a
// given seed always gives the same image. Other engineers extend the image (vocabulary layout,
// FAST metadata, …) through SyntheticModel::extend, which runs before the tensors are written.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>

#include "quant/int8.h"
#include "runtime/llama_config.h"
#include "runtime/model_image.h"

namespace svla::tools {

struct SyntheticModel {
    std::string preset;                               // for general.name / general.source
    runtime::LlamaConfig config;
    quant::Scheme scheme = quant::Scheme::kInt8;      // f32 writes fp32 matrices (small presets only)
    uint64_t seed = 1;
    std::function<Status(runtime::ModelImageWriter&)> extend;  // optional: more metadata, blobs, tensors
};

// "emu3-8b" (Emu3-8B / StructVLA: 32 layers, 4096 wide, MLP 14336, 32 query / 8 KV heads of 128,
// vocabulary 184,622, untied head, RoPE half-split θ = 1e6), "tiny" (2 layers, 64 wide; for tests).
Result<runtime::LlamaConfig> synthetic_preset(std::string_view name);
const char* synthetic_preset_names();  // "emu3-8b, tiny"

Status write_synthetic(const SyntheticModel& model, const std::string& path);

}  // namespace svla::tools
