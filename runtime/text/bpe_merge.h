// svla text — the rank-ordered byte-pair merge shared by both BPE tokenizers.
//
// Qwen's tiktoken and Hugging Face's BPE (FAST) differ in where a pair's rank comes from — tiktoken
// ranks the concatenated bytes, HF ranks the pair in its merges list — but not in how merging runs:
// repeatedly merge the adjacent pair with the lowest rank, the leftmost one on ties, until no adjacent
// pair has a rank. (tiktoken's _byte_pair_merge scans for the first minimum; HF's merge_all pops a heap
// ordered by (rank, position); both give the same merges.) Each tokenizer supplies merge_of().
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace svla::runtime::text {

inline constexpr uint32_t kNoMerge = 0xFFFFFFFFu;

// A symbol of a word being merged: the token id it stands for and the bytes [begin, end) of the word
// it covers.
struct BpeSymbol {
    uint32_t id;
    uint32_t begin;
    uint32_t end;
};

// What merging two adjacent symbols gives: its priority (lower merges first; kNoMerge: no merge) and
// the id of the merged symbol.
struct BpeMerge {
    uint32_t rank = kNoMerge;
    uint32_t id = 0;
};

// Merges `symbols` in place. merge_of(const BpeSymbol& left, const BpeSymbol& right) -> BpeMerge.
// `pending` is scratch (pending[i] is the merge of symbols i and i+1); both vectors keep their
// capacity, so a caller that reuses them allocates only while they grow.
template <class MergeOf>
void bpe_merge(std::vector<BpeSymbol>& symbols, std::vector<BpeMerge>& pending, const MergeOf& merge_of) {
    size_t n = symbols.size();
    if (n < 2) return;
    pending.resize(n - 1);
    for (size_t i = 0; i + 1 < n; i++) pending[i] = merge_of(symbols[i], symbols[i + 1]);
    while (n > 1) {
        size_t best = n;
        uint32_t best_rank = kNoMerge;
        for (size_t i = 0; i + 1 < n; i++) {
            if (pending[i].rank < best_rank) {
                best_rank = pending[i].rank;
                best = i;
            }
        }
        if (best == n) break;
        symbols[best] = {pending[best].id, symbols[best].begin, symbols[best + 1].end};
        symbols.erase(symbols.begin() + static_cast<ptrdiff_t>(best) + 1);
        pending.erase(pending.begin() + static_cast<ptrdiff_t>(best));
        n--;
        // Only the pairs that touch the merged symbol change.
        if (best + 1 < n) pending[best] = merge_of(symbols[best], symbols[best + 1]);
        if (best > 0) pending[best - 1] = merge_of(symbols[best - 1], symbols[best]);
    }
}

}  // namespace svla::runtime::text
