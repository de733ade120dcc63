// svla executive — the replay policy backend: real recorded actions from BridgeData episodes.
//
// It reads tests/data/bridge_v1_octo_debug/episodes.json at start-up (25 real WidowX teleoperation
// episodes of 10 steps, actions [Δx Δy Δz Δroll Δpitch Δyaw gripper] in metres, radians and an
// opening command) and answers every step with the next K recorded actions of the current episode,
// advancing by the k actions the executive executes. Past an episode's last step the chunk holds
// still (zero deltas, the last gripper command); then the next episode starts. The chunks are the
// demonstrator's own commands: the whole chain from camera to drives runs on real data, with no
// model in the loop. A step copies from memory reserved at start-up.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "firmware/policy_backend.h"

namespace svla::firmware {

struct ReplayEpisode {
    int record_index = 0;
    std::string instruction;
    std::vector<std::array<float, kActionDims>> actions;
};

class ReplayBackend final : public PolicyBackend {
public:
    // episode = −1: every episode in turn; else only that record index, again and again.
    // chunk_steps = K; advance = actions executed per chunk (k).
    static Result<std::unique_ptr<ReplayBackend>> open(const std::string& episodes_json, int episode, int chunk_steps,
                                                       int advance);

    const char* name() const override { return "replay"; }
    int chunk_steps() const override { return chunk_steps_; }
    bool needs_frames() const override { return false; }
    Status step(const Observation& obs, ActionChunk* out) override;
    const char* instruction() const override { return episodes_[current_].instruction.c_str(); }

    int episode_count() const { return static_cast<int>(episodes_.size()); }
    const ReplayEpisode& episode(int i) const { return episodes_[i]; }
    int current_record() const { return episodes_[current_].record_index; }
    int cursor() const { return cursor_; }

private:
    ReplayBackend() = default;
    std::vector<ReplayEpisode> episodes_;
    bool all_ = true;
    int chunk_steps_ = 5, advance_ = 2;
    int current_ = 0, cursor_ = 0;
    std::uint64_t next_id_ = 1;
};

}  // namespace svla::firmware
