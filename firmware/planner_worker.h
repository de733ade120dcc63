// svla executive — the planner worker (planner.enabled): what the world model foresees from the
// frames the camera gave (planner.context_frames of them, the newest last), shown to the people
// beside the robot. Never in the control path.
//
// Its own thread (nice +10, after the control loop and the policy worker), its own model mapping,
// VQ encoder, Planner (runtime/planner.h: its own decoder, KV cache and arena) and VQ decoder, so it
// neither blocks nor shares state with the policy step. It reads its own copy of the camera's frame
// sets (CameraInput::planner_frames(), the same lock-free newest-wins handoff the policy worker
// reads, one consumer each). poll(now) is one iteration: it copies a new frame set's front view into
// its ring of kept JPEGs (the context; reserved at start-up), and when planner.every_s has passed since
// the last plan and a frame set newer than that plan's is there, it
//
//   each context frame's JPEG → FramePreprocessor (the model's view size) → VQ encoder → codes (the context)
//   → Planner::plan (StructVLA's INTERLEAVE prompt, planner.frames frames, sample or greedy)
//   → VQ decoder → Emu3 postprocess → RGB8 → JPEG (libjpeg-turbo, quality 90, 4:4:4)
//   → ForesightSink (rt/svla/foresight, sensor_msgs/CompressedImage, with DDS) and planner.save_dir
//   → an EventKind::kForesight event (console, trace) and the planner's counters (summary).
//
// Memory: everything is reserved by create(); the plan allocates nothing per token (the Planner's
// guarantee). libjpeg's compressor takes its working memory per image from the heap inside
// tjCompress2 (its pools), and save_dir's file writes use stdio: per foresight, on this thread only.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "firmware/config.h"
#include "firmware/histogram.h"
#include "firmware/policy_backend.h"
#include "firmware/state_machine.h"
#include "kernels/base/latest_value.h"

namespace svla::hal::dds {
class Participant;
}

namespace svla::firmware {

// Where a foreseen frame goes (DDS in svla-run; a test may look at it directly).
class ForesightSink {
public:
    virtual ~ForesightSink() = default;
    // jpeg: the frame's JPEG bytes; index: the plan's number (1, 2, …); frame: 1..planner.frames.
    virtual Status publish(const std::uint8_t* jpeg, std::size_t bytes, std::uint64_t index, int frame) = 0;
};

#ifndef SVLA_NO_DDS
// rt/svla/foresight, sensor_msgs/CompressedImage (format "jpeg", header.frame_id "svla_foresight"),
// latched (transient local, depth 1: a viewer that joins late sees the newest foresight).
Result<std::unique_ptr<ForesightSink>> create_dds_foresight_sink(hal::dds::Participant& participant);
#endif

// Called first on the planner's thread: nice +10, after the control loop and the policy worker, and
// off the control thread's CPU when it is pinned (control_cpu ≥ 0: control.cpu).
void lower_planner_thread_priority(int control_cpu);

struct PlannerStats {
    std::uint64_t plans = 0;          // plans that published their frames
    std::uint64_t failures = 0;       // plans that failed (bad frame, encoder, planner, sink)
    std::uint64_t frames = 0;         // foreseen frames published
    Histogram total_ms{0.01};         // frame set → last frame published
    Histogram plan_ms{0.01};          // Planner::plan (prompt and generation)
    Histogram decode_ms{0.01};        // VQ decode of one foreseen frame
    std::size_t last_jpeg_bytes = 0;
    std::uint64_t last_frame_set = 0; // the frame set the last plan foresaw from (its newest context frame)
    int context_frames = 0;           // of the last plan (planner.context_frames, fewer at the start)
    // The planner thread's page faults (getrusage RUSAGE_THREAD) in plans, and when the first plans
    // ran (the executive's clock, ns): to set the control loop's worst cycles against them.
    std::int64_t minor_faults = 0, major_faults = 0, first_plan_minor_faults = 0;
    static constexpr int kPlansTimed = 8;
    std::int64_t plan_start_ns[kPlansTimed] = {}, plan_end_ns[kPlansTimed] = {};
    int prompt_tokens = 0, generated_tokens = 0;  // of the last plan
    char last_error[200] = {};
};

class PlannerWorker {
public:
    // Opens config.model (which must have the VQ decoder: refused with the command that makes one
    // otherwise) and reserves everything. `frames` is the planner's own handoff; `sink` may be null.
    static Result<std::unique_ptr<PlannerWorker>> create(const ExecutiveConfig& config, EventLog& log,
                                                         svla::LatestValue<FrameSet>* frames, ForesightSink* sink);
    ~PlannerWorker();

    // One iteration at now_ns (the executive's clock). True when it published a foresight.
    bool poll(std::int64_t now_ns);

    // Read on the planner's thread, or once it has stopped.
    const PlannerStats& stats() const { return stats_; }
    // The last foreseen frame's JPEG (valid after a published foresight).
    const std::uint8_t* last_jpeg() const;
    // The last plan's prompt ids (before the first generated id) and its context's frame sets, oldest
    // first (stats().context_frames of them), for checks.
    const std::int32_t* last_prompt() const;
    int last_prompt_length() const;
    const std::uint64_t* last_context_frame_sets() const;
    int image_width() const;
    int image_height() const;
    int code_width() const;
    int code_height() const;
    const char* description() const { return description_; }

    struct Impl;

private:
    PlannerWorker(const ExecutiveConfig& config, EventLog& log, svla::LatestValue<FrameSet>* frames, ForesightSink* sink);
    void keep(const FrameSet& set);
    Status plan_once(std::int64_t now_ns);
    Status write_saved(const char* what, int frame, const std::uint8_t* jpeg, std::size_t bytes);

    const ExecutiveConfig& config_;
    EventLog& log_;
    svla::LatestValue<FrameSet>* frames_;
    ForesightSink* sink_;
    std::unique_ptr<Impl> impl_;
    std::int64_t every_ns_;
    std::int64_t last_plan_ns_ = 0;
    bool planned_ = false;
    std::uint64_t index_ = 0;
    PlannerStats stats_;
    char description_[160] = {};
};

}  // namespace svla::firmware
