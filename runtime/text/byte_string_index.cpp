#include "runtime/text/byte_string_index.h"

namespace svla::runtime::text {

uint64_t ByteStringIndex::hash(std::string_view s) {
    // FNV-1a, 64-bit: tokens are short, and this is simple and stable across platforms.
    uint64_t h = 0xcbf29ce484222325ull;
    for (unsigned char c : s) {
        h ^= c;
        h *= 0x100000001b3ull;
    }
    return h ^ (h >> 29);
}

void ByteStringIndex::reserve(size_t count, size_t bytes) {
    arena_.reserve(bytes);
    offsets_.reserve(count + 1);
    size_t want = 16;
    while (want < 2 * count) want *= 2;  // load factor at most 1/2
    if (want > slots_.size()) {
        slots_.assign(want, 0);
        for (uint32_t i = 0; i < size(); i++) {
            size_t mask = slots_.size() - 1;
            size_t pos = hash(at(i)) & mask;
            while (slots_[pos] != 0) pos = (pos + 1) & mask;
            slots_[pos] = i + 1;
        }
    }
}

void ByteStringIndex::grow() { reserve(slots_.empty() ? 8 : slots_.size(), arena_.size()); }

uint32_t ByteStringIndex::find(std::string_view s) const {
    if (slots_.empty()) return kAbsent;
    size_t mask = slots_.size() - 1;
    for (size_t pos = hash(s) & mask;; pos = (pos + 1) & mask) {
        uint32_t slot = slots_[pos];
        if (slot == 0) return kAbsent;
        if (at(slot - 1) == s) return slot - 1;
    }
}

bool ByteStringIndex::add(std::string_view s) {
    if (2 * (size() + 1) > slots_.size()) grow();
    size_t mask = slots_.size() - 1;
    size_t pos = hash(s) & mask;
    for (; slots_[pos] != 0; pos = (pos + 1) & mask) {
        if (at(slots_[pos] - 1) == s) return false;
    }
    uint32_t index = static_cast<uint32_t>(size());
    arena_.append(s);
    offsets_.push_back(static_cast<uint32_t>(arena_.size()));
    slots_[pos] = index + 1;
    if (s.size() > max_length_) max_length_ = s.size();
    return true;
}

}  // namespace svla::runtime::text
