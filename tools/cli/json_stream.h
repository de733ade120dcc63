// svla tools — a stream of JSON values on stdin (svla-fast, svla-text read their requests so), and
// wall time for the tools' timing lines.
#pragma once

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <functional>
#include <iostream>

namespace svla::tools::cli {

// Calls on_value for each JSON value on stdin (any whitespace between them, so one per line works and
// so does one pretty-printed value). Returns false after a parse error, which it reports.
inline bool for_each_json_value(const char* tool, const std::function<void(const nlohmann::json&, size_t)>& on_value) {
    size_t index = 0;
    std::cin >> std::ws;
    while (std::cin.peek() != std::char_traits<char>::eof()) {
        nlohmann::json value;
        try {
            std::cin >> value;
        } catch (const nlohmann::json::exception& e) {
            std::fprintf(stderr, "%s: input %zu is not JSON: %s\n", tool, index, e.what());
            return false;
        }
        on_value(value, index++);
        std::cin >> std::ws;
    }
    return true;
}

inline double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace svla::tools::cli
