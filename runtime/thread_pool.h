// svla runtime — a fixed pool of worker threads, created at start-up, for the kernels.
//
// run(task, ctx) calls task(ctx, t, n) once on each of the n threads of the pool (t = 0 is the
// calling thread itself) and returns when all have finished. Nothing is allocated after create():
// the task is a plain function pointer with a context pointer, and the hand-off is two atomics
// (threads spin briefly, then sleep on a futex).
//
// Determinism: split_range() gives each thread a contiguous range aligned to a unit (16 output
// channels for the int8 kernels). The kernels compute every output the same way wherever its
// range begins, so results do not depend on the number of threads.
//
//   auto pool = ThreadPool::create(2);
//   (*pool)->parallel_for(n, kernels::kInt8PanelCols, [&](int64_t j0, int64_t j1) {
//       table.gemv_s8(y, rows, w, int(j0), int(j1));
//   });
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>
#include <type_traits>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/parallel.h"

namespace svla::runtime {

// The range [*begin, *end) of thread t among n over [0, total): contiguous, boundaries multiples of
// align (except the final end, which is total). Threads past the work get an empty range.
void split_range(int64_t total, int64_t align, int t, int n, int64_t* begin, int64_t* end);

class ThreadPool {
public:
    using Task = void (*)(void* ctx, int thread, int n_threads);
    static constexpr int kMaxThreads = 256;

    // Starts n_threads − 1 workers (the caller of run() is the n-th).
    static Result<std::unique_ptr<ThreadPool>> create(int n_threads);
    ~ThreadPool();
    ThreadPool(const ThreadPool&) = delete;
    ThreadPool& operator=(const ThreadPool&) = delete;

    int size() const { return n_threads_; }

    // Runs task on every thread and waits. One run at a time (calls from several threads are
    // serialised); a task must not call run() on the same pool.
    void run(Task task, void* ctx);

    // f(thread, n_threads) on every thread.
    template <class F>
    void run_each(F& f) {
        run([](void* c, int t, int n) { (*static_cast<F*>(c))(t, n); }, &f);
    }

    // f(begin, end) on every thread's split_range of [0, total).
    template <class F>
    void parallel_for(int64_t total, int64_t align, F&& f) {
        struct Ctx {
            std::remove_reference_t<F>* f;
            int64_t total, align;
        } ctx{&f, total, align};
        run(
            [](void* c, int t, int n) {
                Ctx* x = static_cast<Ctx*>(c);
                int64_t b, e;
                split_range(x->total, x->align, t, n, &b, &e);
                if (b < e) (*x->f)(b, e);
            },
            &ctx);
    }

    // This pool as the decoder's ParallelFor (runtime/parallel.h): thread t takes split_range(n,
    // grain, t, size()) and is worker t.
    ParallelFor as_parallel_for();

private:
    explicit ThreadPool(int n_threads) : n_threads_(n_threads) {}
    void worker(int index);

    const int n_threads_;
    std::vector<std::thread> threads_;
    std::atomic<uint32_t> generation_{0};  // bumped by run(); workers wait for a change
    std::atomic<uint32_t> pending_{0};     // workers still busy with the current task
    std::atomic<int> generation_sleepers_{0}, pending_sleepers_{0};  // threads asleep on each futex
    std::atomic<bool> stop_{false};
    std::atomic<bool> busy_{false};        // serialises run()
    Task task_ = nullptr;
    void* ctx_ = nullptr;
};

}  // namespace svla::runtime
