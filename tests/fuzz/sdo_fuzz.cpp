// SDO decoding in both directions: what decodes re-encodes to a frame that decodes the same.
#include <cstdlib>

#include "hal/canopen/protocol.h"
#include "tests/fuzz/frame_input.h"

using namespace svla::hal;

static bool same(const canopen::SdoMessage& a, const canopen::SdoMessage& b) {
    if (a.kind != b.kind || a.node != b.node) return false;
    switch (a.kind) {
        case canopen::SdoKind::kAbort: return a.index == b.index && a.sub == b.sub && a.abort_code == b.abort_code;
        case canopen::SdoKind::kUploadSegment:
        case canopen::SdoKind::kDownloadSegment:
            if (a.toggle != b.toggle) return false;
            if (a.n != b.n || a.last != b.last) return a.n == 0 && b.n == 0;  // server/client acks carry no data
            for (int i = 0; i < a.n; i++)
                if (a.data[i] != b.data[i]) return false;
            return true;
        default:
            if (a.index != b.index || a.sub != b.sub || a.expedited != b.expedited) return false;
            if (a.expedited) {
                if (a.n != b.n) return false;
                for (int i = 0; i < a.n; i++)
                    if (a.data[i] != b.data[i]) return false;
            } else if (a.size_indicated != b.size_indicated || (a.size_indicated && a.size != b.size)) {
                return false;
            }
            return true;
    }
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    svla::fuzz::FrameReader in{data, size};
    can::CanFrame f;
    while (in.next(f)) {
        for (bool server : {true, false}) {
            svla::Result<canopen::SdoMessage> m = canopen::decode_sdo(f, server);
            if (!m.ok()) continue;
            if (f.len != 8) std::abort();
            const can::CanFrame g = canopen::encode_sdo(*m, server);
            svla::Result<canopen::SdoMessage> again = canopen::decode_sdo(g, server);
            if (!again.ok() || !same(*m, *again)) std::abort();
        }
    }
    return 0;
}
