// svla base — a fixed-capacity single-producer single-consumer ring of trivially copyable
// records: the control thread's trace and events go to the observer thread through these. Neither
// side blocks or allocates; a full ring drops the new record and counts it (the control loop never
// waits for a slow disk).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <type_traits>

namespace svla {

template <class T>
class SpscRing {
    static_assert(std::is_trivially_copyable_v<T>, "records are copied as bytes");

public:
    // capacity is rounded up to a power of two; allocates here (start-up) only.
    explicit SpscRing(std::size_t capacity = 1024) {
        std::size_t c = 1;
        while (c < capacity) c <<= 1;
        mask_ = c - 1;
        slots_.reset(new T[c]);
    }
    SpscRing(const SpscRing&) = delete;
    SpscRing& operator=(const SpscRing&) = delete;

    bool push(const T& v) {
        const std::uint64_t head = head_.load(std::memory_order_relaxed);
        if (head - tail_.load(std::memory_order_acquire) > mask_) {
            dropped_.fetch_add(1, std::memory_order_relaxed);
            return false;
        }
        slots_[head & mask_] = v;
        head_.store(head + 1, std::memory_order_release);
        return true;
    }
    bool pop(T* out) {
        const std::uint64_t tail = tail_.load(std::memory_order_relaxed);
        if (tail == head_.load(std::memory_order_acquire)) return false;
        *out = slots_[tail & mask_];
        tail_.store(tail + 1, std::memory_order_release);
        return true;
    }
    std::uint64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }
    std::uint64_t pushed() const { return head_.load(std::memory_order_relaxed); }
    std::size_t capacity() const { return mask_ + 1; }

private:
    std::unique_ptr<T[]> slots_;
    std::size_t mask_ = 0;
    alignas(64) std::atomic<std::uint64_t> head_{0};
    alignas(64) std::atomic<std::uint64_t> tail_{0};
    std::atomic<std::uint64_t> dropped_{0};
};

}  // namespace svla
