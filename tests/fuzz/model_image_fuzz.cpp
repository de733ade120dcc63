// Fuzz target: the model image loader. Any input either fails with an error or yields an image whose
// every metadata entry, blob and tensor can be read in full without leaving the input — the sanitizers
// catch a read that validation should have prevented. Checksums are skipped half of the time (chosen
// by the input's last byte) so that the fuzzer reaches the accessors with structurally valid images.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "runtime/model_image.h"
#include "runtime/tensor.h"

using namespace svla::runtime;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    OpenOptions options;
    options.verify_checksums = size > 0 && (data[size - 1] & 1);
    auto img = ModelImage::from_memory(data, size, options);
    if (!img.ok()) return 0;
    uint64_t sink = 0;
    for (const MetaEntry& e : img->metadata()) {
        sink += e.key.size();
        if (e.type == MetaType::kArray && e.element_type == MetaType::kString)
            for (std::string_view s : e.strings()) sink += s.size() ? uint8_t(s.back()) : 0;
        else if (e.payload_size) sink += e.payload[e.payload_size - 1];
    }
    for (const BlobView& b : img->blobs())
        if (b.size) sink += b.data[0] + b.data[b.size - 1];
    std::vector<float> row;
    for (const TensorView& t : img->tensors()) {
        sink += t.data[0] + t.data[t.size - 1];
        if (t.aux_size) sink += t.aux[0] + t.aux[t.aux_size - 1];
        if (!can_dequantize(t.spec) || t.spec.shape.elements() > (1 << 16)) continue;
        row.resize(static_cast<size_t>(t.spec.shape.elements()));
        dequantize_rows(t, 0, t.rows(), row.data());
        sink += static_cast<uint64_t>(row.back() == row.back());
    }
    // Keep the reads: the sum leaves through a volatile store.
    volatile uint64_t observed = sink;
    (void)observed;
    return 0;
}
