// The executive's state machine on its own (firmware/state_machine.h): which transitions exist, that
// FAULT and ESTOP latch, that the e-stop wins from anywhere, and that every transition is logged with
// its reason on the control channel of the event log (whose rings drop and count when full).
#include "firmware/state_machine.h"

#include <gtest/gtest.h>

#include <string>

namespace svla::firmware {
namespace {

using S = ExecState;
constexpr S kAll[] = {S::kBoot, S::kHoming, S::kReady, S::kRunning, S::kHold, S::kFault, S::kEstop};

TEST(StateMachine, TheTransitionTable) {
    // The documented graph (docs/executive.md §2), and nothing else.
    auto expected = [](S from, S to) {
        if (from == to) return false;
        if (to == S::kEstop) return from != S::kEstop;
        if (to == S::kFault) return from != S::kEstop;
        return (from == S::kBoot && (to == S::kHoming || to == S::kReady)) || (from == S::kHoming && to == S::kReady) ||
               (from == S::kReady && to == S::kRunning) || (from == S::kRunning && to == S::kHold) ||
               (from == S::kHold && to == S::kRunning);
    };
    int allowed = 0;
    for (S from : kAll)
        for (S to : kAll) {
            EXPECT_EQ(StateMachine::allowed(from, to), expected(from, to)) << exec_state_name(from) << " -> " << exec_state_name(to);
            allowed += StateMachine::allowed(from, to);
        }
    EXPECT_EQ(allowed, 6 + 5 + 6);  // into ESTOP from the 6 others, into FAULT from the 5 but ESTOP, 6 forward edges
}

TEST(StateMachine, FaultAndEstopLatchAndAreLoggedWithTheirReason) {
    EventLog log;
    StateMachine m(log);
    EXPECT_TRUE(m.transition(S::kHoming, 10, "HAL up"));
    EXPECT_TRUE(m.transition(S::kReady, 20, "at home"));
    EXPECT_FALSE(m.transition(S::kHold, 25, "not from READY"));
    EXPECT_EQ(m.state(), S::kReady);
    EXPECT_TRUE(m.transition(S::kFault, 30, "HAL: %s", "bus-off"));
    for (S to : {S::kBoot, S::kHoming, S::kReady, S::kRunning, S::kHold, S::kFault}) EXPECT_FALSE(m.transition(to, 40, "latched"));
    EXPECT_TRUE(m.transition(S::kEstop, 50, "e-stop input"));  // the e-stop wins even from FAULT
    for (S to : kAll) EXPECT_FALSE(m.transition(to, 60, "latched"));
    EXPECT_EQ(m.state(), S::kEstop);
    EXPECT_EQ(m.transitions(), 4u);
    EXPECT_EQ(m.entered_ns(), 50);

    std::string seen;
    Event e;
    while (log.pop(&e)) {
        ASSERT_EQ(e.kind, EventKind::kTransition);
        seen += std::string(exec_state_name(e.from)) + ">" + exec_state_name(e.to) + ":" + e.text + ";";
    }
    EXPECT_EQ(seen, "BOOT>HOMING:HAL up;HOMING>READY:at home;READY>FAULT:HAL: bus-off;FAULT>ESTOP:e-stop input;");
}

TEST(StateMachine, AFullEventRingDropsAndCounts) {
    EventLog log(8);
    for (int i = 0; i < 20; ++i) log.post(EventLog::kPolicy, EventKind::kPolicyError, i, 0, "error %d", i);
    EXPECT_GT(log.dropped(), 0u);
    Event e;
    int n = 0;
    while (log.pop(&e)) ++n;
    EXPECT_EQ(static_cast<std::uint64_t>(n) + log.dropped(), 20u);
}

}  // namespace
}  // namespace svla::firmware
