// svla executive — the control loop. See controller.h.
#include "firmware/controller.h"

#include <cmath>
#include <cstdarg>
#include <cstdio>

namespace svla::firmware {
namespace {

using hal::arm::JointVector;
using hal::arm::kNumJoints;

WorkspaceBox box_of(const ExecutiveConfig& c) {
    WorkspaceBox b;
    b.min = Eigen::Vector3d(c.workspace_min[0], c.workspace_min[1], c.workspace_min[2]);
    b.max = Eigen::Vector3d(c.workspace_max[0], c.workspace_max[1], c.workspace_max[2]);
    return b;
}

void to_floats(const JointVector& q, float (&out)[7]) {
    for (std::size_t j = 0; j < kNumJoints; ++j) out[j] = static_cast<float>(q[j]);
}

// A chunk whose observation is this much "in the future" of our clock is refused (clocks disagree).
constexpr std::int64_t kFutureToleranceNs = 5'000'000;

}  // namespace

Controller::Controller(const ExecutiveConfig& config, hal::arm::Arm& arm, hal::can::Clock& clock, EventLog& log, ControllerIo io)
    : config_(config),
      arm_(arm),
      clock_(clock),
      log_(log),
      io_(io),
      machine_(log),
      adapter_(config.convention, box_of(config), config.max_translation_per_action, config.max_rotation_per_action,
               hal::arm::kHandMaxWidth),
      filter_(arm, config.robot_model, 1.0 / config.control_rate_hz, box_of(config), hal::arm::kHandMaxWidth, config.gripper_speed),
      period_ns_(static_cast<std::int64_t>(std::llround(1e9 / config.control_rate_hz))),
      action_period_ns_(static_cast<std::int64_t>(std::llround(config.action_period_ms * 1e6))),
      execute_(std::min(config.chunk_execute, kMaxExecute)) {
    // Streaming targets stay close to the seed: a bounded solve keeps the cycle's worst case short.
    ik_options_.max_iterations = 50;
}

void Controller::fault(ExecState to, std::int64_t now, Stop stop, const char* fmt, ...) {
    const ExecState s = machine_.state();
    const bool stopped = s == ExecState::kFault || s == ExecState::kEstop;
    if (stopped && braking_ && stop == Stop::kQuickStop) {
        braking_ = false;  // the drives stopped following while braking: their own ramp now
        (void)filter_.quick_stop();
    }
    if (stopped) {
        if (to != ExecState::kEstop || s == ExecState::kEstop) return;
    }
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(stats_.fault, sizeof stats_.fault, fmt, ap);
    va_end(ap);
    has_pending_ = false;
    const bool drives_follow = hal_ok_ && arm_state_.robot_mode == hal::arm::RobotMode::kMove && filter_.started();
    if (stopped) {
        // Already stopping (FAULT → ESTOP): a braking run goes on; a quick stop is repeated.
        if (!braking_) (void)filter_.quick_stop();
    } else if (stop == Stop::kBrake && drives_follow && !filter_.at_rest()) {
        braking_ = true;
        braking_deadline_ns_ = now + static_cast<std::int64_t>(kMaxBrakeSeconds * 1e9);
    } else {
        (void)filter_.quick_stop();
    }
    machine_.transition(to, now, "%s", stats_.fault);
}

// One cycle of a FAULT / ESTOP braking stop: the filter's braking step (each is the next state of a
// braking run the filter already proved inside the limits and the box), then, at rest, the drives'
// quick stop. If the drives stop following, or rest is not reached in the brake bound, quick stop.
Status Controller::continue_braking(std::int64_t now) {
    if (!hal_ok_ || arm_state_.robot_mode != hal::arm::RobotMode::kMove || now > braking_deadline_ns_) {
        if (now > braking_deadline_ns_) ++stats_.braking_overruns;
        braking_ = false;
        return filter_.quick_stop();
    }
    Status s = filter_.hold();
    if (!s.ok() || filter_.at_rest()) {
        braking_ = false;
        if (s.ok()) ++stats_.braking_stops;
        (void)filter_.quick_stop();
    }
    return s;
}

Status Controller::boot() {
    const std::int64_t t0 = clock_.now_ns();
    Status s = arm_.bring_up();
    if (s.ok()) s = arm_.enable();
    if (s.ok()) {
        for (int k = 0; k < 3 && s.ok(); ++k) s = arm_.cycle();  // fresh feedback of the enabled drives
    }
    if (s.ok()) {
        arm_.read_state(arm_state_);
        s = filter_.start(arm_state_.robot.q);
    }
    const std::int64_t now = clock_.now_ns();
    if (!s.ok()) {
        fault(ExecState::kFault, now, Stop::kQuickStop, "boot: %s", s.message());
        publish_progress();
        return s;
    }
    last_cycle_ns_ = now;
    if (config_.home_on_start) {
        double distance = 0;
        for (std::size_t j = 0; j < kNumJoints; ++j) distance = std::max(distance, std::abs(config_.home[j] - arm_state_.robot.q[j]));
        plan_ = Plan();
        plan_.n = 1;
        plan_.planned = 1;
        plan_.q_from = arm_state_.robot.q;
        plan_.points[0].q = config_.home;
        plan_.segment_start_ns = now;
        plan_.duration_ns = static_cast<std::int64_t>(distance / config_.homing_speed * 1e9);
        homing_deadline_ns_ = now + plan_.duration_ns + 10'000'000'000LL;
        machine_.transition(ExecState::kHoming, now, "HAL up in %.0f ms; homing %.3f rad in %.2f s", (now - t0) * 1e-6, distance,
                            plan_.duration_ns * 1e-9);
    } else {
        machine_.transition(ExecState::kReady, now, "HAL up in %.0f ms; holding where the arm stands", (now - t0) * 1e-6);
    }
    publish_progress();
    return Status();
}

bool Controller::quiescent() const {
    const ExecState s = machine_.state();
    if (s == ExecState::kFault || s == ExecState::kEstop) return !braking_;
    if (s == ExecState::kBoot) return true;
    return (s == ExecState::kHold || s == ExecState::kReady) && filter_.settled();
}

void Controller::settle(std::uint64_t chunk_id, std::int64_t now) {
    if (chunk_id > settled_chunk_id_) settled_chunk_id_ = chunk_id;
    settled_ns_ = now;
}

void Controller::refuse(std::uint64_t* counter, std::int64_t now, std::uint64_t chunk_id, const char* fmt, ...) {
    settle(chunk_id, now);  // a refused chunk is done with: a sync policy worker observes again
    ++*counter;
    Event e;
    e.t_ns = now;
    e.kind = EventKind::kChunkRefused;
    e.chunk_id = chunk_id;
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(e.text, sizeof e.text, fmt, ap);
    va_end(ap);
    log_.post(EventLog::kControl, e);
}

void Controller::receive(const ActionChunk& c, std::int64_t now) {
    ++stats_.chunks_received;
    if (stopping_) return refuse(&stats_.refused_stopping, now, c.chunk_id, "chunk %llu: shutting down", (unsigned long long)c.chunk_id);
    if (c.steps < 1 || c.steps > kMaxChunkSteps)
        return refuse(&stats_.refused_shape, now, c.chunk_id, "chunk %llu: %d steps (1..%d)", (unsigned long long)c.chunk_id, c.steps,
                      kMaxChunkSteps);
    for (int s = 0; s < c.steps; ++s)
        for (int d = 0; d < kActionDims; ++d)
            if (!std::isfinite(c.actions[s][d]))
                return refuse(&stats_.refused_nonfinite, now, c.chunk_id, "chunk %llu: step %d dim %d is %g", (unsigned long long)c.chunk_id,
                              s, d, static_cast<double>(c.actions[s][d]));
    if (c.fallback) {
        // The reference decode fell back (no eoa, undecodable FAST, …): the chunk is what StructVLA
        // would have executed, but not a well-formed generation. The executive's choice.
        if (!config_.execute_fallback_chunks)
            return refuse(&stats_.refused_fallback, now, c.chunk_id, "chunk %llu: the policy's decode fell back (%s); "
                          "policy.on_fallback_chunk hold", (unsigned long long)c.chunk_id, c.fallback_reason);
        ++stats_.fallback_executed;
    }
    if (c.chunk_id <= last_chunk_id_)
        return refuse(&stats_.refused_order, now, c.chunk_id, "chunk %llu: not newer than chunk %llu", (unsigned long long)c.chunk_id,
                      (unsigned long long)last_chunk_id_);
    const std::int64_t age = now - c.observation_ns;
    if (age > static_cast<std::int64_t>(config_.chunk_max_age_ms * 1e6))
        return refuse(&stats_.refused_stale, now, c.chunk_id, "chunk %llu: its observation is %.0f ms old (limit %.0f ms)",
                      (unsigned long long)c.chunk_id, age * 1e-6, config_.chunk_max_age_ms);
    if (age < -kFutureToleranceNs)
        return refuse(&stats_.refused_future, now, c.chunk_id, "chunk %llu: its observation is %.1f ms in the future",
                      (unsigned long long)c.chunk_id, -age * 1e-6);
    if (has_pending_) ++stats_.chunks_superseded;
    pending_ = c;
    has_pending_ = true;
    last_chunk_id_ = c.chunk_id;
    last_chunk_ns_ = now;
}

// Solves the next waypoint: the adapter on the previous target pose, then IK seeded by the previous
// waypoint. False when it cannot (the plan then ends before it).
bool Controller::plan_next(std::int64_t now) {
    Plan& p = plan_;
    const int i = p.planned;
    const Eigen::Isometry3d from = i == 0 ? filter_.model().forward(hal::arm::to_vector7(p.q_from)) : p.points[i - 1].pose.target;
    const JointVector& seed = i == 0 ? p.q_from : p.points[i - 1].q;
    Waypoint& w = p.points[i];
    Status a = adapter_.apply(from, w.action, &w.pose);
    if (!a.ok()) {
        p.n = i;
        return false;
    }
    Result<hal::arm::IkSolution> ik = filter_.model().inverse(w.pose.target, hal::arm::to_vector7(seed), ik_options_);
    if (!ik.ok()) {
        ++stats_.ik_failures;
        log_.post(EventLog::kControl, EventKind::kChunkRefused, now, p.chunk_id, "chunk %llu action %d: IK: %s",
                  (unsigned long long)p.chunk_id, i, ik.message());
        p.n = i;
        return false;
    }
    w.q = hal::arm::to_joint_vector(ik->q);
    p.planned = i + 1;
    return true;
}

bool Controller::start_plan(std::int64_t now) {
    has_pending_ = false;
    const ActionChunk& c = pending_;
    const std::int64_t age = now - c.observation_ns;
    if (age > static_cast<std::int64_t>(config_.chunk_max_age_ms * 1e6)) {
        refuse(&stats_.refused_stale, now, c.chunk_id, "chunk %llu: %.0f ms old when its turn came (limit %.0f ms)",
               (unsigned long long)c.chunk_id, age * 1e-6, config_.chunk_max_age_ms);
        return false;
    }
    plan_ = Plan();
    plan_.chunk_id = c.chunk_id;
    plan_.n = std::min(execute_, c.steps);
    plan_.duration_ns = action_period_ns_;
    plan_.q_from = filter_.target();
    for (int i = 0; i < plan_.n; ++i)
        for (int d = 0; d < kActionDims; ++d) plan_.points[i].action[d] = c.actions[i][d];
    if (!plan_next(now)) {
        ++stats_.refused_ik;
        settle(c.chunk_id, now);
        return false;
    }
    ++stats_.chunks_executed;
    log_.post(EventLog::kControl, EventKind::kChunkAccepted, now, c.chunk_id, "chunk %llu (%s, K=%d): executing %d action(s); policy %.1f ms",
              (unsigned long long)c.chunk_id, c.source, c.steps, plan_.n, c.total_ms);
    begin_segment(now);
    return true;
}

void Controller::begin_segment(std::int64_t now) {
    Plan& p = plan_;
    p.segment_start_ns = now;
    const Waypoint& w = p.points[p.segment];
    (void)filter_.gripper(w.pose.gripper_width);
    ++stats_.actions_executed;
    if (io_.executed) {
        ExecutedRecord r;
        r.t_ns = now;
        r.chunk_id = p.chunk_id;
        r.step = p.segment;
        for (int d = 0; d < kActionDims; ++d) r.action[d] = w.action[d];
        for (std::size_t j = 0; j < kNumJoints; ++j) r.q_target[j] = w.q[j], r.q_measured[j] = arm_state_.robot.q[j];
        r.gripper_width = w.pose.gripper_width;
        io_.executed->push(r);
    }
}

Status Controller::run_plan(std::int64_t now) {
    Plan& p = plan_;
    if (p.planned < p.n) plan_next(now);  // one IK solve per cycle, ahead of its segment
    const double f = std::min(1.0, static_cast<double>(now - p.segment_start_ns) / static_cast<double>(p.duration_ns));
    const Waypoint& w = p.points[p.segment];
    JointVector target{};
    for (std::size_t j = 0; j < kNumJoints; ++j) target[j] = p.q_from[j] + f * (w.q[j] - p.q_from[j]);
    Status s = filter_.track(target);
    if (f < 1.0) return s;
    // The segment is done: the next waypoint, the next chunk, or hold.
    if (p.segment + 1 < p.n && p.segment + 1 < p.planned) {
        p.q_from = w.q;
        ++p.segment;
        begin_segment(now);
        return s;
    }
    settle(p.chunk_id, now);  // its k actions are done
    if (has_pending_ && start_plan(now)) return s;
    ++stats_.holds;
    const double since = last_chunk_ns_ ? (now - last_chunk_ns_) * 1e-6 : 0.0;
    machine_.transition(ExecState::kHold, now, stopping_ ? "stopping: the last chunk is done" :
                        "no fresh chunk: chunk %llu done, the newest arrived %.0f ms ago; holding position",
                        (unsigned long long)p.chunk_id, since);
    return s;
}

Status Controller::run_homing(std::int64_t now) {
    Plan& p = plan_;
    const double f = p.duration_ns > 0 ? std::min(1.0, static_cast<double>(now - p.segment_start_ns) / static_cast<double>(p.duration_ns)) : 1.0;
    JointVector target{};
    for (std::size_t j = 0; j < kNumJoints; ++j) target[j] = p.q_from[j] + f * (p.points[0].q[j] - p.q_from[j]);
    Status s = filter_.track(target);
    if (f >= 1.0 && filter_.settled()) {
        machine_.transition(ExecState::kReady, now, "at home; waiting for the first chunk");
    } else if (now > homing_deadline_ns_) {
        fault(ExecState::kFault, now, Stop::kBrake, "homing: not at home 10 s after the planned time (the workspace box or the limits stand in the way)");
    }
    return s;
}

void Controller::publish(std::int64_t now) {
    const Eigen::Vector3d ee_cmd = filter_.model().forward(hal::arm::to_vector7(filter_.last_command().q)).translation();
    if (io_.robot) {
        RobotSnapshot& r = io_.robot->back();
        r.stamp_ns = now;
        r.q = arm_state_.robot.q;
        r.O_T_EE = arm_state_.robot.O_T_EE;
        r.gripper_width = arm_state_.gripper.width;
        r.settled_chunk_id = settled_chunk_id_;
        r.settled_ns = settled_ns_;
        io_.robot->publish();
    }
    if (io_.trace && stats_.cycles % static_cast<std::uint64_t>(config_.trace_every) == 0) {
        TraceRecord t;
        t.t_ns = now;
        t.state = machine_.state();
        t.chunk_id = machine_.state() == ExecState::kRunning ? plan_.chunk_id : 0;
        t.segment = static_cast<std::int8_t>(machine_.state() == ExecState::kRunning ? plan_.segment : -1);
        to_floats(filter_.last_command().q, t.q_cmd);
        to_floats(arm_state_.robot.q, t.q_meas);
        for (int i = 0; i < 3; ++i) {
            t.ee_cmd[i] = static_cast<float>(ee_cmd[i]);
            t.ee_meas[i] = static_cast<float>(arm_state_.robot.O_T_EE[12 + i]);
        }
        // Before the first gripper command the hand stays where it is.
        t.gripper_cmd = static_cast<float>(filter_.gripper_command() >= 0 ? filter_.gripper_command() : arm_state_.gripper.width);
        t.gripper_meas = static_cast<float>(arm_state_.gripper.width);
        io_.trace->push(t);
    }
    if (io_.status && now >= next_status_ns_) {
        next_status_ns_ = now + 10'000'000;
        ControlStatus& s = io_.status->back();
        s.t_ns = now;
        s.state = machine_.state();
        s.cycles = stats_.cycles;
        s.deadline_misses = stats_.deadline_misses;
        s.chunks_received = stats_.chunks_received;
        s.chunks_executed = stats_.chunks_executed;
        s.chunks_refused = stats_.refused();
        s.actions_executed = stats_.actions_executed;
        const SafetyStats& f = filter_.stats();
        const AdapterStats& a = adapter_.stats();
        s.clamps = f.clamped_targets + f.workspace_brakes + f.gripper_clamps + a.clamped_translation + a.clamped_rotation + a.clamped_workspace +
                   a.clamped_gripper;
        s.jitter_max_us_window = jitter_window_max_us_;
        jitter_window_max_us_ = 0;
        s.arm = arm_state_;
        for (int i = 0; i < 3; ++i) s.ee_cmd[i] = ee_cmd[i];
        s.gripper_cmd = filter_.gripper_command() >= 0 ? filter_.gripper_command() : arm_state_.gripper.width;
        s.last_chunk_ns = last_chunk_ns_;
        io_.status->publish();
    }
}

void Controller::cycle() {
    Status hal = arm_.cycle();
    const std::int64_t now = clock_.now_ns();
    ++stats_.cycles;
    if (last_cycle_ns_ != 0) {
        const std::int64_t period = now - last_cycle_ns_;
        const double jitter_us = std::abs(static_cast<double>(period - period_ns_)) * 1e-3;
        stats_.jitter_us.record(jitter_us);
        jitter_window_max_us_ = std::max(jitter_window_max_us_, jitter_us);
        if (jitter_us > stats_.jitter_max_us) {
            stats_.jitter_max_us = jitter_us;
            stats_.jitter_max_at_ns = now;
        }
        if (period > period_ns_ + period_ns_ / 2) ++stats_.deadline_misses;
    }
    last_cycle_ns_ = now;
    arm_.read_state(arm_state_);

    hal_ok_ = hal.ok();
    const ExecState before = machine_.state();
    const bool moving = before != ExecState::kFault && before != ExecState::kEstop && before != ExecState::kBoot;
    if (!hal.ok()) {
        ++stats_.hal_errors;
        log_.post(EventLog::kControl, EventKind::kHalError, now, 0, "%s", hal.message());
        fault(ExecState::kFault, now, Stop::kQuickStop, "HAL: %s", hal.message());
    } else if (arm_state_.robot_mode != hal::arm::RobotMode::kMove && moving) {
        fault(ExecState::kFault, now, Stop::kQuickStop, "HAL: the arm left move mode (%s)", hal::arm::robot_mode_name(arm_state_.robot_mode));
    } else if (moving) {
        // The arm as it really stands, not only as commanded, must keep the hand inside the box.
        Status m = filter_.check_measured(arm_state_.robot.q);
        if (!m.ok()) {
            ++stats_.measured_breaches;
            fault(ExecState::kFault, now, Stop::kBrake, "%s", m.message());
        }
    }
    if (io_.estop && io_.estop->load(std::memory_order_relaxed)) fault(ExecState::kEstop, now, Stop::kBrake, "e-stop input");
    if (io_.chunks) {
        if (const ActionChunk* c = io_.chunks->take()) {
            const ExecState st = machine_.state();
            if (st != ExecState::kFault && st != ExecState::kEstop) receive(*c, now);
        }
    }

    Status cmd;
    switch (machine_.state()) {
        case ExecState::kBoot:
            break;  // nothing is commanded: the drives are not up yet
        case ExecState::kFault:
        case ExecState::kEstop:
            // Braking to rest while the drives follow; after that nothing is commanded (quick-stopped).
            if (braking_) cmd = continue_braking(now);
            break;
        case ExecState::kHoming:
            cmd = run_homing(now);
            break;
        case ExecState::kReady:
        case ExecState::kHold:
            if (has_pending_ && start_plan(now)) {
                machine_.transition(ExecState::kRunning, now, "chunk %llu", (unsigned long long)plan_.chunk_id);
                cmd = run_plan(now);
            } else {
                cmd = filter_.track(filter_.target());
            }
            break;
        case ExecState::kRunning:
            cmd = run_plan(now);
            break;
    }
    if (!cmd.ok()) fault(ExecState::kFault, now, Stop::kQuickStop, "safety: %s", cmd.message());
    publish(now);
    stats_.work_us.record(static_cast<double>(clock_.now_ns() - now) * 1e-3);
    publish_progress();
}

void Controller::publish_progress() {
    published_cycles_.store(stats_.cycles, std::memory_order_relaxed);
    published_chunks_executed_.store(stats_.chunks_executed, std::memory_order_relaxed);
    published_state_.store(static_cast<std::uint8_t>(machine_.state()), std::memory_order_relaxed);
}

}  // namespace svla::firmware
