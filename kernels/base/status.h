// svla — errors as values, for every layer of the project.
//
// Library code returns Status or Result<T>; no exceptions cross kernels/, quant/, runtime/ or hal/.
// An Error carries a message a person can act on ("model image: tensor 'wq.3' ends at byte 91234 but
// the file has 90000") and a coarse code that tests and callers can branch on. The message lives in a
// fixed buffer, so building an error never touches the heap: error paths inside the policy step or
// the control loop keep the fixed-memory promise too.
//
// This header sits in kernels/base/ because it is the one piece every folder may use (kernels/ is
// the bottom of the house; see docs/architecture.md).
#pragma once

#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <new>
#include <type_traits>
#include <utility>

namespace svla {

enum class ErrorCode : int {
    kOk = 0,
    kInvalidArgument,   // the caller passed something wrong
    kNotFound,          // a file, tensor, key or object that does not exist
    kCorrupt,           // input data is malformed (files, frames, token sequences, CAN traffic)
    kUnsupported,       // well-formed but not something svla can represent or do
    kOutOfMemory,       // a fixed budget is too small
    kIo,                // the operating system said no
    kTimeout,           // a deadline passed
    kDevice,            // a device reported a fault (drive fault, bus-off, EMCY)
    kState,             // the operation is not allowed in the current state
    kInternal,          // a bug in svla
};

const char* error_code_name(ErrorCode code);

class Error {
public:
    static constexpr size_t kMaxMessage = 256;

    Error() = default;
    Error(ErrorCode code, const char* message) : code_(code) { set(message); }

    // printf-style: Error::make(ErrorCode::kCorrupt, "tensor '%s' ends past the file", name)
    [[gnu::format(printf, 2, 3)]] static Error make(ErrorCode code, const char* fmt, ...) {
        Error e;
        e.code_ = code;
        va_list ap;
        va_start(ap, fmt);
        std::vsnprintf(e.message_, sizeof e.message_, fmt, ap);
        va_end(ap);
        return e;
    }

    ErrorCode code() const { return code_; }
    const char* message() const { return message_; }

    // Prefix context while an error travels up: e.with_context("loading %s", path).
    [[gnu::format(printf, 2, 3)]] Error with_context(const char* fmt, ...) const {
        Error e;
        e.code_ = code_;
        va_list ap;
        va_start(ap, fmt);
        int n = std::vsnprintf(e.message_, sizeof e.message_, fmt, ap);
        va_end(ap);
        if (n < 0) n = 0;
        size_t used = static_cast<size_t>(n) < sizeof e.message_ ? static_cast<size_t>(n) : sizeof e.message_ - 1;
        // Append ": <old message>", cut to what fits.
        const char* parts[2] = {": ", message_};
        for (const char* part : parts) {
            size_t len = std::strlen(part);
            if (used + len > sizeof e.message_ - 1) len = sizeof e.message_ - 1 - used;
            std::memcpy(e.message_ + used, part, len);
            used += len;
        }
        e.message_[used] = '\0';
        return e;
    }

private:
    void set(const char* message) {
        std::strncpy(message_, message ? message : "", sizeof message_ - 1);
        message_[sizeof message_ - 1] = '\0';
    }
    ErrorCode code_ = ErrorCode::kOk;
    char message_[kMaxMessage] = {};
};

// Status: success, or an Error.
class [[nodiscard]] Status {
public:
    Status() = default;                                       // success
    Status(const Error& e) : error_(e) {}                     // NOLINT: implicit on purpose

    bool ok() const { return error_.code() == ErrorCode::kOk; }
    explicit operator bool() const { return ok(); }
    const Error& error() const { return error_; }
    const char* message() const { return error_.message(); }
    ErrorCode code() const { return error_.code(); }

private:
    Error error_;
};

// Result<T>: a T, or an Error. T needs no default constructor.
template <class T>
class [[nodiscard]] Result {
public:
    Result(const T& v) : has_(true) { new (&value_) T(v); }             // NOLINT
    Result(T&& v) : has_(true) { new (&value_) T(std::move(v)); }       // NOLINT
    Result(const Error& e) : has_(false), error_(e) {}                  // NOLINT
    Result(const Status& s) : has_(false), error_(s.error()) {}         // NOLINT: only from a failed Status
    Result(const Result& o) : has_(o.has_), error_(o.error_) { if (has_) new (&value_) T(o.value_); }
    Result(Result&& o) noexcept : has_(o.has_), error_(o.error_) { if (has_) new (&value_) T(std::move(o.value_)); }
    Result& operator=(Result o) {
        this->~Result();
        new (this) Result(std::move(o));
        return *this;
    }
    ~Result() { if (has_) value_.~T(); }

    bool ok() const { return has_; }
    explicit operator bool() const { return has_; }
    const Error& error() const { return error_; }
    const char* message() const { return error_.message(); }
    Status status() const { return has_ ? Status() : Status(error_); }

    T& value() & { return value_; }
    const T& value() const& { return value_; }
    T&& value() && { return std::move(value_); }
    T& operator*() & { return value_; }
    const T& operator*() const& { return value_; }
    T* operator->() { return &value_; }
    const T* operator->() const { return &value_; }

private:
    bool has_;
    Error error_;
    union { T value_; };
};

inline const char* error_code_name(ErrorCode code) {
    switch (code) {
        case ErrorCode::kOk: return "ok";
        case ErrorCode::kInvalidArgument: return "invalid argument";
        case ErrorCode::kNotFound: return "not found";
        case ErrorCode::kCorrupt: return "corrupt input";
        case ErrorCode::kUnsupported: return "unsupported";
        case ErrorCode::kOutOfMemory: return "out of memory budget";
        case ErrorCode::kIo: return "i/o error";
        case ErrorCode::kTimeout: return "timeout";
        case ErrorCode::kDevice: return "device fault";
        case ErrorCode::kState: return "wrong state";
        case ErrorCode::kInternal: return "internal error";
    }
    return "unknown";
}

}  // namespace svla

#define SVLA_CONCAT_INNER(a, b) a##b
#define SVLA_CONCAT(a, b) SVLA_CONCAT_INNER(a, b)

// Return the error of a failed Status or Result from the enclosing function.
#define SVLA_TRY(expr)                                         \
    do {                                                       \
        auto&& svla_try_status_ = (expr);                      \
        if (!svla_try_status_.ok()) return svla_try_status_.error(); \
    } while (0)

// SVLA_ASSIGN_OR_RETURN(auto x, make_x()); binds the value or returns the error.
#define SVLA_ASSIGN_OR_RETURN(lhs, expr) \
    SVLA_ASSIGN_OR_RETURN_IMPL(SVLA_CONCAT(svla_result_, __LINE__), lhs, expr)
#define SVLA_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
    auto tmp = (expr);                             \
    if (!tmp.ok()) return tmp.error();             \
    lhs = std::move(tmp).value()
