// svla tests — counting heap allocations.
//
// Every test binary links tests/support/alloc_counter.cpp, which interposes malloc & co. (for the
// whole process, shared libraries included: libjpeg-turbo's pools count too) and replaces operator
// new/delete. Counting is off until an AllocCounter is alive; it counts allocations by every thread,
// so a control thread or policy worker started by the code under test is covered.
//
//   svla::test::AllocCounter counter;
//   policy.step(...);
//   EXPECT_EQ(counter.count(), 0) << "policy step allocated";
//
// Under sanitizer builds (SAN=...) the sanitizer owns malloc, so only operator new is counted.
#pragma once

#include <cstdint>

namespace svla::test {

class AllocCounter {
public:
    AllocCounter();
    ~AllocCounter();
    AllocCounter(const AllocCounter&) = delete;
    AllocCounter& operator=(const AllocCounter&) = delete;

    // Allocations (malloc, calloc, realloc, aligned forms, operator new) since construction.
    int64_t count() const;
    // Bytes requested by those allocations.
    int64_t bytes() const;
    // True when malloc itself is interposed (false under sanitizers).
    static bool counts_malloc();

private:
    int64_t start_count_;
    int64_t start_bytes_;
};

}  // namespace svla::test
