// The tests that run inside the VM (tests/vm/socketcan_vm_test.sh boots Debian's kernel with can,
// can-raw, can-dev and vcan loaded, vcan0 and an FD-capable vcan1 up): the SocketCAN backend on a
// real kernel CAN stack, then the CANopen bring-up and the fault tests with the simulated drives on
// the same vcan0 (their own socket, their own thread), exactly as on a bus with real drives.
//
// Linked statically (g++ -static): the initramfs holds nothing but busybox, four modules and this.
// Timing is generous — the VM is emulated (TCG, no KVM) and runs at a fraction of native speed:
// SYNC every 10 ms, heartbeats 20 ms / 250 ms.
#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <netdb.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>

#include "hal/arm/can_arm_config.h"
#include "hal/arm/franka_can_arm.h"
#include "hal/can/socketcan_bus.h"
#include "hal/sim/fault_injector.h"
#include "hal/sim/sim_robot.h"
#include "tests/hal/sim_world.h"

namespace svla::vm {
namespace {

using namespace hal;
using can::CanFrame;
using test::ready_pose;

int64_t realtime_ns() {
    timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

bool contains(const char* s, const char* what) { return std::string(s).find(what) != std::string::npos; }

// A raw CAN_RAW socket of our own on vcan0: how a test puts frames on the wire that SocketCanBus
// itself would refuse to send (error frames, garbage).
class RawSocket {
public:
    explicit RawSocket(const char* iface) {
        fd_ = socket(PF_CAN, SOCK_RAW, CAN_RAW);
        ifreq ifr{};
        std::snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", iface);
        ioctl(fd_, SIOCGIFINDEX, &ifr);
        sockaddr_can addr{};
        addr.can_family = AF_CAN;
        addr.can_ifindex = ifr.ifr_ifindex;
        bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr);
    }
    ~RawSocket() { close(fd_); }
    bool send(uint32_t id, const uint8_t* data, uint8_t len) {
        can_frame f{};
        f.can_id = id;
        f.len = len;
        std::memcpy(f.data, data, len);
        return write(fd_, &f, CAN_MTU) == static_cast<ssize_t>(CAN_MTU);
    }
    int fd() const { return fd_; }

private:
    int fd_ = -1;
};

// ---------------------------------------------------------------------------------------------
// The SocketCAN backend on the kernel's CAN stack.

TEST(VmSocketCan, SendReceiveWithKernelTimestampsAndFilters) {
    can::SocketCanBus a, b;
    Status sa = a.open("vcan0");
    ASSERT_TRUE(sa.ok()) << sa.message();
    ASSERT_TRUE(b.open("vcan0").ok());
    const uint8_t d[4] = {0xDE, 0xAD, 0xBE, 0xEF};
    const int64_t before = realtime_ns();
    ASSERT_TRUE(a.send(CanFrame::make(0x123, d, 4)).ok());
    ASSERT_TRUE(*b.wait_readable(a.clock().now_ns() + 1'000'000'000));
    CanFrame f;
    ASSERT_TRUE(*b.receive(f));
    EXPECT_EQ(f.id, 0x123u);
    ASSERT_EQ(f.len, 4);
    EXPECT_EQ(std::memcmp(f.data, d, 4), 0);
    // SO_TIMESTAMP: the kernel's receive time, CLOCK_REALTIME, between send and now.
    EXPECT_GE(f.timestamp_ns, before - 1'000'000);
    EXPECT_LE(f.timestamp_ns, realtime_ns() + 1'000'000);
    EXPECT_FALSE(*a.receive(f));  // own frames are not received (CAN_RAW_RECV_OWN_MSGS off)

    // CAN_RAW_FILTER in the kernel.
    const can::CanFilter only200[] = {{0x200, 0x7FF | CanFrame::kEffFlag | CanFrame::kRtrFlag}};
    ASSERT_TRUE(b.set_filters(only200, 1).ok());
    ASSERT_TRUE(a.send(CanFrame::make(0x123, d, 1)).ok());
    ASSERT_TRUE(a.send(CanFrame::make(0x200, d, 2)).ok());
    ASSERT_TRUE(*b.wait_readable(a.clock().now_ns() + 1'000'000'000));
    ASSERT_TRUE(*b.receive(f));
    EXPECT_EQ(f.id, 0x200u);
    EXPECT_FALSE(*b.receive(f));
    ASSERT_TRUE(b.set_filters(nullptr, 0).ok());  // nothing at all
    ASSERT_TRUE(a.send(CanFrame::make(0x200, d, 2)).ok());
    EXPECT_FALSE(*b.wait_readable(a.clock().now_ns() + 50'000'000));
}

TEST(VmSocketCan, ClearErrorsForMissingInterfaceAndNoFd) {
    can::SocketCanBus bus;
    Status s = bus.open("vcan9");
    EXPECT_EQ(s.code(), ErrorCode::kNotFound) << s.message();
    can::SocketCanOptions fd;
    fd.fd = true;
    Status c = bus.open("vcan0", fd);  // MTU 16: classic only
    EXPECT_EQ(c.code(), ErrorCode::kUnsupported) << c.message();
    EXPECT_TRUE(contains(c.message(), "MTU 16")) << c.message();
}

TEST(VmSocketCan, CanFdFramesOnAnFdInterface) {
    can::SocketCanOptions fd;
    fd.fd = true;
    can::SocketCanBus a, b;
    Status s = a.open("vcan1", fd);
    ASSERT_TRUE(s.ok()) << s.message();
    ASSERT_TRUE(b.open("vcan1", fd).ok());
    CanFrame f;
    f.id = 0x321;
    f.flags = CanFrame::kFd | CanFrame::kBrs;
    f.len = 64;
    for (int i = 0; i < 64; i++) f.data[i] = static_cast<uint8_t>(i);
    ASSERT_TRUE(a.send(f).ok());
    const uint8_t d[2] = {1, 2};
    ASSERT_TRUE(a.send(CanFrame::make(0x322, d, 2)).ok());  // classic frames pass too
    CanFrame g;
    ASSERT_TRUE(*b.wait_readable(a.clock().now_ns() + 1'000'000'000));
    ASSERT_TRUE(*b.receive(g));
    EXPECT_TRUE(g.is_fd());
    EXPECT_TRUE(g.flags & CanFrame::kBrs);
    ASSERT_EQ(g.len, 64);
    EXPECT_EQ(g.data[63], 63);
    ASSERT_TRUE(*b.wait_readable(a.clock().now_ns() + 1'000'000'000));
    ASSERT_TRUE(*b.receive(g));
    EXPECT_FALSE(g.is_fd());
    EXPECT_EQ(g.len, 2);
}

TEST(VmSocketCan, ErrorFramesThroughCanRawErrFilter) {
    can::SocketCanBus bus;
    ASSERT_TRUE(bus.open("vcan0").ok());  // error mask: bus-off, restarted, controller, ACK, …
    RawSocket raw("vcan0");
    uint8_t passive[8] = {0, CAN_ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 140, 0};
    ASSERT_TRUE(raw.send(CAN_ERR_FLAG | CAN_ERR_CRTL | CAN_ERR_CNT, passive, 8));
    CanFrame f;
    ASSERT_TRUE(*bus.wait_readable(bus.clock().now_ns() + 1'000'000'000)) << "no error frame from the kernel";
    ASSERT_TRUE(*bus.receive(f));
    EXPECT_TRUE(f.is_error());
    EXPECT_EQ(bus.error_state().state, can::BusState::kErrorPassive);
    EXPECT_EQ(bus.error_state().tx_error_counter, 140);
    uint8_t zero[8] = {};
    ASSERT_TRUE(raw.send(CAN_ERR_FLAG | CAN_ERR_BUSOFF, zero, 8));
    ASSERT_TRUE(*bus.wait_readable(bus.clock().now_ns() + 1'000'000'000));
    ASSERT_TRUE(*bus.receive(f));
    EXPECT_EQ(bus.error_state().state, can::BusState::kBusOff);
    EXPECT_EQ(bus.send(CanFrame::make(0x100, zero, 1)).code(), ErrorCode::kDevice);
    ASSERT_TRUE(raw.send(CAN_ERR_FLAG | CAN_ERR_RESTARTED, zero, 8));
    ASSERT_TRUE(*bus.wait_readable(bus.clock().now_ns() + 1'000'000'000));
    ASSERT_TRUE(*bus.receive(f));
    EXPECT_EQ(bus.error_state().state, can::BusState::kErrorActive);
    EXPECT_TRUE(bus.send(CanFrame::make(0x100, zero, 1)).ok());
    // With the error mask cleared, error frames no longer arrive.
    ASSERT_TRUE(bus.set_error_mask(0).ok());
    ASSERT_TRUE(raw.send(CAN_ERR_FLAG | CAN_ERR_BUSOFF, zero, 8));
    EXPECT_FALSE(*bus.wait_readable(bus.clock().now_ns() + 50'000'000));
}

TEST(VmSocketCan, ReceiveQueueOverflowIsCounted) {
    can::SocketCanBus tx, rx;
    ASSERT_TRUE(tx.open("vcan0").ok());
    ASSERT_TRUE(rx.open("vcan0").ok());
    int small = 4096;  // the kernel doubles it; still only a few dozen frames
    ASSERT_EQ(setsockopt(rx.fd(), SOL_SOCKET, SO_RCVBUF, &small, sizeof small), 0);
    const uint8_t d[8] = {};
    int sent = 0;
    for (int i = 0; i < 2000; i++) sent += tx.send(CanFrame::make(0x300, d, 8)).ok() ? 1 : 0;
    int got = 0;
    CanFrame f;
    while (*rx.receive(f)) got++;
    // The kernel stamps each queued frame with the socket's drop count so far: the frames that
    // fitted came before the drops, so one more frame brings the count.
    ASSERT_TRUE(tx.send(CanFrame::make(0x301, d, 8)).ok());
    ASSERT_TRUE(*rx.wait_readable(rx.clock().now_ns() + 1'000'000'000));
    ASSERT_TRUE(*rx.receive(f));
    EXPECT_EQ(f.ident(), 0x301u);
    std::printf("[ figures  ] vcan0: %d frames sent, %d received, %u dropped by a small SO_RCVBUF (SO_RXQ_OVFL)\n", sent, got,
                rx.rx_queue_drops());
    EXPECT_GT(sent, got);
    EXPECT_GT(rx.rx_queue_drops(), 0u);
    EXPECT_EQ(rx.error_state().rx_overflows, rx.rx_queue_drops());
}

// ---------------------------------------------------------------------------------------------
// CANopen over the kernel: the arm on one socket, the simulated drives on another, same vcan0.

arm::CanArmConfig vm_config() {
    arm::CanArmConfig c = arm::default_franka_config();
    std::snprintf(c.source, sizeof c.source, "VM test (SYNC 10 ms)");
    std::snprintf(c.interface, sizeof c.interface, "vcan0");
    c.bitrate = 0;
    c.sync_period_ns = 10'000'000;
    c.feedback_deadline_ns = 8'000'000;
    c.max_missed_feedback = 10;
    c.sdo_timeout_ns = 500'000'000;
    c.boot_timeout_ns = 10'000'000'000;
    c.enable_timeout_ns = 3'000'000'000;
    c.heartbeat_producer_ms = 20;
    c.heartbeat_consumer_ms = 250;
    // The emulated VM is not real time (SYNC jitter up to tens of ms): the drives watch the master's
    // heartbeat as leniently as the master watches theirs, and the deadline and success-rate guards
    // (which judge the host here, not the arm) are off, as in svla-run's real-time simulation.
    c.master_heartbeat_ms = 20;
    c.drive_heartbeat_consumer_ms = 250;
    c.max_missed_deadlines = 0;
    c.min_command_success_rate = 0;
    return c;
}

struct VmWorld {
    arm::CanArmConfig config = vm_config();
    can::SocketCanBus arm_socket, robot_socket;
    test::CountingBus arm_bus{arm_socket};
    sim::SimRobot robot;
    sim::FaultInjector faults{robot};
    arm::FrankaCanArm arm;
    std::atomic<bool> stop{false};
    std::thread robot_thread;

    Status setup() {
        SVLA_TRY(arm_socket.open("vcan0"));
        can::SocketCanOptions quiet;
        quiet.error_mask = 0;
        SVLA_TRY(robot_socket.open("vcan0", quiet));
        sim::SimRobotConfig rc = sim::sim_robot_config(config, ready_pose(), arm::panda::kJointLimits);
        for (int i = 0; i < rc.n_drives; i++) rc.drives[i].sync_loss_periods = 50;
        SVLA_TRY(robot.init(rc, robot_socket));
        robot.power_on();
        robot_thread = std::thread([this] { (void)robot.run(stop); });
        return arm.init(arm_bus, config, arm::RobotModel::kPanda);
    }
    Status up_and_enabled() {
        SVLA_TRY(setup());
        SVLA_TRY(arm.bring_up());
        return arm.enable();
    }
    arm::ArmState state() const {
        arm::ArmState s;
        arm.read_state(s);
        return s;
    }
    ~VmWorld() {
        stop = true;
        if (robot_thread.joinable()) robot_thread.join();
    }
};

TEST(VmCanopen, BringUpToOperationEnabledAndPdoReadBack) {
    VmWorld w;
    Status s = w.up_and_enabled();
    ASSERT_TRUE(s.ok()) << s.message();
    const arm::ArmState st = w.state();
    EXPECT_EQ(st.robot_mode, arm::RobotMode::kMove);
    for (int j = 0; j < 7; j++) EXPECT_EQ(st.drive_state[j], arm::DriveState::kOperationEnabled) << j;
    EXPECT_EQ(st.gripper.drive_state, arm::DriveState::kOperationEnabled);
    // Read back through a socket of its own, while SYNC keeps running.
    can::SocketCanBus tool;
    ASSERT_TRUE(tool.open("vcan0").ok());
    canopen::SdoClient sdo;
    sdo.init(tool, nullptr, 500'000'000);
    for (int i = 0; i < w.robot.drive_count(); i++) {
        const uint8_t node = w.robot.drive(i).node_id();
        auto e1 = sdo.read<uint32_t>(node, 0x1A00, 1);
        auto e2 = sdo.read<uint32_t>(node, 0x1A00, 2);
        ASSERT_TRUE(e1.ok() && e2.ok()) << e1.message();
        EXPECT_EQ(*e1, 0x60410010u);
        EXPECT_EQ(*e2, 0x60640020u);
        auto r2 = sdo.read<uint32_t>(node, 0x1600, 2);
        ASSERT_TRUE(r2.ok());
        EXPECT_EQ(*r2, 0x607A0020u);
        ASSERT_TRUE(w.arm.cycle().ok());
    }
}

TEST(VmCanopen, CspTrajectoryFollowed) {
    VmWorld w;
    ASSERT_TRUE(w.up_and_enabled().ok());
    const arm::JointPositions q0 = ready_pose();
    const double dt = 0.01, T = 2.0;
    double max_err = 0;
    const int cycles = static_cast<int>(T / dt);
    for (int k = 1; k <= cycles + 20; k++) {
        Status c = w.arm.cycle();
        ASSERT_TRUE(c.ok()) << "cycle " << k << ": " << c.message();
        const arm::ArmState s = w.state();
        if (k > 2)
            for (int j = 0; j < 7; j++) max_err = std::max(max_err, std::fabs(s.robot.q[j] - s.q_followed[j]));
        arm::JointPositions q = q0;
        const double phase = k <= cycles ? (1 - std::cos(2 * M_PI * k * dt / T)) / 2 : 0;
        for (int j = 0; j < 7; j++) q.q[j] += 0.2 * phase;
        ASSERT_TRUE(w.arm.write_command(q).ok());
    }
    const auto& st = w.arm.stats();
    std::printf("[ figures  ] VM vcan0, SYNC 10 ms, %llu cycles: tracking error max %.1f urad; SYNC jitter max %.1f us "
                "mean %.1f us; feedback complete %.1f us after SYNC at most; %llu overruns\n",
                static_cast<unsigned long long>(st.cycles), max_err * 1e6, st.max_sync_jitter_ns / 1e3,
                st.sum_sync_jitter_ns / 1e3 / static_cast<double>(st.cycles), st.max_feedback_ns / 1e3,
                static_cast<unsigned long long>(st.overruns));
    EXPECT_FALSE(w.state().current_errors.any_stop());
    for (int j = 0; j < 7; j++) EXPECT_NEAR(w.state().robot.q[j], q0.q[j], 1e-3);
    EXPECT_LT(max_err, 0.05);
}

TEST(VmCanopen, HeartbeatLossQuickStopsEveryDrive) {
    VmWorld w;
    ASSERT_TRUE(w.up_and_enabled().ok());
    ASSERT_TRUE(w.faults.heartbeat_loss(4).ok());
    Status err;
    for (int k = 0; k < 200 && err.ok(); k++) err = w.arm.cycle();
    ASSERT_FALSE(err.ok());
    EXPECT_TRUE(contains(err.message(), "heartbeat of joint4 (node 4) lost")) << err.message();
    int periods = 0;
    auto stopped = [&] {
        const arm::ArmState s = w.state();
        for (int j = 0; j < 7; j++)
            if (s.drive_state[j] != arm::DriveState::kQuickStopActive) return false;
        return true;
    };
    while (!stopped() && periods < 10) {
        (void)w.arm.cycle();
        periods++;
    }
    EXPECT_TRUE(stopped());
    EXPECT_LE(periods, 3);
}

TEST(VmCanopen, EmcySurfacesWithItsCode) {
    VmWorld w;
    ASSERT_TRUE(w.up_and_enabled().ok());
    ASSERT_TRUE(w.faults.emergency(3, 0x2310, 0x03).ok());
    Status err;
    for (int k = 0; k < 50 && err.ok(); k++) err = w.arm.cycle();
    ASSERT_FALSE(err.ok());
    EXPECT_TRUE(contains(err.message(), "EMCY from joint3 (node 3): 0x2310")) << err.message();
    for (int k = 0; k < 5; k++) (void)w.arm.cycle();
    EXPECT_EQ(w.state().current_errors.emcy_code[2], 0x2310);
    Status r = w.arm.recover();
    ASSERT_TRUE(r.ok()) << r.message();
    ASSERT_TRUE(w.arm.enable().ok());
}

TEST(VmCanopen, SdoAbortAndTimeout) {
    VmWorld w;
    ASSERT_TRUE(w.up_and_enabled().ok());
    canopen::SdoClient& sdo = w.arm.master().sdo();
    EXPECT_EQ(sdo.write<uint32_t>(2, 0x2345, 0, 1).code(), ErrorCode::kDevice);
    EXPECT_EQ(sdo.last_abort_code(), 0x06020000u);
    ASSERT_TRUE(w.faults.silence(5).ok());
    Result<uint32_t> r = sdo.read<uint32_t>(5, 0x1000, 0);
    EXPECT_EQ(r.error().code(), ErrorCode::kTimeout) << r.message();
    EXPECT_EQ(sdo.last_abort_code(), 0x05040000u);
}

TEST(VmCanopen, BusOffStopsSendingUntilRestartAndRecovery) {
    VmWorld w;
    ASSERT_TRUE(w.up_and_enabled().ok());
    RawSocket raw("vcan0");
    const uint8_t zero[8] = {};
    ASSERT_TRUE(raw.send(CAN_ERR_FLAG | CAN_ERR_BUSOFF, zero, 8));
    Status err;
    for (int k = 0; k < 20 && err.ok(); k++) err = w.arm.cycle();
    ASSERT_FALSE(err.ok());
    EXPECT_TRUE(contains(err.message(), "bus-off")) << err.message();
    const uint64_t attempts = w.arm_bus.attempts;
    for (int k = 0; k < 20; k++) (void)w.arm.cycle();
    EXPECT_EQ(w.arm_bus.attempts, attempts);
    ASSERT_TRUE(raw.send(CAN_ERR_FLAG | CAN_ERR_RESTARTED, zero, 8));
    for (int k = 0; k < 5; k++) (void)w.arm.cycle();
    EXPECT_GT(w.arm_bus.attempts, attempts);
    Status r = w.arm.recover();
    ASSERT_TRUE(r.ok()) << r.message();
    ASSERT_TRUE(w.arm.enable().ok());
}

TEST(VmCanopen, MalformedTrafficNeverMovesAJoint) {
    VmWorld w;
    ASSERT_TRUE(w.up_and_enabled().ok());
    RawSocket raw("vcan0");
    uint64_t rng = 99;
    auto next = [&] {
        rng = rng * 6364136223846793005ull + 1442695040888963407ull;
        return static_cast<uint32_t>(rng >> 33);
    };
    static const uint16_t kBases[] = {0x080, 0x180, 0x280, 0x380, 0x480, 0x580, 0x700};
    for (int k = 0; k < 100; k++) {
        for (int n = 0; n < 10; n++) {
            uint8_t d[8];
            for (uint8_t& b : d) b = static_cast<uint8_t>(next());
            const uint32_t id = kBases[next() % 7] + 1 + next() % 8;
            ASSERT_TRUE(raw.send(id, d, static_cast<uint8_t>(next() % 9)));
        }
        (void)w.arm.cycle();
        if (w.state().robot_mode == arm::RobotMode::kMove) (void)w.arm.write_command(ready_pose());
    }
    for (int j = 0; j < 7; j++) {
        const double truth = w.robot.drive(j).position_exact() / w.config.joints[j].counts_per_rad;
        EXPECT_NEAR(truth, ready_pose().q[j], 2e-5) << j;
    }
}

}  // namespace
}  // namespace svla::vm

// The VM has no network and no resolver. GoogleTest's result-streaming listener (unused here)
// references getaddrinfo, and glibc's static getaddrinfo would need the shared NSS libraries at run
// time; these stand-ins answer "no such name" instead, so the static link needs nothing dynamic.
extern "C" int getaddrinfo(const char*, const char*, const struct addrinfo*, struct addrinfo** res) {
    if (res) *res = nullptr;
    return EAI_FAIL;
}
extern "C" void freeaddrinfo(struct addrinfo*) {}

int main(int argc, char** argv) {
    testing::InitGoogleTest(&argc, argv);
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = RUN_ALL_TESTS();
    std::printf("SVLA-VM: tests took %.1f s inside the VM\n",
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    return rc;
}
