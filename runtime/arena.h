// svla runtime — fixed memory: one budget reserved at start-up, carved into named regions, and a
// planner that packs buffers with disjoint lifetimes into the same bytes (as TensorFlow Lite Micro's
// greedy memory planner does).
//
//   Arena arena = *Arena::reserve(plan_bytes);      // the only allocation
//   float* kv = arena.carve("kv_cache", kv_bytes)->as<float>();
//   ...
//   arena.note_used(region, bytes);                  // high-water marks, for the report
//
// After start-up nothing allocates: every buffer the decoder touches is a pointer into the arena.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "kernels/base/status.h"

namespace svla::runtime {

inline constexpr uint64_t kArenaAlignment = 64;

// A buffer the planner places: `bytes` long, live from step first to step last (inclusive).
struct BufferRequest {
    const char* name;
    uint64_t bytes;
    int first, last;
};

struct PlannedBuffer {
    const char* name;
    uint64_t bytes, offset;
    int first, last;
};

// Places every request at the lowest offset (a multiple of alignment) where it overlaps no
// already-placed buffer whose lifetime meets its own, largest first. Returns the bytes the plan
// needs (the end of the highest buffer); `out` receives the requests in their original order.
uint64_t plan_buffers(const std::vector<BufferRequest>& requests, std::vector<PlannedBuffer>* out,
                      uint64_t alignment = kArenaAlignment);

class Arena {
public:
    struct Region {
        std::string name;
        uint64_t offset = 0, size = 0;
        uint64_t used = 0;  // high-water mark reported by the owner
    };

    // Reserves `bytes` (rounded up to the alignment), zeroed so the pages are committed now.
    static Result<Arena> reserve(uint64_t bytes);

    Arena() = default;
    Arena(Arena&& o) noexcept;
    Arena& operator=(Arena&& o) noexcept;
    ~Arena();
    Arena(const Arena&) = delete;
    Arena& operator=(const Arena&) = delete;

    // The next `bytes` of the arena, aligned; fails when the budget is exhausted.
    struct Carved {
        uint8_t* ptr;
        int region;
        template <class T>
        T* as() const { return reinterpret_cast<T*>(ptr); }
    };
    Result<Carved> carve(const std::string& name, uint64_t bytes);
    // Raises a region's high-water mark (no allocation; safe in the hot path).
    void note_used(int region, uint64_t bytes) {
        if (bytes > regions_[region].used) regions_[region].used = bytes;
    }

    uint64_t capacity() const { return capacity_; }
    uint64_t carved() const { return cursor_; }
    const std::vector<Region>& regions() const { return regions_; }

private:
    uint8_t* base_ = nullptr;
    uint64_t capacity_ = 0, cursor_ = 0;
    std::vector<Region> regions_;
};

// Human-readable byte counts ("1.50 MiB").
std::string format_bytes(uint64_t bytes);

}  // namespace svla::runtime
