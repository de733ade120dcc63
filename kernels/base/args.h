// svla — the one command-line reader: every svla-<name> tool and svla-run read argv with svla::Args.
// It lives on the ground floor (kernels/base/) so that firmware/ may use it as tools/ do.
//
// A cursor over argv: the tool asks, argument by argument, "is this --name?" and takes its value.
// Options are `--name VALUE` or `--name=VALUE`; flags are `--name`; anything else is a word (a command
// or an input) that the tool takes with next(). Values that must be numbers are checked, so
// `--threads x` is refused with a message instead of becoming 0.
//
//   svla::Args a(argc, argv, 2);
//   while (a.more() && a.at_option()) {
//       if (a.flag("quick")) quick = true;
//       else if (a.option("threads", &threads)) {}
//       else return usage(a.unexpected());
//   }
//   if (!a.ok()) return usage(a.status());
#pragma once

#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "kernels/base/status.h"

namespace svla {

class Args {
public:
    Args(int argc, char** argv, int first = 1) : argc_(argc), argv_(argv), i_(first) {}

    bool more() const { return i_ < argc_; }
    const char* peek() const { return more() ? argv_[i_] : ""; }
    const char* next() { return more() ? argv_[i_++] : ""; }
    // The next argument starts with "--".
    bool at_option() const;
    // The next argument's option name: "threads" for "--threads" and "--threads=4"; "" for a word.
    std::string option_name() const;

    // The next argument is the flag --name: takes it.
    bool flag(std::string_view name);
    // The next argument is --name: takes it and its value. A missing or malformed value is recorded
    // (ok() turns false) and still returns true, so a chain of else-ifs stops at it.
    bool option(std::string_view name, std::string* value);
    bool option(std::string_view name, const char** value);
    bool option(std::string_view name, int* value);
    bool option(std::string_view name, long long* value);
    bool option(std::string_view name, double* value);
    // Takes the next argument, whatever option it is, and its value (inline after '=' or the next
    // argument): for tools whose options come from a table.
    bool take_value(std::string* value);
    // True when the next argument carries its value inline (--name=value).
    bool has_inline_value() const;

    // Records "unexpected argument 'X'" for the next argument, takes it, and returns the status.
    Status unexpected();
    bool ok() const { return error_.empty(); }
    Status status() const;

private:
    bool is(std::string_view name) const;
    bool fail(std::string message);

    int argc_;
    char** argv_;
    int i_;
    std::string error_;
};

// A command word followed only by options, all read into a map (flags hold "1"): for tools that look
// options up by name after parsing (svla-fast, svla-text).
struct CommandLine {
    std::string command;
    std::map<std::string, std::string> options;

    bool has(const std::string& name) const { return options.count(name) != 0; }
    std::string get(const std::string& name) const {
        auto it = options.find(name);
        return it == options.end() ? std::string() : it->second;
    }
};

// `flags` name the options that take no value.
Result<CommandLine> parse_command_line(int argc, char** argv, const std::vector<std::string>& flags);

}  // namespace svla
