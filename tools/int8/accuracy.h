// svla tools — how close each int8 scheme comes to the fp32 model (svla-accuracy).
//
// For a reference image (fp32, or any dtype the decoder reads) and a set of prompts (token ids):
// the reference decoder prefills each prompt and continues greedily for `steps` tokens, keeping its
// logits at every step. Each int8 twin (the reference re-quantised in memory, tools/convert's
// requantize_image) then
//  * is fed the same tokens (teacher forcing) and its logits are compared at the same positions:
//    top-1 agreement, max and mean |Δ logit|, KL(p_fp32 ‖ p_int8)  (quant/accuracy.h);
//  * runs greedily on its own from the same prompt: its tokens against the reference's, position by
//    position, and the length of the common prefix.
// Prefill (m > 1: the int8 GEMM) makes the first logits of each prompt, decode (the GEMV) the rest.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "kernels/base/status.h"
#include "quant/accuracy.h"
#include "quant/int8.h"
#include "runtime/model_image.h"
#include "runtime/parallel.h"

namespace svla::tools {

struct AccuracyOptions {
    std::vector<quant::Scheme> schemes{quant::Scheme::kInt8, quant::Scheme::kInt8G32, quant::Scheme::kInt8G64,
                                       quant::Scheme::kInt8G128};
    int steps = 64;                  // greedy tokens per prompt
    runtime::ParallelFor parallel;   // for the decoders
    // The image the int8 twins are quantised from (a SmoothQuant-ed copy of the reference, say);
    // null: the reference itself.
    const runtime::ModelImage* quantize_from = nullptr;
};

struct SchemeAccuracy {
    quant::Scheme scheme = quant::Scheme::kInt8;
    quant::LogitStats logits;                      // teacher-forced, every step of every prompt
    int64_t free_tokens = 0, free_identical = 0;   // free-running greedy: compared, identical at the same position
    int shortest_common_prefix = 0;                // over prompts: leading generated tokens equal to the reference's
    std::vector<std::vector<int32_t>> generated;   // per prompt, its own greedy tokens
    uint64_t image_bytes = 0;
};

struct AccuracyReport {
    std::vector<std::vector<int32_t>> reference;   // per prompt, the reference's greedy tokens
    std::vector<SchemeAccuracy> schemes;
};

// A prompt file: one prompt per line; '#' starts a comment line. With a llama2.c tokenizer in the
// image a line is text, encoded with BOS as run.c does (an empty line: BOS alone); a line
// "ids:1,2,3" — or any line when the image has no such tokenizer — is token ids.
Result<std::vector<std::vector<int32_t>>> read_prompts(const std::string& path, const runtime::ModelImage& image,
                                                       std::vector<std::string>* lines = nullptr);

Result<AccuracyReport> measure_accuracy(const runtime::ModelImage& reference, const std::vector<std::vector<int32_t>>& prompts,
                                        const AccuracyOptions& options);

}  // namespace svla::tools
