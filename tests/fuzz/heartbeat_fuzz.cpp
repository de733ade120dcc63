// Heartbeat / boot-up, NMT and SYNC decoding: only the layouts CiA 301 allows decode.
#include <cstdlib>

#include "hal/canopen/protocol.h"
#include "tests/fuzz/frame_input.h"

using namespace svla::hal;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    svla::fuzz::FrameReader in{data, size};
    can::CanFrame f;
    while (in.next(f)) {
        svla::Result<canopen::Heartbeat> hb = canopen::decode_heartbeat(f);
        if (hb.ok()) {
            if (f.len != 1 || hb->node < 1 || hb->node > 127) std::abort();
            const can::CanFrame g = canopen::encode_heartbeat(hb->node, hb->state);
            if (g.id != f.id || g.data[0] != f.data[0]) std::abort();
            (void)canopen::nmt_state_name(hb->state);
        }
        svla::Result<canopen::NmtMessage> nmt = canopen::decode_nmt(f);
        if (nmt.ok() && (f.len != 2 || f.ident() != 0 || nmt->node > 127)) std::abort();
        svla::Result<uint8_t> sync = canopen::decode_sync(f);
        if (sync.ok() && (f.ident() != 0x80 || f.len > 1 || *sync > 240)) std::abort();
    }
    return 0;
}
