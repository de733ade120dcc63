// Fuzz target: the JPEG decoder wrapper (runtime/image/jpeg_decoder) on arbitrary bytes, both
// backends, every DCT scale. A decode either refuses with an error or fills the whole frame; ASan and
// UBSan watch the fixed-arena memory manager and libjpeg-turbo underneath.
// Seeds: tests/fuzz/corpus/jpeg/ (real BridgeData frames and small baseline/progressive/grey JPEGs).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "runtime/image/jpeg_decoder.h"

namespace {

using svla::runtime::image::JpegBackend;
using svla::runtime::image::JpegDecoder;
using svla::runtime::image::JpegDecoderConfig;
using svla::runtime::image::JpegScale;

constexpr int kMaxSide = 512;  // keeps each run short; the limit check itself is exercised too

JpegDecoder& decoder(JpegBackend backend) {
    static JpegDecoder* d[2] = {nullptr, nullptr};
    const int i = static_cast<int>(backend);
    if (!d[i]) {
        JpegDecoderConfig c;
        c.max_width = c.max_height = kMaxSide;
        c.max_scans = 50;
        c.backend = backend;
        d[i] = new JpegDecoder(std::move(JpegDecoder::create(c)).value());
    }
    return *d[i];
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static std::vector<uint8_t> out(static_cast<size_t>(kMaxSide) * kMaxSide * 3);
    if (size == 0) return 0;
    // The last byte picks the backend and the scale, the rest is the JPEG.
    const uint8_t knob = data[size - 1];
    const JpegBackend backend = (knob & 0x80) ? JpegBackend::kTurboJpeg : JpegBackend::kFixedArena;
    const JpegScale scale{1 + (knob & 7)};
    JpegDecoder& d = decoder(backend);
    auto header = d.read_header(data, size - 1);
    auto frame = d.decode(data, size - 1, out.data(), out.size(), scale);
    if (frame.ok()) {
        // A decoded frame is whole: its size follows from the header and the scale.
        if (!header.ok() || frame->width != scale.apply(header->width) || frame->height != scale.apply(header->height))
            __builtin_trap();
        volatile uint8_t sink = out[static_cast<size_t>(frame->width) * frame->height * 3 - 1];
        (void)sink;
    } else if (frame.message()[0] == '\0') {
        __builtin_trap();  // every refusal says why
    }
    return 0;
}
