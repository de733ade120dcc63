// svla-test: cross-first-cpu (long under qemu; the kernels it runs are covered per CPU elsewhere)
// The executive driven by random and adversarial chunks for 100 s of simulated time per arm, spread
// over control rates of 250, 500, 1000 and 2000 Hz (the commands' differences are taken at the
// configured period: a filter that assumed 1 ms would break the limits 2×/4×/8× at 2 kHz), in
// simulated time on the simulated robot: huge values, NaN and inf, discontinuities, rotations of
// ±π, pushes into the workspace walls, garbage gripper commands, bad shapes, duplicate ids, stale
// and future timestamps, bursts and silences. Every command the safety filter sends is checked
// independently (tests/firmware/executive_world.h CommandChecker): joint position, velocity,
// acceleration and jerk within the documented limits, and the end effector inside the workspace box.
#include <gtest/gtest.h>

#include <chrono>
#include <limits>
#include <random>

#include "tests/firmware/executive_world.h"

namespace svla::test {
namespace {

// One adversarial chunk; which kind is random.
void adversarial_chunk(std::mt19937_64& rng, ActionChunk* out, std::uint64_t* last_id) {
    std::uniform_int_distribution<int> kind_of(0, 11);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
    const int kind = kind_of(rng);
    out->steps = std::uniform_int_distribution<int>(1, 12)(rng);
    for (int s = 0; s < out->steps; ++s) {
        for (int d = 0; d < 7; ++d) out->actions[s][d] = 0.01f * u(rng);
        out->actions[s][6] = u(rng) > 0 ? 1.0f : 0.0f;
    }
    switch (kind) {
        case 0:  // huge
            for (int s = 0; s < out->steps; ++s)
                for (int d = 0; d < 7; ++d) out->actions[s][d] = u(rng) * 1e30f;
            break;
        case 1:  // NaN / inf somewhere
            out->actions[std::uniform_int_distribution<int>(0, out->steps - 1)(rng)][std::uniform_int_distribution<int>(0, 6)(rng)] =
                u(rng) > 0 ? nan : -inf;
            break;
        case 2:  // discontinuities: full-scale flips every step
            for (int s = 0; s < out->steps; ++s)
                for (int d = 0; d < 6; ++d) out->actions[s][d] = (s % 2 ? 1.0f : -1.0f) * (d < 3 ? 0.5f : 3.14f);
            break;
        case 3:  // push into a wall
        {
            const int axis = std::uniform_int_distribution<int>(0, 2)(rng);
            const float sign = u(rng) > 0 ? 1.0f : -1.0f;
            for (int s = 0; s < out->steps; ++s) out->actions[s][axis] = sign * 0.05f;
            break;
        }
        case 4:  // large rotations
            for (int s = 0; s < out->steps; ++s)
                for (int d = 3; d < 6; ++d) out->actions[s][d] = 3.14f * u(rng);
            break;
        case 5:  // garbage gripper
            for (int s = 0; s < out->steps; ++s) out->actions[s][6] = u(rng) * 1e9f;
            break;
        case 6:  // a duplicate (old) id
            out->chunk_id = *last_id > 3 ? *last_id - 2 : 1;
            break;
        case 7:  // bad shape
            out->steps = u(rng) > 0 ? 0 : firmware::kMaxChunkSteps + 1;
            break;
        case 8:  // tiny denormals and signed zeros
            for (int s = 0; s < out->steps; ++s)
                for (int d = 0; d < 7; ++d) out->actions[s][d] = (d % 2 ? -0.0f : 1e-40f);
            break;
        default:  // gentle Bridge-like motion, most of the time the robot does something sensible
            gentle_chunk(rng, out, out->steps);
            break;
    }
    *last_id = std::max(*last_id, out->chunk_id);
}

// What the adversary made happen, summed over the rates of one arm.
struct Tally {
    std::uint64_t refused_nonfinite = 0, refused_stale = 0, refused_future = 0, refused_order = 0, refused_shape = 0;
    std::uint64_t chunks_executed = 0, holds = 0;
    std::int64_t clamped_translation = 0, clamped_rotation = 0, clamped_workspace = 0;
};

void run_property(hal::arm::RobotModel model, double rate_hz, double seconds, std::uint64_t seed, Tally* tally) {
    ExecutiveConfig c = sim_config(model);
    c.control_rate_hz = rate_hz;
    const int cycles = static_cast<int>(seconds * rate_hz);
    c.min_step_period_ms = 60;  // the worker asks often; arrival gaps come from the script below
    c.chunk_max_age_ms = 400;
    std::mt19937_64 rng(seed);
    std::uint64_t last_id = 0;
    bool silent = false;
    int silent_steps = 0;
    auto backend = std::make_unique<ScriptedBackend>([&](const firmware::Observation&, ActionChunk* out) -> Status {
        // Bursts and silences: sometimes the policy says nothing for a while (the watchdog holds).
        if (silent) {
            if (--silent_steps <= 0) silent = false;
            return Error(ErrorCode::kTimeout, "scripted silence");
        }
        if (std::uniform_int_distribution<int>(0, 30)(rng) == 0) {
            silent = true;
            silent_steps = std::uniform_int_distribution<int>(3, 40)(rng);
        }
        adversarial_chunk(rng, out, &last_id);
        return Status();
    });
    SimExecutive w;
    Status s = w.create(c, std::move(backend));
    ASSERT_TRUE(s.ok()) << s.message();
    s = w.boot();
    ASSERT_TRUE(s.ok()) << s.message();
    const auto t0 = std::chrono::steady_clock::now();
    std::uniform_int_distribution<int> inject_every(0, static_cast<int>(0.4 * rate_hz));  // one every ~0.4 s
    for (int k = 0; k < cycles; ++k) {
        // Chunks straight into the inbox with stale and future timestamps and odd ids.
        if (inject_every(rng) == 0) {
            ActionChunk bad;
            gentle_chunk(rng, &bad);
            const std::int64_t now = w.ex->now_ns();
            const int which = std::uniform_int_distribution<int>(0, 2)(rng);
            bad.observation_ns = which == 0 ? now - 10'000'000'000LL : which == 1 ? now + 3'600'000'000'000LL : now - 399'000'000;
            bad.chunk_id = which == 2 ? last_id + 1 : std::uniform_int_distribution<std::uint64_t>(0, last_id + 10)(rng);
            last_id = std::max(last_id, bad.chunk_id);
            w.inject(bad);
        }
        if (!w.step()) FAIL() << "cycle " << k << ": " << w.checker->first_violation();
        ASSERT_NE(w.state(), ExecState::kFault) << w.ex->controller().stats().fault;
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const auto& cs = w.ex->controller().stats();
    const auto& ss = w.ex->controller().filter().stats();
    const auto& as = w.ex->controller().adapter().stats();
    EXPECT_EQ(w.checker->violations(), 0);
    EXPECT_EQ(ss.violations, 0);
    EXPECT_EQ(ss.arm_refusals, 0) << "the Arm refused commands the filter let through";
    EXPECT_GE(w.checker->commands(), cycles - 10);
    if (tally) {
        tally->refused_nonfinite += cs.refused_nonfinite, tally->refused_stale += cs.refused_stale;
        tally->refused_future += cs.refused_future, tally->refused_order += cs.refused_order;
        tally->refused_shape += cs.refused_shape, tally->chunks_executed += cs.chunks_executed, tally->holds += cs.holds;
        tally->clamped_translation += as.clamped_translation, tally->clamped_rotation += as.clamped_rotation;
        tally->clamped_workspace += as.clamped_workspace;
    }
    std::printf("[ figures  ] %s at %.0f Hz: %d cycles (%.1f s simulated, %.1f s wall), %lld commands checked, 0 violations; peak share of the "
                "documented limits v %.3f a %.3f jerk %.3f; closest approach to a workspace wall %.1f mm; chunks %llu received, %llu "
                "executed, %llu refused (%llu NaN, %llu stale, %llu future, %llu order, %llu shape, %llu IK); clamps: %lld translation, "
                "%lld rotation, %lld workspace target, %lld workspace brakes (%lld brake runs simulated), %lld gripper; %llu IK "
                "failures, %llu holds\n",
                hal::arm::robot_model_name(model), rate_hz, cycles, seconds, wall, (long long)w.checker->commands(), w.checker->peak(0),
                w.checker->peak(1), w.checker->peak(2), w.checker->min_depth() * 1e3, (unsigned long long)cs.chunks_received,
                (unsigned long long)cs.chunks_executed, (unsigned long long)cs.refused(), (unsigned long long)cs.refused_nonfinite,
                (unsigned long long)cs.refused_stale, (unsigned long long)cs.refused_future, (unsigned long long)cs.refused_order,
                (unsigned long long)cs.refused_shape, (unsigned long long)cs.refused_ik, (long long)as.clamped_translation,
                (long long)as.clamped_rotation, (long long)as.clamped_workspace, (long long)ss.workspace_brakes, (long long)ss.workspace_checks,
                (long long)ss.gripper_clamps, (unsigned long long)cs.ik_failures, (unsigned long long)cs.holds);
}

// Simulated seconds per arm and rate (25 s: the four rates together take about as long as the 100 s
// at 1 kHz this test ran before it covered other rates). Under emulation (tests/run.sh's cross runs
// set SVLA_TOOL_PREFIX: qemu-user, where the full length took 3.5 min) 6 s per arm and rate: the
// same checks on every command of the target's arithmetic, without the tally of which adversary
// kinds occurred, which needs the full length and which the host run keeps.
double property_seconds() {
    if (const char* n = std::getenv("SVLA_PROPERTY_SECONDS")) return std::atof(n);
    return std::getenv("SVLA_TOOL_PREFIX") ? 6.0 : 25.0;
}

// Every arm at 250, 500, 1000 and 2000 Hz; then the adversary was really there: each kind of
// refusal and clamp happened over the four runs (in a full-length run; SVLA_PROPERTY_SECONDS may
// shorten it for a quick look).
void run_arm(hal::arm::RobotModel model, std::uint64_t seed) {
    Tally t;
    const double seconds = property_seconds();
    for (double rate : {250.0, 500.0, 1000.0, 2000.0}) {
        SCOPED_TRACE(testing::Message() << hal::arm::robot_model_name(model) << " at " << rate << " Hz");
        run_property(model, rate, seconds, seed + static_cast<std::uint64_t>(rate), &t);
        if (testing::Test::HasFatalFailure()) return;
    }
    if (seconds < 25) return;
    EXPECT_GT(t.refused_nonfinite, 0u);
    EXPECT_GT(t.refused_stale, 0u);
    EXPECT_GT(t.refused_future, 0u);
    EXPECT_GT(t.refused_order, 0u);
    EXPECT_GT(t.refused_shape, 0u);
    EXPECT_GT(t.clamped_translation, 0);
    EXPECT_GT(t.clamped_rotation, 0);
    EXPECT_GT(t.clamped_workspace, 0);
    EXPECT_GT(t.chunks_executed, 100u);
    EXPECT_GT(t.holds, 0u);
}

TEST(SafetyProperty, PandaAdversarialChunksAtFourRates) { run_arm(hal::arm::RobotModel::kPanda, 1); }
TEST(SafetyProperty, Fr3AdversarialChunksAtFourRates) { run_arm(hal::arm::RobotModel::kFr3, 2); }

}  // namespace
}  // namespace svla::test
