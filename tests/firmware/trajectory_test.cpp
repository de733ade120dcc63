// The jerk-limited trajectory generator under random and adversarial target streams: every command's
// q, q̇, q̈, q⃛ — by backward differences at the control period Δt, as Franka Control computes them —
// stays inside the documented limits (and inside libfranka's margins), for the Panda and the FR3 (with
// its position-dependent velocity limits), at 250, 500, 1000 and 2000 Hz (the generator takes Δt from
// control.rate_hz; a generator that assumed 1 ms would command 2×/4×/8× v/a/jerk at 2 kHz). Also: it reaches targets, near time-optimally; it holds
// smoothly; it refuses bad input; it does not allocate. Reports ns per cycle (no timing assertion).
#include "firmware/trajectory.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>

#include "tests/support/alloc_counter.h"

namespace svla::firmware {
namespace {

using hal::arm::joint_limits;
using hal::arm::JointLimits;

// Checks the command stream the way the robot sees it: differences of commanded positions.
class LimitChecker {
public:
    LimitChecker(RobotModel model, double dt, const JointVector& q0)
        : model_(model), dt_(dt), doc_(joint_limits(model)), cmd_(trajectory_limits(model, dt)) {
        for (auto& h : history_) h = q0;
    }
    // Returns false (and records the first violation) when a command leaves the limits.
    bool check(const JointVector& q) {
        const double dt = dt_;
        // Rounding of the differences grows as 1/Δt³ for the jerk (~1e-5 rad/s³ at 1 ms near 3 rad).
        const double ms = 1e-3 / dt, jerk_rounding = 1e-4 * ms * ms * ms, accel_rounding = 1e-6 * ms * ms;
        bool ok = true;
        for (std::size_t i = 0; i < kNumJoints; ++i) {
            const double q1 = history_[0][i], q2 = history_[1][i], q3 = history_[2][i];
            const double v = (q[i] - q1) / dt;
            const double a = (q[i] - 2 * q1 + q2) / (dt * dt);
            const double j = (q[i] - 3 * q1 + 3 * q2 - q3) / (dt * dt * dt);
            worst_v_[i] = std::max(worst_v_[i], std::abs(v) / doc_.dq_max[i]);
            worst_a_[i] = std::max(worst_a_[i], std::abs(a) / doc_.ddq_max[i]);
            worst_j_[i] = std::max(worst_j_[i], std::abs(j) / doc_.dddq_max[i]);
            // Documented limits, strictly; the generator's own (margin-reduced) limits up to rounding of
            // the differences (a jerk from four positions near 3 rad carries ~1e-5 rad/s³ of rounding).
            ok &= q[i] >= doc_.q_min[i] && q[i] <= doc_.q_max[i];
            ok &= q[i] >= cmd_.q_min[i] - 1e-12 && q[i] <= cmd_.q_max[i] + 1e-12;
            ok &= std::abs(v) <= doc_.dq_max[i] && std::abs(v) <= cmd_.dq_max[i] + 1e-9;
            ok &= std::abs(a) <= doc_.ddq_max[i] && std::abs(a) <= cmd_.ddq_max[i] + accel_rounding;
            ok &= std::abs(j) <= doc_.dddq_max[i] && std::abs(j) <= cmd_.dddq_max[i] + jerk_rounding;
            if (model_ == RobotModel::kFr3) {
                // The documented position-dependent bounds (libfranka's functions without tolerance),
                // evaluated at the last commanded position as libfranka's rate limiter does.
                ok &= v <= hal::arm::fr3::velocity_upper_curve(i, q1) && v >= hal::arm::fr3::velocity_lower_curve(i, q1);
            }
            if (!ok && first_violation_.empty()) {
                char buf[256];
                std::snprintf(buf, sizeof buf, "cycle %lld joint %zu: q=%.9f v=%.9f a=%.9f j=%.6f", (long long)cycle_, i + 1,
                              q[i], v, a, j);
                first_violation_ = buf;
            }
        }
        history_[2] = history_[1];
        history_[1] = history_[0];
        history_[0] = q;
        ++cycle_;
        return ok;
    }
    const std::string& first_violation() const { return first_violation_; }
    void report(const char* what) const {
        double v = 0, a = 0, j = 0;
        for (std::size_t i = 0; i < kNumJoints; ++i) v = std::max(v, worst_v_[i]), a = std::max(a, worst_a_[i]), j = std::max(j, worst_j_[i]);
        std::printf("%s at %.0f Hz %s: %lld cycles, peak use of the documented limits: q̇ %.4f, q̈ %.4f, q⃛ %.4f\n",
                    hal::arm::robot_model_name(model_), 1.0 / dt_, what, (long long)cycle_, v, a, j);
    }

private:
    RobotModel model_;
    double dt_;
    JointLimits doc_;
    TrajectoryLimits cmd_;
    std::array<JointVector, 3> history_;
    JointVector worst_v_{}, worst_a_{}, worst_j_{};
    long long cycle_ = 0;
    std::string first_violation_;
};

JointVector mid_range(const TrajectoryLimits& l) {
    JointVector q{};
    for (std::size_t i = 0; i < kNumJoints; ++i) q[i] = 0.5 * (l.q_min[i] + l.q_max[i]);
    return q;
}

struct ArmAtRate {
    RobotModel model;
    double rate_hz;
};
void PrintTo(const ArmAtRate& p, std::ostream* os) { *os << hal::arm::robot_model_name(p.model) << " at " << p.rate_hz << " Hz"; }

class Trajectory : public ::testing::TestWithParam<ArmAtRate> {
protected:
    RobotModel model = GetParam().model;
    double dt = 1.0 / GetParam().rate_hz;
    // n seconds in control cycles at this rate.
    int cycles_of(double seconds) const { return static_cast<int>(std::lround(seconds / dt)); }
};

// Random targets inside and far outside the range, held for random lengths of time; NaN and
// infinite targets; targets at the limits; every-cycle flips between the extremes; holds.
TEST_P(Trajectory, AdversarialTargetStreamsNeverLeaveTheLimits) {
    JointTrajectoryGenerator gen(model, dt);
    const TrajectoryLimits& l = gen.limits();
    std::mt19937_64 rng(model == RobotModel::kPanda ? 100 : 200);
    const JointVector q0 = mid_range(l);
    ASSERT_TRUE(gen.start(q0).ok());
    LimitChecker checker(model, dt, q0);
    // 100 s of adversarial targets per arm in all, spread over the four rates.
    const int kCycles = cycles_of(25.0);
    int hold_cycles = 0, refused = 0;
    JointPositions cmd;
    double seconds = 0, slowest = 0;
    auto uniform = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
    int phase_left = 0, phase = 0;
    for (int k = 0; k < kCycles; ++k) {
        if (phase_left-- <= 0) {
            phase = std::uniform_int_distribution<int>(0, 7)(rng);
            phase_left = std::uniform_int_distribution<int>(1, cycles_of(1.5))(rng);
        }
        JointVector t{};
        bool send = true;
        switch (phase) {
            case 0:  // a new random target inside the range now and then
                if (k % cycles_of(0.4) != 0) { send = false; break; }
                for (std::size_t i = 0; i < kNumJoints; ++i) t[i] = uniform(l.q_min[i], l.q_max[i]);
                break;
            case 1:  // every cycle a fresh random target, far outside the range too
                for (std::size_t i = 0; i < kNumJoints; ++i) t[i] = uniform(-10.0, 10.0);
                break;
            case 2:  // flip between the extremes every cycle
                for (std::size_t i = 0; i < kNumJoints; ++i) t[i] = (k & 1) ? 1e9 : -1e9;
                break;
            case 3:  // sit exactly on the limits
                for (std::size_t i = 0; i < kNumJoints; ++i) t[i] = (k / cycles_of(0.3)) & 1 ? l.q_max[i] : l.q_min[i];
                break;
            case 4:  // NaN / inf / garbage mixed into a valid stream
                for (std::size_t i = 0; i < kNumJoints; ++i) t[i] = uniform(l.q_min[i], l.q_max[i]);
                if (k % 3 == 0) t[std::uniform_int_distribution<int>(0, 6)(rng)] = std::nan("");
                if (k % 7 == 0) t[0] = -std::numeric_limits<double>::infinity();
                break;
            case 5:  // hold, then resume with a far target
                if (phase_left > cycles_of(0.7)) { gen.hold(); send = false; ++hold_cycles; break; }
                for (std::size_t i = 0; i < kNumJoints; ++i) t[i] = (i % 2) ? l.q_max[i] : l.q_min[i];
                break;
            case 6:  // a smooth stream that sweeps past the limits (a policy drifting out of reach)
                for (std::size_t i = 0; i < kNumJoints; ++i) t[i] = mid_range(l)[i] + 4.0 * std::sin(k * dt * 3.0 + i);
                break;
            case 7:  // tiny jitter around the current position
                for (std::size_t i = 0; i < kNumJoints; ++i) t[i] = gen.position()[i] + uniform(-1e-6, 1e-6);
                break;
        }
        if (send && !gen.set_target(t).ok()) ++refused;
        const auto t0 = std::chrono::steady_clock::now();
        ASSERT_TRUE(gen.step(&cmd).ok());
        const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        seconds += took;
        slowest = std::max(slowest, took);
        ASSERT_TRUE(checker.check(cmd.q)) << checker.first_violation();
    }
    checker.report("adversarial stream");
    std::printf("%s: %.0f ns per cycle on average, slowest %.1f us (7 joints); %lld braking simulations, %.1f simulated "
                "cycles per step on average, %lld in the worst step; %d refused targets, %d hold cycles\n",
                hal::arm::robot_model_name(model), seconds / kCycles * 1e9, slowest * 1e6,
                (long long)gen.stats().braking_simulations, double(gen.stats().simulated_cycles) / kCycles,
                (long long)gen.stats().max_simulated_cycles_per_step,
                refused, hold_cycles);
    EXPECT_GT(refused, 0);
    EXPECT_GT(gen.stats().clamped_targets, 0);
}

// Uniformly random targets, each held until reached: the generator must actually get there and stop.
TEST_P(Trajectory, ReachesRandomTargetsAndStopsAtRest) {
    JointTrajectoryGenerator gen(model, dt);
    const TrajectoryLimits& l = gen.limits();
    std::mt19937_64 rng(7);
    const JointVector q0 = mid_range(l);
    ASSERT_TRUE(gen.start(q0).ok());
    LimitChecker checker(model, dt, q0);
    JointPositions cmd;
    for (int n = 0; n < 40; ++n) {
        JointVector t{};
        for (std::size_t i = 0; i < kNumJoints; ++i) t[i] = std::uniform_real_distribution<double>(l.q_min[i], l.q_max[i])(rng);
        ASSERT_TRUE(gen.set_target(t).ok());
        int cycles = 0;
        do {
            ASSERT_TRUE(gen.step(&cmd).ok());
            ASSERT_TRUE(checker.check(cmd.q)) << checker.first_violation();
        } while (!cmd.motion_finished && ++cycles < cycles_of(10.0));
        ASSERT_TRUE(cmd.motion_finished) << "target " << n << " not reached in 10 s";
        for (std::size_t i = 0; i < kNumJoints; ++i) EXPECT_NEAR(cmd.q[i], t[i], 1e-9);
        EXPECT_TRUE(gen.at_rest());
    }
    checker.report("random point-to-point");
}

// Rest-to-rest on one joint against the time-optimal jerk-limited profile: T* = D/V + V/A + A/J when
// the move is long enough to reach V and A.
TEST_P(Trajectory, LongMovesAreNearTimeOptimal) {
    JointTrajectoryGenerator gen(model, dt);
    const TrajectoryLimits& l = gen.limits();
    for (std::size_t j : {0, 3, 6}) {
        JointVector q0 = mid_range(l), t = q0;
        q0[j] = l.q_min[j] + 0.1;
        t[j] = l.q_max[j] - 0.1;
        if (model == RobotModel::kFr3) {
            // The formula ignores the FR3's position-dependent velocity bounds: move only where they
            // allow the full q̇_max (found by scanning the documented curves).
            const double V = l.dq_max[j];
            while (hal::arm::joint_velocity_lower(model, j, q0[j]) > -V) q0[j] += 1e-4;
            while (hal::arm::joint_velocity_upper(model, j, t[j]) < V) t[j] -= 1e-4;
        }
        ASSERT_TRUE(gen.start(q0).ok());
        ASSERT_TRUE(gen.set_target(t).ok());
        JointPositions cmd;
        int cycles = 0;
        do ASSERT_TRUE(gen.step(&cmd).ok());
        while (!cmd.motion_finished && ++cycles < cycles_of(20.0));
        const double D = t[j] - q0[j], V = l.dq_max[j], A = l.ddq_max[j], J = l.dddq_max[j];
        const double optimal = D / V + V / A + A / J;
        const double took = cycles * dt;
        std::printf("%s joint %zu: %.3f rad in %.3f s, time-optimal %.3f s (+%.1f%%)\n", hal::arm::robot_model_name(model),
                    j + 1, D, took, optimal, 100 * (took / optimal - 1));
        EXPECT_LT(took, optimal * 1.03 + 0.01);
    }
}

TEST_P(Trajectory, HoldStopsSmoothlyFromFullSpeed) {
    JointTrajectoryGenerator gen(model, dt);
    const TrajectoryLimits& l = gen.limits();
    JointVector q0 = mid_range(l), t = q0;
    for (std::size_t i = 0; i < kNumJoints; ++i) q0[i] = l.q_min[i] + 0.05, t[i] = l.q_max[i];
    ASSERT_TRUE(gen.start(q0).ok());
    LimitChecker checker(model, dt, q0);
    ASSERT_TRUE(gen.set_target(t).ok());
    JointPositions cmd;
    for (int k = 0; k < cycles_of(0.25); ++k) {
        ASSERT_TRUE(gen.step(&cmd).ok());
        ASSERT_TRUE(checker.check(cmd.q)) << checker.first_violation();
    }
    double speed = 0;
    for (double v : gen.velocity()) speed = std::max(speed, std::abs(v));
    EXPECT_GT(speed, 0.5);
    gen.hold();
    int cycles = 0;
    do {
        ASSERT_TRUE(gen.step(&cmd).ok());
        ASSERT_TRUE(checker.check(cmd.q)) << checker.first_violation();
    } while (!cmd.motion_finished && ++cycles < cycles_of(2.0));
    EXPECT_TRUE(cmd.motion_finished);
    EXPECT_TRUE(gen.at_rest());
    std::printf("%s at %.0f Hz: hold from %.2f rad/s took %.0f ms\n", hal::arm::robot_model_name(model), 1.0 / dt, speed, cycles * dt * 1e3);
    // Held: further cycles command the same position exactly.
    const JointVector held = cmd.q;
    for (int k = 0; k < 10; ++k) ASSERT_TRUE(gen.step(&cmd).ok());
    EXPECT_EQ(cmd.q, held);
}

TEST_P(Trajectory, RefusesBadStartsAndDoesNotAllocate) {
    JointTrajectoryGenerator gen(model, dt);
    JointPositions cmd;
    EXPECT_EQ(gen.step(&cmd).code(), ErrorCode::kState);
    JointVector q = mid_range(gen.limits());
    q[3] = std::nan("");
    EXPECT_EQ(gen.start(q).code(), ErrorCode::kInvalidArgument);
    q = mid_range(gen.limits());
    q[0] = joint_limits(model).q_max[0];  // on the documented limit: outside the commanded range
    const Status s = gen.start(q);
    EXPECT_EQ(s.code(), ErrorCode::kState);
    EXPECT_NE(std::string(s.message()).find("joint 1"), std::string::npos) << s.message();

    ASSERT_TRUE(gen.start(mid_range(gen.limits())).ok());
    std::mt19937_64 rng(5);
    test::AllocCounter counter;
    for (int k = 0; k < cycles_of(5.0); ++k) {
        if (k % cycles_of(0.05) == 0) {
            JointVector t{};
            for (std::size_t i = 0; i < kNumJoints; ++i) t[i] = std::uniform_real_distribution<double>(-4, 4)(rng);
            (void)gen.set_target(t);
        }
        ASSERT_TRUE(gen.step(&cmd).ok());
    }
    EXPECT_EQ(counter.count(), 0);
}

INSTANTIATE_TEST_SUITE_P(ArmsAndRates, Trajectory,
                         ::testing::Values(ArmAtRate{RobotModel::kPanda, 250}, ArmAtRate{RobotModel::kPanda, 500},
                                           ArmAtRate{RobotModel::kPanda, 1000}, ArmAtRate{RobotModel::kPanda, 2000},
                                           ArmAtRate{RobotModel::kFr3, 250}, ArmAtRate{RobotModel::kFr3, 500},
                                           ArmAtRate{RobotModel::kFr3, 1000}, ArmAtRate{RobotModel::kFr3, 2000}),
                         [](const auto& info) {
                             return std::string(hal::arm::robot_model_name(info.param.model)) + "_" +
                                    std::to_string(static_cast<int>(info.param.rate_hz)) + "Hz";
                         });

// The generator really takes its period from the configuration: the same target stream at 2 kHz
// reaches the same velocity in twice the cycles (a generator on a fixed 1 ms would get there in the
// same number of cycles, at twice the velocity per cycle of the robot's clock).
TEST(TrajectoryPeriod, LimitsAreRatesPerSecondNotPerCycle) {
    for (double rate : {500.0, 2000.0}) {
        JointTrajectoryGenerator gen(RobotModel::kPanda, 1.0 / rate);
        EXPECT_DOUBLE_EQ(gen.limits().dt, 1.0 / rate);
        JointVector q0 = mid_range(gen.limits()), t = q0;
        t[0] = gen.limits().q_max[0];
        ASSERT_TRUE(gen.start(q0).ok());
        ASSERT_TRUE(gen.set_target(t).ok());
        JointPositions cmd;
        double q_prev = q0[0], v_max = 0;
        for (int k = 0; k < static_cast<int>(rate); ++k) {  // one second
            ASSERT_TRUE(gen.step(&cmd).ok());
            v_max = std::max(v_max, (cmd.q[0] - q_prev) * rate);
            q_prev = cmd.q[0];
        }
        EXPECT_LE(v_max, gen.limits().dq_max[0] + 1e-9) << rate << " Hz";
        EXPECT_GT(v_max, 0.9 * gen.limits().dq_max[0]) << rate << " Hz";
    }
}

}  // namespace
}  // namespace svla::firmware
