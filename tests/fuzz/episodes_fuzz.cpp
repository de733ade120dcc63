// Fuzz target: svla-keysteps' episode readers (JSON, .npz, CSV, TFRecord) on hostile bytes, and the
// extraction rules (all three logics) plus the row formatters on whatever episodes come out.
//
// Input: byte 0 picks the reader (0 json, 1 npz, 2 csv, 3 tfrecord; modulo 4), the rest is the file.
// Seeds in tests/fuzz/corpus/episodes/: small well-formed files of each form (a JSON and a CSV of
// three BridgeData steps, the two small .npz files of tests/data/keysteps, a one-record TFRecord).
// Readers must return an error for anything malformed; nothing may crash, hang or read out of bounds.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "tools/keysteps/episode.h"
#include "tools/keysteps/extract.h"
#include "tools/keysteps/pyformat.h"

using namespace svla;
using namespace svla::tools::keysteps;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (size < 1) return 0;
    static const InputFormat kFormats[4] = {InputFormat::kJson, InputFormat::kNpz, InputFormat::kCsv, InputFormat::kTfrecord};
    static Extractor bridge(preset_params("simpler").value()), libero(preset_params("libero").value()),
        real(preset_params("real").value());
    ReadOptions o;
    o.format = kFormats[data[0] % 4];
    o.load_image_bytes = true;
    o.max_steps = 2048;
    o.max_dims = 64;
    o.max_record_bytes = 1u << 22;
    auto src = memory_source(data + 1, size - 1, "fuzz");
    std::vector<float> a32;
    std::string text;
    Status s = read_episodes(*src, o, [&](Episode& ep) -> Status {
        a32.resize(ep.action.size());
        for (size_t i = 0; i < a32.size(); ++i) a32[i] = static_cast<float>(ep.action[i]);
        for (Extractor* ex : {&bridge, &libero, &real}) {
            const EpisodeResult& r = ex->run(a32.data(), ep.steps, ep.dims, ep.action.data());
            for (const Keystep& k : r.keysteps) {
                if (k.step_keystep < 0 || k.step_keystep >= ep.steps || k.step_before < 0 || k.step_before >= ep.steps)
                    __builtin_trap();  // a keystep outside its episode is a bug
                text.clear();
                append_pandas_float(text, k.pos_delta);
                append_json_float_list(text, ep.action.data() + static_cast<size_t>(k.step_keystep) * ep.dims, ep.dims);
                append_numpy_array_str(text, ep.action.data() + static_cast<size_t>(k.step_keystep) * ep.dims, ep.dims);
            }
        }
        append_csv_field(text, ep.instruction);
        return Status();
    });
    (void)s;
    return 0;
}
