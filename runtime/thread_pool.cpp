// See runtime/thread_pool.h.
#include "runtime/thread_pool.h"

#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <climits>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace svla::runtime {

namespace {

inline void cpu_relax() {
#if defined(__x86_64__)
    _mm_pause();
#elif defined(__aarch64__)
    __asm__ volatile("yield");
#endif
}

// How long a thread spins before it sleeps: long enough to catch the next kernel of a decode step
// (they follow each other within microseconds), short enough not to burn a shared core.
constexpr int kSpins = 2000;

// Sleeping on a futex, directly (std::atomic::wait would do, but this keeps the spin-then-sleep
// policy and the wake-up cost visible in one place). Protocol, with seq_cst on both sides: the
// sleeper counts itself in
// `sleepers`, re-checks, and sleeps only while the value is still the old one (the kernel checks that
// atomically); the waker changes the value first, then wakes if anyone counted itself in.
void futex_wait(std::atomic<uint32_t>& a, uint32_t old) {
    syscall(SYS_futex, reinterpret_cast<uint32_t*>(&a), FUTEX_WAIT_PRIVATE, old, nullptr, nullptr, 0);
}
void futex_wake_all(std::atomic<uint32_t>& a) {
    syscall(SYS_futex, reinterpret_cast<uint32_t*>(&a), FUTEX_WAKE_PRIVATE, INT_MAX, nullptr, nullptr, 0);
}

// Waits until a differs from old; returns the new value.
uint32_t wait_change(std::atomic<uint32_t>& a, std::atomic<int>& sleepers, uint32_t old) {
    for (int i = 0; i < kSpins; i++) {
        const uint32_t v = a.load(std::memory_order_acquire);
        if (v != old) return v;
        cpu_relax();
    }
    for (;;) {
        sleepers.fetch_add(1, std::memory_order_seq_cst);
        uint32_t v = a.load(std::memory_order_seq_cst);
        if (v == old) futex_wait(a, old);
        sleepers.fetch_sub(1, std::memory_order_seq_cst);
        v = a.load(std::memory_order_acquire);
        if (v != old) return v;
    }
}

void wake(std::atomic<uint32_t>& a, std::atomic<int>& sleepers) {
    if (sleepers.load(std::memory_order_seq_cst) > 0) futex_wake_all(a);
}

}  // namespace

void split_range(int64_t total, int64_t align, int t, int n, int64_t* begin, int64_t* end) {
    if (align < 1) align = 1;
    const int64_t units = (total + align - 1) / align;
    const int64_t base = units / n, extra = units % n;
    const int64_t u0 = t * base + (t < extra ? t : extra);
    const int64_t u1 = u0 + base + (t < extra ? 1 : 0);
    *begin = u0 * align < total ? u0 * align : total;
    *end = u1 * align < total ? u1 * align : total;
}

Result<std::unique_ptr<ThreadPool>> ThreadPool::create(int n_threads) {
    if (n_threads < 1 || n_threads > kMaxThreads)
        return Error::make(ErrorCode::kInvalidArgument, "thread pool of %d threads (1..%d)", n_threads, kMaxThreads);
    std::unique_ptr<ThreadPool> pool(new ThreadPool(n_threads));
    pool->threads_.reserve(static_cast<size_t>(n_threads - 1));
    for (int i = 1; i < n_threads; i++) pool->threads_.emplace_back([p = pool.get(), i] { p->worker(i); });
    return pool;
}

ThreadPool::~ThreadPool() {
    stop_.store(true, std::memory_order_release);
    generation_.fetch_add(1, std::memory_order_seq_cst);
    wake(generation_, generation_sleepers_);
    for (std::thread& t : threads_) t.join();
}

void ThreadPool::worker(int index) {
    // Not a load: run() may bump the generation before this thread is first scheduled. Workers
    // are started before any run(), when the generation is still 0.
    uint32_t seen = 0;
    for (;;) {
        seen = wait_change(generation_, generation_sleepers_, seen);
        if (stop_.load(std::memory_order_acquire)) return;
        task_(ctx_, index, n_threads_);
        if (pending_.fetch_sub(1, std::memory_order_seq_cst) == 1) wake(pending_, pending_sleepers_);
    }
}

void ThreadPool::run(Task task, void* ctx) {
    while (busy_.exchange(true, std::memory_order_acquire)) cpu_relax();
    if (n_threads_ == 1) {
        task(ctx, 0, 1);
        busy_.store(false, std::memory_order_release);
        return;
    }
    task_ = task;
    ctx_ = ctx;
    pending_.store(static_cast<uint32_t>(n_threads_ - 1), std::memory_order_relaxed);
    generation_.fetch_add(1, std::memory_order_seq_cst);  // publishes task_ and ctx_
    wake(generation_, generation_sleepers_);
    task(ctx, 0, n_threads_);
    uint32_t left = pending_.load(std::memory_order_acquire);
    while (left != 0) left = wait_change(pending_, pending_sleepers_, left);
    busy_.store(false, std::memory_order_release);
}

ParallelFor ThreadPool::as_parallel_for() {
    ParallelFor p;
    p.pool = this;
    p.workers = n_threads_;
    p.run = [](void* pool, int n, int grain, ParallelFor::Task task, void* arg) {
        struct Ctx {
            int n, grain;
            ParallelFor::Task task;
            void* arg;
        } ctx{n, grain, task, arg};
        static_cast<ThreadPool*>(pool)->run(
            [](void* c, int t, int threads) {
                const Ctx& x = *static_cast<const Ctx*>(c);
                int64_t b, e;
                split_range(x.n, x.grain, t, threads, &b, &e);
                if (b < e) x.task(x.arg, static_cast<int>(b), static_cast<int>(e), t);
            },
            &ctx);
    };
    return p;
}

}  // namespace svla::runtime
