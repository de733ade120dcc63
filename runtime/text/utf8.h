// svla text — strict UTF-8 (RFC 3629), shared by the Qwen tokenizer (input validation) and the FAST
// decoder (ids → bytes → code points).
//
// Strict means: no U+FFFD substitution. The reference FAST decode (Rust tokenizers'
// String::from_utf8_lossy) turns a dangling lead byte into U+FFFD = coefficient ~65 000, a huge
// action; svla reports the fault instead, with one of three kinds so a caller or test can tell them apart.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace svla::runtime::text {

enum class Utf8Fault : uint8_t {
    kNone = 0,
    kStrayContinuationByte,  // 0x80..0xBF where a code point should start
    kDanglingLeadByte,       // a lead byte not followed by enough continuation bytes (interrupted or cut off)
    kMalformedSequence,      // 0xC0, 0xC1, 0xF5..0xFF, an overlong form, a surrogate, or above U+10FFFF
};

const char* utf8_fault_name(Utf8Fault fault);

// Byte-at-a-time decoder, so that a byte stream split across tokens decodes without a buffer.
class Utf8Decoder {
public:
    struct Step {
        Utf8Fault fault = Utf8Fault::kNone;
        bool complete = false;     // a code point finished with this byte
        char32_t code_point = 0;   // valid when complete
    };

    Step push(uint8_t byte);
    // After the last byte: an open sequence is a dangling lead byte.
    Utf8Fault finish() const { return need_ ? Utf8Fault::kDanglingLeadByte : Utf8Fault::kNone; }
    bool in_sequence() const { return need_ != 0; }
    void reset() { *this = Utf8Decoder(); }

private:
    char32_t cp_ = 0;
    uint8_t need_ = 0;            // continuation bytes still expected
    uint8_t lo_ = 0x80, hi_ = 0xBF;  // allowed range of the next continuation byte (RFC 3629 table)
};

struct Utf8Check {
    Utf8Fault fault = Utf8Fault::kNone;
    size_t offset = 0;  // byte offset where the faulty sequence starts
    bool ok() const { return fault == Utf8Fault::kNone; }
};

// Checks a whole buffer.
Utf8Check check_utf8(std::string_view bytes);

// Writes the UTF-8 form of a Unicode scalar value (not a surrogate, at most U+10FFFF) into out[0..3]
// and returns its length; returns 0 for a value that is not a scalar value.
size_t encode_utf8(char32_t cp, char out[4]);
// Appends the UTF-8 form; returns false (and appends nothing) for a non-scalar value.
bool append_utf8(char32_t cp, std::string* out);

}  // namespace svla::runtime::text
