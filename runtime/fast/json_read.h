// svla FAST — reading the small JSON files of a FAST tokenizer folder without exceptions.
//
// nlohmann::json parses with allow_exceptions=false; every access below checks the type first, so no
// exception leaves library code and every mistake becomes an Error naming the file and the field.
#pragma once

#include <nlohmann/json.hpp>

#include <cmath>
#include <string>
#include <string_view>
#include <type_traits>

#include "kernels/base/status.h"

namespace svla::runtime::fast::json {

using Json = nlohmann::json;

inline Result<Json> parse(std::string_view text, const char* file) {
    Json j = Json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded()) return Error::make(ErrorCode::kCorrupt, "%s: not valid JSON", file);
    return j;
}

// The member `key` of an object, or nullptr when `obj` is not an object or has no such member.
inline const Json* member(const Json& obj, const char* key) {
    if (!obj.is_object()) return nullptr;
    auto it = obj.find(key);
    return it == obj.end() ? nullptr : &*it;
}

inline bool is_null_or_absent(const Json* v) { return v == nullptr || v->is_null(); }

// A member that must be absent, null or equal to `expected` (a boolean or string setting svla follows).
template <class T>
Status expect_setting(const Json& obj, const char* key, const T& expected, const char* file) {
    const Json* v = member(obj, key);
    if (is_null_or_absent(v)) return {};
    if constexpr (std::is_same_v<T, bool>) {
        if (v->is_boolean() && v->get<bool>() == expected) return {};
    } else {
        if (v->is_string() && v->get_ref<const std::string&>() == expected) return {};
    }
    return Error::make(ErrorCode::kUnsupported, "%s: %s = %s is not supported", file, key, v->dump().c_str());
}

inline Status expect_null(const Json& obj, const char* key, const char* file) {
    const Json* v = member(obj, key);
    if (is_null_or_absent(v)) return {};
    return Error::make(ErrorCode::kUnsupported, "%s: %s = %s is not supported (svla needs null)", file, key,
                       v->dump().c_str());
}

inline Result<double> number(const Json& obj, const char* key, const char* file) {
    const Json* v = member(obj, key);
    if (!v || !v->is_number()) return Error::make(ErrorCode::kCorrupt, "%s: '%s' must be a number", file, key);
    return v->get<double>();
}

inline Result<int64_t> integer(const Json& obj, const char* key, const char* file) {
    const Json* v = member(obj, key);
    if (v && v->is_number_integer()) return v->get<int64_t>();
    // Python writes integral values of float fields as 10.0 sometimes; accept those exactly.
    if (v && v->is_number_float()) {
        double d = v->get<double>();
        if (d > -9e15 && d < 9e15 && d == std::trunc(d)) return static_cast<int64_t>(d);
    }
    return Error::make(ErrorCode::kCorrupt, "%s: '%s' must be an integer", file, key);
}

}  // namespace svla::runtime::fast::json
