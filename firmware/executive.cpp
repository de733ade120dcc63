// svla executive — wiring, threads, observer and summary. See executive.h.
#include "firmware/executive.h"

#include <sys/resource.h>

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>

#include "firmware/local_backend.h"
#include "firmware/realtime.h"
#include "firmware/replay_backend.h"

#ifndef SVLA_NO_DDS
#include "hal/dds/participant.h"
#else
namespace svla::hal::dds {
class Participant {};  // never made without DDS; complete so that unique_ptr can be destroyed
}  // namespace svla::hal::dds
#endif

namespace svla::firmware {
namespace {

// How often the e-stop file is looked at (a stat() call).
constexpr std::int64_t kEstopPollNs = 10'000'000;

void sleep_ms(double ms) { std::this_thread::sleep_for(std::chrono::microseconds(static_cast<long>(ms * 1000))); }

}  // namespace

// The fault schedule's policy faults (simulation only): wraps the configured backend; a late step
// takes late_ms longer (its chunk then arrives stale and is refused), a dead one answers nothing.
class FaultPolicyBackend final : public PolicyBackend {
public:
    explicit FaultPolicyBackend(std::unique_ptr<PolicyBackend> inner) : inner_(std::move(inner)) {}
    const char* name() const override { return inner_->name(); }
    int chunk_steps() const override { return inner_->chunk_steps(); }
    bool needs_frames() const override { return inner_->needs_frames(); }
    const char* instruction() const override { return inner_->instruction(); }
    int reference_execute_actions() const override { return inner_->reference_execute_actions(); }
    Status step(const Observation& obs, ActionChunk* out) override {
        if (dead_.load(std::memory_order_acquire))
            return Error(ErrorCode::kTimeout, "no reply: the policy is dead (fault schedule: policy_dead)");
        const double late = late_ms_.load(std::memory_order_acquire);
        if (late > 0) sleep_ms(late);
        return inner_->step(obs, out);
    }
    void set_late_ms(double ms) { late_ms_.store(ms, std::memory_order_release); }
    void set_dead(bool on) { dead_.store(on, std::memory_order_release); }

private:
    std::unique_ptr<PolicyBackend> inner_;
    std::atomic<double> late_ms_{0};
    std::atomic<bool> dead_{false};
};

Result<std::unique_ptr<PolicyBackend>> make_backend(const ExecutiveConfig& c, PolicyBackendKind kind, hal::dds::Participant* dds) {
    switch (kind) {
        case PolicyBackendKind::kReplay: {
            SVLA_ASSIGN_OR_RETURN(auto b, ReplayBackend::open(c.replay_episodes, c.replay_episode, c.replay_chunk_steps, c.chunk_execute));
            return std::unique_ptr<PolicyBackend>(std::move(b));
        }
        case PolicyBackendKind::kRemote:
#ifndef SVLA_NO_DDS
            if (!dds) return Error(ErrorCode::kInvalidArgument, "policy.backend remote needs dds.enabled: true");
            return create_remote_backend(c, *dds);
#else
            (void)dds;
            return Error(ErrorCode::kUnsupported, "policy.backend remote: this svla-run was built without DDS (SVLA_DDS=0)");
#endif
        case PolicyBackendKind::kLocal: {
            ActionConvention ignored;
            return create_local_backend(c, &ignored);
        }
    }
    return Error(ErrorCode::kInternal, "unknown backend");
}

Executive::Executive(const ExecutiveConfig& config, ExecutiveOptions options)
    : config_(config),
      options_(std::move(options)),
      trace_ring_(static_cast<std::size_t>(config.trace_capacity)),
      executed_ring_(1024),
      chunk_ring_(16) {}

Executive::~Executive() {
    if (hal_) hal_->stop();
}

Result<std::unique_ptr<Executive>> Executive::create(const ExecutiveConfig& config, ExecutiveOptions options) {
    std::unique_ptr<Executive> ex(new Executive(config, std::move(options)));
    const ExecutiveConfig& c = ex->config_;
    // Checked before anything is opened: a CAN HAL never sees an injected fault.
    if (!ex->options_.fault_schedule.empty() && c.hal != HalKind::kSim)
        return Error(ErrorCode::kInvalidArgument, "--fault-schedule: faults are injected only into the simulated HAL (hal.kind sim); "
                                                  "on a CAN HAL the only faults are the real ones");
    hal::dds::Participant* dds = nullptr;
#ifndef SVLA_NO_DDS
    if (c.dds) {
        SVLA_ASSIGN_OR_RETURN(ex->participant_, create_participant(c, "svla-run"));
        dds = ex->participant_.get();
    }
#else
    if (c.dds) return Error(ErrorCode::kUnsupported, "dds.enabled: this svla-run was built without DDS (SVLA_DDS=0)");
#endif
    SVLA_ASSIGN_OR_RETURN(ex->hal_, ArmHal::create(c, ex->options_.simulated_time, ex->options_.sim_tick_ns));
    if (!c.cameras.empty()) {
        SVLA_ASSIGN_OR_RETURN(ex->cameras_, CameraInput::create(c, dds));
    }
    if (c.realtime && !ex->options_.simulated_time) {
        // Lock what is mapped now — HAL, cameras, rings, trace buffers — BEFORE the backend maps the
        // model: MCL_CURRENT only, so a multi-GB model image is never locked (realtime.h).
        ex->memory_locked_ = lock_current_memory();
        const Status scheduling = probe_thread_realtime(c.realtime_priority, c.control_cpu);
        SVLA_TRY(realtime_start_policy(c, ex->memory_locked_, scheduling, ex->realtime_note_, sizeof ex->realtime_note_));
    }
    if (ex->options_.backend) {
        ex->backend_ = std::move(ex->options_.backend);
    } else if (c.backend == PolicyBackendKind::kLocal) {
        // The model image may say how its actions are meant (action.convention: from_model).
        SVLA_ASSIGN_OR_RETURN(ex->backend_, create_local_backend(c, &ex->config_.convention));
    } else {
        if (c.convention_from_model)
            return Error::make(ErrorCode::kInvalidArgument, "action.convention from_model needs policy.backend local; set bridge or libero");
        SVLA_ASSIGN_OR_RETURN(ex->backend_, make_backend(c, c.backend, dds));
    }
    // The reference's count of actions per chunk, unless the configuration gives one.
    if (!c.chunk_execute_given && ex->backend_->reference_execute_actions() > 0)
        ex->config_.chunk_execute = ex->backend_->reference_execute_actions();
    if (!ex->options_.fault_schedule.empty()) {
        for (const ScheduledFault& f : ex->options_.fault_schedule)
            if (f.kind == FaultKind::kFramesCorrupt && !ex->cameras_)
                return Error(ErrorCode::kInvalidArgument, "--fault-schedule: frames_corrupt needs a camera (cameras: is empty)");
        auto wrapper = std::make_unique<FaultPolicyBackend>(std::move(ex->backend_));
        ex->faulty_backend_ = wrapper.get();
        ex->backend_ = std::move(wrapper);
    }
    ControllerIo io;
    io.chunks = &ex->chunks_;
    io.robot = &ex->robot_;
    io.status = &ex->status_;
    io.trace = &ex->trace_ring_;
    io.executed = &ex->executed_ring_;
    io.estop = &ex->estop_;
    ex->controller_ = std::make_unique<Controller>(c, ex->hal_->arm(), ex->hal_->clock(), ex->events_, io);
    if (c.realtime && !ex->options_.simulated_time && ex->memory_locked_.ok()) {
        // Made after the model: locked by address (the control loop touches it every cycle).
        Status m = lock_range(ex->controller_.get(), sizeof(Controller));
        if (!m.ok()) SVLA_TRY(realtime_start_policy(c, m, Status(), ex->realtime_note_, sizeof ex->realtime_note_));
    }
    ex->worker_ = std::make_unique<PolicyWorker>(c, *ex->backend_, ex->events_, ex->cameras_ ? &ex->cameras_->frames() : nullptr,
                                                 ex->robot_, ex->chunks_, &ex->chunk_ring_);
    if (ex->cameras_ && ex->cameras_->steps_frames()) ex->worker_->set_frame_requester(ex->cameras_.get());
#ifndef SVLA_NO_DDS
    if (dds) {
        SVLA_ASSIGN_OR_RETURN(ex->telemetry_, create_dds_telemetry(c, *dds, &ex->estop_));
        if (c.planner) {
            SVLA_ASSIGN_OR_RETURN(ex->foresight_sink_, create_dds_foresight_sink(*dds));
        }
    }
#endif
    if (c.planner) {
        SVLA_ASSIGN_OR_RETURN(ex->planner_, PlannerWorker::create(ex->config_, ex->events_,
                                                                  ex->cameras_ ? ex->cameras_->planner_frames() : nullptr,
                                                                  ex->foresight_sink_.get()));
    }
    return ex;
}

Status Executive::boot() {
    t0_ns_ = now_ns();
    if (!config_.trace_path.empty()) SVLA_TRY(trace_.open(config_.trace_path, config_, t0_ns_));
    std::FILE* out = options_.out;
    if (!options_.quiet) {
        std::fprintf(out, "svla-run: %s; robot %s limits\n", config_.source.c_str(), hal::arm::robot_model_name(config_.robot_model));
        std::fprintf(out, "  hal      %s\n", hal_->description());
        std::fprintf(out, "  policy   %s backend, K = %d, executing k = %d per chunk, %s stepping, action period %.0f ms, a step every >= %.0f ms\n",
                     backend_->name(), backend_->chunk_steps(), config_.chunk_execute,
                     config_.stepping_sync ? "sync (observe, step, execute k, observe)" : "async (pipelined; not the reference's)",
                     config_.action_period_ms,
                     worker_->step_period_ns() * 1e-6);
        if (*backend_->instruction()) std::fprintf(out, "  task     \"%s\"\n", backend_->instruction());
        if (planner_)
            std::fprintf(out, "  planner  %s%s\n", planner_->description(), foresight_sink_ ? "; on rt/svla/foresight" : "");
        for (int i = 0; cameras_ && i < cameras_->views(); ++i) {
            const CameraConfig& cam = config_.cameras[i];
            std::fprintf(out, "  camera   %s: %s %s%s\n", cam.name,
                         cam.kind == CameraKind::kDds ? "DDS topic" : cam.kind == CameraKind::kDirectory ? "directory" : "files",
                         cam.kind == CameraKind::kDds ? cam.topic.c_str() : cam.kind == CameraKind::kDirectory ? cam.path.c_str() : "(list)",
                         cam.kind == CameraKind::kDds ? "" : cam.loop ? " (looped)" : "");
        }
        std::fprintf(out, "  action   convention %s; at most %.3f m and %.2f rad per action; workspace x %.2f..%.2f y %.2f..%.2f z %.2f..%.2f m\n",
                     config_.convention.name, config_.max_translation_per_action, config_.max_rotation_per_action, config_.workspace_min[0],
                     config_.workspace_max[0], config_.workspace_min[1], config_.workspace_max[1], config_.workspace_min[2],
                     config_.workspace_max[2]);
        std::fprintf(out, "  watchdog chunk: finish then hold; feedback %.0f ms: quick stop; chunk max age %.0f ms%s\n",
                     config_.feedback_timeout_ms, config_.chunk_max_age_ms, config_.dds ? "; DDS on" : "");
        std::fflush(out);
    }
    Status s = controller_->boot();
    observe(now_ns());
    return s;
}

void Executive::step_simulated() {
    const std::int64_t now = now_ns();
    poll_estop_file(now);
    if (cameras_) cameras_->poll(now);
    worker_->poll(now);
    if (planner_) planner_->poll(now);
    controller_->cycle();
    observe(now_ns());
}

void Executive::print_event(const Event& e) {
    if (options_.quiet) return;
    if (e.kind == EventKind::kChunkAccepted && !options_.verbose) return;
    const double t = static_cast<double>(e.t_ns - t0_ns_) * 1e-9;
    if (e.kind == EventKind::kTransition) {
        std::fprintf(options_.out, "[%8.3f s] %s -> %s: %s\n", t, exec_state_name(e.from), exec_state_name(e.to), e.text);
    } else {
        std::fprintf(options_.out, "[%8.3f s] %s: %s\n", t, event_kind_name(e.kind), e.text);
    }
}

void Executive::print_status(const ControlStatus& s) {
    if (options_.quiet) return;
    double err = 0;
    for (int j = 0; j < 7; ++j) err = std::max(err, std::abs(s.arm.robot.q[j] - s.arm.q_followed[j]));
    const double since_chunk = s.last_chunk_ns ? (s.t_ns - s.last_chunk_ns) * 1e-6 : -1;
    const PolicyStats& p = observed_policy_stats();
    std::fprintf(options_.out,
                 "[%8.3f s] %-7s cycles %llu  jitter max %.0f us  misses %llu  chunks %llu in / %llu run / %llu refused  "
                 "policy %llu steps p50 %.1f ms%s  ee (%.3f %.3f %.3f)  grip %.3f  track err %.2f mrad  HAL %s\n",
                 static_cast<double>(s.t_ns - t0_ns_) * 1e-9, exec_state_name(s.state), (unsigned long long)s.cycles,
                 s.jitter_max_us_window, (unsigned long long)s.deadline_misses, (unsigned long long)s.chunks_received,
                 (unsigned long long)s.chunks_executed, (unsigned long long)s.chunks_refused, (unsigned long long)p.steps,
                 p.total_ms.percentile(0.5), since_chunk > 2000 ? "  (no chunk for >2 s)" : "", s.ee_cmd[0], s.ee_cmd[1], s.ee_cmd[2],
                 s.arm.gripper.width, err * 1e3, hal::arm::robot_mode_name(s.arm.robot_mode));
    std::fflush(options_.out);
}

Status Executive::set_fault(const ScheduledFault& f, bool on) {
    hal::sim::FaultInjector& inject = *hal_->faults();
    const auto node = static_cast<std::uint8_t>(f.node);
    switch (f.kind) {
        case FaultKind::kPolicyLate:
            faulty_backend_->set_late_ms(!on ? 0 : f.late_ms > 0 ? f.late_ms : config_.chunk_max_age_ms + 500);
            return Status();
        case FaultKind::kPolicyDead: faulty_backend_->set_dead(on); return Status();
        case FaultKind::kFramesCorrupt: cameras_->set_corrupt_frames(on); return Status();
        case FaultKind::kHeartbeatLoss: return inject.heartbeat_loss(node, on);
        case FaultKind::kEmcy: return on ? inject.emergency(node, f.emcy_code) : Status();
        case FaultKind::kStopInput: return inject.stop_input(node, on);
        case FaultKind::kUndervoltage: return inject.undervoltage(node, on);
        case FaultKind::kBusOff: return on ? inject.bus_off(hal_->master_endpoint()) : inject.restart(hal_->master_endpoint());
        case FaultKind::kEstop:
            if (on) trigger_estop();
            return Status();
    }
    return Status();
}

void Executive::run_fault_schedule(std::int64_t now) {
    const double t = static_cast<double>(now - t0_ns_) * 1e-9;
    auto& schedule = options_.fault_schedule;
    for (std::size_t i = 0; i < schedule.size(); ++i) {
        ScheduledFault& f = schedule[i];
        const char* kind = fault_kind_name(f.kind);
        // The state is the control thread's published copy (this is the observer's thread), read
        // before the fault goes in: the control thread may react to it within one cycle, before this
        // line's report, and "injected in FAULT" would then blame the fault on itself.
        if (!f.injected && t >= f.at_s) {
            f.injected = true;
            const ExecState before = controller_->progress().state;
            Status s = set_fault(f, true);
            events_.post(EventLog::kMain, EventKind::kInfo, now, 0, "fault %zu %s: injected for %.1f s in %s%s%s", i, kind, f.duration_s,
                         exec_state_name(before), s.ok() ? "" : "; not injected: ", s.ok() ? "" : s.message());
        }
        if (f.injected && !f.cleared && t >= f.at_s + f.duration_s) {
            f.cleared = true;
            const ExecState before = controller_->progress().state;
            Status s = set_fault(f, false);
            events_.post(EventLog::kMain, EventKind::kInfo, now, 0, "fault %zu %s: cleared in %s%s%s", i, kind, exec_state_name(before),
                         s.ok() ? "" : "; not cleared: ", s.ok() ? "" : s.message());
        }
        if (f.cleared && !f.reported && t >= f.at_s + f.duration_s + f.settle_s) {
            f.reported = true;
            events_.post(EventLog::kMain, EventKind::kInfo, now, 0, "fault %zu %s: ended in %s", i, kind,
                         exec_state_name(controller_->progress().state));
        }
    }
}

const PolicyStats& Executive::observed_policy_stats() {
    (void)worker_->shared_stats().take();  // the newest copy, if the worker published one
    return worker_->shared_stats().front();
}

void Executive::observe(std::int64_t now) {
    if (!options_.fault_schedule.empty() && t0_ns_ != 0) run_fault_schedule(now);
    Event e;
    while (events_.pop(&e)) {
        print_event(e);
        if (options_.on_event) options_.on_event(e);
        trace_.event(e, controller_->progress().state);
    }
    TraceRecord r;
    while (trace_ring_.pop(&r)) trace_.sample(r);
    ExecutedRecord x;
    while (executed_ring_.pop(&x)) {
        trace_.executed(x);
        if (telemetry_) telemetry_->executed(x);
    }
    while (chunk_ring_.pop(&chunk_scratch_))
        if (telemetry_) telemetry_->chunk(chunk_scratch_);
    if (const ControlStatus* s = status_.take()) {
        last_status_ = *s;
        if (telemetry_ && now >= next_joint_state_ns_) {
            next_joint_state_ns_ = now + static_cast<std::int64_t>(1e9 / config_.joint_state_rate_hz);
            telemetry_->joint_state(s->arm, now);
        }
    }
    if (now >= next_status_ns_) {
        const bool first = next_status_ns_ == 0;
        next_status_ns_ = now + static_cast<std::int64_t>(config_.status_period_s * 1e9);
        if (!first && last_status_.cycles > 0) {
            print_status(last_status_);
            if (telemetry_)
                telemetry_->status(last_status_, observed_policy_stats().last_error, observed_policy_stats().total_ms.percentile(0.5),
                                   last_status_.jitter_max_us_window);
        }
        trace_.flush();
    }
}

// The e-stop file is polled on its own path (its own thread in real time, before the control cycle
// in simulated time), never behind the observer's trace and console I/O: a slow disk or a blocked
// terminal must not delay an e-stop.
void Executive::poll_estop_file(std::int64_t now) {
    if (config_.estop_file.empty() || now < next_estop_poll_ns_) return;
    next_estop_poll_ns_ = now + kEstopPollNs;
    struct stat st;
    if (::stat(config_.estop_file.c_str(), &st) == 0) estop_.store(true, std::memory_order_release);
}

Status Executive::run() {
    std::FILE* out = options_.out;
    const bool rt = config_.realtime;
    std::atomic<bool> threads_stop{false};
    std::atomic<bool> control_done{false};
    Status control_rt, control_refused;
    std::atomic<bool> control_rt_known{false};  // control_rt is written (release) before it is read
    std::thread control([&] {
        if (rt) {
            control_rt = make_thread_realtime(config_.realtime_priority, config_.control_cpu);
            if (control_rt.ok() && memory_locked_.ok()) control_rt = lock_thread_stack(kControlStackLockBytes);
            char ignored[8];
            control_refused = realtime_start_policy(config_, Status(), control_rt, ignored, sizeof ignored);
        }
        control_rt_known.store(true, std::memory_order_release);
        if (!control_refused.ok()) {
            control_done.store(true, std::memory_order_release);
            return;  // run() disables the drives and returns the reason
        }
        bool stopping = false;
        const std::int64_t period = controller_->period_ns();
        std::int64_t stop_deadline = 0;
        while (!threads_stop.load(std::memory_order_acquire)) {
            if (!stopping && stop_.load(std::memory_order_acquire)) {
                stopping = true;
                controller_->request_stop();
                stop_deadline = now_ns() + 5'000'000'000LL + 2 * config_.chunk_execute * static_cast<std::int64_t>(config_.action_period_ms * 1e6);
            }
            controller_->cycle();
            if (stopping && (controller_->quiescent() || now_ns() > stop_deadline)) break;
        }
        (void)period;
        (void)getrusage(RUSAGE_THREAD, &control_rusage_);  // for the summary: faults and preemptions of this thread
        control_done.store(true, std::memory_order_release);
    });
    std::thread camera;
    if (cameras_) {
        camera = std::thread([&] {
            while (!threads_stop.load(std::memory_order_acquire)) {
                cameras_->poll(now_ns());
                sleep_ms(2);
            }
        });
    }
    std::thread estop;
    if (!config_.estop_file.empty()) {
        estop = std::thread([&] {
            while (!threads_stop.load(std::memory_order_acquire)) {
                poll_estop_file(now_ns());
                sleep_ms(kEstopPollNs * 1e-6 / 2);
            }
        });
    }
    std::thread worker([&] {
        while (!threads_stop.load(std::memory_order_acquire)) {
            if (!worker_->poll(now_ns())) sleep_ms(1);
        }
    });
    std::thread planner;
    if (planner_) {
        planner = std::thread([&] {
            lower_planner_thread_priority(config_.control_cpu);
            while (!threads_stop.load(std::memory_order_acquire)) {
                if (!planner_->poll(now_ns())) sleep_ms(10);
            }
        });
    }
    const std::int64_t start = now_ns();
    bool reported_rt = false;
    while (!control_done.load(std::memory_order_acquire)) {
        const std::int64_t now = now_ns();
        if (config_.duration_s > 0 && now - start > static_cast<std::int64_t>(config_.duration_s * 1e9)) request_stop();
        observe(now);
        if (!reported_rt && rt && control_rt_known.load(std::memory_order_acquire)) {
            reported_rt = true;
            if (!control_rt.ok() && !options_.quiet) std::fprintf(out, "svla-run: warning: control thread not real-time: %s\n", control_rt.message());
            if (*realtime_note_ && !options_.quiet) std::fprintf(out, "svla-run: %s\n", realtime_note_);
        }
        sleep_ms(10);
    }
    threads_stop.store(true, std::memory_order_release);
    control.join();
    worker.join();
    if (planner.joinable()) planner.join();
    if (camera.joinable()) camera.join();
    if (estop.joinable()) estop.join();
    run_seconds_ = static_cast<double>(now_ns() - start) * 1e-9;
    // Bring the drives down cleanly when nothing went wrong.
    const ExecState s = controller_->state();
    if (s != ExecState::kFault && s != ExecState::kEstop) {
        Status d = hal_->arm().disable();
        if (!d.ok() && !options_.quiet) std::fprintf(out, "svla-run: disable: %s\n", d.message());
    }
    observe(now_ns());
    trace_.flush();
    if (rt && !control_rt.ok()) std::snprintf(realtime_note_, sizeof realtime_note_, "control thread not real-time: %s", control_rt.message());
    return control_refused;
}

int Executive::exit_code() const {
    const ExecState s = controller_->state();
    return s == ExecState::kFault ? 3 : s == ExecState::kEstop ? 4 : 0;
}

void Executive::print_summary(std::FILE* out) const {
    const ControlStats& cs = controller_->stats();
    const PolicyStats& ps = worker_->stats();
    const SafetyStats& ss = controller_->filter().stats();
    const AdapterStats& as = controller_->adapter().stats();
    const double seconds = run_seconds_ > 0 ? run_seconds_ : static_cast<double>(cs.cycles) / config_.control_rate_hz;
    std::fprintf(out, "\n== svla-run summary: %.1f s, %s, policy %s ==\n", seconds, hal_->simulated() ? "simulated HAL" : "CAN HAL",
                 backend_->name());
    std::fprintf(out, "control    %llu cycles at %.0f Hz; period jitter p50 %.1f us, p99 %.1f us, p99.9 %.1f us, max %.1f us; "
                      "%llu deadline misses (a cycle >= half a period late)\n",
                 (unsigned long long)cs.cycles, config_.control_rate_hz, cs.jitter_us.percentile(0.5), cs.jitter_us.percentile(0.99),
                 cs.jitter_us.percentile(0.999), cs.jitter_us.max(), (unsigned long long)cs.deadline_misses);
    if (cs.jitter_max_at_ns > 0 && !options_.simulated_time)
        std::fprintf(out, "           worst cycle at t = %.3f s; control thread: %ld minor / %ld major page faults, %ld voluntary / %ld involuntary "
                          "context switches\n",
                     (cs.jitter_max_at_ns - t0_ns_) * 1e-9, control_rusage_.ru_minflt, control_rusage_.ru_majflt, control_rusage_.ru_nvcsw,
                     control_rusage_.ru_nivcsw);
    std::fprintf(out, "           work per cycle (after the HAL's feedback) p50 %.1f us, p99 %.1f us, max %.1f us%s%s\n",
                 cs.work_us.percentile(0.5), cs.work_us.percentile(0.99), cs.work_us.max(), *realtime_note_ ? "; " : "", realtime_note_);
    std::fprintf(out, "policy     %llu steps, %llu failed (%llu late), %llu frame sets refused; latency p50 %.2f ms, p99 %.2f ms, max %.2f ms\n",
                 (unsigned long long)ps.steps, (unsigned long long)ps.failures, (unsigned long long)ps.timeouts,
                 (unsigned long long)ps.frame_errors, ps.total_ms.percentile(0.5), ps.total_ms.percentile(0.99), ps.total_ms.max());
    for (int i = 0; i < ps.n_stages; ++i)
        std::fprintf(out, "           stage %-12s p50 %8.3f ms  p99 %8.3f ms  max %8.3f ms\n", stage_name(ps.stages[i]), ps.stage_ms[i].percentile(0.5),
                     ps.stage_ms[i].percentile(0.99), ps.stage_ms[i].max());
    if (planner_) {
        const PlannerStats& pl = planner_->stats();
        std::fprintf(out, "planner    %llu plans, %llu failed, %llu frames foreseen (%dx%d, last JPEG %zu bytes%s%s); plan p50 %.0f ms, "
                          "max %.0f ms; VQ decode p50 %.0f ms; frame set to last frame p50 %.0f ms\n",
                     (unsigned long long)pl.plans, (unsigned long long)pl.failures, (unsigned long long)pl.frames, planner_->image_width(),
                     planner_->image_height(), pl.last_jpeg_bytes, foresight_sink_ ? ", on rt/svla/foresight" : "",
                     config_.planner_save_dir.empty() ? "" : (", in " + config_.planner_save_dir).c_str(), pl.plan_ms.percentile(0.5),
                     pl.plan_ms.max(), pl.decode_ms.percentile(0.5), pl.total_ms.percentile(0.5));
        std::fprintf(out, "           page faults in plans: %lld minor (%lld in the first), %lld major; plans at", (long long)pl.minor_faults,
                     (long long)pl.first_plan_minor_faults, (long long)pl.major_faults);
        for (int i = 0; i < PlannerStats::kPlansTimed && pl.plan_end_ns[i] > 0; ++i)
            std::fprintf(out, " %.2f-%.2f s", (pl.plan_start_ns[i] - t0_ns_) * 1e-9, (pl.plan_end_ns[i] - t0_ns_) * 1e-9);
        std::fprintf(out, "\n");
        if (*pl.last_error) std::fprintf(out, "planner log last error: %s\n", pl.last_error);
    }
    std::fprintf(out, "chunks     %llu received, %llu executed, %llu superseded, %llu refused (%llu non-finite, %llu stale, %llu out of order, "
                      "%llu future, %llu shape, %llu IK, %llu fallback, %llu after the stop); %llu actions executed, %llu IK failures, %llu holds for want of a chunk\n",
                 (unsigned long long)cs.chunks_received, (unsigned long long)cs.chunks_executed, (unsigned long long)cs.chunks_superseded,
                 (unsigned long long)cs.refused(), (unsigned long long)cs.refused_nonfinite, (unsigned long long)cs.refused_stale,
                 (unsigned long long)cs.refused_order, (unsigned long long)cs.refused_future, (unsigned long long)cs.refused_shape,
                 (unsigned long long)cs.refused_ik, (unsigned long long)cs.refused_fallback,
                 (unsigned long long)cs.refused_stopping, (unsigned long long)cs.actions_executed, (unsigned long long)cs.ik_failures,
                 (unsigned long long)cs.holds);
    std::fprintf(out, "fallbacks  %llu chunks from the reference decode's fallback: %llu refused, %llu executed "
                      "(policy.on_fallback_chunk %s)\n",
                 (unsigned long long)(cs.refused_fallback + cs.fallback_executed), (unsigned long long)cs.refused_fallback,
                 (unsigned long long)cs.fallback_executed, config_.execute_fallback_chunks ? "execute" : "hold");
    std::fprintf(out, "safety     clamps: %lld translation, %lld rotation, %lld workspace (target), %lld joint targets, %lld workspace brakes, "
                      "%lld gripper; %lld commands sent, %lld refused by the arm, %lld violations, %lld quick stops\n",
                 (long long)as.clamped_translation, (long long)as.clamped_rotation, (long long)as.clamped_workspace, (long long)ss.clamped_targets,
                 (long long)ss.workspace_brakes, (long long)(ss.gripper_clamps + as.clamped_gripper), (long long)ss.commands, (long long)ss.arm_refusals,
                 (long long)ss.violations, (long long)ss.quick_stops);
    const ExecState st = controller_->state();
    if (st == ExecState::kFault || st == ExecState::kEstop) {
        std::fprintf(out, "faults     %s: %s; %llu HAL errors\n", exec_state_name(st), cs.fault, (unsigned long long)cs.hal_errors);
    } else {
        std::fprintf(out, "faults     none; %llu HAL errors; final state %s\n", (unsigned long long)cs.hal_errors, exec_state_name(st));
    }
    if (*ps.last_error) std::fprintf(out, "policy log last error: %s\n", ps.last_error);
    if (trace_.is_open()) std::fprintf(out, "trace      %s (%llu rows)\n", trace_.path().c_str(), (unsigned long long)trace_.rows());
    if (events_.dropped()) std::fprintf(out, "note       %llu events dropped (log ring full)\n", (unsigned long long)events_.dropped());
    if (trace_ring_.dropped()) std::fprintf(out, "note       %llu trace rows dropped (ring full)\n", (unsigned long long)trace_ring_.dropped());
}

}  // namespace svla::firmware
