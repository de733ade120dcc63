// svla executive — camera input: the configured frame sources (a list of files, a directory replayed
// at a rate, a DDS CompressedImage topic), polled by the camera thread, handed to the policy worker
// as one FrameSet of the newest frame of every view (lock-free, newest wins).
//
// A source's error (a corrupt or missing frame, the end of a file list) is handed over in the view's
// slot, once per change, so the worker reports it and does not step on it; the next good frame
// clears it. Frame buffers are reserved at start-up (memory.frame_kb); polling never allocates.
#pragma once

#include <atomic>
#include <memory>

#include "firmware/config.h"
#include "firmware/policy_backend.h"
#include "hal/camera/file_source.h"
#include "kernels/base/latest_value.h"

namespace svla::hal::dds {
class Participant;
}

namespace svla::firmware {

struct CameraStats {
    std::uint64_t frames[kMaxViews] = {};
    std::uint64_t errors[kMaxViews] = {};
    std::uint64_t sets = 0;
};

class CameraInput {
public:
    // `dds` may be null when no camera is a DDS topic.
    static Result<std::unique_ptr<CameraInput>> create(const ExecutiveConfig& config, hal::dds::Participant* dds);

    // One look at every source at time now_ns (the executive's clock); publishes a FrameSet when a
    // view has a new frame or a new error.
    void poll(std::int64_t now_ns);

    svla::LatestValue<FrameSet>& frames() { return frames_; }
    // With planner.enabled, the same frame sets for the planner worker (its own handoff, so that it
    // never takes a set from the policy worker); null otherwise.
    svla::LatestValue<FrameSet>* planner_frames() { return planner_frames_.get(); }
    // Cameras with `advance: step` hand over their next file only after the policy worker asked for
    // another observation (request_frame(), from the worker's thread); time-paced ones ignore it.
    // The first file is there without asking.
    bool steps_frames() const { return any_per_step_; }
    void request_frame() { frames_wanted_.fetch_add(1, std::memory_order_acq_rel); }
    int views() const { return n_; }
    const char* view_name(int i) const { return names_[i]; }
    const CameraStats& stats() const { return stats_; }
    // Fault injection (svla-run --fault-schedule, simulated HAL only): every frame read from now on is
    // cut to half its length, so the JPEG check refuses it as a corrupt frame would be. Any thread.
    void set_corrupt_frames(bool on) { corrupt_frames_.store(on, std::memory_order_release); }

private:
    CameraInput() = default;
    void fill(FrameSet& set, std::uint64_t id);
    int n_ = 0;
    char names_[kMaxViews][32] = {};
    std::unique_ptr<hal::camera::FrameSource> sources_[kMaxViews];  // each paces itself on now_ns
    hal::camera::Frame current_[kMaxViews];
    Status status_[kMaxViews];
    bool have_[kMaxViews] = {};
    bool per_step_[kMaxViews] = {};
    bool any_per_step_ = false;
    std::uint64_t delivered_[kMaxViews] = {};  // per-step views: files handed over so far
    std::atomic<std::uint64_t> frames_wanted_{1};
    std::uint64_t next_set_id_ = 1;
    svla::LatestValue<FrameSet> frames_;
    std::unique_ptr<svla::LatestValue<FrameSet>> planner_frames_;
    CameraStats stats_;
    std::atomic<bool> corrupt_frames_{false};
};

}  // namespace svla::firmware
