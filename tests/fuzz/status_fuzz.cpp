// Smoke target for the fuzz build itself: error formatting with hostile strings and context chains.
#include <cstddef>
#include <cstdint>
#include <string>

#include "kernels/base/status.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    std::string s(reinterpret_cast<const char*>(data), size);
    svla::Error e = svla::Error::make(svla::ErrorCode::kCorrupt, "input: %s", s.c_str());
    for (int i = 0; i < 4; i++) e = e.with_context("layer %d %s", i, s.c_str());
    volatile char sink = e.message()[0];
    (void)sink;
    return 0;
}
