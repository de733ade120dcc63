// ThreadSanitizer builds only (make SAN=thread): tells TSan about pthread_mutex_clocklock.
//
// Fast DDS 2.9 (Debian's libfastrtps.so.2.9, not instrumented) locks its std::timed_mutex and
// std::recursive_timed_mutex through try_lock_for/try_lock_until, which glibc >= 2.34 implements
// as pthread_mutex_clocklock (`nm -D libfastrtps.so.2.9` lists it). g++ 12's libtsan intercepts
// pthread_mutex_lock, _trylock and _timedlock but not _clocklock, so TSan never saw those locks
// taken: it reported the later unlock as "unlock of an unlocked mutex" and the data those mutexes
// guard in Fast DDS (its discovery proxies, ReaderProxyData / WriterProxyData strings; the
// std::string code is instantiated in the instrumented binary) as raced by two of its threads.
// Linked into every TSan binary, this definition takes the place of glibc's for the whole process
// (the executable's symbols come first) and brackets the real call with TSan's mutex annotations,
// as TSan's own timedlock interceptor does; svla code that uses a timed mutex is covered the same way.
#if defined(__SANITIZE_THREAD__)
#include <dlfcn.h>
#include <errno.h>
#include <pthread.h>
#include <sanitizer/tsan_interface.h>
#include <time.h>

namespace {

using ClockLock = int (*)(pthread_mutex_t*, clockid_t, const struct timespec*);

ClockLock real_clocklock() {
    static ClockLock real = reinterpret_cast<ClockLock>(dlsym(RTLD_NEXT, "pthread_mutex_clocklock"));
    return real;
}

}  // namespace

extern "C" int pthread_mutex_clocklock(pthread_mutex_t* m, clockid_t clock, const struct timespec* abstime) {
    ClockLock real = real_clocklock();
    if (real == nullptr) return ENOSYS;
    __tsan_mutex_pre_lock(m, __tsan_mutex_try_lock);
    const int rc = real(m, clock, abstime);
    // Success and EOWNERDEAD (a robust mutex whose owner died) both leave the mutex held.
    const bool held = rc == 0 || rc == EOWNERDEAD;
    __tsan_mutex_post_lock(m, held ? __tsan_mutex_try_lock : (__tsan_mutex_try_lock | __tsan_mutex_try_lock_failed), 0);
    return rc;
}
#endif
