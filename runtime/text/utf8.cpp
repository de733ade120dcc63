#include "runtime/text/utf8.h"

namespace svla::runtime::text {

const char* utf8_fault_name(Utf8Fault fault) {
    switch (fault) {
        case Utf8Fault::kNone: return "valid";
        case Utf8Fault::kStrayContinuationByte: return "stray continuation byte";
        case Utf8Fault::kDanglingLeadByte: return "dangling lead byte";
        case Utf8Fault::kMalformedSequence: return "malformed sequence";
    }
    return "unknown";
}

Utf8Decoder::Step Utf8Decoder::push(uint8_t b) {
    Step step;
    if (need_ == 0) {
        if (b < 0x80) {
            step.complete = true;
            step.code_point = b;
            return step;
        }
        // RFC 3629 §4: the lead byte fixes the length and the range of the first continuation byte,
        // which is what rules out overlong forms, surrogates and values above U+10FFFF.
        lo_ = 0x80;
        hi_ = 0xBF;
        if (b < 0xC0) {
            step.fault = Utf8Fault::kStrayContinuationByte;
        } else if (b < 0xC2) {
            step.fault = Utf8Fault::kMalformedSequence;  // C0, C1: overlong 2-byte forms
        } else if (b < 0xE0) {
            need_ = 1;
            cp_ = b & 0x1F;
        } else if (b < 0xF0) {
            need_ = 2;
            cp_ = b & 0x0F;
            if (b == 0xE0) lo_ = 0xA0;  // overlong
            if (b == 0xED) hi_ = 0x9F;  // surrogates D800..DFFF
        } else if (b < 0xF5) {
            need_ = 3;
            cp_ = b & 0x07;
            if (b == 0xF0) lo_ = 0x90;  // overlong
            if (b == 0xF4) hi_ = 0x8F;  // above U+10FFFF
        } else {
            step.fault = Utf8Fault::kMalformedSequence;
        }
        return step;
    }
    if (b < 0x80 || b > 0xBF) {
        // Not a continuation byte: the sequence that was open is cut short.
        need_ = 0;
        step.fault = Utf8Fault::kDanglingLeadByte;
        return step;
    }
    if (b < lo_ || b > hi_) {
        need_ = 0;
        step.fault = Utf8Fault::kMalformedSequence;
        return step;
    }
    lo_ = 0x80;
    hi_ = 0xBF;
    cp_ = (cp_ << 6) | (b & 0x3F);
    if (--need_ == 0) {
        step.complete = true;
        step.code_point = cp_;
    }
    return step;
}

Utf8Check check_utf8(std::string_view bytes) {
    Utf8Decoder dec;
    size_t start = 0;
    for (size_t i = 0; i < bytes.size(); i++) {
        if (!dec.in_sequence()) start = i;
        Utf8Decoder::Step s = dec.push(static_cast<uint8_t>(bytes[i]));
        if (s.fault != Utf8Fault::kNone) return {s.fault, start};
    }
    if (dec.finish() != Utf8Fault::kNone) return {dec.finish(), start};
    return {};
}

size_t encode_utf8(char32_t cp, char out[4]) {
    if (cp < 0x80) {
        out[0] = static_cast<char>(cp);
        return 1;
    }
    if (cp < 0x800) {
        out[0] = static_cast<char>(0xC0 | (cp >> 6));
        out[1] = static_cast<char>(0x80 | (cp & 0x3F));
        return 2;
    }
    if (cp >= 0xD800 && cp <= 0xDFFF) return 0;
    if (cp < 0x10000) {
        out[0] = static_cast<char>(0xE0 | (cp >> 12));
        out[1] = static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
        out[2] = static_cast<char>(0x80 | (cp & 0x3F));
        return 3;
    }
    if (cp <= 0x10FFFF) {
        out[0] = static_cast<char>(0xF0 | (cp >> 18));
        out[1] = static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
        out[2] = static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
        out[3] = static_cast<char>(0x80 | (cp & 0x3F));
        return 4;
    }
    return 0;
}

bool append_utf8(char32_t cp, std::string* out) {
    char buf[4];
    size_t n = encode_utf8(cp, buf);
    if (n == 0) return false;
    out->append(buf, n);
    return true;
}

}  // namespace svla::runtime::text
