// svla executive — the executive's state machine and its event log.
//
//   BOOT ──► HOMING ──► READY ──► RUNNING ⇄ HOLD
//     │         │         │          │       │
//     └─────────┴─────────┴──► FAULT ◄───────┘        (any state) ──► ESTOP
//
//   BOOT     bring-up and enable of the HAL
//   HOMING   the arm moves to the home pose (jerk-limited, interpolated)
//   READY    at home, holding, waiting for the first valid chunk
//   RUNNING  executing the first k actions of the newest chunk
//   HOLD     no fresh chunk when the last one was finished: holding position; a fresh chunk resumes
//   FAULT    a HAL fault (heartbeat lost, EMCY, bus-off, missing feedback) or a refused command: the
//            drives are quick-stopped; latched until restart
//   ESTOP    the e-stop input: quick stop; latched until restart
//
// Every transition is logged with its time and reason (EventLog → the observer prints it and the
// trace keeps it). Transitions not in the table are refused. The state is readable from any thread.
#pragma once

#include <atomic>
#include <cstdarg>
#include <cstdint>

#include "kernels/base/spsc_ring.h"

namespace svla::firmware {

enum class ExecState : std::uint8_t { kBoot = 0, kHoming, kReady, kRunning, kHold, kFault, kEstop };
inline constexpr int kNumExecStates = 7;
const char* exec_state_name(ExecState s);

enum class EventKind : std::uint8_t {
    kTransition,     // from → to, reason
    kChunkAccepted,  // a chunk started executing
    kChunkRefused,   // a chunk was refused (NaN, stale, out of order, IK)
    kPolicyError,    // a policy step failed (late, camera, model)
    kHalError,       // the HAL reported an error
    kInfo,
    kForesight,      // the planner worker foresaw a frame (planner.enabled): index, frame, bytes, where
};
const char* event_kind_name(EventKind k);

struct Event {
    std::int64_t t_ns = 0;  // executive clock
    EventKind kind = EventKind::kInfo;
    ExecState from = ExecState::kBoot, to = ExecState::kBoot;
    std::uint64_t chunk_id = 0;
    char text[200] = {};
};

// One ring per producing thread, drained by the observer.
class EventLog {
public:
    enum Channel { kControl = 0, kPolicy, kMain, kPlanner, kChannels };
    explicit EventLog(std::size_t capacity = 512)
        : rings_{SpscRing<Event>(capacity), SpscRing<Event>(capacity), SpscRing<Event>(capacity), SpscRing<Event>(capacity)} {}

    [[gnu::format(printf, 6, 7)]] void post(Channel ch, EventKind kind, std::int64_t t_ns, std::uint64_t chunk_id, const char* fmt, ...);
    void post(Channel ch, const Event& e) { rings_[ch].push(e); }
    // The next waiting event of any channel (channel by channel; each is in time order).
    bool pop(Event* e);
    std::uint64_t dropped() const;

private:
    SpscRing<Event> rings_[kChannels];
};

class StateMachine {
public:
    explicit StateMachine(EventLog& log) : log_(log) {}

    ExecState state() const { return state_.load(std::memory_order_acquire); }
    static bool allowed(ExecState from, ExecState to);
    // Moves to `to` and logs why (control thread). False, and nothing changes, when not allowed or
    // already there.
    [[gnu::format(printf, 4, 5)]] bool transition(ExecState to, std::int64_t t_ns, const char* fmt, ...);
    std::uint64_t transitions() const { return transitions_; }
    std::int64_t entered_ns() const { return entered_ns_; }

private:
    EventLog& log_;
    std::atomic<ExecState> state_{ExecState::kBoot};
    std::uint64_t transitions_ = 0;
    std::int64_t entered_ns_ = 0;
};

}  // namespace svla::firmware
