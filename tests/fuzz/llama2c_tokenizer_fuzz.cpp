// Fuzz target: the llama2.c tokenizer. The first two bytes give the vocabulary size, the next two
// the length of the tokenizer file that follows; the rest is text to encode and then decode.
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

#include "runtime/llama2c_tokenizer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (size < 4) return 0;
    const int vocab = 1 + (data[0] | data[1] << 8) % 1024;
    size_t file = static_cast<size_t>(data[2] | data[3] << 8);
    if (file > size - 4) file = size - 4;
    auto t = svla::runtime::Llama2cTokenizer::parse(data + 4, file, vocab, vocab > 1 ? 1 : 0, vocab > 2 ? 2 : 0);
    if (!t.ok()) return 0;
    const std::string_view text(reinterpret_cast<const char*>(data + 4 + file), size - 4 - file);
    std::vector<int32_t> ids;
    if (!t->encode(text.substr(0, 256), true, true, &ids).ok()) return 0;
    size_t bytes = 0;
    for (size_t i = 1; i < ids.size(); i++) {
        const std::string_view piece = t->decode(ids[i - 1], ids[i]);
        if (svla::runtime::Llama2cTokenizer::is_safe_to_print(piece)) bytes += piece.size();
    }
    volatile size_t observed = bytes;
    (void)observed;
    return 0;
}
