// svla-keysteps — the extraction rules (see extract.h and docs/keysteps.md).
//
// Arithmetic follows what NumPy 1.24 does in the reference, because the thresholds and magnitudes are
// printed to 17 digits and every comparison decides a keystep:
//  * magnitudes, window means, EMA outputs and gripper deltas are float32;
//  * a float32 *array* compared with a Python float compares in float32 (the threshold is rounded),
//    a float32 *scalar* compared with a Python float compares in float64;
//  * percentiles and thresholds are float64 (numpy's 'linear' method, with b - a in float32).
// This file is compiled with -ffp-contract=off (module.mk): a fused multiply-add would change results.
#include "tools/keysteps/extract.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <limits>

namespace svla::tools::keysteps {

const char* keystep_type_name(KeystepType type) {
    switch (type) {
        case KeystepType::kFlip: return "flip";
        case KeystepType::kStill: return "still";
        case KeystepType::kBackfill: return "backfill";
        case KeystepType::kGapFill: return "gap_fill";
        case KeystepType::kEnd: return "end";
    }
    return "?";
}

const char* binarize_mode_name(BinarizeMode mode) {
    switch (mode) {
        case BinarizeMode::kGt05: return "gt05";
        case BinarizeMode::kGt0: return "gt0";
        case BinarizeMode::kSign: return "sign";
    }
    return "?";
}

const char* rule_name(Rule rule) {
    static const char* const kNames[kRuleCount] = {
        "binarize_gt05", "binarize_gt0_fallback", "binarize_sign_fallback", "binarize_no_change",
        "min_changes_dropped",
        "cp_cluster_merged", "bad_cp_episode_skipped",
        "settle_window_found", "settle_window_missing",
        "flip_motion_onset", "flip_onset_clamped_to_settle", "flip_no_onset_last_still",
        "flip_hysteresis_moved_keystep", "flip_scan_stopped_by_regrip",
        "short_flip_rejected", "short_flip_kept", "forced_cp_filter_skipped",
        "still_accepted", "still_accepted_relaxed",
        "still_rejected_start_offset", "still_rejected_min_gap", "still_rejected_flip_guard",
        "still_rejected_cp_guard", "still_rejected_gripper_change", "still_rejected_ratio",
        "still_rejected_window_max", "still_rejected_window_mean",
        "backfill_empty_mid", "backfill_empty_tail", "backfill_single_tail", "backfill_single_head",
        "backfill_no_valid_step",
        "real_flip_on_anchor", "real_still_on_taken_step", "gap_fill_midpoint", "gap_fill_two_anchors",
        "end_row",
    };
    int i = static_cast<int>(rule);
    return i >= 0 && i < kRuleCount ? kNames[i] : "?";
}

namespace {

// np.sqrt(np.sum(np.square(a[:, lo:lo+3].astype(float32)), axis=1)): squares and sums in float32, left
// to right from 0.
void magnitudes(const float* a, int T, int D, int lo, std::vector<float>& out) {
    out.resize(static_cast<size_t>(T));
    for (int t = 0; t < T; ++t) {
        const float* r = a + static_cast<size_t>(t) * D + lo;
        float s = 0.0f;
        for (int k = 0; k < 3; ++k) {
            float sq = r[k] * r[k];
            s += sq;
        }
        out[static_cast<size_t>(t)] = std::sqrt(s);
    }
}

// ema_1d: alpha = 2/(w+1); the accumulator starts at x[0] and stays float64, the outputs are float32.
void ema(const std::vector<float>& x, int win, std::vector<float>& y) {
    y.resize(x.size());
    if (win <= 1) {
        std::copy(x.begin(), x.end(), y.begin());
        return;
    }
    const double alpha = 2.0 / (win + 1.0);
    double acc = x.empty() ? 0.0 : static_cast<double>(x[0]);
    for (size_t i = 0; i < x.size(); ++i) {
        acc = alpha * static_cast<double>(x[i]) + (1.0 - alpha) * acc;
        y[i] = static_cast<float>(acc);
    }
}

// np.convolve(x, ones(W, float32)/W, mode="full")[:T] for t >= W-1: numpy's small_correlate sums the
// W float32 products left to right from 0 for W <= 11; longer kernels go through BLAS sdot, which
// (OpenBLAS) rounds each product to float32 and accumulates in float64. Entries t < W-1 are never read.
void trailing_mean(const std::vector<float>& x, int W, std::vector<float>& out) {
    out.assign(x.size(), 0.0f);
    if (W <= 1) {
        std::copy(x.begin(), x.end(), out.begin());
        return;
    }
    const float k = 1.0f / static_cast<float>(W);
    for (size_t t = static_cast<size_t>(W) - 1; t < x.size(); ++t) {
        const float* w = x.data() + t + 1 - static_cast<size_t>(W);
        if (W <= 11) {
            float s = 0.0f;
            for (int j = 0; j < W; ++j) {
                float prod = w[j] * k;
                s += prod;
            }
            out[t] = s;
        } else {
            double s = 0.0;
            for (int j = 0; j < W; ++j) {
                float prod = w[j] * k;
                s += static_cast<double>(prod);
            }
            out[t] = static_cast<float>(s);
        }
    }
}

// numpy.percentile(x, pct), method 'linear' (numpy 1.24 _quantile/_lerp): index (n-1)*q in float64,
// the neighbours' difference in float32, the interpolation in float64 from the nearer end.
double percentile_sorted(const std::vector<float>& s, double pct) {
    const int n = static_cast<int>(s.size());
    const double q = pct / 100.0;
    const double vi = static_cast<double>(n - 1) * q;
    if (vi >= static_cast<double>(n - 1)) return static_cast<double>(s[static_cast<size_t>(n - 1)]);
    const double lo = std::floor(vi);
    const size_t i = static_cast<size_t>(lo);
    const double gamma = vi - lo;
    const float a = s[i], b = s[i + 1];
    const float diff = b - a;
    if (gamma >= 0.5) return static_cast<double>(b) - static_cast<double>(diff) * (1.0 - gamma);
    return static_cast<double>(a) + static_cast<double>(diff) * gamma;
}

// `float32_array <= python_float`: NumPy casts the scalar to float32 when it fits the float32 range.
struct ArrayThreshold {
    double value;
    bool as_float;
    float f;
    explicit ArrayThreshold(double v)
        : value(v), as_float(std::fabs(v) <= static_cast<double>(FLT_MAX)), f(static_cast<float>(v)) {}
    bool at_most(float x) const { return as_float ? x <= f : static_cast<double>(x) <= value; }
};

// np.max over a window: NaN propagates.
double window_max(const std::vector<float>& x, int t0, int t1) {
    float m = x[static_cast<size_t>(t0)];
    for (int u = t0; u <= t1; ++u) {
        float v = x[static_cast<size_t>(u)];
        if (std::isnan(v)) return std::numeric_limits<double>::quiet_NaN();
        if (v > m) m = v;
    }
    return static_cast<double>(m);
}

bool near_any(int t, const std::vector<int>& steps, int dist_exclusive) {
    for (int s : steps)
        if (std::abs(static_cast<long long>(t) - s) < dist_exclusive) return true;
    return false;
}

bool within_any(int t, const std::vector<int>& steps, long long dist_inclusive) {
    for (int s : steps)
        if (std::abs(static_cast<long long>(t) - s) <= dist_inclusive) return true;
    return false;
}

// binarize_with_mode on a Python float: 'sign' means sign(x) > 0 here, i.e. x > 0.
int binarize_scalar(double x, BinarizeMode mode) {
    switch (mode) {
        case BinarizeMode::kGt05: return x > 0.5 ? 1 : 0;
        case BinarizeMode::kGt0:
        case BinarizeMode::kSign: return x > 0.0 ? 1 : 0;
    }
    return 0;
}

// l2(a_curr[lo:lo+3] - a_prev[lo:lo+3]) = np.linalg.norm(float32 vector): differences in float32, the
// dot product through BLAS sdot (OpenBLAS: float32 products summed in float64), sqrt in float32.
double difference_norm(const float* cur, const float* prev) {
    double acc = 0.0;
    for (int k = 0; k < 3; ++k) {
        float d = cur[k] - prev[k];
        float sq = d * d;
        acc += static_cast<double>(sq);
    }
    return static_cast<double>(std::sqrt(static_cast<float>(acc)));
}

}  // namespace

const EpisodeResult& Extractor::run(const float* action, int steps, int dims, const double* original) {
    a_ = action;
    original_ = original;
    T_ = steps;
    D_ = dims;
    res_.keysteps.clear();
    res_.raw_change_points.clear();
    res_.change_points.clear();
    res_.rules.fill(0);
    res_.counts.fill(0);
    res_.skipped = false;
    res_.thresholds = Thresholds{};
    pos_.clear();
    rot_.clear();
    pos_s_.clear();
    rot_s_.clear();
    bits_.clear();
    if (T_ <= 0 || D_ < 6) return res_;
    magnitudes(a_, T_, D_, 0, pos_);
    magnitudes(a_, T_, D_, 3, rot_);
    g_.resize(static_cast<size_t>(T_));
    for (int t = 0; t < T_; ++t) g_[static_cast<size_t>(t)] = a_[static_cast<size_t>(t) * D_ + D_ - 1];
    if (p_.logic == Logic::kReal)
        run_real();
    else
        run_unified();
    for (const Keystep& k : res_.keysteps) ++res_.counts[static_cast<size_t>(k.type)];
    return res_;
}

// Gripper bits: the first of g > 0.5, g > 0, sign(g) >= 0 that changes at least once; else sign.
void Extractor::binarize() {
    bits_.resize(static_cast<size_t>(T_));
    auto fill = [&](BinarizeMode mode) {
        bool changes = false;
        for (int t = 0; t < T_; ++t) {
            float g = g_[static_cast<size_t>(t)];
            uint8_t b = mode == BinarizeMode::kGt05 ? g > 0.5f : mode == BinarizeMode::kGt0 ? g > 0.0f : g >= 0.0f;
            bits_[static_cast<size_t>(t)] = b;
            if (t > 0 && b != bits_[static_cast<size_t>(t - 1)]) changes = true;
        }
        return changes && T_ >= 2;
    };
    if (p_.logic == Logic::kReal) {
        fill(BinarizeMode::kGt0);
        res_.mode = BinarizeMode::kGt0;
        return;
    }
    const BinarizeMode order[3] = {BinarizeMode::kGt05, BinarizeMode::kGt0, BinarizeMode::kSign};
    const Rule rules[3] = {Rule::kBinarizeGt05, Rule::kBinarizeGt0, Rule::kBinarizeSign};
    for (int i = 0; i < 3; ++i) {
        if (fill(order[i])) {
            res_.mode = order[i];
            count(rules[i]);
            return;
        }
    }
    res_.mode = BinarizeMode::kSign;  // the last attempt's bits are already in place
    count(Rule::kBinarizeNoChange);
}

// compute_episode_thresholds. Non-finite magnitudes become 0 (unified) or, in the real-robot script's
// np.nan_to_num(x, 0.0) (that 0.0 is the `copy` argument), NaN -> 0 and +inf -> FLT_MAX.
void Extractor::compute_thresholds(bool real) {
    auto pctl = [&](const std::vector<float>& mag, double p1, double p2, double& out1, double& out2) {
        scratch_.assign(mag.begin(), mag.end());
        for (float& v : scratch_) {
            if (std::isnan(v)) v = 0.0f;
            else if (std::isinf(v)) v = real ? (v > 0 ? FLT_MAX : -FLT_MAX) : 0.0f;
        }
        std::sort(scratch_.begin(), scratch_.end());
        out1 = percentile_sorted(scratch_, p1);
        out2 = percentile_sorted(scratch_, p2);
    };
    double fp = 0, sp = 0, fr = 0, sr = 0;
    pctl(pos_, p_.flip_pos_pctl, p_.still_pos_pctl, fp, sp);
    pctl(rot_, p_.flip_rot_pctl, p_.still_rot_pctl, fr, sr);
    // Python max(a, b) / min(a, b) keep a unless b is strictly larger / smaller.
    auto pymax = [](double a, double b) { return b > a ? b : a; };
    auto pymin = [](double a, double b) { return b < a ? b : a; };
    Thresholds& th = res_.thresholds;
    th.flip_enter_pos = pymax(fp * p_.flip_scale, p_.flip_pos_min);
    th.flip_enter_rot = pymax(fr * p_.flip_scale, p_.flip_rot_min);
    th.still_pos = pymin(sp * p_.still_scale, p_.still_pos_max);
    th.still_rot = pymin(sr * p_.still_scale, p_.still_rot_max);
}

// find_grip_settle_end: the end of the first window of grip_settle_win frames from cp on in which
// the gripper bit is the new state and |Δg| <= eps; cp if there is none.
int Extractor::settle_end(int cp, bool* found) const {
    const int win = std::max(1, p_.grip_settle_win);
    *found = false;
    if (cp >= T_) return T_ - 1;
    const uint8_t target = bits_[static_cast<size_t>(cp)];
    for (int t = cp; t <= T_ - win; ++t) {
        bool ok = true;
        for (int u = t; u < t + win; ++u) {
            if (bits_[static_cast<size_t>(u)] != target || static_cast<double>(dg_[static_cast<size_t>(u)]) > p_.grip_settle_eps) {
                ok = false;
                break;
            }
        }
        if (ok) {
            *found = true;
            return t + win - 1;
        }
    }
    return cp;
}

// Where a flip's scan runs: from the settle point (at least cp + max(1, min_offset_after_flip)),
// clamped to the last step, up to cp + max_lookahead. Both logics compute the same range.
Extractor::FlipScan Extractor::flip_scan(int cp) {
    FlipScan s;
    s.target = bits_[static_cast<size_t>(cp)];
    bool settled = false;
    s.settle_end = settle_end(cp, &settled);
    count(settled ? Rule::kSettleFound : Rule::kSettleMissing);
    const long long first = static_cast<long long>(cp) + std::max(1, p_.min_offset_after_flip);
    s.start = static_cast<int>(std::min<long long>(std::max<long long>(first, s.settle_end), T_ - 1));
    s.end = static_cast<int>(std::min<long long>(static_cast<long long>(cp) + p_.max_lookahead, T_ - 1));
    return s;
}

// The flip record: before = cp - 1, bits across the change, raw magnitudes at the keystep.
Keystep Extractor::flip_at(int cp, int keystep, bool found_premove) const {
    Keystep k;
    k.type = KeystepType::kFlip;
    k.change_point = cp;
    k.found_premove = found_premove;
    k.step_keystep = keystep;
    k.step_before = cp - 1;
    k.gripper_before = bits_[static_cast<size_t>(cp - 1)];
    k.gripper_after = bits_[static_cast<size_t>(cp)];
    k.pos_delta = static_cast<double>(pos_[static_cast<size_t>(keystep)]);
    k.rot_delta = static_cast<double>(rot_[static_cast<size_t>(keystep)]);
    k.lookahead_used = keystep - cp;
    return k;
}

// pick_keystep_after_grip_settle_bridge (and the real-robot script's pick_keystep_after_grip_settle):
// from the settle point, the first frame k whose smoothed speed exceeds the onset threshold within
// pre_move_horizon gives keystep max(settle_end, k-1); without an onset, the last frame that was
// still under the hysteresis threshold.
Keystep Extractor::pick_flip_bridge(int cp, const std::vector<float>& ps, const std::vector<float>& rs) {
    const FlipScan scan = flip_scan(cp);
    const Thresholds& th = res_.thresholds;
    const double exit_pos = th.flip_enter_pos * p_.flip_hysteresis;
    const double exit_rot = th.flip_enter_rot * p_.flip_hysteresis;
    auto above_onset = [&](int u) {
        return static_cast<double>(ps[static_cast<size_t>(u)]) > th.flip_enter_pos ||
               static_cast<double>(rs[static_cast<size_t>(u)]) > th.flip_enter_rot;
    };
    int keystep = scan.start;
    for (int t = scan.start; t <= scan.end; ++t) {
        if (bits_[static_cast<size_t>(t)] != scan.target) {
            count(Rule::kFlipScanStoppedByRegrip);
            break;
        }
        const int horizon_end = static_cast<int>(std::min<long long>(static_cast<long long>(t) + p_.pre_move_horizon, T_ - 1));
        for (int u = t; u <= horizon_end; ++u) {
            if (!above_onset(u)) continue;
            const bool clamped = scan.settle_end > u - 1;
            count(clamped ? Rule::kFlipOnsetAtSettle : Rule::kFlipOnset);
            return flip_at(cp, clamped ? scan.settle_end : u - 1, true);
        }
        if (static_cast<double>(ps[static_cast<size_t>(t)]) <= exit_pos &&
            static_cast<double>(rs[static_cast<size_t>(t)]) <= exit_rot)
            keystep = t;
    }
    count(Rule::kFlipNoOnset);
    if (keystep != scan.start) count(Rule::kFlipHysteresisMoved);
    return flip_at(cp, keystep, false);
}

// pick_keystep_after_grip_settle_libero: no smoothing; walk while both raw magnitudes are strictly
// below the onset thresholds; the keystep is the last such frame.
Keystep Extractor::pick_flip_libero(int cp) {
    const FlipScan scan = flip_scan(cp);
    const Thresholds& th = res_.thresholds;
    int last_small = scan.start;
    bool onset = false;
    for (int t = scan.start; t <= scan.end; ++t) {
        if (bits_[static_cast<size_t>(t)] != scan.target) {
            count(Rule::kFlipScanStoppedByRegrip);
            break;
        }
        const double pm = pos_[static_cast<size_t>(t)], rm = rot_[static_cast<size_t>(t)];
        if (!(pm < th.flip_enter_pos && rm < th.flip_enter_rot)) {
            onset = true;
            break;
        }
        last_small = t;
    }
    count(onset ? Rule::kFlipOnset : Rule::kFlipNoOnset);
    return flip_at(cp, last_small, onset);
}

// A flip whose window cp-1 .. keystep spans at most min_window frames survives only with enough
// motion: sum over the six motion dims of |mean| x rows (window_action_magnitude, float32 means).
bool Extractor::short_flip_rejected(int cp, int keystep) {
    const int before = cp - 1;
    const long long window_len = std::max<long long>(1, static_cast<long long>(keystep) - before + 1);
    if (window_len > std::max(p_.min_window, 1)) return false;
    if (p_.logic == Logic::kLibero && forced_[static_cast<size_t>(cp)]) {
        count(Rule::kForcedCpFilterSkipped);
        return false;
    }
    const int rows = keystep - before + 1;
    float sum6[6] = {0, 0, 0, 0, 0, 0};
    for (int r = before; r <= keystep; ++r)
        for (int d = 0; d < 6; ++d) sum6[d] += a_[static_cast<size_t>(r) * D_ + d];
    float total = 0.0f;
    for (int d = 0; d < 6; ++d) {
        float mean = sum6[d] / static_cast<float>(rows);
        total += std::fabs(mean);
    }
    const double magnitude = static_cast<double>(total) * rows;
    if (magnitude < p_.mag_thresh) {
        count(Rule::kShortFlipRejected);
        return true;
    }
    count(Rule::kShortFlipKept);
    return false;
}

// collect_still_keysteps_{bridge,libero} and the real-robot collect_still_keysteps: greedy in t.
void Extractor::collect_stills(std::vector<Keystep>& out) {
    const bool libero = p_.logic == Logic::kLibero;
    const bool real = p_.logic == Logic::kReal;
    const int W = std::max(1, p_.still_win);
    // The unified runner passes max(1, still_min_gap); the real-robot script passes it as given.
    const int min_gap = real ? p_.still_min_gap : std::max(1, p_.still_min_gap);
    const Thresholds& th = res_.thresholds;
    // The mean test: trailing box mean (unified) or EMA (real).
    if (real) {
        ema(pos_, p_.still_ema_win, mean_pos_);
        ema(rot_, p_.still_ema_win, mean_rot_);
    } else {
        trailing_mean(pos_, W, mean_pos_);
        trailing_mean(rot_, W, mean_rot_);
    }
    const bool relax_on = libero && p_.still_relax_dist > 0;
    const int start_step = libero ? p_.still_start_offset : 0;
    used_ = flip_steps_;
    int last_still = -1;
    bool have_last = false;
    for (int t = W - 1; t < T_; ++t) {
        if (libero && t < start_step) {
            count(Rule::kStillRejectedStart);
            continue;
        }
        if (near_any(t, used_, min_gap) || (have_last && std::abs(t - last_still) < min_gap)) {
            count(Rule::kStillRejectedGap);
            continue;
        }
        if (!libero && within_any(t, flip_steps_, p_.still_flip_guard)) {
            count(Rule::kStillRejectedFlipGuard);
            continue;
        }
        double thr_pos = th.still_pos, thr_rot = th.still_rot, ratio = p_.still_ratio;
        bool relaxed = false;
        if (libero) {
            long long d = std::numeric_limits<long long>::max();
            if (!flip_steps_.empty() && relax_on)
                for (int s : flip_steps_) d = std::min<long long>(d, std::abs(static_cast<long long>(t) - s));
            relaxed = relax_on && d >= p_.still_relax_dist;
            double sp = th.still_pos * (relaxed ? p_.still_relax_scale : 1.0);
            double sr = th.still_rot * (relaxed ? p_.still_relax_scale : 1.0);
            double cap_p = th.still_pos * p_.still_max_scale, cap_r = th.still_rot * p_.still_max_scale;
            thr_pos = cap_p < sp ? cap_p : sp;
            thr_rot = cap_r < sr ? cap_r : sr;
            if (relaxed) ratio = p_.still_relax_ratio;
            if (p_.still_cp_guard > 0 && within_any(t, cp_steps_, p_.still_cp_guard)) {
                count(Rule::kStillRejectedCpGuard);
                continue;
            }
        }
        const int t0 = t - W + 1;
        bool constant = true;
        for (int u = t0; u <= t; ++u)
            if (bits_[static_cast<size_t>(u)] != bits_[static_cast<size_t>(t0)]) constant = false;
        if (!constant) {
            count(Rule::kStillRejectedGripper);
            continue;
        }
        const ArrayThreshold ap(thr_pos), ar(thr_rot);
        int quiet = 0;
        for (int u = t0; u <= t; ++u)
            if (ap.at_most(pos_[static_cast<size_t>(u)]) && ar.at_most(rot_[static_cast<size_t>(u)])) ++quiet;
        if (static_cast<double>(quiet) / static_cast<double>(W) < ratio) {
            count(Rule::kStillRejectedRatio);
            continue;
        }
        if (window_max(pos_, t0, t) > thr_pos * p_.still_max_scale ||
            window_max(rot_, t0, t) > thr_rot * p_.still_max_scale) {
            count(Rule::kStillRejectedMax);
            continue;
        }
        if (static_cast<double>(mean_pos_[static_cast<size_t>(t)]) > thr_pos * p_.still_hysteresis ||
            static_cast<double>(mean_rot_[static_cast<size_t>(t)]) > thr_rot * p_.still_hysteresis) {
            count(Rule::kStillRejectedMean);
            continue;
        }
        Keystep k;
        k.type = KeystepType::kStill;
        k.step_keystep = t;
        k.step_before = std::max(0, t - 1);
        k.gripper_before = bits_[static_cast<size_t>(real ? t : k.step_before)];
        k.gripper_after = bits_[static_cast<size_t>(t)];
        k.pos_delta = static_cast<double>(mean_pos_[static_cast<size_t>(t)]);
        k.rot_delta = static_cast<double>(mean_rot_[static_cast<size_t>(t)]);
        out.push_back(k);
        count(relaxed ? Rule::kStillAcceptedRelaxed : Rule::kStillAccepted);
        used_.push_back(t);
        last_still = t;
        have_last = true;
    }
}

// make_backfill_item: the change between consecutive actions, not a magnitude.
Keystep Extractor::backfill_item(int step) const {
    Keystep k;
    k.type = KeystepType::kBackfill;
    k.step_keystep = step;
    k.step_before = std::max(0, step - 1);
    const float* cur = a_ + static_cast<size_t>(step) * D_;
    const float* prev = a_ + static_cast<size_t>(k.step_before) * D_;
    k.pos_delta = difference_norm(cur, prev);
    k.rot_delta = difference_norm(cur + 3, prev + 3);
    k.gripper_before = binarize_scalar(g_[static_cast<size_t>(k.step_before)], res_.mode);
    k.gripper_after = binarize_scalar(g_[static_cast<size_t>(step)], res_.mode);
    return k;
}

// Episodes with fewer than two keysteps get one or two backfilled steps, each snapped to the nearest
// step (ties: the smaller) that keeps backfill_min_gap from the steps already chosen.
void Extractor::backfill(std::vector<Keystep>& ks) {
    if (ks.size() >= 2) return;
    const int first = 0, last = T_ - 1;
    auto nearest_valid = [&](long long prefer, const std::vector<int>& forbid) -> int {
        int best = -1;
        long long best_dist = 0;
        for (int s = first; s <= last; ++s) {
            bool ok = true;
            for (int f : forbid)
                if (std::abs(static_cast<long long>(s) - f) < p_.backfill_min_gap) ok = false;
            if (!ok) continue;
            long long dist = std::abs(static_cast<long long>(s) - prefer);
            if (best < 0 || dist < best_dist) {
                best = s;
                best_dist = dist;
            }
        }
        return best;
    };
    std::vector<Keystep> added;
    std::vector<int> forbid;
    auto add = [&](long long prefer, Rule rule) {
        int s = nearest_valid(prefer, forbid);
        if (s < 0) {
            count(Rule::kBackfillNoValidStep);
            return;
        }
        added.push_back(backfill_item(s));
        forbid.push_back(s);
        count(rule);
    };
    const int mid = (first + last) / 2;
    if (ks.empty()) {
        add(mid, Rule::kBackfillEmptyMid);
        add(std::max<long long>(first, static_cast<long long>(last) - p_.empty_tail_offset()), Rule::kBackfillEmptyTail);
    } else {
        const int k0 = ks[0].step_keystep;
        forbid.push_back(k0);
        if (k0 <= mid)
            add(std::max<long long>(first, static_cast<long long>(last) - p_.backfill_tail_offset), Rule::kBackfillSingleTail);
        else
            add((first + k0) / 2, Rule::kBackfillSingleHead);
    }
    if (added.empty()) return;
    ks.insert(ks.end(), added.begin(), added.end());
    std::stable_sort(ks.begin(), ks.end(),
                     [](const Keystep& x, const Keystep& y) { return x.step_keystep < y.step_keystep; });
}

void Extractor::run_unified() {
    binarize();
    dg_.assign(static_cast<size_t>(T_), 0.0f);
    for (int t = 1; t < T_; ++t) dg_[static_cast<size_t>(t)] = std::fabs(g_[static_cast<size_t>(t)] - g_[static_cast<size_t>(t - 1)]);
    std::vector<int>& raw = res_.raw_change_points;
    if (T_ >= 2)
        for (int t = 1; t < T_; ++t)
            if (bits_[static_cast<size_t>(t)] != bits_[static_cast<size_t>(t - 1)]) raw.push_back(t);
    if (static_cast<long long>(raw.size()) < p_.min_changes) {
        if (!raw.empty()) count(Rule::kMinChangesDropped);
        raw.clear();
    }
    std::vector<int>& cps = res_.change_points;
    forced_.assign(static_cast<size_t>(T_), 0);
    if (p_.logic == Logic::kLibero && !raw.empty()) {
        // Clusters chain: each change point is compared with the previous one in its cluster.
        size_t i = 0;
        while (i < raw.size()) {
            size_t j = i;
            while (j + 1 < raw.size() && static_cast<long long>(raw[j + 1]) - raw[j] <= p_.bad_cp_min_interval) ++j;
            cps.push_back(raw[j]);
            if (j > i) {
                forced_[static_cast<size_t>(raw[j])] = 1;
                count(Rule::kCpClusterMerged);
            }
            i = j + 1;
        }
    } else {
        cps = raw;
    }
    compute_thresholds(false);
    if (p_.logic == Logic::kLibero && !raw.empty() && p_.max_cp_per_episode > 0 &&
        static_cast<long long>(raw.size()) > p_.max_cp_per_episode && p_.skip_bad_cp_episode) {
        res_.skipped = true;
        count(Rule::kBadCpEpisodeSkipped);
        return;
    }
    if (p_.logic == Logic::kBridge) {
        ema(pos_, p_.flip_ema_win, pos_s_);
        ema(rot_, p_.flip_ema_win, rot_s_);
    } else {
        pos_s_ = pos_;
        rot_s_ = rot_;
    }
    std::vector<Keystep>& ks = res_.keysteps;
    for (int cp : cps) {
        if (cp - 1 < 0) continue;
        Keystep k = p_.logic == Logic::kBridge ? pick_flip_bridge(cp, pos_s_, rot_s_) : pick_flip_libero(cp);
        if (short_flip_rejected(cp, k.step_keystep)) continue;
        ks.push_back(k);
    }
    flip_steps_.clear();
    for (const Keystep& k : ks) flip_steps_.push_back(k.step_keystep);
    cp_steps_ = cps;
    if (!p_.no_still_keys) collect_stills(ks);
    std::stable_sort(ks.begin(), ks.end(),
                     [](const Keystep& x, const Keystep& y) { return x.step_keystep < y.step_keystep; });
    backfill(ks);
}

// gap_fill and end rows of the real-robot script (make_full_item): raw magnitudes at the step.
Keystep Extractor::full_item(int step, KeystepType type) const {
    Keystep k;
    k.type = type;
    k.step_keystep = step;
    k.step_before = std::max(0, step - 1);
    k.pos_delta = static_cast<double>(pos_[static_cast<size_t>(step)]);
    k.rot_delta = static_cast<double>(rot_[static_cast<size_t>(step)]);
    // The script binarises the pickle's own gripper value here (float64 in svla), not the float32 copy.
    auto g = [&](int t) {
        return original_ ? original_[static_cast<size_t>(t) * D_ + D_ - 1] : static_cast<double>(g_[static_cast<size_t>(t)]);
    };
    k.gripper_before = binarize_scalar(g(k.step_before), BinarizeMode::kGt0);
    k.gripper_after = binarize_scalar(g(step), BinarizeMode::kGt0);
    return k;
}

void Extractor::run_real() {
    binarize();
    dg_.assign(static_cast<size_t>(T_), 0.0f);
    for (int t = 1; t < T_; ++t) dg_[static_cast<size_t>(t)] = std::fabs(g_[static_cast<size_t>(t)] - g_[static_cast<size_t>(t - 1)]);
    for (int t = 1; t < T_; ++t)
        if (bits_[static_cast<size_t>(t)] != bits_[static_cast<size_t>(t - 1)]) res_.raw_change_points.push_back(t);
    res_.change_points = res_.raw_change_points;
    compute_thresholds(true);
    ema(pos_, p_.flip_ema_win, pos_s_);
    ema(rot_, p_.flip_ema_win, rot_s_);

    std::vector<Keystep> flips;
    for (int cp : res_.change_points) {
        Keystep k = pick_flip_bridge(cp, pos_s_, rot_s_);
        // The real-robot script records the frame before the keystep and no lookahead.
        k.step_before = std::max(0, k.step_keystep - 1);
        k.lookahead_used = 0;
        k.change_point = -1;
        flips.push_back(k);
    }
    flip_steps_.clear();
    for (const Keystep& k : flips) flip_steps_.push_back(k.step_keystep);
    std::vector<Keystep> stills;
    if (!p_.no_still_keys) collect_stills(stills);

    // Sparse post-processing: anchors at 0 and T-1; flips overwrite, stills fill free steps only.
    enum : uint8_t { kEmpty, kAnchor, kFlipSlot, kStillSlot };
    std::vector<uint8_t>& slot = slot_;
    slot.assign(static_cast<size_t>(T_), kEmpty);
    std::vector<int>& which = slot_index_;  // index into flips / stills per step
    which.assign(static_cast<size_t>(T_), -1);
    slot[0] = kAnchor;
    slot[static_cast<size_t>(T_ - 1)] = kAnchor;
    for (size_t i = 0; i < flips.size(); ++i) {
        size_t s = static_cast<size_t>(flips[i].step_keystep);
        if (slot[s] == kAnchor) count(Rule::kRealFlipOnAnchor);
        slot[s] = kFlipSlot;
        which[s] = static_cast<int>(i);
    }
    for (size_t i = 0; i < stills.size(); ++i) {
        size_t s = static_cast<size_t>(stills[i].step_keystep);
        if (slot[s] != kEmpty) {
            count(Rule::kRealStillOnTakenStep);
            continue;
        }
        slot[s] = kStillSlot;
        which[s] = static_cast<int>(i);
    }
    std::vector<int> keys, final_steps;
    for (int t = 0; t < T_; ++t)
        if (slot[static_cast<size_t>(t)] != kEmpty) keys.push_back(t);
    for (size_t i = 0; i + 1 < keys.size(); ++i) {
        final_steps.push_back(keys[i]);
        const long long gap = static_cast<long long>(keys[i + 1]) - keys[i];
        if (gap > p_.sparse_gap_limit) {
            const long long mid = keys[i] + gap / 2;
            if (mid > keys[i] && mid < keys[i + 1]) {
                final_steps.push_back(static_cast<int>(mid));
                count(Rule::kGapFillMidpoint);
            }
        }
    }
    final_steps.push_back(keys.back());
    if (final_steps.size() == 2 && final_steps[1] > final_steps[0] + 1) {
        final_steps.insert(final_steps.begin() + 1, final_steps[0] + (final_steps[1] - final_steps[0]) / 2);
        count(Rule::kGapFillTwoAnchors);
    }
    for (int s : final_steps) {
        if (s == 0) continue;  // the start anchor is never written
        const uint8_t kind = slot[static_cast<size_t>(s)];
        if (kind == kFlipSlot) {
            res_.keysteps.push_back(flips[static_cast<size_t>(which[static_cast<size_t>(s)])]);
        } else if (kind == kStillSlot) {
            res_.keysteps.push_back(stills[static_cast<size_t>(which[static_cast<size_t>(s)])]);
        } else {
            const bool is_end = s == T_ - 1;
            if (is_end) count(Rule::kEndRow);
            res_.keysteps.push_back(full_item(s, is_end ? KeystepType::kEnd : KeystepType::kGapFill));
        }
    }
}

}  // namespace svla::tools::keysteps
