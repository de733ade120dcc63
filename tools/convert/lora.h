// svla tools — merging a PEFT LoRA adapter into the base weights while converting
// (svla-convert --hf DIR --lora ADAPTER_DIR).
//
// StructVLA's planner is trained as a rank-32 LoRA (α 32) on q_proj, k_proj, v_proj, o_proj,
// gate_proj, up_proj, down_proj (docs/model-formats.md §3.5) and merged into the base before the policy stage. An
// adapter folder as PEFT saves it:
//   adapter_config.json         {"peft_type": "LORA", "r": 32, "lora_alpha": 32, "target_modules": [...],
//                                "use_rslora": false, "fan_in_fan_out": false, "bias": "none", ...}
//   adapter_model.safetensors   base_model.model.<module>.lora_A.weight  [r, in]
//                               base_model.model.<module>.lora_B.weight  [out, r]
// The merge is PEFT's merge_and_unload for nn.Linear: W' = W + s · B · A, with s = α / r, or
// α / √r when use_rslora is set. It is computed in fp32 (the products accumulated in double) and the
// merged matrix is written as f32, or quantised to int8 with --quant, never rounded back to bf16.
//
// Refused, each with a message naming the field: other PEFT types, DoRA (use_dora), fan_in_fan_out
// (a GPT-2 Conv1D layout; Llama's projections are nn.Linear), trained biases (bias ≠ "none"),
// modules_to_save, per-module rank/alpha patterns, target_modules given as a regex string, adapter
// tensors for modules that are not targeted or not in the base, an A/B pair with one half missing,
// and shapes that do not chain (B·A must have the base weight's shape).
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/model_image.h"
#include "tools/convert/safetensors.h"

namespace svla::tools {

struct LoraConfig {
    int r = 0;
    double alpha = 0;
    bool rslora = false;
    std::vector<std::string> target_modules;  // module names ("q_proj"), matched against the last name part
    double scale() const;                     // α / r, or α / √r with rsLoRA
};

// adapter_config.json → LoraConfig, or the reason it cannot be merged here.
Result<LoraConfig> parse_lora_config(const nlohmann::json& j);

struct LoraPair {
    const SafeTensor* a = nullptr;  // [r, in]
    const SafeTensor* b = nullptr;  // [out, r]
};

class LoraAdapter {
public:
    static Result<LoraAdapter> open(const std::string& dir);
    // Builds an adapter from a parsed config and tensors (the file must outlive it; tests, fuzzing).
    static Result<LoraAdapter> from(const LoraConfig& config, std::unique_ptr<SafetensorsFile> tensors, const std::string& where);

    const LoraConfig& config() const { return config_; }
    // The pair that modifies the base tensor `base_name` ("model.layers.0.self_attn.q_proj.weight"), or null.
    const LoraPair* find(const std::string& base_name) const;
    size_t size() const { return pairs_.size(); }
    // Every pair names a base tensor of `ckpt` whose shape [out, in] it chains to.
    Status check_against(const HfCheckpoint& ckpt) const;

private:
    LoraConfig config_;
    std::string dir_;
    std::unique_ptr<SafetensorsFile> file_;
    std::map<std::string, LoraPair> pairs_;  // by base tensor name
};

// Adds `name` to the writer as the merged matrix (f32, or int8 packed with this group when int8_group ≥ 0).
// The sources must outlive the write.
Status add_merged_tensor(runtime::ModelImageWriter& w, const std::string& name, const SafeTensor& base, const LoraPair& pair,
                         double scale, int int8_group);

}  // namespace svla::tools
