// svla text — the layout of Emu3's vocabulary (UniVLA, StructVLA), as named constants.
//
// Source: docs/model-formats.md §1.3, from Emu3: emu3/mllm/tokenization_emu3.py (SPECIAL_TOKENS enumerated
// from SPECIAL_START_ID = 151643) and UniVLA's copy, which names extra_196..199 bot/eot/boa/eoa.
// These are the defaults the tokenizer is built with; the policy stores the ids it uses in the model
// image, so nothing downstream needs to hard-code them.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace svla::runtime::text {

struct SpecialToken {
    std::string text;  // e.g. "<|extra_198|>"
    uint32_t id;
};

namespace emu3 {

inline constexpr uint32_t kQwenRankCount = 151643;  // ids 0..151642 are Qwen BPE ranks
inline constexpr uint32_t kEndOfText = 151643;      // "<|endoftext|>", the pad token
inline constexpr uint32_t kImStart = 151644;
inline constexpr uint32_t kImEnd = 151645;
inline constexpr uint32_t kFirstExtra = 151646;     // "<|extra_k|>" = kFirstExtra + k
inline constexpr uint32_t kExtraCount = 205;
inline constexpr uint32_t kBot = 151842;            // extra_196, begin of thought (UniVLA)
inline constexpr uint32_t kEot = 151843;            // extra_197, end of thought
inline constexpr uint32_t kBoa = 151844;            // extra_198, begin of action
inline constexpr uint32_t kEoa = 151845;            // extra_199, end of action: generation stops here
inline constexpr uint32_t kEol = 151846;            // extra_200, end of image row
inline constexpr uint32_t kEof = 151847;            // extra_201, end of frame
inline constexpr uint32_t kBos = 151849;            // extra_203
inline constexpr uint32_t kEos = 151850;            // extra_204
inline constexpr uint32_t kImg = 151851;            // "<|image token|>"
inline constexpr uint32_t kBoi = 151852;            // "<|image start|>"
inline constexpr uint32_t kEoi = 151853;            // "<|image end|>"
inline constexpr uint32_t kFirstVisual = 151854;    // "<|visual token 000000|>" = VQ code 0
inline constexpr uint32_t kVisualCount = 32768;
inline constexpr uint32_t kVocabSize = 184622;      // = kFirstVisual + kVisualCount

// UniVLA's last_vocab_idx = pad_token_id - 1: FAST id i is written as LM token 151642 - i
// (UniVLA: train/datasets.py, eval wrappers; docs/model-formats.md §3.1).
inline constexpr uint32_t kFastLmBase = kEndOfText - 1;

}  // namespace emu3

// Every Emu3 special token with its id, in id order (151643..184621): endoftext, im_start, im_end,
// extra_0..204, image token/start/end, the 32 768 visual tokens.
std::vector<SpecialToken> emu3_special_tokens();

}  // namespace svla::runtime::text
