// svla executive — real-time settings: SCHED_FIFO at a priority (and an optional CPU) for a thread,
// memory locking, and the policy of when their failure stops svla-run.
//
// Memory is locked in an order that never tries to lock a model: mlockall(MCL_CURRENT) — not
// MCL_FUTURE — once the HAL, cameras, rings and trace buffers are reserved and BEFORE the policy
// backend maps its model image (a multi-GB mapping that RLIMIT_MEMLOCK, or the RAM, would refuse);
// then the control loop's own later pieces by address: the Controller object (lock_range) and the
// control thread's stack (lock_thread_stack). docs/executive.md "Real time" has the reasoning.
#pragma once

#include <cstddef>

#include "firmware/config.h"
#include "kernels/base/status.h"

namespace svla::firmware {

// The calling thread to SCHED_FIFO `priority` (1..99), pinned to `cpu` when cpu ≥ 0.
Status make_thread_realtime(int priority, int cpu);
// Whether a thread may be made SCHED_FIFO `priority` here (tried on a short-lived thread).
Status probe_thread_realtime(int priority, int cpu);
// mlockall(MCL_CURRENT): every page mapped now stays in RAM; later mappings (the model) are not locked.
Status lock_current_memory();
// mlock of [p, p + bytes), page-aligned outward.
Status lock_range(const void* p, std::size_t bytes);
// mlock of the calling thread's stack from `bytes` below the current frame up to its top (faults
// the pages in, so the control loop's deeper calls never page-fault).
Status lock_thread_stack(std::size_t bytes);
inline constexpr std::size_t kControlStackLockBytes = 256 * 1024;

// The start-up decision: ok, or the reason not to start. On the CAN HAL with control.realtime: true,
// a failed memory lock or SCHED_FIFO refuses the start (a control loop that can page-fault or be
// preempted by any thread is not fit to drive a real arm); with control.realtime: best_effort, or on
// the simulated HAL, it is a warning (`warning` gets the text, empty when none).
Status realtime_start_policy(const ExecutiveConfig& c, const Status& memory, const Status& scheduling, char* warning,
                             std::size_t warning_size);

}  // namespace svla::firmware
