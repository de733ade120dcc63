// svla text — a frozen-after-load set of byte strings numbered 0, 1, 2, … in insertion order.
//
// Token vocabularies are this: the Qwen ranks (151 643 byte strings, index = rank = id), the FAST
// vocabularies (index = id), the Emu3 special-token names. All strings live in one arena and the hash
// table is open addressing over 32-bit slots, so loading the Qwen file makes a handful of allocations
// rather than one per token, and lookups never allocate.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace svla::runtime::text {

class ByteStringIndex {
public:
    static constexpr uint32_t kAbsent = 0xFFFFFFFFu;

    // Capacity hints for a known count of strings and total bytes.
    void reserve(size_t count, size_t bytes);
    // Adds `s` as index size(); returns false (and adds nothing) when `s` is already present.
    bool add(std::string_view s);
    // The index of `s`, or kAbsent.
    uint32_t find(std::string_view s) const;
    std::string_view at(uint32_t index) const {
        return {arena_.data() + offsets_[index], offsets_[index + 1] - offsets_[index]};
    }
    size_t size() const { return offsets_.size() - 1; }
    size_t max_length() const { return max_length_; }

private:
    static uint64_t hash(std::string_view s);
    void grow();

    std::string arena_;
    std::vector<uint32_t> offsets_{0};  // string i is arena_[offsets_[i], offsets_[i+1])
    std::vector<uint32_t> slots_;       // index + 1, 0 = empty; size a power of two
    size_t max_length_ = 0;
};

}  // namespace svla::runtime::text
