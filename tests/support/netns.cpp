// svla tests — private network namespace. See netns.h.
#include "tests/support/netns.h"

#include <arpa/inet.h>
#include <net/if.h>
#include <net/route.h>
#include <netinet/in.h>
#include <sched.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace svla::test {
namespace {

bool fail(std::string* why, const char* what) {
    if (why) *why = std::string(what) + ": " + std::strerror(errno);
    return false;
}

}  // namespace

bool in_private_network() {
    const char* v = std::getenv("SVLA_PRIVATE_NETNS");
    return v && v[0] == '1';
}

bool enter_private_network(std::string* why_not) {
    if (in_private_network()) return true;
    if (unshare(CLONE_NEWNET) != 0) return fail(why_not, "unshare(CLONE_NEWNET) (needs root)");
    const int fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0) return fail(why_not, "socket");
    ifreq ifr{};
    std::strncpy(ifr.ifr_name, "lo", IFNAMSIZ - 1);
    if (ioctl(fd, SIOCGIFFLAGS, &ifr) != 0) return close(fd), fail(why_not, "SIOCGIFFLAGS lo");
    ifr.ifr_flags = static_cast<short>(ifr.ifr_flags | IFF_UP | IFF_MULTICAST);
    if (ioctl(fd, SIOCSIFFLAGS, &ifr) != 0) return close(fd), fail(why_not, "SIOCSIFFLAGS lo up multicast");
    rtentry route{};
    auto* dst = reinterpret_cast<sockaddr_in*>(&route.rt_dst);
    auto* mask = reinterpret_cast<sockaddr_in*>(&route.rt_genmask);
    dst->sin_family = mask->sin_family = AF_INET;
    inet_pton(AF_INET, "224.0.0.0", &dst->sin_addr);
    inet_pton(AF_INET, "240.0.0.0", &mask->sin_addr);
    char dev[] = "lo";
    route.rt_dev = dev;
    route.rt_flags = RTF_UP;
    if (ioctl(fd, SIOCADDRT, &route) != 0 && errno != EEXIST) return close(fd), fail(why_not, "SIOCADDRT 224.0.0.0/4 dev lo");
    close(fd);
    setenv("SVLA_PRIVATE_NETNS", "1", 1);  // children (spawned helpers) inherit the namespace
    return true;
}

}  // namespace svla::test
