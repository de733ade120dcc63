// svla tests — where the repository, its test data and the build are.
#pragma once

#include <cstdlib>
#include <string>

namespace svla::test {

// The repository root: $SVLA_ROOT when set (tests/run.sh sets it), else the source dir the test was
// compiled from.
inline std::string repo_root() {
    if (const char* r = std::getenv("SVLA_ROOT")) return r;
    return SVLA_SOURCE_DIR;
}
// A file of the bundled test data, e.g. data_path("stories260K/stories260K.bin").
inline std::string data_path(const std::string& rel) { return repo_root() + "/tests/data/" + rel; }
// The build folder of this test binary (build/, build/san/, build/aarch64/...).
inline std::string build_dir() {
    if (const char* b = std::getenv("SVLA_BUILD")) return b;
    return SVLA_BUILD_DIR;
}
inline std::string bin_path(const std::string& name) { return build_dir() + "/bin/" + name; }
// A shell command prefix that runs one of the build's binaries, e.g. tool_command("svla-convert") + " --help".
// In a cross build the runner sets $SVLA_TOOL_PREFIX (qemu-aarch64-static -cpu …), since the kernel here
// cannot exec foreign binaries by itself.
inline std::string tool_command(const std::string& name) {
    std::string prefix;
    if (const char* p = std::getenv("SVLA_TOOL_PREFIX"); p && *p) prefix = std::string(p) + " ";
    return prefix + "'" + bin_path(name) + "'";
}

}  // namespace svla::test
