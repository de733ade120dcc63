// svla-vision — a fixed pool of worker threads behind runtime::ParallelFor, for the tool's --threads.
// (The runtime's own pool, runtime/thread_pool.h, is the policy's; this small one keeps the tool
// independent of it.) Threads start in the constructor; run() hands each worker one contiguous
// share of the range and waits, without allocating.
#pragma once

#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

#include "runtime/parallel.h"

namespace svla::tools::vision {

class WorkerPool {
public:
    explicit WorkerPool(int workers) : workers_(workers < 1 ? 1 : workers) {
        for (int w = 1; w < workers_; w++) threads_.emplace_back([this, w] { loop(w); });
    }
    ~WorkerPool() {
        {
            std::lock_guard<std::mutex> lock(mutex_);
            stop_ = true;
        }
        start_.notify_all();
        for (auto& t : threads_) t.join();
    }
    WorkerPool(const WorkerPool&) = delete;
    WorkerPool& operator=(const WorkerPool&) = delete;

    runtime::ParallelFor parallel() {
        runtime::ParallelFor p;
        p.pool = this;
        p.run = workers_ > 1 ? &WorkerPool::run : nullptr;
        p.workers = workers_;
        return p;
    }

private:
    static void run(void* self, int n, int grain, runtime::ParallelFor::Task task, void* arg) {
        auto* pool = static_cast<WorkerPool*>(self);
        {
            std::lock_guard<std::mutex> lock(pool->mutex_);
            pool->task_ = task;
            pool->arg_ = arg;
            pool->n_ = n;
            pool->grain_ = grain < 1 ? 1 : grain;
            pool->pending_ = pool->workers_ - 1;
            pool->generation_++;
        }
        pool->start_.notify_all();
        pool->share(0);
        std::unique_lock<std::mutex> lock(pool->mutex_);
        pool->done_.wait(lock, [pool] { return pool->pending_ == 0; });
    }

    // Worker w's contiguous share, in whole grains.
    void share(int w) {
        const int grains = (n_ + grain_ - 1) / grain_;
        const int g0 = static_cast<int>(static_cast<long long>(grains) * w / workers_);
        const int g1 = static_cast<int>(static_cast<long long>(grains) * (w + 1) / workers_);
        const int begin = g0 * grain_, end = g1 * grain_ < n_ ? g1 * grain_ : n_;
        if (begin < end) task_(arg_, begin, end, w);
    }

    void loop(int w) {
        int seen = 0;
        for (;;) {
            {
                std::unique_lock<std::mutex> lock(mutex_);
                start_.wait(lock, [&] { return stop_ || generation_ != seen; });
                if (stop_) return;
                seen = generation_;
            }
            share(w);
            std::lock_guard<std::mutex> lock(mutex_);
            if (--pending_ == 0) done_.notify_one();
        }
    }

    const int workers_;
    std::vector<std::thread> threads_;
    std::mutex mutex_;
    std::condition_variable start_, done_;
    bool stop_ = false;
    int generation_ = 0, pending_ = 0;
    runtime::ParallelFor::Task task_ = nullptr;
    void* arg_ = nullptr;
    int n_ = 0, grain_ = 1;
};

}  // namespace svla::tools::vision
