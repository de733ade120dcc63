// Fuzz target: the GGUF reader (tools/convert/gguf.h). Any input is refused or parsed into tables
// whose every string, array and tensor can be read without leaving the input.
#include <cstddef>
#include <cstdint>

#include "tools/convert/gguf.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    auto g = svla::tools::GgufFile::parse(data, size);
    if (!g.ok()) return 0;
    uint64_t sink = 0;
    for (const auto& kv : g->kvs()) {
        if (auto s = g->get_string_array(kv.key); s.ok())
            for (auto v : *s) sink += v.size() ? uint8_t(v.back()) : 0;
        if (auto f = g->get_f32_array(kv.key); f.ok()) sink += f->size();
        if (auto s = g->get_string(kv.key); s.ok()) sink += s->size();
        if (auto u = g->get_uint(kv.key); u.ok()) sink += *u;
    }
    for (const auto& t : g->tensors())
        if (t.data && t.size) sink += t.data[0] + t.data[t.size - 1];
    volatile uint64_t observed = sink;
    (void)observed;
    return 0;
}
