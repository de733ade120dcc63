// svla-run's fault schedule (firmware/fault_schedule.h, used by make soak): the file format and its
// errors, the refusal on a CAN HAL, and a schedule run by the executive in simulated time — a dead
// policy rides through (HOLD, then a chunk runs again), a lost heartbeat latches FAULT, and each
// step is reported as an event with the state it ended in.
#include <gtest/gtest.h>

#include <unistd.h>

#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "firmware/fault_schedule.h"
#include "tests/firmware/executive_world.h"

namespace svla::test {
namespace {

using firmware::Event;
using firmware::EventKind;
using firmware::FaultKind;

std::string write_file(const std::string& text) {
    char path[] = "/tmp/svla-fault-schedule-XXXXXX";
    const int fd = ::mkstemp(path);
    EXPECT_GE(fd, 0);
    ::close(fd);
    std::ofstream(path) << text;
    return path;
}

TEST(FaultSchedule, ReadsEveryFieldAndDefaults) {
    const std::string p = write_file("# comment\n\n 5 policy_late 3 4 late_ms=2500\n8.5 emcy node=5 code=0x8130 # trailing\n9 bus_off\n");
    auto s = firmware::load_fault_schedule(p.c_str());
    ::unlink(p.c_str());
    ASSERT_TRUE(s.ok()) << s.message();
    ASSERT_EQ(s->size(), 3u);
    EXPECT_EQ((*s)[0].kind, FaultKind::kPolicyLate);
    EXPECT_DOUBLE_EQ((*s)[0].at_s, 5);
    EXPECT_DOUBLE_EQ((*s)[0].duration_s, 3);
    EXPECT_DOUBLE_EQ((*s)[0].settle_s, 4);
    EXPECT_DOUBLE_EQ((*s)[0].late_ms, 2500);
    EXPECT_EQ((*s)[1].kind, FaultKind::kEmcy);
    EXPECT_EQ((*s)[1].node, 5);
    EXPECT_EQ((*s)[1].emcy_code, 0x8130);
    EXPECT_EQ((*s)[2].kind, FaultKind::kBusOff);
    EXPECT_DOUBLE_EQ((*s)[2].duration_s, 2.0);
    EXPECT_DOUBLE_EQ((*s)[2].settle_s, 3.0);
}

TEST(FaultSchedule, BadLinesAreErrorsThatNameTheLine) {
    const char* bad[] = {"x policy_late\n", "-1 estop\n", "3 melt_down\n", "3 emcy node=0\n", "3 emcy code=zz\n", "3 estop 1 2 3\n",
                         "3 policy_late late_ms=-5\n", "3\n"};
    for (const char* text : bad) {
        const std::string p = write_file(std::string("# ok\n") + text);
        auto s = firmware::load_fault_schedule(p.c_str());
        ::unlink(p.c_str());
        ASSERT_FALSE(s.ok()) << text;
        EXPECT_NE(std::string(s.message()).find(":2:"), std::string::npos) << s.message();
    }
    EXPECT_FALSE(firmware::load_fault_schedule("/nonexistent/schedule").ok());
}

TEST(FaultSchedule, RefusedOnACanHal) {
    ExecutiveConfig c = sim_config();
    c.hal = firmware::HalKind::kCan;
    ExecutiveOptions o;
    o.simulated_time = true;
    o.quiet = true;
    o.fault_schedule.push_back(firmware::ScheduledFault{});
    auto ex = Executive::create(c, std::move(o));
    ASSERT_FALSE(ex.ok());
    EXPECT_NE(std::string(ex.message()).find("only into the simulated HAL"), std::string::npos) << ex.message();
}

std::string find_event(const std::vector<Event>& events, const std::string& prefix) {
    for (const Event& e : events)
        if (e.kind == EventKind::kInfo && std::string(e.text).rfind(prefix, 0) == 0) return e.text;
    return "";
}

TEST(FaultSchedule, RunsInTheExecutiveAndReportsTheEndState) {
    std::vector<Event> events;
    std::mt19937_64 rng{3};
    ExecutiveOptions o;
    o.simulated_time = true;
    o.sim_tick_ns = 50'000;
    o.quiet = std::getenv("SVLA_TEST_VERBOSE") == nullptr;
    o.backend = std::make_unique<ScriptedBackend>([&rng](const firmware::Observation&, ActionChunk* out) -> Status {
        gentle_chunk(rng, out);
        return Status();
    });
    o.on_event = [&events](const Event& e) { events.push_back(e); };
    firmware::ScheduledFault dead;
    dead.at_s = 3;
    dead.kind = FaultKind::kPolicyDead;
    dead.duration_s = 1.5;
    dead.settle_s = 2;
    firmware::ScheduledFault heartbeat;
    heartbeat.at_s = 8;
    heartbeat.kind = FaultKind::kHeartbeatLoss;
    heartbeat.node = 3;
    heartbeat.duration_s = 1;
    heartbeat.settle_s = 1;
    o.fault_schedule = {dead, heartbeat};
    SimExecutive w;
    auto ex = Executive::create(sim_config(), std::move(o));
    ASSERT_TRUE(ex.ok()) << ex.message();
    w.ex = std::move(*ex);
    w.checker = std::make_unique<CommandChecker>(w.ex->config().robot_model, w.ex->config().control_rate_hz, box_of(w.ex->config()));
    ASSERT_TRUE(w.boot().ok());
    ASSERT_TRUE(w.run_until([&] { return !find_event(events, "fault 1 heartbeat_loss: ended").empty(); }, 12 * 20'000))
        << w.checker->first_violation();

    // The dead policy: injected while running, HOLD for want of a chunk, a chunk ran again after it was cleared.
    EXPECT_NE(find_event(events, "fault 0 policy_dead: injected"), "");
    bool held = false, resumed = false;
    std::int64_t cleared_ns = 0;
    for (const Event& e : events) {
        const std::string text = e.text;
        if (text.rfind("fault 0 policy_dead: cleared", 0) == 0) cleared_ns = e.t_ns;
        if (e.kind == EventKind::kTransition && e.to == ExecState::kHold && !cleared_ns) held = true;
        if (e.kind == EventKind::kTransition && e.to == ExecState::kRunning && cleared_ns) resumed = true;
        if (text.rfind("fault 1", 0) == 0) break;
    }
    EXPECT_TRUE(held);
    EXPECT_TRUE(resumed);
    const std::string dead_end = find_event(events, "fault 0 policy_dead: ended in ");
    EXPECT_TRUE(dead_end == "fault 0 policy_dead: ended in RUNNING" || dead_end == "fault 0 policy_dead: ended in HOLD") << dead_end;
    // The lost heartbeat latches FAULT, and stays there after it is cleared.
    EXPECT_EQ(find_event(events, "fault 1 heartbeat_loss: ended in "), "fault 1 heartbeat_loss: ended in FAULT");
    EXPECT_EQ(w.state(), ExecState::kFault);
}

}  // namespace
}  // namespace svla::test
