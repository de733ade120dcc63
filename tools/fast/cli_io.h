// svla tools — the small I/O both tokenizer CLIs share (svla-fast, svla-text): reading files, a stream
// of JSON values on stdin, argument parsing, timing.
#pragma once

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "kernels/base/status.h"

namespace svla::tools {

inline Result<std::string> read_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return Error::make(ErrorCode::kIo, "cannot open %s", path.c_str());
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

// --name value options after the command word; flags listed in `flags` take no value.
struct Args {
    std::string command;
    std::map<std::string, std::string> options;

    bool has(const std::string& name) const { return options.count(name) != 0; }
    std::string get(const std::string& name) const {
        auto it = options.find(name);
        return it == options.end() ? std::string() : it->second;
    }
};

inline Result<Args> parse_args(int argc, char** argv, const std::vector<std::string>& flags) {
    Args a;
    if (argc < 2) return Error(ErrorCode::kInvalidArgument, "no command");
    a.command = argv[1];
    for (int i = 2; i < argc; i++) {
        std::string arg = argv[i];
        if (arg.rfind("--", 0) != 0) return Error::make(ErrorCode::kInvalidArgument, "unexpected argument '%s'", argv[i]);
        std::string name = arg.substr(2);
        bool is_flag = false;
        for (const std::string& f : flags) is_flag = is_flag || f == name;
        if (is_flag) {
            a.options[name] = "1";
        } else {
            if (i + 1 >= argc) return Error::make(ErrorCode::kInvalidArgument, "--%s needs a value", name.c_str());
            a.options[name] = argv[++i];
        }
    }
    return a;
}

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

}  // namespace svla::tools
