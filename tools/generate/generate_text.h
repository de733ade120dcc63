// svla tools — text generation as karpathy/llama2.c's run.c does it (its generate()): the prompt is
// encoded with BOS, each prompt token after the first is forced and printed, then tokens are sampled
// until `steps` forward passes have run or BOS comes out; each token is printed through run.c's
// decode() and safe_printf() rules, and one "\n" ends the text.
//
// The prompt runs as one prefill (batched; the same numbers as token-by-token decode), the rest one
// token at a time. Output goes to a sink so tests can take it in memory.
#pragma once

#include <cstdint>
#include <string>

#include "runtime/decoder.h"
#include "runtime/llama2c_tokenizer.h"
#include "runtime/sampler.h"

namespace svla::tools {

struct TextSink {
    void* ctx = nullptr;
    void (*write)(void* ctx, const char* data, size_t n) = nullptr;
};
TextSink stdout_sink();
TextSink string_sink(std::string* s);

struct GenerateStats {
    int prompt_tokens = 0;   // including BOS
    int steps_run = 0;       // forward passes (run.c's final pos)
    int generated = 0;       // sampled tokens
    double prefill_seconds = 0, decode_seconds = 0;
    double run_c_tok_per_s = 0;  // run.c's figure: (pos − 1) tokens over the time after the first step
};

struct GenerateOptions {
    int steps = 256;
    bool token_by_token_prompt = false;  // run the prompt as single decode steps instead of one prefill
};

// steps is clamped as run.c clamps it: ≤ 0 or above the context → the context length.
Result<GenerateStats> generate_text(runtime::Decoder& decoder, runtime::Sampler& sampler,
                                    const runtime::Llama2cTokenizer& tokenizer, const std::string& prompt,
                                    const GenerateOptions& options, TextSink out);

}  // namespace svla::tools
