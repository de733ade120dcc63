// svla runtime — SHA-256 for the model image checksums, computed by OpenSSL's libcrypto.
//
// libcrypto picks the fastest code the CPU has at run time (SHA-NI on x86, the Armv8 crypto
// extensions on aarch64, else its tuned SIMD code): a multi-GB image is verified at several GB/s
// instead of the ~0.3 GB/s of a portable C loop, so start-up never has a reason to skip the check.
// Fast DDS links libcrypto already, so the robot carries no extra library for it.
// tests/runtime/sha256_test.cpp checks it against the FIPS 180-4 examples and the system's sha256sum.
#pragma once

#include <cstddef>
#include <cstdint>

typedef struct evp_md_ctx_st EVP_MD_CTX;

namespace svla::runtime {

class Sha256 {
public:
    static constexpr size_t kDigestSize = 32;

    Sha256();
    ~Sha256();
    Sha256(const Sha256&) = delete;
    Sha256& operator=(const Sha256&) = delete;

    void reset();
    void update(const void* data, size_t size);
    // Writes the 32-byte digest; the object must be reset() before it is used again.
    void finish(uint8_t digest[kDigestSize]);

    static void digest(const void* data, size_t size, uint8_t out[kDigestSize]);

private:
    EVP_MD_CTX* ctx_;
};

// Lower-case hex of a digest into out[65] (NUL-terminated).
void sha256_hex(const uint8_t digest[Sha256::kDigestSize], char out[65]);

}  // namespace svla::runtime
