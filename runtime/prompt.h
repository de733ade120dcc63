// svla runtime — the StructVLA / UniVLA "video" prompt, as LM ids, without allocating.
//
// For a history window of n observations (oldest first), StructVLA's eval wrappers concatenate
// (wm-planner/structvla @ 119b0b10 : reference/RoboVLMs/eval/libero/model_wrapper_emu.py::step, with
// Emu3Processor.video_process(mode="VLA_Video") and format_video_prompt from
// reference/Emu3/emu3/mllm/processing_emu3.py; docs/model-formats.md §1.4(b), §3.4):
//
//   bos  <instruction>                                   tokenized once per task
//   for observation i = 0 .. n−1:
//       for each view (primary, then wrist):
//           boi  "1*H*W"  img  <H·W visual ids, row-major>  eof  eoi
//       boa
//       if i < n−1:  <the ids generated at observation i, ending with eoa>
//
// "1*H*W" is ordinary BPE text (Qwen splits digits: "1*25*25" is 7 tokens); its ids are computed
// once at start-up from the text tokenizer and passed in. Every other id comes from the VocabLayout.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/vocab.h"

namespace svla::runtime {

inline constexpr int kPromptMaxViews = 4;

// One view's image block: its code grid and the ids of its "1*H*W" text.
struct ImageBlockSpec {
    int code_height = 0, code_width = 0;
    std::vector<int32_t> meta_ids;
    int codes() const { return code_height * code_width; }
};

// One observation of the window: each view's codes (code_height × code_width, row-major, VQ codes
// 0..visual_count−1), and the ids generated after it (ignored for the newest observation).
struct PromptObservation {
    const int32_t* codes[kPromptMaxViews] = {};
    std::span<const int32_t> generated;
};

class PromptBuilder {
public:
    static Result<PromptBuilder> create(const VocabLayout& vocab, std::span<const ImageBlockSpec> views);

    int n_views() const { return n_views_; }
    // boi, meta, img, codes, eof, eoi.
    int image_block_length(int view) const;
    // Every view's block, then boa.
    int observation_length() const;
    // The whole prompt for a window (instruction ids include bos).
    int64_t prompt_length(std::span<const int32_t> instruction, std::span<const PromptObservation> window) const;

    // Writes the prompt into `out`; returns its length. Fails (writing nothing useful) when `out` is
    // too short, a code is outside the codebook, or a generated span of a past observation is empty.
    Result<int> build(std::span<const int32_t> instruction, std::span<const PromptObservation> window,
                      std::span<int32_t> out) const;
    // One observation's blocks and boa at `out` (observation_length() ids).
    Status write_observation(const PromptObservation& obs, std::span<int32_t> out) const;

    const VocabLayout& vocab() const { return vocab_; }
    const ImageBlockSpec& view(int v) const { return views_[v]; }

private:
    VocabLayout vocab_;
    int n_views_ = 0;
    ImageBlockSpec views_[kPromptMaxViews];
};

}  // namespace svla::runtime
