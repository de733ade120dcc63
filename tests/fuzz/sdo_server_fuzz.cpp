// The SDO server of the simulated drives (and anything else with an object dictionary): any
// sequence of request frames. It answers with 8-byte SDO responses on 0x580 + node or not at all,
// never writes outside its objects, and keeps string lengths within their buffers.
#include <cstdlib>

#include "hal/canopen/object_dictionary.h"
#include "hal/canopen/protocol.h"
#include "tests/fuzz/frame_input.h"

using namespace svla::hal;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static char text[16];
    static uint16_t text_len;
    static uint32_t u32;
    static int16_t i16;
    static uint8_t u8;
    canopen::ObjectDictionary od;
    od.add_string(0x2000, 0, canopen::access::kReadWrite, text, sizeof text, &text_len);
    od.add(0x2001, 0, canopen::OdType::kU32, canopen::access::kReadWrite, &u32);
    od.add(0x2001, 1, canopen::OdType::kI16, canopen::access::kRead, &i16);
    od.add(0x2002, 0, canopen::OdType::kU8, canopen::access::kWrite, &u8);
    text_len = 3;
    canopen::SdoServer server;
    server.init(od, 5);
    svla::fuzz::FrameReader in{data, size};
    can::CanFrame f, r;
    while (in.next(f)) {
        f.id = (f.id & can::CanFrame::kRtrFlag) | (0x600 + (f.id & 0x7F));  // mostly requests to someone
        if (server.handle(f, r)) {
            if (r.len != 8 || r.id != 0x585) std::abort();
            if (!canopen::decode_sdo(r, true).ok()) std::abort();
        }
        if (text_len > sizeof text) std::abort();
    }
    return 0;
}
