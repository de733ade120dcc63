// svla tools — the converters behind svla-convert. Each reads one kind of checkpoint, refuses what it
// cannot represent with a message naming the tensor or key, and writes a Llama model image
// (docs/model-image.md) whose RoPE layout is the one the checkpoint was trained with:
//
//   llama2.c   interleaved  run.c rotates adjacent pairs (2i, 2i+1); its weights are stored that way
//   GGUF       interleaved  llama.cpp's LLAMA rope is the adjacent-pair ("normal") mode, and its
//                           HF→GGUF converter permutes q/k rows into that order
//   HF         half_split   transformers' rotate_half pairs i with i + head_dim/2 (Emu3 too); the
//                           weights are kept as they are instead of being permuted
#pragma once

#include <string>

#include "kernels/base/status.h"
#include "tools/convert/llama_image.h"

namespace svla::tools {

// karpathy/llama2.c "version 0" checkpoint (run.c's format) and its tokenizer.bin.
Status convert_llama2c(const std::string& checkpoint, const std::string& tokenizer, const std::string& out,
                       const ConvertOptions& options = {});

// GGUF v2/v3, architecture "llama", tensors F32, F16, BF16 or Q8_0, SentencePiece ("llama") tokenizer
// from the metadata (written out as a llama2.c tokenizer).
Status convert_gguf(const std::string& gguf, const std::string& out, const ConvertOptions& options = {});

// A Hugging Face folder: config.json (Llama or Emu3) and model.safetensors (or shards listed in
// model.safetensors.index.json); bf16, f16 or f32 tensors. No tokenizer is stored.
Status convert_hf(const std::string& dir, const std::string& out, const ConvertOptions& options = {});

}  // namespace svla::tools
