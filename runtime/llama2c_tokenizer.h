// svla runtime — the llama2.c tokenizer (tokenizer.bin / tok512.bin): SentencePiece-style BPE by
// merge score with byte fallback, exactly as karpathy/llama2.c's run.c encodes and decodes.
//
// File: int32 max_token_length, then per token float32 score, int32 length, the bytes. The token
// count is not in the file; it is the model's vocabulary size. Ids 3..258 are the byte pieces
// <0x00>..<0xFF>. A model image carries the file as the blob "tokenizer.llama2c".
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/model_image.h"

namespace svla::runtime {

class Llama2cTokenizer {
public:
    // Parses a tokenizer file of exactly vocab_size tokens.
    static Result<Llama2cTokenizer> parse(const uint8_t* data, size_t size, int vocab_size, int bos_id = 1, int eos_id = 2);
    // From a model image: blob tokenizer.llama2c, arch.vocab_size, vocab.bos_id, vocab.eos_id.
    static Result<Llama2cTokenizer> from_image(const ModelImage& image);
    // The file for these pieces and scores (max_token_length = the longest piece).
    static std::vector<uint8_t> serialize(const std::vector<std::string>& pieces, const std::vector<float>& scores);

    // run.c's encode(): optional BOS, a dummy-prefix " " for non-empty text, one token per UTF-8
    // code point (unknown code points as byte tokens: byte + 3), then repeatedly the adjacent pair
    // whose merge has the highest score (leftmost on ties), optional EOS.
    Status encode(std::string_view text, bool bos, bool eos, std::vector<int32_t>* out) const;

    // run.c's decode(): token's piece; after BOS one leading space is dropped; a piece "<0xHH>"
    // (as run.c's sscanf("<0x%02hhX>") reads it) is the single byte HH.
    std::string_view decode(int prev_token, int token) const;
    // run.c's safe_printf() rule: print a piece unless it is empty or a single byte that is neither
    // printable nor whitespace (C locale).
    static bool is_safe_to_print(std::string_view piece);

    int vocab_size() const { return static_cast<int>(offsets_.size()) - 1; }
    int bos_id() const { return bos_id_; }
    int eos_id() const { return eos_id_; }
    uint32_t max_token_length() const { return max_token_length_; }
    std::string_view piece(int id) const {
        return std::string_view(text_).substr(offsets_[static_cast<size_t>(id)],
                                               offsets_[static_cast<size_t>(id) + 1] - offsets_[static_cast<size_t>(id)]);
    }
    float score(int id) const { return scores_[static_cast<size_t>(id)]; }

private:
    Llama2cTokenizer() = default;
    int lookup(std::string_view s) const;

    std::string text_;               // all pieces, concatenated
    std::vector<uint32_t> offsets_;  // piece i is text_[offsets_[i], offsets_[i+1])
    std::vector<float> scores_;
    std::unordered_map<std::string_view, int> ids_;  // piece → lowest id with that piece
    uint32_t max_token_length_ = 0;
    int bos_id_ = 1, eos_id_ = 2;
};

}  // namespace svla::runtime
