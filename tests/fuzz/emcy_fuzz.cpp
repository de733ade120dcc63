// EMCY decoding: only 8-byte frames on 0x081..0x0FF decode, and they round-trip exactly.
#include <cstdlib>
#include <cstring>

#include "hal/canopen/protocol.h"
#include "tests/fuzz/frame_input.h"

using namespace svla::hal;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    svla::fuzz::FrameReader in{data, size};
    can::CanFrame f;
    while (in.next(f)) {
        svla::Result<canopen::Emergency> e = canopen::decode_emcy(f);
        if (!e.ok()) continue;
        if (f.len != 8 || f.ident() < 0x081 || f.ident() > 0x0FF || f.is_extended() || f.is_remote()) std::abort();
        const can::CanFrame g = canopen::encode_emcy(*e);
        if (g.id != f.id || g.len != 8 || std::memcmp(g.data, f.data, 8) != 0) std::abort();
        (void)canopen::emcy_code_text(e->code);
    }
    return 0;
}
