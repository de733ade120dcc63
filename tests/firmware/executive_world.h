// svla tests — the executive in simulated time: a configuration for the simulated robot, test
// policy backends (scripted and adversarial chunks), a command checker that recomputes every joint
// command's backward differences and end-effector position independently of the safety filter, and
// a loop that steps the executive while checking.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <string>

#include "firmware/executive.h"
#include "hal/arm/franka_limits.h"
#include "hal/arm/franka_model.h"
#include "tests/support/test_paths.h"

namespace svla::test {

using firmware::ActionChunk;
using firmware::ExecState;
using firmware::Executive;
using firmware::ExecutiveConfig;
using firmware::ExecutiveOptions;

// The demo's settings for tests: simulated robot, replay of real BridgeData, no cameras, no DDS.
inline ExecutiveConfig sim_config(hal::arm::RobotModel model = hal::arm::RobotModel::kPanda) {
    ExecutiveConfig c;
    c.source = "(test)";
    c.robot_model = model;
    c.backend = firmware::PolicyBackendKind::kReplay;
    c.replay_episodes = data_path("bridge_v1_octo_debug/episodes.json");
    c.realtime = false;
    c.workspace_min = {0.20, -0.35, 0.10};
    c.workspace_max = {0.75, 0.35, 0.70};
    c.chunk_max_age_ms = 1500;
    // These tests are of the pipelined executive (the policy steps while the arm executes); sync
    // stepping, the reference's and the default, has its own (faults_test SyncStepping…).
    c.stepping_sync = false;
    return c;
}

inline std::string bridge_frames(const char* episode = "ep17_put_carrot_on_plate_6") {
    return data_path(std::string("bridge_v1_octo_debug/frames/") + episode);
}

// A backend the test scripts: a function makes each chunk (or an error).
class ScriptedBackend final : public firmware::PolicyBackend {
public:
    using Fn = std::function<Status(const firmware::Observation&, ActionChunk*)>;
    explicit ScriptedBackend(Fn fn, int steps = 5) : fn_(std::move(fn)), steps_(steps) {}
    const char* name() const override { return "scripted"; }
    int chunk_steps() const override { return steps_; }
    bool needs_frames() const override { return false; }
    Status step(const firmware::Observation& obs, ActionChunk* out) override {
        out->chunk_id = ++id_;
        out->n_stages = 0;
        std::snprintf(out->source, sizeof out->source, "scripted %llu", (unsigned long long)id_);
        return fn_(obs, out);
    }
    std::uint64_t id_ = 0;

private:
    Fn fn_;
    int steps_;
};

// Small Bridge-like deltas: a slow random walk of the end effector.
inline void gentle_chunk(std::mt19937_64& rng, ActionChunk* out, int steps = 5) {
    std::normal_distribution<float> n(0.0f, 0.006f);
    out->steps = steps;
    for (int s = 0; s < steps; ++s) {
        for (int d = 0; d < 3; ++d) out->actions[s][d] = n(rng);
        for (int d = 3; d < 6; ++d) out->actions[s][d] = 0.3f * n(rng);
        out->actions[s][6] = 1.0f;
    }
}

// Checks every command the safety filter sent: position, velocity, acceleration and jerk (backward
// differences at the control period 1 / control.rate_hz, as Franka Control computes them) within the documented limits of the arm
// (and the FR3's position-dependent velocity bounds), and the end effector inside the box.
class CommandChecker {
public:
    CommandChecker(hal::arm::RobotModel model, double rate_hz, const firmware::WorkspaceBox& box)
        : model_(model), dt_(1.0 / rate_hz), kin_(model), box_(box) {
        limits_ = hal::arm::joint_limits(model);
    }
    void start(const hal::arm::JointVector& q) {
        q_ = q;
        v_.fill(0);
        a_.fill(0);
        started_ = true;
    }
    // Returns false (and describes the first violation) when the command breaks a limit.
    bool check(const hal::arm::JointVector& q) {
        const double dt = dt_;
        // The rounding of the differences grows as 1/Δt² and 1/Δt³ (relative 1e-9 and 1e-6 at 1 ms).
        const double ms = 1e-3 / dt, accel_rounding = 1e-9 * ms * ms, jerk_rounding = 1e-6 * ms * ms * ms;
        ++commands_;
        bool ok = true;
        for (int j = 0; j < 7; ++j) {
            const double v = (q[j] - q_[j]) / dt, a = (v - v_[j]) / dt, jerk = (a - a_[j]) / dt;
            peak_[0] = std::max(peak_[0], std::abs(v) / limits_.dq_max[j]);
            peak_[1] = std::max(peak_[1], std::abs(a) / limits_.ddq_max[j]);
            peak_[2] = std::max(peak_[2], std::abs(jerk) / limits_.dddq_max[j]);
            double v_hi = limits_.dq_max[j], v_lo = -limits_.dq_max[j];
            if (model_ == hal::arm::RobotModel::kFr3) {
                v_hi = std::min(hal::arm::fr3::velocity_upper_curve(j, q_[j]), hal::arm::fr3::velocity_upper_curve(j, q[j]));
                v_lo = std::max(hal::arm::fr3::velocity_lower_curve(j, q_[j]), hal::arm::fr3::velocity_lower_curve(j, q[j]));
            }
            const char* what = nullptr;
            if (!std::isfinite(q[j])) what = "not finite";
            else if (q[j] < limits_.q_min[j] || q[j] > limits_.q_max[j]) what = "position";
            else if (v > v_hi + 1e-9 || v < v_lo - 1e-9) what = "velocity";
            else if (std::abs(a) > limits_.ddq_max[j] * (1 + accel_rounding)) what = "acceleration";
            else if (std::abs(jerk) > limits_.dddq_max[j] * (1 + jerk_rounding)) what = "jerk";
            if (what && ok) {
                ok = false;
                std::snprintf(first_, sizeof first_, "command %lld joint %d: %s (q %.6f v %.4f a %.3f j %.1f)", (long long)commands_, j + 1,
                              what, q[j], v, a, jerk);
            }
            v_[j] = v, a_[j] = a;
        }
        q_ = q;
        const Eigen::Vector3d p = kin_.forward(hal::arm::to_vector7(q)).translation();
        if (!box_.contains(p) && ok) {
            ok = false;
            std::snprintf(first_, sizeof first_, "command %lld: end effector (%.4f %.4f %.4f) outside the workspace box", (long long)commands_,
                          p[0], p[1], p[2]);
        }
        if (ok) min_depth_ = std::min(min_depth_, box_.depth(p));
        if (!ok) ++violations_;
        return ok;
    }
    bool started() const { return started_; }
    std::int64_t commands() const { return commands_; }
    std::int64_t violations() const { return violations_; }
    const char* first_violation() const { return first_; }
    double peak(int i) const { return peak_[i]; }  // share of the documented v, a, jerk limit used
    double min_depth() const { return min_depth_; }

private:
    hal::arm::RobotModel model_;
    double dt_;
    hal::arm::FrankaModel kin_;
    firmware::WorkspaceBox box_;
    hal::arm::JointLimits limits_;
    hal::arm::JointVector q_{}, v_{}, a_{};
    bool started_ = false;
    std::int64_t commands_ = 0, violations_ = 0;
    double peak_[3] = {};
    double min_depth_ = 1e9;
    char first_[200] = {};
};

inline firmware::WorkspaceBox box_of(const ExecutiveConfig& c) {
    firmware::WorkspaceBox b;
    b.min = Eigen::Vector3d(c.workspace_min[0], c.workspace_min[1], c.workspace_min[2]);
    b.max = Eigen::Vector3d(c.workspace_max[0], c.workspace_max[1], c.workspace_max[2]);
    return b;
}

// The executive in simulated time, with a checker on every command it sends.
struct SimExecutive {
    std::unique_ptr<Executive> ex;
    std::unique_ptr<CommandChecker> checker;
    std::int64_t last_commands = 0;

    Status create(const ExecutiveConfig& c, std::unique_ptr<firmware::PolicyBackend> backend = nullptr, std::int64_t tick_ns = 50'000) {
        ExecutiveOptions o;
        o.simulated_time = true;
        o.sim_tick_ns = tick_ns;
        o.quiet = std::getenv("SVLA_TEST_VERBOSE") == nullptr;
        o.backend = std::move(backend);
        SVLA_ASSIGN_OR_RETURN(ex, Executive::create(c, std::move(o)));
        checker = std::make_unique<CommandChecker>(c.robot_model, c.control_rate_hz, box_of(c));
        return Status();
    }
    Status boot() {
        SVLA_TRY(ex->boot());
        checker->start(ex->controller().filter().last_command().q);
        last_commands = ex->controller().filter().stats().commands;
        return Status();
    }
    // One step; checks the command if one was sent. False on a violation.
    bool step() {
        ex->step_simulated();
        const std::int64_t n = ex->controller().filter().stats().commands;
        if (n == last_commands) return true;
        last_commands = n;
        return checker->check(ex->controller().filter().last_command().q);
    }
    // Steps n cycles; stops (false) at the first violation.
    bool run(int n) {
        for (int k = 0; k < n; ++k)
            if (!step()) return false;
        return true;
    }
    // Steps until `done` or n cycles; true when done.
    template <class F>
    bool run_until(F&& done, int n) {
        for (int k = 0; k < n; ++k) {
            if (done()) return true;
            if (!step()) return false;
        }
        return done();
    }
    ExecState state() { return ex->controller().state(); }
    // Puts a chunk straight into the control loop's inbox (as the policy worker would).
    void inject(const ActionChunk& c) {
        ex->chunk_inbox().back() = c;
        ex->chunk_inbox().publish();
    }
};

}  // namespace svla::test
