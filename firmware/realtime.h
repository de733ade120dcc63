// svla executive — real-time settings for a thread: SCHED_FIFO at a priority, an optional CPU, and
// mlockall for the process. Each returns a Status; the executive warns and goes on when the system
// does not permit it (no CAP_SYS_NICE, RLIMIT_MEMLOCK), since a desktop or CI host is not a robot.
#pragma once

#include "kernels/base/status.h"

namespace svla::firmware {

// The calling thread to SCHED_FIFO `priority` (1..99), pinned to `cpu` when cpu ≥ 0.
Status make_thread_realtime(int priority, int cpu);
// mlockall(MCL_CURRENT | MCL_FUTURE): no page faults in the control loop once it runs.
Status lock_memory();

}  // namespace svla::firmware
