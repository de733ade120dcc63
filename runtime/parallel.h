// svla runtime — how compute is split across threads, without owning any.
//
// Work that produces independent outputs (matmul output columns, attention heads) is cut into
// contiguous ranges; each range is computed exactly as it would be alone, so the result does not
// depend on how many workers there are. A ParallelFor is two plain pointers — no allocation, no
// std::function — so a thread pool (runtime/thread_pool.h) plugs in by filling `run`; without one
// the work runs inline on the caller's thread as a single range.
#pragma once

namespace svla::runtime {

struct ParallelFor {
    // Computes [begin, end) of the outputs; `worker` < workers picks the caller's scratch slice.
    using Task = void (*)(void* arg, int begin, int end, int worker);

    void* pool = nullptr;
    // Calls task over disjoint ranges covering [0, n), each a multiple of grain long except the last,
    // and returns when all are done. Null: run inline.
    void (*run)(void* pool, int n, int grain, Task task, void* arg) = nullptr;
    int workers = 1;  // the largest worker index run may pass, plus one

    void operator()(int n, int grain, Task task, void* arg) const {
        if (n <= 0) return;
        if (run) run(pool, n, grain, task, arg);
        else task(arg, 0, n, 0);
    }
};

}  // namespace svla::runtime
