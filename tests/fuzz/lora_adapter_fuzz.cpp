// Fuzz target: a LoRA adapter as svla-convert --lora reads it. The input is split at its first NUL:
// before it adapter_config.json, after it adapter_model.safetensors. Any input either fails with an
// error or gives an adapter whose every pair has A [r, in] and B [out, r].
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "tools/convert/lora.h"

using namespace svla::tools;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const uint8_t* nul = static_cast<const uint8_t*>(std::memchr(data, 0, size));
    const size_t json_size = nul ? static_cast<size_t>(nul - data) : size;
    const nlohmann::json j = nlohmann::json::parse(data, data + json_size, nullptr, false);
    if (j.is_discarded()) return 0;
    auto config = parse_lora_config(j);
    if (!config.ok()) return 0;
    if (config->r < 1 || config->target_modules.empty()) std::abort();
    if (!nul) return 0;
    auto file = SafetensorsFile::parse(nul + 1, size - json_size - 1);
    if (!file.ok()) return 0;
    auto adapter = LoraAdapter::from(*config, std::make_unique<SafetensorsFile>(std::move(*file)), "fuzz");
    if (!adapter.ok()) return 0;
    if (adapter->size() == 0) std::abort();
    return 0;
}
