// svla-vision — runtime::ParallelFor over a runtime::ThreadPool: thread t of the pool computes its
// split_range of [0, n) in whole grains. (Small enough to live here until runtime offers it.)
#pragma once

#include "runtime/parallel.h"
#include "runtime/thread_pool.h"

namespace svla::tools::vision {

inline runtime::ParallelFor parallel_over(runtime::ThreadPool* pool) {
    runtime::ParallelFor p;
    if (!pool || pool->size() <= 1) return p;
    p.pool = pool;
    p.workers = pool->size();
    p.run = [](void* self, int n, int grain, runtime::ParallelFor::Task task, void* arg) {
        struct Job {
            int n, grain;
            runtime::ParallelFor::Task task;
            void* arg;
        } job{n, grain < 1 ? 1 : grain, task, arg};
        static_cast<runtime::ThreadPool*>(self)->run(
            [](void* c, int t, int n_threads) {
                const Job* j = static_cast<const Job*>(c);
                int64_t begin, end;
                runtime::split_range(j->n, j->grain, t, n_threads, &begin, &end);
                if (begin < end) j->task(j->arg, static_cast<int>(begin), static_cast<int>(end), t);
            },
            &job);
    };
    return p;
}

}  // namespace svla::tools::vision
