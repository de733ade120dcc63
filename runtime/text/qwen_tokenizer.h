// svla text — Emu3's text tokenizer: Qwen's tiktoken-style byte-level BPE plus Emu3's special tokens.
//
// Reproduces Emu3Tokenizer.tokenize (Emu3: emu3/mllm/tokenization_emu3.py), which is
//   tiktoken.Encoding(pat_str=Qwen's pattern, mergeable_ranks, special_tokens)
//       .encode(unicodedata.normalize("NFC", text), allowed_special="all")
// so: NFC first (utf8proc); literal "<|...|>" strings that name a special token become that id; the text
// between them is split with Qwen's pattern (Oniguruma), and each piece is either a whole rank or
// rank-merged from its bytes (the shared BPE core).
//
// Invalid UTF-8 input is an error (kInvalidArgument naming the fault and byte offset), never
// silently replaced: an instruction that arrives garbled should be rejected, not guessed at. (Python
// strings cannot hold invalid UTF-8, so the reference has no behaviour to match here.)
//
// Loading builds everything from a byte buffer (the policy keeps the file as a blob of the model image);
// encode allocates and is meant for start-up and prompt building, not for the per-token loop.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/text/byte_string_index.h"
#include "runtime/text/emu3_vocab.h"
#include "runtime/text/split_regex.h"

namespace svla::runtime::text {

class QwenTokenizer {
public:
    // `tiktoken_file`: one token per line, "<base64 of the token's bytes> <rank>", LF or CRLF line
    // ends, ranks 0..N-1 each exactly once, all 256 single bytes present. `specials`: each of the form
    // "<|...|>" with no "|>" inside, ids at or above N and distinct.
    static Result<QwenTokenizer> load(std::string_view tiktoken_file, std::span<const SpecialToken> specials);
    // The same with Emu3's 32 979 special tokens (ids 151643..184621).
    static Result<QwenTokenizer> load_emu3(std::string_view tiktoken_file);

    // Appends the ids of `utf8` to *ids.
    Status encode(std::string_view utf8, std::vector<uint32_t>* ids) const;
    Result<std::vector<uint32_t>> encode(std::string_view utf8) const;
    // Appends the bytes of the tokens (special tokens as their text). Ids split mid-character give bytes
    // that are not UTF-8 on their own, as in tiktoken's decode_bytes.
    Status decode(std::span<const uint32_t> ids, std::string* bytes) const;

    uint32_t rank_count() const { return static_cast<uint32_t>(ranks_.size()); }
    uint32_t vocab_size() const { return vocab_size_; }
    // The id of a special token's text, e.g. "<|extra_199|>" -> 151845.
    Result<uint32_t> special_id(std::string_view text) const;
    // A rank's bytes; empty for ids that are not ranks.
    std::string_view rank_bytes(uint32_t id) const { return id < rank_count() ? ranks_.at(id) : std::string_view(); }

private:
    Status encode_ordinary(std::string_view segment, std::vector<uint32_t>* ids) const;
    void encode_piece(std::string_view piece, std::vector<uint32_t>* ids) const;

    ByteStringIndex ranks_;                  // index = rank = id
    uint32_t byte_rank_[256] = {};           // rank of each single byte
    ByteStringIndex special_texts_;          // index i ↔ special_ids_[i]
    std::vector<uint32_t> special_ids_;
    std::vector<uint32_t> specials_by_id_;   // special indices sorted by id, for decode
    uint32_t vocab_size_ = 0;
    SplitRegex split_;
};

}  // namespace svla::runtime::text
