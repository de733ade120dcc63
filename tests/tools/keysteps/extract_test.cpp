// One test (or a few) per extraction rule, on hand-built episodes whose answer follows from the rule
// by hand (the derivation is in each test's comment). Every case that uses only the reference's own
// parameters was also run once through StructVLA's extractor on the same actions and gave the same
// keysteps (backfill_empty_tail_offset is svla's); tests/tools/keysteps/parity_test.sh does the
// reference comparison at scale.
//
// Episodes are built with the motion on one axis, so |a[0:3]| = |pos| and |a[3:6]| = |rot| exactly.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "tools/keysteps/extract.h"

namespace svla::tools::keysteps {
namespace {

constexpr float kOpen = 1.0f, kClosed = -1.0f;

struct Ep {
    std::vector<float> a;
    int T = 0;
    Ep& step(float pos, float rot, float g, int n = 1) {
        for (int i = 0; i < n; ++i) {
            a.insert(a.end(), {pos, 0, 0, rot, 0, 0, g});
            ++T;
        }
        return *this;
    }
    Ep& set(int t, int d, float v) {
        a[static_cast<size_t>(t) * 7 + static_cast<size_t>(d)] = v;
        return *this;
    }
};

Params preset(const char* name) { return preset_params(name).value(); }

EpisodeResult run(const Params& p, const Ep& e) {
    Extractor ex(p);
    return ex.run(e.a.data(), e.T, 7);
}

std::vector<int> steps_of(const EpisodeResult& r, KeystepType type) {
    std::vector<int> s;
    for (const Keystep& k : r.keysteps)
        if (k.type == type) s.push_back(k.step_keystep);
    return s;
}

std::vector<std::pair<KeystepType, int>> summary(const EpisodeResult& r) {
    std::vector<std::pair<KeystepType, int>> s;
    for (const Keystep& k : r.keysteps) s.emplace_back(k.type, k.step_keystep);
    return s;
}

uint64_t fired(const EpisodeResult& r, Rule rule) { return r.rules[static_cast<size_t>(rule)]; }

using KT = KeystepType;

// --- thresholds ------------------------------------------------------------------------------------

TEST(Thresholds, NumpyLinearPercentileWithFloorsAndCaps) {
    // |pos| = 0.1, 0.2, 0.35, 0.7 (float32). numpy.percentile(.., 70) = 0.38499999344348895 (NumPy 1.24:
    // index 2.1, 0.35f + float32(0.7f - 0.35f) * 0.1); the rotation is zero, so its floor applies.
    Ep e;
    for (float v : {0.1f, 0.2f, 0.35f, 0.7f}) e.step(v, 0, kOpen);
    EpisodeResult r = run(preset("simpler"), e);
    EXPECT_EQ(r.thresholds.flip_enter_pos, 0.38499999344348895 * 0.9);
    EXPECT_EQ(r.thresholds.flip_enter_rot, 0.05);  // max(0 * 0.9, flip_rot_min)
    // p35: index 1.05 -> 0.2f + float32(0.35f - 0.2f) * 0.05 (gamma < 0.5: from the lower end).
    const double p35 = static_cast<double>(0.2f) + static_cast<double>(0.35f - 0.2f) * (3 * 0.35 - 1);
    EXPECT_EQ(r.thresholds.still_pos, p35 * 1.2);
    EXPECT_EQ(r.thresholds.still_rot, 0.0);
    Params capped = preset("simpler");
    capped.still_pos_max = 0.1;  // min(p35 * 1.2, still_pos_max)
    EXPECT_EQ(run(capped, e).thresholds.still_pos, 0.1);
}

TEST(Thresholds, NonFiniteMagnitudesCountAsZero) {
    Ep e;
    e.step(1.0f, 0, kOpen, 4).set(2, 0, std::numeric_limits<float>::quiet_NaN());
    // Sorted with NaN -> 0: 0, 1, 1, 1; p70 at index 2.1 is 1.
    EXPECT_EQ(run(preset("simpler"), e).thresholds.flip_enter_pos, 0.9);
}

// --- gripper bits ----------------------------------------------------------------------------------

TEST(Binarize, FirstModeThatChangesWins) {
    Ep gt05, gt0, sign, none;
    gt05.step(0, 0, 1.0f, 3).step(0, 0, 0.0f, 3);
    gt0.step(0, 0, 0.3f, 3).step(0, 0, -0.3f, 3);    // never above 0.5
    sign.step(0, 0, 0.0f, 3).step(0, 0, -0.4f, 3);   // never above 0; sign(0) >= 0
    none.step(0, 0, 0.7f, 6);
    EXPECT_EQ(run(preset("simpler"), gt05).mode, BinarizeMode::kGt05);
    EXPECT_EQ(run(preset("simpler"), gt0).mode, BinarizeMode::kGt0);
    EXPECT_EQ(run(preset("simpler"), sign).mode, BinarizeMode::kSign);
    EpisodeResult r = run(preset("simpler"), none);
    EXPECT_EQ(r.mode, BinarizeMode::kSign);
    EXPECT_TRUE(r.raw_change_points.empty());
    EXPECT_EQ(fired(r, Rule::kBinarizeNoChange), 1u);
    EXPECT_EQ(run(preset("real"), gt05).mode, BinarizeMode::kGt0);  // real: always g > 0
}

TEST(ChangePoints, MinChangesDropsThemAll) {
    Ep e;
    e.step(0, 0, kOpen, 10).step(0, 0, kClosed, 10);
    Params p = preset("simpler");
    p.min_changes = 2;
    EpisodeResult r = run(p, e);
    EXPECT_TRUE(r.change_points.empty());
    EXPECT_TRUE(steps_of(r, KT::kFlip).empty());
    EXPECT_EQ(fired(r, Rule::kMinChangesDropped), 1u);
}

// --- flips, bridge logic ---------------------------------------------------------------------------

// Gripper closes at 5; the arm rests until 9 and moves (|pos| = 1) from 10. Onset 0.9 (p70 = 1),
// settle window [6, 7] -> scan from 7. EMA(2/3): 0.667 at 10, 0.889 at 11, 0.963 at 12 > 0.9, so the
// onset is k = 12 and the keystep k - 1 = 11. No still fits 10 steps away from 11; the single
// keystep lies after the middle (9), so one backfill goes to the nearest step >= 10 from 11 to
// (0 + 11) // 2 = 5: step 1.
TEST(FlipBridge, LastStillFrameBeforeMotionOnset) {
    Ep e;
    e.step(0, 0, kOpen, 5).step(0, 0, kClosed, 5).step(1, 0, kClosed, 10);
    EpisodeResult r = run(preset("simpler"), e);
    ASSERT_EQ(summary(r), (std::vector<std::pair<KT, int>>{{KT::kBackfill, 1}, {KT::kFlip, 11}}));
    const Keystep& f = r.keysteps[1];
    EXPECT_EQ(f.change_point, 5);
    EXPECT_EQ(f.step_before, 4);
    EXPECT_EQ(f.gripper_before, 1);
    EXPECT_EQ(f.gripper_after, 0);
    EXPECT_TRUE(f.found_premove);
    EXPECT_EQ(f.lookahead_used, 6);
    EXPECT_EQ(f.pos_delta, 1.0);
    EXPECT_EQ(fired(r, Rule::kSettleFound), 1u);
    EXPECT_EQ(fired(r, Rule::kBackfillSingleHead), 1u);
    const Keystep& b = r.keysteps[0];
    EXPECT_EQ(b.step_before, 0);
    EXPECT_EQ(b.pos_delta, 0.0);  // |a[1, 0:3] - a[0, 0:3]|
}

// The arm already moves while the gripper ramps 1 -> 0.4 -> -0.2 -> -0.8 -> -1: it settles only at
// [9, 10], and motion is above the onset right there, so the keystep is the settle end (10), not k-1.
TEST(FlipBridge, OnsetClampedToSettleEnd) {
    Ep e;
    e.step(0, 0, kOpen, 3).step(1, 0, kOpen, 2).step(1, 0, 0.4f).step(1, 0, -0.2f).step(1, 0, -0.8f).step(1, 0, kClosed, 12);
    EpisodeResult r = run(preset("simpler"), e);
    ASSERT_EQ(steps_of(r, KT::kFlip), (std::vector<int>{10}));
    EXPECT_EQ(fired(r, Rule::kFlipOnsetAtSettle), 1u);
}

// No onset within the lookahead: the keystep is the last frame whose smoothed speed stayed under
// onset x hysteresis (0.05 x 0.7 = 0.035). |pos| = 0.04 from 12 pushes the EMA past 0.035 at 13
// (0.0356) without reaching 0.05, so the last still frame is 12.
TEST(FlipBridge, HysteresisKeepsLastStillFrame) {
    Ep e;
    e.step(0, 0, kOpen, 5).step(0, 0, kClosed, 7).step(0.04f, 0, kClosed, 6).step(0, 0, kClosed, 7).step(1, 0, kClosed, 5);
    EpisodeResult r = run(preset("simpler"), e);
    EXPECT_EQ(r.thresholds.flip_enter_pos, 0.05);
    ASSERT_EQ(steps_of(r, KT::kFlip), (std::vector<int>{12}));
    EXPECT_FALSE(r.keysteps[0].found_premove);
    EXPECT_EQ(fired(r, Rule::kFlipNoOnset), 1u);
    EXPECT_EQ(fired(r, Rule::kFlipHysteresisMoved), 1u);
}

// A gripper that chatters by 0.1 never settles (|Δg| > 0.05): the scan starts at cp + 1 and, with
// the arm at rest past the lookahead, ends at cp + 12.
TEST(FlipBridge, UnsettledGripperScansFromNextStep) {
    Ep e;
    e.step(0, 0, kOpen, 5);
    for (int i = 0; i < 25; ++i) e.step(0, 0, i % 2 ? -0.9f : kClosed);
    EpisodeResult r = run(preset("simpler"), e);
    ASSERT_EQ(steps_of(r, KT::kFlip), (std::vector<int>{17}));
    EXPECT_EQ(fired(r, Rule::kSettleMissing), 1u);
    for (const Keystep& k : r.keysteps) {
        if (k.type == KT::kFlip) {
            EXPECT_EQ(k.lookahead_used, 12);
        }
    }
}

// Close at 5, reopen at 8: the first flip's scan stops at the reopening; its keystep is the settle
// end 7.
TEST(FlipBridge, RegripStopsTheScan) {
    Ep e;
    e.step(0, 0, kOpen, 5).step(0, 0, kClosed, 3).step(0, 0, kOpen, 22);
    EpisodeResult r = run(preset("simpler"), e);
    std::vector<int> flips = steps_of(r, KT::kFlip);
    ASSERT_FALSE(flips.empty());
    EXPECT_EQ(flips[0], 7);
    EXPECT_GE(fired(r, Rule::kFlipScanStoppedByRegrip), 1u);
}

// A change at the last step leaves a window of two frames (cp-1 .. cp). It survives only if
// sum |mean a[8:10, 0:6]| x 2 >= 0.2.
TEST(FlipBridge, ShortFlipNeedsMotion) {
    Ep small, large;
    small.step(0.01f, 0.01f, kOpen, 9).step(0.01f, 0.01f, kClosed);
    large.step(0.2f, 0.2f, kOpen, 9).step(0.2f, 0.2f, kClosed);
    EpisodeResult rs = run(preset("simpler"), small);
    EXPECT_TRUE(steps_of(rs, KT::kFlip).empty());  // 0.04 < 0.2
    EXPECT_EQ(fired(rs, Rule::kShortFlipRejected), 1u);
    EpisodeResult rl = run(preset("simpler"), large);
    EXPECT_EQ(steps_of(rl, KT::kFlip), (std::vector<int>{9}));  // 0.8 >= 0.2
    EXPECT_EQ(fired(rl, Rule::kShortFlipKept), 1u);
}

TEST(FlipBridge, EmaStartsAtFirstValue) {
    Ep e;
    e.step(0.6f, 0.3f, kOpen).step(0, 0, kOpen, 5);
    Extractor ex(preset("simpler"));
    ex.run(e.a.data(), e.T, 7);
    EXPECT_EQ(ex.pos_smooth()[0], 0.6f);
    EXPECT_EQ(ex.pos_smooth()[1], static_cast<float>((1.0 - 2.0 / 3.0) * static_cast<double>(0.6f)));
}

// --- flips, libero logic ---------------------------------------------------------------------------

// No smoothing and a strict test: a frame exactly at the onset threshold (0.5) is motion.
TEST(FlipLibero, RawStrictOnset) {
    Params p = preset("libero");
    p.flip_pos_min = p.flip_rot_min = 0.5;
    Ep at, below;
    at.step(0, 0, kOpen, 5).step(0, 0, kClosed, 4).step(0.5f, 0, kClosed).step(0, 0, kClosed, 10);
    below.step(0, 0, kOpen, 5).step(0, 0, kClosed, 4).step(0.49f, 0, kClosed).step(0, 0, kClosed, 10);
    EpisodeResult ra = run(p, at);
    ASSERT_EQ(steps_of(ra, KT::kFlip), (std::vector<int>{8}));
    EXPECT_TRUE(ra.keysteps[0].found_premove);
    EpisodeResult rb = run(p, below);
    ASSERT_EQ(steps_of(rb, KT::kFlip), (std::vector<int>{17}));  // walks to cp + 12
    EXPECT_FALSE(rb.keysteps[0].found_premove);
}

TEST(FlipLibero, ChangePointsClusterAndChain) {
    Ep e;  // changes at 5, 10, 40: [5, 10] cluster (keep 10, forced), 40 alone
    e.step(0, 0, kOpen, 5).step(0, 0, kClosed, 5).step(0, 0, kOpen, 30).step(0, 0, kClosed, 30);
    EpisodeResult r = run(preset("libero"), e);
    EXPECT_EQ(r.raw_change_points, (std::vector<int>{5, 10, 40}));
    EXPECT_EQ(r.change_points, (std::vector<int>{10, 40}));
    EXPECT_EQ(fired(r, Rule::kCpClusterMerged), 1u);
    Ep chain;  // 5, 20, 35: each within 20 of the previous one -> one cluster, keep 35
    chain.step(0, 0, kOpen, 5).step(0, 0, kClosed, 15).step(0, 0, kOpen, 15).step(0, 0, kClosed, 30);
    EXPECT_EQ(run(preset("libero"), chain).change_points, (std::vector<int>{35}));
}

// A cluster whose last change is the final step: forced change points skip the short-flip filter.
TEST(FlipLibero, ForcedChangePointSkipsShortFilter) {
    Ep e;
    e.step(0.001f, 0, kOpen, 20).step(0.001f, 0, kClosed, 2).step(0.001f, 0, kOpen, 2).step(0.001f, 0, kClosed);
    EpisodeResult r = run(preset("libero"), e);
    EXPECT_EQ(steps_of(r, KT::kFlip), (std::vector<int>{24}));
    EXPECT_EQ(fired(r, Rule::kForcedCpFilterSkipped), 1u);
}

TEST(FlipLibero, SkipsEpisodesWithTooManyChangePointsOnlyWhenAsked) {
    Ep e;
    for (int i = 0; i < 25; ++i) e.step(0, 0, i % 2 ? kClosed : kOpen, 3);  // 24 changes > 20
    Params p = preset("libero");
    EXPECT_FALSE(run(p, e).skipped);
    p.skip_bad_cp_episode = true;
    EpisodeResult r = run(p, e);
    EXPECT_TRUE(r.skipped);
    EXPECT_TRUE(r.keysteps.empty());
}

// --- stills, bridge logic --------------------------------------------------------------------------

// Threshold capped at 0.25 (p35 x 1.2 = 1.2 because most frames move at 1.0): max test 0.75, mean
// test 0.3. Windows: [10..13] all 0.1 -> still at 13; [24..27] = 1, .1, .1, 1 -> max fails;
// [40..43] = .1, .7, .1, .7 -> ratio 0.5 and max 0.7 pass, mean 0.4 > 0.3 fails. One keystep before
// the middle (39): backfill at last - 3 = 76.
TEST(StillBridge, RatioMaxAndMeanTests) {
    Params p = preset("simpler");
    p.still_pos_max = p.still_rot_max = 0.25;
    Ep e;
    e.step(1, 0, kOpen, 80);
    for (int t = 10; t <= 13; ++t) e.set(t, 0, 0.1f);
    e.set(25, 0, 0.1f).set(26, 0, 0.1f);
    e.set(40, 0, 0.1f).set(41, 0, 0.7f).set(42, 0, 0.1f).set(43, 0, 0.7f);
    EpisodeResult r = run(p, e);
    EXPECT_EQ(r.thresholds.still_pos, 0.25);
    ASSERT_EQ(summary(r), (std::vector<std::pair<KT, int>>{{KT::kStill, 13}, {KT::kBackfill, 76}}));
    EXPECT_FLOAT_EQ(static_cast<float>(r.keysteps[0].pos_delta), 0.1f);  // the window mean
    EXPECT_GE(fired(r, Rule::kStillRejectedRatio), 1u);
    EXPECT_GE(fired(r, Rule::kStillRejectedMax), 1u);
    EXPECT_EQ(fired(r, Rule::kStillRejectedMean), 1u);
    EXPECT_GE(fired(r, Rule::kStillRejectedGap), 1u);
    EXPECT_EQ(fired(r, Rule::kBackfillSingleTail), 1u);
}

// NumPy compares a float32 array with a Python float in float32: 0.1f <= 0.1 holds there (it would
// not in float64), so a window of 0.1f under a threshold of exactly 0.1 is still.
TEST(StillBridge, Float32ArrayComparisonLikeNumpy) {
    Params p = preset("simpler");
    p.still_pos_max = p.still_rot_max = 0.1;
    Ep e;
    e.step(1, 0, kOpen, 40);
    for (int t = 20; t <= 23; ++t) e.set(t, 0, 0.1f);
    EXPECT_EQ(steps_of(run(p, e), KT::kStill), (std::vector<int>{23}));
}

// With gaps and guards out of the way, windows that span the gripper change (ending at 10, 11, 12)
// are the only ones refused.
TEST(StillBridge, GripperMustNotChangeInWindow) {
    Params p = preset("simpler");
    p.still_min_gap = 1;
    p.still_flip_guard = -1;
    Ep e;
    e.step(0, 0, kOpen, 10).step(0, 0, kClosed, 20);
    EpisodeResult r = run(p, e);
    EXPECT_EQ(fired(r, Rule::kStillRejectedGripper), 3u);
    std::vector<int> stills = steps_of(r, KT::kStill);
    for (int t : {10, 11, 12}) EXPECT_EQ(std::count(stills.begin(), stills.end(), t), 0);
    EXPECT_EQ(stills.front(), 3);
}

TEST(StillBridge, FlipGuardWhenWiderThanMinGap) {
    Params p = preset("simpler");
    p.still_flip_guard = 15;  // min gap 10 would decide first otherwise
    Ep e;
    e.step(0, 0, kOpen, 30).step(0, 0, kClosed, 30);
    EpisodeResult r = run(p, e);
    const int flip = steps_of(r, KT::kFlip).at(0);
    for (int t : steps_of(r, KT::kStill)) EXPECT_GT(std::abs(t - flip), 15);
    EXPECT_GE(fired(r, Rule::kStillRejectedFlipGuard), 1u);
}

// A NaN frame is not quiet (ratio) but passes the max and mean tests (NaN > x is false).
TEST(StillBridge, NanFramesLikeNumpy) {
    Ep e;
    e.step(0, 0, kOpen, 30).set(2, 0, std::numeric_limits<float>::quiet_NaN());
    EpisodeResult r = run(preset("simpler"), e);
    ASSERT_FALSE(r.keysteps.empty());
    EXPECT_EQ(r.keysteps[0].type, KT::kStill);
    EXPECT_EQ(r.keysteps[0].step_keystep, 3);
    EXPECT_TRUE(std::isnan(r.keysteps[0].pos_delta));
}

// --- stills, libero logic --------------------------------------------------------------------------

// At rest everywhere, no flips: no still before step 20, then one every 20 steps, all relaxed.
TEST(StillLibero, StartOffsetGapAndRelaxation) {
    Ep e;
    e.step(0, 0, kOpen, 100);
    EpisodeResult r = run(preset("libero"), e);
    EXPECT_EQ(steps_of(r, KT::kStill), (std::vector<int>{20, 40, 60, 80}));
    EXPECT_EQ(fired(r, Rule::kStillAcceptedRelaxed), 4u);
    EXPECT_GE(fired(r, Rule::kStillRejectedStart), 1u);
}

// A grasp at 50 (keystep 62, the end of the scan): still at 20 (42 from the flip: relaxed), nothing
// within 20 of the change point (30..70), nothing within 20 of 62, then 82 (strict: 20 < 40).
TEST(StillLibero, ChangePointGuard) {
    Ep e;
    e.step(0, 0, kOpen, 50).step(0, 0, kClosed, 50);
    EpisodeResult r = run(preset("libero"), e);
    ASSERT_EQ(summary(r), (std::vector<std::pair<KT, int>>{{KT::kStill, 20}, {KT::kFlip, 62}, {KT::kStill, 82}}));
    EXPECT_EQ(fired(r, Rule::kStillAcceptedRelaxed), 1u);
    EXPECT_EQ(fired(r, Rule::kStillAccepted), 1u);
    EXPECT_GE(fired(r, Rule::kStillRejectedCpGuard), 1u);
}

// --- backfill --------------------------------------------------------------------------------------

TEST(Backfill, EmptyEpisodeGetsMiddleAndTail) {
    Params p = preset("simpler");
    p.no_still_keys = true;
    Ep e;
    e.step(0, 0, kOpen, 60);
    EXPECT_EQ(steps_of(run(p, e), KT::kBackfill), (std::vector<int>{29, 56}));  // mid, last - 3
    Params l = preset("libero");
    l.no_still_keys = true;
    EXPECT_EQ(steps_of(run(l, e), KT::kBackfill), (std::vector<int>{29, 49}));  // libero: last - 10
    l.backfill_empty_tail_offset = 5;
    EXPECT_EQ(steps_of(run(l, e), KT::kBackfill), (std::vector<int>{29, 54}));
}

TEST(Backfill, NoValidSecondStepInShortEpisodes) {
    Params p = preset("simpler");
    p.no_still_keys = true;
    Ep e;
    e.step(0, 0, kOpen, 8);
    EpisodeResult r = run(p, e);
    EXPECT_EQ(steps_of(r, KT::kBackfill), (std::vector<int>{3}));
    EXPECT_EQ(fired(r, Rule::kBackfillNoValidStep), 1u);
}

// T = 7: mid 3, tail 3; with backfill_min_gap 2 the tail snaps to 1 or 5, equally near: the smaller.
TEST(Backfill, TiesGoToTheSmallerStep) {
    Params p = preset("simpler");
    p.no_still_keys = true;
    p.backfill_min_gap = 2;
    Ep e;
    e.step(0, 0, kOpen, 7);
    EXPECT_EQ(steps_of(run(p, e), KT::kBackfill), (std::vector<int>{1, 3}));
}

// --- real-robot logic ------------------------------------------------------------------------------

TEST(Real, TwoAnchorsGetAMidpoint) {
    Params p = preset("real");
    p.no_still_keys = true;
    Ep e;
    e.step(0, 0, kOpen, 15);
    EpisodeResult r = run(p, e);
    EXPECT_EQ(summary(r), (std::vector<std::pair<KT, int>>{{KT::kGapFill, 7}, {KT::kEnd, 14}}));
    EXPECT_EQ(fired(r, Rule::kGapFillTwoAnchors), 1u);
}

TEST(Real, GapFillIsOnePass) {
    Params p = preset("real");
    p.no_still_keys = true;
    Ep e;
    e.step(0, 0, kOpen, 60);  // gap 59 > 20 -> one midpoint at 29; the halves (29, 30) stay
    EXPECT_EQ(summary(run(p, e)), (std::vector<std::pair<KT, int>>{{KT::kGapFill, 29}, {KT::kEnd, 59}}));
}

TEST(Real, FlipOnLastStepReplacesTheEndRow) {
    Params p = preset("real");
    p.no_still_keys = true;
    Ep e;
    e.step(0, 0, kOpen, 29).step(0, 0, kClosed);
    EpisodeResult r = run(p, e);
    EXPECT_EQ(summary(r), (std::vector<std::pair<KT, int>>{{KT::kGapFill, 14}, {KT::kFlip, 29}}));
    const Keystep& f = r.keysteps[1];
    EXPECT_EQ(f.step_before, 28);  // the frame before the keystep
    EXPECT_EQ(f.lookahead_used, 0);
    EXPECT_EQ(fired(r, Rule::kRealFlipOnAnchor), 1u);
}

// Stills at 3, 18 and 33 (= the last step, an anchor): the last becomes the end row.
TEST(Real, StillsNeverTakeAnAnchor) {
    Ep e;
    e.step(0, 0, kOpen, 34);
    EpisodeResult r = run(preset("real"), e);
    EXPECT_EQ(summary(r), (std::vector<std::pair<KT, int>>{{KT::kStill, 3}, {KT::kStill, 18}, {KT::kEnd, 33}}));
    EXPECT_EQ(fired(r, Rule::kRealStillOnTakenStep), 1u);
    EXPECT_EQ(r.keysteps[0].gripper_before, r.keysteps[0].gripper_after);
}

// gap_fill / end rows binarise the pickle's own gripper value: 1e-50 is > 0 in float64 but 0 in float32.
TEST(Real, FillRowsUseTheOriginalGripperValue) {
    Params p = preset("real");
    p.no_still_keys = true;
    Ep e;
    e.step(0, 0, 0.0f, 15);
    std::vector<double> original(e.a.begin(), e.a.end());
    for (int t = 0; t < 15; ++t) original[static_cast<size_t>(t) * 7 + 6] = 1e-50;
    Extractor ex(p);
    EpisodeResult r = ex.run(e.a.data(), e.T, 7, original.data());
    ASSERT_EQ(r.keysteps.size(), 2u);
    EXPECT_EQ(r.keysteps[0].gripper_before, 1);
    EXPECT_EQ(r.keysteps[0].gripper_after, 1);
    EXPECT_EQ(ex.gripper_bits()[0], 0);  // the float32 bits say closed
}

TEST(Episode, TooFewDimensionsOrStepsGiveNothing) {
    Ep e;
    e.step(0, 0, kOpen, 5);
    Extractor ex(preset("simpler"));
    EXPECT_TRUE(ex.run(e.a.data(), 0, 7).keysteps.empty());
    EXPECT_TRUE(ex.run(e.a.data(), 5, 5).keysteps.empty());
    // One step: a single backfill at 0 (the reference's behaviour).
    EXPECT_EQ(steps_of(ex.run(e.a.data(), 1, 7), KT::kBackfill), (std::vector<int>{0}));
}

}  // namespace
}  // namespace svla::tools::keysteps
