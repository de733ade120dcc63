// Reading and writing the policy.* keys (see policy_config.h).
#include "runtime/policy_config.h"

#include <vector>

#include "runtime/llama_config.h"
#include "runtime/model_image.h"

namespace svla::runtime {

const char* gripper_rule_name(fast::GripperRule r) {
    switch (r) {
        case fast::GripperRule::kNone: return "none";
        case fast::GripperRule::kSign: return "sign";
        case fast::GripperRule::kBridgeLateClose: return "bridge_late_close";
        case fast::GripperRule::kOpenAboveHalf: return "open_above_half";
    }
    return "?";
}

Result<fast::GripperRule> parse_gripper_rule(std::string_view name) {
    for (fast::GripperRule r : {fast::GripperRule::kNone, fast::GripperRule::kSign, fast::GripperRule::kBridgeLateClose,
                                fast::GripperRule::kOpenAboveHalf})
        if (name == gripper_rule_name(r)) return r;
    return Error::make(ErrorCode::kCorrupt, "%s is '%.*s', not none, sign, bridge_late_close or open_above_half", keys::kPolicyGripper,
                       static_cast<int>(name.size()), name.data());
}

Status PolicyConfig::validate() const {
    if (kind != kPolicyKindStructVla)
        return Error::make(ErrorCode::kUnsupported, "%s is '%s'; svla runs '%s'", keys::kPolicyKind, kind.c_str(), kPolicyKindStructVla);
    if (n_views < 1 || n_views > kPolicyConfigMaxViews)
        return Error::make(ErrorCode::kCorrupt, "%s has %d views; 1..%d are supported", keys::kPolicyViewNames, n_views,
                           kPolicyConfigMaxViews);
    for (int v = 0; v < n_views; v++) {
        if (view_names[v].empty()) return Error::make(ErrorCode::kCorrupt, "%s: view %d has no name", keys::kPolicyViewNames, v);
        if (view_width[v] < 8 || view_height[v] < 8 || view_width[v] > kPolicyMaxImageSide || view_height[v] > kPolicyMaxImageSide)
            return Error::make(ErrorCode::kCorrupt, "view %d (%s) is %d×%d pixels; 8..%d per side", v, view_names[v].c_str(),
                               view_width[v], view_height[v], kPolicyMaxImageSide);
    }
    struct Field { const char* key; int value, lo, hi; };
    const Field fields[] = {{keys::kPolicyHistory, history, 1, kPolicyMaxHistory},
                            {keys::kPolicyHorizon, horizon, 1, 1024},
                            {keys::kPolicyActionDim, action_dim, 1, 64},
                            {keys::kPolicyMaxNewTokens, max_new_tokens, 1, kPolicyMaxNewTokensLimit}};
    for (const Field& f : fields)
        if (f.value < f.lo || f.value > f.hi)
            return Error::make(ErrorCode::kCorrupt, "%s = %d is outside %d..%d", f.key, f.value, f.lo, f.hi);
    if (proprio_dim != 0)
        return Error::make(ErrorCode::kUnsupported, "%s = %d; StructVLA's policy takes no proprioception and svla has no prompt "
                           "layout for it", keys::kPolicyProprioDim, proprio_dim);
    if (int64_t{horizon} * action_dim > fast::kMaxChunkValues)
        return Error::make(ErrorCode::kCorrupt, "a %d×%d chunk is larger than %u values", horizon, action_dim, fast::kMaxChunkValues);
    if (norm_stats_key.empty()) return Error::make(ErrorCode::kCorrupt, "%s is empty", keys::kNormStatsKey);
    for (int v = 0; v < n_views; v++) {
        if ((resize_width[v] > 0) != (resize_height[v] > 0) || resize_width[v] < 0 || resize_width[v] > kPolicyMaxImageSide ||
            resize_height[v] > kPolicyMaxImageSide)
            return Error::make(ErrorCode::kCorrupt, "%s/%s of view %d is %d×%d", keys::kPolicyViewResizeWidth, keys::kPolicyViewResizeHeight, v,
                               resize_width[v], resize_height[v]);
        const int* c = crop[v];
        const bool none = c[0] == 0 && c[1] == 0 && c[2] == 0 && c[3] == 0;
        if (!none && (c[2] <= c[0] || c[3] <= c[1]))  // parse_crop_box; clamped to each frame
            return Error::make(ErrorCode::kCorrupt, "%s of view %d is %d,%d,%d,%d: right/bottom must be greater than left/top",
                               keys::kPolicyViewCrop, v, c[0], c[1], c[2], c[3]);
    }
    if (execute_actions < 0 || execute_actions > horizon)
        return Error::make(ErrorCode::kCorrupt, "%s = %d is outside 0..K (%d)", keys::kPolicyExecuteActions, execute_actions, horizon);
    if (stepping != "sync" && stepping != "async")
        return Error::make(ErrorCode::kCorrupt, "%s is '%s', not sync or async", keys::kPolicyStepping, stepping.c_str());
    return {};
}

namespace {
Status read_positive(const ModelImage& img, const char* key, int* out) {
    SVLA_ASSIGN_OR_RETURN(uint32_t v, img.get_u32(key));
    if (v > 1u << 20) return Error::make(ErrorCode::kCorrupt, "%s = %u is absurd", key, v);
    *out = static_cast<int>(v);
    return {};
}
}  // namespace

Result<PolicyConfig> PolicyConfig::from_image(const ModelImage& img) {
    PolicyConfig c;
    SVLA_ASSIGN_OR_RETURN(std::string_view kind, img.get_string(keys::kPolicyKind));
    c.kind = std::string(kind);
    if (img.has(keys::kPolicyProfile)) {
        SVLA_ASSIGN_OR_RETURN(std::string_view p, img.get_string(keys::kPolicyProfile));
        c.profile = std::string(p);
    }
    SVLA_ASSIGN_OR_RETURN(const MetaEntry* names, img.get_array(keys::kPolicyViewNames, MetaType::kString));
    SVLA_ASSIGN_OR_RETURN(const MetaEntry* widths, img.get_array(keys::kPolicyViewWidth, MetaType::kI32));
    SVLA_ASSIGN_OR_RETURN(const MetaEntry* heights, img.get_array(keys::kPolicyViewHeight, MetaType::kI32));
    if (names->count < 1 || names->count > kPolicyConfigMaxViews || widths->count != names->count || heights->count != names->count)
        return Error::make(ErrorCode::kCorrupt, "%s, %s and %s have %llu, %llu and %llu entries; they must agree, 1..%d",
                           keys::kPolicyViewNames, keys::kPolicyViewWidth, keys::kPolicyViewHeight,
                           static_cast<unsigned long long>(names->count), static_cast<unsigned long long>(widths->count),
                           static_cast<unsigned long long>(heights->count), kPolicyConfigMaxViews);
    c.n_views = static_cast<int>(names->count);
    const std::vector<std::string_view> view_names = names->strings();
    for (int v = 0; v < c.n_views; v++) {
        c.view_names[v] = std::string(view_names[v]);
        c.view_width[v] = widths->i32_at(v);
        c.view_height[v] = heights->i32_at(v);
    }
    if (img.has(keys::kPolicyViewResizeWidth) || img.has(keys::kPolicyViewResizeHeight)) {
        SVLA_ASSIGN_OR_RETURN(const MetaEntry* rw, img.get_array(keys::kPolicyViewResizeWidth, MetaType::kI32));
        SVLA_ASSIGN_OR_RETURN(const MetaEntry* rh, img.get_array(keys::kPolicyViewResizeHeight, MetaType::kI32));
        if (rw->count != names->count || rh->count != names->count)
            return Error::make(ErrorCode::kCorrupt, "%s and %s need one entry per view", keys::kPolicyViewResizeWidth, keys::kPolicyViewResizeHeight);
        for (int v = 0; v < c.n_views; v++) {
            c.resize_width[v] = rw->i32_at(v);
            c.resize_height[v] = rh->i32_at(v);
        }
    }
    if (img.has(keys::kPolicyViewCrop)) {
        SVLA_ASSIGN_OR_RETURN(const MetaEntry* cr, img.get_array(keys::kPolicyViewCrop, MetaType::kI32));
        if (cr->count != names->count * 4)
            return Error::make(ErrorCode::kCorrupt, "%s has %llu entries; 4 per view are %llu", keys::kPolicyViewCrop,
                               static_cast<unsigned long long>(cr->count), static_cast<unsigned long long>(names->count * 4));
        for (int v = 0; v < c.n_views; v++)
            for (int k = 0; k < 4; k++) c.crop[v][k] = cr->i32_at(v * 4 + k);
    }
    if (img.has(keys::kPolicyMinPixels)) {
        SVLA_ASSIGN_OR_RETURN(c.min_pixels, img.get_u32(keys::kPolicyMinPixels));
    }
    if (img.has(keys::kPolicyMaxPixels)) {
        SVLA_ASSIGN_OR_RETURN(c.max_pixels, img.get_u32(keys::kPolicyMaxPixels));
    }
    if (img.has(keys::kPolicyActionHistory)) {
        SVLA_ASSIGN_OR_RETURN(c.action_history, img.get_bool(keys::kPolicyActionHistory));
    }
    if (img.has(keys::kPolicyExecuteActions)) {
        SVLA_TRY(read_positive(img, keys::kPolicyExecuteActions, &c.execute_actions));
    }
    if (img.has(keys::kPolicyStepping)) {
        SVLA_ASSIGN_OR_RETURN(std::string_view st, img.get_string(keys::kPolicyStepping));
        c.stepping = std::string(st);
    }
    if (img.has(keys::kPolicySourceRotate180)) {
        SVLA_ASSIGN_OR_RETURN(c.source_rotate_180, img.get_bool(keys::kPolicySourceRotate180));
    }
    if (img.has(keys::kNormStatsFloat32)) {
        SVLA_ASSIGN_OR_RETURN(c.norm_stats_float32, img.get_bool(keys::kNormStatsFloat32));
    }
    SVLA_TRY(read_positive(img, keys::kPolicyHistory, &c.history));
    SVLA_TRY(read_positive(img, keys::kPolicyHorizon, &c.horizon));
    SVLA_TRY(read_positive(img, keys::kPolicyActionDim, &c.action_dim));
    SVLA_TRY(read_positive(img, keys::kPolicyMaxNewTokens, &c.max_new_tokens));
    SVLA_TRY(read_positive(img, keys::kPolicyProprioDim, &c.proprio_dim));
    SVLA_ASSIGN_OR_RETURN(std::string_view gripper, img.get_string(keys::kPolicyGripper));
    SVLA_ASSIGN_OR_RETURN(c.gripper, parse_gripper_rule(gripper));
    if (c.gripper == fast::GripperRule::kBridgeLateClose) {
        SVLA_ASSIGN_OR_RETURN(c.late_close_steps, img.get_u32(keys::kPolicyLateClose));
    }
    SVLA_ASSIGN_OR_RETURN(std::string_view stats_key, img.get_string(keys::kNormStatsKey));
    c.norm_stats_key = std::string(stats_key);
    if (img.has(keys::kPolicySynthetic)) {
        SVLA_ASSIGN_OR_RETURN(c.synthetic, img.get_bool(keys::kPolicySynthetic));
    }
    if (img.has(keys::kSource)) {
        SVLA_ASSIGN_OR_RETURN(std::string_view s, img.get_string(keys::kSource));
        c.source = std::string(s);
    }
    SVLA_TRY(c.validate());
    return c;
}

void PolicyConfig::write_to(ModelImageWriter& w) const {
    w.set_string(keys::kPolicyKind, kind);
    if (!profile.empty()) w.set_string(keys::kPolicyProfile, profile);
    std::vector<std::string> names(view_names, view_names + n_views);
    w.set_string_array(keys::kPolicyViewNames, names);
    w.set_i32_array(keys::kPolicyViewWidth, std::vector<int32_t>(view_width, view_width + n_views));
    w.set_i32_array(keys::kPolicyViewHeight, std::vector<int32_t>(view_height, view_height + n_views));
    std::vector<int32_t> rw(n_views), rh(n_views), cr;
    for (int v = 0; v < n_views; v++) {
        rw[v] = resize_width[v] > 0 ? resize_width[v] : view_width[v];
        rh[v] = resize_height[v] > 0 ? resize_height[v] : view_height[v];
        cr.insert(cr.end(), crop[v], crop[v] + 4);
    }
    w.set_i32_array(keys::kPolicyViewResizeWidth, rw);
    w.set_i32_array(keys::kPolicyViewResizeHeight, rh);
    w.set_i32_array(keys::kPolicyViewCrop, cr);
    w.set_u32(keys::kPolicyMinPixels, min_pixels);
    w.set_u32(keys::kPolicyMaxPixels, max_pixels);
    w.set_bool(keys::kPolicyActionHistory, action_history);
    w.set_u32(keys::kPolicyExecuteActions, static_cast<uint32_t>(execute_actions));
    w.set_string(keys::kPolicyStepping, stepping);
    w.set_bool(keys::kNormStatsFloat32, norm_stats_float32);
    w.set_bool(keys::kPolicySourceRotate180, source_rotate_180);
    w.set_u32(keys::kPolicyHistory, static_cast<uint32_t>(history));
    w.set_u32(keys::kPolicyHorizon, static_cast<uint32_t>(horizon));
    w.set_u32(keys::kPolicyActionDim, static_cast<uint32_t>(action_dim));
    w.set_u32(keys::kPolicyMaxNewTokens, static_cast<uint32_t>(max_new_tokens));
    w.set_u32(keys::kPolicyProprioDim, static_cast<uint32_t>(proprio_dim));
    w.set_string(keys::kPolicyGripper, gripper_rule_name(gripper));
    if (gripper == fast::GripperRule::kBridgeLateClose) w.set_u32(keys::kPolicyLateClose, late_close_steps);
    w.set_string(keys::kNormStatsKey, norm_stats_key);
    w.set_bool(keys::kPolicySynthetic, synthetic);
    w.set_string(keys::kTokenizerKind, kTokenizerEmu3Tiktoken);
}

}  // namespace svla::runtime
