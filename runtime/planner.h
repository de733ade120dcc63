// svla runtime — planner mode: the world model foresees structured frames, as codes.
//
// StructVLA's visual generation (wm-planner/structvla models/inference/inference_vision.py, with
// Emu3Processor.video_process(mode="INTERLEAVE"), format_video_prompt, format_video_null_prompt and
// add_prefix_template from reference/Emu3/emu3/mllm/processing_emu3.py):
//
//   bos <instruction> boi "T*h*w" img <context frame 0> eof <frame 1> eof … eoi   (format_video_prompt)
//   boi "t*h*w" img                                                               (the null prompt)
//   for each foreseen frame:
//       h·w ids generated, each restricted to the visual ids bov..eov (VisionIDConstraintLogitsProcessor)
//       then eof eoi boi "1*h*w" img                                              (add_prefix_template(1, h, w))
//
// T is the frame count of the code tensor the reference is given (its context is the first
// context_frames of it) and t its predict_frames; here both are options (PlannerOptions), by default
// the context frames given and the frames asked for. Sampling is the reference's GenerationConfig
// (do_sample, top_k 1024, temperature 0.7: Hugging Face's temperature, then top-k, then a draw from
// the softmax), with svla's seeded generator instead of torch.multinomial's; greedy is the argmax.
//
// Fixed memory: create() plans the decoder's KV cache for the longest plan (max_context_frames of
// context, max_frames foreseen) and reserves every buffer; plan() allocates nothing per token.
#pragma once

#include <cstdint>
#include <memory>
#include <string_view>

#include "kernels/base/status.h"
#include "runtime/parallel.h"

namespace svla::runtime {

class ModelImage;

struct PlannerSampling {
    bool greedy = false;   // argmax instead of sampling
    int top_k = 1024;      // inference_vision.py's GenerationConfig
    float temperature = 0.7f;
    uint64_t seed = 1;
};

struct PlannerOptions {
    int code_width = 0, code_height = 0;  // each frame's code grid (the VQ encoder's)
    int max_context_frames = 4;
    int max_frames = 8;
    int max_instruction_tokens = 64;
    // "T" of the context block's "T*h*w": 0 = the number of context frames given to plan().
    int context_header_frames = 0;
    // "t" of the null prompt's "t*h*w": 0 = the frames asked of plan() (the reference's predict_frames).
    int null_header_frames = 0;
    PlannerSampling sampling;
    int prefill_batch = 32;
    ParallelFor parallel;
};

struct PlannerTiming {
    double prefill_ms = 0;          // the prompt up to the first foreseen frame
    double generate_ms = 0;         // every foreseen frame's tokens and prefixes
    int tokens = 0;                 // generated
    int prompt_tokens = 0;
};

class Planner {
public:
    // The LM, its vocabulary layout and text tokenizer from a policy model image (which must outlive
    // the planner).
    static Result<Planner> create(const ModelImage& image, const PlannerOptions& options);

    Planner(Planner&&) noexcept;
    Planner& operator=(Planner&&) noexcept;
    ~Planner();

    // The task's instruction (tokenized here: start-up work, may allocate).
    Status set_instruction(std::string_view instruction);

    // context: n_context frames of codes (oldest first, each code_height × code_width); out: frames ×
    // code_height × code_width codes. Restarts the sampler's generator from the seed. Allocates nothing.
    Status plan(const int32_t* const* context, int n_context, int frames, int32_t* out, size_t out_codes);

    // The ids of the last plan's prompt (before the first generated id), for checks against a reference.
    const int32_t* prompt_ids() const;
    int prompt_length() const;

    const PlannerTiming& timing() const;
    const PlannerOptions& options() const;

    struct Impl;

private:
    explicit Planner(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

}  // namespace svla::runtime
