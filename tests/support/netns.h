// svla tests — a private network namespace for tests that open sockets (DDS, TCP peers).
//
// enter_private_network() moves the calling process (call it from the main thread before any other
// thread or socket exists) into a new network namespace with only the loopback device, up, with
// multicast on and 224.0.0.0/4 routed to it — so DDS discovery works with its defaults and no packet
// can leave the test. It is docs/robot-io.md §4.2's `unshare -n; ip link set lo up; ip link set lo
// multicast on; ip route add 224.0.0.0/4 dev lo`, done with syscalls. Needs root (CAP_SYS_ADMIN);
// returns false with the reason otherwise, and the caller skips.
#pragma once

#include <chrono>
#include <cstdlib>
#include <string>
#include <thread>

#include "tests/support/peer.h"

namespace svla::test {

bool enter_private_network(std::string* why_not);
// True once enter_private_network() succeeded in this process (or an ancestor put us in one).
bool in_private_network();

// Polls `condition` every 2 ms until it holds or `timeout` passes (discovery, delivery).
template <class F>
bool wait_until(F&& condition, std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (!condition()) {
        if (std::chrono::steady_clock::now() > until) return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return true;
}

}  // namespace svla::test

// In a GoogleTest body: enter the private network once per process, or skip the test saying why —
// under CI=true fail instead (the DDS tests and their peers must run in CI, never quietly skip).
#define SVLA_REQUIRE_PRIVATE_NETWORK()                                                            \
    do {                                                                                          \
        static std::string svla_netns_why;                                                        \
        static const bool svla_netns_ok = ::svla::test::enter_private_network(&svla_netns_why);   \
        if (!svla_netns_ok) SVLA_PEER_MISSING("no private network namespace (" << svla_netns_why << ")"); \
    } while (0)

// Under qemu-user (tests/run.sh's cross runs set SVLA_TOOL_PREFIX) two Fast DDS participants of one
// process never discover each other over UDP in the private namespace (0 matches in 30 s, Fast DDS
// 2.9.1 under Debian's qemu-user 7.2); a test that needs two participants says so and runs on the
// host only. Tests of one participant run under emulation as everywhere.
#define SVLA_SKIP_TWO_PARTICIPANTS_UNDER_EMULATION()                                                  \
    do {                                                                                          \
        if (std::getenv("SVLA_TOOL_PREFIX"))                                                      \
            GTEST_SKIP() << "two DDS participants never discover each other under qemu-user; this test runs on the host"; \
    } while (0)
