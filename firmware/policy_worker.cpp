// svla executive — policy worker. See policy_worker.h.
#include "firmware/policy_worker.h"

#include "firmware/camera_input.h"

#include <chrono>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>

namespace svla::firmware {

PolicyWorker::PolicyWorker(const ExecutiveConfig& c, PolicyBackend& backend, EventLog& log, svla::LatestValue<FrameSet>* frames,
                           svla::LatestValue<RobotSnapshot>& robot, svla::LatestValue<ActionChunk>& chunks,
                           SpscRing<ActionChunk>* published)
    : backend_(backend), log_(log), frames_(frames), robot_(robot), chunks_(chunks), published_(published) {
    // Sync: the next observation follows the chunk's execution, no pacing of its own; async: at most
    // one step per 0.9 k action periods, while the arm executes.
    const double period_ms = c.min_step_period_ms > 0 ? c.min_step_period_ms
                             : c.stepping_sync       ? 0.0
                                                     : 0.9 * c.chunk_execute * c.action_period_ms;
    sync_ = c.stepping_sync;
    // A chunk the control thread never settles (it faulted, or the chunk was lost) does not stall
    // the worker forever: after k action periods plus the chunk age limit plus 1 s it steps again.
    sync_timeout_ns_ = static_cast<std::int64_t>((c.chunk_execute * c.action_period_ms + c.chunk_max_age_ms + 1000.0) * 1e6);
    step_period_ns_ = static_cast<std::int64_t>(period_ms * 1e6);
    camera_timeout_ns_ = static_cast<std::int64_t>(c.camera_timeout_ms * 1e6);
    for (Histogram& h : stats_.stage_ms) h = Histogram(0.001);
}

void PolicyWorker::report(EventKind kind, std::int64_t now, const char* fmt, ...) {
    Event e;
    e.t_ns = now;
    e.kind = kind;
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(e.text, sizeof e.text, fmt, ap);
    va_end(ap);
    std::snprintf(stats_.last_error, sizeof stats_.last_error, "%s", e.text);
    stats_changed_ = true;
    log_.post(EventLog::kPolicy, e);
}

void PolicyWorker::record_stages(const ActionChunk& c) {
    for (int s = 0; s < c.n_stages; ++s) {
        int k = 0;
        while (k < stats_.n_stages && stats_.stages[k] != c.stages[s].stage) ++k;
        if (k == stats_.n_stages) {
            if (k == kMaxStages) continue;
            stats_.stages[k] = c.stages[s].stage;
            ++stats_.n_stages;
        }
        stats_.stage_ms[k].record(c.stages[s].ms);
    }
}

bool PolicyWorker::poll(std::int64_t now) {
    const std::uint64_t failures = stats_.failures;
    const bool produced = poll_once(now);
    if (produced || stats_changed_ || stats_.failures != failures) {
        shared_stats_.back() = stats_;  // a fixed-size copy (the histograms), no allocation
        shared_stats_.publish();
        stats_changed_ = false;
    }
    return produced;
}

bool PolicyWorker::poll_once(std::int64_t now) {
    if (const RobotSnapshot* r = robot_.take()) robot_state_ = *r;
    if (sync_ && awaiting_chunk_) {
        // Sync stepping: wait until the control thread is done with the last chunk.
        if (robot_state_.settled_chunk_id >= awaiting_chunk_) {
            settled_ns_ = robot_state_.settled_ns;
            awaiting_chunk_ = 0;
            if (frame_requester_) frame_requester_->request_frame();
        } else if (now - awaiting_since_ns_ < sync_timeout_ns_) {
            return false;
        } else {
            ++stats_.sync_timeouts;
            report(EventKind::kPolicyError, now, "sync stepping: chunk %llu not executed after %.0f ms; stepping again",
                   (unsigned long long)awaiting_chunk_, (now - awaiting_since_ns_) * 1e-6);
            awaiting_chunk_ = 0;
            if (frame_requester_) frame_requester_->request_frame();
        }
    }
    const FrameSet* set = nullptr;
    if (frames_) {
        if (const FrameSet* f = frames_->take()) {
            for (int i = 0; i < f->n_views; ++i) {
                if (!f->status[i].ok()) {
                    ++stats_.frame_errors;
                    report(EventKind::kPolicyError, now, "frames refused: %s", f->status[i].message());
                    fresh_frames_ = false;
                    return false;
                }
            }
            // Sync: an observation from before the last chunk finished is not the one after it (every
            // view must have arrived after it).
            fresh_frames_ = !(sync_ && settled_ns_ && f->oldest_arrival_ns < settled_ns_);
            last_frame_ns_ = f->oldest_arrival_ns;
        }
        // A set is only as fresh as its oldest view: one camera may have frozen while the others
        // stream on (and a set waiting for its step may grow old).
        const FrameSet& front = frames_->front();
        if (fresh_frames_ && now - front.oldest_arrival_ns > camera_timeout_ns_) {
            fresh_frames_ = false;
            if (!camera_silent_) {
                camera_silent_ = true;
                ++stats_.camera_silences;
                const char* name = front.oldest_view >= 0 && front.names[front.oldest_view] ? front.names[front.oldest_view] : "?";
                report(EventKind::kPolicyError, now, "camera '%s': its newest frame is %.0f ms old (limit %.0f ms); no steps on old frames",
                       name, (now - front.oldest_arrival_ns) * 1e-6, camera_timeout_ns_ * 1e-6);
            }
            return false;
        }
        if (!fresh_frames_) {
            const std::int64_t since = now - (last_frame_ns_ ? last_frame_ns_ : last_step_ns_);
            if (!camera_silent_ && (last_frame_ns_ || last_step_ns_) && since > camera_timeout_ns_) {
                camera_silent_ = true;
                ++stats_.camera_silences;
                report(EventKind::kPolicyError, now, "cameras: no new frame for %.0f ms; no steps on old frames", since * 1e-6);
            }
            return false;
        }
        camera_silent_ = false;
        set = &frames_->front();
    }
    if (last_step_ns_ != 0 && now - last_step_ns_ < step_period_ns_) return false;
    last_step_ns_ = now;
    fresh_frames_ = false;

    Observation obs;
    obs.id = next_observation_id_++;
    obs.stamp_ns = set ? set->oldest_arrival_ns : now;
    obs.frames = set;
    obs.robot = robot_state_;
    ActionChunk& out = chunks_.back();
    const auto t0 = std::chrono::steady_clock::now();
    Status s = backend_.step(obs, &out);
    const std::int64_t elapsed = std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count();
    if (!s.ok()) {
        ++stats_.failures;
        if (s.code() == ErrorCode::kTimeout) ++stats_.timeouts;
        // A failure that keeps repeating (a server gone) is reported at most every 2 s, with a count.
        if (s.code() == last_failure_ && now - last_report_ns_ < 2'000'000'000) {
            ++unreported_;
            return false;
        }
        if (unreported_) {
            report(EventKind::kPolicyError, now, "policy step %llu (%s): %s (and %llu more like it)", (unsigned long long)obs.id,
                   backend_.name(), s.message(), (unsigned long long)unreported_);
        } else {
            report(EventKind::kPolicyError, now, "policy step %llu (%s): %s", (unsigned long long)obs.id, backend_.name(), s.message());
        }
        last_failure_ = s.code();
        last_report_ns_ = now;
        unreported_ = 0;
        return false;
    }
    last_failure_ = ErrorCode::kOk;
    out.observation_id = obs.id;
    out.observation_ns = obs.stamp_ns;
    // Times on the executive's clock: the step began at `now` and took `elapsed` of compute.
    out.produced_ns = now + elapsed;
    out.total_ms = static_cast<double>(out.produced_ns - obs.stamp_ns) * 1e-6;
    ++stats_.steps;
    stats_.total_ms.record(out.total_ms);
    record_stages(out);
    if (published_) published_->push(out);
    chunks_.publish();
    if (sync_) {
        awaiting_chunk_ = out.chunk_id;
        awaiting_since_ns_ = now;
    } else if (frame_requester_) {
        frame_requester_->request_frame();
    }
    return true;
}

}  // namespace svla::firmware
