// Strict UTF-8: every scalar value round-trips, and each kind of bad sequence has its own fault.
#include "runtime/text/utf8.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace svla::runtime::text {
namespace {

std::vector<char32_t> decode_all(std::string_view s, Utf8Fault* fault) {
    Utf8Decoder dec;
    std::vector<char32_t> out;
    *fault = Utf8Fault::kNone;
    for (char c : s) {
        Utf8Decoder::Step st = dec.push(static_cast<uint8_t>(c));
        if (st.fault != Utf8Fault::kNone) {
            *fault = st.fault;
            return out;
        }
        if (st.complete) out.push_back(st.code_point);
    }
    *fault = dec.finish();
    return out;
}

TEST(Utf8, EveryScalarValueRoundTrips) {
    char buf[4];
    for (char32_t cp = 0; cp <= 0x10FFFF; cp++) {
        size_t n = encode_utf8(cp, buf);
        if (cp >= 0xD800 && cp <= 0xDFFF) {
            ASSERT_EQ(n, 0u) << "surrogate " << uint32_t(cp);
            continue;
        }
        ASSERT_EQ(n, cp < 0x80 ? 1u : cp < 0x800 ? 2u : cp < 0x10000 ? 3u : 4u);
        Utf8Fault f;
        std::vector<char32_t> back = decode_all(std::string_view(buf, n), &f);
        ASSERT_EQ(f, Utf8Fault::kNone) << std::hex << uint32_t(cp);
        ASSERT_EQ(back.size(), 1u);
        ASSERT_EQ(back[0], cp);
    }
    EXPECT_EQ(encode_utf8(0x110000, buf), 0u);
    std::string s;
    EXPECT_FALSE(append_utf8(0xD800, &s));
    EXPECT_TRUE(s.empty());
}

TEST(Utf8, BoundaryValues) {
    Utf8Fault f;
    auto cps = decode_all("\x7f\xc2\x80\xdf\xbf\xe0\xa0\x80\xef\xbf\xbf\xf0\x90\x80\x80\xf4\x8f\xbf\xbf", &f);
    EXPECT_EQ(f, Utf8Fault::kNone);
    EXPECT_EQ(cps, (std::vector<char32_t>{0x7F, 0x80, 0x7FF, 0x800, 0xFFFF, 0x10000, 0x10FFFF}));
}

struct BadCase {
    const char* name;
    std::string bytes;
    Utf8Fault fault;
    size_t offset;
};

TEST(Utf8, EachBadSequenceHasItsFault) {
    const std::vector<BadCase> cases = {
        {"continuation byte first", "\x80", Utf8Fault::kStrayContinuationByte, 0},
        {"continuation byte after a character", "a\xc3\xa9\xbf", Utf8Fault::kStrayContinuationByte, 3},
        {"lead byte at the end", "ab\xc3", Utf8Fault::kDanglingLeadByte, 2},
        {"3-byte sequence cut off", "\xe2\x82", Utf8Fault::kDanglingLeadByte, 0},
        {"lead byte then ASCII", "\xc3" "A", Utf8Fault::kDanglingLeadByte, 0},
        {"4-byte sequence interrupted", "x\xf0\x9f\x98y", Utf8Fault::kDanglingLeadByte, 1},
        {"C0 overlong lead", "\xc0\x80", Utf8Fault::kMalformedSequence, 0},
        {"C1 overlong lead", "\xc1\xbf", Utf8Fault::kMalformedSequence, 0},
        {"overlong 3-byte", "\xe0\x80\x80", Utf8Fault::kMalformedSequence, 0},
        {"overlong 4-byte", "\xf0\x8f\xbf\xbf", Utf8Fault::kMalformedSequence, 0},
        {"surrogate", "\xed\xa0\x80", Utf8Fault::kMalformedSequence, 0},
        {"above U+10FFFF", "\xf4\x90\x80\x80", Utf8Fault::kMalformedSequence, 0},
        {"F5 lead", "\xf5\x80\x80\x80", Utf8Fault::kMalformedSequence, 0},
        {"FF byte", "ok\xff", Utf8Fault::kMalformedSequence, 2},
    };
    for (const BadCase& c : cases) {
        Utf8Check check = check_utf8(c.bytes);
        EXPECT_EQ(check.fault, c.fault) << c.name;
        EXPECT_EQ(check.offset, c.offset) << c.name;
    }
    EXPECT_TRUE(check_utf8("").ok());
    EXPECT_TRUE(check_utf8(std::string("nul \0 inside", 12)).ok());
    EXPECT_STREQ(utf8_fault_name(Utf8Fault::kDanglingLeadByte), "dangling lead byte");
}

}  // namespace
}  // namespace svla::runtime::text
