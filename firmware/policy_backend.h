// svla executive — what a policy step takes and gives, and the backends that make action chunks.
//
// A backend turns an observation (the newest camera frames, the arm's state) into one action chunk:
// K steps × 7 dims in the model's action units (already un-normalised from [q01, q99]). Backends:
//   local   the runtime Policy on this computer (firmware/local_backend.cpp)
//   remote  a policy server over DDS request/reply (firmware/remote_dds.cpp)
//   replay  real recorded actions from BridgeData episodes (firmware/replay_backend.cpp): the arm
//           moves as the demonstrator's commands said — a bring-up mode for the whole chain from
//           camera to drives, with no model in the loop.
// A step makes no heap allocation after start(); errors are values.
#pragma once

#include <cstdint>
#include <cstdio>

#include "hal/arm/franka_types.h"
#include "hal/camera/frame.h"
#include "kernels/base/status.h"

namespace svla::firmware {

inline constexpr int kActionDims = 7;      // Δx Δy Δz Δroll Δpitch Δyaw gripper
inline constexpr int kMaxChunkSteps = 64;  // ≥ K of every StructVLA setting (Bridge 5, LIBERO/CALVIN 10, ALOHA 20)
inline constexpr int kMaxViews = 4;
inline constexpr int kMaxStages = 8;

// The stages of a policy step a backend times, typed from the backend to the summary (the names are
// for people only). Local: runtime::PolicyTimings field by field; replay: the episode lookup; remote:
// the server's own prefill and decode, its whole step, and the round trip.
enum class Stage : std::uint8_t {
    kJpegDecode, kResize, kVqEncode, kPrompt, kPrefill, kDecode, kFastDecode, kStep,  // local
    kReplay,                                                                         // replay
    kServerPrefill, kServerDecode, kServer, kRoundtrip,                              // remote
};
// The stage's name in the summary and in test figures.
constexpr const char* stage_name(Stage stage) {
    switch (stage) {
        case Stage::kJpegDecode: return "jpeg";
        case Stage::kResize: return "resize";
        case Stage::kVqEncode: return "vq";
        case Stage::kPrompt: return "prompt";
        case Stage::kPrefill: return "prefill";
        case Stage::kDecode: return "decode";
        case Stage::kFastDecode: return "fast";
        case Stage::kStep: return "step";
        case Stage::kReplay: return "replay";
        case Stage::kServerPrefill: return "srv prefill";
        case Stage::kServerDecode: return "srv decode";
        case Stage::kServer: return "server";
        case Stage::kRoundtrip: return "roundtrip";
    }
    return "?";
}
// The model's prefill (here or on the server) and its token decode: what telemetry reports.
constexpr bool is_prefill(Stage s) { return s == Stage::kPrefill || s == Stage::kServerPrefill; }
constexpr bool is_decode(Stage s) { return s == Stage::kDecode || s == Stage::kServerDecode; }

// One stage of a policy step and how long it took.
struct StageTime {
    Stage stage = Stage::kStep;
    double ms = 0;
};

struct ActionChunk {
    std::uint64_t chunk_id = 0;           // increasing per backend
    std::uint64_t observation_id = 0;     // the observation it was computed from
    std::int64_t observation_ns = 0;      // when that observation's oldest frame arrived (steady clock)
    std::int64_t produced_ns = 0;         // when the chunk was ready (steady clock)
    int steps = 0;                        // K
    float actions[kMaxChunkSteps][kActionDims] = {};
    int n_stages = 0;
    StageTime stages[kMaxStages];
    double total_ms = 0;                  // observation in → chunk out
    int n_tokens = 0;                     // action tokens decoded (0 when not a model)
    char source[40] = {};                 // "replay ep17 t3", "local", "remote"
    // Nonzero: the policy's reference decode fell back (runtime fast::ReferenceFallback bits) and
    // fallback_reason names how ("no-eoa,truncated"); policy.on_fallback_chunk decides what runs.
    std::uint32_t fallback = 0;
    char fallback_reason[64] = {};

    void add_stage(Stage stage, double ms);
    // The sums of the prefill and of the decode stages (0 when the backend has none).
    double prefill_ms() const;
    double decode_ms() const;
};

// The arm as the policy sees it (proprioception), handed from the control thread.
struct RobotSnapshot {
    std::int64_t stamp_ns = 0;
    hal::arm::JointVector q{};
    hal::arm::Pose16 O_T_EE{};
    double gripper_width = 0;
    // The newest chunk the control thread is done with (its actions executed, or refused), and when:
    // the policy worker's sync stepping observes only after it (policy.stepping: sync).
    std::uint64_t settled_chunk_id = 0;
    std::int64_t settled_ns = 0;
};

// The newest frame of every view, handed from the camera thread. A view whose source failed carries
// the error instead of a frame (status not ok), so the worker can report it and refuse to step.
struct FrameSet {
    int n_views = 0;
    hal::camera::Frame views[kMaxViews];
    Status status[kMaxViews];
    std::uint64_t id = 0;              // increasing per frame set
    // The age of a set is the age of its OLDEST view: a camera that froze while another kept
    // streaming must not make the set look fresh (the observation's stamp is this, too).
    std::int64_t oldest_arrival_ns = 0;
    int oldest_view = -1;              // which view that is (−1: no view has a frame)
    const char* names[kMaxViews] = {}; // the cameras' names, for messages
    void reserve(int views, std::size_t frame_bytes);
};

struct Observation {
    std::uint64_t id = 0;
    std::int64_t stamp_ns = 0;
    const FrameSet* frames = nullptr;  // may be null for a backend that needs none (replay)
    RobotSnapshot robot;
};

class PolicyBackend {
public:
    virtual ~PolicyBackend() = default;
    virtual const char* name() const = 0;
    // K of the chunks it produces.
    virtual int chunk_steps() const = 0;
    virtual bool needs_frames() const { return true; }
    // One chunk for the observation. kTimeout when it came too late (remote), kCorrupt for bad frames,
    // anything else for a failed step; `out` is then not to be used.
    virtual Status step(const Observation& obs, ActionChunk* out) = 0;
    // The task instruction it runs (for status and requests).
    virtual const char* instruction() const { return ""; }
    // How many actions of a chunk the reference's client executes (the model image's
    // policy.execute_actions; 0: the backend does not say). control.chunk_execute defaults to it.
    virtual int reference_execute_actions() const { return 0; }
};

inline void ActionChunk::add_stage(Stage stage, double ms) {
    if (n_stages >= kMaxStages) return;
    stages[n_stages++] = {stage, ms};
}

inline double ActionChunk::prefill_ms() const {
    double sum = 0;
    for (int i = 0; i < n_stages; ++i)
        if (is_prefill(stages[i].stage)) sum += stages[i].ms;
    return sum;
}

inline double ActionChunk::decode_ms() const {
    double sum = 0;
    for (int i = 0; i < n_stages; ++i)
        if (is_decode(stages[i].stage)) sum += stages[i].ms;
    return sum;
}

inline void FrameSet::reserve(int views, std::size_t frame_bytes) {
    n_views = views;
    for (int i = 0; i < views; ++i) this->views[i].reserve(frame_bytes);
}

}  // namespace svla::firmware
