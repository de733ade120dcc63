// svla tools — the policy parts of a model image: the vocabulary layout, the policy.* description,
// the tokenizer files and norm stats as blobs, and the VQ encoder. Used by
//
//   svla-convert --hf DIR [--lora ADAPTER] --policy PROFILE --vq VQDIR --tiktoken FILE --fast DIR
//                --norm-stats FILE -o OUT.svm             a real StructVLA checkpoint
//   svla-convert --synthetic PRESET -o OUT.svm            random weights, real layout and tokenizers
//
// Profiles are StructVLA's eval settings (wm-planner/structvla @ 119b0b10 : reference/RoboVLMs/eval/
// {libero/model_wrapper_emu.py, simpler/model_wrapper.py}; docs/model-formats.md §3.3):
//   libero   agentview + wrist, 200×200 each, history 4, K 10, max_new_tokens 80, FAST+ (fast),
//            gripper sign, norm stats "libero"
//   bridge   one 256×256 view, history 4, K 5, max_new_tokens 100, fast_bridge_t5_s50, gripper
//            bridge_late_close (late_close_gripper 1), norm stats "bridge_robot", the RoPE's
//            max_position_embeddings 4400 (init_config's override)
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "kernels/base/status.h"
#include "quant/int8.h"
#include "runtime/model_image.h"
#include "runtime/policy_config.h"
#include "runtime/vq/vq_config.h"

namespace svla::tools {

struct PolicyProfile {
    runtime::PolicyConfig config;
    std::string fast_tokenizer;  // the folder name under fast_tokenizers/ ("fast", "fast_bridge_t5_s50")
    std::string norm_stats;      // the file under fast_tokenizers/norm_stats/ ("libero.json", "bridge.json")
    // The wrapper's inference-time config.max_position_embeddings (rope.max_position_embeddings);
    // 0: the checkpoint's. Bridge: simpler/model_wrapper.py init_config, cfg.max_position_embeddings = 4400.
    int max_position_embeddings = 0;
};
//   real-franka  front 256×144 and wrist 240×135 (VQ input 240×136 after Emu3's smart_resize), history 2
//            with action history, K 5, max_new_tokens 100, FAST+, gripper open_above_half, norm stats
//            "real_franka" (float32) from --norm-stats (required), 2 actions executed per chunk
Result<PolicyProfile> policy_profile(std::string_view name);
// Sets view `view` of a profile to the wrapper's resize width × height; the VQ input size follows
// from Emu3's smart_resize (min_pixels, max_pixels of the config). svla-convert --view-size.
Status set_view_resize(runtime::PolicyConfig& c, int view, int width, int height);
const char* policy_profile_names();  // "libero, bridge"

// The files the policy parts are built from.
struct PolicyAssets {
    std::string tiktoken;       // Qwen/Emu3 ranks (emu3.tiktoken or qwen.tiktoken)
    std::string fast_dir;       // tokenizer.json + processor_config.json
    std::string norm_stats;     // norm_stats.json
    // The bundled copies (tests/data) under a data folder, for the profile's tokenizer.
    static PolicyAssets bundled(const std::string& data_dir, const PolicyProfile& profile);
};

// Adds the vocabulary layout (Emu3's, with the FAST tokenizer's size), the policy keys and the
// tokenizer and norm-stats blobs. Checks what the policy will check at start-up (the files parse, the
// norm stats hold the profile's key with action_dim values), so a bad input fails here, not on the robot.
Status add_policy_parts(runtime::ModelImageWriter& w, const runtime::PolicyConfig& config, const PolicyAssets& assets);

// A randomly initialised VQ encoder of this configuration ("vq.*" keys and tensors): He-uniform
// convolutions with zero biases (so the latent follows the image and the codes vary with it), norms
// at identity, a standard-normal codebook; from a counter-based generator keyed on the seed.
// with_decoder: the VQ decoder's tensors too (random, for planner-mode tests), and vq.has_decoder.
Status add_random_vq(runtime::ModelImageWriter& w, const runtime::vq::VqConfig& config, uint64_t seed, bool with_decoder = false);

// Synthetic policy presets: "libero-tiny", "bridge-tiny" (a small LM and VQ encoder, for tests and
// the demo) and "libero-8b", "bridge-8b" (Emu3-8B's LM and the full Emu3 VQ encoder, random).
// Conversion-time changes to a profile: --view-size WxH (per view, in view order: the wrapper's
// resize; the VQ input follows by smart_resize) and --norm-stats-key KEY (the entry of the stats file).
struct PolicyOverrides {
    std::vector<std::pair<int, int>> view_sizes;
    std::string norm_stats_key;
    int max_position_embeddings = 0;  // --max-position-embeddings N; 0: the profile's
    bool with_vq_decoder = false;     // --synthetic with --vq-decoder: a random VQ decoder beside the encoder
};
Status apply_overrides(PolicyProfile& profile, const PolicyOverrides& o);

bool is_policy_preset(std::string_view name);
const char* policy_preset_names();
// Writes the preset to `out`; `data_dir` holds the bundled tokenizers (tests/data).
Status write_policy_synthetic(std::string_view preset, quant::Scheme scheme, uint64_t seed, const std::string& data_dir,
                              const std::string& out, const PolicyOverrides& overrides = {});

}  // namespace svla::tools
