// The command-line reader (see args.h).
#include "kernels/base/args.h"

#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace svla {

bool Args::at_option() const { return std::strncmp(peek(), "--", 2) == 0 && peek()[2] != '\0'; }

std::string Args::option_name() const {
    if (!at_option()) return {};
    const std::string_view a = peek() + 2;
    return std::string(a.substr(0, a.find('=')));
}

bool Args::has_inline_value() const { return at_option() && std::strchr(peek(), '=') != nullptr; }

bool Args::is(std::string_view name) const { return at_option() && option_name() == name; }

bool Args::fail(std::string message) {
    if (error_.empty()) error_ = std::move(message);
    return true;
}

bool Args::flag(std::string_view name) {
    if (!is(name) || has_inline_value()) return false;
    i_++;
    return true;
}

bool Args::take_value(std::string* value) {
    if (!at_option()) return false;
    const std::string name = option_name();
    if (const char* eq = std::strchr(next(), '=')) {
        *value = eq + 1;
        return true;
    }
    if (!more()) return fail("--" + name + " needs a value");
    *value = next();
    return true;
}

bool Args::option(std::string_view name, std::string* value) { return is(name) && take_value(value); }

bool Args::option(std::string_view name, const char** value) {
    if (!is(name)) return false;
    if (const char* eq = std::strchr(peek(), '=')) {
        next();
        *value = eq + 1;
        return true;
    }
    next();
    if (!more()) return fail("--" + std::string(name) + " needs a value");
    *value = next();
    return true;
}

bool Args::option(std::string_view name, long long* value) {
    std::string text;
    if (!option(name, &text)) return false;
    if (!ok()) return true;
    errno = 0;
    char* end = nullptr;
    const long long v = std::strtoll(text.c_str(), &end, 10);
    if (text.empty() || *end != '\0' || errno == ERANGE) return fail("--" + std::string(name) + ": '" + text + "' is not an integer");
    *value = v;
    return true;
}

bool Args::option(std::string_view name, int* value) {
    long long v = 0;
    if (!option(name, &v)) return false;
    if (!ok()) return true;
    if (v < -2147483647LL - 1 || v > 2147483647LL) return fail("--" + std::string(name) + ": " + std::to_string(v) + " is out of range");
    *value = static_cast<int>(v);
    return true;
}

bool Args::option(std::string_view name, double* value) {
    std::string text;
    if (!option(name, &text)) return false;
    if (!ok()) return true;
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0') return fail("--" + std::string(name) + ": '" + text + "' is not a number");
    *value = v;
    return true;
}

Status Args::unexpected() {
    fail(std::string("unexpected argument '") + peek() + "'");
    next();
    return status();
}

Status Args::status() const {
    if (ok()) return {};
    return Error::make(ErrorCode::kInvalidArgument, "%s", error_.c_str());
}

Result<CommandLine> parse_command_line(int argc, char** argv, const std::vector<std::string>& flags) {
    Args a(argc, argv);
    if (!a.more()) return Error(ErrorCode::kInvalidArgument, "no command");
    CommandLine c;
    c.command = a.next();
    while (a.more()) {
        if (!a.at_option()) return a.unexpected();
        const std::string name = a.option_name();
        bool is_flag = false;
        for (const std::string& f : flags) is_flag = is_flag || f == name;
        if (is_flag && a.flag(name)) {
            c.options[name] = "1";
        } else {
            std::string value;
            a.take_value(&value);
            if (!a.ok()) return a.status();
            c.options[name] = value;
        }
    }
    return c;
}

}  // namespace svla
