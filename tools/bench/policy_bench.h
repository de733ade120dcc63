// svla-bench — the policy section: a StructVLA policy step's stage timings, and the decoder's
// per-layer prefill and decode figures beside their rooflines from the limits measured in the same run.
//
//   svla-bench --policy libero-tiny.svm [--data DIR]     steps on real JPEGs (BridgeData frames) until
//                                                        the history window is full and slides; the
//                                                        stages of the full-window steps (min, median)
//   svla-bench --policy-layers libero-8b.svm             one prefill batch and one decode token of the
//                                                        LM; per layer, against
//      decode roofline   = weight bytes of a layer / read bandwidth (a decode step reads every weight once)
//      prefill roofline  = 2 · parameters of a layer · tokens / int8 peak (compute bound)
// Neither runs unless asked for (not in --quick): the full-size model takes minutes to write and
// seconds per decoded token here.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "runtime/model_image.h"
#include "runtime/thread_pool.h"
#include "tools/measure/limits.h"

namespace svla::tools::bench {

// Machine limits and peer libraries, measured beside svla's figures (tools/measure/).
using measure::Limits;

struct PolicyBenchOptions {
    std::string policy_model;   // a policy image (svla-convert --synthetic libero-tiny)
    std::string layers_model;   // a Llama image at full size (svla-convert --synthetic libero-8b or emu3-8b)
    std::string data_dir;       // tests/data (camera frames)
    int steps = 8;              // policy steps
    int prefill_tokens = 32;    // the prefill batch timed for the per-layer figures
    int threads = 1;
    runtime::Residency residency = runtime::Residency::kHugePages;  // of both images
};

// Runs what the options ask for, prints tables, returns the JSON section ({"policy_step": …, "layers": …}).
nlohmann::json run_policy_bench(const PolicyBenchOptions& o, const Limits& limits, runtime::ThreadPool* pool);

}  // namespace svla::tools::bench
