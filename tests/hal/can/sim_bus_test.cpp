// SimBus: broadcast to every other endpoint in order, CAN_RAW filter semantics, latency, the
// bitrate model and TX back-pressure, fault rules, bus-off/restart, and one bus shared by two
// processes through a mapped file.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <string>

#include "hal/can/sim_bus.h"
#include "tests/support/test_paths.h"

namespace svla::hal::can {
namespace {

CanFrame data_frame(uint32_t id, uint8_t b0) { return CanFrame::make(id, &b0, 1); }

TEST(SimBus, BroadcastInOrderNotToSelf) {
    SimClock clock;
    SimBus bus;
    ASSERT_TRUE(bus.create(clock).ok());
    SimBusEndpoint a, b, c;
    ASSERT_TRUE(bus.open_endpoint(a, "simA").ok());
    ASSERT_TRUE(bus.open_endpoint(b).ok());
    ASSERT_TRUE(bus.open_endpoint(c).ok());
    for (uint8_t i = 0; i < 5; i++) ASSERT_TRUE(a.send(data_frame(0x100 + i, i)).ok());
    CanFrame f;
    EXPECT_FALSE(*b.receive(f));  // not visible before the latency has passed
    clock.sleep_until(clock.now_ns() + 60'000);
    for (SimBusEndpoint* ep : {&b, &c}) {
        for (uint8_t i = 0; i < 5; i++) {
            ASSERT_TRUE(*ep->receive(f));
            EXPECT_EQ(f.ident(), 0x100u + i);
            EXPECT_EQ(f.data[0], i);
            EXPECT_GT(f.timestamp_ns, 0);
        }
        EXPECT_FALSE(*ep->receive(f));
    }
    EXPECT_FALSE(*a.receive(f));  // no loopback to the sender
    EXPECT_STREQ(a.name(), "simA");
}

TEST(SimBus, FiltersAndErrorMaskAsCanRaw) {
    SimClock clock;
    SimBus bus;
    ASSERT_TRUE(bus.create(clock).ok());
    SimBusEndpoint tx, rx;
    ASSERT_TRUE(bus.open_endpoint(tx).ok());
    ASSERT_TRUE(bus.open_endpoint(rx).ok());
    const CanFilter filters[] = {{0x180, 0x780}, {0x701 | CanFilter::kInvert, 0x7FF}};
    ASSERT_TRUE(rx.set_filters(filters, 1).ok());
    for (uint32_t id : {0x181u, 0x281u, 0x18Fu, 0x701u}) ASSERT_TRUE(tx.send(data_frame(id, 0)).ok());
    ASSERT_TRUE(bus.inject_error_frame(-1, make_error_frame(err::kAck)).ok());
    clock.sleep_until(clock.now_ns() + 100'000);
    CanFrame f;
    ASSERT_TRUE(*rx.receive(f));
    EXPECT_EQ(f.ident(), 0x181u);
    ASSERT_TRUE(*rx.receive(f));
    EXPECT_EQ(f.ident(), 0x18Fu);
    EXPECT_FALSE(*rx.receive(f));  // 0x281, 0x701 filtered; the error frame not asked for
    // Inverted filter: everything but 0x701; and the ACK error class.
    ASSERT_TRUE(rx.set_filters(filters + 1, 1).ok());
    ASSERT_TRUE(rx.set_error_mask(err::kAck).ok());
    ASSERT_TRUE(tx.send(data_frame(0x701, 0)).ok());
    ASSERT_TRUE(tx.send(data_frame(0x702, 0)).ok());
    ASSERT_TRUE(bus.inject_error_frame(-1, make_error_frame(err::kAck)).ok());
    clock.sleep_until(clock.now_ns() + 100'000);
    ASSERT_TRUE(*rx.receive(f));
    EXPECT_EQ(f.ident(), 0x702u);
    ASSERT_TRUE(*rx.receive(f));
    EXPECT_TRUE(f.is_error());
    EXPECT_EQ(rx.error_state().ack_errors, 1u);
    // No filters at all: nothing (setsockopt(CAN_RAW_FILTER, NULL, 0)).
    ASSERT_TRUE(rx.set_filters(nullptr, 0).ok());
    ASSERT_TRUE(tx.send(data_frame(0x123, 0)).ok());
    clock.sleep_until(clock.now_ns() + 100'000);
    EXPECT_FALSE(*rx.receive(f));
}

TEST(SimBus, BitrateModelAndTxQueueBackPressure) {
    SimClock clock;
    SimBus bus;
    SimBusConfig cfg;
    cfg.bitrate = 125'000;
    cfg.latency_ns = 0;
    ASSERT_TRUE(bus.create(clock, cfg).ok());
    SimBusEndpoint tx, rx;
    ASSERT_TRUE(bus.open_endpoint(tx).ok());
    ASSERT_TRUE(bus.open_endpoint(rx).ok());
    uint8_t d[8] = {};
    int sent = 0;
    Status last;
    for (int i = 0; i < 20; i++) {
        last = tx.send(CanFrame::make(0x200, d, 8));
        if (!last.ok()) break;
        sent++;
    }
    EXPECT_EQ(sent, SimBusEndpoint::kTxQueueLength);
    EXPECT_EQ(last.code(), ErrorCode::kIo);
    EXPECT_NE(std::string(last.message()).find("ENOBUFS"), std::string::npos);
    EXPECT_EQ(tx.error_state().tx_backpressure, 1u);
    // An 8-byte standard frame is at most 135 bits: 1.08 ms at 125 kbit/s; frames arrive one by one.
    CanFrame f;
    const int64_t t0 = clock.now_ns();
    ASSERT_TRUE(*rx.wait_readable(t0 + 10'000'000));
    const int64_t first = clock.now_ns() - t0;
    EXPECT_GE(first, 1'000'000);
    EXPECT_LE(first, 1'100'000);
    int got = 0;
    while (got < sent && *rx.wait_readable(clock.now_ns() + 5'000'000)) got += *rx.receive(f) ? 1 : 0;
    EXPECT_EQ(got, sent);
    EXPECT_TRUE(tx.send(CanFrame::make(0x200, d, 8)).ok());  // room again
}

TEST(SimBus, LinkFaultsDropCorruptDelay) {
    SimClock clock;
    SimBus bus;
    ASSERT_TRUE(bus.create(clock).ok());
    SimBusEndpoint tx, rx;
    ASSERT_TRUE(bus.open_endpoint(tx).ok());
    ASSERT_TRUE(bus.open_endpoint(rx).ok());
    LinkFault drop{0x003, 0x07F, 1'000'000, 0, 0};  // every frame of node 3
    ASSERT_TRUE(bus.set_link_faults(tx.index(), &drop, 1).ok());
    ASSERT_TRUE(tx.send(data_frame(0x183, 1)).ok());
    ASSERT_TRUE(tx.send(data_frame(0x184, 2)).ok());
    clock.sleep_until(clock.now_ns() + 100'000);
    CanFrame f;
    ASSERT_TRUE(*rx.receive(f));
    EXPECT_EQ(f.ident(), 0x184u);
    EXPECT_FALSE(*rx.receive(f));
    EXPECT_EQ(bus.frames_dropped(), 1u);

    LinkFault delay{0, 0, 0, 0, 5'000'000};
    ASSERT_TRUE(bus.set_link_faults(tx.index(), &delay, 1).ok());
    ASSERT_TRUE(tx.send(data_frame(0x185, 3)).ok());
    clock.sleep_until(clock.now_ns() + 1'000'000);
    EXPECT_FALSE(*rx.receive(f));
    clock.sleep_until(clock.now_ns() + 5'000'000);
    EXPECT_TRUE(*rx.receive(f));

    LinkFault corrupt{0, 0, 0, 1'000'000, 0};
    ASSERT_TRUE(bus.set_link_faults(tx.index(), &corrupt, 1).ok());
    uint8_t d[8] = {1, 2, 3, 4, 5, 6, 7, 8};
    int changed = 0;
    for (int i = 0; i < 50; i++) {
        ASSERT_TRUE(tx.send(CanFrame::make(0x186, d, 8)).ok());
        clock.sleep_until(clock.now_ns() + 100'000);
        ASSERT_TRUE(*rx.receive(f));
        changed += (f.len != 8 || std::memcmp(f.data, d, 8) != 0) ? 1 : 0;
    }
    EXPECT_EQ(changed, 50);
    ASSERT_TRUE(bus.set_link_faults(tx.index(), nullptr, 0).ok());
}

TEST(SimBus, BusOffAndRestart) {
    SimClock clock;
    SimBus bus;
    ASSERT_TRUE(bus.create(clock).ok());
    SimBusEndpoint a, b;
    ASSERT_TRUE(bus.open_endpoint(a).ok());
    ASSERT_TRUE(bus.open_endpoint(b).ok());
    ASSERT_TRUE(a.set_error_mask(err::kAll).ok());
    ASSERT_TRUE(bus.set_bus_off(a.index()).ok());
    CanFrame f;
    clock.sleep_until(clock.now_ns() + 10'000);
    ASSERT_TRUE(*a.receive(f));
    EXPECT_TRUE(f.is_error());
    EXPECT_EQ(a.error_state().state, BusState::kBusOff);
    EXPECT_EQ(a.send(data_frame(0x100, 0)).code(), ErrorCode::kDevice);
    ASSERT_TRUE(b.send(data_frame(0x101, 0)).ok());  // a bus-off controller receives nothing either
    clock.sleep_until(clock.now_ns() + 100'000);
    EXPECT_FALSE(*a.receive(f));
    ASSERT_TRUE(bus.restart(a.index()).ok());
    clock.sleep_until(clock.now_ns() + 10'000);
    ASSERT_TRUE(*a.receive(f));
    EXPECT_EQ(f.id & err::kAll, err::kRestarted);
    EXPECT_EQ(a.error_state().state, BusState::kErrorActive);
    EXPECT_EQ(a.error_state().restarts, 1u);
    EXPECT_TRUE(a.send(data_frame(0x100, 0)).ok());
}

// Two processes on one bus: the child echoes every frame back with id + 1.
TEST(SimBus, AcrossProcesses) {
    const std::string path = svla::test::build_dir() + "/simbus-xproc-" + std::to_string(getpid());
    SimBus bus;
    ASSERT_TRUE(bus.create_shared(path.c_str()).ok());
    SimBusEndpoint ep;
    ASSERT_TRUE(bus.open_endpoint(ep, "parent").ok());
    const pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
        SimBus mine;
        if (!mine.attach_shared(path.c_str()).ok()) _exit(2);
        SimBusEndpoint ep;
        SimBusEndpoint cep;
        if (!mine.open_endpoint(cep, "child").ok()) _exit(3);
        uint8_t hello = 1;
        if (!cep.send(CanFrame::make(0x7E5, &hello, 1)).ok()) _exit(6);  // "I am listening"
        CanFrame f;
        int echoed = 0;
        while (echoed < 100) {
            Result<bool> ready = cep.wait_readable(mine.clock().now_ns() + 5'000'000'000);
            if (!ready.ok() || !*ready) _exit(4);
            while (*cep.receive(f)) {
                f.id += 1;
                f.timestamp_ns = 0;
                if (!cep.send(f).ok()) _exit(5);
                echoed++;
            }
        }
        _exit(0);
    }
    CanFrame hello;
    ASSERT_TRUE(*ep.wait_readable(bus.clock().now_ns() + 5'000'000'000)) << "the child never said hello";
    ASSERT_TRUE(*ep.receive(hello));
    EXPECT_EQ(hello.ident(), 0x7E5u);
    int ok = 0;
    for (int i = 0; i < 100; i++) {
        uint8_t b = static_cast<uint8_t>(i);
        ASSERT_TRUE(ep.send(CanFrame::make(0x200, &b, 1)).ok());
        CanFrame f;
        ASSERT_TRUE(*ep.wait_readable(bus.clock().now_ns() + 5'000'000'000)) << "no echo for frame " << i;
        ASSERT_TRUE(*ep.receive(f));
        if (f.ident() == 0x201 && f.data[0] == b) ok++;
    }
    EXPECT_EQ(ok, 100);
    int status = 0;
    ASSERT_EQ(waitpid(child, &status, 0), child);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "child status " << status;
    SimBus::unlink_shared(path.c_str());
}

}  // namespace
}  // namespace svla::hal::can
