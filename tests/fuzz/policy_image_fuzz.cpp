// Fuzz target: the policy's reading of a model image — the vocabulary layout (vocab.*, fast.lm_*)
// and the policy description (policy.*) — and, when both parse, a prompt built from them. Any input
// either fails with an error or gives a layout that validate() accepts and a prompt whose every id
// lies inside the vocabulary. Checksums are not verified, so the fuzzer reaches the keys.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "runtime/model_image.h"
#include "runtime/policy_config.h"
#include "runtime/prompt.h"
#include "runtime/vocab.h"

using namespace svla::runtime;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    OpenOptions options;
    options.verify_checksums = false;
    auto img = ModelImage::from_memory(data, size, options);
    if (!img.ok()) return 0;
    auto vocab = VocabLayout::from_image(*img);
    auto config = PolicyConfig::from_image(*img);
    if (!vocab.ok() || !config.ok()) return 0;
    if (!vocab->validate().ok() || !config->validate().ok()) std::abort();  // from_image validated both
    // One observation per view at a small grid (the image's sizes may be up to 4096² pixels).
    std::vector<ImageBlockSpec> views(static_cast<size_t>(config->n_views));
    for (int v = 0; v < config->n_views; v++) {
        views[static_cast<size_t>(v)].code_height = 1 + config->view_height[v] % 5;
        views[static_cast<size_t>(v)].code_width = 1 + config->view_width[v] % 5;
        views[static_cast<size_t>(v)].meta_ids = {16, 9, 16};
    }
    auto builder = PromptBuilder::create(*vocab, views);
    if (!builder.ok()) return 0;
    std::vector<int32_t> codes(25);
    for (size_t i = 0; i < codes.size(); i++) codes[i] = static_cast<int32_t>(i % vocab->visual_count);
    PromptObservation window[2];
    for (int v = 0; v < config->n_views; v++) window[0].codes[v] = window[1].codes[v] = codes.data();
    const int32_t generated[2] = {vocab->action_lm_first(), vocab->eoa};
    window[0].generated = generated;
    const int32_t instruction[1] = {vocab->bos};
    std::vector<int32_t> out(static_cast<size_t>(builder->prompt_length(instruction, window)));
    auto n = builder->build(instruction, window, out);
    if (!n.ok()) std::abort();  // sized exactly, valid codes: building cannot fail
    for (int32_t id : out)
        if (id < 0 || id >= vocab->vocab_size) std::abort();
    return 0;
}
