// svla executive — online jerk-limited joint trajectory generator. See trajectory.h.
#include "firmware/trajectory.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace svla::firmware {
namespace {

using hal::arm::command_joint_limits;
using hal::arm::joint_velocity_lower;
using hal::arm::joint_velocity_upper;

// Joint targets closer than this to the braking stop point count as reached (rad).
constexpr double kTargetTolerance = 1e-10;
// Regula-falsi iterations for the tracking acceleration.
constexpr int kMaxSearchIterations = 16;
// How many cycles ahead the FR3 velocity cap looks at the position-dependent bound.
constexpr double kBoundLookahead = 10;

}  // namespace

int max_brake_cycles(double dt) { return static_cast<int>(std::ceil(kMaxBrakeSeconds / dt)); }

TrajectoryLimits trajectory_limits(RobotModel model, double dt) {
    const hal::arm::JointLimits c = command_joint_limits(model);
    TrajectoryLimits l{model, c.q_min, c.q_max, c.dq_max, c.ddq_max, c.dddq_max, model == RobotModel::kFr3, dt};
    if (l.position_dependent_velocity) {
        // Rest at q needs lower(q) ≤ 0 ≤ upper(q): q ≤ b − (c + tol)²/k on the upper side, mirrored below.
        for (std::size_t i = 0; i < kNumJoints; ++i) {
            const auto& curve = hal::arm::fr3::kVelocityCurves[i];
            const double tol = hal::arm::joint_velocity_tolerance(model, i);
            const double reach = (curve.offset + tol) * (curve.offset + tol) / curve.gain + 1e-9;
            l.q_max[i] = std::min(l.q_max[i], curve.q_upper - reach);
            l.q_min[i] = std::max(l.q_min[i], curve.q_lower + reach);
            l.dq_max[i] = std::min(l.dq_max[i], curve.v_cap - tol);
        }
    }
    return l;
}

JointTrajectoryGenerator::JointTrajectoryGenerator(RobotModel model, double dt)
    : JointTrajectoryGenerator(trajectory_limits(model, dt)) {}

JointTrajectoryGenerator::JointTrajectoryGenerator(const TrajectoryLimits& limits)
    : limits_(limits), dt_(limits.dt), max_brake_cycles_(max_brake_cycles(limits.dt)) {
    free_lo_.fill(-std::numeric_limits<double>::infinity());
    free_hi_.fill(std::numeric_limits<double>::infinity());
    if (limits_.position_dependent_velocity) {
        // upper(q) ≥ v_cap − tol ⟺ q ≤ b − (v_cap + c)²/k (and the mirror for lower(q)).
        for (std::size_t i = 0; i < kNumJoints; ++i) {
            const auto& c = hal::arm::fr3::kVelocityCurves[i];
            const double reach = (c.v_cap + c.offset) * (c.v_cap + c.offset) / c.gain;
            free_hi_[i] = c.q_upper - reach - 1e-9;
            free_lo_[i] = c.q_lower + reach + 1e-9;
        }
    }
}

Status JointTrajectoryGenerator::start(const JointVector& q_current) {
    for (std::size_t i = 0; i < kNumJoints; ++i) {
        if (!std::isfinite(q_current[i])) {
            return Error::make(ErrorCode::kInvalidArgument, "trajectory start: joint %zu position is %g", i + 1,
                               q_current[i]);
        }
        if (q_current[i] < limits_.q_min[i] || q_current[i] > limits_.q_max[i]) {
            return Error::make(ErrorCode::kState,
                               "trajectory start: joint %zu at %.6f rad is outside the commanded range [%.6f, %.6f] of "
                               "the %s; move it inside first",
                               i + 1, q_current[i], limits_.q_min[i], limits_.q_max[i],
                               hal::arm::robot_model_name(limits_.model));
        }
    }
    q_ = q_current;
    target_ = q_current;
    stop_ = q_current;
    v_.fill(0.0);
    a_.fill(0.0);
    known_stop_.fill(true);
    holding_ = false;
    started_ = true;
    return Status();
}

Status JointTrajectoryGenerator::set_target(const JointVector& q_target) {
    for (std::size_t i = 0; i < kNumJoints; ++i) {
        if (!std::isfinite(q_target[i])) {
            ++stats_.rejected_targets;
            return Error::make(ErrorCode::kInvalidArgument,
                               "trajectory target refused: joint %zu is %g (the previous target stays)", i + 1, q_target[i]);
        }
    }
    bool clamped = false;
    for (std::size_t i = 0; i < kNumJoints; ++i) {
        const double t = std::clamp(q_target[i], limits_.q_min[i], limits_.q_max[i]);
        clamped |= t != q_target[i];
        target_[i] = t;
    }
    if (clamped) ++stats_.clamped_targets;
    holding_ = false;
    return Status();
}

void JointTrajectoryGenerator::hold() { holding_ = true; }

bool JointTrajectoryGenerator::at_rest() const {
    for (std::size_t i = 0; i < kNumJoints; ++i)
        if (v_[i] != 0.0 || a_[i] != 0.0) return false;
    return true;
}

bool JointTrajectoryGenerator::velocity_ok(std::size_t joint, double q_prev, double q, double v) const {
    if (std::abs(v) > limits_.dq_max[joint]) return false;
    if (!limits_.position_dependent_velocity) return true;
    const double lo = free_lo_[joint], hi = free_hi_[joint];
    if (q_prev >= lo && q_prev <= hi && q >= lo && q <= hi) return true;  // the plateau: |v| ≤ dq_max is all
    // libfranka bounds the next velocity at the last commanded position; check both ends of the step.
    const double upper = std::min(joint_velocity_upper(limits_.model, joint, q_prev), joint_velocity_upper(limits_.model, joint, q));
    const double lower = std::max(joint_velocity_lower(limits_.model, joint, q_prev), joint_velocity_lower(limits_.model, joint, q));
    return v <= upper && v >= lower;
}

// The brake: the most decelerating next acceleration that, if the acceleration were then ramped back
// to zero at full jerk, would not reverse the velocity. Mirrored so the velocity is ≥ 0.
//   G(x) = v + Δt·(x + S(x)),  S(x) = Σ_k≥1 (x + k·JΔt) over the ramp x → 0 (S = 0 for x ≥ 0)
// is the velocity left after that ramp; G is increasing and piecewise linear (m = ⌊−x/(JΔt)⌋ steps),
// so the smallest x with G(x) ≥ 0 is found piece by piece. On the last piece (m = 0) the joint
// stops exactly: x = −v/Δt makes v' = 0, and the next step returns the acceleration to 0.
void JointTrajectoryGenerator::brake_step(std::size_t joint, Axis* s) const {
    if (s->v == 0.0 && s->a == 0.0) return;
    const double dt = dt_;
    const double dA = limits_.dddq_max[joint] * dt;
    const double A = limits_.ddq_max[joint];
    const double sign = (s->v > 0.0 || (s->v == 0.0 && s->a > 0.0)) ? 1.0 : -1.0;
    const double v = sign * s->v, a = sign * s->a;
    const double lo = std::max(a - dA, -A), hi = std::min(a + dA, A);
    auto G = [&](double x) {
        if (x >= 0.0) return v + dt * x;
        const double m = std::floor(-x / dA);
        return v + dt * ((1.0 + m) * x + dA * m * (m + 1.0) * 0.5);
    };
    double x;
    bool stops = false;
    if (v == 0.0 && lo <= 0.0 && hi >= 0.0) {
        x = 0.0;  // already stopped: settle the acceleration
        stops = true;
    } else if (G(lo) >= 0.0) {
        x = lo;
    } else if (G(hi) < 0.0) {
        x = hi;  // cannot avoid a (small) reversal; the mirrored brake takes over next cycle
    } else {
        x = hi;
        const double m_first = hi >= 0.0 ? 0.0 : std::floor(-hi / dA);
        const double m_last = std::floor(-lo / dA);
        bool found = false;
        for (double m = m_first; m <= m_last && !found; m += 1.0) {
            const double root = -(v / dt + dA * m * (m + 1.0) * 0.5) / (1.0 + m);
            if (root >= std::max(lo, -(m + 1.0) * dA) && root <= std::min(hi, -m * dA)) {
                x = root;
                stops = m == 0.0;
                found = true;
            }
        }
        if (!found) {
            // Rounding put the root between pieces: bisect G (monotone) to the smallest x with G ≥ 0.
            double l = lo, h = hi;
            for (int k = 0; k < 60; ++k) {
                const double mid = 0.5 * (l + h);
                (G(mid) >= 0.0 ? h : l) = mid;
            }
            x = h;
        }
    }
    s->a = sign * x;
    s->v = stops ? 0.0 : s->v + s->a * dt;
    s->q += s->v * dt;
}

JointTrajectoryGenerator::Brake JointTrajectoryGenerator::simulate_brake(std::size_t joint, Axis s) {
    ++stats_.braking_simulations;
    const double A = limits_.ddq_max[joint], dA = limits_.dddq_max[joint] * dt_;
    const double m_full = std::floor(A / dA);
    const double ramp_from_full = -m_full * A + dA * m_full * (m_full + 1.0) * 0.5;  // S(−A)
    for (int k = 0; k < max_brake_cycles_; ++k) {
        if (s.v == 0.0 && s.a == 0.0) return {true, s.q};
        const double sign = s.v > 0.0 ? 1.0 : -1.0;
        if (sign * s.a == -A && sign * s.v > 0.0) {
            // Full deceleration: brake_step keeps a = −A while v ≥ Δt·(A − S(−A)), so jump over those
            // cycles in closed form (q is monotone and |v| falls on the way), stopping two short of
            // the switch so the ramp-out is stepped exactly.
            const double v = sign * s.v;
            // The FR3 bounds only tighten toward the limit the joint is heading for, and the speed only
            // falls: the bound at the end of a jump against the speed at its start suffices. Where that
            // fails the jump is halved until it holds (the rest is stepped).
            for (double n = std::floor((v - dt_ * (A - ramp_from_full)) / (A * dt_)) + 1.0 - 2.0; n >= 2.0;
                 n = std::floor(n * 0.5)) {
                const double q_end = s.q + sign * dt_ * (n * v - A * dt_ * n * (n + 1.0) * 0.5);
                if (limits_.position_dependent_velocity &&
                    !(sign > 0 ? joint_velocity_upper(limits_.model, joint, q_end) >= v
                               : joint_velocity_lower(limits_.model, joint, q_end) <= -v)) {
                    continue;
                }
                if (q_end < limits_.q_min[joint] || q_end > limits_.q_max[joint]) return {false, q_end};
                s.q = q_end;
                s.v = sign * (v - n * A * dt_);
                k += static_cast<int>(n) - 1;
                break;
            }
            if (s.v == 0.0 && s.a == 0.0) return {true, s.q};
        }
        const double q_prev = s.q;
        ++stats_.simulated_cycles;
        brake_step(joint, &s);
        if (s.q < limits_.q_min[joint] || s.q > limits_.q_max[joint] || !velocity_ok(joint, q_prev, s.q, s.v))
            return {false, s.q};
    }
    return {false, s.q};
}

double JointTrajectoryGenerator::step_joint(std::size_t j) {
    Axis s{q_[j], v_[j], a_[j]};
    Axis braked = s;
    brake_step(j, &braked);
    auto commit = [&](const Axis& next, bool stop_known, double stop) {
        q_[j] = next.q, v_[j] = next.v, a_[j] = next.a;
        known_stop_[j] = stop_known;
        stop_[j] = stop;
        return next.q;
    };
    if (holding_) return commit(braked, known_stop_[j], stop_[j]);  // the stop point of a brake is its own

    const double t = target_[j];
    const double A = limits_.ddq_max[j], J = limits_.dddq_max[j], V = limits_.dq_max[j];
    const double dA = J * dt_;

    // A bound on how far braking from state c can carry the joint: its speed never exceeds
    // v_peak = |v| + a²/2J and it is at rest within the time of a full ramp-hold-ramp profile.
    auto excursion = [&](const Axis& c) {
        const double v_peak = std::abs(c.v) + c.a * c.a / (2 * J);
        const double t_stop = (std::abs(c.a) + 2 * A) / J + v_peak / A + 4 * dt_;
        return 1.5 * v_peak * t_stop + 1e-9;
    };
    // Where braking from the current state ends, exactly when cheap bounds cannot decide the direction.
    double sigma;
    double g_current = std::numeric_limits<double>::quiet_NaN();  // σ·(stop − t) of the current state
    if (known_stop_[j] || std::abs(t - s.q) <= excursion(s)) {
        if (!known_stop_[j]) {
            const Brake b = simulate_brake(j, s);
            stop_[j] = b.stop;
            known_stop_[j] = true;
        }
        const double gap = t - stop_[j];
        if (std::abs(gap) <= kTargetTolerance) return commit(braked, true, stop_[j]);
        sigma = gap > 0 ? 1.0 : -1.0;
        g_current = -std::abs(gap);
    } else {
        sigma = t > s.q ? 1.0 : -1.0;
    }

    // The most aggressive candidate: full jerk toward the target, within q̈_max and the velocity cap
    // v' + a'|a'|/2J ≤ V (so that a full-jerk ramp back to zero acceleration stays below V).
    // On the FR3 the cap also follows the position-dependent bound a few cycles ahead, so that riding
    // the bound toward a limit mostly passes the braking check at the first try.
    auto velocity_cap = [&](double v, double v_max) {  // largest a' in the +direction for velocity v (mirrored)
        const double room = v_max - v;
        if (room < 0) return room / dt_;
        return J * (-dt_ + std::sqrt(dt_ * dt_ + 2 * room / J));
    };
    double v_up = V, v_down = V;
    if (limits_.position_dependent_velocity) {
        const double ahead = std::abs(s.v) * kBoundLookahead * dt_;
        v_up = std::min(V, joint_velocity_upper(limits_.model, j, s.q + ahead));
        v_down = std::min(V, -joint_velocity_lower(limits_.model, j, s.q - ahead));
    }
    const double x_far = sigma > 0 ? std::min({s.a + dA, A, velocity_cap(s.v, v_up)})
                                   : std::max({s.a - dA, -A, -velocity_cap(-s.v, v_down)});
    const double x_brake = braked.a;
    if (sigma * (x_far - x_brake) <= 0) return commit(braked, known_stop_[j], stop_[j]);

    // Evaluate a candidate: +inf when inadmissible, else σ·(stop − t) (NaN when a bound proved it
    // admissible and short of the target without simulating).
    struct Eval {
        double g;
        double stop;
        Axis next;
    };
    auto evaluate = [&](double x) -> Eval {
        Axis c = s;
        integrate(&c, x);
        const double inf = std::numeric_limits<double>::infinity();
        if (c.q < limits_.q_min[j] || c.q > limits_.q_max[j] || !velocity_ok(j, s.q, c.q, c.v)) return {inf, 0, c};
        const double d = excursion(c);
        const bool inside = c.q - d > limits_.q_min[j] && c.q + d < limits_.q_max[j];
        const bool short_of_target = sigma * (t - c.q) > d;
        const double v_peak = std::abs(c.v) + c.a * c.a / (2 * J);
        const bool below_cap = v_peak <= V;
        bool free_velocity = true;
        if (limits_.position_dependent_velocity) {
            // The FR3 bounds shrink toward the limits, so their tightest values over the excursion
            // are at its ends; the braking run's speed never exceeds v_peak.
            free_velocity = joint_velocity_upper(limits_.model, j, c.q + d) >= v_peak &&
                            joint_velocity_lower(limits_.model, j, c.q - d) <= -v_peak;
        }
        if (inside && short_of_target && below_cap && free_velocity) return {std::numeric_limits<double>::quiet_NaN(), 0, c};
        const Brake b = simulate_brake(j, c);
        if (!b.admissible) return {inf, b.stop, c};
        return {sigma * (b.stop - t), b.stop, c};
    };
    auto good = [](const Eval& e) { return std::isnan(e.g) || e.g <= 0; };

    const Eval far = evaluate(x_far);
    if (good(far)) return commit(far.next, !std::isnan(far.g), far.stop);

    // Regula falsi (Illinois) between the brake (good: stops short of the target) and x_far (bad).
    double x_good = x_brake, g_good = g_current;
    double x_bad = x_far, g_bad = far.g;
    Eval best{g_current, stop_[j], braked};
    bool best_is_brake = true;
    int side = 0;
    for (int it = 0; it < kMaxSearchIterations; ++it) {
        double x;
        if (std::isfinite(g_good) && std::isfinite(g_bad) && g_bad > g_good) {
            x = x_good + (x_bad - x_good) * (-g_good) / (g_bad - g_good);
            const double lo = std::min(x_good, x_bad), hi = std::max(x_good, x_bad), w = hi - lo;
            x = std::clamp(x, lo + 0.02 * w, hi - 0.02 * w);
        } else {
            x = 0.5 * (x_good + x_bad);
        }
        const Eval e = evaluate(x);
        if (good(e)) {
            x_good = x, g_good = e.g;
            best = e, best_is_brake = false;
            if (side == 1 && std::isfinite(g_bad)) g_bad *= 0.5;  // Illinois: the stale end loses weight
            side = 1;
            if (!std::isnan(e.g) && e.g > -kTargetTolerance) break;
        } else {
            x_bad = x, g_bad = e.g;
            if (side == -1 && std::isfinite(g_good)) g_good *= 0.5;
            side = -1;
        }
        if (std::abs(x_bad - x_good) <= 1e-12 * A) break;
    }
    if (best_is_brake) return commit(braked, known_stop_[j], stop_[j]);
    return commit(best.next, !std::isnan(best.g), best.stop);
}

Status JointTrajectoryGenerator::step(JointPositions* command) {
    if (!started_) return Error(ErrorCode::kState, "trajectory step before start()");
    bool finished = true;
    const std::int64_t simulated_before = stats_.simulated_cycles;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
        command->q[j] = step_joint(j);
        finished &= v_[j] == 0.0 && a_[j] == 0.0 && (holding_ || std::abs(q_[j] - target_[j]) <= kTargetTolerance);
    }
    command->motion_finished = finished;
    stats_.max_simulated_cycles_per_step =
        std::max(stats_.max_simulated_cycles_per_step, stats_.simulated_cycles - simulated_before);
    ++stats_.cycles;
    return Status();
}

}  // namespace svla::firmware
