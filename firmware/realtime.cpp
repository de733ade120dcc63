// svla executive — real-time thread settings. See realtime.h.
#include "firmware/realtime.h"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstring>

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

Status lock_memory() {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
        return Error::make(ErrorCode::kIo, "mlockall: %s (needs CAP_IPC_LOCK or a larger RLIMIT_MEMLOCK)", std::strerror(errno));
    return Status();
}

}  // namespace svla::firmware
