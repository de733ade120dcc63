#include "runtime/fast/lm_ids.h"

namespace svla::runtime::fast {

namespace {
constexpr int64_t kMaxLmId = 0x7FFFFFFF;
}

Result<LmIdMap> LmIdMap::create(uint32_t base, LmDirection direction, uint32_t fast_vocab_size) {
    if (fast_vocab_size == 0) return Error(ErrorCode::kInvalidArgument, "LM id map: FAST vocab size is 0");
    if (direction != LmDirection::kDown && direction != LmDirection::kUp) {
        return Error(ErrorCode::kInvalidArgument, "LM id map: direction must be down (-1) or up (+1)");
    }
    LmIdMap m;
    m.base_ = base;
    m.direction_ = static_cast<int>(direction);
    m.vocab_ = fast_vocab_size;
    int64_t far = m.base_ + m.direction_ * (int64_t{fast_vocab_size} - 1);
    if (far < 0 || far > kMaxLmId || m.base_ > kMaxLmId) {
        return Error::make(ErrorCode::kInvalidArgument,
                           "LM id map: base %u %s %u FAST ids leaves the LM id range 0..%lld", base,
                           m.direction_ < 0 ? "minus" : "plus", fast_vocab_size, static_cast<long long>(kMaxLmId));
    }
    m.first_ = static_cast<uint32_t>(m.direction_ < 0 ? far : m.base_);
    m.last_ = static_cast<uint32_t>(m.direction_ < 0 ? m.base_ : far);
    return m;
}

Result<uint32_t> LmIdMap::to_lm(uint32_t fast_id) const {
    if (fast_id >= vocab_) {
        return Error::make(ErrorCode::kInvalidArgument, "FAST id %u is outside the vocabulary (0..%u)", fast_id, vocab_ - 1);
    }
    return static_cast<uint32_t>(base_ + direction_ * int64_t{fast_id});
}

Result<uint32_t> LmIdMap::to_fast(uint32_t lm_id) const {
    if (!is_action(lm_id)) {
        int64_t fast = (int64_t{lm_id} - base_) * direction_;
        return Error::make(ErrorCode::kCorrupt,
                           "LM token %u is not an action token: it would be FAST id %lld, but FAST ids 0..%u are LM ids "
                           "%u..%u",
                           lm_id, static_cast<long long>(fast), vocab_ - 1, first_, last_);
    }
    return static_cast<uint32_t>((int64_t{lm_id} - base_) * direction_);
}

Status LmIdMap::to_fast(std::span<const uint32_t> lm, std::span<uint32_t> fast) const {
    if (fast.size() < lm.size()) {
        return Error::make(ErrorCode::kInvalidArgument, "LM→FAST: output holds %zu ids, input has %zu", fast.size(),
                           lm.size());
    }
    for (size_t i = 0; i < lm.size(); i++) {
        Result<uint32_t> id = to_fast(lm[i]);
        if (!id.ok()) return id.error().with_context("generated token %zu", i);
        fast[i] = *id;
    }
    return {};
}

}  // namespace svla::runtime::fast
