// svla HAL — the time base of a bus, a master and simulated drives.
//
// On a robot everything runs on CLOCK_MONOTONIC (MonotonicClock). On a host the whole CAN world of
// one process can run on a SimClock instead: time only moves when somebody waits, and while it
// moves the clock runs the simulated processes registered with it (simulated drives, a simulated
// robot), tick by tick. A 1 kHz bring-up and trajectory then take milliseconds of wall time and are
// deterministic, and the code under test is the same code that runs against a real bus.
#pragma once

#include <array>
#include <cstdint>

namespace svla::hal::can {

class Clock {
public:
    virtual ~Clock() = default;
    virtual int64_t now_ns() = 0;
    // Returns when now_ns() >= t_ns (at once when t_ns is past).
    virtual void sleep_until(int64_t t_ns) = 0;
    // True for a SimClock: waiting must go through sleep_until so simulated processes run.
    virtual bool simulated() const { return false; }
};

// CLOCK_MONOTONIC; sleep_until is clock_nanosleep(TIMER_ABSTIME), so a periodic loop does not drift.
class MonotonicClock final : public Clock {
public:
    int64_t now_ns() override;
    void sleep_until(int64_t t_ns) override;
};
MonotonicClock& monotonic_clock();

// Something that lives in simulated time: polled at every tick of a SimClock.
class SimProcess {
public:
    virtual ~SimProcess() = default;
    virtual void poll(int64_t now_ns) = 0;
};

class SimClock final : public Clock {
public:
    static constexpr int kMaxProcesses = 8;

    // Time starts at start_ns (a fixed wall-clock-like value, so candump logs look ordinary and
    // runs are reproducible) and moves in steps of tick_ns.
    explicit SimClock(int64_t tick_ns = 20'000, int64_t start_ns = 1'700'000'000'000'000'000);

    int64_t now_ns() override { return now_; }
    // Moves time to t_ns tick by tick, polling every process at every tick. Called from inside a
    // process's poll (re-entrantly) it only moves time, so a process cannot recurse into itself.
    void sleep_until(int64_t t_ns) override;
    bool simulated() const override { return true; }

    // Registers a process; false when kMaxProcesses are registered. Not owned.
    bool add_process(SimProcess* p);
    void remove_process(SimProcess* p);
    int64_t tick_ns() const { return tick_; }

private:
    int64_t tick_;
    int64_t now_;
    bool inside_poll_ = false;
    std::array<SimProcess*, kMaxProcesses> processes_{};
    int count_ = 0;
};

}  // namespace svla::hal::can
