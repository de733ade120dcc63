// The one command-line reader (kernels/base/args.h): options as `--name VALUE` or `--name=VALUE`,
// flags, numbers checked, and a message that names the option when a value is missing or malformed.
#include "kernels/base/args.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace svla {
namespace {

// argv for Args: the strings stay alive with the fixture.
struct Argv {
    explicit Argv(std::vector<std::string> words) : words_(std::move(words)) {
        for (std::string& w : words_) ptrs_.push_back(w.data());
    }
    int argc() const { return static_cast<int>(ptrs_.size()); }
    char** argv() { return ptrs_.data(); }

private:
    std::vector<std::string> words_;
    std::vector<char*> ptrs_;
};

TEST(Args, ReadsOptionsInBothFormsAndFlags) {
    Argv v({"prog", "--config", "a.yaml", "--seconds=2.5", "--threads", "4", "--quiet"});
    Args a(v.argc(), v.argv());
    const char* config = nullptr;
    double seconds = 0;
    int threads = 0;
    bool quiet = false;
    while (a.more()) {
        if (a.option("config", &config) || a.option("seconds", &seconds) || a.option("threads", &threads)) {
        } else if (a.flag("quiet")) {
            quiet = true;
        } else {
            ADD_FAILURE() << a.unexpected().message();
        }
    }
    ASSERT_TRUE(a.ok()) << a.status().message();
    EXPECT_STREQ(config, "a.yaml");
    EXPECT_DOUBLE_EQ(seconds, 2.5);
    EXPECT_EQ(threads, 4);
    EXPECT_TRUE(quiet);
}

TEST(Args, AMissingValueNamesTheOption) {
    Argv v({"prog", "--config"});
    Args a(v.argc(), v.argv());
    const char* config = nullptr;
    EXPECT_TRUE(a.option("config", &config));
    EXPECT_FALSE(a.ok());
    EXPECT_STREQ(a.status().message(), "--config needs a value");
    EXPECT_EQ(config, nullptr);
}

TEST(Args, AMalformedNumberNamesTheOption) {
    Argv v({"prog", "--seconds", "2s", "--threads", "x"});
    Args a(v.argc(), v.argv());
    double seconds = -1;
    EXPECT_TRUE(a.option("seconds", &seconds));
    EXPECT_FALSE(a.ok());
    EXPECT_STREQ(a.status().message(), "--seconds: '2s' is not a number");
    EXPECT_EQ(seconds, -1);

    Args b(v.argc(), v.argv(), 3);
    int threads = 7;
    EXPECT_TRUE(b.option("threads", &threads));
    EXPECT_STREQ(b.status().message(), "--threads: 'x' is not an integer");
    EXPECT_EQ(threads, 7);
}

TEST(Args, AFlagWithAValueAndAWordAreUnexpected) {
    Argv v({"prog", "--quiet=1", "word"});
    Args a(v.argc(), v.argv());
    EXPECT_FALSE(a.flag("quiet"));
    EXPECT_STREQ(a.unexpected().message(), "unexpected argument '--quiet=1'");
    // The first error is the one reported.
    EXPECT_FALSE(a.at_option());
    EXPECT_STREQ(a.unexpected().message(), "unexpected argument '--quiet=1'");
    EXPECT_STREQ(a.status().message(), "unexpected argument '--quiet=1'");
    EXPECT_FALSE(a.more());
}

TEST(Args, ACommandLineReadsOptionsIntoAMap) {
    Argv v({"prog", "bench", "--dim=7", "--relaxed", "--repeat", "10"});
    Result<CommandLine> c = parse_command_line(v.argc(), v.argv(), {"relaxed"});
    ASSERT_TRUE(c.ok()) << c.message();
    EXPECT_EQ(c->command, "bench");
    EXPECT_EQ(c->get("dim"), "7");
    EXPECT_EQ(c->get("relaxed"), "1");
    EXPECT_EQ(c->get("repeat"), "10");
    EXPECT_FALSE(c->has("quiet"));
}

}  // namespace
}  // namespace svla
