// Fuzz target: FAST decode of arbitrary id sequences, and encode→decode of arbitrary chunks, on the three
// UniVLA tokenizers (tests/data/fast_tokenizers, found through $SVLA_ROOT).
//
// Input byte 0: bits 0-1 pick the tokenizer, bit 2 the length policy, bit 3 the mode.
//   decode mode: the rest is little-endian uint16 ids (some past the vocab). A decode either names a fault
//                or gives coefficients within ±limit and a chunk within the bound that implies.
//   round-trip mode: the rest are chunk values (byte/127.5 − 1, in [−1, 1]); encode then strict decode
//                must succeed within the quantisation error √K · 0.5 / scale.
// Any violation aborts, which libFuzzer reports as a crash.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "runtime/fast/fast_decoder.h"
#include "runtime/fast/fast_tokenizer.h"
#include "tests/fuzz/fuzz_data.h"

namespace {

using namespace svla;
using namespace svla::runtime;

struct Codec {
    fast::FastTokenizer tokenizer;
    fast::ChunkShape shape;
};

std::vector<std::unique_ptr<Codec>>& codecs() {
    static std::vector<std::unique_ptr<Codec>> all = [] {
        const std::string dir = "fast_tokenizers/";
        std::vector<std::unique_ptr<Codec>> v;
        for (auto [name, horizon] : {std::pair{"fast", 10u}, std::pair{"fast_bridge_t5_s50", 5u},
                                     std::pair{"fast_calvin_norm_a10_s50", 10u}}) {
            auto tok = fast::FastTokenizer::load(fuzz::read_data(dir + name + "/tokenizer.json"),
                                                 fuzz::read_data(dir + name + "/processor_config.json"));
            if (!tok.ok()) std::abort();
            v.push_back(std::make_unique<Codec>(Codec{std::move(tok).value(), {horizon, 7}}));
        }
        return v;
    }();
    return all;
}

void require(bool ok, const char* what) {
    if (!ok) {
        std::fprintf(stderr, "fast_decode_fuzz: property violated: %s\n", what);
        std::abort();
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (size < 1) return 0;
    Codec& c = *codecs()[(data[0] & 3) % 3];
    const auto lengths = (data[0] & 4) ? fast::LengthPolicy::kRelaxed : fast::LengthPolicy::kStrict;
    const bool round_trip = (data[0] & 8) != 0;
    data++;
    size--;
    auto dec = fast::FastDecoder::create(c.tokenizer, c.shape, lengths);
    require(dec.ok(), "decoder creation");
    std::vector<double> out(c.shape.values());
    const double scale = c.tokenizer.config().scale;
    const uint32_t K = c.shape.horizon;

    if (!round_trip) {
        std::vector<uint32_t> ids;
        for (size_t i = 0; i + 1 < size; i += 2) {
            uint32_t v = data[i] | (uint32_t{data[i + 1]} << 8);
            ids.push_back(v % (c.tokenizer.vocab_size() + 4));
        }
        fast::DecodeStatus st = dec->decode(ids, out);
        if (!st.ok()) {
            require(st.message()[0] != '\0', "a fault carries a message");
            return 0;
        }
        // |x_t| <= sum_k f_k |q_k| / scale with |q_k| <= limit.
        const double bound = dec->coefficient_limit() / scale * (std::sqrt(1.0 / K) + (K - 1) * std::sqrt(2.0 / K));
        for (int32_t q : dec->coefficients()) require(std::abs(q) <= dec->coefficient_limit(), "coefficient in range");
        for (double x : out) require(std::isfinite(x) && std::fabs(x) <= bound + 1e-9, "bounded action");
        return 0;
    }

    std::vector<double> chunk(c.shape.values(), 0.0);
    for (size_t i = 0; i < chunk.size() && i < size; i++) chunk[i] = data[i] / 127.5 - 1.0;
    auto ids = c.tokenizer.encode(chunk, c.shape);
    require(ids.ok(), "encode of a chunk in [-1, 1]");
    auto strict = fast::FastDecoder::create(c.tokenizer, c.shape);
    fast::DecodeStatus st = strict->decode(*ids, out);
    require(st.ok(), "decode of an encoded chunk");
    const double err = std::sqrt(double(K)) * 0.5 / scale + 1e-12;
    for (size_t i = 0; i < chunk.size(); i++) require(std::fabs(out[i] - chunk[i]) <= err, "round-trip error");
    return 0;
}
