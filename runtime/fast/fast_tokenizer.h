// svla FAST — the FAST action tokenizer (Pertsch et al. 2025) as UniVLA and StructVLA use it.
//
// A FAST tokenizer folder holds tokenizer.json (a Hugging Face byte-level BPE) and processor_config.json
// (scale, min_token, vocab_size). FastTokenizer is built from the bytes of those two files (the policy
// keeps them as blobs of the model image). It encodes action chunks (offline: tools, tests, fitting
// checks) and holds the tables FastDecoder (fast_decoder.h) uses once per policy step.
//
// Encode, exactly as UniversalActionProcessor.__call__ + PreTrainedTokenizerFast (docs/model-formats.md §4.3–4.4):
//   1. DCT-II orthonormal along time, × scale, round half to even (std::nearbyint, as np.around);
//   2. flatten frequency-major (k outer, d inner); code point = max(q − min_token, 0), no upper clamp;
//   3. split the string with the ByteLevel pattern in Oniguruma (its \s includes U+0085);
//   4. map each UTF-8 byte of each word through GPT-2's bytes_char table; a symbol missing from the
//      vocab is dropped silently (no unk, no byte fallback — the Bridge vocab lacks 31 bytes);
//   5. merge by merges-list rank, lowest first, leftmost on ties (the shared core, runtime/text/bpe_merge.h).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/text/bpe_merge.h"
#include "runtime/text/byte_string_index.h"
#include "runtime/text/split_regex.h"

namespace svla::runtime::fast {

// An action chunk: `horizon` time steps (K) of `dim` action values (D), stored row-major (t outer).
struct ChunkShape {
    uint32_t horizon = 0;
    uint32_t dim = 0;
    uint32_t values() const { return horizon * dim; }
};
// Largest chunk svla accepts (K·D); UniVLA's are 10×7 and 5×7.
inline constexpr uint32_t kMaxChunkValues = 4096;
Status check_shape(ChunkShape shape);

// processor_config.json.
struct FastConfig {
    double scale = 0;
    int32_t min_token = 0;
    uint32_t vocab_size = 0;
};

class FastTokenizer {
public:
    static Result<FastTokenizer> load(std::string_view tokenizer_json, std::string_view processor_config_json);

    const FastConfig& config() const { return config_; }
    uint32_t vocab_size() const { return static_cast<uint32_t>(vocab_.size()); }

    // Step 1–2 of encode: the integer DCT coefficients q, frequency-major (coefficients[k*dim + d]).
    Status quantise(std::span<const double> chunk, ChunkShape shape, std::span<int32_t> coefficients) const;
    // Step 2's code points: max(q − min_token, 0).
    Status code_points(std::span<const int32_t> coefficients, std::vector<char32_t>* out) const;
    // Steps 3–5: the BPE stage, code points → FAST ids (appended).
    Status encode_code_points(std::span<const char32_t> code_points, std::vector<uint32_t>* ids) const;
    // The whole encode of a normalised chunk (row-major, t outer).
    Result<std::vector<uint32_t>> encode(std::span<const double> chunk, ChunkShape shape) const;

    // The vocab string of a token (UTF-8 of its byte-level characters).
    std::string_view token_text(uint32_t id) const { return vocab_.at(id); }
    // The bytes the ByteLevel decoder gives for a token: each character mapped back through bytes_char,
    // or — for a "raw-alphabet" token with a character outside that table — the token's own UTF-8.
    std::string_view token_bytes(uint32_t id) const {
        return {decoded_.data() + decoded_offsets_[id], decoded_offsets_[id + 1] - decoded_offsets_[id]};
    }

private:
    friend struct FastTokenizerLoader;
    void encode_word(std::string_view word, std::vector<text::BpeSymbol>* symbols,
                     std::vector<text::BpeMerge>* pending, std::vector<uint32_t>* ids) const;

    FastConfig config_;
    text::ByteStringIndex vocab_;              // index = FAST id
    std::string decoded_;                      // token_bytes(id) = decoded_[offsets[id], offsets[id+1])
    std::vector<uint32_t> decoded_offsets_;
    uint32_t byte_symbol_[256] = {};           // id of the byte-level character of each byte, or kAbsent
    std::unordered_map<uint64_t, text::BpeMerge> merges_;  // (left id << 32 | right id) → rank, merged id
    text::SplitRegex split_;
};

}  // namespace svla::runtime::fast
