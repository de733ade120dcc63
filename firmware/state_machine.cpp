// svla executive — state machine and event log. See state_machine.h.
#include "firmware/state_machine.h"

#include <cstdio>

namespace svla::firmware {

const char* exec_state_name(ExecState s) {
    switch (s) {
        case ExecState::kBoot: return "BOOT";
        case ExecState::kHoming: return "HOMING";
        case ExecState::kReady: return "READY";
        case ExecState::kRunning: return "RUNNING";
        case ExecState::kHold: return "HOLD";
        case ExecState::kFault: return "FAULT";
        case ExecState::kEstop: return "ESTOP";
    }
    return "?";
}

const char* event_kind_name(EventKind k) {
    switch (k) {
        case EventKind::kTransition: return "transition";
        case EventKind::kChunkAccepted: return "chunk";
        case EventKind::kChunkRefused: return "chunk refused";
        case EventKind::kPolicyError: return "policy";
        case EventKind::kHalError: return "hal";
        case EventKind::kInfo: return "info";
        case EventKind::kForesight: return "foresight";
    }
    return "?";
}

void EventLog::post(Channel ch, EventKind kind, std::int64_t t_ns, std::uint64_t chunk_id, const char* fmt, ...) {
    Event e;
    e.t_ns = t_ns;
    e.kind = kind;
    e.chunk_id = chunk_id;
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(e.text, sizeof e.text, fmt, ap);
    va_end(ap);
    rings_[ch].push(e);
}

bool EventLog::pop(Event* e) {
    for (auto& r : rings_)
        if (r.pop(e)) return true;
    return false;
}

std::uint64_t EventLog::dropped() const {
    std::uint64_t n = 0;
    for (const auto& r : rings_) n += r.dropped();
    return n;
}

bool StateMachine::allowed(ExecState from, ExecState to) {
    using S = ExecState;
    if (from == to) return false;
    if (to == S::kEstop) return from != S::kEstop;  // the e-stop wins from anywhere
    if (to == S::kFault) return from != S::kEstop;
    switch (from) {
        case S::kBoot: return to == S::kHoming || to == S::kReady;
        case S::kHoming: return to == S::kReady;
        case S::kReady: return to == S::kRunning;
        case S::kRunning: return to == S::kHold;
        case S::kHold: return to == S::kRunning;
        case S::kFault: return false;
        case S::kEstop: return false;
    }
    return false;
}

bool StateMachine::transition(ExecState to, std::int64_t t_ns, const char* fmt, ...) {
    const ExecState from = state();
    if (!allowed(from, to)) return false;
    Event e;
    e.t_ns = t_ns;
    e.kind = EventKind::kTransition;
    e.from = from;
    e.to = to;
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(e.text, sizeof e.text, fmt, ap);
    va_end(ap);
    state_.store(to, std::memory_order_release);
    ++transitions_;
    entered_ns_ = t_ns;
    log_.post(EventLog::kControl, e);
    return true;
}

}  // namespace svla::firmware
