// svla tools — SmoothQuant applied to a Llama model image (quant/smooth.h has the idea).
//
//   calibrate()     runs the image's own decoder over calibration prompts and records the range of
//                   every product input, per channel;
//   smooth_image()  writes an fp32 image that computes the same function in exact arithmetic, with
//                   each product input divided per channel by s and the weights reading it
//                   multiplied by s:
//                     attn_in (q, k, v)  ÷ into input_layernorm,           × into q, k, v columns
//                     attn_out (o)       ÷ into v's rows (one s per KV head, shared by its query heads),
//                                                                          × into o's columns
//                     ffn_in (gate, up)  ÷ into post_attention_layernorm,  × into gate, up columns
//                     gated (down)       ÷ into up's rows,                 × into down's columns
//                     head_in            ÷ into the final norm,            × into lm_head (untied only)
// The result is then quantised as usual (requantize_image); svla-convert --smooth does both.
#pragma once

#include <cstdint>
#include <vector>

#include "quant/smooth.h"
#include "runtime/decoder.h"
#include "runtime/model_image.h"

namespace svla::tools {

constexpr float kDefaultSmoothAlpha = 0.5f;

// Prefills each prompt and continues greedily for `steps` tokens, observing every product input.
Result<quant::ActivationRanges> calibrate(const runtime::ModelImage& image, const std::vector<std::vector<int32_t>>& prompts,
                                          int steps, const runtime::ParallelFor& parallel);

Status smooth_image(const runtime::ModelImage& src, const quant::ActivationRanges& ranges, float alpha,
                    runtime::ModelImageWriter* out);

}  // namespace svla::tools
