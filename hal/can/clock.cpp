#include "hal/can/clock.h"

#include <cerrno>
#include <ctime>

namespace svla::hal::can {

int64_t MonotonicClock::now_ns() {
    timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void MonotonicClock::sleep_until(int64_t t_ns) {
    timespec ts;
    ts.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000);
    ts.tv_nsec = static_cast<long>(t_ns % 1'000'000'000);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
}

MonotonicClock& monotonic_clock() {
    static MonotonicClock clock;
    return clock;
}

SimClock::SimClock(int64_t tick_ns, int64_t start_ns) : tick_(tick_ns > 0 ? tick_ns : 1), now_(start_ns) {}

void SimClock::sleep_until(int64_t t_ns) {
    if (inside_poll_) {
        if (t_ns > now_) now_ = t_ns;
        return;
    }
    while (now_ < t_ns) {
        // Step to the next multiple of the tick (or the target when it comes first), so every
        // process sees the same tick grid whoever waits.
        int64_t next = (now_ / tick_ + 1) * tick_;
        now_ = next < t_ns ? next : t_ns;
        inside_poll_ = true;
        for (int i = 0; i < count_; i++) processes_[i]->poll(now_);
        inside_poll_ = false;
    }
}

bool SimClock::add_process(SimProcess* p) {
    if (count_ >= kMaxProcesses) return false;
    processes_[count_++] = p;
    return true;
}

void SimClock::remove_process(SimProcess* p) {
    for (int i = 0; i < count_; i++) {
        if (processes_[i] == p) {
            for (int j = i + 1; j < count_; j++) processes_[j - 1] = processes_[j];
            processes_[--count_] = nullptr;
            return;
        }
    }
}

}  // namespace svla::hal::can
