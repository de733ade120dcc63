// svla-test: cross-first-cpu (the command line end to end, ~70 s per CPU model under qemu; the kernels
// it runs are tested per CPU model elsewhere)
// svla-convert --synthetic libero-tiny and svla-policy end to end, as a user runs them (through
// tool_command, so also under qemu in a cross build): one step on real JPEGs prints a 10 × 7 chunk,
// --dump-tokens adds the prompt, and failures (StructVLA's decoding of a random model, a corrupt
// frame, bad arguments) print an explicit error and exit non-zero.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "tests/support/test_paths.h"

namespace svla {
namespace {

using nlohmann::json;

struct Ran {
    int status = -1;
    std::string out;
};

Ran run(const std::string& cmd) {
    Ran r;
    FILE* p = popen((cmd + " 2>/dev/null").c_str(), "r");
    if (!p) return r;
    char buf[65536];
    while (size_t n = fread(buf, 1, sizeof buf, p)) r.out.append(buf, n);
    const int s = pclose(p);
    r.status = WIFEXITED(s) ? WEXITSTATUS(s) : -1;
    return r;
}

const std::string& model() {
    static const std::string path = [] {
        const std::string out = testing::TempDir() + "/cli_libero_tiny.svm";
        const Ran r = run(test::tool_command("svla-convert") + " --synthetic libero-tiny --data '" + test::data_path("") + "' -o '" + out + "'");
        EXPECT_EQ(r.status, 0);
        return out;
    }();
    return path;
}

std::string frame(int t) {
    return "'" + test::data_path("bridge_v1_octo_debug/frames/ep23_put_carrot_on_plate_7/image_0_t0" + std::to_string(t) + ".jpg") + "'";
}

std::string policy(const std::string& args) {
    return test::tool_command("svla-policy") + " --model '" + model() + "' --instruction 'put the carrot on the plate' " + args;
}

TEST(SvlaPolicy, OneStepPrintsATenBySevenChunk) {
    const Ran r = run(policy("--front " + frame(0) + " --wrist " + frame(1) + " --grammar --dump-tokens"));
    ASSERT_EQ(r.status, 0) << r.out;
    const json j = json::parse(r.out);
    EXPECT_EQ(j["horizon"], 10);
    EXPECT_TRUE(j["synthetic"].get<bool>());
    EXPECT_TRUE(j.contains("warning"));
    ASSERT_EQ(j["steps"].size(), 1u);
    const json& s = j["steps"][0];
    ASSERT_EQ(s["actions"].size(), 10u);
    for (const json& row : s["actions"]) EXPECT_EQ(row.size(), 7u);
    EXPECT_EQ(s["generated"].back(), 151845);
    EXPECT_EQ(s["prompt"].size(), s["prompt_tokens"].get<size_t>());
    EXPECT_EQ(s["prompt"][0], 151849);
    EXPECT_EQ(s["codes"].size(), 2u);
    EXPECT_EQ(s["codes"][0].size(), 625u);
    for (const char* stage : {"jpeg_decode", "resize", "vq_encode", "prefill", "decode_tokens", "fast_decode", "total"})
        EXPECT_TRUE(s["timing_ms"].contains(stage)) << stage;
}

TEST(SvlaPolicy, FailuresAreExplicit) {
    // StructVLA's decoding on random weights: a named fault (no eoa within 80 tokens, or undecodable).
    Ran r = run(policy("--front " + frame(0) + " --wrist " + frame(1)));
    if (r.status != 0) {
        const json j = json::parse(r.out);
        const std::string e = j["steps"].back()["error"];
        EXPECT_TRUE(e == "no-end-of-action" || e == "undecodable-chunk") << e;
    }
    // A file that is not a JPEG.
    const std::string junk = testing::TempDir() + "/junk.jpg";
    std::ofstream(junk) << "not a jpeg";
    r = run(policy("--front " + frame(0) + " --wrist '" + junk + "' --grammar"));
    EXPECT_EQ(r.status, 1);
    EXPECT_EQ(json::parse(r.out)["steps"].back()["error"], "bad-frame");
    // The model takes two views.
    r = run(policy("--front " + frame(0) + " --grammar"));
    EXPECT_EQ(r.status, 2);
    r = run(test::tool_command("svla-policy") + " --model '" + testing::TempDir() + "/none.svm' --instruction x --front " + frame(0));
    EXPECT_EQ(r.status, 1);
}

}  // namespace
}  // namespace svla
