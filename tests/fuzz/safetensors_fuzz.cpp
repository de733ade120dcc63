// Fuzz target: the safetensors reader (tools/convert/safetensors.h). Any input is refused or parsed
// into tensors whose bytes lie inside the input.
#include <cstddef>
#include <cstdint>

#include "tools/convert/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    auto f = svla::tools::SafetensorsFile::parse(data, size);
    if (!f.ok()) return 0;
    uint64_t sink = 0;
    for (const auto& t : f->tensors()) {
        if (t.size) sink += t.data[0] + t.data[t.size - 1];
        if (auto s = svla::tools::spec_of(t); s.ok()) sink += static_cast<uint64_t>(s->shape.elements());
    }
    volatile uint64_t observed = sink;
    (void)observed;
    return 0;
}
