// svla executive — a fault schedule for the simulated HAL (svla-run --fault-schedule FILE, used by
// make soak): at given times after start, inject a fault into the running svla-run, clear it after its
// duration, and report the state the executive is in a settle time later. Simulation only: refused on
// a CAN HAL (Executive::create), where the only fault is the real one.
//
// The file has one fault per line, '#' starts a comment:
//   AT_S KIND [DURATION_S [SETTLE_S]] [node=N] [code=0xHHHH] [late_ms=MS]
//     AT_S        seconds after the executive's boot (the start of homing)
//     DURATION_S  how long the fault lasts (default 2 s; one-shot kinds ignore it)
//     SETTLE_S    after the fault is cleared, when its end state is reported (default 3 s)
//   KIND:
//     policy_late     every policy step takes late_ms longer (default chunk_max_age_ms + 500)
//     policy_dead     every policy step fails (no reply), as a lost policy server
//     frames_corrupt  every camera frame read is cut short, failing the JPEG check
//     heartbeat_loss  drive node N (default 1) stops its heartbeat
//     emcy            drive node N sends an EMCY with code (default 0x2310, continuous over-current)
//     stop_input      drive node N's own quick-stop input
//     undervoltage    drive node N loses its DC link
//     bus_off         the master's CAN controller goes bus-off (restarted when the fault ends)
//     estop           the e-stop input (as SIGUSR1, the e-stop file, or the DDS e-stop topic)
// Each step is posted as an info event ("fault 3 policy_late: injected ...", "... cleared", "... ended
// in RUNNING"), printed on the console and kept in the trace's events.
#pragma once

#include <cstdint>
#include <vector>

#include "kernels/base/status.h"

namespace svla::firmware {

enum class FaultKind : std::uint8_t {
    kPolicyLate,
    kPolicyDead,
    kFramesCorrupt,
    kHeartbeatLoss,
    kEmcy,
    kStopInput,
    kUndervoltage,
    kBusOff,
    kEstop,
};
const char* fault_kind_name(FaultKind k);

struct ScheduledFault {
    double at_s = 0;
    FaultKind kind = FaultKind::kPolicyLate;
    double duration_s = 2.0;
    double settle_s = 3.0;
    int node = 1;
    std::uint16_t emcy_code = 0x2310;
    double late_ms = 0;  // 0: chunk_max_age_ms + 500
    // Progress (the observer thread's).
    bool injected = false, cleared = false, reported = false;
};

using FaultSchedule = std::vector<ScheduledFault>;

// Reads a schedule file (format above); errors name the file and line.
Result<FaultSchedule> load_fault_schedule(const char* path);

}  // namespace svla::firmware
