// CANopen codecs against the byte layouts CiA 301 gives (as CANopenNode quotes them), the CiA 402
// state decode and transitions, PDO packing, and SDO client ↔ server over a SimBus.
#include <gtest/gtest.h>

#include <cstring>

#include "hal/can/sim_bus.h"
#include "tests/hal/can_frames.h"
#include "hal/canopen/cia402.h"
#include "hal/canopen/object_dictionary.h"
#include "hal/canopen/pdo.h"
#include "hal/canopen/protocol.h"
#include "hal/canopen/sdo_client.h"

namespace svla::hal::canopen {
namespace {

using can::CanFrame;

using svla::test::frame;

TEST(Protocol, NmtSyncHeartbeatEmcyLayouts) {
    CanFrame nmt = encode_nmt(NmtCommand::kResetNode, 0);
    EXPECT_EQ(nmt.id, 0x000u);
    ASSERT_EQ(nmt.len, 2);
    EXPECT_EQ(nmt.data[0], 0x81);
    EXPECT_EQ(nmt.data[1], 0);
    EXPECT_TRUE(decode_nmt(frame(0, {0x01, 5})).ok());
    EXPECT_FALSE(decode_nmt(frame(0, {0x03, 5})).ok());  // no such command
    EXPECT_FALSE(decode_nmt(frame(0, {0x01})).ok());     // DLC 1

    EXPECT_EQ(encode_sync().len, 0);
    EXPECT_EQ(*decode_sync(frame(0x80, {})), 0);
    EXPECT_EQ(*decode_sync(frame(0x80, {7})), 7);
    EXPECT_FALSE(decode_sync(frame(0x80, {0})).ok());
    EXPECT_FALSE(decode_sync(frame(0x80, {1, 2})).ok());

    CanFrame hb = encode_heartbeat(3, NmtState::kOperational);
    EXPECT_EQ(hb.id, 0x703u);
    EXPECT_EQ(hb.data[0], 0x05);
    auto boot = decode_heartbeat(frame(0x77F, {0x00}));
    ASSERT_TRUE(boot.ok());
    EXPECT_EQ(boot->node, 127);
    EXPECT_EQ(boot->state, NmtState::kInitializing);
    EXPECT_FALSE(decode_heartbeat(frame(0x700, {0x05})).ok());  // node 0
    EXPECT_FALSE(decode_heartbeat(frame(0x703, {0x85})).ok());  // toggle bit: node guarding, not heartbeat

    Emergency e;
    e.node = 4;
    e.code = 0x8611;
    e.error_register = 0x21;
    CanFrame em = encode_emcy(e);
    EXPECT_EQ(em.id, 0x084u);
    EXPECT_EQ(em.data[0], 0x11);  // code little-endian
    EXPECT_EQ(em.data[1], 0x86);
    EXPECT_EQ(em.data[2], 0x21);
    auto back = decode_emcy(em);
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(back->code, 0x8611);
    EXPECT_FALSE(decode_emcy(frame(0x084, {0x11, 0x86})).ok());
    EXPECT_FALSE(decode_emcy(frame(0x080, {0, 0, 0, 0, 0, 0, 0, 0})).ok());  // that is SYNC's COB-ID
}

TEST(Protocol, SdoCommandSpecifiers) {
    // Expedited download of 4, 2 and 1 bytes: 0x23, 0x2B, 0x2F (docs/robot-io.md §2.1).
    SdoMessage d;
    d.kind = SdoKind::kInitiateDownload;
    d.node = 5;
    d.index = 0x6060;
    d.sub = 0;
    d.expedited = true;
    d.n = 4;
    EXPECT_EQ(encode_sdo(d, false).data[0], 0x23);
    d.n = 2;
    EXPECT_EQ(encode_sdo(d, false).data[0], 0x2B);
    d.n = 1;
    d.data[0] = 8;
    CanFrame f = encode_sdo(d, false);
    EXPECT_EQ(f.id, 0x605u);
    EXPECT_EQ(f.len, 8);
    EXPECT_EQ(f.data[0], 0x2F);
    EXPECT_EQ(f.data[1], 0x60);
    EXPECT_EQ(f.data[2], 0x60);
    EXPECT_EQ(f.data[3], 0x00);
    EXPECT_EQ(f.data[4], 8);
    // Upload request 0x40, abort 0x80 with the code in bytes 4..7.
    SdoMessage u;
    u.kind = SdoKind::kInitiateUpload;
    u.node = 5;
    u.index = 0x1000;
    EXPECT_EQ(encode_sdo(u, false).data[0], 0x40);
    auto abort = decode_sdo(frame(0x585, {0x80, 0x00, 0x10, 0x00, 0x00, 0x00, 0x02, 0x06}), true);
    ASSERT_TRUE(abort.ok());
    EXPECT_EQ(abort->kind, SdoKind::kAbort);
    EXPECT_EQ(abort->abort_code, 0x06020000u);
    // Expedited upload response with 2 bytes: 0x4B.
    auto r = decode_sdo(frame(0x585, {0x4B, 0x41, 0x60, 0x00, 0x27, 0x02, 0xAA, 0xBB}), true);
    ASSERT_TRUE(r.ok());
    EXPECT_TRUE(r->expedited);
    EXPECT_EQ(r->n, 2);
    EXPECT_EQ(get_u16(r->data), 0x0227);
    // Segment: toggle, 7 − n bytes, last.
    auto seg = decode_sdo(frame(0x585, {0x1B, 'a', 'b', 0, 0, 0, 0, 0}), true);  // t=1, n=5 → 2 bytes, c=1
    ASSERT_TRUE(seg.ok());
    EXPECT_EQ(seg->kind, SdoKind::kUploadSegment);
    EXPECT_TRUE(seg->toggle);
    EXPECT_TRUE(seg->last);
    EXPECT_EQ(seg->n, 2);
    EXPECT_FALSE(decode_sdo(frame(0x585, {0x4B, 0x41, 0x60}), true).ok());                   // DLC 3
    EXPECT_EQ(decode_sdo(frame(0x585, {0xC0, 0, 0, 0, 0, 0, 0, 0}), true).error().code(), ErrorCode::kUnsupported);
    EXPECT_FALSE(decode_sdo(frame(0x585, {0xE0, 0, 0, 0, 0, 0, 0, 0}), true).ok());
}

TEST(Cia402, StatuswordDecodeMatchesTheTwoMaskTable) {
    EXPECT_EQ(decode_statusword(0x0000), DriveState::kNotReadyToSwitchOn);
    EXPECT_EQ(decode_statusword(0x0040), DriveState::kSwitchOnDisabled);
    EXPECT_EQ(decode_statusword(0x0060), DriveState::kSwitchOnDisabled);  // bit 5 does not matter here
    EXPECT_EQ(decode_statusword(0x0021), DriveState::kReadyToSwitchOn);
    EXPECT_EQ(decode_statusword(0x0023), DriveState::kSwitchedOn);
    EXPECT_EQ(decode_statusword(0x0027), DriveState::kOperationEnabled);
    EXPECT_EQ(decode_statusword(0x1237), DriveState::kOperationEnabled);  // with voltage, remote, follows command
    EXPECT_EQ(decode_statusword(0x0007), DriveState::kQuickStopActive);
    EXPECT_EQ(decode_statusword(0x000F), DriveState::kFaultReactionActive);
    EXPECT_EQ(decode_statusword(0x0008), DriveState::kFault);
    EXPECT_EQ(decode_statusword(0x0028), DriveState::kFault);
    for (DriveState s : {DriveState::kNotReadyToSwitchOn, DriveState::kSwitchOnDisabled, DriveState::kReadyToSwitchOn,
                         DriveState::kSwitchedOn, DriveState::kOperationEnabled, DriveState::kQuickStopActive,
                         DriveState::kFaultReactionActive, DriveState::kFault})
        EXPECT_EQ(decode_statusword(statusword_bits(s)), s);
}

TEST(Cia402, EnableSequenceAndQuickStopAndFaultReset) {
    // Master and drive halves together: 0x06 → 0x07 → 0x0F from Switch on disabled.
    DriveState s = DriveState::kSwitchOnDisabled;
    uint16_t prev = 0;
    const uint16_t expected[] = {cw::kShutdown, cw::kSwitchOnCmd, cw::kEnableOperationCmd};
    for (uint16_t want : expected) {
        const uint16_t c = controlword_toward(DriveGoal::kEnabled, s);
        EXPECT_EQ(c, want);
        s = next_drive_state(s, c, prev);
        prev = c;
    }
    EXPECT_EQ(s, DriveState::kOperationEnabled);
    EXPECT_EQ(next_drive_state(s, cw::kQuickStopCmd, prev), DriveState::kQuickStopActive);
    EXPECT_EQ(next_drive_state(DriveState::kSwitchedOn, cw::kQuickStopCmd, 0), DriveState::kSwitchOnDisabled);
    EXPECT_EQ(next_drive_state(DriveState::kOperationEnabled, cw::kSwitchOnCmd, 0), DriveState::kSwitchedOn);
    EXPECT_EQ(next_drive_state(DriveState::kOperationEnabled, cw::kDisableVoltage, 0), DriveState::kSwitchOnDisabled);
    // Fault reset acts on the rising edge of bit 7 only.
    EXPECT_EQ(next_drive_state(DriveState::kFault, cw::kFaultResetCmd, 0), DriveState::kSwitchOnDisabled);
    EXPECT_EQ(next_drive_state(DriveState::kFault, cw::kFaultResetCmd, cw::kFaultResetCmd), DriveState::kFault);
    EXPECT_EQ(next_drive_state(DriveState::kFault, cw::kEnableOperationCmd, 0), DriveState::kFault);
    // Skipping a step does nothing: Switch on from Switch on disabled.
    EXPECT_EQ(next_drive_state(DriveState::kSwitchOnDisabled, cw::kEnableOperationCmd, 0), DriveState::kSwitchOnDisabled);
    EXPECT_EQ(controlword_toward(DriveGoal::kEnabled, DriveState::kFault), cw::kDisableVoltage);  // never auto-reset
}

TEST(Cia402, InterpolationPeriod) {
    InterpolationPeriod p = interpolation_period_from_us(1000);
    EXPECT_EQ(p.units, 1);
    EXPECT_EQ(p.index, -3);
    p = interpolation_period_from_us(4000);
    EXPECT_EQ(interpolation_period_ns(p.units, p.index), 4'000'000);
    p = interpolation_period_from_us(250);
    EXPECT_EQ(interpolation_period_ns(p.units, p.index), 250'000);
    p = interpolation_period_from_us(1250);
    EXPECT_EQ(interpolation_period_ns(p.units, p.index), 1'250'000);
    EXPECT_EQ(interpolation_period_ns(50, -3), 50'000'000);  // ros2_canopen's {0x60C2,1,50},{0x60C2,2,-3}
    EXPECT_EQ(interpolation_period_ns(0, -3), 0);
}

TEST(Pdo, PackUnpackAndLengthCheck) {
    PdoMapping m;
    m.add(od402::kStatusword, 0, 16);
    m.add(od402::kPositionActualValue, 0, 32);
    EXPECT_TRUE(validate_master_mapping(m, false).ok());
    EXPECT_FALSE(validate_master_mapping(m, true).ok());  // a TPDO mapping as an RPDO
    DriveProcessData d;
    CanFrame f = frame(0x181, {0x37, 0x12, 0x78, 0x56, 0x34, 0xF2});
    ASSERT_TRUE(unpack_tpdo(m, f, d).ok());
    EXPECT_EQ(d.statusword, 0x1237);
    EXPECT_EQ(d.position_actual_value, static_cast<int32_t>(0xF2345678));
    CanFrame short_frame = frame(0x181, {0x08, 0x00, 1, 2, 3});
    EXPECT_EQ(unpack_tpdo(m, short_frame, d).code(), ErrorCode::kCorrupt);
    EXPECT_EQ(d.statusword, 0x1237);  // unchanged
    PdoMapping r;
    r.add(od402::kControlword, 0, 16);
    r.add(od402::kTargetPosition, 0, 32);
    d.controlword = 0x000F;
    d.target_position = -2;
    uint8_t out[8];
    ASSERT_EQ(pack_rpdo(r, d, out), 6);
    const uint8_t want[6] = {0x0F, 0x00, 0xFE, 0xFF, 0xFF, 0xFF};
    EXPECT_EQ(std::memcmp(out, want, 6), 0);
    PdoMapping too_long;
    for (int i = 0; i < 3; i++) too_long.add(od402::kPositionActualValue, 0, 32);
    EXPECT_FALSE(validate_mapping(too_long).ok());
    PdoMapping odd;
    odd.add(od402::kStatusword, 0, 12);
    EXPECT_FALSE(validate_mapping(odd).ok());
    PdoMapping twice;  // found by tests/fuzz/pdo_fuzz.cpp: an object mapped twice cannot round-trip
    twice.add(od402::kStatusword, 0, 16);
    twice.add(od402::kStatusword, 0, 16);
    EXPECT_FALSE(validate_master_mapping(twice, false).ok());
}

// The SDO client against the SDO server over a SimBus on a SimClock: expedited and segmented in
// both directions, every length from 0 to 64 bytes.
class SdoServerProcess final : public can::SimProcess {
public:
    explicit SdoServerProcess(can::CanBus& bus) : bus_(bus) {
        od_.add_string(0x2000, 0, access::kReadWrite, text_, sizeof text_, &text_len_);
        od_.add(0x2001, 0, OdType::kU32, access::kReadWrite, &value_);
        od_.add(0x2002, 0, OdType::kU16, access::kRead, &ro_);
        server_.init(od_, 9);
    }
    void poll(int64_t) override {
        CanFrame f, r;
        while (bus_.receive(f).value())
            if (f.ident() == 0x609 && server_.handle(f, r)) (void)bus_.send(r);
    }
    char text_[64] = {};
    uint16_t text_len_ = 0;
    uint32_t value_ = 0;
    uint16_t ro_ = 0x1234;

private:
    can::CanBus& bus_;
    ObjectDictionary od_;
    SdoServer server_;
};

TEST(Sdo, ExpeditedAndSegmentedBothWaysAllLengths) {
    can::SimClock clock;
    can::SimBus bus;
    ASSERT_TRUE(bus.create(clock).ok());
    can::SimBusEndpoint client_ep, server_ep;
    ASSERT_TRUE(bus.open_endpoint(client_ep).ok());
    ASSERT_TRUE(bus.open_endpoint(server_ep).ok());
    SdoServerProcess server(server_ep);
    clock.add_process(&server);
    SdoClient sdo;
    sdo.init(client_ep, nullptr, 20'000'000);

    ASSERT_TRUE(sdo.write<uint32_t>(9, 0x2001, 0, 0xDEADBEEF).ok());
    EXPECT_EQ(server.value_, 0xDEADBEEFu);
    EXPECT_EQ(*sdo.read<uint32_t>(9, 0x2001, 0), 0xDEADBEEFu);
    EXPECT_EQ(*sdo.read<uint16_t>(9, 0x2002, 0), 0x1234);
    EXPECT_EQ(sdo.write<uint16_t>(9, 0x2002, 0, 1).code(), ErrorCode::kDevice);
    EXPECT_EQ(sdo.last_abort_code(), 0x06010002u);
    EXPECT_EQ(sdo.write<uint16_t>(9, 0x2001, 0, 1).code(), ErrorCode::kDevice);  // 2 bytes into a u32
    EXPECT_EQ(sdo.last_abort_code(), 0x06070013u);

    uint8_t data[64], back[64];
    for (int i = 0; i < 64; i++) data[i] = static_cast<uint8_t>(i * 37 + 1);
    for (size_t n = 0; n <= 64; n++) {
        ASSERT_TRUE(sdo.download(9, 0x2000, 0, data, n).ok()) << n;
        ASSERT_EQ(server.text_len_, n);
        Result<size_t> got = sdo.upload(9, 0x2000, 0, back, sizeof back);
        ASSERT_TRUE(got.ok()) << n << ": " << got.message();
        ASSERT_EQ(*got, n);
        EXPECT_EQ(std::memcmp(back, data, n), 0) << n;
    }
    // A buffer too small for the object: the client aborts and says so.
    uint8_t small[10];
    Result<size_t> r = sdo.upload(9, 0x2000, 0, small, sizeof small);
    EXPECT_EQ(r.error().code(), ErrorCode::kOutOfMemory);
    clock.remove_process(&server);
}

}  // namespace
}  // namespace svla::hal::canopen
