// svla FAST — GPT-2's bytes_char table, the alphabet of Hugging Face's ByteLevel pre-tokenizer and
// decoder (tokenizers: pre_tokenizers/byte_level.rs, bytes_char()).
//
// The printable bytes '!'..'~', '¡'..'¬', '®'..'ÿ' stand for themselves; the other 68 bytes (0..32,
// 127..160, 173), in increasing order, are U+0100, U+0101, … U+0143.
#pragma once

#include <cstdint>

namespace svla::runtime::fast {

constexpr bool byte_level_is_printable(uint32_t b) {
    return (b >= 0x21 && b <= 0x7E) || (b >= 0xA1 && b <= 0xAC) || (b >= 0xAE && b <= 0xFF);
}

// The character that stands for byte b.
constexpr char32_t byte_level_char(uint8_t b) {
    if (byte_level_is_printable(b)) return b;
    uint32_t rank = 0;  // how many non-printable bytes come before b
    for (uint32_t i = 0; i < b; i++) rank += byte_level_is_printable(i) ? 0 : 1;
    return 0x100 + rank;
}

// The byte a character stands for, or -1 for a character outside the table.
constexpr int byte_level_byte(char32_t c) {
    if (c < 0x100) return byte_level_is_printable(c) ? static_cast<int>(c) : -1;
    if (c > 0x143) return -1;
    uint32_t want = c - 0x100;
    for (uint32_t b = 0, rank = 0; b < 256; b++) {
        if (byte_level_is_printable(b)) continue;
        if (rank++ == want) return static_cast<int>(b);
    }
    return -1;
}

}  // namespace svla::runtime::fast
