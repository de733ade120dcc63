// svla-keysteps — StructVLA's structured-frame (keystep) extraction for one episode.
//
// A keystep is a frame the planner learns to predict. Three cues pick them from the actions alone:
//  * flip   — after each gripper change, the last quasi-static frame before large motion resumes;
//  * still  — the end of a window of W frames in which the arm is (mostly) at rest;
//  * backfill / gap_fill / end — coverage rules for episodes whose cues are sparse.
// The rules, thresholds and tie-breaking are those of wm-planner/structvla
// `tools/structured_frames/structured_frames_extract.py` (logics bridge, libero) and
// `extract_real_robot.py` (logic real), including their float32/float64 arithmetic, so the keysteps
// are the reference's, row for row. docs/keysteps.md describes each rule.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "tools/keysteps/params.h"

namespace svla::tools::keysteps {

enum class KeystepType : uint8_t { kFlip, kStill, kBackfill, kGapFill, kEnd };
const char* keystep_type_name(KeystepType type);
inline constexpr int kKeystepTypeCount = 5;

// How the gripper command was turned into open/closed bits.
enum class BinarizeMode : uint8_t { kGt05, kGt0, kSign };
const char* binarize_mode_name(BinarizeMode mode);

struct Keystep {
    KeystepType type = KeystepType::kFlip;
    int change_point = -1;      // flips: the change point; otherwise -1
    int step_before = 0;        // the "before" frame (meaning depends on type and logic)
    int step_keystep = 0;       // the keystep frame
    int gripper_before = 0;
    int gripper_after = 0;
    double pos_delta = 0;       // translational measure at the keystep (see docs per type)
    double rot_delta = 0;       // rotational measure at the keystep
    int lookahead_used = 0;     // flips (unified): keystep - change point
    bool found_premove = false; // flips: a motion onset was found inside the scan
};

// Per-episode thresholds (StructVLA: compute_episode_thresholds).
struct Thresholds {
    double flip_enter_pos = 0, flip_enter_rot = 0;
    double still_pos = 0, still_rot = 0;
};

// Every decision a rule makes, counted; tests use it to show each rule fires.
enum class Rule : uint8_t {
    kBinarizeGt05, kBinarizeGt0, kBinarizeSign, kBinarizeNoChange,
    kMinChangesDropped,
    kCpClusterMerged, kBadCpEpisodeSkipped,
    kSettleFound, kSettleMissing,
    kFlipOnset, kFlipOnsetAtSettle, kFlipNoOnset, kFlipHysteresisMoved, kFlipScanStoppedByRegrip,
    kShortFlipRejected, kShortFlipKept, kForcedCpFilterSkipped,
    kStillAccepted, kStillAcceptedRelaxed,
    kStillRejectedStart, kStillRejectedGap, kStillRejectedFlipGuard, kStillRejectedCpGuard,
    kStillRejectedGripper, kStillRejectedRatio, kStillRejectedMax, kStillRejectedMean,
    kBackfillEmptyMid, kBackfillEmptyTail, kBackfillSingleTail, kBackfillSingleHead, kBackfillNoValidStep,
    kRealFlipOnAnchor, kRealStillOnTakenStep, kGapFillMidpoint, kGapFillTwoAnchors, kEndRow,
    kCount
};
inline constexpr int kRuleCount = static_cast<int>(Rule::kCount);
const char* rule_name(Rule rule);
using RuleCounts = std::array<uint64_t, kRuleCount>;

struct EpisodeResult {
    std::vector<Keystep> keysteps;  // output order (sorted by step, stable)
    Thresholds thresholds;
    BinarizeMode mode = BinarizeMode::kSign;
    bool skipped = false;           // libero: too many change points with skip_bad_cp_episode
    std::vector<int> raw_change_points;
    std::vector<int> change_points; // after clustering (libero), else = raw
    RuleCounts rules{};             // this episode's decisions
    std::array<int, kKeystepTypeCount> counts{};
};

// Runs one logic over episodes one at a time. Scratch buffers are kept between episodes, so a long
// run allocates only when an episode is longer than every one before it.
class Extractor {
public:
    explicit Extractor(const Params& params) : p_(params) {}

    // `action` is T x D, row-major, float32 (normalised if normalisation was asked for);
    // D >= 7 for the bridge and libero logics, D >= 6 for real (the gripper is the last column).
    // `original` (optional, same layout) is the action as read, before the float32 cast: the
    // real-robot gap_fill/end rows binarise the gripper from it, as the script does.
    const EpisodeResult& run(const float* action, int steps, int dims, const double* original = nullptr);

    // The per-step magnitudes of the last episode (for plots): raw and EMA-smoothed.
    const std::vector<float>& pos() const { return pos_; }
    const std::vector<float>& rot() const { return rot_; }
    const std::vector<float>& pos_smooth() const { return pos_s_; }
    const std::vector<float>& rot_smooth() const { return rot_s_; }
    const std::vector<uint8_t>& gripper_bits() const { return bits_; }
    const std::vector<float>& gripper() const { return g_; }
    const Params& params() const { return p_; }

private:
    void run_unified();
    void run_real();
    void binarize();
    void compute_thresholds(bool real);
    int settle_end(int cp, bool* found) const;
    struct FlipScan {
        uint8_t target;   // the new gripper bit
        int settle_end, start, end;
    };
    FlipScan flip_scan(int cp);
    Keystep flip_at(int cp, int keystep, bool found_premove) const;
    Keystep pick_flip_bridge(int cp, const std::vector<float>& pos_s, const std::vector<float>& rot_s);
    Keystep pick_flip_libero(int cp);
    bool short_flip_rejected(int cp, int keystep);
    void collect_stills(std::vector<Keystep>& out);
    void backfill(std::vector<Keystep>& keysteps);
    Keystep backfill_item(int step) const;
    Keystep full_item(int step, KeystepType type) const;
    void count(Rule r) { ++res_.rules[static_cast<size_t>(r)]; }

    Params p_;
    const float* a_ = nullptr;
    const double* original_ = nullptr;
    int T_ = 0, D_ = 0;
    EpisodeResult res_;
    std::vector<float> pos_, rot_, pos_s_, rot_s_, g_, dg_, mean_pos_, mean_rot_, scratch_;
    std::vector<uint8_t> bits_;
    std::vector<uint8_t> forced_;      // per step: change point kept from a cluster (libero)
    std::vector<int> used_, flip_steps_, cp_steps_;
    std::vector<uint8_t> slot_;        // real: what occupies each step (anchor, flip, still)
    std::vector<int> slot_index_;      // real: which flip / still
};

}  // namespace svla::tools::keysteps
