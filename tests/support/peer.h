// svla tests — a GoogleTest body whose independent peer (a tool, a library, a network namespace) is
// missing: SVLA_PEER_MISSING("sha256sum not installed") skips the test on a developer's machine and
// FAILS it under CI=true, where a missing peer must never pass as a quiet skip.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>

namespace svla::test {

inline bool running_in_ci() {
    const char* ci = std::getenv("CI");
    return ci && std::strcmp(ci, "true") == 0;
}

}  // namespace svla::test

#define SVLA_PEER_MISSING(message)                                                                       \
    do {                                                                                                 \
        if (::svla::test::running_in_ci()) FAIL() << "CI=true, a missing peer is a failure: " << message; \
        GTEST_SKIP() << message;                                                                         \
    } while (0)
