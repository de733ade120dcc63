#include "hal/can/socketcan_bus.h"

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace svla::hal::can {

static_assert(CanFrame::kEffFlag == CAN_EFF_FLAG && CanFrame::kRtrFlag == CAN_RTR_FLAG &&
              CanFrame::kErrFlag == CAN_ERR_FLAG, "CanFrame id flags must be SocketCAN's");
static_assert(CanFrame::kBrs == CANFD_BRS && CanFrame::kEsi == CANFD_ESI, "FD flags");
static_assert(CanFilter::kInvert == CAN_INV_FILTER, "filter invert bit");

SocketCanBus::~SocketCanBus() { close(); }

void SocketCanBus::close() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
}

Status SocketCanBus::open(const char* iface, const SocketCanOptions& options) {
    close();
    options_ = options;
    state_ = BusErrorState{};
    std::snprintf(name_, sizeof name_, "%s", iface);
    if (std::strlen(iface) >= IFNAMSIZ)
        return Error::make(ErrorCode::kInvalidArgument, "SocketCAN: interface name '%s' is too long", iface);

    int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (fd < 0) {
        int e = errno;
        if (e == EAFNOSUPPORT || e == EPROTONOSUPPORT)
            return Error::make(ErrorCode::kUnsupported,
                               "SocketCAN: this kernel has no CAN support (socket(PF_CAN): %s); "
                               "use the SimBus, or the VM test (tests/vm/)", std::strerror(e));
        return Error::make(ErrorCode::kIo, "SocketCAN: socket(PF_CAN, SOCK_RAW, CAN_RAW): %s", std::strerror(e));
    }
    fd_ = fd;
    auto fail = [&](const char* what) {
        Error e = Error::make(ErrorCode::kIo, "SocketCAN %s: %s: %s", iface, what, std::strerror(errno));
        close();
        return e;
    };

    ifreq ifr{};
    std::memcpy(ifr.ifr_name, iface, std::strlen(iface) + 1);
    if (ioctl(fd_, SIOCGIFINDEX, &ifr) < 0) {
        Error e = Error::make(ErrorCode::kNotFound, "SocketCAN: no interface '%s' (%s); is it created and up?",
                              iface, std::strerror(errno));
        close();
        return e;
    }
    const int ifindex = ifr.ifr_ifindex;

    if (options.fd) {
        if (ioctl(fd_, SIOCGIFMTU, &ifr) < 0) return fail("SIOCGIFMTU");
        if (ifr.ifr_mtu != CANFD_MTU) {
            Error e = Error::make(ErrorCode::kUnsupported, "SocketCAN %s: MTU %d, not CAN FD capable (needs %d)",
                                  iface, ifr.ifr_mtu, static_cast<int>(CANFD_MTU));
            close();
            return e;
        }
        int on = 1;
        if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) < 0) return fail("CAN_RAW_FD_FRAMES");
    }
    int loopback = options.loopback ? 1 : 0, own = options.receive_own ? 1 : 0, on = 1;
    if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_LOOPBACK, &loopback, sizeof loopback) < 0) return fail("CAN_RAW_LOOPBACK");
    if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof own) < 0) return fail("CAN_RAW_RECV_OWN_MSGS");
    if (setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMP, &on, sizeof on) < 0) return fail("SO_TIMESTAMP");
    if (setsockopt(fd_, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) < 0) return fail("SO_RXQ_OVFL");
    SVLA_TRY(set_error_mask(options.error_mask));

    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifindex;
    if (bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) return fail("bind");
    return {};
}

Status SocketCanBus::set_error_mask(uint32_t classes) {
    if (fd_ < 0) return Error(ErrorCode::kState, "SocketCAN: not open");
    can_err_mask_t mask = classes & CAN_ERR_MASK;
    if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &mask, sizeof mask) < 0)
        return Error::make(ErrorCode::kIo, "SocketCAN %s: CAN_RAW_ERR_FILTER: %s", name_, std::strerror(errno));
    options_.error_mask = classes;
    return {};
}

Status SocketCanBus::set_filters(const CanFilter* filters, int n) {
    if (fd_ < 0) return Error(ErrorCode::kState, "SocketCAN: not open");
    if (n < 0 || n > kMaxFilters)
        return Error::make(ErrorCode::kInvalidArgument, "SocketCAN %s: %d filters (at most %d)", name_, n, kMaxFilters);
    can_filter kf[kMaxFilters];
    for (int i = 0; i < n; i++) {
        kf[i].can_id = filters[i].id;
        kf[i].can_mask = filters[i].mask;
    }
    // n == 0: setsockopt(NULL, 0) means "receive no data frames" (can.rst).
    if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, n ? kf : nullptr, static_cast<socklen_t>(n * sizeof(can_filter))) < 0)
        return Error::make(ErrorCode::kIo, "SocketCAN %s: CAN_RAW_FILTER: %s", name_, std::strerror(errno));
    return {};
}

Status SocketCanBus::write_frame(const void* buf, size_t n, const CanFrame& f) {
    const int64_t deadline = monotonic_clock().now_ns() + options_.tx_wait_ns;
    for (;;) {
        ssize_t w = ::write(fd_, buf, n);
        if (w == static_cast<ssize_t>(n)) return {};
        int e = w < 0 ? errno : EIO;
        if (e == EINTR) continue;
        if (e != ENOBUFS && e != EAGAIN) {
            if (e == ENETDOWN)
                return Error::make(ErrorCode::kDevice, "SocketCAN %s: interface is down (frame 0x%X not sent)",
                                   name_, f.ident());
            return Error::make(ErrorCode::kIo, "SocketCAN %s: write frame 0x%X: %s", name_, f.ident(), std::strerror(e));
        }
        // Back-pressure: the device queue (ENOBUFS) or the socket buffer (EAGAIN) is full. Wait
        // for room as can-utils cangen does, but only for tx_wait_ns: a 1 kHz loop cannot wait.
        const int64_t left = deadline - monotonic_clock().now_ns();
        if (left <= 0) {
            state_.tx_backpressure++;
            return Error::make(ErrorCode::kIo, "SocketCAN %s: TX queue full (%s) for %lld us; frame 0x%X not sent "
                               "(raise txqueuelen, or lower the bus load)", name_,
                               e == ENOBUFS ? "ENOBUFS" : "EAGAIN",
                               static_cast<long long>(options_.tx_wait_ns / 1000), f.ident());
        }
        pollfd p{fd_, POLLOUT, 0};
        timespec ts{static_cast<time_t>(left / 1'000'000'000), static_cast<long>(left % 1'000'000'000)};
        ppoll(&p, 1, &ts, nullptr);
    }
}

Status SocketCanBus::send(const CanFrame& f) {
    if (fd_ < 0) return Error(ErrorCode::kState, "SocketCAN: not open");
    if (!is_well_formed(f) || f.is_error())
        return Error::make(ErrorCode::kInvalidArgument, "SocketCAN %s: malformed frame id 0x%X len %u", name_, f.id, f.len);
    if (state_.state == BusState::kBusOff)
        return Error::make(ErrorCode::kDevice, "SocketCAN %s: controller is bus-off; frame 0x%X not sent", name_, f.ident());
    if (f.is_fd()) {
        if (!options_.fd) return Error::make(ErrorCode::kInvalidArgument, "SocketCAN %s: CAN FD frame on a classic socket", name_);
        canfd_frame k{};
        k.can_id = f.id;
        k.len = f.len;
        k.flags = static_cast<uint8_t>(f.flags & (CANFD_BRS | CANFD_ESI));
        std::memcpy(k.data, f.data, f.len);
        return write_frame(&k, CANFD_MTU, f);
    }
    can_frame k{};
    k.can_id = f.id;
    k.len = f.len;
    std::memcpy(k.data, f.data, f.len);
    return write_frame(&k, CAN_MTU, f);
}

Result<bool> SocketCanBus::receive(CanFrame& f) {
    if (fd_ < 0) return Error(ErrorCode::kState, "SocketCAN: not open");
    for (;;) {
        canfd_frame k;
        iovec iov{&k, sizeof k};
        alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timeval)) + CMSG_SPACE(sizeof(uint32_t))];
        msghdr msg{};
        msg.msg_iov = &iov;
        msg.msg_iovlen = 1;
        msg.msg_control = control;
        msg.msg_controllen = sizeof control;
        ssize_t n = recvmsg(fd_, &msg, MSG_DONTWAIT);
        if (n < 0) {
            if (errno == EINTR) continue;
            if (errno == EAGAIN || errno == EWOULDBLOCK) return false;
            return Error::make(ErrorCode::kIo, "SocketCAN %s: recvmsg: %s", name_, std::strerror(errno));
        }
        f = CanFrame{};
        for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c; c = CMSG_NXTHDR(&msg, c)) {
            if (c->cmsg_level != SOL_SOCKET) continue;
            if (c->cmsg_type == SCM_TIMESTAMP) {
                timeval tv;
                std::memcpy(&tv, CMSG_DATA(c), sizeof tv);
                f.timestamp_ns = static_cast<int64_t>(tv.tv_sec) * 1'000'000'000 + tv.tv_usec * 1000;
            } else if (c->cmsg_type == SO_RXQ_OVFL) {
                uint32_t drops;
                std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
                if (drops != rxq_drops_) state_.rx_overflows += drops - rxq_drops_;
                rxq_drops_ = drops;
            }
        }
        if (n == static_cast<ssize_t>(CANFD_MTU)) {
            f.flags = static_cast<uint8_t>(CanFrame::kFd | (k.flags & (CANFD_BRS | CANFD_ESI)));
        } else if (n != static_cast<ssize_t>(CAN_MTU)) {
            state_.malformed_frames++;  // not a frame size this socket can produce: skip it
            continue;
        }
        f.id = k.can_id;
        f.len = k.len > CanFrame::kMaxFdLen ? CanFrame::kMaxFdLen : k.len;
        std::memcpy(f.data, k.data, f.len);
        if (!is_well_formed(f)) {
            state_.malformed_frames++;
            continue;
        }
        if (f.is_error()) apply_error_frame(state_, f);
        return true;
    }
}

Result<bool> SocketCanBus::wait_readable(int64_t deadline_ns) {
    if (fd_ < 0) return Error(ErrorCode::kState, "SocketCAN: not open");
    for (;;) {
        int64_t left = deadline_ns - monotonic_clock().now_ns();
        if (left < 0) left = 0;
        pollfd p{fd_, POLLIN, 0};
        timespec ts{static_cast<time_t>(left / 1'000'000'000), static_cast<long>(left % 1'000'000'000)};
        int r = ppoll(&p, 1, &ts, nullptr);
        if (r < 0) {
            if (errno == EINTR) continue;
            return Error::make(ErrorCode::kIo, "SocketCAN %s: poll: %s", name_, std::strerror(errno));
        }
        if (r > 0 && (p.revents & POLLIN)) return true;
        if (r > 0 && (p.revents & (POLLERR | POLLHUP | POLLNVAL)))
            return Error::make(ErrorCode::kIo, "SocketCAN %s: socket error (revents 0x%x)", name_, p.revents);
        if (left == 0) return false;
    }
}

}  // namespace svla::hal::can
