// svla HAL — CANopen messages on the wire: NMT, SYNC, heartbeat, EMCY and SDO, encoded and decoded.
//
// Every decoder sees bus traffic, so each one checks the COB-ID, the DLC and every field, and
// refuses what the standard does not allow with kCorrupt. They never allocate and are fuzzed
// (tests/fuzz/: heartbeat, NMT and SYNC in heartbeat_fuzz.cpp; emcy_, sdo_ and pdo_fuzz.cpp).
#pragma once

#include <cstdint>

#include "hal/can/can_frame.h"
#include "hal/canopen/cia301.h"
#include "kernels/base/status.h"

namespace svla::hal::canopen {

using can::CanFrame;

// The node id in a per-node COB-ID (base + node), 0 when the id is not base + 1..127.
int node_of(uint32_t ident, uint16_t base);

// --- NMT (COB-ID 0x000): [command, node id]; node 0 addresses every node.
struct NmtMessage {
    NmtCommand command;
    uint8_t node;
};
CanFrame encode_nmt(NmtCommand command, uint8_t node);
Result<NmtMessage> decode_nmt(const CanFrame& f);

// --- SYNC (COB-ID 0x080): DLC 0, or DLC 1 with a counter 1..240 when 0x1019 is set.
CanFrame encode_sync(uint8_t counter = 0);
// The counter, or 0 when the SYNC carries none.
Result<uint8_t> decode_sync(const CanFrame& f);

// --- Heartbeat / boot-up (COB-ID 0x700 + node): one byte, the NMT state.
struct Heartbeat {
    uint8_t node;
    NmtState state;
};
CanFrame encode_heartbeat(uint8_t node, NmtState state);
Result<Heartbeat> decode_heartbeat(const CanFrame& f);

// --- EMCY (COB-ID 0x080 + node): error code (u16 LE), error register, 5 manufacturer bytes.
struct Emergency {
    uint8_t node = 0;
    uint16_t code = 0;
    uint8_t error_register = 0;
    uint8_t manufacturer[5] = {};
};
CanFrame encode_emcy(const Emergency& e);
Result<Emergency> decode_emcy(const CanFrame& f);

// --- SDO (requests 0x600 + node, responses 0x580 + node), always 8 bytes.
enum class SdoKind : uint8_t {
    kInitiateDownload,  // client: write request / server: write confirmed
    kDownloadSegment,   // client: segment / server: segment confirmed
    kInitiateUpload,    // client: read request / server: read response
    kUploadSegment,     // client: next segment please / server: segment
    kAbort,
};
struct SdoMessage {
    SdoKind kind = SdoKind::kAbort;
    uint8_t node = 0;
    bool toggle = false;     // segments
    bool expedited = false;  // initiate
    bool last = false;       // segments: c bit
    uint16_t index = 0;      // initiate and abort
    uint8_t sub = 0;
    uint8_t n = 0;           // data bytes valid in data[]: expedited 1..4, segment 0..7
    uint8_t data[7] = {};
    bool size_indicated = false;
    uint32_t size = 0;       // initiate, non-expedited with size indicated: total bytes
    uint32_t abort_code = 0; // abort
};
// A message of `kind` about object index:sub of `node` (the rest zero).
SdoMessage sdo_message(SdoKind kind, uint8_t node, uint16_t index, uint8_t sub);
// An abort with its code.
SdoMessage sdo_abort_message(uint8_t node, uint16_t index, uint8_t sub, uint32_t code);
// The payload of an initiate (client download request, server upload response): the data itself
// when it fits (1..4 bytes, expedited), otherwise the size of the segmented transfer to follow.
void sdo_set_payload(SdoMessage& m, const uint8_t* data, size_t n);

// `from_server`: decode a response (0x580 + node) rather than a request (0x600 + node).
Result<SdoMessage> decode_sdo(const CanFrame& f, bool from_server);
CanFrame encode_sdo(const SdoMessage& m, bool from_server);

// Little-endian helpers.
inline uint16_t get_u16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | p[1] << 8); }
inline uint32_t get_u32(const uint8_t* p) {
    return static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 | static_cast<uint32_t>(p[2]) << 16 |
           static_cast<uint32_t>(p[3]) << 24;
}
inline void put_u16(uint8_t* p, uint16_t v) {
    p[0] = static_cast<uint8_t>(v);
    p[1] = static_cast<uint8_t>(v >> 8);
}
inline void put_u32(uint8_t* p, uint32_t v) {
    for (int i = 0; i < 4; i++) p[i] = static_cast<uint8_t>(v >> (8 * i));
}

}  // namespace svla::hal::canopen
