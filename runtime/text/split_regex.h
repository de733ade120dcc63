// svla text — the pre-tokenizer split regexes, run by Oniguruma.
//
// Both reference tokenizers split text with a Perl-style backtracking regex before BPE: Hugging Face
// tokenizers runs Oniguruma itself (FAST's ByteLevel pattern), tiktoken runs fancy-regex (Qwen's
// pattern, which needs the (?!\S) lookahead). Oniguruma has the Unicode classes (\p{L}, \p{N}), the
// lookahead, and — the detail that matters for FAST — Unicode \s including U+0085 (NEL).
#pragma once

#include <cstddef>
#include <memory>
#include <string_view>
#include <type_traits>

#include "kernels/base/status.h"

namespace svla::runtime::text {

// Qwen's split pattern (Emu3: emu3/mllm/tokenization_emu3.py PAT_STR). \p{N} is a single digit.
inline constexpr std::string_view kQwenSplitPattern =
    R"((?i:'s|'t|'re|'ve|'m|'ll|'d)|[^\r\n\p{L}\p{N}]?\p{L}+|\p{N}| ?[^\s\p{L}\p{N}]+[\r\n]*|\s*[\r\n]+|\s+(?!\S)|\s+)";
// The GPT-2 pattern of HF tokenizers' ByteLevel pre-tokenizer (byte_level.rs); contractions are
// case-sensitive here.
inline constexpr std::string_view kByteLevelSplitPattern =
    R"('s|'t|'re|'ve|'m|'ll|'d| ?\p{L}+| ?\p{N}+| ?[^\s\p{L}\p{N}]+|\s+(?!\S)|\s+)";

class SplitRegex {
public:
    static Result<SplitRegex> compile(std::string_view pattern);

    // Calls on_match(begin, end) (byte offsets into text) for each successive leftmost match, the
    // way tiktoken's find_iter and the onig crate's find_iter step: the next search starts where the
    // last match ended. The lookahead sees the whole of `text`. Fails only if Oniguruma gives up
    // (its backtracking limit) or the text is not UTF-8 (callers validate first).
    template <class OnMatch>
    Status for_each_match(std::string_view text, OnMatch&& on_match) const {
        using Fn = std::remove_reference_t<OnMatch>;
        return scan(text, [](void* ctx, size_t b, size_t e) { (*static_cast<Fn*>(ctx))(b, e); }, &on_match);
    }

private:
    struct Impl;
    struct ImplDeleter {
        void operator()(Impl* impl) const;
    };
    using MatchFn = void (*)(void* ctx, size_t begin, size_t end);
    Status scan(std::string_view text, MatchFn fn, void* ctx) const;

    std::unique_ptr<Impl, ImplDeleter> impl_;
};

}  // namespace svla::runtime::text
