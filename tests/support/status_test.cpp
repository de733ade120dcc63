// Errors as values: messages, codes, context, and propagation through SVLA_TRY / SVLA_ASSIGN_OR_RETURN.
#include <gtest/gtest.h>

#include <string>

#include "kernels/base/status.h"
#include "tests/support/alloc_counter.h"

namespace svla {
namespace {

Result<int> parse_positive(int v) {
    if (v <= 0) return Error::make(ErrorCode::kInvalidArgument, "expected a positive number, got %d", v);
    return v;
}

Result<int> doubled(int v) {
    SVLA_ASSIGN_OR_RETURN(int x, parse_positive(v));
    return 2 * x;
}

Status check(int v) {
    SVLA_TRY(parse_positive(v));
    return {};
}

TEST(Status, CarriesMessageAndCode) {
    auto r = doubled(-3);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code(), ErrorCode::kInvalidArgument);
    EXPECT_STREQ(r.message(), "expected a positive number, got -3");
    EXPECT_EQ(*doubled(4), 8);
    EXPECT_TRUE(check(1).ok());
    EXPECT_EQ(check(0).code(), ErrorCode::kInvalidArgument);
}

TEST(Status, ContextIsPrefixed) {
    Error e = Error::make(ErrorCode::kCorrupt, "bad magic").with_context("loading %s", "m.svm");
    EXPECT_EQ(std::string(e.message()), "loading m.svm: bad magic");
    EXPECT_EQ(e.code(), ErrorCode::kCorrupt);
}

TEST(Status, LongMessagesAreTruncatedNotOverflowed) {
    std::string big(1000, 'x');
    Error e = Error::make(ErrorCode::kIo, "%s", big.c_str());
    EXPECT_EQ(std::string(e.message()).size(), Error::kMaxMessage - 1);
}

TEST(Status, MakingAnErrorDoesNotAllocate) {
    test::AllocCounter counter;
    Error e = Error::make(ErrorCode::kTimeout, "deadline %d ms passed", 3).with_context("control loop");
    Result<double> r = e;
    EXPECT_FALSE(r.ok());
    EXPECT_EQ(counter.count(), 0);
}

// Stores through a volatile pointer so the compiler cannot elide the allocation pairs.
void* volatile g_sink;

TEST(AllocCounter, SeesMallocAndNew) {
    int64_t after_new = 0, after_malloc = 0;
    {
        test::AllocCounter counter;
        int* p = new int[16];
        g_sink = p;
        delete[] static_cast<int*>(g_sink);
        after_new = counter.count();
        g_sink = std::malloc(64);
        std::free(g_sink);
        after_malloc = counter.count();
    }
    EXPECT_EQ(after_new, 1);
    EXPECT_EQ(after_malloc, test::AllocCounter::counts_malloc() ? 2 : 1);
}

}  // namespace
}  // namespace svla
