// The candump log reader: any text line. What parses formats back to a line that parses to the same
// frame (the writer and the reader agree on every frame they accept).
#include <cstdlib>
#include <cstring>

#include "hal/can/candump.h"

using namespace svla::hal::can;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (size > kMaxCandumpLine) return 0;
    CandumpRecord r;
    if (!parse_candump_line(reinterpret_cast<const char*>(data), size, r).ok()) return 0;
    if (!is_well_formed(r.frame)) std::abort();
    char line[kMaxCandumpLine + 64];
    const size_t n = format_candump_line(r.frame, r.time_ns, r.iface, line, sizeof line);
    if (n == 0) std::abort();
    CandumpRecord back;
    if (!parse_candump_line(line, n, back).ok()) std::abort();
    if (back.frame.id != r.frame.id || back.frame.len != r.frame.len || back.frame.flags != r.frame.flags ||
        back.time_ns != r.time_ns || std::strcmp(back.iface, r.iface) != 0)
        std::abort();
    if (!r.frame.is_remote() && std::memcmp(back.frame.data, r.frame.data, r.frame.len) != 0) std::abort();
    return 0;
}
