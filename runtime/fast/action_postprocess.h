// svla FAST — from a decoded chunk (normalised units) to the actions the eval wrappers hand the robot:
// un-normalisation with q01/q99, then the gripper rule of the benchmark profile.
//
// Sources (docs/model-formats.md §3.4; wm-planner/structvla @ 119b0b10 : reference/RoboVLMs/eval/…):
//   un-normalise   a = 0.5·(a_norm + 1)·(q99 − q01) + q01, per dimension (every wrapper)
//   kSign          LIBERO, CALVIN: gripper = +1 if a > 0 else −1   (libero/model_wrapper_emu.py)
//   kBridgeLateClose  SimplerEnv-Bridge: g = +1 if a > 0.5 else −1; a run counter counts consecutive
//                  +1 steps (reset by a −1) and the output is +1 only once it reaches late_close_steps
//                  (simpler/model_wrapper.py transform_action; StructVLA uses late_close_gripper = 1, a
//                  plain threshold; the counter carries across chunks until reset()).
// Everything is sized at create(); apply() makes no heap allocation.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/fast/fast_tokenizer.h"

namespace svla::runtime::fast {

enum class GripperRule : uint8_t {
    kNone,             // leave the gripper value as it is
    kSign,             // LIBERO, CALVIN
    kBridgeLateClose,  // SimplerEnv-Bridge (WidowX)
    kOpenAboveHalf,    // StructVLA's real Franka: (a > 0.5) → 1 open, 0 closed (real_experiments_server.py)
};

// The gripper is open above this un-normalised value (Bridge gripper actions are in [0, 1]).
inline constexpr double kBridgeOpenThreshold = 0.5;
// StructVLA's EmuVLAInference.late_close_gripper (simpler/model_wrapper.py).
inline constexpr uint32_t kStructVlaBridgeLateClose = 1;

// Per-dimension 1st/99th percentiles (norm_stats.json "q01"/"q99").
struct NormBounds {
    std::vector<double> q01;
    std::vector<double> q99;
};

// Reads {"norm_stats": {"<key>": {"q01": [...], "q99": [...], ...}}} (UniVLA/StructVLA norm_stats.json).
Result<NormBounds> parse_norm_stats(std::string_view json_text, std::string_view key);

struct PostprocessConfig {
    NormBounds bounds;                  // empty: do not un-normalise
    GripperRule gripper = GripperRule::kNone;
    int32_t gripper_dim = -1;           // −1: the last dimension
    uint32_t late_close_steps = kStructVlaBridgeLateClose;
    // real_experiments_server.py holds q01/q99 as float32 arrays: numpy then computes high − low in
    // float32 and promotes to float64 for the rest. True: the bounds and their difference are rounded so.
    bool float32_bounds = false;
};

class ActionPostprocessor {
public:
    static Result<ActionPostprocessor> create(const PostprocessConfig& config, uint32_t dim);

    // In place, row by row (t outer): un-normalise, then the gripper rule. No heap allocation.
    Status apply(std::span<double> chunk, ChunkShape shape);
    // Episode start: clears the Bridge run counter.
    void reset() { open_run_ = 0; }

private:
    PostprocessConfig config_;
    uint32_t dim_ = 0;
    uint32_t gripper_ = 0;
    uint32_t open_run_ = 0;
};

}  // namespace svla::runtime::fast
