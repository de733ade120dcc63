// See alloc_counter.h. malloc & co. are defined here so that they interpose glibc's for the whole
// process; they forward to glibc's __libc_* entry points.
#include "tests/support/alloc_counter.h"

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define SVLA_COUNT_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(memory_sanitizer) || __has_feature(thread_sanitizer)
#define SVLA_COUNT_MALLOC 0
#endif
#endif
#ifndef SVLA_COUNT_MALLOC
#define SVLA_COUNT_MALLOC 1
#endif

namespace {
std::atomic<int> g_active{0};
std::atomic<int64_t> g_count{0};
std::atomic<int64_t> g_bytes{0};

inline void note(size_t n) {
    if (g_active.load(std::memory_order_relaxed) > 0) {
        g_count.fetch_add(1, std::memory_order_relaxed);
        g_bytes.fetch_add(static_cast<int64_t>(n), std::memory_order_relaxed);
    }
}
}  // namespace

namespace svla::test {
AllocCounter::AllocCounter()
    : start_count_(g_count.load()), start_bytes_(g_bytes.load()) { g_active.fetch_add(1); }
AllocCounter::~AllocCounter() { g_active.fetch_sub(1); }
int64_t AllocCounter::count() const { return g_count.load() - start_count_; }
int64_t AllocCounter::bytes() const { return g_bytes.load() - start_bytes_; }
bool AllocCounter::counts_malloc() { return SVLA_COUNT_MALLOC != 0; }
}  // namespace svla::test

#if SVLA_COUNT_MALLOC
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void __libc_free(void*);

void* malloc(size_t n) { note(n); return __libc_malloc(n); }
void* calloc(size_t a, size_t b) { note(a * b); return __libc_calloc(a, b); }
void* realloc(void* p, size_t n) { note(n); return __libc_realloc(p, n); }
void free(void* p) { __libc_free(p); }
void* memalign(size_t a, size_t n) { note(n); return __libc_memalign(a, n); }
void* aligned_alloc(size_t a, size_t n) { note(n); return __libc_memalign(a, n); }
int posix_memalign(void** out, size_t a, size_t n) {
    if (a < sizeof(void*) || (a & (a - 1)) != 0) return 22;  // EINVAL
    note(n);
    void* p = __libc_memalign(a, n);
    if (!p) return 12;  // ENOMEM
    *out = p;
    return 0;
}
void* valloc(size_t n) { note(n); return __libc_memalign(4096, n); }
}
#define SVLA_RAW_MALLOC(n) __libc_malloc(n)
#define SVLA_RAW_ALIGNED(a, n) __libc_memalign((a), (n))
#define SVLA_RAW_FREE(p) __libc_free(p)
#else
#define SVLA_RAW_MALLOC(n) std::malloc(n)
#define SVLA_RAW_ALIGNED(a, n) std::aligned_alloc((a), ((n) + (a) - 1) / (a) * (a))
#define SVLA_RAW_FREE(p) std::free(p)
#endif

namespace {
void* new_impl(size_t n) {
    note(n);
    void* p = SVLA_RAW_MALLOC(n ? n : 1);
    if (!p) throw std::bad_alloc();
    return p;
}
void* new_aligned_impl(size_t n, std::align_val_t a) {
    note(n);
    void* p = SVLA_RAW_ALIGNED(static_cast<size_t>(a), n ? n : 1);
    if (!p) throw std::bad_alloc();
    return p;
}
}  // namespace

void* operator new(size_t n) { return new_impl(n); }
void* operator new[](size_t n) { return new_impl(n); }
void* operator new(size_t n, const std::nothrow_t&) noexcept { try { return new_impl(n); } catch (...) { return nullptr; } }
void* operator new[](size_t n, const std::nothrow_t&) noexcept { try { return new_impl(n); } catch (...) { return nullptr; } }
void* operator new(size_t n, std::align_val_t a) { return new_aligned_impl(n, a); }
void* operator new[](size_t n, std::align_val_t a) { return new_aligned_impl(n, a); }
void* operator new(size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
    try { return new_aligned_impl(n, a); } catch (...) { return nullptr; }
}
void* operator new[](size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
    try { return new_aligned_impl(n, a); } catch (...) { return nullptr; }
}
void operator delete(void* p, const std::nothrow_t&) noexcept { SVLA_RAW_FREE(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { SVLA_RAW_FREE(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { SVLA_RAW_FREE(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { SVLA_RAW_FREE(p); }
void operator delete(void* p) noexcept { SVLA_RAW_FREE(p); }
void operator delete[](void* p) noexcept { SVLA_RAW_FREE(p); }
void operator delete(void* p, size_t) noexcept { SVLA_RAW_FREE(p); }
void operator delete[](void* p, size_t) noexcept { SVLA_RAW_FREE(p); }
void operator delete(void* p, std::align_val_t) noexcept { SVLA_RAW_FREE(p); }
void operator delete[](void* p, std::align_val_t) noexcept { SVLA_RAW_FREE(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { SVLA_RAW_FREE(p); }
void operator delete[](void* p, size_t, std::align_val_t) noexcept { SVLA_RAW_FREE(p); }
