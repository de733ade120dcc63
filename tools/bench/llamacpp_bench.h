// svla-bench --llamacpp SVM,GGUF,PROMPT,DECODE: svla beside llama.cpp — the runtime a user would pick
// instead — on the same model, in the same run. llama.cpp is npm's node-llama-cpp with its prebuilt
// CPU build (pinned in tests/peers/package.json, installed by tools/deps/install.sh test), driven by
// tools/bench/llamacpp_peer.mjs. The GGUF is Q8_0 (tools/bench/gguf_q8.py) and the svla image is its
// `svla-convert --gguf … --quant int8-g32` conversion (the blocks kept value for value), so both
// runtimes multiply by the same weights.
//
// For every thread count 1..N: prefill tokens/s (PROMPT ids from position 0, one batch) and decode
// tokens/s (DECODE greedy steps after it), best of `repeats`, svla first and then llama.cpp, each with
// the load average beside it; and the shares of the limits measured in the same run:
//   decode roofline  = the weight bytes a step streams (the svla image's, embedding table excluded)
//                      / read bandwidth at that thread count;
//   prefill roofline = 2 · matrix parameters · PROMPT / the int8 peak at that thread count
//                      (attention and the one head product left out: a floor, not an estimate).
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "kernels/base/status.h"
#include "runtime/model_image.h"
#include "runtime/thread_pool.h"
#include "tools/measure/limits.h"

namespace svla::tools::bench {

struct LlamacppModel {
    std::string svm, gguf;
    int prompt = 128, decode = 32;
};

// "SVM,GGUF,PROMPT,DECODE" (PROMPT and DECODE optional).
Result<LlamacppModel> parse_llamacpp_model(const std::string& spec);

struct LlamacppBenchOptions {
    std::vector<LlamacppModel> models;
    std::string peer = "tools/bench/llamacpp_peer.mjs";
    std::string node = "node";
    int max_threads = 2;
    int repeats = 3;
    runtime::Residency residency = runtime::Residency::kMapped;
};

// Prints a table; returns the records ("kernel": "llamacpp_side_by_side", one per model × threads).
// An error when a model does not open or the peer does not run: never a quiet skip.
Result<nlohmann::json> run_llamacpp_bench(const LlamacppBenchOptions& o, const measure::Limits& limits,
                                          runtime::ThreadPool* const* pools);

}  // namespace svla::tools::bench
