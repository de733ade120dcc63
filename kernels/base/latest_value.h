// svla base — a lock-free "newest value" handoff between one producer and one consumer thread.
//
// Three preallocated slots (a triple buffer): the producer fills its back slot and publishes it with
// one atomic exchange; the consumer takes the newest published slot with one atomic exchange and
// owns it until its next take. Neither side ever waits or allocates, and an unread value is simply
// replaced by a newer one (counted in overwritten()). This is the handoff from a DDS listener thread
// (or a camera thread) to the control loop or the policy worker.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>

namespace svla {

template <class T>
class LatestValue {
public:
    LatestValue() = default;
    LatestValue(const LatestValue&) = delete;
    LatestValue& operator=(const LatestValue&) = delete;

    // Producer side: the slot to fill, then publish() it.
    T& back() { return slots_[back_]; }
    void publish() {
        const std::uint8_t previous = middle_.exchange(static_cast<std::uint8_t>(back_ | kFresh), std::memory_order_acq_rel);
        if (previous & kFresh) overwritten_.fetch_add(1, std::memory_order_relaxed);
        back_ = previous & kIndex;
        published_.fetch_add(1, std::memory_order_relaxed);
    }

    // Consumer side: true and the newest value when something new was published since the last take.
    const T* take() {
        if (!(middle_.load(std::memory_order_acquire) & kFresh)) return nullptr;
        const std::uint8_t previous = middle_.exchange(front_, std::memory_order_acq_rel);
        front_ = previous & kIndex;
        return &slots_[front_];
    }
    // The value the consumer took last (valid after one successful take()).
    const T& front() const { return slots_[front_]; }

    // For set-up before the threads start (e.g. reserving capacity in every slot).
    std::array<T, 3>& slots() { return slots_; }

    std::uint64_t published() const { return published_.load(std::memory_order_relaxed); }
    std::uint64_t overwritten() const { return overwritten_.load(std::memory_order_relaxed); }

private:
    static constexpr std::uint8_t kIndex = 0x3, kFresh = 0x4;
    std::array<T, 3> slots_{};
    std::uint8_t back_ = 0;                // producer-owned
    std::atomic<std::uint8_t> middle_{1};  // shared: index | fresh flag
    std::uint8_t front_ = 2;               // consumer-owned
    std::atomic<std::uint64_t> published_{0}, overwritten_{0};
};

}  // namespace svla
