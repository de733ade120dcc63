// svla executive — svla-run's whole robot side, built from one configuration: the Arm HAL, the
// cameras, the policy backend and worker, the control loop, the observer (console status, trace,
// DDS), and the threads that run them.
//
//   auto ex = Executive::create(config, {});   // everything reserved here
//   ex->boot();                                // HAL up, homing
//   ex->run();                                 // threads until duration_s or request_stop()
//   ex->print_summary(stdout);
//
// Threads (created in run(), none later): control (SCHED_FIFO when permitted, the servo rate),
// policy worker, planner worker (planner.enabled; nice +10), camera, the simulated drives (hal.kind sim), and the observer on the caller's
// thread. Handoffs between them are lock-free (kernels/base/latest_value.h, spsc_ring.h); the control thread
// never waits on another.
//
// In simulated time (ExecutiveOptions::simulated_time, for tests) there are no threads: each
// step_simulated() runs the due camera poll, policy (and planner) iteration and one control cycle, on the
// HAL's SimClock — deterministic, and as fast as the host can compute.
#pragma once

#include <sys/resource.h>

#include <atomic>
#include <cstdio>
#include <functional>
#include <memory>

#include "firmware/arm_hal.h"
#include "firmware/camera_input.h"
#include "firmware/config.h"
#include "firmware/controller.h"
#include "firmware/fault_schedule.h"
#include "firmware/planner_worker.h"
#include "firmware/policy_worker.h"
#include "firmware/telemetry.h"
#include "firmware/trace.h"

namespace svla::firmware {

struct ExecutiveOptions {
    bool simulated_time = false;
    std::int64_t sim_tick_ns = 20'000;
    bool quiet = false;                        // no console lines (the summary is still printed on request)
    bool verbose = false;                      // print every chunk event too
    std::FILE* out = stdout;
    std::unique_ptr<PolicyBackend> backend;    // instead of the configured one (tests)
    std::function<void(const Event&)> on_event; // sees every event the observer drains (tests, tools)
    FaultSchedule fault_schedule;              // simulated HAL only (svla-run --fault-schedule; make soak)
};

class FaultPolicyBackend;

// Makes the configured backend (replay, remote over `dds`, or the local runtime Policy).
Result<std::unique_ptr<PolicyBackend>> make_backend(const ExecutiveConfig& c, PolicyBackendKind kind, hal::dds::Participant* dds);

class Executive {
public:
    static Result<std::unique_ptr<Executive>> create(const ExecutiveConfig& config, ExecutiveOptions options);
    ~Executive();

    Status boot();
    // Simulated time: one control cycle and whatever camera and policy work is due.
    void step_simulated();
    // Real time: runs the threads until duration_s (0: until request_stop()), then brings the arm to
    // rest and disables it (unless in FAULT / ESTOP).
    Status run();
    // From any thread or a signal handler.
    void request_stop() { stop_.store(true, std::memory_order_release); }
    void trigger_estop() { estop_.store(true, std::memory_order_release); }
    // Drains the rings: console, trace, DDS (the observer's work; step_simulated calls it too).
    void observe(std::int64_t now_ns);

    void print_summary(std::FILE* out) const;
    // The final state, and a non-zero exit status for FAULT / ESTOP.
    int exit_code() const;

    const ExecutiveConfig& config() const { return config_; }
    Controller& controller() { return *controller_; }
    PolicyWorker& worker() { return *worker_; }
    // planner.enabled: the planner worker (null otherwise).
    PlannerWorker* planner() { return planner_.get(); }
    ArmHal& hal() { return *hal_; }
    CameraInput* cameras() { return cameras_.get(); }
    svla::LatestValue<ActionChunk>& chunk_inbox() { return chunks_; }
    std::int64_t now_ns() { return hal_->clock().now_ns(); }
    double elapsed_s() { return static_cast<double>(now_ns() - t0_ns_) * 1e-9; }
    const TraceWriter& trace() const { return trace_; }

private:
    Executive(const ExecutiveConfig& config, ExecutiveOptions options);
    void print_event(const Event& e);
    void print_status(const ControlStatus& s);
    // The fault schedule's due steps: inject, clear, report the state (the observer's thread).
    void run_fault_schedule(std::int64_t now_ns);
    Status set_fault(const ScheduledFault& f, bool on);
    // The policy worker's counters as the observer thread may read them (a published copy).
    const PolicyStats& observed_policy_stats();
    void poll_estop_file(std::int64_t now_ns);

    ExecutiveConfig config_;
    ExecutiveOptions options_;
    std::atomic<bool> stop_{false};
    std::atomic<bool> estop_{false};
    EventLog events_;
    std::unique_ptr<hal::dds::Participant> participant_;
    std::unique_ptr<ArmHal> hal_;
    std::unique_ptr<CameraInput> cameras_;
    std::unique_ptr<PolicyBackend> backend_;
    svla::LatestValue<ActionChunk> chunks_;
    svla::LatestValue<RobotSnapshot> robot_;
    svla::LatestValue<ControlStatus> status_;
    SpscRing<TraceRecord> trace_ring_;
    SpscRing<ExecutedRecord> executed_ring_;
    SpscRing<ActionChunk> chunk_ring_;
    std::unique_ptr<Controller> controller_;
    std::unique_ptr<PolicyWorker> worker_;
    std::unique_ptr<ForesightSink> foresight_sink_;  // rt/svla/foresight (planner.enabled with DDS)
    std::unique_ptr<PlannerWorker> planner_;
    std::unique_ptr<Telemetry> telemetry_;
    TraceWriter trace_;
    ControlStatus last_status_;
    ActionChunk chunk_scratch_;
    std::int64_t t0_ns_ = 0;
    std::int64_t next_status_ns_ = 0;
    std::int64_t next_joint_state_ns_ = 0;
    std::int64_t next_estop_poll_ns_ = 0;
    double run_seconds_ = 0;
    struct rusage control_rusage_ {};  // the control thread's, at its end (getrusage RUSAGE_THREAD)
    char realtime_note_[300] = {};
    FaultPolicyBackend* faulty_backend_ = nullptr;  // the wrapper around backend_ when a schedule is set
    Status memory_locked_;  // mlockall(MCL_CURRENT) at create(), before the model (control.realtime)
};

}  // namespace svla::firmware
