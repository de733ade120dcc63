// candump logs: the exact text can-utils 2020.11 writes and reads, errors with line and column,
// and a recorded bring-up and motion replayed into a fresh simulated robot, which ends up where the
// recorded one did.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <string>

#include "hal/can/candump.h"
#include "tests/hal/sim_world.h"

namespace svla::hal::can {
namespace {

std::string line_of(const CanFrame& f, int64_t t, const char* iface = "vcan0") {
    char buf[kMaxCandumpLine];
    size_t n = format_candump_line(f, t, iface, buf, sizeof buf);
    return std::string(buf, n);
}

CanFrame parse_ok(const char* text) {
    CandumpRecord r;
    Status s = parse_candump_line(text, std::strlen(text), r);
    EXPECT_TRUE(s.ok()) << text << ": " << s.message();
    return r.frame;
}

TEST(Candump, FormatsAsCandumpDashL) {
    const uint8_t d[4] = {0xDE, 0xAD, 0xBE, 0xEF};
    // The example of docs/robot-io.md §3.3: (1436509052.249713) vcan0 123#DEADBEEF
    EXPECT_EQ(line_of(CanFrame::make(0x123, d, 4), 1436509052249713000), "(1436509052.249713) vcan0 123#DEADBEEF\n");
    CanFrame eff = CanFrame::make(0, d, 2);
    eff.id = 0x12345678 | CanFrame::kEffFlag;
    EXPECT_EQ(line_of(eff, 5'000'000), "(0000000000.005000) vcan0 12345678#DEAD\n");
    CanFrame rtr;
    rtr.id = 0x7FF | CanFrame::kRtrFlag;
    EXPECT_EQ(line_of(rtr, 0), "(0000000000.000000) vcan0 7FF#R\n");
    rtr.len = 6;
    EXPECT_EQ(line_of(rtr, 0), "(0000000000.000000) vcan0 7FF#R6\n");
    CanFrame fd = CanFrame::make(0x123, d, 3);
    fd.flags = CanFrame::kFd | CanFrame::kBrs;
    EXPECT_EQ(line_of(fd, 0), "(0000000000.000000) vcan0 123##1DEADBE\n");
    const uint8_t e[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    EXPECT_EQ(line_of(make_error_frame(err::kBusOff, e), 0), "(0000000000.000000) vcan0 20000040#0000000000000000\n");
    EXPECT_EQ(line_of(CanFrame::make(0x080, nullptr, 0), 0), "(0000000000.000000) vcan0 080#\n");
}

TEST(Candump, ParsesWhatCanUtilsWrites) {
    CanFrame f = parse_ok("(1436509052.249713) vcan0 123#DEADBEEF");
    EXPECT_EQ(f.id, 0x123u);
    EXPECT_EQ(f.len, 4);
    EXPECT_EQ(f.data[3], 0xEF);
    EXPECT_EQ(f.timestamp_ns, 1436509052249713000);
    f = parse_ok("(1.5) can0 12345678#de.ad");  // lower case, separators, short microseconds
    EXPECT_TRUE(f.is_extended());
    EXPECT_EQ(f.ident(), 0x12345678u);
    EXPECT_EQ(f.len, 2);
    EXPECT_EQ(f.timestamp_ns, 1'000'005'000);  // canplayer reads ".5" as 5 µs
    f = parse_ok("(0.0) can0 20000040#0000000000000000");
    EXPECT_TRUE(f.is_error());
    f = parse_ok("(0.0) can0 123#R3");
    EXPECT_TRUE(f.is_remote());
    EXPECT_EQ(f.len, 3);
    f = parse_ok("(0.0) can0 123##3" "00112233445566778899AABB");
    EXPECT_TRUE(f.is_fd());
    EXPECT_EQ(f.len, 12);
    EXPECT_EQ(f.flags & 3, 3);
    f = parse_ok("(0.0) can0 701#05 R\n");  // candump -x direction mark
    EXPECT_EQ(f.data[0], 5);
    // Round trip of every kind through text.
    for (const char* l : {"(0000000001.000001) sim0 000#8100\n", "(0000000002.999999) sim0 1FFFFFFF#0102030405060708\n",
                          "(0000000003.000000) sim0 7FF#R8\n", "(0000000004.000000) sim0 123##0" "0011223344556677889900112233445566778899001122334455667788990011\n"}) {
        CandumpRecord r;
        ASSERT_TRUE(parse_candump_line(l, std::strlen(l), r).ok()) << l;
        EXPECT_EQ(line_of(r.frame, r.time_ns, r.iface), l);
    }
}

TEST(Candump, RefusesBadLinesSayingWhere) {
    const char* bad[] = {
        "1436509052.249713) vcan0 123#DEADBEEF",   // no '('
        "(1436509052.249713 vcan0 123#DEADBEEF",   // no ')'
        "(1436509052.2497131) vcan0 123#00",       // 7 digits of microseconds
        "(1.0) vcan0 1234#00",                     // 4-digit id
        "(1.0) vcan0 800#00",                      // standard id above 0x7FF
        "(1.0) vcan0 123#0",                       // half a byte
        "(1.0) vcan0 123#001122334455667788",      // 9 bytes classic
        "(1.0) vcan0 123##4001122",                // FD flag digit 4
        "(1.0) vcan0 123##0001122334455667788",    // FD length 9
        "(1.0) vcan0 20000040#00",                 // error frame of 1 byte
        "(1.0) vcan0 123#00 junk",
        "(1.0) vcan0",
        "(99999999999.0) vcan0 123#00",            // seconds past what int64 nanoseconds hold
        "(1.0)",
        "",
    };
    const char nul_iface[] = "(0.0) \0an0 123#R3";  // found by tests/fuzz/candump_fuzz.cpp
    CandumpRecord nr;
    EXPECT_FALSE(parse_candump_line(nul_iface, sizeof nul_iface - 1, nr).ok());
    for (const char* l : bad) {
        CandumpRecord r;
        Status s = parse_candump_line(l, std::strlen(l), r);
        EXPECT_FALSE(s.ok()) << "accepted: " << l;
        EXPECT_EQ(s.code(), ErrorCode::kCorrupt);
        EXPECT_NE(std::string(s.message()).find("column"), std::string::npos) << s.message();
    }
    const std::string path = svla::test::hal_log_path("bad.log");
    FILE* f = std::fopen(path.c_str(), "w");
    std::fputs("(1.000000) can0 123#00\n\n(2.000000) can0 12#00\n", f);
    std::fclose(f);
    CandumpReader reader;
    ASSERT_TRUE(reader.open(path.c_str()).ok());
    CandumpRecord rec;
    EXPECT_TRUE(*reader.next(rec));
    Result<bool> second = reader.next(rec);
    ASSERT_FALSE(second.ok());
    EXPECT_NE(std::string(second.message()).find("bad.log:3:"), std::string::npos) << second.message();
}

bool master_frames(const CanFrame& f) {
    const uint32_t id = f.ident();
    return id == 0x000 || id == 0x080 || (id >= 0x200 && id < 0x580) || (id >= 0x600 && id < 0x680);
}

TEST(Candump, RecordedRunReplaysIntoAFreshRobot) {
    const std::string path = svla::test::hal_log_path("replay.candump.log");
    arm::JointPositions goal = svla::test::ready_pose();
    double recorded[8];
    {
        svla::test::SimWorld w;
        ASSERT_TRUE(w.setup_default(path.c_str()).ok());
        ASSERT_TRUE(w.arm.bring_up().ok());
        ASSERT_TRUE(w.arm.enable().ok());
        // 30 mrad per joint in 0.3 s (a stream inside the velocity, acceleration and jerk limits),
        // then 0.15 s at rest.
        arm::JointPositions to = goal;
        for (int j = 0; j < 7; j++) to.q[j] += j % 2 ? -0.03 : 0.03;
        const Status moved = w.move_smoothly(arm::JointPositions{w.state().robot.q}, to, 300);
        ASSERT_TRUE(moved.ok()) << moved.message();
        w.cycles(150);
        for (int i = 0; i < 8; i++) recorded[i] = w.robot.drive(i).position_exact();
        ASSERT_TRUE(w.log.flush().ok());
    }
    // A fresh robot on a fresh bus; the master's frames of the log are its only input.
    svla::test::SimWorld w;
    ASSERT_TRUE(w.setup(svla::test::load_sim_config()).ok());
    SimBusEndpoint player;
    ASSERT_TRUE(w.bus.open_endpoint(player, "sim0").ok());
    CandumpReader reader;
    ASSERT_TRUE(reader.open(path.c_str()).ok());
    ReplayOptions opt;
    opt.filter = master_frames;
    Result<uint64_t> sent = replay_candump(reader, player, opt);
    ASSERT_TRUE(sent.ok()) << sent.message();
    EXPECT_GT(*sent, 2000u);
    w.clock.sleep_until(w.clock.now_ns() + 1'000'000);  // let the last frames land (the SYNC watchdog trips 10 ms later)
    for (int i = 0; i < 7; i++) {
        EXPECT_EQ(w.robot.drive(i).state(), arm::DriveState::kOperationEnabled) << i;
        EXPECT_NEAR(w.robot.drive(i).position_exact(), recorded[i], 2.0) << "drive " << i;  // counts
    }
}

}  // namespace
}  // namespace svla::hal::can
