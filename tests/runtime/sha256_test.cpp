// SHA-256 against the FIPS 180-4 examples and against the system's sha256sum on lengths around
// the 55/56/64-byte padding edges.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "runtime/sha256.h"
#include "tests/support/peer.h"

namespace svla::runtime {
namespace {

std::string hex_of(const void* data, size_t n) {
    uint8_t d[32];
    Sha256::digest(data, n, d);
    char h[65];
    sha256_hex(d, h);
    return h;
}

TEST(Sha256, Fips180Examples) {
    EXPECT_EQ(hex_of("abc", 3), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    EXPECT_EQ(hex_of("", 0), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    const char* two_blocks = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
    EXPECT_EQ(hex_of(two_blocks, 56), "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
    std::string million(1000000, 'a');
    EXPECT_EQ(hex_of(million.data(), million.size()), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256, IncrementalUpdatesEqualOneShot) {
    std::vector<uint8_t> data(1000);
    for (size_t i = 0; i < data.size(); i++) data[i] = uint8_t(i * 7 + 3);
    const std::string whole = hex_of(data.data(), data.size());
    for (size_t step : {1, 3, 63, 64, 65, 999}) {
        Sha256 h;
        for (size_t at = 0; at < data.size(); at += step) h.update(data.data() + at, std::min(step, data.size() - at));
        uint8_t d[32];
        h.finish(d);
        char hx[65];
        sha256_hex(d, hx);
        EXPECT_EQ(hx, whole) << "step " << step;
    }
}

TEST(Sha256, AgreesWithSystemSha256sum) {
    if (std::system("command -v sha256sum > /dev/null 2>&1") != 0) SVLA_PEER_MISSING("sha256sum not installed");
    std::mt19937 rng(5);
    const std::string path = testing::TempDir() + "/sha256_probe.bin";
    for (size_t n : {0, 1, 55, 56, 57, 63, 64, 65, 119, 120, 128, 4097, 300001}) {
        std::vector<uint8_t> data(n);
        for (auto& b : data) b = uint8_t(rng());
        FILE* f = std::fopen(path.c_str(), "wb");
        ASSERT_NE(f, nullptr);
        if (n) {
            ASSERT_EQ(std::fwrite(data.data(), 1, n, f), n);
        }
        std::fclose(f);
        FILE* p = popen(("sha256sum " + path).c_str(), "r");
        ASSERT_NE(p, nullptr);
        char out[65] = {};
        ASSERT_EQ(std::fread(out, 1, 64, p), 64u);
        pclose(p);
        EXPECT_EQ(std::string(out), hex_of(data.data(), n)) << n << " bytes";
    }
    std::remove(path.c_str());
}

}  // namespace
}  // namespace svla::runtime
