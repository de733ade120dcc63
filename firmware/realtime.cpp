// svla executive — real-time thread settings and memory locking. See realtime.h.
#include "firmware/realtime.h"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <thread>

namespace svla::firmware {

Status make_thread_realtime(int priority, int cpu) {
    if (cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET(cpu, &set);
        const int rc = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
        if (rc != 0) return Error::make(ErrorCode::kIo, "pinning the thread to CPU %d: %s", cpu, std::strerror(rc));
    }
    sched_param p{};
    p.sched_priority = priority;
    const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &p);
    if (rc != 0)
        return Error::make(ErrorCode::kIo, "SCHED_FIFO priority %d: %s (needs CAP_SYS_NICE or an rtprio limit)", priority,
                           std::strerror(rc));
    return Status();
}

Status probe_thread_realtime(int priority, int cpu) {
    Status s;
    std::thread probe([&] { s = make_thread_realtime(priority, cpu); });
    probe.join();
    return s;
}

Status lock_current_memory() {
    if (mlockall(MCL_CURRENT) != 0)
        return Error::make(ErrorCode::kIo, "mlockall(MCL_CURRENT): %s (needs CAP_IPC_LOCK or a larger RLIMIT_MEMLOCK)", std::strerror(errno));
    return Status();
}

Status lock_range(const void* p, std::size_t bytes) {
    const std::uintptr_t page = static_cast<std::uintptr_t>(sysconf(_SC_PAGESIZE));
    const std::uintptr_t begin = reinterpret_cast<std::uintptr_t>(p) & ~(page - 1);
    const std::uintptr_t end = (reinterpret_cast<std::uintptr_t>(p) + bytes + page - 1) & ~(page - 1);
    if (mlock(reinterpret_cast<const void*>(begin), end - begin) != 0)
        return Error::make(ErrorCode::kIo, "mlock of %zu bytes: %s (needs CAP_IPC_LOCK or a larger RLIMIT_MEMLOCK)",
                           static_cast<std::size_t>(end - begin), std::strerror(errno));
    return Status();
}

Status lock_thread_stack(std::size_t bytes) {
    pthread_attr_t attr;
    if (pthread_getattr_np(pthread_self(), &attr) != 0) return Error(ErrorCode::kIo, "pthread_getattr_np failed");
    void* low = nullptr;
    std::size_t size = 0;
    pthread_attr_getstack(&attr, &low, &size);
    pthread_attr_destroy(&attr);
    const char marker = 0;
    const std::uintptr_t here = reinterpret_cast<std::uintptr_t>(&marker);
    const std::uintptr_t bottom = reinterpret_cast<std::uintptr_t>(low), top = bottom + size;
    const std::uintptr_t from = here > bottom + bytes ? here - bytes : bottom;
    return lock_range(reinterpret_cast<const void*>(from), top - from);
}

Status realtime_start_policy(const ExecutiveConfig& c, const Status& memory, const Status& scheduling, char* warning,
                             std::size_t warning_size) {
    if (warning_size) warning[0] = '\0';
    if (!c.realtime || (memory.ok() && scheduling.ok())) return Status();
    const Status& failed = memory.ok() ? scheduling : memory;
    if (c.hal == HalKind::kCan && !c.realtime_best_effort) {
        return Error::make(ErrorCode::kState,
                           "control.realtime: %s; the CAN HAL does not start a control loop that is not real-time (grant "
                           "CAP_SYS_NICE and CAP_IPC_LOCK, e.g. an rtprio and memlock limit, or write control.realtime: "
                           "best_effort to run anyway)",
                           failed.message());
    }
    std::snprintf(warning, warning_size, "warning: not real-time: %s", failed.message());
    return Status();
}

}  // namespace svla::firmware
