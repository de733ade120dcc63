// Fault scenarios of the executive in simulated time, each ending in the right safe state with the
// right report: the policy late or dead (finish the chunk, then HOLD, resume on a fresh chunk),
// camera frames corrupt or missing (reported, never stepped on, HOLD), a drive's heartbeat lost, an
// EMCY, the CAN controller bus-off (FAULT: every drive quick-stopped, nothing commanded after), and
// the e-stop (ESTOP) from the API and from the e-stop file. The remote policy server going away is
// tested with DDS in tests/peers/dds_executive_test.cpp.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "hal/camera/file_source.h"
#include "tests/firmware/executive_world.h"

namespace svla::test {
namespace {

using firmware::Event;
using firmware::EventKind;

bool contains(const std::string& haystack, const std::string& needle) { return haystack.find(needle) != std::string::npos; }

struct Scenario {
    SimExecutive w;
    std::vector<Event> events;
    std::mt19937_64 rng{7};
    bool dead = false;      // the backend produces nothing (crashed)
    bool late = false;      // the backend's answer comes after its deadline
    bool fallback = false;  // the backend's chunks come from the reference decode's fallback
    int steps = 0;

    std::string transitions_to(ExecState to) const {
        std::string out;
        for (const Event& e : events)
            if (e.kind == EventKind::kTransition && e.to == to) out += std::string(e.text) + "\n";
        return out;
    }
    std::string events_of(EventKind k) const {
        std::string out;
        for (const Event& e : events)
            if (e.kind == k) out += std::string(e.text) + "\n";
        return out;
    }
};

// Builds an executive whose events are recorded in `s.events`.
Status make(Scenario& s, ExecutiveConfig c, bool scripted = true) {
    std::unique_ptr<firmware::PolicyBackend> backend;
    if (scripted) {
        backend = std::make_unique<ScriptedBackend>([&s](const firmware::Observation&, ActionChunk* out) -> Status {
            if (s.dead) return Error(ErrorCode::kInternal, "policy worker crashed");
            if (s.late) return Error(ErrorCode::kTimeout, "remote policy: no reply within 500.0 ms");
            ++s.steps;
            gentle_chunk(s.rng, out);
            out->fallback = s.fallback ? 1u : 0u;
            std::snprintf(out->fallback_reason, sizeof out->fallback_reason, "%s", s.fallback ? "no-eoa" : "");
            return Status();
        });
    }
    ExecutiveOptions o;
    o.simulated_time = true;
    o.sim_tick_ns = 50'000;
    o.quiet = std::getenv("SVLA_TEST_VERBOSE") == nullptr;
    o.backend = std::move(backend);
    o.on_event = [&s](const Event& e) { s.events.push_back(e); };
    SVLA_ASSIGN_OR_RETURN(s.w.ex, Executive::create(c, std::move(o)));
    s.w.checker = std::make_unique<CommandChecker>(c.robot_model, c.control_rate_hz, box_of(c));
    return s.w.boot();
}

// Until RUNNING with a few chunks done.
void get_running(Scenario& s) {
    ASSERT_TRUE(s.w.run_until([&] { return s.w.ex->controller().stats().chunks_executed >= 3; }, 5000))
        << s.w.checker->first_violation() << " state " << firmware::exec_state_name(s.w.state());
    ASSERT_EQ(s.w.state(), ExecState::kRunning);
}

TEST(ExecutiveFaults, PolicyDeadFinishesTheChunkThenHoldsThenResumes) {
    Scenario s;
    ASSERT_TRUE(make(s, sim_config()).ok());
    get_running(s);
    s.dead = true;
    const std::int64_t t_dead = s.w.ex->now_ns();
    ASSERT_TRUE(s.w.run_until([&] { return s.w.state() == ExecState::kHold; }, 3000)) << firmware::exec_state_name(s.w.state());
    const double hold_after_ms = (s.w.ex->now_ns() - t_dead) * 1e-6;
    // A chunk already waiting may still run, so at most two chunks of k = 2 actions at 200 ms.
    EXPECT_LE(hold_after_ms, 2 * 2 * 200 + 50);
    EXPECT_TRUE(contains(s.transitions_to(ExecState::kHold), "no fresh chunk")) << s.transitions_to(ExecState::kHold);
    EXPECT_TRUE(contains(s.events_of(EventKind::kPolicyError), "policy worker crashed"));
    // Holding: the arm comes to rest and stays enabled, no quick stop.
    ASSERT_TRUE(s.w.run(1500));
    EXPECT_TRUE(s.w.ex->controller().filter().settled());
    EXPECT_EQ(s.w.ex->controller().arm_state().robot_mode, hal::arm::RobotMode::kMove);
    EXPECT_EQ(s.w.ex->controller().filter().stats().quick_stops, 0);
    EXPECT_EQ(s.w.state(), ExecState::kHold);
    // The policy comes back: RUNNING again.
    s.dead = false;
    ASSERT_TRUE(s.w.run_until([&] { return s.w.state() == ExecState::kRunning; }, 2000));
    EXPECT_EQ(s.w.checker->violations(), 0);
    std::printf("[ figures  ] policy dead: HOLD %.0f ms after the last good step (k = 2 actions of 200 ms, one chunk may wait)\n",
                hold_after_ms);
}

// policy.on_fallback_chunk: hold (the default) refuses chunks the reference decode made by a
// fallback — the arm finishes what it has and holds; execute runs them. Both counted.
TEST(ExecutiveFaults, FallbackChunksHoldByDefaultAndRunWhenAskedTo) {
    {
        Scenario s;
        ASSERT_TRUE(make(s, sim_config()).ok());
        get_running(s);
        s.fallback = true;
        ASSERT_TRUE(s.w.run_until([&] { return s.w.state() == ExecState::kHold; }, 3000)) << firmware::exec_state_name(s.w.state());
        const auto executed = s.w.ex->controller().stats().chunks_executed;
        ASSERT_TRUE(s.w.run(1500));
        const auto& cs = s.w.ex->controller().stats();
        EXPECT_EQ(cs.chunks_executed, executed);
        EXPECT_GT(cs.refused_fallback, 0u);
        EXPECT_EQ(cs.fallback_executed, 0u);
        EXPECT_EQ(s.w.state(), ExecState::kHold);
        EXPECT_TRUE(contains(s.events_of(EventKind::kChunkRefused), "no-eoa")) << s.events_of(EventKind::kChunkRefused);
        s.fallback = false;
        ASSERT_TRUE(s.w.run_until([&] { return s.w.state() == ExecState::kRunning; }, 2000));
        EXPECT_EQ(s.w.checker->violations(), 0);
    }
    {
        Scenario s;
        ExecutiveConfig c = sim_config();
        c.execute_fallback_chunks = true;
        ASSERT_TRUE(make(s, c).ok());
        s.fallback = true;
        get_running(s);
        const auto& cs = s.w.ex->controller().stats();
        EXPECT_GE(cs.fallback_executed, 3u);
        EXPECT_EQ(cs.refused_fallback, 0u);
        EXPECT_EQ(s.w.checker->violations(), 0);
    }
}

// policy.stepping: sync, as the reference's clients step: every observation after the previous
// chunk's k actions are done — no chunk is superseded, each runs all its k actions.
TEST(ExecutiveFaults, SyncSteppingObservesOnlyAfterTheChunkIsExecuted) {
    Scenario s;
    ExecutiveConfig c = sim_config();
    c.stepping_sync = true;
    ASSERT_TRUE(make(s, c).ok());
    ASSERT_TRUE(s.w.run_until([&] { return s.w.ex->controller().stats().chunks_executed >= 8; }, 20000))
        << firmware::exec_state_name(s.w.state());
    const auto& cs = s.w.ex->controller().stats();
    EXPECT_EQ(cs.chunks_superseded, 0u);
    EXPECT_GE(cs.actions_executed, (cs.chunks_executed - 1) * 2);
    // At most one step ahead of the arm: the one whose chunk runs now.
    EXPECT_LE(static_cast<std::uint64_t>(s.steps), cs.chunks_executed + 1);
    EXPECT_EQ(s.w.ex->worker().stats().sync_timeouts, 0u);
    EXPECT_EQ(s.w.checker->violations(), 0);
}

TEST(ExecutiveFaults, PolicyLateIsReportedAndHolds) {
    Scenario s;
    ASSERT_TRUE(make(s, sim_config()).ok());
    get_running(s);
    s.late = true;
    ASSERT_TRUE(s.w.run_until([&] { return s.w.state() == ExecState::kHold; }, 3000));
    ASSERT_TRUE(s.w.run(1000));
    EXPECT_EQ(s.w.state(), ExecState::kHold);
    EXPECT_GT(s.w.ex->worker().stats().timeouts, 0u);
    EXPECT_TRUE(contains(s.events_of(EventKind::kPolicyError), "no reply within")) << s.events_of(EventKind::kPolicyError);
    EXPECT_TRUE(s.w.ex->controller().filter().settled());
    s.late = false;
    ASSERT_TRUE(s.w.run_until([&] { return s.w.state() == ExecState::kRunning; }, 2000));
}

// A directory of camera frames: real Bridge JPEGs, and broken ones where `broken` says.
std::string frames_dir(const char* name, const std::vector<bool>& broken) {
    const std::string dir = ::testing::TempDir() + "svla-" + name;
    ::mkdir(dir.c_str(), 0755);
    for (std::size_t i = 0; i < broken.size(); ++i) {
        char path[512], src[512];
        std::snprintf(path, sizeof path, "%s/f%02zu.jpg", dir.c_str(), i);
        std::snprintf(src, sizeof src, "%s/image_0_t%02zu.jpg", bridge_frames().c_str(), i % 10);
        std::ifstream in(src, std::ios::binary);
        std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        if (broken[i]) {
            if (i % 3 == 0) bytes = bytes.substr(0, bytes.size() / 2);                   // truncated
            else if (i % 3 == 1) bytes = std::string("\x89PNG\r\n\x1a\n", 8) + bytes;    // not a JPEG
            else bytes.clear();                                                            // empty file
        }
        std::ofstream(path, std::ios::binary) << bytes;
    }
    return dir;
}

ExecutiveConfig camera_config(const std::string& dir) {
    ExecutiveConfig c = sim_config();
    firmware::CameraConfig cam;
    cam.kind = firmware::CameraKind::kDirectory;
    cam.path = dir;
    cam.fps = 5;
    c.cameras.push_back(cam);
    return c;
}

TEST(ExecutiveFaults, CorruptFramesAreRefusedAndNeverSteppedOn) {
    Scenario s;
    ASSERT_TRUE(make(s, camera_config(frames_dir("corrupt", std::vector<bool>(6, true))), true).ok());
    ASSERT_TRUE(s.w.run(4000));
    EXPECT_EQ(s.steps, 0) << "the policy stepped on corrupt frames";
    EXPECT_EQ(s.w.state(), ExecState::kReady);
    EXPECT_GT(s.w.ex->worker().stats().frame_errors, 3u);
    const std::string errors = s.events_of(EventKind::kPolicyError);
    EXPECT_TRUE(contains(errors, "JPEG")) << errors;
    EXPECT_TRUE(contains(errors, "PNG")) << errors;
    EXPECT_EQ(s.w.ex->controller().filter().stats().quick_stops, 0);
}

TEST(ExecutiveFaults, MixedFramesRunOnTheGoodOnesOnly) {
    Scenario s;
    ASSERT_TRUE(make(s, camera_config(frames_dir("mixed", {false, true, false, false, true, false, true, false})), true).ok());
    ASSERT_TRUE(s.w.run(8000));
    EXPECT_GT(s.steps, 3);
    EXPECT_GT(s.w.ex->worker().stats().frame_errors, 2u);
    EXPECT_GT(s.w.ex->controller().stats().chunks_executed, 2u);
    EXPECT_EQ(s.w.checker->violations(), 0);
}

TEST(ExecutiveFaults, MissingAndSilentCamerasHold) {
    Scenario s;
    ExecutiveConfig c = sim_config();
    firmware::CameraConfig cam;
    cam.kind = firmware::CameraKind::kFiles;
    for (int i = 0; i < 10; ++i) {
        char f[512];
        std::snprintf(f, sizeof f, "%s/image_0_t%02d.jpg", bridge_frames().c_str(), i);
        cam.files.push_back(f);
    }
    cam.files[6] = bridge_frames() + "/no_such_frame.jpg";
    cam.fps = 5;
    cam.loop = false;
    c.cameras.push_back(cam);
    c.camera_timeout_ms = 800;
    ASSERT_TRUE(make(s, c).ok());
    ASSERT_TRUE(s.w.run_until([&] { return s.w.ex->controller().stats().chunks_executed >= 1; }, 3000));
    // The missing file, then the end of the list: reported; no more steps; the arm holds.
    ASSERT_TRUE(s.w.run(5000));
    const std::string errors = s.events_of(EventKind::kPolicyError);
    EXPECT_TRUE(contains(errors, "no_such_frame.jpg")) << errors;
    EXPECT_TRUE(contains(errors, "end of the list")) << errors;
    EXPECT_EQ(s.w.state(), ExecState::kHold);
    EXPECT_TRUE(s.w.ex->controller().filter().settled());
    EXPECT_TRUE(contains(s.transitions_to(ExecState::kHold), "no fresh chunk"));
}

// Two cameras, one of which freezes (a replay that holds its last frame, as a stuck driver would):
// the other keeps producing fresh sets, but a set is as old as its oldest view, so the worker stops
// stepping, says which camera, and the arm holds. (Before: the newest view's age was taken.)
TEST(ExecutiveFaults, AFrozenCameraAmongLiveOnesStopsTheSteps) {
    Scenario s;
    ExecutiveConfig c = sim_config();
    firmware::CameraConfig live;
    std::snprintf(live.name, sizeof live.name, "front");
    live.kind = firmware::CameraKind::kDirectory;
    live.path = frames_dir("live", std::vector<bool>(8, false));
    live.fps = 5;
    live.loop = true;
    firmware::CameraConfig frozen = live;
    std::snprintf(frozen.name, sizeof frozen.name, "wrist");
    frozen.path = frames_dir("frozen", std::vector<bool>(3, false));
    frozen.loop = false;  // holds its last frame after 0.6 s
    c.cameras = {live, frozen};
    c.camera_timeout_ms = 800;
    ASSERT_TRUE(make(s, c).ok());
    ASSERT_TRUE(s.w.run_until([&] { return s.w.ex->controller().stats().chunks_executed >= 1; }, 4000));
    ASSERT_TRUE(s.w.run(6000));  // 6 s: the wrist view is long past the timeout, the front one streams on
    const int steps = s.steps;
    ASSERT_TRUE(s.w.run(3000));
    EXPECT_EQ(s.steps, steps) << "the policy kept stepping on a frozen view";
    const std::string errors = s.events_of(EventKind::kPolicyError);
    EXPECT_TRUE(contains(errors, "camera 'wrist'")) << errors;
    EXPECT_GE(s.w.ex->worker().stats().camera_silences, 1u);
    EXPECT_EQ(s.w.state(), ExecState::kHold);
    EXPECT_EQ(s.w.checker->violations(), 0);
}

// A HAL fault while running: FAULT with the HAL's message, every drive quick-stopped, nothing
// commanded afterwards.
void expect_hal_fault(Scenario& s, const char* needle) {
    const std::int64_t commands = s.w.ex->controller().filter().stats().commands;
    ASSERT_TRUE(s.w.run_until([&] { return s.w.state() == ExecState::kFault; }, 500)) << firmware::exec_state_name(s.w.state());
    const std::int64_t at_fault = s.w.ex->controller().filter().stats().commands;
    EXPECT_TRUE(contains(s.w.ex->controller().stats().fault, needle)) << s.w.ex->controller().stats().fault;
    EXPECT_TRUE(contains(s.transitions_to(ExecState::kFault), needle));
    EXPECT_GE(s.w.ex->controller().filter().stats().quick_stops, 1);
    s.w.run(50);
    EXPECT_EQ(s.w.ex->controller().filter().stats().commands, at_fault) << "commands after FAULT";
    EXPECT_GT(at_fault, commands - 1);
    hal::sim::SimRobot* robot = s.w.ex->hal().robot();
    int stopped = 0;
    for (int i = 0; i < robot->drive_count(); ++i) {
        const hal::arm::DriveState d = robot->drive(i).state();
        stopped += d == hal::arm::DriveState::kQuickStopActive || d == hal::arm::DriveState::kFault ||
                   d == hal::arm::DriveState::kSwitchOnDisabled || d == hal::arm::DriveState::kFaultReactionActive;
    }
    EXPECT_EQ(stopped, robot->drive_count()) << "drives still enabled after the fault";
    EXPECT_EQ(s.w.ex->exit_code(), 3);
    EXPECT_EQ(s.w.checker->violations(), 0);
}

TEST(ExecutiveFaults, HeartbeatLostQuickStops) {
    Scenario s;
    ASSERT_TRUE(make(s, sim_config()).ok());
    get_running(s);
    ASSERT_TRUE(s.w.ex->hal().faults()->heartbeat_loss(4).ok());
    expect_hal_fault(s, "heartbeat of joint4 (node 4) lost");
}

TEST(ExecutiveFaults, EmcyQuickStops) {
    Scenario s;
    ASSERT_TRUE(make(s, sim_config()).ok());
    get_running(s);
    ASSERT_TRUE(s.w.ex->hal().faults()->emergency(3, 0x7300, 0x01).ok());
    expect_hal_fault(s, "EMCY from joint3 (node 3): 0x7300");
}

TEST(ExecutiveFaults, BusOffQuickStops) {
    Scenario s;
    ASSERT_TRUE(make(s, sim_config()).ok());
    get_running(s);
    ASSERT_TRUE(s.w.ex->hal().faults()->bus_off(s.w.ex->hal().master_endpoint()).ok());
    expect_hal_fault(s, "bus-off");
}

TEST(ExecutiveFaults, EstopFromTheApi) {
    Scenario s;
    ASSERT_TRUE(make(s, sim_config()).ok());
    get_running(s);
    const std::int64_t quick_stops = s.w.ex->controller().filter().stats().quick_stops;
    s.w.ex->trigger_estop();
    ASSERT_TRUE(s.w.run_until([&] { return s.w.state() == ExecState::kEstop; }, 5));
    EXPECT_TRUE(contains(s.transitions_to(ExecState::kEstop), "e-stop"));
    // The drives still follow: the arm brakes along the filter's profile (every command checked by
    // the independent checker in step()), and only at rest are the drives quick-stopped.
    EXPECT_TRUE(s.w.ex->controller().braking());
    EXPECT_EQ(s.w.ex->controller().filter().stats().quick_stops, quick_stops);
    ASSERT_TRUE(s.w.run_until([&] { return !s.w.ex->controller().braking(); }, 2000)) << s.w.checker->first_violation();
    EXPECT_TRUE(s.w.ex->controller().filter().at_rest());
    EXPECT_EQ(s.w.ex->controller().stats().braking_stops, 1u);
    EXPECT_EQ(s.w.ex->controller().stats().braking_overruns, 0u);
    EXPECT_EQ(s.w.ex->controller().filter().stats().quick_stops, quick_stops + 1);
    EXPECT_EQ(s.w.checker->violations(), 0);
    const std::int64_t n = s.w.ex->controller().filter().stats().commands;
    s.w.run(100);
    EXPECT_EQ(s.w.ex->controller().filter().stats().commands, n) << "commands after the braking stop";
    EXPECT_EQ(s.w.ex->exit_code(), 4);
    // Latched: chunks do not bring it back.
    ActionChunk c;
    gentle_chunk(s.rng, &c);
    c.chunk_id = 1 << 30;
    c.observation_ns = s.w.ex->now_ns();
    s.w.inject(c);
    s.w.run(100);
    EXPECT_EQ(s.w.state(), ExecState::kEstop);
}

TEST(ExecutiveFaults, EstopFromTheFile) {
    Scenario s;
    ExecutiveConfig c = sim_config();
    c.estop_file = ::testing::TempDir() + "svla-estop";
    ::unlink(c.estop_file.c_str());
    ASSERT_TRUE(make(s, c).ok());
    get_running(s);
    std::ofstream(c.estop_file) << "stop\n";
    ASSERT_TRUE(s.w.run_until([&] { return s.w.state() == ExecState::kEstop; }, 50));
    ::unlink(c.estop_file.c_str());
    ASSERT_TRUE(s.w.run_until([&] { return !s.w.ex->controller().braking(); }, 2000));
    EXPECT_GE(s.w.ex->controller().filter().stats().quick_stops, 1);
    EXPECT_EQ(s.w.checker->violations(), 0);
}

}  // namespace
}  // namespace svla::test
