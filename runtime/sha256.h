// svla runtime — SHA-256 (FIPS 180-4), small and allocation-free, for the model image checksums.
//
// Written here rather than taken from libssl so that the runtime links nothing for it on the robot
// (the aarch64 build is static). tests/runtime/sha256_test.cpp checks it against the FIPS 180-4
// examples and against the system's sha256sum.
#pragma once

#include <cstddef>
#include <cstdint>

namespace svla::runtime {

class Sha256 {
public:
    static constexpr size_t kDigestSize = 32;

    Sha256() { reset(); }
    void reset();
    void update(const void* data, size_t size);
    // Writes the 32-byte digest; the object must be reset() before it is used again.
    void finish(uint8_t digest[kDigestSize]);

    static void digest(const void* data, size_t size, uint8_t out[kDigestSize]);

private:
    void compress(const uint8_t block[64]);
    uint32_t state_[8];
    uint64_t total_bytes_;
    uint8_t buffer_[64];
    size_t buffered_;
};

// Lower-case hex of a digest into out[65] (NUL-terminated).
void sha256_hex(const uint8_t digest[Sha256::kDigestSize], char out[65]);

}  // namespace svla::runtime
