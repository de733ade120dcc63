// svla-keysteps — every parameter of StructVLA's keystep extractors, the three presets that fill
// them, and the table that turns them into command-line flags.
//
// Names are the reference's (`structured_frames_extract.py` / `extract_real_robot.py` at
// wm-planner/structvla), so a reference command line translates flag by flag: `--still_min_gap 20`
// and `--still-min-gap 20` both work. Defaults come from `DATASET_PRESETS` (simpler, libero) and
// from the argparse defaults of `extract_real_robot.py` (real); docs/keysteps.md lists them.
#pragma once

#include <string>
#include <vector>

#include "kernels/base/status.h"

namespace svla::tools::keysteps {

// Which rule set runs. kBridge and kLibero are the two `logic_profile`s of the unified extractor;
// kReal is `extract_real_robot.py`.
enum class Logic { kBridge, kLibero, kReal };

const char* logic_name(Logic logic);

struct Params {
    Logic logic = Logic::kBridge;
    std::string preset = "simpler";  // the name given to --preset (the reference's --datasets)

    // Gripper change points.
    int min_changes = 0;             // fewer change points than this: drop them all
    int bad_cp_min_interval = 0;     // libero: change points this close (<=) are clustered
    int max_cp_per_episode = 0;      // libero: more raw change points than this ...
    bool skip_bad_cp_episode = false;// ... skip the episode (only with this set)

    // Flip keysteps (after a gripper change).
    int max_lookahead = 12;          // scan at most this many steps after the change point
    int min_offset_after_flip = 1;   // start the scan this many steps after it (at least 1)
    int pre_move_horizon = 2;        // bridge/real: look this far ahead for motion onset
    double grip_settle_eps = 0.05;   // |Δgripper| at most this ...
    int grip_settle_win = 2;         // ... over this many frames = settled
    int min_window = 2;              // flips with a window of at most this many frames ...
    double mag_thresh = 0.2;         // ... need this much summed mean motion to survive
    double flip_pos_pctl = 70.0;     // onset threshold: this percentile of |xyz| ...
    double flip_rot_pctl = 70.0;     //                  ... and of |rpy| ...
    double flip_scale = 0.9;         // ... times this ...
    double flip_pos_min = 0.05;      // ... but at least this
    double flip_rot_min = 0.05;
    int flip_ema_win = 2;            // bridge/real: EMA window, alpha = 2/(w+1); <=1 = no smoothing
    double flip_hysteresis = 0.7;    // bridge/real: "still" below onset threshold x this

    // Still keysteps (kinematic turning points).
    double still_pos_pctl = 35.0;    // still threshold: this percentile of |xyz| ...
    double still_rot_pctl = 35.0;
    double still_scale = 1.2;        // ... times this ...
    double still_pos_max = 0.5;      // ... but at most this
    double still_rot_max = 0.5;
    int still_win = 4;               // window length W (frames ending at t)
    int still_min_gap = 10;          // distance to every keystep already chosen
    int still_flip_guard = 1;        // bridge/real: |t - flip| must exceed this
    double still_max_scale = 3.0;    // window maximum <= threshold x this
    int still_ema_win = 3;           // real: EMA window of the mean test (unused by the unified logics)
    double still_hysteresis = 1.2;   // window mean <= threshold x this
    double still_ratio = 0.5;        // share of frames below both thresholds
    int still_cp_guard = 0;          // libero: |t - change point| must exceed this
    int still_start_offset = 0;      // libero: no stills before this step
    int still_relax_dist = 0;        // libero: this far from every flip, relax (<=0: never)
    double still_relax_scale = 1.0;  // libero: relaxed thresholds = threshold x this
    double still_relax_ratio = 0.0;  // libero: relaxed ratio
    bool no_still_keys = false;      // no still keysteps at all

    // Backfill (episodes with fewer than two keysteps).
    int backfill_min_gap = 10;
    int backfill_tail_offset = 3;
    // Tail offset when an episode has no keystep at all. The bridge logic uses backfill_tail_offset
    // there; the libero logic hard-codes 10 whatever the preset (structured_frames_extract.py,
    // run_libero_profile: `tail_pref = last_step_in_ep - 10`). -1 = that logic's choice.
    int backfill_empty_tail_offset = -1;

    // Real robot: midpoint gap filling.
    int sparse_gap_limit = 20;

    // Accepted like the reference, with no effect there either.
    int max_keystep_gap = 10;
    double rot_weight = 1.0;
    bool no_gap_fill = true;
    bool dump_actions_on_empty = false;

    int empty_tail_offset() const {
        if (backfill_empty_tail_offset >= 0) return backfill_empty_tail_offset;
        return logic == Logic::kLibero ? 10 : backfill_tail_offset;
    }
};

// "simpler", "libero" or "real"; other names are refused.
Result<Params> preset_params(const std::string& name);

// Range checks (percentiles in [0, 100], finite numbers, windows >= 0, ...).
Status validate(const Params& p);

// One command-line flag per field above.
struct ParamFlag {
    const char* name;     // reference spelling, e.g. "still_min_gap"
    enum class Kind { kInt, kDouble, kBool } kind;
    int Params::*int_field;
    double Params::*double_field;
    bool Params::*bool_field;
    const char* help;
    const char* used_by;  // "bridge,libero,real" subsets, for the docs and --help
};
const std::vector<ParamFlag>& param_flags();

// Finds a flag by either spelling (dashes or underscores); nullptr if unknown.
const ParamFlag* find_param_flag(const std::string& name);

// Sets a flag from its text value ("12", "0.05", "true"/"false"/"1"/"0").
Status set_param(Params& p, const ParamFlag& flag, const std::string& value);

// The value of a flag as text (ints and bools as the reference's JSON, doubles as Python repr).
std::string param_value_text(const Params& p, const ParamFlag& flag);

}  // namespace svla::tools::keysteps
