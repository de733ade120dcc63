// svla runtime — what a model image says about the policy it holds: views and their sizes, the
// history window, the action chunk, the generation limit, the gripper rule, and the names of the
// blobs with the tokenizer files and norm stats ("policy.*" keys, docs/model-image.md).
//
// The converter writes them (svla-convert --hf … --policy PROFILE, or --synthetic PRESET); the
// Policy reads them back and takes nothing else about the deployment from code.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "kernels/base/status.h"
#include "runtime/fast/action_postprocess.h"

namespace svla::runtime {

class ModelImage;
class ModelImageWriter;

namespace keys {
inline constexpr char kPolicyKind[] = "policy.kind";              // [string] "structvla_video": the prompt layout of prompt.h
inline constexpr char kPolicyProfile[] = "policy.profile";        // [string] "libero", "bridge", … (for people)
inline constexpr char kPolicyViewNames[] = "policy.view_names";   // [string array] views in prompt order, primary first
inline constexpr char kPolicyViewWidth[] = "policy.view_width";   // [i32 array] pixels into the VQ encoder, per view
inline constexpr char kPolicyViewHeight[] = "policy.view_height"; // [i32 array]
inline constexpr char kPolicyViewResizeWidth[] = "policy.view_resize_width";    // [i32 array] the wrapper's PIL resize, per view (optional: = view_width)
inline constexpr char kPolicyViewResizeHeight[] = "policy.view_resize_height";  // [i32 array]
inline constexpr char kPolicyViewCrop[] = "policy.view_crop";     // [i32 array] 4 per view: left, top, right, bottom before the resize; 0,0,0,0: none (optional)
inline constexpr char kPolicyMinPixels[] = "policy.min_pixels";   // [u32] the Emu3 processor's smart_resize bounds the view sizes were made with (for people)
inline constexpr char kPolicyMaxPixels[] = "policy.max_pixels";   // [u32]
inline constexpr char kPolicyHistory[] = "policy.history";        // [u32] observations in the window (StructVLA window_size)
inline constexpr char kPolicyActionHistory[] = "policy.action_history";  // [bool] earlier generations in the prompt (use_action_history; optional: true)
inline constexpr char kPolicyExecuteActions[] = "policy.execute_actions";  // [u32] actions the robot runs per chunk in the reference's client (0: all K)
inline constexpr char kPolicyStepping[] = "policy.stepping";      // [string] "sync": the reference's clients observe → step → execute
inline constexpr char kPolicySourceRotate180[] = "policy.source_rotate_180";  // [bool] the reference's client rotates simulator renders 180° before the wrapper (LIBERO)
inline constexpr char kFastTokenizerName[] = "fast.tokenizer_name";  // [string] the FAST folder the blobs came from ("fast", "fast_bridge_t5_s50"; for people)
inline constexpr char kNormStatsFloat32[] = "fast.norm_stats_float32";  // [bool] q01/q99 as float32 arrays (the real-robot server)
inline constexpr char kPolicyHorizon[] = "policy.horizon";        // [u32] K, steps per action chunk
inline constexpr char kPolicyActionDim[] = "policy.action_dim";   // [u32] D, values per step (7)
inline constexpr char kPolicyMaxNewTokens[] = "policy.max_new_tokens";  // [u32] the generation limit
inline constexpr char kPolicyProprioDim[] = "policy.proprio_dim"; // [u32] proprioception values per step (0: none)
inline constexpr char kPolicyGripper[] = "policy.gripper";        // [string] "none" | "sign" | "bridge_late_close"
inline constexpr char kPolicyLateClose[] = "policy.late_close_steps";  // [u32] bridge_late_close only
inline constexpr char kPolicySynthetic[] = "policy.synthetic";    // [bool] random weights: the policy has no skill
inline constexpr char kNormStatsKey[] = "fast.norm_stats_key";    // [string] the entry of norm_stats.json ("libero", …)
inline constexpr char kFastCleanUpSpaces[] = "fast.clean_up_spaces";  // [bool] tokenizer_config.json clean_up_tokenization_spaces
}  // namespace keys

// Blob names.
inline constexpr char kTiktokenBlob[] = "tokenizer.tiktoken";              // Qwen/Emu3 ranks: "base64 rank" lines
inline constexpr char kFastTokenizerBlob[] = "fast.tokenizer_json";        // FAST tokenizer.json
inline constexpr char kFastProcessorBlob[] = "fast.processor_config_json"; // FAST processor_config.json
inline constexpr char kNormStatsBlob[] = "fast.norm_stats_json";           // norm_stats.json (q01/q99)

inline constexpr char kPolicyKindStructVla[] = "structvla_video";
inline constexpr char kTokenizerEmu3Tiktoken[] = "emu3_tiktoken";  // tokenizer.kind of a policy image

inline constexpr int kPolicyConfigMaxViews = 4;
inline constexpr int kPolicyMaxHistory = 64;
inline constexpr int kPolicyMaxNewTokensLimit = 4096;
inline constexpr int kPolicyMaxImageSide = 4096;

struct PolicyConfig {
    std::string kind = kPolicyKindStructVla;
    std::string profile;
    int n_views = 0;
    std::string view_names[kPolicyConfigMaxViews];
    int view_width[kPolicyConfigMaxViews] = {};
    int view_height[kPolicyConfigMaxViews] = {};
    int resize_width[kPolicyConfigMaxViews] = {};   // 0: the wrapper resizes straight to view_width × view_height
    int resize_height[kPolicyConfigMaxViews] = {};
    int crop[kPolicyConfigMaxViews][4] = {};        // all 0: no crop
    uint32_t min_pixels = 80 * 80;                  // UniVLA/StructVLA: image_processor.min_pixels = 80 * 80
    uint32_t max_pixels = 1024 * 1024;              // Emu3-VisionTokenizer preprocessor_config.json
    bool action_history = true;
    int execute_actions = 0;                        // 0: all K
    std::string stepping = "sync";
    bool norm_stats_float32 = false;
    bool source_rotate_180 = false;
    int history = 4;
    int horizon = 0;
    int action_dim = 7;
    int max_new_tokens = 0;
    int proprio_dim = 0;
    fast::GripperRule gripper = fast::GripperRule::kNone;
    uint32_t late_close_steps = fast::kStructVlaBridgeLateClose;
    std::string norm_stats_key;
    bool synthetic = false;
    std::string source;  // general.source (read only)

    Status validate() const;
    static Result<PolicyConfig> from_image(const ModelImage& image);
    void write_to(ModelImageWriter& w) const;
};

const char* gripper_rule_name(fast::GripperRule r);
Result<fast::GripperRule> parse_gripper_rule(std::string_view name);

}  // namespace svla::runtime
