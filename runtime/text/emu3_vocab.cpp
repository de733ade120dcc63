#include "runtime/text/emu3_vocab.h"

#include <cstdio>

namespace svla::runtime::text {

std::vector<SpecialToken> emu3_special_tokens() {
    std::vector<SpecialToken> out;
    out.reserve(emu3::kVocabSize - emu3::kQwenRankCount);
    uint32_t id = emu3::kEndOfText;
    for (const char* s : {"<|endoftext|>", "<|im_start|>", "<|im_end|>"}) out.push_back({s, id++});
    char buf[40];
    for (uint32_t k = 0; k < emu3::kExtraCount; k++) {
        std::snprintf(buf, sizeof buf, "<|extra_%u|>", k);
        out.push_back({buf, id++});
    }
    for (const char* s : {"<|image token|>", "<|image start|>", "<|image end|>"}) out.push_back({s, id++});
    // Emu3 processing_emu3.py: "<|visual token {token_id:0>6d}|>".
    for (uint32_t n = 0; n < emu3::kVisualCount; n++) {
        std::snprintf(buf, sizeof buf, "<|visual token %06u|>", n);
        out.push_back({buf, id++});
    }
    return out;
}

}  // namespace svla::runtime::text
