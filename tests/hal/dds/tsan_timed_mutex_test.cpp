// The ThreadSanitizer build sees locks taken through a timed wait (tools/tsan/clocklock.cpp).
// std::timed_mutex::try_lock_for is pthread_mutex_clocklock in glibc >= 2.34, which g++ 12's
// libtsan does not intercept; Fast DDS guards its discovery and shared-memory buffers that way.
// Without the shim, under `make SAN=thread test` this test fails with TSan's "unlock of an unlocked
// mutex" and a data race on `count` (exit 66); with it, clean. In the other builds it checks that
// the count guarded by the timed lock is exact.
#include <gtest/gtest.h>

#include <chrono>
#include <mutex>
#include <thread>

namespace {

TEST(TsanTimedMutex, ACountGuardedByTryLockForIsExactAndUnraced) {
    std::timed_mutex m;
    long count = 0;
    constexpr int kPerThread = 20000;
    auto work = [&] {
        for (int i = 0; i < kPerThread; ++i) {
            while (!m.try_lock_for(std::chrono::milliseconds(100))) {
            }
            ++count;
            m.unlock();
        }
    };
    std::thread a(work), b(work);
    a.join();
    b.join();
    EXPECT_EQ(count, 2L * kPerThread);
}

}  // namespace
