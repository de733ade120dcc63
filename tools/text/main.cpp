// svla-text — Emu3's text tokenizer (Qwen ranks + Emu3 specials) on the command line.
//
//   svla-text encode --ranks FILE      stdin: JSON strings; stdout: one JSON list of ids per string
//   svla-text decode --ranks FILE      stdin: JSON lists of ids; stdout: one JSON string per list
//                                      (an error if the bytes are not UTF-8 on their own)
//   svla-text bench --ranks FILE [--text STRING] [--repeat N]
//                                      times loading the ranks and encoding/decoding (reports only)
//
// FILE is a .tiktoken rank file (tests/data/qwen_tiktoken/qwen.tiktoken).
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "runtime/text/qwen_tokenizer.h"
#include "runtime/text/utf8.h"
#include "kernels/base/args.h"
#include "tools/cli/files.h"
#include "tools/cli/json_stream.h"

namespace {

using namespace svla;
using namespace svla::runtime;
using nlohmann::json;

constexpr const char* kTool = "svla-text";

int usage() {
    std::fprintf(stderr,
                 "usage: svla-text encode --ranks FILE\n"
                 "       svla-text decode --ranks FILE\n"
                 "       svla-text bench --ranks FILE [--text STRING] [--repeat N]\n");
    return 2;
}

int run_encode(const text::QwenTokenizer& tok) {
    bool failed = false;
    std::vector<uint32_t> ids;
    bool parsed = tools::cli::for_each_json_value(kTool, [&](const json& j, size_t index) {
        ids.clear();
        Status st = j.is_string() ? tok.encode(j.get_ref<const std::string&>(), &ids)
                                  : Status(Error(ErrorCode::kInvalidArgument, "expected a JSON string"));
        if (!st.ok()) {
            std::fprintf(stderr, "%s: encode input %zu: %s\n", kTool, index, st.message());
            std::printf("{\"error\":\"encode\"}\n");
            failed = true;
            return;
        }
        std::printf("%s\n", json(ids).dump().c_str());
    });
    return parsed && !failed ? 0 : 1;
}

int run_decode(const text::QwenTokenizer& tok) {
    bool failed = false;
    std::vector<uint32_t> ids;
    bool parsed = tools::cli::for_each_json_value(kTool, [&](const json& j, size_t index) {
        ids.clear();
        std::string bytes;
        Status st;
        for (const json& v : j.is_array() ? j : json::array({-1})) {
            int64_t id = v.is_number_integer() ? v.get<int64_t>() : -1;
            ids.push_back(id < 0 || id > 0xFFFFFFFFll ? 0xFFFFFFFFu : static_cast<uint32_t>(id));
        }
        st = tok.decode(ids, &bytes);
        text::Utf8Check check = text::check_utf8(bytes);
        if (st.ok() && !check.ok()) {
            st = Error::make(ErrorCode::kCorrupt, "the bytes are not UTF-8 on their own: %s at byte %zu",
                             text::utf8_fault_name(check.fault), check.offset);
        }
        if (!st.ok()) {
            std::fprintf(stderr, "%s: decode input %zu: %s\n", kTool, index, st.message());
            std::printf("{\"error\":\"decode\"}\n");
            failed = true;
            return;
        }
        std::printf("%s\n", json(bytes).dump().c_str());
    });
    return parsed && !failed ? 0 : 1;
}

int run_bench(const std::string& path, const svla::CommandLine& args) {
    std::string sample = args.has("text") ? args.get("text") : "put the black bowl on the plate and close the drawer";
    long repeat = args.has("repeat") ? std::strtol(args.get("repeat").c_str(), nullptr, 10) : 1000;
    if (repeat <= 0) return usage();
    Result<std::string> file = tools::cli::read_file(path);
    if (!file.ok()) {
        std::fprintf(stderr, "%s: %s\n", kTool, file.message());
        return 1;
    }
    auto t0 = std::chrono::steady_clock::now();
    Result<text::QwenTokenizer> tok = text::QwenTokenizer::load_emu3(*file);
    double load_s = tools::cli::seconds_since(t0);
    if (!tok.ok()) {
        std::fprintf(stderr, "%s: %s\n", kTool, tok.message());
        return 1;
    }
    std::vector<uint32_t> ids;
    t0 = std::chrono::steady_clock::now();
    for (long i = 0; i < repeat; i++) {
        ids.clear();
        if (!tok->encode(sample, &ids).ok()) return 1;
    }
    double encode_s = tools::cli::seconds_since(t0) / repeat;
    std::string bytes;
    t0 = std::chrono::steady_clock::now();
    for (long i = 0; i < repeat; i++) {
        bytes.clear();
        if (!tok->decode(ids, &bytes).ok()) return 1;
    }
    double decode_s = tools::cli::seconds_since(t0) / repeat;
    std::printf("svla-text bench: %u ranks + %u specials\n", tok->rank_count(), tok->vocab_size() - tok->rank_count());
    std::printf("  load   %.1f ms (%zu bytes, from memory)\n", load_s * 1e3, file->size());
    std::printf("  encode %.2f us for %zu bytes -> %zu ids (mean of %ld)\n", encode_s * 1e6, sample.size(), ids.size(),
                repeat);
    std::printf("  decode %.2f us (mean of %ld)\n", decode_s * 1e6, repeat);
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    Result<svla::CommandLine> args = svla::parse_command_line(argc, argv, {});
    if (!args.ok() || !args->has("ranks")) return usage();
    const std::string path = args->get("ranks");
    if (args->command == "bench") return run_bench(path, *args);
    if (args->command != "encode" && args->command != "decode") return usage();
    Result<std::string> file = tools::cli::read_file(path);
    Result<text::QwenTokenizer> tok = file.ok() ? text::QwenTokenizer::load_emu3(*file) : Result<text::QwenTokenizer>(file.error());
    if (!tok.ok()) {
        std::fprintf(stderr, "%s: %s: %s\n", kTool, path.c_str(), tok.message());
        return 2;
    }
    return args->command == "encode" ? run_encode(*tok) : run_decode(*tok);
}
