#include "runtime/fast/action_postprocess.h"

#include <cmath>
#include <string>

#include "runtime/fast/json_read.h"

namespace svla::runtime::fast {

Result<NormBounds> parse_norm_stats(std::string_view json_text, std::string_view key) {
    SVLA_ASSIGN_OR_RETURN(json::Json j, json::parse(json_text, "norm_stats.json"));
    const json::Json* stats = json::member(j, "norm_stats");
    std::string k(key);
    const json::Json* entry = stats ? json::member(*stats, k.c_str()) : nullptr;
    if (!entry) return Error::make(ErrorCode::kNotFound, "norm_stats.json: no norm_stats.%s", k.c_str());
    NormBounds b;
    for (auto [name, out] : {std::pair{"q01", &b.q01}, std::pair{"q99", &b.q99}}) {
        const json::Json* v = json::member(*entry, name);
        if (!v || !v->is_array() || v->empty()) {
            return Error::make(ErrorCode::kCorrupt, "norm_stats.json: %s.%s must be a list of numbers", k.c_str(), name);
        }
        for (const json::Json& x : *v) {
            if (!x.is_number() || !std::isfinite(x.get<double>())) {
                return Error::make(ErrorCode::kCorrupt, "norm_stats.json: %s.%s holds a non-number", k.c_str(), name);
            }
            out->push_back(x.get<double>());
        }
    }
    if (b.q01.size() != b.q99.size()) {
        return Error::make(ErrorCode::kCorrupt, "norm_stats.json: %s has %zu q01 but %zu q99 values", k.c_str(),
                           b.q01.size(), b.q99.size());
    }
    return b;
}

Result<ActionPostprocessor> ActionPostprocessor::create(const PostprocessConfig& config, uint32_t dim) {
    if (dim == 0) return Error(ErrorCode::kInvalidArgument, "action post-processing: dim is 0");
    const NormBounds& b = config.bounds;
    if (b.q01.size() != b.q99.size() || (!b.q01.empty() && b.q01.size() != dim)) {
        return Error::make(ErrorCode::kInvalidArgument,
                           "action post-processing: %zu q01 and %zu q99 values for %u action dimensions", b.q01.size(),
                           b.q99.size(), dim);
    }
    for (size_t i = 0; i < b.q01.size(); i++) {
        if (!std::isfinite(b.q01[i]) || !std::isfinite(b.q99[i]) || b.q99[i] < b.q01[i]) {
            return Error::make(ErrorCode::kInvalidArgument, "action post-processing: dimension %zu needs q01 <= q99", i);
        }
    }
    int64_t g = config.gripper_dim < 0 ? int64_t{dim} + config.gripper_dim : config.gripper_dim;
    if (config.gripper != GripperRule::kNone && (g < 0 || g >= dim)) {
        return Error::make(ErrorCode::kInvalidArgument, "action post-processing: gripper dimension %d of %u", config.gripper_dim,
                           dim);
    }
    if (config.gripper == GripperRule::kBridgeLateClose && config.late_close_steps == 0) {
        return Error(ErrorCode::kInvalidArgument, "action post-processing: late_close_steps must be at least 1");
    }
    ActionPostprocessor p;
    p.config_ = config;
    p.dim_ = dim;
    p.gripper_ = static_cast<uint32_t>(g < 0 ? 0 : g);
    return p;
}

Status ActionPostprocessor::apply(std::span<double> chunk, ChunkShape shape) {
    if (shape.dim != dim_ || chunk.size() != shape.values()) {
        return Error::make(ErrorCode::kInvalidArgument, "action post-processing: %zu values as %u×%u, configured for dim %u",
                           chunk.size(), shape.horizon, shape.dim, dim_);
    }
    const NormBounds& b = config_.bounds;
    for (uint32_t t = 0; t < shape.horizon; t++) {
        double* a = chunk.data() + size_t{t} * dim_;
        if (!b.q01.empty()) {
            // The wrappers' expression, in their order: 0.5 * (a + 1) * (high - low) + low.
            for (uint32_t d = 0; d < dim_; d++) {
                if (config_.float32_bounds) {
                    const float lo = static_cast<float>(b.q01[d]), hi = static_cast<float>(b.q99[d]);
                    const float range = hi - lo;  // a float32 subtraction, as numpy's on float32 arrays
                    a[d] = 0.5 * (a[d] + 1) * static_cast<double>(range) + static_cast<double>(lo);
                } else {
                    a[d] = 0.5 * (a[d] + 1) * (b.q99[d] - b.q01[d]) + b.q01[d];
                }
            }
        }
        double& g = a[gripper_];
        switch (config_.gripper) {
            case GripperRule::kNone: break;
            case GripperRule::kSign: g = g > 0 ? 1.0 : -1.0; break;
            case GripperRule::kOpenAboveHalf: g = g > kBridgeOpenThreshold ? 1.0 : 0.0; break;
            case GripperRule::kBridgeLateClose: {
                bool open = g > kBridgeOpenThreshold;
                open_run_ = open ? (open_run_ < config_.late_close_steps ? open_run_ + 1 : open_run_) : 0;
                g = open_run_ >= config_.late_close_steps ? 1.0 : -1.0;
                break;
            }
        }
    }
    return {};
}

}  // namespace svla::runtime::fast
