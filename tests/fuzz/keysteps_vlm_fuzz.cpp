// Fuzz target: svla-keysteps vlm-apply's response validation on hostile text. Whatever the text, a
// response is either refused (kept_rows empty) or accepted with kept rows that are candidates, in
// the candidates' order, without repeats. Seeds in tests/fuzz/corpus/keysteps_vlm/.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "tools/keysteps/vlm.h"

using namespace svla::tools::keysteps;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    // Byte 0: how many candidates (rows 3, 4, 7, 8, ...), byte 1: allow_empty; the rest is the response.
    if (size < 2) return 0;
    std::vector<int64_t> candidates;
    for (int i = 0; i < data[0] % 16; ++i) candidates.push_back(3 + i + (i >= 2 ? 2 : 0));
    std::string text(reinterpret_cast<const char*>(data + 2), size - 2);
    ResponseCheck r = check_vlm_response(text, candidates, data[1] & 1);
    if (r.error != ResponseError::kNone) {
        if (!r.kept_rows.empty() || r.message.empty()) __builtin_trap();
        return 0;
    }
    size_t pos = 0;
    for (int64_t row : r.kept_rows) {
        auto at = std::find(candidates.begin() + static_cast<long>(pos), candidates.end(), row);
        if (at == candidates.end()) __builtin_trap();  // not a candidate, repeated or out of order
        pos = static_cast<size_t>(at - candidates.begin()) + 1;
    }
    return 0;
}
