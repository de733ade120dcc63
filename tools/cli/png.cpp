// PNG writer (see png.h). Chunk layout from the PNG specification (ISO/IEC 15948): signature, IHDR,
// IDAT (a zlib stream of stored deflate blocks), IEND, each chunk with its CRC-32.
#include "tools/cli/png.h"

#include <algorithm>
#include <array>
#include <cstdio>

namespace svla::tools::cli {
namespace {

uint32_t crc32_update(uint32_t crc, const uint8_t* p, size_t n) {
    static const std::array<uint32_t, 256> table = [] {
        std::array<uint32_t, 256> t{};
        for (uint32_t i = 0; i < 256; i++) {
            uint32_t c = i;
            for (int k = 0; k < 8; k++) c = c & 1 ? 0xedb88320u ^ (c >> 1) : c >> 1;
            t[i] = c;
        }
        return t;
    }();
    for (size_t i = 0; i < n; i++) crc = table[(crc ^ p[i]) & 0xff] ^ (crc >> 8);
    return crc;
}

void put_u32(std::string& s, uint32_t v) {
    for (int shift = 24; shift >= 0; shift -= 8) s.push_back(static_cast<char>((v >> shift) & 0xff));
}

void put_chunk(std::string& png, const char* type, const std::string& data) {
    put_u32(png, static_cast<uint32_t>(data.size()));
    const size_t start = png.size();
    png.append(type, 4);
    png += data;
    const uint32_t crc = crc32_update(0xffffffffu, reinterpret_cast<const uint8_t*>(png.data() + start), png.size() - start);
    put_u32(png, crc ^ 0xffffffffu);
}

}  // namespace

std::string encode_png_rgb8(const uint8_t* rgb, int width, int height) {
    // Scanlines: filter type 0, then the row's bytes.
    const size_t row = static_cast<size_t>(width) * 3;
    std::string raw;
    raw.reserve((row + 1) * height);
    for (int y = 0; y < height; y++) {
        raw.push_back('\0');
        raw.append(reinterpret_cast<const char*>(rgb + y * row), row);
    }
    // zlib: CMF 0x78 (deflate, 32 KB window), FLG 0x01 (check bits), stored blocks of ≤ 65535 bytes, Adler-32.
    std::string z = {'\x78', '\x01'};
    size_t at = 0;
    do {
        const size_t n = std::min<size_t>(65535, raw.size() - at);
        const bool final_block = at + n == raw.size();
        z.push_back(final_block ? '\x01' : '\x00');
        z.push_back(static_cast<char>(n & 0xff));
        z.push_back(static_cast<char>(n >> 8));
        z.push_back(static_cast<char>(~n & 0xff));
        z.push_back(static_cast<char>((~n >> 8) & 0xff));
        z.append(raw, at, n);
        at += n;
    } while (at < raw.size());
    uint32_t a = 1, b = 0;
    for (unsigned char c : raw) {
        a = (a + c) % 65521;
        b = (b + a) % 65521;
    }
    put_u32(z, (b << 16) | a);

    std::string png = "\x89PNG\r\n\x1a\n";
    std::string ihdr;
    put_u32(ihdr, static_cast<uint32_t>(width));
    put_u32(ihdr, static_cast<uint32_t>(height));
    ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // 8 bits, RGB, deflate, filter method 0, no interlace
    put_chunk(png, "IHDR", ihdr);
    put_chunk(png, "IDAT", z);
    put_chunk(png, "IEND", "");
    return png;
}

Status write_png_rgb8(const std::string& path, const uint8_t* rgb, int width, int height) {
    if (width <= 0 || height <= 0) return Error::make(ErrorCode::kInvalidArgument, "PNG of %dx%d pixels", width, height);
    const std::string png = encode_png_rgb8(rgb, width, height);
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return Error::make(ErrorCode::kIo, "cannot write %s", path.c_str());
    const bool ok = std::fwrite(png.data(), 1, png.size(), f) == png.size();
    if (std::fclose(f) != 0 || !ok) return Error::make(ErrorCode::kIo, "cannot write %s", path.c_str());
    return {};
}

}  // namespace svla::tools::cli
