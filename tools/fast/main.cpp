// svla-fast — the FAST action codec on the command line.
//
//   svla-fast encode --tokenizer DIR
//       stdin: JSON chunks, each a list of K lists of D numbers (normalised); stdout: one JSON list of
//       FAST ids per chunk.
//   svla-fast decode --tokenizer DIR --horizon K --dim D [--relaxed] [--coefficients]
//       stdin: JSON lists of FAST ids; stdout: one K×D chunk per list (normalised units, before q01/q99),
//       or with --coefficients the K×D integer DCT coefficients. An invalid sequence prints
//       {"error": "<fault>"} on stdout, the reason on stderr, and the exit status is 1.
//   svla-fast bench --tokenizer DIR --horizon K [--dim D] [--repeat N]
//       times loading, encoding and decoding (reports only).
//
// DIR holds tokenizer.json and processor_config.json (a UniVLA pretrain/fast* folder).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "runtime/fast/fast_decoder.h"
#include "runtime/fast/fast_tokenizer.h"
#include "kernels/base/args.h"
#include "tools/cli/files.h"
#include "tools/cli/json_stream.h"

namespace {

using namespace svla;
using namespace svla::runtime;
using nlohmann::json;

constexpr const char* kTool = "svla-fast";

int usage() {
    std::fprintf(stderr,
                 "usage: svla-fast encode --tokenizer DIR\n"
                 "       svla-fast decode --tokenizer DIR --horizon K --dim D [--relaxed] [--coefficients]\n"
                 "       svla-fast bench --tokenizer DIR --horizon K [--dim D] [--repeat N]\n");
    return 2;
}

Result<fast::FastTokenizer> load_tokenizer(const std::string& dir) {
    SVLA_ASSIGN_OR_RETURN(std::string tj, tools::cli::read_file(dir + "/tokenizer.json"));
    SVLA_ASSIGN_OR_RETURN(std::string pj, tools::cli::read_file(dir + "/processor_config.json"));
    return fast::FastTokenizer::load(tj, pj);
}

Result<uint32_t> positive(const svla::CommandLine& args, const char* name) {
    std::string v = args.get(name);
    char* end = nullptr;
    unsigned long n = std::strtoul(v.c_str(), &end, 10);
    if (v.empty() || *end != '\0' || n == 0 || n > fast::kMaxChunkValues) {
        return Error::make(ErrorCode::kInvalidArgument, "--%s must be a positive integer, got '%s'", name, v.c_str());
    }
    return static_cast<uint32_t>(n);
}

// A chunk: a list of K lists of D numbers.
Result<fast::ChunkShape> read_chunk(const json& j, std::vector<double>* values) {
    if (!j.is_array() || j.empty() || !j[0].is_array() || j[0].empty()) {
        return Error(ErrorCode::kInvalidArgument, "a chunk is a list of K lists of D numbers");
    }
    fast::ChunkShape shape{static_cast<uint32_t>(j.size()), static_cast<uint32_t>(j[0].size())};
    SVLA_TRY(fast::check_shape(shape));
    values->clear();
    for (const json& row : j) {
        if (!row.is_array() || row.size() != shape.dim) {
            return Error::make(ErrorCode::kInvalidArgument, "every row of the chunk must hold %u numbers", shape.dim);
        }
        for (const json& v : row) {
            if (!v.is_number()) return Error(ErrorCode::kInvalidArgument, "chunk values must be numbers");
            values->push_back(v.get<double>());
        }
    }
    return shape;
}

int run_encode(const fast::FastTokenizer& tok) {
    bool failed = false;
    std::vector<double> values;
    bool parsed = tools::cli::for_each_json_value(kTool, [&](const json& j, size_t index) {
        Result<fast::ChunkShape> shape = read_chunk(j, &values);
        Result<std::vector<uint32_t>> ids = shape.ok() ? tok.encode(values, *shape) : Result<std::vector<uint32_t>>(shape.error());
        if (!ids.ok()) {
            std::fprintf(stderr, "%s: encode input %zu: %s\n", kTool, index, ids.message());
            std::printf("{\"error\":\"encode\"}\n");
            failed = true;
            return;
        }
        std::printf("%s\n", json(*ids).dump().c_str());
    });
    return parsed && !failed ? 0 : 1;
}

int run_decode(const fast::FastTokenizer& tok, const svla::CommandLine& args) {
    Result<uint32_t> horizon = positive(args, "horizon");
    Result<uint32_t> dim = positive(args, "dim");
    if (!horizon.ok() || !dim.ok()) {
        std::fprintf(stderr, "%s: %s\n", kTool, (!horizon.ok() ? horizon : dim).message());
        return 2;
    }
    fast::ChunkShape shape{*horizon, *dim};
    auto policy = args.has("relaxed") ? fast::LengthPolicy::kRelaxed : fast::LengthPolicy::kStrict;
    Result<fast::FastDecoder> decoder = fast::FastDecoder::create(tok, shape, policy);
    if (!decoder.ok()) {
        std::fprintf(stderr, "%s: %s\n", kTool, decoder.message());
        return 2;
    }
    const bool coefficients = args.has("coefficients");
    std::vector<double> chunk(shape.values());
    std::vector<uint32_t> ids;
    bool failed = false;
    bool parsed = tools::cli::for_each_json_value(kTool, [&](const json& j, size_t index) {
        ids.clear();
        bool well_formed = j.is_array();
        for (const json& v : j) {
            // Negative or huge numbers are ids outside the vocabulary too; keep them as such.
            if (!v.is_number_integer()) { well_formed = false; break; }
            int64_t id = v.get<int64_t>();
            ids.push_back(id < 0 || id > 0xFFFFFFFFll ? 0xFFFFFFFFu : static_cast<uint32_t>(id));
        }
        if (!well_formed) {
            std::fprintf(stderr, "%s: decode input %zu: expected a list of integer ids\n", kTool, index);
            std::printf("{\"error\":\"input\"}\n");
            failed = true;
            return;
        }
        fast::DecodeStatus st = decoder->decode(ids, chunk);
        if (!st.ok()) {
            std::fprintf(stderr, "%s: decode input %zu: %s: %s\n", kTool, index, fast::decode_fault_name(st.fault),
                         st.message());
            std::printf("{\"error\":\"%s\"}\n", fast::decode_fault_name(st.fault));
            failed = true;
            return;
        }
        json out = json::array();
        for (uint32_t r = 0; r < shape.horizon; r++) {
            json row = json::array();
            for (uint32_t d = 0; d < shape.dim; d++) {
                size_t i = size_t{r} * shape.dim + d;
                if (coefficients) row.push_back(decoder->coefficients()[i]);
                else row.push_back(chunk[i]);
            }
            out.push_back(row);
        }
        std::printf("%s\n", out.dump().c_str());
    });
    return parsed && !failed ? 0 : 1;
}

// A smooth chunk in [-1, 1] like UniVLA's golden vectors: sines per dimension, a gripper step.
std::vector<double> smooth_chunk(fast::ChunkShape shape) {
    std::vector<double> x(shape.values());
    for (uint32_t t = 0; t < shape.horizon; t++) {
        for (uint32_t d = 0; d < shape.dim; d++) {
            double v = 0.6 * std::sin(0.35 * t + 0.8 * d) + 0.05 * d - 0.1;
            if (d + 1 == shape.dim) v = t < shape.horizon / 2 ? 1.0 : -1.0;
            x[size_t{t} * shape.dim + d] = std::fmax(-1.0, std::fmin(1.0, v));
        }
    }
    return x;
}

int run_bench(const std::string& dir, const svla::CommandLine& args) {
    Result<uint32_t> horizon = positive(args, "horizon");
    Result<uint32_t> dim = args.has("dim") ? positive(args, "dim") : Result<uint32_t>(7u);
    Result<uint32_t> repeat = args.has("repeat") ? positive(args, "repeat") : Result<uint32_t>(1000u);
    if (!horizon.ok() || !dim.ok() || !repeat.ok()) return usage();
    fast::ChunkShape shape{*horizon, *dim};

    auto t0 = std::chrono::steady_clock::now();
    Result<fast::FastTokenizer> tok = load_tokenizer(dir);
    double load_s = tools::cli::seconds_since(t0);
    if (!tok.ok()) {
        std::fprintf(stderr, "%s: %s\n", kTool, tok.message());
        return 1;
    }
    std::vector<double> chunk = smooth_chunk(shape);
    std::vector<uint32_t> ids;
    t0 = std::chrono::steady_clock::now();
    for (uint32_t i = 0; i < *repeat; i++) {
        Result<std::vector<uint32_t>> r = tok->encode(chunk, shape);
        if (!r.ok()) {
            std::fprintf(stderr, "%s: %s\n", kTool, r.message());
            return 1;
        }
        ids = std::move(*r);
    }
    double encode_s = tools::cli::seconds_since(t0) / *repeat;
    Result<fast::FastDecoder> dec = fast::FastDecoder::create(*tok, shape);
    if (!dec.ok()) return 1;
    std::vector<double> out(shape.values());
    t0 = std::chrono::steady_clock::now();
    for (uint32_t i = 0; i < *repeat; i++) {
        if (!dec->decode(ids, out).ok()) return 1;
    }
    double decode_s = tools::cli::seconds_since(t0) / *repeat;
    std::printf("svla-fast bench %s: chunk %ux%u -> %zu ids\n", dir.c_str(), shape.horizon, shape.dim, ids.size());
    std::printf("  load   %.3f ms (tokenizer.json + processor_config.json)\n", load_s * 1e3);
    std::printf("  encode %.2f us per chunk (mean of %u)\n", encode_s * 1e6, *repeat);
    std::printf("  decode %.2f us per chunk (mean of %u)\n", decode_s * 1e6, *repeat);
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    Result<svla::CommandLine> args = svla::parse_command_line(argc, argv, {"relaxed", "coefficients"});
    if (!args.ok() || !args->has("tokenizer")) return usage();
    const std::string dir = args->get("tokenizer");
    if (args->command == "bench") return run_bench(dir, *args);
    if (args->command != "encode" && args->command != "decode") return usage();
    Result<fast::FastTokenizer> tok = load_tokenizer(dir);
    if (!tok.ok()) {
        std::fprintf(stderr, "%s: %s: %s\n", kTool, dir.c_str(), tok.message());
        return 2;
    }
    return args->command == "encode" ? run_encode(*tok) : run_decode(*tok, *args);
}
