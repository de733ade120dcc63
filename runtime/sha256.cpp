// SHA-256 through libcrypto's EVP interface (the one OpenSSL 3 keeps; the low-level SHA256_* calls
// are deprecated). A failure inside libcrypto (out of memory at construction) is not recoverable
// for a checksum, so it aborts with a message rather than return a digest that is not one.
#include "runtime/sha256.h"

#include <openssl/evp.h>

#include <cstdio>
#include <cstdlib>

namespace svla::runtime {
namespace {

[[noreturn]] void crypto_failed(const char* what) {
    std::fprintf(stderr, "svla: libcrypto SHA-256 %s failed\n", what);
    std::abort();
}

}  // namespace

Sha256::Sha256() : ctx_(EVP_MD_CTX_new()) {
    if (ctx_ == nullptr) crypto_failed("context allocation");
    reset();
}

Sha256::~Sha256() { EVP_MD_CTX_free(ctx_); }

void Sha256::reset() {
    if (EVP_DigestInit_ex(ctx_, EVP_sha256(), nullptr) != 1) crypto_failed("init");
}

void Sha256::update(const void* data, size_t size) {
    if (size == 0) return;  // data may be null then
    if (EVP_DigestUpdate(ctx_, data, size) != 1) crypto_failed("update");
}

void Sha256::finish(uint8_t digest[kDigestSize]) {
    unsigned int n = 0;
    if (EVP_DigestFinal_ex(ctx_, digest, &n) != 1 || n != kDigestSize) crypto_failed("final");
}

void Sha256::digest(const void* data, size_t size, uint8_t out[kDigestSize]) {
    Sha256 h;
    h.update(data, size);
    h.finish(out);
}

void sha256_hex(const uint8_t digest[Sha256::kDigestSize], char out[65]) {
    static const char kHex[] = "0123456789abcdef";
    for (size_t i = 0; i < Sha256::kDigestSize; i++) {
        out[2 * i] = kHex[digest[i] >> 4];
        out[2 * i + 1] = kHex[digest[i] & 15];
    }
    out[64] = '\0';
}

}  // namespace svla::runtime
