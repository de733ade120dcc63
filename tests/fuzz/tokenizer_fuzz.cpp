// Fuzz target: loading tokenizer files, and the encoders on arbitrary input.
//
// Input byte 0 (mod 4) picks what the rest is:
//   0  a .tiktoken rank file: load it (with two specials); when it loads, encode and decode a sentence.
//   1  a FAST tokenizer folder: tokenizer.json, a NUL byte, processor_config.json.
//   2  text for the real Qwen tokenizer: encode must fail only on invalid UTF-8, and then
//      encode(decode(encode(x))) == encode(x) (NFC is idempotent).
//   3  code points (3 bytes each, little-endian) for FAST+'s BPE stage: the tokens' bytes give back the
//      UTF-8 of the code points (FAST+ has all 256 byte symbols, so nothing may vanish).
// Real data comes from $SVLA_ROOT/tests/data. Any violation aborts.
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "runtime/fast/fast_tokenizer.h"
#include "runtime/text/qwen_tokenizer.h"
#include "runtime/text/utf8.h"
#include "tests/fuzz/fuzz_data.h"

namespace {

using namespace svla;
using namespace svla::runtime;

void require(bool ok, const char* what) {
    if (!ok) {
        std::fprintf(stderr, "tokenizer_fuzz: property violated: %s\n", what);
        std::abort();
    }
}

const text::QwenTokenizer& qwen() {
    static const text::QwenTokenizer tok = [] {
        auto r = text::QwenTokenizer::load_emu3(fuzz::read_data("qwen_tiktoken/qwen.tiktoken"));
        require(r.ok(), "loading the Qwen ranks");
        return std::move(r).value();
    }();
    return tok;
}

const fast::FastTokenizer& fast_plus() {
    static const fast::FastTokenizer tok = [] {
        auto r = fast::FastTokenizer::load(fuzz::read_data("fast_tokenizers/fast/tokenizer.json"),
                                           fuzz::read_data("fast_tokenizers/fast/processor_config.json"));
        require(r.ok(), "loading FAST+");
        return std::move(r).value();
    }();
    return tok;
}

void fuzz_rank_file(std::string_view bytes) {
    std::vector<text::SpecialToken> specials = {{"<|a|>", 1u << 20}, {"<|b|>", (1u << 20) + 1}};
    auto tok = text::QwenTokenizer::load(bytes, specials);
    if (!tok.ok()) return;
    auto ids = tok->encode("pick up the red block<|a|> 123\r\n");
    require(ids.ok(), "encode with a loaded rank file");
    std::string back;
    require(tok->decode(*ids, &back).ok(), "decode of encoded ids");
    require(back == "pick up the red block<|a|> 123\r\n", "rank-file round trip");
}

void fuzz_fast_folder(std::string_view bytes) {
    size_t nul = bytes.find('\0');
    std::string_view tj = bytes.substr(0, nul);
    std::string_view pj = nul == std::string_view::npos ? std::string_view() : bytes.substr(nul + 1);
    auto tok = fast::FastTokenizer::load(tj, pj);
    if (!tok.ok()) return;
    std::vector<double> chunk(14, 0.25);
    auto ids = tok->encode(chunk, {2, 7});
    if (ids.ok()) {
        for (uint32_t id : *ids) require(id < tok->vocab_size(), "encode gives ids inside the vocab");
    }
}

void fuzz_qwen_text(std::string_view bytes) {
    std::vector<uint32_t> ids;
    Status st = qwen().encode(bytes, &ids);
    require(st.ok() == text::check_utf8(bytes).ok(), "encode fails exactly on invalid UTF-8");
    if (!st.ok()) return;
    std::string back;
    require(qwen().decode(ids, &back).ok(), "decode of encoded ids");
    std::vector<uint32_t> again;
    require(qwen().encode(back, &again).ok(), "re-encode");
    require(again == ids, "encode(decode(encode(x))) == encode(x)");
}

void fuzz_fast_code_points(const uint8_t* data, size_t size) {
    std::vector<char32_t> cps;
    std::string want;
    for (size_t i = 0; i + 2 < size; i += 3) {
        char32_t cp = (data[i] | (uint32_t{data[i + 1]} << 8) | (uint32_t{data[i + 2]} << 16)) % 0x110000;
        if (cp >= 0xD800 && cp <= 0xDFFF) continue;
        cps.push_back(cp);
        text::append_utf8(cp, &want);
    }
    std::vector<uint32_t> ids;
    require(fast_plus().encode_code_points(cps, &ids).ok(), "FAST+ BPE of scalar values");
    std::string got;
    for (uint32_t id : ids) got += fast_plus().token_bytes(id);
    require(got == want, "FAST+ tokens spell the input");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (size < 1) return 0;
    std::string_view rest(reinterpret_cast<const char*>(data + 1), size - 1);
    switch (data[0] % 4) {
        case 0: fuzz_rank_file(rest); break;
        case 1: fuzz_fast_folder(rest); break;
        case 2: fuzz_qwen_text(rest); break;
        case 3: fuzz_fast_code_points(data + 1, size - 1); break;
    }
    return 0;
}
