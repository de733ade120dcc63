// svla-keysteps — presets and flags (see params.h).
#include "tools/keysteps/params.h"

#include <charconv>
#include <cmath>
#include <cstring>

#include "tools/keysteps/pyformat.h"

namespace svla::tools::keysteps {

const char* logic_name(Logic logic) {
    switch (logic) {
        case Logic::kBridge: return "bridge";
        case Logic::kLibero: return "libero";
        case Logic::kReal: return "real";
    }
    return "?";
}

Result<Params> preset_params(const std::string& name) {
    Params p;  // the field initialisers are BASE_DEFAULTS = the `simpler` preset
    p.preset = name;
    if (name == "simpler") return p;
    if (name == "libero") {
        // structured_frames_extract.py, DATASET_PRESETS['libero']['overrides'].
        p.logic = Logic::kLibero;
        p.flip_pos_pctl = p.flip_rot_pctl = 80.0;
        p.flip_pos_min = p.flip_rot_min = 0.04;
        p.still_pos_pctl = p.still_rot_pctl = 25.0;
        p.still_scale = 1.0;
        p.still_pos_max = p.still_rot_max = 999.0;
        p.still_min_gap = 20;
        p.still_flip_guard = 20;
        p.still_max_scale = 1.5;
        p.still_hysteresis = 1.5;
        p.still_cp_guard = 20;
        p.still_start_offset = 20;
        p.still_relax_dist = 40;
        p.still_relax_scale = 1.5;
        p.still_relax_ratio = 0.4;
        p.bad_cp_min_interval = 20;
        p.max_cp_per_episode = 20;
        p.max_keystep_gap = 999;
        p.backfill_tail_offset = 10;
        return p;
    }
    if (name == "real") {
        // extract_real_robot.py, argparse defaults of main().
        p.logic = Logic::kReal;
        p.still_pos_pctl = 20.0;
        p.still_rot_pctl = 25.0;
        p.still_pos_max = 0.35;
        p.still_rot_max = 0.40;
        p.still_min_gap = 15;
        p.flip_pos_pctl = p.flip_rot_pctl = 65.0;
        p.flip_pos_min = p.flip_rot_min = 0.35;
        p.flip_scale = 1.0;
        p.still_scale = 1.5;
        p.still_win = 4;
        p.still_flip_guard = 2;
        p.still_max_scale = 2.0;
        p.still_ema_win = 3;
        p.still_hysteresis = 1.0;
        p.still_ratio = 0.6;
        p.max_lookahead = 15;
        p.min_offset_after_flip = 0;
        p.pre_move_horizon = 3;
        p.grip_settle_eps = 0.05;
        p.grip_settle_win = 3;
        p.flip_ema_win = 3;
        p.flip_hysteresis = 0.8;
        p.sparse_gap_limit = 20;
        return p;
    }
    return Error::make(ErrorCode::kInvalidArgument, "unknown preset '%s' (expected simpler, libero or real)",
                       name.c_str());
}

namespace {

using K = ParamFlag::Kind;
#define SVLA_INT(f, help, used) {#f, K::kInt, &Params::f, nullptr, nullptr, help, used}
#define SVLA_DBL(f, help, used) {#f, K::kDouble, nullptr, &Params::f, nullptr, help, used}
#define SVLA_BOOL(f, help, used) {#f, K::kBool, nullptr, nullptr, &Params::f, help, used}

const std::vector<ParamFlag> kFlags = {
    SVLA_INT(min_changes, "fewer gripper change points than this: ignore them all", "bridge,libero"),
    SVLA_INT(bad_cp_min_interval, "cluster change points at most this many steps apart (keep the last)", "libero"),
    SVLA_INT(max_cp_per_episode, "with --skip_bad_cp_episode: skip episodes with more raw change points", "libero"),
    SVLA_BOOL(skip_bad_cp_episode, "skip episodes with more than max_cp_per_episode change points", "libero"),
    SVLA_INT(max_lookahead, "scan at most this many steps after a change point", "bridge,libero,real"),
    SVLA_INT(min_offset_after_flip, "start the scan this many steps after the change point (>= 1 in effect)",
             "bridge,libero,real"),
    SVLA_INT(pre_move_horizon, "look this many steps ahead for the motion onset", "bridge,real"),
    SVLA_DBL(grip_settle_eps, "gripper settled: |delta g| at most this ...", "bridge,libero,real"),
    SVLA_INT(grip_settle_win, "... over this many consecutive frames", "bridge,libero,real"),
    SVLA_INT(min_window, "flip windows of at most this many frames must pass the magnitude check",
             "bridge,libero"),
    SVLA_DBL(mag_thresh, "magnitude check: sum of |mean action[0:6]| x rows must reach this", "bridge,libero"),
    SVLA_DBL(flip_pos_pctl, "percentile of |xyz| for the motion-onset threshold", "bridge,libero,real"),
    SVLA_DBL(flip_rot_pctl, "percentile of |rpy| for the motion-onset threshold", "bridge,libero,real"),
    SVLA_DBL(flip_scale, "onset thresholds = percentile x this", "bridge,libero,real"),
    SVLA_DBL(flip_pos_min, "onset threshold floor (xyz)", "bridge,libero,real"),
    SVLA_DBL(flip_rot_min, "onset threshold floor (rpy)", "bridge,libero,real"),
    SVLA_INT(flip_ema_win, "EMA window for the onset test, alpha = 2/(w+1); <= 1: raw", "bridge,real"),
    SVLA_DBL(flip_hysteresis, "a frame is still while smoothed speed <= onset threshold x this", "bridge,real"),
    SVLA_DBL(still_pos_pctl, "percentile of |xyz| for the still threshold", "bridge,libero,real"),
    SVLA_DBL(still_rot_pctl, "percentile of |rpy| for the still threshold", "bridge,libero,real"),
    SVLA_DBL(still_scale, "still thresholds = percentile x this", "bridge,libero,real"),
    SVLA_DBL(still_pos_max, "still threshold cap (xyz)", "bridge,libero,real"),
    SVLA_DBL(still_rot_max, "still threshold cap (rpy)", "bridge,libero,real"),
    SVLA_INT(still_win, "still window length W (frames ending at t)", "bridge,libero,real"),
    SVLA_INT(still_min_gap, "minimum distance from every keystep already chosen", "bridge,libero,real"),
    SVLA_INT(still_flip_guard, "|t - flip keystep| must exceed this", "bridge,real"),
    SVLA_DBL(still_max_scale, "window maximum must stay <= threshold x this", "bridge,libero,real"),
    SVLA_INT(still_ema_win, "EMA window of the mean test", "real"),
    SVLA_DBL(still_hysteresis, "window mean must stay <= threshold x this", "bridge,libero,real"),
    SVLA_DBL(still_ratio, "share of window frames below both thresholds", "bridge,libero,real"),
    SVLA_INT(still_cp_guard, "|t - change point| must exceed this", "libero"),
    SVLA_INT(still_start_offset, "no still keystep before this step", "libero"),
    SVLA_INT(still_relax_dist, "relax the still test this far from every flip (<= 0: never)", "libero"),
    SVLA_DBL(still_relax_scale, "relaxed thresholds = threshold x this (capped by still_max_scale)", "libero"),
    SVLA_DBL(still_relax_ratio, "ratio required where relaxed", "libero"),
    SVLA_BOOL(no_still_keys, "no still keysteps", "bridge,libero,real"),
    SVLA_INT(backfill_min_gap, "backfilled steps keep at least this distance from chosen ones", "bridge,libero"),
    SVLA_INT(backfill_tail_offset, "backfill preference: last step - this", "bridge,libero"),
    SVLA_INT(backfill_empty_tail_offset,
             "tail offset when an episode has no keystep (-1: bridge uses backfill_tail_offset, libero 10)",
             "bridge,libero"),
    SVLA_INT(sparse_gap_limit, "insert a midpoint into every gap larger than this", "real"),
    SVLA_INT(max_keystep_gap, "accepted, no effect (as in the reference)", "none"),
    SVLA_DBL(rot_weight, "accepted, no effect (as in the reference)", "none"),
    SVLA_BOOL(no_gap_fill, "accepted, no effect (as in the reference)", "none"),
    SVLA_BOOL(dump_actions_on_empty, "accepted, no effect (as in the reference)", "none"),
};

#undef SVLA_INT
#undef SVLA_DBL
#undef SVLA_BOOL

std::string underscored(const std::string& name) {
    std::string s = name;
    for (char& c : s)
        if (c == '-') c = '_';
    return s;
}

}  // namespace

const std::vector<ParamFlag>& param_flags() { return kFlags; }

const ParamFlag* find_param_flag(const std::string& name) {
    std::string key = underscored(name);
    for (const ParamFlag& f : kFlags)
        if (key == f.name) return &f;
    return nullptr;
}

Status set_param(Params& p, const ParamFlag& flag, const std::string& value) {
    const char* b = value.data();
    const char* e = value.data() + value.size();
    switch (flag.kind) {
        case K::kInt: {
            long long v = 0;
            auto r = std::from_chars(b, e, v);
            if (r.ec != std::errc() || r.ptr != e || v < -1000000000LL || v > 1000000000LL)
                return Error::make(ErrorCode::kInvalidArgument, "--%s: '%s' is not an integer", flag.name,
                                   value.c_str());
            p.*flag.int_field = static_cast<int>(v);
            return Status();
        }
        case K::kDouble: {
            double v = 0;
            auto r = std::from_chars(b, e, v);
            if (r.ec != std::errc() || r.ptr != e || !std::isfinite(v))
                return Error::make(ErrorCode::kInvalidArgument, "--%s: '%s' is not a finite number", flag.name,
                                   value.c_str());
            p.*flag.double_field = v;
            return Status();
        }
        case K::kBool: {
            if (value == "1" || value == "true" || value == "True") {
                p.*flag.bool_field = true;
            } else if (value == "0" || value == "false" || value == "False") {
                p.*flag.bool_field = false;
            } else {
                return Error::make(ErrorCode::kInvalidArgument, "--%s: '%s' is not true/false", flag.name,
                                   value.c_str());
            }
            return Status();
        }
    }
    return Error(ErrorCode::kInternal, "unknown flag kind");
}

std::string param_value_text(const Params& p, const ParamFlag& flag) {
    switch (flag.kind) {
        case K::kInt: return std::to_string(p.*flag.int_field);
        case K::kBool: return p.*flag.bool_field ? "true" : "false";
        case K::kDouble: {
            std::string s;
            append_py_repr(s, p.*flag.double_field);
            return s;
        }
    }
    return "";
}

Status validate(const Params& p) {
    const double pctls[] = {p.flip_pos_pctl, p.flip_rot_pctl, p.still_pos_pctl, p.still_rot_pctl};
    const char* names[] = {"flip_pos_pctl", "flip_rot_pctl", "still_pos_pctl", "still_rot_pctl"};
    for (int i = 0; i < 4; ++i)
        if (!(pctls[i] >= 0.0 && pctls[i] <= 100.0))
            return Error::make(ErrorCode::kInvalidArgument, "--%s must be in [0, 100] (numpy.percentile), got %g",
                               names[i], pctls[i]);
    for (const ParamFlag& f : kFlags)
        if (f.kind == K::kDouble && !std::isfinite(p.*f.double_field))
            return Error::make(ErrorCode::kInvalidArgument, "--%s must be finite", f.name);
    // Windows and horizons index arrays; the reference would fail or loop forever on huge values.
    const int windows[] = {p.max_lookahead, p.pre_move_horizon, p.grip_settle_win, p.still_win, p.flip_ema_win,
                           p.still_ema_win};
    const char* wnames[] = {"max_lookahead", "pre_move_horizon", "grip_settle_win", "still_win", "flip_ema_win",
                            "still_ema_win"};
    for (int i = 0; i < 6; ++i)
        if (windows[i] < -1000000 || windows[i] > 1000000)
            return Error::make(ErrorCode::kInvalidArgument, "--%s=%d is out of range", wnames[i], windows[i]);
    return Status();
}

}  // namespace svla::tools::keysteps
