// svla executive — replay backend. See replay_backend.h.
#include "firmware/replay_backend.h"

#include <chrono>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

namespace svla::firmware {
namespace {

std::int64_t steady_ns() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

Result<std::unique_ptr<ReplayBackend>> ReplayBackend::open(const std::string& path, int episode, int chunk_steps, int advance) {
    if (chunk_steps < 1 || chunk_steps > kMaxChunkSteps)
        return Error::make(ErrorCode::kInvalidArgument, "replay: chunk steps %d outside 1..%d", chunk_steps, kMaxChunkSteps);
    if (advance < 1) return Error::make(ErrorCode::kInvalidArgument, "replay: advance %d", advance);
    std::ifstream in(path);
    if (!in) return Error::make(ErrorCode::kNotFound, "replay episodes '%s': cannot open it", path.c_str());
    nlohmann::json doc = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
    if (doc.is_discarded() || !doc.is_object() || !doc.contains("episodes") || !doc["episodes"].is_array())
        return Error::make(ErrorCode::kCorrupt, "replay episodes '%s': not JSON with an \"episodes\" list", path.c_str());
    std::unique_ptr<ReplayBackend> b(new ReplayBackend());
    b->chunk_steps_ = chunk_steps;
    b->advance_ = advance;
    b->all_ = episode < 0;
    int index = 0;
    for (const nlohmann::json& e : doc["episodes"]) {
        ReplayEpisode ep;
        ep.record_index = e.value("record_index", index);
        ++index;
        if (episode >= 0 && ep.record_index != episode) continue;
        if (e.contains("language_instruction") && e["language_instruction"].is_string())
            ep.instruction = e["language_instruction"].get<std::string>();
        if (!e.contains("action") || !e["action"].is_array() || e["action"].empty())
            return Error::make(ErrorCode::kCorrupt, "replay episodes '%s': record %d has no actions", path.c_str(), ep.record_index);
        for (const nlohmann::json& a : e["action"]) {
            if (!a.is_array() || a.size() != kActionDims)
                return Error::make(ErrorCode::kCorrupt, "replay episodes '%s': record %d: an action is not 7 numbers", path.c_str(),
                                   ep.record_index);
            std::array<float, kActionDims> v{};
            for (int d = 0; d < kActionDims; ++d) {
                if (!a[d].is_number())
                    return Error::make(ErrorCode::kCorrupt, "replay episodes '%s': record %d: action value %d is not a number",
                                       path.c_str(), ep.record_index, d);
                v[d] = a[d].get<float>();
                if (!std::isfinite(v[d]))
                    return Error::make(ErrorCode::kCorrupt, "replay episodes '%s': record %d: non-finite action", path.c_str(),
                                       ep.record_index);
            }
            ep.actions.push_back(v);
        }
        b->episodes_.push_back(std::move(ep));
    }
    if (b->episodes_.empty())
        return Error::make(ErrorCode::kNotFound, "replay episodes '%s': no record %d", path.c_str(), episode);
    return b;
}

Status ReplayBackend::step(const Observation& obs, ActionChunk* out) {
    const std::int64_t t0 = steady_ns();
    const ReplayEpisode* ep = &episodes_[current_];
    if (cursor_ >= static_cast<int>(ep->actions.size())) {
        cursor_ = 0;
        if (all_) current_ = (current_ + 1) % static_cast<int>(episodes_.size());
        ep = &episodes_[current_];
    }
    const int n = static_cast<int>(ep->actions.size());
    for (int s = 0; s < chunk_steps_; ++s) {
        const int t = cursor_ + s;
        if (t < n) {
            for (int d = 0; d < kActionDims; ++d) out->actions[s][d] = ep->actions[t][d];
        } else {
            for (int d = 0; d < kActionDims - 1; ++d) out->actions[s][d] = 0.0f;
            out->actions[s][kActionDims - 1] = ep->actions[n - 1][kActionDims - 1];
        }
    }
    out->steps = chunk_steps_;
    out->chunk_id = next_id_++;
    out->observation_id = obs.id;
    out->observation_ns = obs.stamp_ns;
    out->n_stages = 0;
    out->n_tokens = 0;
    std::snprintf(out->source, sizeof out->source, "replay rec%d t%d", ep->record_index, cursor_);
    cursor_ += advance_;
    out->add_stage(Stage::kReplay, (steady_ns() - t0) * 1e-6);
    return Status();
}

}  // namespace svla::firmware
