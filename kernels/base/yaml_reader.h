// svla base — a reader for YAML configuration files with errors that say file:line.
#pragma once

#include <yaml-cpp/yaml.h>

#include <array>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "kernels/base/status.h"

namespace svla {

// Reads one YAML configuration into typed values: every mistake becomes one Error naming the file,
// the line (yaml-cpp's Marks are 0-based) and the key, and reading stops at the first. yaml-cpp
// reports syntax errors by exception; the caller catches YAML::Exception around its parse.
// Used by the arm's CAN configuration (hal/arm/can_arm_config.cpp) and svla-run's deployment
// configuration (firmware/config.cpp).
struct YamlReader {
    const char* file;
    std::string base_dir;
    Error error;
    bool failed = false;

    [[gnu::format(printf, 3, 4)]] bool fail(const YAML::Node& at, const char* fmt, ...) {
        if (failed) return false;
        char msg[200];
        va_list ap;
        va_start(ap, fmt);
        std::vsnprintf(msg, sizeof msg, fmt, ap);
        va_end(ap);
        const YAML::Mark m = at.Mark();
        if (m.is_null()) error = Error::make(ErrorCode::kInvalidArgument, "%s: %s", file, msg);
        else error = Error::make(ErrorCode::kInvalidArgument, "%s:%d: %s", file, m.line + 1, msg);
        failed = true;
        return false;
    }
    bool scalar(const YAML::Node& n, const char* key, std::string& out) {
        if (!n.IsScalar()) return fail(n, "%s: expected a value", key);
        out = n.Scalar();
        return true;
    }
    bool number(const YAML::Node& n, const char* key, double lo, double hi, double& out) {
        std::string s;
        if (!scalar(n, key, s)) return false;
        char* end = nullptr;
        errno = 0;
        const double v = std::strtod(s.c_str(), &end);
        if (s.empty() || *end != '\0' || errno != 0 || !std::isfinite(v))
            return fail(n, "%s: expected a number, got '%s'", key, s.c_str());
        if (v < lo || v > hi) return fail(n, "%s: %g is out of range %g..%g", key, v, lo, hi);
        out = v;
        return true;
    }
    bool number(const YAML::Node& n, const char* key, double& out) {
        return number(n, key, -HUGE_VAL, HUGE_VAL, out);
    }
    template <class T>
    bool integer(const YAML::Node& n, const char* key, long long lo, long long hi, T& out) {
        std::string s;
        if (!scalar(n, key, s)) return false;
        char* end = nullptr;
        errno = 0;
        const bool hex = s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X');  // 0x6041; no octal
        const long long v = std::strtoll(s.c_str(), &end, hex ? 16 : 10);
        if (s.empty() || *end != '\0' || errno != 0) return fail(n, "%s: expected an integer, got '%s'", key, s.c_str());
        if (v < lo || v > hi) return fail(n, "%s: %lld is out of range %lld..%lld", key, v, lo, hi);
        out = static_cast<T>(v);
        return true;
    }
    bool boolean(const YAML::Node& n, const char* key, bool& out) {
        std::string s;
        if (!scalar(n, key, s)) return false;
        if (s == "true" || s == "yes" || s == "on") out = true;
        else if (s == "false" || s == "no" || s == "off") out = false;
        else return fail(n, "%s: expected true or false, got '%s'", key, s.c_str());
        return true;
    }
    bool text(const YAML::Node& n, const char* key, std::string& out) {
        if (!scalar(n, key, out)) return false;
        if (out.empty()) return fail(n, "%s: must not be empty", key);
        return true;
    }
    bool fixed_text(const YAML::Node& n, const char* key, char* out, std::size_t cap) {
        std::string s;
        if (!text(n, key, s)) return false;
        if (s.size() >= cap) return fail(n, "%s: at most %zu characters, got '%s'", key, cap - 1, s.c_str());
        std::memcpy(out, s.c_str(), s.size() + 1);
        return true;
    }
    // A path: relative ones are taken from the configuration file's directory.
    bool path(const YAML::Node& n, const char* key, std::string& out) {
        if (!text(n, key, out)) return false;
        if (out[0] != '/') out = base_dir + "/" + out;
        return true;
    }
    // One of the given words.
    template <class T, std::size_t N>
    bool choice(const YAML::Node& n, const char* key, const char* const (&words)[N], const T (&values)[N], T& out) {
        std::string s;
        if (!scalar(n, key, s)) return false;
        std::string expected;
        for (std::size_t i = 0; i < N; ++i) {
            if (s == words[i]) {
                out = values[i];
                return true;
            }
            expected += (i ? (i + 1 == N ? " or " : ", ") : "") + std::string(words[i]);
        }
        return fail(n, "%s: '%s' is not one of %s", key, s.c_str(), expected.c_str());
    }
    template <std::size_t N>
    bool vector(const YAML::Node& n, const char* key, double lo, double hi, std::array<double, N>& out) {
        if (!n.IsSequence() || n.size() != N) return fail(n, "%s: expected a list of %zu numbers", key, N);
        for (std::size_t i = 0; i < N; ++i)
            if (!number(n[i], key, lo, hi, out[i])) return false;
        return true;
    }
    // Iterates a map; fn(key, value) returns false for a key it does not know.
    template <class Fn>
    bool each(const YAML::Node& m, const char* what, Fn&& fn) {
        if (!m.IsMap()) return fail(m, "%s: expected a mapping (key: value)", what);
        for (auto it = m.begin(); it != m.end(); ++it) {
            const std::string key = it->first.Scalar();
            if (!fn(key, it->second)) {
                if (!failed) fail(it->first, "%s: unknown key '%s'", what, key.c_str());
                return false;
            }
            if (failed) return false;
        }
        return true;
    }
};


}  // namespace svla
