// svla executive — the policy worker: runs policy steps asynchronously beside the control loop, on
// the newest frames, and hands each chunk to the control thread (lock-free, newest wins).
//
// poll(now) is one iteration (the worker thread calls it in a loop; tests call it in simulated
// time): when a step is due (policy.min_step_period_ms since the last one; by default 0.9·k·action
// period, so that a fresh chunk is waiting when the current one is done) and — with cameras — a new
// frame set is there, it builds the observation (the frames, the arm's newest state), runs the
// backend, timestamps the chunk and publishes it. A frame set with a failed view (corrupt, missing)
// is reported and not stepped on; so is a camera that has been silent for safety.camera_timeout_ms;
// a failed step (late remote reply, model error) is reported. In all those cases no chunk comes, and
// the control loop's chunk watchdog holds the arm. No allocation per step.
#pragma once

#include "firmware/config.h"
#include "firmware/histogram.h"
#include "firmware/policy_backend.h"
#include "kernels/base/spsc_ring.h"
#include "firmware/state_machine.h"
#include "kernels/base/latest_value.h"

namespace svla::firmware {

struct PolicyStats {
    std::uint64_t steps = 0;           // chunks produced
    std::uint64_t failures = 0;        // steps that returned an error
    std::uint64_t timeouts = 0;        // … of which kTimeout (a late or missing remote reply)
    std::uint64_t frame_errors = 0;    // frame sets refused (a view failed)
    std::uint64_t camera_silences = 0; // times a camera went quiet past the timeout
    std::uint64_t sync_timeouts = 0;   // sync stepping: a chunk never settled, stepped again
    Histogram total_ms{0.001};         // observation → chunk
    int n_stages = 0;                  // the stages seen, in the order they first came
    Stage stages[kMaxStages] = {};
    Histogram stage_ms[kMaxStages];
    // The histogram of a stage, or null when no chunk had it.
    const Histogram* stage(Stage s) const {
        for (int i = 0; i < n_stages; ++i)
            if (stages[i] == s) return &stage_ms[i];
        return nullptr;
    }
    char last_error[200] = {};
};

class CameraInput;

class PolicyWorker {
public:
    PolicyWorker(const ExecutiveConfig& config, PolicyBackend& backend, EventLog& log, svla::LatestValue<FrameSet>* frames,
                 svla::LatestValue<RobotSnapshot>& robot, svla::LatestValue<ActionChunk>& chunks,
                 SpscRing<ActionChunk>* published = nullptr);

    // One iteration at time now_ns (the executive's clock). True when it produced a chunk.
    bool poll(std::int64_t now_ns);
    std::int64_t step_period_ns() const { return step_period_ns_; }
    // The worker's own counters: read them on the worker's thread, or once it has stopped.
    const PolicyStats& stats() const { return stats_; }
    // A copy of the counters for another thread (the observer): published after every poll that
    // changed them (lock-free, newest wins); take() it there, then read front().
    svla::LatestValue<PolicyStats>& shared_stats() { return shared_stats_; }
    // Cameras that advance one file per observation (cameras[].advance: step): asked for the next one
    // once the last observation is used — after the chunk settled with sync stepping, else after the step.
    void set_frame_requester(CameraInput* cameras) { frame_requester_ = cameras; }
    PolicyBackend& backend() { return backend_; }

private:
    bool poll_once(std::int64_t now_ns);
    void record_stages(const ActionChunk& c);
    void report(EventKind kind, std::int64_t now, const char* fmt, ...) __attribute__((format(printf, 4, 5)));

    PolicyBackend& backend_;
    EventLog& log_;
    svla::LatestValue<FrameSet>* frames_;
    CameraInput* frame_requester_ = nullptr;
    svla::LatestValue<RobotSnapshot>& robot_;
    svla::LatestValue<ActionChunk>& chunks_;
    SpscRing<ActionChunk>* published_;
    std::int64_t step_period_ns_;
    std::int64_t camera_timeout_ns_;
    std::int64_t last_step_ns_ = 0;
    std::int64_t last_frame_ns_ = 0;
    bool fresh_frames_ = false;
    bool camera_silent_ = false;
    std::uint64_t next_observation_id_ = 1;
    ErrorCode last_failure_ = ErrorCode::kOk;
    std::int64_t last_report_ns_ = 0;
    std::uint64_t unreported_ = 0;
    RobotSnapshot robot_state_;
    bool sync_ = true;                    // policy.stepping: sync
    std::uint64_t awaiting_chunk_ = 0;    // sync: the chunk published and not yet settled
    std::int64_t awaiting_since_ns_ = 0;
    std::int64_t settled_ns_ = 0;         // sync: when the last chunk was settled
    std::int64_t sync_timeout_ns_ = 0;
    PolicyStats stats_;
    bool stats_changed_ = false;
    svla::LatestValue<PolicyStats> shared_stats_;
};

}  // namespace svla::firmware
